"""Procedural triangle meshes with texture coordinates.

Every surface is built as a *sheet*: a grid of points ``(R, C, 3)`` whose columns run
around a closed loop (the last column repeats the first, so the texture seam has its own
vertices) and whose rows run along the shape. A row whose points all coincide is a pole and
gets a fan instead of quads. Revolved profiles, lofts of rings, tubes along a path, rounded
boxes and noisy blobs are all sheets, so they share one triangulation with one orientation
rule: the triangle normal is (column direction) x (row direction), outward for the shapes
made here. Closed shapes are watertight once the seam and pole duplicates are welded
(``weld``).

Texture coordinates follow OpenGL: ``u`` runs left to right, ``v`` from the bottom (0) to
the top (1) of the image, so image row ``(1 - v) * (H - 1)``; see ``scenes.textures``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class TriMesh:
    """A triangle mesh being built (body-frame metres)."""

    vertices: np.ndarray
    """(V, 3) float64 positions, metres."""
    faces: np.ndarray
    """(F, 3) int32 vertex indices, counter-clockwise seen from outside."""
    texcoords: np.ndarray
    """(V, 2) float64 UV in [0, 1] (v = 0 at the bottom of the image)."""

    def transformed(self, R: np.ndarray | None = None, t: Sequence[float] = (0, 0, 0)) -> TriMesh:
        """The mesh rotated by ``R`` (3, 3) (a proper rotation) then moved by ``t`` (3,)."""
        v = self.vertices if R is None else self.vertices @ np.asarray(R, float).T
        return TriMesh(v + np.asarray(t, float), self.faces, self.texcoords)

    def scaled(self, s: Sequence[float]) -> TriMesh:
        """The mesh scaled per axis by ``s`` (3,) (all positive: keeps the orientation)."""
        return TriMesh(self.vertices * np.asarray(s, float), self.faces, self.texcoords)


def concat(meshes: Sequence[TriMesh]) -> TriMesh:
    """One mesh holding all ``meshes`` (vertex indices offset)."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return TriMesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]).astype(np.int32),
        np.concatenate([m.texcoords for m in meshes]),
    )


def sheet(points: np.ndarray, uv: np.ndarray) -> TriMesh:
    """Triangulate a grid ``points`` (R, C, 3) with ``uv`` (R, C, 2).

    Quads (r, c) - (r, c+1) - (r+1, c+1) - (r+1, c) become two triangles; at a pole row (all
    points equal) only the non-degenerate triangle of each quad is kept.
    """
    P = np.asarray(points, float)
    R, C = P.shape[:2]
    idx = np.arange(R * C).reshape(R, C)
    pole = np.all(np.abs(P - P[:, :1]) < 1e-12, axis=(1, 2))
    a, b = idx[:-1, :-1], idx[:-1, 1:]
    c, d = idx[1:, 1:], idx[1:, :-1]
    t1 = np.stack([a, b, c], -1)[~pole[:-1]]  # drop where row r is a pole
    t2 = np.stack([a, c, d], -1)[~pole[1:]]  # drop where row r+1 is a pole
    faces = np.concatenate([t1.reshape(-1, 3), t2.reshape(-1, 3)]).astype(np.int32)
    return TriMesh(P.reshape(-1, 3), faces, np.clip(np.asarray(uv, float).reshape(-1, 2), 0, 1))


def _closed(rings: np.ndarray) -> np.ndarray:
    """Append the first column to each ring (the texture seam), (R, C, k) -> (R, C+1, k)."""
    return np.concatenate([rings, rings[:, :1]], axis=1)


def _ring_u(rings: np.ndarray) -> np.ndarray:
    """(R, C+1) u along each closed ring by arc length, 0 at the first point, 1 at the seam."""
    seg = np.linalg.norm(np.diff(rings, axis=1), axis=-1)
    cum = np.concatenate([np.zeros((len(rings), 1)), np.cumsum(seg, axis=1)], axis=1)
    total = cum[:, -1:]
    even = np.broadcast_to(np.linspace(0, 1, rings.shape[1]), cum.shape)
    return np.where(total > 1e-12, cum / np.maximum(total, 1e-12), even)


