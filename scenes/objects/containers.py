"""Open ceramic containers: white dish, white cup, coffee mug, bowl, teapot.

Thin walls are revolved closed shell profiles (outer surface, rounded rim, inner surface);
handles and spouts are tubes whose ends sink into the wall. Collision: a base disc and a
ring of tilted boxes for each wall (MuJoCo would collide the mesh as its solid hull).
"""

from __future__ import annotations

import numpy as np
from pfmf.scenes import textures as tx
from pfmf.scenes.description import GeomDesc
from pfmf.scenes.meshes import revolve, tube
from pfmf.scenes.objects.common import (
    Design,
    Part,
    material,
    prim,
    shell_profile,
    shell_walls,
    tube_capsules,
)

_WHITE = (0.93, 0.93, 0.91)


def _arc(centre: tuple[float, float], radii: tuple[float, float], a0: float, a1: float,
         n: int) -> np.ndarray:
    """(n, 3) points of an elliptic arc in the x-z plane, angles from +x towards +z."""
    a = np.linspace(a0, a1, n)
    return np.column_stack([centre[0] + radii[0] * np.cos(a), np.zeros(n),
                            centre[1] + radii[1] * np.sin(a)])


def white_dish(rng: np.random.Generator) -> Design:
    """A plain white dinner plate, 24 cm across."""
    outer = np.array([[0.0, 0.004], [0.05, 0.004], [0.056, 0.0015], [0.06, 0.0], [0.066, 0.0],
                      [0.072, 0.003], [0.085, 0.009], [0.1, 0.015], [0.112, 0.019],
                      [0.12, 0.021]])
    body = revolve(shell_profile(outer, 0.0045), segments=64)
    col = (prim("base", "cylinder", (0.066, 0.003), (0, 0, 0.003)),
           *shell_walls("rim", outer[[4, 6, 7, 9]], 0.0055, n=16))
    return Design(tags=("textureless", "white", "concave", "similar_colour_pair:white_cup"),
                  parts=(Part("body", body, "glaze"),),
                  materials=(material("glaze", _WHITE, nir=0.85, specular=0.6,
                                      shininess=0.7),),
                  textures={}, collision=col, mass_kg=0.45)


def white_cup(rng: np.random.Generator) -> Design:
    """A plain white handle-less porcelain cup, 8 cm across the rim, 9.5 cm tall."""
    outer = np.array([[0.0, 0.0], [0.026, 0.0], [0.029, 0.002], [0.0305, 0.01],
                      [0.035, 0.05], [0.0395, 0.095]])
    body = revolve(shell_profile(outer, 0.0032), segments=48)
    col = (prim("base", "cylinder", (0.0305, 0.004), (0, 0, 0.004)),
           *shell_walls("wall", outer[[3, 4, 5]], 0.0037, n=12))
    return Design(tags=("textureless", "white", "concave", "similar_colour_pair:white_dish"),
                  parts=(Part("body", body, "glaze"),),
                  materials=(material("glaze", _WHITE, nir=0.85, specular=0.6,
                                      shininess=0.7),),
                  textures={}, collision=col, mass_kg=0.2)


def coffee_mug(rng: np.random.Generator) -> Design:
    """A black stoneware mug with a handle, 8.2 cm across, 9.6 cm tall."""
    outer = np.array([[0.0, 0.0], [0.037, 0.0], [0.0405, 0.003], [0.041, 0.01],
                      [0.041, 0.096]])
    body = revolve(shell_profile(outer, 0.0042), segments=48)
    handle_path = _arc((0.0405, 0.05), (0.03, 0.03), np.pi / 2 * 0.95, -np.pi / 2 * 0.95, 20)
    handle = tube(handle_path, 0.0058, segments=12)
    glaze = tx.modulate(tx.solid((64, 64), (0.12, 0.12, 0.13)),
                        tx.periodic_noise((64, 64), rng=rng, beta=2.0), 0.2)
    col = (prim("base", "cylinder", (0.041, 0.004), (0, 0, 0.004)),
           *shell_walls("wall", np.array([[0.041, 0.004], [0.041, 0.096]]), 0.0045, n=12),
           *tube_capsules("handle", handle_path[2:-2], 0.0058, n=4))
    mat = material("glaze", (1, 1, 1), nir=0.07, texture="glaze", specular=0.5, shininess=0.6)
    return Design(tags=("dark", "concave", "similar_colour_pair:tv_remote"),
                  parts=(Part("body", body, "glaze"), Part("handle", handle, "glaze")),
                  materials=(mat,), textures={"glaze": glaze}, collision=col, mass_kg=0.35)


