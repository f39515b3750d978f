"""Closed or narrow-necked vessels: plastic water bottle, soda can, shampoo bottle, vase.

Bodies are revolved profiles (the shampoo bottle a loft of ellipses) with printed wrap
labels: the texture's v follows the profile's arc length, u the angle round the axis.
"""

from __future__ import annotations

import numpy as np
from pfmf.scenes import textures as tx
from pfmf.scenes.description import GeomDesc
from pfmf.scenes.meshes import loft, revolve
from pfmf.scenes.objects.common import (
    Design,
    Part,
    material,
    prim,
    shell_profile,
    stacked_cylinders,
)


def _v_of(prof: np.ndarray, z: float) -> float:
    """Texture v (arc-length fraction, as ``revolve`` assigns it) where the outer profile
    ``prof`` first reaches height ``z``."""
    seg = np.linalg.norm(np.diff(prof, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    return float(np.interp(z, prof[:, 1], cum))


def plastic_bottle(rng: np.random.Generator) -> Design:
    """A 0.5 l water bottle: pale blue ribbed plastic, blue cap, printed label; 21.5 cm."""
    z = np.linspace(0.006, 0.14, 28)
    ribs = 0.0325 - 0.0012 * (np.sin(np.linspace(0, 9 * np.pi, 28)) > 0.6)
    prof = np.vstack([[0.0, 0.0], [0.027, 0.0], [0.032, 0.004], np.column_stack([ribs, z]),
                      [0.031, 0.152], [0.025, 0.172], [0.017, 0.186], [0.0135, 0.193],
                      [0.0135, 0.198], [0.0, 0.198]])
    body = revolve(prof, segments=40)
    cap = revolve(np.array([[0.0, 0.196], [0.0152, 0.196], [0.0155, 0.213], [0.013, 0.2155],
                            [0.0, 0.2155]]), segments=24)
    shape = (256, 256)
    img = tx.solid(shape, (0.6, 0.8, 0.96))
    v0, v1 = _v_of(prof, 0.06), _v_of(prof, 0.115)
    tx.fill(img, (0, v0, 1, v1), (0.98, 0.98, 1.0))
    tx.fill(img, (0, v0 + 0.55 * (v1 - v0), 1, v1), (0.1, 0.35, 0.75))
    for u in (0.07, 0.57):
        tx.text(img, "AQUA", (u, v0 + 0.62 * (v1 - v0)), 24, (1, 1, 1), thickness=2,
                width_px=0.3 * shape[1])
    tx.small_print(img, (0.05, v0 + 0.05 * (v1 - v0), 0.95, v0 + 0.5 * (v1 - v0)),
                   (0.1, 0.3, 0.6), rng=rng, line_px=7)
    col = (*stacked_cylinders("body", prof, (0.0, 0.145, 0.165, 0.18, 0.196)),
           prim("cap", "cylinder", (0.0155, 0.00975), (0, 0, 0.20575)))
    return Design(
        tags=("colourful", "textured", "similar_colour_pair:shampoo_bottle"),
        parts=(Part("body", body, "plastic"), Part("cap", cap, "cap")),
        materials=(material("plastic", (1, 1, 1), nir=0.5, texture="label", specular=0.7,
                            shininess=0.8),
                   material("cap", (0.1, 0.3, 0.8), nir=0.4, specular=0.5)),
        textures={"label": img}, collision=col, mass_kg=0.52)


def soda_can(rng: np.random.Generator) -> Design:
    """A 330 ml aluminium can, red with a white wave and lettering; 12.2 cm tall."""
    prof = np.array([[0.0, 0.004], [0.022, 0.0], [0.027, 0.002], [0.031, 0.007],
                     [0.033, 0.016], [0.033, 0.106], [0.029, 0.117], [0.0275, 0.122],
                     [0.0265, 0.1215], [0.025, 0.118], [0.0, 0.118]])
    body = revolve(prof, segments=48)
    shape = (256, 512)
    img = tx.solid(shape, (0.78, 0.78, 0.8))
    v0, v1 = _v_of(prof, 0.016), _v_of(prof, 0.106)
    tx.fill(img, (0, v0, 1, v1), (0.8, 0.05, 0.08))
    H, W = shape
    xx = np.arange(W) / W
    for k, (amp, off, c) in enumerate(((0.07, 0.45, (1, 1, 1)), (0.05, 0.38, (0.95, 0.8, 0.1)))):
        wave = v0 + (v1 - v0) * (off + amp * np.sin(2 * np.pi * (2 * xx + 0.3 * k)))
        band = np.abs(np.arange(H)[:, None] - (1 - wave)[None] * H) < 4
        img[band] = [int(255 * q) for q in c]
    for u in (0.08, 0.58):
        tx.text(img, "FIZZ", (u, v0 + 0.62 * (v1 - v0)), 40, (1, 1, 1), thickness=3,
                width_px=0.3 * W)
    tx.small_print(img, (0.35, v0 + 0.08 * (v1 - v0), 0.55, v0 + 0.3 * (v1 - v0)),
                   (1, 1, 1), rng=rng, line_px=6)
    col = stacked_cylinders("body", prof, (0.0, 0.007, 0.016, 0.106, 0.117, 0.122))
    return Design(
        tags=("colourful", "textured", "similar_colour_pair:tea_box"),
        parts=(Part("body", body, "aluminium"),),
        materials=(material("aluminium", (1, 1, 1), nir=0.55, texture="print", specular=0.8,
                            shininess=0.8),),
        textures={"print": img}, collision=col, mass_kg=0.35)


def shampoo_bottle(rng: np.random.Generator) -> Design:
    """An oval blue shampoo bottle with a white flip cap and a label; 20 cm tall."""
    z = np.array([0.0, 0.002, 0.008, 0.03, 0.08, 0.13, 0.155, 0.168, 0.172])
    ax = np.array([0.030, 0.034, 0.036, 0.0365, 0.035, 0.033, 0.026, 0.016, 0.0])
    ay = ax * np.array([0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.7, 0.9, 1.0])
    th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    rings = np.stack([np.column_stack([a * np.cos(th), b * np.sin(th), np.full(40, h)])
                      for a, b, h in zip(ax[:-1], ay[:-1], z[:-1], strict=True)])
    body = loft(rings, caps=True)
    cap = revolve(np.array([[0.0, 0.165], [0.017, 0.165], [0.0175, 0.19], [0.0165, 0.197],
                            [0.008, 0.2], [0.0, 0.2]]), segments=24)
    shape = (256, 256)
    img = tx.modulate(tx.solid(shape, (0.15, 0.35, 0.8)),
                      tx.periodic_noise(shape, rng=rng, beta=2.0), 0.05)
    for u0 in (0.12, 0.62):  # labels on the two broad faces (u 0.25: +y, 0.75: -y)
        rect = (u0, 0.3, u0 + 0.26, 0.72)
        tx.fill(img, rect, (0.95, 0.96, 1.0))
        tx.text(img, "SILKA", (u0 + 0.025, 0.6), 20, (0.1, 0.25, 0.7), thickness=2,
                width_px=0.21 * shape[1])
        tx.fill(img, (u0 + 0.02, 0.5, u0 + 0.24, 0.52), (0.3, 0.7, 0.9))
        tx.small_print(img, (u0 + 0.02, 0.32, u0 + 0.24, 0.47), (0.2, 0.3, 0.5), rng=rng,
                       line_px=6)
    col = (GeomDesc(name="body", type="mesh", mesh="body", visual=False),  # convex: exact hull
           prim("cap", "cylinder", (0.0175, 0.0175), (0, 0, 0.1825)))
    return Design(
        tags=("colourful", "textured", "similar_colour_pair:plastic_bottle"),
        parts=(Part("body", body, "plastic"), Part("cap", cap, "cap")),
        materials=(material("plastic", (1, 1, 1), nir=0.45, texture="label", specular=0.6,
                            shininess=0.7),
                   material("cap", (0.95, 0.95, 0.95), nir=0.8, specular=0.4)),
        textures={"label": img}, collision=col, mass_kg=0.4)


def flower_vase(rng: np.random.Generator) -> Design:
    """A cobalt-blue glazed vase with white bands and dots, open neck; 25 cm tall."""
    outer = np.array([[0.0, 0.0], [0.038, 0.0], [0.042, 0.004], [0.052, 0.04],
                      [0.058, 0.08], [0.056, 0.12], [0.044, 0.165], [0.03, 0.2],
                      [0.027, 0.225], [0.03, 0.24], [0.035, 0.25]])
    body = revolve(shell_profile(outer, 0.004), segments=48)
    shape = (256, 256)
    img = tx.modulate(tx.solid(shape, (0.1, 0.2, 0.62)),
                      tx.periodic_noise(shape, rng=rng, beta=2.5), 0.25)
    for v in (0.08, 0.3, 0.42):
        tx.fill(img, (0, v, 1, v + 0.015), (0.95, 0.95, 0.92))
    for k in range(16):
        tx.disc(img, ((k + 0.5) / 16, 0.19), 5, (0.95, 0.95, 0.92))
        tx.disc(img, ((k + 0.0) / 16, 0.36), 3, (0.95, 0.85, 0.3))
    col = stacked_cylinders("body", outer, (0.0, 0.004, 0.04, 0.065, 0.1, 0.135, 0.165, 0.2,
                                            0.232, 0.252))
    return Design(
        tags=("colourful", "textured"),
        parts=(Part("body", body, "glaze"),),
        materials=(material("glaze", (1, 1, 1), nir=0.35, texture="glaze", specular=0.7,
                            shininess=0.8),),
        textures={"glaze": img}, collision=col, mass_kg=0.6)