def _arc_v(points: np.ndarray) -> np.ndarray:
    """(N,) normalised arc length along a polyline (N, k)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=-1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return cum / max(cum[-1], 1e-12)


def revolve(profile_rz: np.ndarray, *, segments: int = 48, v: np.ndarray | None = None) -> TriMesh:
    """Surface of revolution about +z of the profile ``profile_rz`` (N, 2) of (r, z).

    The profile runs from the bottom to the top; an end with r > 0 is closed by a flat disc
    (the profile is extended to the axis), so the result is closed. ``v`` (N,) gives the
    texture row of each profile point (default: arc length, bottom 0, top 1); ``u`` is the
    angle from +x, counter-clockwise seen from above.
    """
    prof = np.asarray(profile_rz, float)
    vv = _arc_v(prof) if v is None else np.asarray(v, float)
    if prof[0, 0] > 0:
        prof, vv = np.vstack([[0.0, prof[0, 1]], prof]), np.concatenate([[vv[0]], vv])
    if prof[-1, 0] > 0:
        prof, vv = np.vstack([prof, [0.0, prof[-1, 1]]]), np.concatenate([vv, [vv[-1]]])
    th = np.linspace(0, 2 * np.pi, segments + 1)
    cos, sin = np.cos(th), np.sin(th)
    cos[-1], sin[-1] = cos[0], sin[0]  # exact seam
    r, z = prof[:, :1], prof[:, 1:]
    P = np.stack([r * cos, r * sin, np.broadcast_to(z, (len(prof), segments + 1))], -1)
    U = np.broadcast_to(np.linspace(0, 1, segments + 1), (len(prof), segments + 1))
    V = np.broadcast_to(vv[:, None], U.shape)
    return sheet(P, np.stack([U, V], -1))


def loft(
    rings: np.ndarray,
    *,
    v: np.ndarray | None = None,
    u_range: tuple[float, float] = (0.0, 1.0),
    caps: bool = True,
    cap_uv: tuple[tuple[float, float, float, float], tuple[float, float, float, float]] | None = None,
) -> TriMesh:
    """Skin through closed rings ``rings`` (R, C, 3), each counter-clockwise seen from its
    far end (the outward side is to the right walking along a ring with the next ring up).

    ``v`` (R,) texture rows (default: arc length of the ring centroids); ``u`` follows each
    ring's arc length inside ``u_range``. With ``caps`` the first and last rings are closed by
    fans to their centroids; ``cap_uv`` = ((u0, v0, u1, v1) of the first cap, same of the
    last) maps each cap's bounding box (in the ring's x, y) into that texture rectangle
    (default: the cap takes the side's first/last texture row).
    """
    rings = np.asarray(rings, float)
    cen = rings.mean(axis=1)
    vv = _arc_v(cen) if v is None else np.asarray(v, float)
    closed = _closed(rings)
    U = u_range[0] + (u_range[1] - u_range[0]) * _ring_u(closed)
    V = np.broadcast_to(vv[:, None], U.shape)
    parts = [sheet(closed, np.stack([U, V], -1))]
    if caps:
        for k, (ring, c) in enumerate(((closed[0], cen[0]), (closed[-1], cen[-1]))):
            rows = np.stack([np.broadcast_to(c, ring.shape), ring] if k == 0 else
                            [ring, np.broadcast_to(c, ring.shape)])
            if cap_uv is None:
                uv = np.stack([U[0 if k == 0 else -1]] * 2)
                uv = np.stack([uv, np.full(uv.shape, vv[0 if k == 0 else -1])], -1)
            else:
                u0, v0, u1, v1 = cap_uv[k]
                lo, hi = rings[:, :, :2].min(axis=(0, 1)), rings[:, :, :2].max(axis=(0, 1))
                f = (rows[..., :2] - lo) / np.maximum(hi - lo, 1e-12)
                uv = np.stack([u0 + (u1 - u0) * f[..., 0], v0 + (v1 - v0) * f[..., 1]], -1)
            parts.append(sheet(rows, uv))
    return concat(parts)


def rounded_rect(hx: float, hy: float, r: float, *, corner_segments: int = 4) -> np.ndarray:
    """(4 * (corner_segments + 1), 2) counter-clockwise outline of a rectangle of half-sizes
    ``hx``, ``hy`` with corner radius ``r``, starting at the -y side's +x end (the arc of the
    (+x, -y) corner comes first). Use ``corner_segments`` 0 for sharp corners."""
    r = float(np.clip(r, 0.0, min(hx, hy)))
    pts = []
    for k, (sx, sy) in enumerate(((1, -1), (1, 1), (-1, 1), (-1, -1))):
        a = np.linspace(-np.pi / 2 + k * np.pi / 2, k * np.pi / 2, corner_segments + 1)
        cx, cy = sx * (hx - r), sy * (hy - r)
        pts.append(np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], -1))
    return np.concatenate(pts)


def rounded_box(
    size: Sequence[float],
    *,
    corner_radius: float,
    bevel: float,
    cap_band: float = 0.0,
    corner_segments: int = 4,
    bevel_segments: int = 3,
) -> TriMesh:
    """A box of extents ``size`` (3,) centred on the origin, vertical edges rounded with
    ``corner_radius`` and top/bottom edges with ``bevel`` (metres).

    Texture layout: the four sides wrap along ``u`` (see ``box_side_u``) over
    v in [cap_band, 1 - cap_band]; the bottom face maps into v in [0, cap_band], the top into
    [1 - cap_band, 1] (x to u, y to v). With ``cap_band`` 0 the faces take the edge rows.
    """
    hx, hy, hz = (0.5 * float(s) for s in size)
    b = float(min(bevel, hz * 0.99, hx * 0.99, hy * 0.99))
    if corner_radius <= 0 and b <= 0:
        corner_segments = 0
    else:  # every ring keeps a positive corner radius, so no ring has repeated points
        corner_radius = min(max(corner_radius, 1.05 * b + 1e-4), hx, hy)
    a = np.linspace(0, np.pi / 2, bevel_segments + 1)
    inset = np.concatenate([b * (1 - np.sin(a)), b * (1 - np.cos(a))])  # bottom, top rings
    z = np.concatenate([-hz + b * (1 - np.cos(a)), hz - b * (1 - np.sin(a))])
    if b <= 0:
        inset, z = np.zeros(2), np.array([-hz, hz])
    rings = np.stack([
        np.column_stack([rounded_rect(hx - d, hy - d, corner_radius - d,
                                      corner_segments=corner_segments), np.full(4 * (corner_segments + 1), zz)])
        for d, zz in zip(inset, z, strict=True)
    ])
    v = cap_band + (1 - 2 * cap_band) * (z - z[0]) / (z[-1] - z[0])
    cap = ((0.0, 0.0, 1.0, cap_band), (0.0, 1 - cap_band, 1.0, 1.0)) if cap_band > 0 else None
    return loft(rings, v=v, cap_uv=cap)


def box_side_u(
    size: Sequence[float], corner_radius: float, *, corner_segments: int = 4
) -> dict[str, tuple[float, float]]:
    """The u interval of the flat part of each side of the wrap of
    ``rounded_box(size, corner_radius=..., corner_segments=...)`` (the corner radius as the
    box used it): keys ``+x``, ``+y``, ``-x``, ``-y``, in wrap order."""
    hx, hy = 0.5 * float(size[0]), 0.5 * float(size[1])
    r = float(np.clip(corner_radius, 0.0, min(hx, hy)))
    m = max(corner_segments, 1)
    quarter = m * 2 * r * np.sin(np.pi / (4 * m))  # chord length of the polygonal arc
    sides = [2 * (hy - r), 2 * (hx - r), 2 * (hy - r), 2 * (hx - r)]
    total = sum(sides) + 4 * quarter
    out, s = {}, quarter  # the outline starts with the (+x, -y) corner arc
    for key, length in zip(("+x", "+y", "-x", "-y"), sides, strict=True):
        out[key] = (s / total, (s + length) / total)
        s += length + quarter
    return out


def tube(
    path: np.ndarray, radius: np.ndarray | float, *, segments: int = 16, caps: bool = True
) -> TriMesh:
    """A tube of ``radius`` (N,) or scalar along ``path`` (N, 3), frames by parallel
    transport, closed at both ends by flat caps when ``caps``; u around, v along the path."""
    p = np.asarray(path, float)
    rad = np.broadcast_to(np.asarray(radius, float), (len(p),))
    t = np.gradient(p, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(t[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    n = np.cross(ref, t[0])
    n /= np.linalg.norm(n)
    normals = [n]
    for i in range(1, len(p)):  # parallel transport: remove the tangent component
        n = normals[-1] - t[i] * (normals[-1] @ t[i])
        normals.append(n / np.linalg.norm(n))
    N = np.array(normals)
    B = np.cross(t, N)
    th = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    rings = p[:, None] + rad[:, None, None] * (np.cos(th)[None, :, None] * N[:, None]
                                                + np.sin(th)[None, :, None] * B[:, None])
    return loft(rings, v=_arc_v(p), caps=caps)


def ellipsoid(radii: Sequence[float], *, segments: int = 32, rings: int = 16) -> TriMesh:
    """A UV ellipsoid of semi-axes ``radii`` (3,), poles on z; u = longitude, v = latitude."""
    a = np.linspace(-np.pi / 2, np.pi / 2, rings + 1)
    prof = np.column_stack([np.cos(a), np.sin(a)])
    prof[0, 0] = prof[-1, 0] = 0.0
    return revolve(prof, segments=segments, v=np.linspace(0, 1, rings + 1)).scaled(radii)


def blob(
    radii: Sequence[float],
    *,
    rng: np.random.Generator,
    amplitude: float,
    n_waves: int = 6,
    segments: int = 32,
    rings: int = 16,
) -> TriMesh:
    """An ellipsoid ``radii`` (3,) with a smooth random bulge: each vertex moves along its
    direction by ``amplitude`` (fraction of the radius) times a sum of ``n_waves`` random
    low-frequency sine waves of the direction (continuous across the seam and poles)."""
    dirs = rng.normal(size=(n_waves, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    freq = rng.uniform(1.0, 3.0, n_waves)
    phase = rng.uniform(0, 2 * np.pi, n_waves)
    unit = ellipsoid((1.0, 1.0, 1.0), segments=segments, rings=rings)
    d = unit.vertices
    bump = np.sin((d @ dirs.T) * freq * np.pi + phase).sum(axis=1) / np.sqrt(n_waves)
    return TriMesh(d * (1 + amplitude * bump)[:, None] * np.asarray(radii, float),
                   unit.faces, unit.texcoords)


def rotation(axis: Sequence[float], angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about ``axis`` (Rodrigues)."""
    k = np.asarray(axis, float)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def weld(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices at identical positions (seam and pole copies): (V', 3), (F, 3)."""
    uniq, inverse = np.unique(np.round(vertices, 10) + 0.0, axis=0, return_inverse=True)
    return uniq, inverse.reshape(-1)[faces]


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume (m^3) by the divergence theorem; positive for outward normals."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