def bowl(rng: np.random.Generator) -> Design:
    """A teal cereal bowl with a brushed glaze and a cream band, 15 cm across, 7 cm tall."""
    a = np.linspace(-np.pi / 2, -0.05, 9)
    wall = np.column_stack([0.036 + 0.04 * np.cos(a) * 0.95, 0.066 + 0.062 * np.sin(a)])
    outer = np.vstack([[0.0, 0.004], [0.032, 0.004], [0.034, 0.0], [0.04, 0.0], wall[2:]])
    prof = shell_profile(outer, 0.0045)
    body = revolve(prof, segments=56)
    shape = (256, 256)
    img = tx.modulate(tx.solid(shape, (0.1, 0.55, 0.55)),
                      tx.periodic_noise(shape, rng=rng, beta=1.0), 0.18)
    # the outside is the first half of the profile's arc length, the inside the second
    tx.fill(img, (0, 0.41, 1, 0.44), (0.95, 0.92, 0.8))
    tx.fill(img, (0, 0.56, 1, 0.58), (0.95, 0.92, 0.8))
    for k in range(24):
        tx.disc(img, ((k + 0.5) / 24, 0.35), 3.5, (0.95, 0.92, 0.8))
    col = (prim("base", "cylinder", (0.04, 0.003), (0, 0, 0.003)),
           *shell_walls("wall", outer[[3, 5, 7, 9, 10]], 0.0055, n=14))
    mat = material("glaze", (1, 1, 1), nir=0.55, texture="glaze", specular=0.5, shininess=0.6)
    return Design(tags=("colourful", "textured", "concave"),
                  parts=(Part("body", body, "glaze"),), materials=(mat,),
                  textures={"glaze": img}, collision=col, mass_kg=0.3)


def teapot(rng: np.random.Generator) -> Design:
    """A blue-and-white porcelain teapot with lid, spout and handle, 21 cm wide."""
    prof = np.array([[0.0, 0.0], [0.045, 0.0], [0.052, 0.004], [0.064, 0.022],
                     [0.07, 0.048], [0.066, 0.072], [0.055, 0.09], [0.042, 0.1],
                     [0.043, 0.103], [0.036, 0.112], [0.022, 0.12], [0.009, 0.122],
                     [0.008, 0.126], [0.011, 0.132], [0.008, 0.138], [0.0, 0.139]])
    body = revolve(prof, segments=48)
    s = np.linspace(0, 1, 16)
    spout_path = np.column_stack([0.05 + 0.065 * s, np.zeros(16),
                                  0.03 + 0.02 * s + 0.055 * s ** 2])
    spout = tube(spout_path, 0.016 - 0.009 * s, segments=14)
    handle_path = _arc((-0.055, 0.058), (0.035, 0.034), np.pi / 2 * 0.9, 3 * np.pi / 2 * 1.03,
                       20)[::-1]
    handle = tube(handle_path, 0.0065, segments=12)
    shape = (256, 512)
    img = tx.solid(shape, (0.95, 0.95, 0.97))
    blue = (0.12, 0.22, 0.6)
    for k in range(12):  # a ring of flowers round the belly
        u = (k + 0.5) / 12
        for j in range(6):
            ang = 2 * np.pi * j / 6
            tx.disc(img, (u + 0.018 * np.cos(ang), 0.4 + 0.04 * np.sin(ang)), 8, blue)
        tx.disc(img, (u, 0.4), 5, (0.95, 0.95, 0.97))
    tx.fill(img, (0, 0.55, 1, 0.57), blue)
    tx.fill(img, (0, 0.2, 1, 0.215), blue)
    tx.fill(img, (0, 0.88, 1, 1.0), blue)
    plain = material("porcelain", (0.95, 0.95, 0.97), nir=0.8, specular=0.6, shininess=0.7)
    mat = material("painted", (1, 1, 1), nir=0.75, texture="painted", specular=0.6,
                   shininess=0.7)
    col = (GeomDesc(name="body", type="mesh", mesh="body", visual=False),  # convex hull
           *tube_capsules("spout", spout_path[3:], 0.016 - 0.009 * s[3:], n=3),
           *tube_capsules("handle", handle_path[2:-2], 0.0065, n=4))
    return Design(tags=("white", "textured"),
                  parts=(Part("body", body, "painted"), Part("spout", spout, "porcelain"),
                         Part("handle", handle, "porcelain")),
                  materials=(mat, plain), textures={"painted": img}, collision=col,
                  mass_kg=0.7)
