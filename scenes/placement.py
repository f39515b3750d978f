"""Random placement of target objects on the support surfaces seen from a base viewpoint.

Pure numpy (no MuJoCo): this draws *drops* — which objects, on which visible surface,
where, in which orientation (upright, lying or tilted) and from what height; the physics
in ``sim.physics`` then lets them fall and settle. Visibility of a surface is checked by
projecting points of it into the reference (left) CCD.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from scenes.room import Support

POSE_KINDS: tuple[str, ...] = ("upright", "lying", "tilted")
"""Orientation families of a drop."""

POSE_PROBABILITIES: tuple[float, ...] = (0.4, 0.35, 0.25)
"""Probability of each orientation family."""


@dataclass(frozen=True)
class CameraView:
    """A pinhole camera to check visibility with."""

    K: np.ndarray
    """(3, 3) intrinsics, pixels."""
    width: int
    """Image width, pixels."""
    height: int
    """Image height, pixels."""
    T_world_cam: np.ndarray
    """(4, 4) camera pose in the world, OpenCV axes, metres."""


@dataclass(frozen=True)
class Drop:
    """One object about to be dropped."""

    name: str
    """Catalogue object name."""
    instance: int
    """Instance id (> 0)."""
    pos: tuple[float, float, float]
    """Start position of the body: x, y on the support, z = height of its lowest point
    above the support plus ``support_z`` (``sim.physics`` lifts the body to it), metres."""
    quat: tuple[float, float, float, float]
    """Start orientation (w, x, y, z)."""
    support: str
    """Name of the support surface it is dropped onto."""
    support_z: float
    """Height of that surface, metres."""
    pose: str
    """Orientation family (``POSE_KINDS``)."""


@dataclass(frozen=True)
class Placement:
    """The drops of one scene, seen from one base viewpoint."""

    viewpoint: str
    """Base viewpoint name."""
    drops: tuple[Drop, ...]
    """The objects to drop, in instance order."""


def project(points_world: np.ndarray, cam: CameraView) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (N, 2) and depths z (N,) in metres of world points (N, 3)."""
    P = np.asarray(points_world, np.float64).reshape(-1, 3)
    T_cam_world = np.linalg.inv(cam.T_world_cam)
    Pc = P @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    z = Pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (Pc @ cam.K.T)[:, :2] / z[:, None]
    return uv, z


def in_view(points_world: np.ndarray, cam: CameraView, *, depth_range=(0.6, 3.5),
            margin_px: float = 12.0) -> np.ndarray:
    """(N,) bool: the points project inside the image (``margin_px`` from its border) at a
    depth in ``depth_range`` metres."""
    uv, z = project(points_world, cam)
    ok = (z >= depth_range[0]) & (z <= depth_range[1])
    ok &= (uv[:, 0] >= margin_px) & (uv[:, 0] < cam.width - margin_px)
    ok &= (uv[:, 1] >= margin_px) & (uv[:, 1] < cam.height - margin_px)
    return ok


def support_grid(support: Support, n: int = 8) -> np.ndarray:
    """(n * n, 3) cell centres of an n x n grid over the support's free area, metres."""
    x0, y0, x1, y1 = support.rect
    u = (np.arange(n) + 0.5) / n
    gx, gy = np.meshgrid(x0 + (x1 - x0) * u, y0 + (y1 - y0) * u, indexing="xy")
    return np.column_stack([gx.ravel(), gy.ravel(), np.full(n * n, support.z)])


def visible_supports(supports: Sequence[Support], cam: CameraView, *, n: int = 8,
                     **kw) -> dict[str, np.ndarray]:
    """Support name -> (M, 3) grid points of it that are in view (supports with none are
    left out). ``kw`` as for ``in_view``."""
    out = {}
    for s in supports:
        g = support_grid(s, n)
        ok = in_view(g, cam, **kw)
        if ok.any():
            out[s.name] = g[ok]
    return out


# ----------------------------------------------------------------------------- rotations
def quat_mul(a, b) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def axis_angle_quat(axis, angle_rad: float) -> np.ndarray:
    """(w, x, y, z) of a rotation by ``angle_rad`` about ``axis``."""
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    return np.concatenate([[np.cos(angle_rad / 2)], np.sin(angle_rad / 2) * a])


