"""Printed boxes and box-like things: cereal box, tea box, book, tissue box, TV remote.

Each is one ``rounded_box`` whose four sides wrap along u (``box_side_u``) and whose top and
bottom faces map into bands at the top and bottom of the texture (``cap_band``).
"""

from __future__ import annotations

import numpy as np
from pfmf.scenes import textures as tx
from pfmf.scenes.meshes import TriMesh, blob, box_side_u, rounded_box
from pfmf.scenes.objects.common import Design, Part, covering_ellipsoid, material, prim


def _box(size: tuple[float, float, float], radius: float, bevel: float, band: float
         ) -> tuple[TriMesh, dict[str, tuple[float, float, float, float]]]:
    """The box standing on z = 0 and the UV rectangle of each face: ``+x``, ``+y``, ``-x``,
    ``-y`` (sides, upright), ``top``, ``bottom``."""
    radius = min(max(radius, 1.05 * bevel + 1e-4), 0.5 * min(size[:2]))  # as rounded_box
    mesh = rounded_box(size, corner_radius=radius, bevel=bevel, cap_band=band)
    rects = {k: (u0, band, u1, 1 - band) for k, (u0, u1) in box_side_u(size, radius).items()}
    rects["top"] = (0.0, 1 - band, 1.0, 1.0)
    rects["bottom"] = (0.0, 0.0, 1.0, band)
    return mesh.transformed(t=(0, 0, 0.5 * size[2])), rects


def _sub(rect: tuple[float, float, float, float], a: float, b: float, c: float, d: float
         ) -> tuple[float, float, float, float]:
    """The part (a..c across, b..d up, fractions) of UV rectangle ``rect``."""
    u0, v0, u1, v1 = rect
    return (u0 + a * (u1 - u0), v0 + b * (v1 - v0), u0 + c * (u1 - u0), v0 + d * (v1 - v0))


