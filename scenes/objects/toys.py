"""Toys: yellow plush bear, rubber duck, toy car, beach ball.

Soft and organic shapes are overlapping closed blobs and ellipsoids (each one watertight);
the car is lofted rounded rectangles with revolved wheels.
"""

from __future__ import annotations

import numpy as np
from pfmf.scenes import textures as tx
from pfmf.scenes.description import GeomDesc
from pfmf.scenes.meshes import (
    TriMesh,
    blob,
    box_side_u,
    ellipsoid,
    loft,
    revolve,
    rotation,
    rounded_box,
    rounded_rect,
)
from pfmf.scenes.objects.common import Design, Part, material, prim, quat_axis

_YELLOW = (0.96, 0.78, 0.12)


def hull(part: str) -> GeomDesc:
    """Hidden collision geom: the convex hull of visual part ``part`` (MuJoCo's mesh
    collision)."""
    return GeomDesc(name=part, type="mesh", mesh=part, visual=False)


def yellow_plush(rng: np.random.Generator) -> Design:
    """A sitting yellow teddy bear in plush fur, facing +x; about 23 cm tall. Each blob
    collides as its own convex hull: faceted, so the bear comes to rest instead of rocking
    on a single contact point as smooth ellipsoids do."""
    parts, col = [], []

    def soft(name, radii, pos, amp=0.04, R=None, mat="fur"):
        """A fur blob part and the ellipsoid that just contains it (its collision)."""
        m = blob(radii, rng=rng, amplitude=amp, segments=28, rings=14).transformed(R=R, t=pos)
        parts.append(Part(name, m, mat))
        col.append(hull(name))

    soft("body", (0.052, 0.058, 0.068), (0, 0, 0.07))
    soft("head", (0.05, 0.052, 0.047), (0.008, 0, 0.168), 0.03)
    soft("muzzle", (0.022, 0.026, 0.018), (0.05, 0, 0.158), 0.02, mat="muzzle")
    for s in (-1, 1):
        side = "lr"[s > 0]
        soft(f"ear{side}", (0.012, 0.02, 0.019), (0.0, s * 0.038, 0.208), 0.02)
        soft(f"arm{side}", (0.02, 0.019, 0.045), (0.022, s * 0.058, 0.085), 0.03,
             rotation((1, 0, 0), s * 0.35))
        soft(f"leg{side}", (0.045, 0.024, 0.023), (0.04, s * 0.034, 0.023), 0.03)
        parts.append(Part(f"eye{side}", ellipsoid((0.006, 0.006, 0.006), segments=12, rings=6)
                          .transformed(t=(0.049, s * 0.019, 0.182)), "button"))
    parts.append(Part("nose", ellipsoid((0.007, 0.01, 0.006), segments=12, rings=6)
                      .transformed(t=(0.071, 0, 0.163)), "button"))
    col.append(hull("nose"))
    fur = tx.fur((256, 256), _YELLOW, rng=rng)
    pale = tx.fur((128, 128), (0.98, 0.9, 0.6), rng=rng)
    return Design(
        tags=("plush", "colourful", "textured", "similar_colour_pair:rubber_duck"),
        parts=tuple(parts),
        materials=(material("fur", (1, 1, 1), nir=0.65, texture="fur", specular=0.02,
                            shininess=0.05),
                   material("muzzle", (1, 1, 1), nir=0.7, texture="muzzle", specular=0.02,
                            shininess=0.05),
                   material("button", (0.05, 0.04, 0.04), nir=0.05, specular=0.8,
                            shininess=0.9)),
        textures={"fur": fur, "muzzle": pale}, collision=tuple(col), mass_kg=0.2)


def rubber_duck(rng: np.random.Generator) -> Design:
    """A yellow rubber duck with an orange beak, facing +x; about 11 cm long."""
    body = blob((0.055, 0.043, 0.033), rng=rng, amplitude=0.03).transformed(t=(0, 0, 0.033))
    flat = body.vertices.copy()
    flat[:, 2] = np.maximum(flat[:, 2], 0.006)  # a flat bottom, so it sits instead of rocking
    body = TriMesh(flat, body.faces, body.texcoords)
    R_tail, R_beak = rotation((0, 1, 0), 0.6), rotation((0, 1, 0), -0.15)
    tail = ellipsoid((0.02, 0.018, 0.014)).transformed(R=R_tail, t=(-0.047, 0, 0.045))
    head = ellipsoid((0.029, 0.027, 0.028)).transformed(t=(0.027, 0, 0.078))
    beak = ellipsoid((0.02, 0.014, 0.006)).transformed(R=R_beak, t=(0.054, 0, 0.072))
    eyes = [ellipsoid((0.0045,) * 3, segments=12, rings=6).transformed(
        t=(0.048, s * 0.013, 0.088)) for s in (-1, 1)]
    col = tuple(hull(p) for p in ("body", "tail", "head", "beak"))  # faceted: no rocking
    return Design(
        tags=("colourful", "similar_colour_pair:yellow_plush"),
        parts=(Part("body", body, "rubber"), Part("tail", tail, "rubber"),
               Part("head", head, "rubber"), Part("beak", beak, "beak"),
               Part("eyel", eyes[0], "eye"), Part("eyer", eyes[1], "eye")),
        materials=(material("rubber", (0.98, 0.82, 0.08), nir=0.7, specular=0.5,
                            shininess=0.6),
                   material("beak", (0.98, 0.45, 0.05), nir=0.6, specular=0.5, shininess=0.6),
                   material("eye", (0.03, 0.03, 0.03), nir=0.05, specular=0.8, shininess=0.9)),
        textures={}, collision=col, mass_kg=0.05)