def random_orientation(rng: np.random.Generator, kind: str) -> np.ndarray:
    """(w, x, y, z) of a random orientation of family ``kind``: ``upright`` (random yaw,
    tilt <= 6 degrees), ``lying`` (on a side: 90 degrees about a horizontal body axis, then
    random yaw) or ``tilted`` (uniform over all rotations)."""
    yaw = axis_angle_quat((0, 0, 1), rng.uniform(0, 2 * np.pi))
    if kind == "upright":
        tilt_axis = np.array([*rng.normal(size=2), 0.0])
        q = quat_mul(yaw, axis_angle_quat(tilt_axis + [1e-9, 0, 0], np.radians(rng.uniform(0, 6))))
    elif kind == "lying":
        side = axis_angle_quat((1, 0, 0) if rng.random() < 0.5 else (0, 1, 0),
                               np.pi / 2 * (1 if rng.random() < 0.5 else -1))
        q = quat_mul(yaw, side)
    elif kind == "tilted":
        q = rng.normal(size=4)
    else:
        raise ValueError(f"unknown pose kind {kind!r}; valid: {', '.join(POSE_KINDS)}")
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


# ----------------------------------------------------------------------------- drawing
def draw_placement(
    rng: np.random.Generator,
    *,
    viewpoints: Sequence[tuple[str, CameraView]],
    supports: Sequence[Support],
    sizes: Mapping[str, np.ndarray],
    n_range: tuple[int, int] = (1, 5),
    drop_gap_m: tuple[float, float] = (0.01, 0.05),
) -> Placement:
    """Draw one scene's drops.

    ``viewpoints``: (name, left-CCD view) pairs to draw the base viewpoint from;
    ``sizes``: object name -> (3,) bounding-box extents in metres (the objects to choose
    from, in a fixed order). 1-5 distinct objects go onto supports in view, chosen in
    proportion to their visible area; objects that land close together are dropped one
    above the other (they may end up stacked, leaning or hiding each other)."""
    names = tuple(sizes)
    while True:
        vi = int(rng.integers(len(viewpoints)))
        vname, cam = viewpoints[vi]
        vis = visible_supports(supports, cam)
        if vis:
            break
    by_name = {s.name: s for s in supports}
    sup_names = sorted(vis)
    weights = np.array([len(vis[s]) for s in sup_names], np.float64)
    n = int(rng.integers(n_range[0], n_range[1] + 1))
    chosen = rng.choice(len(names), size=min(n, len(names)), replace=False)
    drops: list[Drop] = []
    placed: list[tuple[np.ndarray, float, float]] = []  # (xy, radius, top z of its drop)
    for k, oi in enumerate(chosen):
        name = names[int(oi)]
        size = np.asarray(sizes[name], np.float64)
        radius = 0.5 * float(np.linalg.norm(size))
        s = by_name[sup_names[int(rng.choice(len(sup_names), p=weights / weights.sum()))]]
        pts = vis[s.name]
        x0, y0, x1, y1 = s.rect
        cell = np.array([(x1 - x0) / 8, (y1 - y0) / 8])
        shrink = np.minimum(0.35 * float(np.sort(size)[1]), 0.45 * np.array([x1 - x0, y1 - y0]))
        for _ in range(20):
            xy = pts[int(rng.integers(len(pts)))][:2] + rng.uniform(-0.5, 0.5, 2) * cell
            xy = np.clip(xy, [x0 + shrink[0], y0 + shrink[1]], [x1 - shrink[0], y1 - shrink[1]])
            if in_view(np.array([[*xy, s.z + 0.5 * size[2]]]), cam, margin_px=4.0)[0]:
                break
        kind = POSE_KINDS[int(rng.choice(len(POSE_KINDS), p=POSE_PROBABILITIES))]
        quat = random_orientation(rng, kind)
        z = s.z + float(rng.uniform(*drop_gap_m))
        for pxy, pr, ptop in placed:  # drop above anything it would overlap
            if np.linalg.norm(pxy - xy) < pr + radius:
                z = max(z, ptop + 0.01)
        placed.append((xy, radius, z + 2 * radius))
        drops.append(Drop(name=name, instance=k + 1, pos=(float(xy[0]), float(xy[1]), z),
                          quat=tuple(float(v) for v in quat), support=s.name,
                          support_z=float(s.z), pose=kind))
    return Placement(viewpoint=vname, drops=tuple(drops))