def _title(img: np.ndarray, rect, words: str, colour, *, at: float, height: float) -> None:
    """Write ``words`` centred across ``rect`` at fraction ``at`` of its height."""
    W = img.shape[1]
    u0, v0, u1, v1 = rect
    width = (u1 - u0) * W * 0.86
    tx.text(img, words, (u0 + 0.07 * (u1 - u0), v0 + at * (v1 - v0)), height, colour,
            thickness=max(int(height // 9), 1), width_px=width)


def cereal_box(rng: np.random.Generator) -> Design:
    """A 375 g cereal box, orange front with title, bowl picture and badge; 28 cm tall."""
    size = (0.19, 0.07, 0.28)
    mesh, r = _box(size, 0.002, 0.0015, 0.08)
    img = tx.solid((512, 512), (0.98, 0.62, 0.08))
    img[:] = tx.modulate(img, tx.periodic_noise((512, 512), rng=rng, beta=2.0), 0.08)
    for face in ("-y", "+y"):
        f = r[face]
        tx.fill(img, _sub(f, 0, 0.78, 1, 0.97), (0.8, 0.1, 0.1))
        _title(img, _sub(f, 0, 0.78, 1, 0.97), "CRUNCHOS", (1, 0.95, 0.3), at=0.25,
               height=38)
        u, v = 0.5 * (f[0] + f[2]), f[1] + 0.3 * (f[3] - f[1])
        tx.disc(img, (u, v), 78, (0.15, 0.35, 0.8), axes_ratio=0.75, arc_deg=(0, 180))
        tx.disc(img, (u, v), 78, (0.97, 0.97, 0.95), axes_ratio=0.22)  # milk in the bowl
        for _ in range(70):  # a heap of flakes
            a = rng.uniform(np.pi * 0.05, np.pi * 0.95)
            rad = rng.uniform(0, 1) ** 0.5
            du, dv = 0.11 * rad * np.cos(a), 0.07 * rad * np.sin(a)
            shade = rng.uniform(0.8, 1.0)
            tx.disc(img, (u + du, v + dv), rng.uniform(7, 11),
                    (0.9 * shade, 0.62 * shade, 0.22 * shade), axes_ratio=0.6)
        tx.disc(img, (f[2] - 0.065, f[1] + 0.66 * (f[3] - f[1])), 22, (0.2, 0.6, 0.2))
        tx.text(img, "NEW", (f[2] - 0.09, f[1] + 0.645 * (f[3] - f[1])), 11, (1, 1, 1))
    tx.fill(img, _sub(r["+y"], 0.08, 0.05, 0.92, 0.2), (1, 1, 1))
    tx.small_print(img, _sub(r["+y"], 0.1, 0.06, 0.9, 0.19), (0.2, 0.2, 0.2), rng=rng,
                   line_px=6)
    for face in ("+x", "-x"):
        tx.fill(img, _sub(r[face], 0.08, 0.1, 0.92, 0.7), (1, 1, 1))
        tx.small_print(img, _sub(r[face], 0.1, 0.12, 0.9, 0.68), (0.1, 0.1, 0.1), rng=rng,
                       line_px=6)
    tx.barcode(img, _sub(r["+x"], 0.15, 0.76, 0.85, 0.86), rng=rng)
    col = (prim("box", "box", tuple(0.5 * s for s in size), (0, 0, 0.5 * size[2])),)
    return Design(tags=("colourful", "textured"), parts=(Part("box", mesh, "card"),),
                  materials=(material("card", (1, 1, 1), nir=0.6, texture="print",
                                      specular=0.15, shininess=0.2),),
                  textures={"print": img}, collision=col, mass_kg=0.45)


def tea_box(rng: np.random.Generator) -> Design:
    """A box of 20 tea bags: deep red with gold border and lettering, green leaves; 14 cm."""
    size = (0.14, 0.075, 0.07)
    mesh, r = _box(size, 0.002, 0.0015, 0.25)
    red, gold = (0.72, 0.06, 0.08), (0.95, 0.78, 0.3)
    img = tx.solid((256, 512), red)
    for face in ("-y", "+y"):
        f = r[face]
        tx.fill(img, _sub(f, 0.04, 0.06, 0.96, 0.94), gold)
        tx.fill(img, _sub(f, 0.07, 0.11, 0.93, 0.89), red)
        _title(img, _sub(f, 0.1, 0.45, 0.9, 0.85), "ROYAL TEA", gold, at=0.3, height=30)
        for k in range(5):
            tx.disc(img, (f[0] + (0.2 + 0.15 * k) * (f[2] - f[0]), f[1] + 0.3 * (f[3] - f[1])),
                    7, (0.15, 0.55, 0.2), axes_ratio=0.5)
    for face in ("+x", "-x"):
        tx.small_print(img, _sub(r[face], 0.1, 0.1, 0.9, 0.9), gold, rng=rng, line_px=6)
    tx.fill(img, _sub(r["top"], 0.1, 0.3, 0.9, 0.7), gold)
    tx.text(img, "ROYAL TEA", (0.3, r["top"][1] + 0.4 * (r["top"][3] - r["top"][1])), 14, red)
    col = (prim("box", "box", tuple(0.5 * s for s in size), (0, 0, 0.5 * size[2])),)
    return Design(tags=("colourful", "textured", "similar_colour_pair:soda_can"),
                  parts=(Part("box", mesh, "card"),),
                  materials=(material("card", (1, 1, 1), nir=0.5, texture="print",
                                      specular=0.3, shininess=0.4),),
                  textures={"print": img}, collision=col, mass_kg=0.1)


def book(rng: np.random.Generator) -> Design:
    """A hardback novel lying flat: navy cover with a picture and gold title, cream page
    edges, lettered spine; 15 x 22 x 3 cm."""
    size = (0.15, 0.22, 0.03)
    mesh, r = _box(size, 0.002, 0.0015, 0.42)
    navy, gold, cream = (0.1, 0.14, 0.35), (0.92, 0.78, 0.35), (0.93, 0.9, 0.8)
    img = tx.solid((512, 512), navy)
    img[:] = tx.fabric((512, 512), navy, rng=rng, threads=160)
    top = r["top"]
    pic = _sub(top, 0.15, 0.25, 0.85, 0.7)
    rows, cols = tx.uv_rect(img.shape[:2], *pic)
    n = tx.periodic_noise((rows.stop - rows.start, cols.stop - cols.start), rng=rng, beta=2.5)
    img[rows, cols] = (np.stack([0.3 + 0.6 * n, 0.5 + 0.3 * n[::-1], 0.7 - 0.4 * n], -1)
                       * 255).astype(np.uint8)
    _title(img, _sub(top, 0.1, 0.75, 0.9, 0.95), "THE SILENT SEA", gold, at=0.3, height=24)
    _title(img, _sub(top, 0.25, 0.05, 0.75, 0.2), "A. MARLOW", gold, at=0.3, height=14)
    tx.small_print(img, _sub(r["bottom"], 0.15, 0.2, 0.85, 0.8), gold, rng=rng, line_px=6)
    for face in ("+x", "+y", "-y"):
        rows, cols = tx.uv_rect(img.shape[:2], *r[face])
        pages = 0.85 + 0.15 * np.sin(np.linspace(0, 60 * np.pi, rows.stop - rows.start))
        img[rows, cols] = (np.array(cream)[None, None] * pages[:, None, None] * 255).astype(
            np.uint8)
    _title(img, _sub(r["-x"], 0.1, 0.1, 0.9, 0.9), "THE SILENT SEA", gold, at=0.25, height=18)
    col = (prim("box", "box", tuple(0.5 * s for s in size), (0, 0, 0.5 * size[2])),)
    return Design(tags=("colourful", "textured"), parts=(Part("book", mesh, "cover"),),
                  materials=(material("cover", (1, 1, 1), nir=0.35, texture="cover",
                                      specular=0.2, shininess=0.3),),
                  textures={"cover": img}, collision=col, mass_kg=0.55)


def tissue_box(rng: np.random.Generator) -> Design:
    """A box of paper tissues with a floral print, an oval opening and a tissue sticking
    out; 24 x 12 x 9.5 cm plus the tissue."""
    size = (0.24, 0.12, 0.095)
    mesh, r = _box(size, 0.003, 0.002, 0.3)
    img = tx.solid((512, 512), (0.45, 0.8, 0.7))
    petals = ((0.95, 0.5, 0.6), (0.98, 0.85, 0.4), (0.7, 0.55, 0.9))
    for _ in range(140):
        u, v = rng.uniform(0, 1, 2)
        c = petals[int(rng.integers(0, 3))]
        for j in range(5):
            a = 2 * np.pi * j / 5
            tx.disc(img, (u + 0.012 * np.cos(a), v + 0.012 * np.sin(a)), 5, c)
        tx.disc(img, (u, v), 3, (0.98, 0.95, 0.7))
    top = r["top"]
    tx.disc(img, (0.5, 0.5 * (top[1] + top[3])), 120, (0.25, 0.3, 0.3), axes_ratio=0.33)
    tissue = blob((0.05, 0.012, 0.035), rng=rng, amplitude=0.12).transformed(
        t=(0, 0, size[2] + 0.012))
    paper = tx.fabric((128, 128), (0.97, 0.97, 0.97), rng=rng, threads=40)
    col = (prim("box", "box", tuple(0.5 * s for s in size), (0, 0, 0.5 * size[2])),
           covering_ellipsoid("tissue", tissue.vertices, (0, 0, size[2] + 0.012),
                              (0.05, 0.012, 0.035)))
    return Design(tags=("colourful", "textured"),
                  parts=(Part("box", mesh, "card"), Part("tissue", tissue, "paper")),
                  materials=(material("card", (1, 1, 1), nir=0.65, texture="print",
                                      specular=0.15, shininess=0.2),
                             material("paper", (1, 1, 1), nir=0.85, texture="paper",
                                      specular=0.05, shininess=0.1)),
                  textures={"print": img, "paper": paper}, collision=col, mass_kg=0.25)


def tv_remote(rng: np.random.Generator) -> Design:
    """A black TV remote control with grey buttons, a red power key and a coloured row;
    5 x 18 x 2.2 cm."""
    size = (0.05, 0.18, 0.022)
    mesh, r = _box(size, 0.015, 0.007, 0.4)
    img = tx.solid((512, 256), (0.09, 0.09, 0.1))
    img[:] = tx.modulate(img, tx.periodic_noise((512, 256), rng=rng, beta=1.0), 0.15)
    top = r["top"]
    grey = (0.42, 0.42, 0.45)

    def at(a: float, b: float) -> tuple[float, float]:
        return (top[0] + a * (top[2] - top[0]), top[1] + b * (top[3] - top[1]))

    tx.disc(img, at(0.72, 0.9), 11, (0.85, 0.1, 0.1))
    for k, c in enumerate(((0.8, 0.1, 0.1), (0.1, 0.7, 0.2), (0.9, 0.8, 0.1), (0.1, 0.3, 0.8))):
        tx.disc(img, at(0.24 + 0.17 * k, 0.78), 7, c, axes_ratio=0.6)
    tx.disc(img, at(0.5, 0.62), 34, grey, axes_ratio=0.55)
    tx.disc(img, at(0.5, 0.62), 14, (0.2, 0.2, 0.22), axes_ratio=1.0)
    for i in range(4):
        for j in range(3):
            tx.disc(img, at(0.25 + 0.25 * j, 0.42 - 0.085 * i), 9, grey, axes_ratio=0.6)
    tx.text(img, "VISTA", at(0.3, 0.08), 10, (0.6, 0.6, 0.6), thickness=1)
    col = (prim("box", "box", tuple(0.5 * s for s in size), (0, 0, 0.5 * size[2])),)
    return Design(tags=("dark", "similar_colour_pair:coffee_mug"),
                  parts=(Part("body", mesh, "plastic"),),
                  materials=(material("plastic", (1, 1, 1), nir=0.08, texture="keys",
                                      specular=0.3, shininess=0.4),),
                  textures={"keys": img}, collision=col, mass_kg=0.12)