def toy_car(rng: np.random.Generator) -> Design:
    """A red die-cast toy car with a tinted glass cabin and black wheels, facing +x; 12 cm."""
    body = rounded_box((0.12, 0.052, 0.022), corner_radius=0.012, bevel=0.006,
                       cap_band=0.3).transformed(t=(0, 0, 0.0215))
    z = np.linspace(0.03, 0.048, 5)
    hx = np.linspace(0.034, 0.022, 5)
    hy = np.linspace(0.024, 0.019, 5)
    rings = np.stack([np.column_stack([rounded_rect(a, b, 0.006) + (-0.008, 0),
                                       np.full(20, h)]) for a, b, h in zip(hx, hy, z,
                                                                             strict=True)])
    cabin = loft(rings, v=np.linspace(0, 1, 5))
    wheel_prof = np.array([[0.0, -0.006], [0.011, -0.006], [0.0125, -0.0045],
                           [0.0125, 0.0045], [0.011, 0.006], [0.0, 0.006]])
    wheel = revolve(wheel_prof, segments=24).transformed(R=rotation((1, 0, 0), -np.pi / 2))
    parts = [Part("body", body, "paint"), Part("cabin", cabin, "glass")]
    for i, (x, y) in enumerate(((0.036, 0.024), (0.036, -0.024), (-0.038, 0.024),
                                (-0.038, -0.024))):
        parts.append(Part(f"wheel{i}", wheel.transformed(t=(x, y, 0.0125)), "tyre"))
    paint = tx.solid((256, 512), (0.85, 0.08, 0.06))
    tx.fill(paint, (0.0, 0.78, 1.0, 0.82), (1, 1, 1))  # racing stripes over the bonnet
    tx.fill(paint, (0.0, 0.86, 1.0, 0.9), (1, 1, 1))
    sides = box_side_u((0.12, 0.052), 0.012)
    perimeter = 2 * (0.12 + 0.052) - 8 * 0.012 + 2 * np.pi * 0.012
    tall = (256 * 0.4 / 0.022) / (512 / perimeter)  # texels per metre, v over u, on the sides
    for u in (0.5 * sum(sides["+y"]), 0.5 * sum(sides["-y"])):  # roundels on the doors
        tx.disc(paint, (u, 0.5), 9, (1, 1, 1), axes_ratio=tall)
        tx.disc(paint, (u, 0.5), 5, (0.1, 0.1, 0.1), axes_ratio=tall)
    for frac in (0.22, 0.78):  # headlights on the front (+x), tail lights at the back
        u0, u1 = sides["+x"]
        tx.disc(paint, (u0 + frac * (u1 - u0), 0.56), 4, (1.0, 0.95, 0.6), axes_ratio=tall)
        u0, u1 = sides["-x"]
        tx.disc(paint, (u0 + frac * (u1 - u0), 0.56), 4, (0.95, 0.55, 0.1),
                axes_ratio=0.6 * tall)
    tx.fill(paint, (sides["+x"][0], 0.36, sides["+x"][1], 0.42), (0.75, 0.75, 0.78))  # bumper
    glass = tx.solid((64, 64), (0.12, 0.18, 0.25))
    tx.fill(glass, (0, 0.0, 1, 0.2), (0.85, 0.08, 0.06))
    tx.fill(glass, (0, 0.85, 1, 1.0), (0.85, 0.08, 0.06))
    col = (prim("body", "box", (0.06, 0.026, 0.011), (0, 0, 0.0215)),
           prim("cabin", "box", (0.033, 0.023, 0.009), (-0.008, 0, 0.039)),
           *(prim(f"wheel{i}", "cylinder", (0.0125, 0.006), (x, y, 0.0125),
                  quat_axis((1, 0, 0), np.pi / 2))
             for i, (x, y) in enumerate(((0.036, 0.024), (0.036, -0.024), (-0.038, 0.024),
                                         (-0.038, -0.024)))))
    return Design(
        tags=("colourful",),
        parts=tuple(parts),
        materials=(material("paint", (1, 1, 1), nir=0.45, texture="paint", specular=0.8,
                            shininess=0.8),
                   material("glass", (1, 1, 1), nir=0.2, texture="glass", specular=0.9,
                            shininess=0.9),
                   material("tyre", (0.06, 0.06, 0.06), nir=0.05, specular=0.1,
                            shininess=0.1)),
        textures={"paint": paint, "glass": glass}, collision=col, mass_kg=0.15)


def ball(rng: np.random.Generator) -> Design:
    """An inflatable beach ball with six coloured gores and white caps; 22 cm across."""
    mesh = ellipsoid((0.11, 0.11, 0.11), segments=48, rings=24).transformed(t=(0, 0, 0.11))
    img = tx.stripes((256, 384), ((0.9, 0.1, 0.1), (1, 1, 1), (0.1, 0.35, 0.85),
                                  (0.98, 0.85, 0.1), (0.1, 0.65, 0.25), (0.98, 0.5, 0.05)),
                     along_u=True, n=6)
    tx.fill(img, (0, 0.0, 1, 0.07), (1, 1, 1))
    tx.fill(img, (0, 0.93, 1, 1.0), (1, 1, 1))
    img[:] = tx.modulate(img, tx.periodic_noise(img.shape[:2], rng=rng, beta=3.0), 0.04)
    col = (prim("ball", "sphere", (0.11,), (0, 0, 0.11)),)
    return Design(tags=("colourful", "textured"), parts=(Part("ball", mesh, "vinyl"),),
                  materials=(material("vinyl", (1, 1, 1), nir=0.6, texture="print",
                                      specular=0.7, shininess=0.8),),
                  textures={"print": img}, collision=col, mass_kg=0.1)
