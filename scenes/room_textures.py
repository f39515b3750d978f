"""Procedural textures and the materials of the living room (``scenes/room.py``).

Every texture is drawn from one fixed generator in a fixed order, so the room is one
deterministic artefact, identical in every scene. Book materials take their colours from
``_BOOK_COLOURS``, which the bookshelf in ``scenes/room.py`` cycles through.
"""

from __future__ import annotations

import numpy as np
from pfmf.scenes.description import MaterialDesc, TextureAsset


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cells: int) -> np.ndarray:
    """(h, w) float noise in [0, 1] made by bilinear upsampling of a coarse random grid
    (tileable: the grid wraps around)."""
    import cv2

    grid = rng.random((cells, cells)).astype(np.float32)
    grid = np.concatenate([grid, grid[:1]], axis=0)
    grid = np.concatenate([grid, grid[:, :1]], axis=1)
    big = cv2.resize(grid, (w + w // cells, h + h // cells), interpolation=cv2.INTER_CUBIC)
    return np.clip(big[:h, :w], 0.0, 1.0)


def _palette(t: np.ndarray, a: tuple, b: tuple) -> np.ndarray:
    a_, b_ = np.asarray(a, np.float32), np.asarray(b, np.float32)
    return np.clip(a_ + (b_ - a_) * t[..., None], 0, 255).astype(np.uint8)


def _streaks(rng: np.random.Generator, n: int, cells_x: int, cells_y: int) -> np.ndarray:
    """(n, n) noise in [0, 1] that varies fast down the rows and slowly along them."""
    import cv2

    grid = rng.random((cells_y, cells_x)).astype(np.float32)
    return np.clip(cv2.resize(grid, (n, n), interpolation=cv2.INTER_CUBIC), 0.0, 1.0)


def _wood(rng: np.random.Generator, n: int, dark: tuple, light: tuple, planks: int) -> np.ndarray:
    """Wood grain: long growth lines along x, gently bent, with fibres; ``planks`` > 0
    adds seams between boards."""
    y, x = np.mgrid[0:n, 0:n].astype(np.float32) / n
    bend = 0.8 * _smooth_noise(rng, n, n, 3) + 0.25 * _streaks(rng, n, 3, 24)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (y * 18 + bend + 0.1 * np.sin(2 * np.pi * x)))
    fibres = _streaks(rng, n, 4, n // 2)
    t = 0.55 * rings**2 + 0.3 * fibres + 0.15 * _smooth_noise(rng, n, n, 8)
    img = _palette(t, dark, light)
    if planks:
        rows = (np.arange(n) % (n // planks)) < 2
        img[rows] = (np.asarray(dark) * 0.6).astype(np.uint8)
    return img


def _fabric(rng: np.random.Generator, n: int, base: tuple, weave: int) -> np.ndarray:
    """Woven fabric: a fine cross-hatch plus mottling, around colour ``base``."""
    y, x = np.mgrid[0:n, 0:n].astype(np.float32)
    hatch = 0.5 + 0.25 * np.sin(2 * np.pi * x / weave) * np.sin(2 * np.pi * y / weave)
    mottle = _smooth_noise(rng, n, n, 8)
    shade = 0.75 + 0.2 * hatch + 0.15 * (mottle - 0.5) + 0.05 * rng.random((n, n))
    return np.clip(np.asarray(base, np.float32) * shade[..., None], 0, 255).astype(np.uint8)


def _rug(n: int) -> np.ndarray:
    """A geometric carpet: border bands and a diamond lattice in red, navy and beige."""
    y, x = np.mgrid[0:n, 0:n].astype(np.float32) / n
    edge = np.minimum(np.minimum(x, 1 - x), np.minimum(y, 1 - y))
    diamond = (np.abs(((x * 6) % 1) - 0.5) + np.abs(((y * 4) % 1) - 0.5)) < 0.32
    img = np.empty((n, n, 3), np.uint8)
    img[:] = (205, 190, 160)  # beige field
    img[diamond] = (150, 30, 35)  # deep red
    img[(edge < 0.09) & (edge > 0.06)] = (35, 45, 110)  # navy band
    img[edge < 0.04] = (150, 30, 35)
    return img


def _wallpaper(rng: np.random.Generator, n: int) -> np.ndarray:
    """Pale striped wallpaper with a faint repeating motif."""
    y, x = np.mgrid[0:n, 0:n].astype(np.float32) / n
    stripes = 0.5 + 0.5 * np.cos(2 * np.pi * x * 8)
    motif = np.exp(-(((x * 8) % 1 - 0.5) ** 2 + ((y * 8) % 1 - 0.5) ** 2) / 0.01)
    t = 0.6 * stripes + 0.4 * motif + 0.1 * _smooth_noise(rng, n, n, 16)
    return _palette(t / 1.1, (214, 206, 188), (236, 230, 214))


def _painting(rng: np.random.Generator, n: int) -> np.ndarray:
    """An abstract painting: soft colour blobs over a warm ground."""
    img = np.zeros((n, n, 3), np.float32)
    img[:] = rng.uniform(60, 200, 3)
    y, x = np.mgrid[0:n, 0:n].astype(np.float32) / n
    for _ in range(9):
        cx, cy, r = rng.random(), rng.random(), rng.uniform(0.08, 0.3)
        w = np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (r * r))[..., None]
        img = img * (1 - w) + rng.uniform(0, 255, 3) * w
    return np.clip(img, 0, 255).astype(np.uint8)


def _spines(rng: np.random.Generator, n: int) -> np.ndarray:
    """Light book-spine texture (tinted per book by its material colour): bands and marks."""
    img = np.full((n, n, 3), 225, np.float32)
    v = np.arange(n)[:, None].astype(np.float32) / n
    band = (np.abs(v - 0.15) < 0.03) | (np.abs(v - 0.85) < 0.03)
    img[np.broadcast_to(band, (n, n))] = 120
    marks = (rng.random((n, n)) < 0.25) & (np.abs(v - 0.5) < 0.2)
    img[marks] = 90
    return img.astype(np.uint8)


def _textures() -> tuple[TextureAsset, ...]:
    # A fixed generator: the room is one deterministic artefact, identical in every scene.
    rng = np.random.default_rng(20180612)
    return (
        TextureAsset("tex_floor", _wood(rng, 256, (95, 62, 35), (168, 120, 72), planks=4)),
        TextureAsset("tex_wood_light", _wood(rng, 256, (150, 112, 70), (215, 178, 128), 0)),
        TextureAsset("tex_wood_dark", _wood(rng, 256, (45, 28, 18), (95, 62, 40), 0)),
        TextureAsset("tex_sofa", _fabric(rng, 128, (92, 105, 120), weave=4)),
        TextureAsset("tex_fabric_warm", _fabric(rng, 128, (200, 190, 175), weave=3)),
        TextureAsset("tex_rug", _rug(256)),
        TextureAsset("tex_wallpaper", _wallpaper(rng, 256)),
        TextureAsset("tex_painting_a", _painting(rng, 128)),
        TextureAsset("tex_painting_b", _painting(rng, 128)),
        TextureAsset("tex_spines", _spines(rng, 64)),
    )


def _materials() -> tuple[MaterialDesc, ...]:
    m = MaterialDesc
    return (
        m("mat_floor", texture="tex_floor", texrepeat=(1.2, 1.2), texuniform=True, specular=0.25, nir_albedo=0.45),
        m("mat_wall", texture="tex_wallpaper", texrepeat=(1.5, 1.5), texuniform=True, specular=0.05, nir_albedo=0.85),
        m("mat_ceiling", rgba=(0.93, 0.93, 0.91, 1), specular=0.0, nir_albedo=0.9),
        m("mat_wood_light", texture="tex_wood_light", texrepeat=(2, 2), texuniform=True, nir_albedo=0.6),
        m("mat_wood_dark", texture="tex_wood_dark", texrepeat=(2, 2), texuniform=True, nir_albedo=0.35),
        m("mat_sofa", texture="tex_sofa", texrepeat=(4, 4), texuniform=True, specular=0.02, nir_albedo=0.55),
        m("mat_cushion_cream", texture="tex_fabric_warm", texrepeat=(3, 3), texuniform=True, specular=0.02, nir_albedo=0.75),
        m("mat_cushion_yellow", texture="tex_fabric_warm", rgba=(1.0, 0.86, 0.2, 1), texrepeat=(3, 3), texuniform=True, specular=0.02, nir_albedo=0.7),
        m("mat_cushion_blue", texture="tex_fabric_warm", rgba=(0.25, 0.4, 0.95, 1), texrepeat=(3, 3), texuniform=True, specular=0.02, nir_albedo=0.6),
        m("mat_rug", texture="tex_rug", specular=0.0, nir_albedo=0.5),
        m("mat_painting_a", texture="tex_painting_a", specular=0.2, nir_albedo=0.5),
        m("mat_painting_b", texture="tex_painting_b", specular=0.2, nir_albedo=0.5),
        m("mat_frame", rgba=(0.12, 0.1, 0.08, 1), nir_albedo=0.2),
        m("mat_tv_screen", rgba=(0.03, 0.03, 0.04, 1), specular=0.8, shininess=0.9, reflectance=0.05, nir_albedo=0.08),
        m("mat_black_plastic", rgba=(0.07, 0.07, 0.08, 1), specular=0.4, nir_albedo=0.12),
        m("mat_ceramic_white", rgba=(0.95, 0.95, 0.93, 1), specular=0.6, shininess=0.7, nir_albedo=0.9),
        m("mat_metal", rgba=(0.6, 0.6, 0.62, 1), specular=0.8, shininess=0.8, nir_albedo=0.5),
        m("mat_lampshade", rgba=(0.97, 0.92, 0.8, 1), specular=0.0, nir_albedo=0.85),
        m("mat_window", rgba=(0.8, 0.9, 1.0, 1), specular=0.9, shininess=0.9, nir_albedo=0.05),
        m("mat_leaf", rgba=(0.2, 0.5, 0.18, 1), specular=0.3, nir_albedo=0.7),
        m("mat_pot_green", rgba=(0.15, 0.55, 0.3, 1), specular=0.5, nir_albedo=0.5),
        m("mat_soil", rgba=(0.2, 0.13, 0.08, 1), specular=0.0, nir_albedo=0.2),
        m("mat_yellow_plastic", rgba=(0.98, 0.82, 0.1, 1), specular=0.5, nir_albedo=0.7),
        m("mat_red_plastic", rgba=(0.8, 0.06, 0.05, 1), specular=0.5, nir_albedo=0.55),
        *(
            m(f"mat_book_{i}", texture="tex_spines", rgba=c, specular=0.2, nir_albedo=0.5)
            for i, c in enumerate(_BOOK_COLOURS)
        ),
    )


_BOOK_COLOURS = (
    (0.85, 0.08, 0.08, 1), (0.1, 0.2, 0.6, 1), (0.95, 0.95, 0.9, 1), (0.1, 0.45, 0.2, 1),
    (0.9, 0.75, 0.15, 1), (0.45, 0.15, 0.35, 1), (0.15, 0.15, 0.15, 1), (0.9, 0.45, 0.1, 1),
)
"""Book colours: red, navy, white, green, yellow, plum, black, orange (RGBA)."""
