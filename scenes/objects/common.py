"""Shared pieces of the object families: the design value each family returns, shell
profiles for containers, and convex collision pieces (MuJoCo collides a mesh as its hull)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from scenes.description import GeomDesc, MaterialDesc
from scenes.meshes import TriMesh


@dataclass(frozen=True)
class Part:
    """One visual mesh of an object with its material."""

    name: str
    """Part name, unique within the object (``body``, ``handle``...)."""
    mesh: TriMesh
    """Geometry in the design frame (z up, standing on z = 0), metres."""
    material: str
    """Local name of one of the design's materials."""


@dataclass(frozen=True, eq=False)
class Design:
    """What a family builder returns for one object (local names, unprefixed)."""

    tags: tuple[str, ...]
    """Category tags."""
    parts: tuple[Part, ...]
    """Visual meshes."""
    materials: tuple[MaterialDesc, ...]
    """Materials; ``texture`` refers to a key of ``textures``."""
    textures: dict
    """Local texture name -> (H, W, 3) uint8 RGB image."""
    collision: tuple[GeomDesc, ...]
    """Hidden convex collision pieces in the design frame (density set from ``mass_kg``)."""
    mass_kg: float
    """Mass of the object, kg."""


def material(name: str, rgb: Sequence[float], *, nir: float, texture: str | None = None,
             specular: float = 0.3, shininess: float = 0.3) -> MaterialDesc:
    """A material with local ``name``; ``nir`` is its near-infrared albedo in [0, 1]."""
    return MaterialDesc(name=name, rgba=(*map(float, rgb[:3]), 1.0), texture=texture,
                        specular=specular, shininess=shininess, nir_albedo=nir)


def shell_profile(outer_rz: np.ndarray, thickness: float, *, rim_points: int = 6) -> np.ndarray:
    """Closed revolve profile (N, 2) of a thin-walled container: ``outer_rz`` (r, z) from the
    axis at the bottom out and up to the rim, a rounded rim, then the inner surface (the
    outer one offset inwards by ``thickness``) back down to the axis."""
    p = np.asarray(outer_rz, float)
    d = np.gradient(p, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    inward = np.column_stack([-d[:, 1], d[:, 0]])
    inner = p + thickness * inward
    inner[0, 0] = 0.0
    c = 0.5 * (p[-1] + inner[-1])
    t = d[-1]
    a0 = np.arctan2(*(p[-1] - c)[::-1])
    e = p[-1] - c
    turn = 1.0 if e[0] * t[1] - e[1] * t[0] >= 0 else -1.0  # go round over the rim's top
    a = a0 + turn * np.linspace(0, np.pi, rim_points + 2)[1:-1]
    rim = c + 0.5 * thickness * np.column_stack([np.cos(a), np.sin(a)])
    return np.vstack([p, rim, inner[::-1]])


def wall_boxes(name: str, r_bottom: float, r_top: float, z0: float, z1: float,
               thickness: float, *, n: int = 10) -> tuple[GeomDesc, ...]:
    """``n`` boxes around the axis approximating a (conical) wall from radius ``r_bottom``
    at z0 to ``r_top`` at z1, each tilted with the wall."""
    tilt = np.arctan2(r_top - r_bottom, z1 - z0)  # outward lean of the wall
    r_mid, z_mid = 0.5 * (r_bottom + r_top), 0.5 * (z0 + z1)
    half_len = 0.5 * np.hypot(z1 - z0, r_top - r_bottom)
    half_w = r_mid * np.tan(np.pi / n) * 1.05
    out = []
    for k in range(n):
        phi = 2 * np.pi * k / n
        qz = np.array([np.cos(phi / 2), 0, 0, np.sin(phi / 2)])
        qy = np.array([np.cos(tilt / 2), 0, np.sin(tilt / 2), 0])
        out.append(GeomDesc(
            name=f"{name}{k}", type="box", size=(0.5 * thickness, half_w, half_len),
            pos=(r_mid * np.cos(phi), r_mid * np.sin(phi), z_mid),
            quat=tuple(float(x) for x in _qmul(qz, qy)), visual=False))
    return tuple(out)


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_axis(axis: Sequence[float], angle: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) rotation by ``angle`` radians about ``axis``."""
    k = np.asarray(axis, float)
    k = k / np.linalg.norm(k)
    s = np.sin(angle / 2)
    return (float(np.cos(angle / 2)), *(float(x) for x in s * k))


def prim(name: str, type: str, size: Sequence[float], pos: Sequence[float] = (0, 0, 0),
         quat: Sequence[float] = (1, 0, 0, 0)) -> GeomDesc:
    """A hidden collision primitive."""
    return GeomDesc(name=name, type=type, size=tuple(float(s) for s in size),
                    pos=tuple(float(p) for p in pos), quat=tuple(float(q) for q in quat),
                    visual=False)


def volume(g: GeomDesc) -> float:
    """Volume of a primitive collision geom, m^3."""
    s = g.size
    if g.type == "box":
        return 8 * s[0] * s[1] * s[2]
    if g.type == "sphere":
        return 4 / 3 * np.pi * s[0] ** 3
    if g.type == "ellipsoid":
        return 4 / 3 * np.pi * s[0] * s[1] * s[2]
    if g.type == "cylinder":
        return np.pi * s[0] ** 2 * 2 * s[1]
    if g.type == "capsule":
        return np.pi * s[0] ** 2 * (2 * s[1] + 4 / 3 * s[0])
    raise ValueError(f"no volume for collision geom type {g.type!r}")
