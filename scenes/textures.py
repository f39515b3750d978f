"""Procedural UV textures: noise, fabric, plush fur, wood, stripes, checks, printed marks.

Images are (H, W, 3) uint8 RGB, row 0 at the top. Texture coordinates follow OpenGL
(``scenes.meshes``): u = column / (W - 1), v = 1 - row / (H - 1), so a rectangle given in
(u0, v0, u1, v1) is painted with ``uv_rect``. Noise is periodic in both directions (made in
the Fourier domain), so it has no seam where a revolved surface closes. Every function that
draws random values takes a required ``rng``.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

Colour = Sequence[float]
"""An RGB colour in [0, 1]."""


def _u8(c: Colour) -> tuple[int, int, int]:
    return tuple(int(round(255 * float(x))) for x in c[:3])


def solid(shape: tuple[int, int], colour: Colour) -> np.ndarray:
    """(H, W, 3) image of one colour."""
    return np.broadcast_to(np.array(_u8(colour), np.uint8), (*shape, 3)).copy()


def uv_rect(shape: tuple[int, int], u0: float, v0: float, u1: float, v1: float
            ) -> tuple[slice, slice]:
    """(row slice, column slice) of the pixels covering UV rectangle [u0, u1] x [v0, v1]."""
    H, W = shape
    r0, r1 = int(round((1 - max(v0, v1)) * H)), int(round((1 - min(v0, v1)) * H))
    c0, c1 = int(round(min(u0, u1) * W)), int(round(max(u0, u1) * W))
    return slice(max(r0, 0), min(max(r1, r0 + 1), H)), slice(max(c0, 0), min(max(c1, c0 + 1), W))


def periodic_noise(shape: tuple[int, int], *, rng: np.random.Generator, beta: float = 2.0,
                   cutoff: float = 0.0) -> np.ndarray:
    """(H, W) float noise in [0, 1], periodic in rows and columns, power spectrum 1/f^beta
    (beta 2: cloudy, 0: white); frequencies below ``cutoff`` (cycles per image) removed."""
    H, W = shape
    if beta >= 2.0 and min(H, W) >= 128 and H % 4 == 0 and W % 4 == 0:
        # cloudy noise has almost no fine detail: make it at a quarter of the size and
        # enlarge it smoothly, wrapping round (tiled 3 x 3, the middle kept) to stay periodic
        small = periodic_noise((H // 4, W // 4), rng=rng, beta=beta, cutoff=cutoff / 4)
        big = cv2.resize(np.tile(small.astype(np.float32), (3, 3)), (3 * W, 3 * H),
                         interpolation=cv2.INTER_CUBIC)
        return np.clip(big[H:2 * H, W:2 * W], 0, 1).astype(np.float64)
    spec = np.fft.rfft2(rng.normal(size=shape))
    fy = np.fft.fftfreq(H)[:, None] * H
    fx = np.fft.rfftfreq(W)[None, :] * W
    f = np.hypot(fx, fy)
    gain = np.where(f > max(cutoff, 0.5), 1.0 / np.maximum(f, 1e-9) ** (beta / 2), 0.0)
    n = np.fft.irfft2(spec * gain, s=shape)
    # +-2.3 standard deviations (about the 1st and 99th percentiles of a Gaussian) to [0, 1]
    return np.clip(0.5 + (n - n.mean()) / max(4.6 * float(n.std()), 1e-12), 0, 1)


def modulate(img: np.ndarray, amount: np.ndarray, strength: float) -> np.ndarray:
    """``img`` brightened/darkened by ``strength`` * (amount - 0.5) * 2, amount (H, W) in [0, 1]."""
    f = (1.0 + strength * (2 * np.asarray(amount, np.float32) - 1))[..., None]
    return np.clip(img * f, 0, 255).astype(np.uint8)


def fabric(shape: tuple[int, int], colour: Colour, *, rng: np.random.Generator,
           threads: int = 96) -> np.ndarray:
    """Woven cloth: a fine over-under weave of ``threads`` per image and a cloudy tint."""
    H, W = shape
    xx, yy = np.arange(W)[None] / W, np.arange(H)[:, None] / H
    warp = 0.5 + 0.5 * np.sin(2 * np.pi * threads * xx)
    weft = 0.5 + 0.5 * np.sin(2 * np.pi * threads * yy)
    over = (np.floor(threads * xx) + np.floor(threads * yy)) % 2
    weave = np.where(over > 0, warp, weft)
    img = modulate(solid(shape, colour), weave, 0.12)
    return modulate(img, periodic_noise(shape, rng=rng, beta=2.5), 0.15)


def fur(shape: tuple[int, int], colour: Colour, *, rng: np.random.Generator,
        strand_px: int = 9) -> np.ndarray:
    """Plush fur: fine strands (white noise smeared along rows and columns by ``strand_px``
    pixels) over a cloudy variation of ``colour``."""
    fine = periodic_noise(shape, rng=rng, beta=0.0)
    k = max(int(strand_px) | 1, 3)
    strands = cv2.blur(np.tile(fine.astype(np.float32), (3, 3)), (3, k))[shape[0]:2 * shape[0],
                                                                         shape[1]:2 * shape[1]]
    strands = (strands - strands.min()) / max(float(np.ptp(strands)), 1e-6)
    img = modulate(solid(shape, colour), strands, 0.3)
    return modulate(img, periodic_noise(shape, rng=rng, beta=3.0), 0.07)


def wood(shape: tuple[int, int], colour: Colour, *, rng: np.random.Generator,
         rings: float = 14.0) -> np.ndarray:
    """Wood grain: growth rings along rows, wobbled by cloudy noise, plus fine fibres."""
    H, W = shape
    yy = np.mgrid[0:H, 0:W][0] / H
    wob = periodic_noise(shape, rng=rng, beta=3.0)
    grain = 0.5 + 0.5 * np.sin(2 * np.pi * (rings * yy + 2.5 * wob))
    img = modulate(solid(shape, colour), grain ** 3, 0.25)
    return modulate(img, periodic_noise(shape, rng=rng, beta=0.5), 0.08)


def stripes(shape: tuple[int, int], colours: Sequence[Colour], *, along_u: bool,
            n: int) -> np.ndarray:
    """``n`` equal bands cycling through ``colours``; bands follow u when ``along_u``
    (vertical stripes), else v (horizontal bands)."""
    H, W = shape
    k = (np.arange(W) * n // W) if along_u else (np.arange(H) * n // H)
    lut = np.array([_u8(c) for c in colours], np.uint8)[k % len(colours)]
    return np.broadcast_to(lut[None] if along_u else lut[:, None], (H, W, 3)).copy()


def checks(shape: tuple[int, int], colours: tuple[Colour, Colour], *, nu: int,
           nv: int) -> np.ndarray:
    """A checkerboard of ``nu`` x ``nv`` cells in two colours."""
    H, W = shape
    cell = ((np.arange(H)[:, None] * nv // H) + (np.arange(W)[None] * nu // W)) % 2
    return np.where(cell[..., None] > 0, np.array(_u8(colours[1]), np.uint8),
                    np.array(_u8(colours[0]), np.uint8))


def fill(img: np.ndarray, rect_uv: tuple[float, float, float, float], colour: Colour) -> None:
    """Paint UV rectangle ``rect_uv`` (u0, v0, u1, v1) of ``img`` in place."""
    rows, cols = uv_rect(img.shape[:2], *rect_uv)
    img[rows, cols] = _u8(colour)


def disc(img: np.ndarray, centre_uv: tuple[float, float], radius_px: float,
         colour: Colour, *, axes_ratio: float = 1.0, arc_deg: tuple[float, float] = (0, 360)
         ) -> None:
    """Paint a filled (elliptical when ``axes_ratio`` != 1) disc in place, anti-aliased;
    ``arc_deg`` limits it to a sector (image angles: 0 right, 90 down)."""
    H, W = img.shape[:2]
    c = (int(round(centre_uv[0] * (W - 1))), int(round((1 - centre_uv[1]) * (H - 1))))
    cv2.ellipse(img, c, (max(int(radius_px), 1), max(int(radius_px * axes_ratio), 1)), 0,
                arc_deg[0], arc_deg[1], _u8(colour), -1, cv2.LINE_AA)


def text(img: np.ndarray, words: str, origin_uv: tuple[float, float], height_px: float,
         colour: Colour, *, thickness: int = 2, width_px: float | None = None) -> None:
    """Write ``words`` in place, baseline-left at ``origin_uv``, capital height about
    ``height_px`` (squeezed or stretched to ``width_px`` when given)."""
    H, W = img.shape[:2]
    font = cv2.FONT_HERSHEY_DUPLEX
    scale = height_px / 22.0
    (tw, th), base = cv2.getTextSize(words, font, scale, thickness)
    canvas = np.zeros((th + base + 2 * thickness, tw + 2 * thickness), np.uint8)
    cv2.putText(canvas, words, (thickness, th + thickness), font, scale, 255, thickness,
                cv2.LINE_AA)
    if width_px is not None:
        canvas = cv2.resize(canvas, (max(int(width_px), 1), canvas.shape[0]),
                            interpolation=cv2.INTER_AREA)
    x0 = int(round(origin_uv[0] * (W - 1)))
    y0 = int(round((1 - origin_uv[1]) * (H - 1))) - th - thickness
    ys, xs = slice(max(y0, 0), min(y0 + canvas.shape[0], H)), slice(max(x0, 0),
                                                                     min(x0 + canvas.shape[1], W))
    a = canvas[ys.start - y0:ys.stop - y0, xs.start - x0:xs.stop - x0, None] / 255.0
    img[ys, xs] = (img[ys, xs] * (1 - a) + np.array(_u8(colour)) * a).astype(np.uint8)


def random_words(rng: np.random.Generator, n_words: int, *, min_len: int = 2,
                 max_len: int = 7) -> str:
    """``n_words`` pronounceable-looking capitalised nonsense words (printed small print)."""
    cons, vows = "BCDFGHKLMNPRSTVZ", "AEIOU"
    words = []
    for _ in range(n_words):
        n = int(rng.integers(min_len, max_len + 1))
        words.append("".join((cons if i % 2 == 0 else vows)[int(rng.integers(0, 16 if i % 2 == 0
                                                                             else 5))]
                             for i in range(n)))
    return " ".join(words)


def small_print(img: np.ndarray, rect_uv: tuple[float, float, float, float], colour: Colour,
                *, rng: np.random.Generator, line_px: float = 9.0) -> None:
    """Fill ``rect_uv`` with lines of small nonsense text (ingredients, instructions)."""
    H, W = img.shape[:2]
    rows, cols = uv_rect((H, W), *rect_uv)
    width = cols.stop - cols.start
    n_lines = max(int((rows.stop - rows.start) // (line_px * 1.6)), 1)
    for i in range(n_lines):
        v = 1 - (rows.start + (i + 1) * line_px * 1.6) / H
        words = random_words(rng, 8)
        frac = 1.0 if i < n_lines - 1 else float(rng.uniform(0.3, 0.8))
        text(img, words, (cols.start / W, v), line_px, colour, thickness=1,
             width_px=width * frac)


def barcode(img: np.ndarray, rect_uv: tuple[float, float, float, float], *,
            rng: np.random.Generator) -> None:
    """A white patch with black bars of random widths, in place."""
    fill(img, rect_uv, (1, 1, 1))
    rows, cols = uv_rect(img.shape[:2], *rect_uv)
    w = cols.stop - cols.start
    bars = rng.integers(0, 2, max(w // 2, 1)).repeat(2)[:w]
    bars[: max(w // 12, 1)] = 0
    bars[-max(w // 12, 1):] = 0
    img[rows.start + 2:rows.stop - 2, cols][:, bars > 0] = 0
