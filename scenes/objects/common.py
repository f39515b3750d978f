"""Shared pieces of the object families: the design value each family returns, shell
profiles for containers, and convex collision pieces (MuJoCo collides a mesh as its hull)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pfmf.scenes.description import GeomDesc, MaterialDesc
from pfmf.scenes.meshes import TriMesh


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


def shell_walls(name: str, outer_rz: np.ndarray, thickness: float, *, n: int = 12
                ) -> tuple[GeomDesc, ...]:
    """Collision boxes for a revolved wall: for each segment of the coarse outer profile
    ``outer_rz`` (r, z) a ring of ``n`` boxes whose outer faces lie on the segment's cone
    (circumscribing it, so the visual wall never pokes through) and which reach
    ``thickness`` inwards."""
    p = np.asarray(outer_rz, float)
    out = []
    for i in range(len(p) - 1):
        (r0, z0), (r1, z1) = p[i], p[i + 1]
        length = float(np.hypot(r1 - r0, z1 - z0))
        dr, dz = (r1 - r0) / length, (z1 - z0) / length
        tilt = float(np.arctan2(dr, dz))  # lean of the segment away from the axis
        mid = 0.5 * (p[i] + p[i + 1]) + 0.5 * thickness * np.array([-dz, dr])  # inwards
        half_w = max(r0, r1) * np.tan(np.pi / n) * 1.02
        for k in range(n):
            phi = 2 * np.pi * k / n
            q = _qmul(np.array(quat_axis((0, 0, 1), phi)), np.array(quat_axis((0, 1, 0), tilt)))
            out.append(GeomDesc(
                name=f"{name}{i}_{k}", type="box",
                size=(0.5 * thickness, float(half_w), 0.5 * length + 0.5 * thickness),
                pos=(float(mid[0] * np.cos(phi)), float(mid[0] * np.sin(phi)), float(mid[1])),
                quat=tuple(float(x) for x in q), visual=False))
    return tuple(out)


def stacked_cylinders(name: str, profile_rz: np.ndarray, z_breaks: Sequence[float]
                      ) -> tuple[GeomDesc, ...]:
    """Cylinders covering a revolved solid between successive ``z_breaks``, each with the
    largest radius of the profile (r, z) inside its slice."""
    p = np.asarray(profile_rz, float)
    out = []
    for i, (za, zb) in enumerate(zip(z_breaks[:-1], z_breaks[1:], strict=True)):
        zs = np.linspace(za, zb, 33)
        inside = p[(p[:, 1] >= za) & (p[:, 1] <= zb), 0]
        r = max(float(np.interp(zs, p[:, 1], p[:, 0]).max()),
                float(inside.max()) if inside.size else 0.0)
        out.append(prim(f"{name}{i}", "cylinder", (r, 0.5 * (zb - za)), (0, 0, 0.5 * (za + zb))))
    return tuple(out)


def tube_capsules(name: str, path: np.ndarray, radius: np.ndarray | float, *, n: int = 4
                  ) -> tuple[GeomDesc, ...]:
    """``n`` capsules along ``path`` (N, 3) of a tube of ``radius`` (N,) or scalar; each
    takes the largest radius of its stretch."""
    p = np.asarray(path, float)
    rad = np.broadcast_to(np.asarray(radius, float), (len(p),))
    idx = np.linspace(0, len(p) - 1, n + 1).round().astype(int)
    out = []
    for k, (a, b) in enumerate(zip(idx[:-1], idx[1:], strict=True)):
        d = p[b] - p[a]
        half = 0.5 * float(np.linalg.norm(d))
        axis = np.cross([0.0, 0.0, 1.0], d / (2 * half))
        s = float(np.linalg.norm(axis))
        angle = float(np.arctan2(s, d[2] / (2 * half)))
        q = quat_axis(axis if s > 1e-9 else (1, 0, 0), angle if s > 1e-9 else 0.0)
        out.append(prim(f"{name}{k}", "capsule", (float(rad[a:b + 1].max()), half),
                        0.5 * (p[a] + p[b]), q))
    return tuple(out)


def covering_ellipsoid(name: str, vertices: np.ndarray, centre: Sequence[float],
                       radii: Sequence[float], R: np.ndarray | None = None) -> GeomDesc:
    """An ellipsoid with axes ``radii`` (3,) about ``centre`` (rotated by ``R``) scaled up
    just enough to contain every vertex (V, 3) of a blob."""
    local = (np.asarray(vertices, float) - np.asarray(centre, float))
    if R is not None:
        local = local @ np.asarray(R, float)  # world -> ellipsoid axes
    scale = float(np.sqrt(((local / np.asarray(radii, float)) ** 2).sum(axis=1)).max())
    q = (1.0, 0.0, 0.0, 0.0) if R is None else mat_to_quat(R)
    return prim(name, "ellipsoid", tuple(scale * np.asarray(radii, float)), centre, q)


def mat_to_quat(R: np.ndarray) -> tuple[float, float, float, float]:
    """(w, x, y, z) unit quaternion of the rotation matrix ``R`` (3, 3) (Shepperd's method)."""
    R = np.asarray(R, float)
    t = np.trace(R)
    k = int(np.argmax([t, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        w = 0.5 * np.sqrt(1 + t)
        q = (w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
             (R[1, 0] - R[0, 1]) / (4 * w))
    else:
        i, j, m = (k - 1), k % 3, (k + 1) % 3
        s = 2 * np.sqrt(1 + R[i, i] - R[j, j] - R[m, m])
        v = np.zeros(3)
        v[i] = 0.25 * s
        v[j] = (R[j, i] + R[i, j]) / s
        v[m] = (R[m, i] + R[i, m]) / s
        q = ((R[m, j] - R[j, m]) / s, *v)
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q) * (1 if q[0] >= 0 else -1)
    return tuple(float(x) for x in q)
