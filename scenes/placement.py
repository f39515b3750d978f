"""Random placement of target objects on the support surfaces seen from a base viewpoint.

Pure numpy (no MuJoCo): this draws *drops* — which objects, on which visible surface,
where, in which orientation (upright, lying or tilted) and from what height; the physics
in ``sim.physics`` then lets them fall and settle. Visibility of a surface is checked by
projecting points of it into the reference (left) CCD.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from pfmf.scenes.description import BodyDesc, GeomDesc
from pfmf.scenes.room import Support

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


CLUTTER: dict[str, tuple[str, tuple[float, ...], str]] = {
    "magazine_a": ("box", (0.105, 0.14, 0.004), "mat_painting_a"),
    "magazine_b": ("box", (0.1, 0.135, 0.005), "mat_painting_b"),
    "yellow_jar": ("cylinder", (0.04, 0.06), "mat_yellow_plastic"),
    "red_box": ("box", (0.06, 0.04, 0.03), "mat_red_plastic"),
    "white_candle": ("cylinder", (0.03, 0.045), "mat_ceramic_white"),
    "white_plate": ("cylinder", (0.1, 0.007), "mat_ceramic_white"),
    "blue_case": ("box", (0.05, 0.08, 0.02), "mat_cushion_blue"),
    "green_jar": ("cylinder", (0.035, 0.07), "mat_pot_green"),
    "cream_pillow": ("ellipsoid", (0.17, 0.17, 0.06), "mat_cushion_cream"),
    "yellow_pillow": ("ellipsoid", (0.15, 0.15, 0.055), "mat_cushion_yellow"),
    "black_case": ("box", (0.03, 0.09, 0.012), "mat_black_plastic"),
    "wooden_box": ("box", (0.08, 0.06, 0.05), "mat_wood_dark"),
    "glass": ("cylinder", (0.035, 0.05), "mat_window"),
    "red_cup": ("cylinder", (0.04, 0.05), "mat_red_plastic"),
}
"""Loose room items put down like the targets but not part of the ground truth (they
occlude targets and share their colours): kind -> (geom type, MuJoCo size, room material)."""


def clutter_size(kind: str) -> np.ndarray:
    """(3,) bounding-box extents of a clutter item, metres."""
    t, size, _ = CLUTTER[kind]
    if t in ("box", "ellipsoid"):
        return 2.0 * np.asarray(size, np.float64)
    return np.array([2 * size[0], 2 * size[0], 2 * size[1]])


def clutter_body(kind: str, pos, quat, rgba_of: Mapping[str, tuple]) -> BodyDesc:
    """Free body ``f"clutter_{kind}"`` (instance 0: background) at ``pos``/``quat``;
    ``rgba_of``: the room's material name -> rgba."""
    t, size, mat = CLUTTER[kind]
    g = GeomDesc(name=f"clutter_{kind}", type=t, size=tuple(size), material=mat,
                 rgba=rgba_of[mat], density=400.0)
    return BodyDesc(name=f"clutter_{kind}", geoms=(g,), pos=tuple(float(v) for v in pos),
                    quat=tuple(float(v) for v in quat), free=True, instance=0)


@dataclass(frozen=True)
class Drop:
    """One object about to be dropped."""

    name: str
    """Catalogue object name, or clutter kind."""
    instance: int
    """Instance id (> 0), or 0 for a clutter item."""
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

    @property
    def body(self) -> str:
        """Name of its body in the world."""
        return f"{self.name}_{self.instance}" if self.instance > 0 else f"clutter_{self.name}"


@dataclass(frozen=True)
class Placement:
    """The drops of one scene, seen from one base viewpoint."""

    viewpoint: str
    """Base viewpoint name."""
    drops: tuple[Drop, ...]
    """The objects to drop: clutter items (instance 0) first, then targets in instance
    order."""

    @property
    def targets(self) -> tuple[Drop, ...]:
        return tuple(d for d in self.drops if d.instance > 0)

    @property
    def clutter(self) -> tuple[Drop, ...]:
        return tuple(d for d in self.drops if d.instance == 0)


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
    clutter_range: tuple[int, int] = (2, 6),
    occluder_probability: float = 0.35,
    max_cover: float = 0.6,
    drop_gap_m: tuple[float, float] = (0.01, 0.05),
) -> Placement:
    """Draw one scene's drops.

    ``viewpoints``: (name, left-CCD view) pairs to draw the base viewpoint from;
    ``sizes``: object name -> (3,) bounding-box extents in metres (the objects to choose
    from, in a fixed order). 1-5 distinct objects go onto supports in view, chosen in
    proportion to their visible area, then 2-6 clutter items (``CLUTTER``) put down the
    same way; objects that land close together are dropped one above the other (they may
    end up stacked, leaning or hiding each other). With ``occluder_probability`` a target
    gets one more clutter item put down between it and the camera, partly hiding it.
    Items go elsewhere once their footprints would cover ``max_cover`` of a support."""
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
    kinds = tuple(CLUTTER)
    n_clutter = int(rng.integers(clutter_range[0], clutter_range[1] + 1))
    clutter = rng.choice(len(kinds), size=min(n_clutter, len(kinds)), replace=False)
    # targets first, so that clutter never crowds them out of a small surface
    items = [(names[int(oi)], k + 1, np.asarray(sizes[names[int(oi)]], np.float64))
             for k, oi in enumerate(chosen)]
    items += [(kinds[int(c)], 0, clutter_size(kinds[int(c)])) for c in clutter]
    drops: list[Drop] = []
    placed: list[tuple[np.ndarray, float, float]] = []  # (xy, radius, top z of its drop)
    spare = [k for k in kinds if k not in {it[0] for it in items}]
    eye_xy = cam.T_world_cam[:2, 3]
    used = dict.fromkeys(sup_names, 0.0)  # footprint put down on each support, m^2
    for name, instance, size in items:
        for _ in range(30):  # a support, an orientation and a spot where it fits
            s = by_name[sup_names[int(rng.choice(len(sup_names), p=weights / weights.sum()))]]
            kind = POSE_KINDS[int(rng.choice(len(POSE_KINDS), p=POSE_PROBABILITIES))]
            quat = random_orientation(rng, kind)
            ext = rotated_extents(size, quat)
            area = (s.rect[2] - s.rect[0]) * (s.rect[3] - s.rect[1])
            if used[s.name] > 0 and used[s.name] + ext[0] * ext[1] > max_cover * area:
                continue  # crowded: things would only fall off
            xy = _spot(rng, s, vis[s.name], ext, cam)
            if xy is None:
                continue
            d = _drop(rng, name, instance, xy, size, s, placed, drop_gap_m, pose=kind,
                      quat=quat, height=float(ext[2]))
            if d is not None:
                used[s.name] += ext[0] * ext[1]
                break
        else:
            continue  # fits nowhere in view: leave it out
        if instance > 0:  # targets are numbered 1, 2, ... in the order they are put down
            instance = 1 + sum(d.instance > 0 for d in drops)
            d = replace(d, instance=instance)
        drops.append(d)
        if instance > 0 and spare and rng.random() < occluder_probability:
            # one more item between this target and the camera, partly hiding it
            kind = spare.pop(int(rng.integers(len(spare))))
            osize = clutter_size(kind)
            away = eye_xy - xy
            away /= max(float(np.linalg.norm(away)), 1e-9)
            gap = 0.5 * (float(np.linalg.norm(size[:2])) + float(np.linalg.norm(osize[:2])))
            # (if the two still touch at the start, sim.physics lifts the later one)
            oxy = xy + away * (gap + rng.uniform(0.0, 0.06)) + rng.normal(0.0, 0.02, 2)
            x0, y0, x1, y1 = s.rect
            oq = random_orientation(rng, "upright")
            half = 0.5 * rotated_extents(osize, oq)[:2]
            if np.all(np.array([x0, y0]) + half <= np.array([x1, y1]) - half):
                oxy = np.clip(oxy, np.array([x0, y0]) + half, np.array([x1, y1]) - half)
                od = _drop(rng, kind, 0, oxy, osize, s, placed, drop_gap_m, pose="upright",
                           quat=oq, height=float(rotated_extents(osize, oq)[2]), stack=False)
                if od is not None:
                    drops.append(od)
    drops.sort(key=lambda d: (d.instance > 0, d.instance))
    return Placement(viewpoint=vname, drops=tuple(drops))


def rotated_extents(size, quat) -> np.ndarray:
    """(3,) world-axis extents of a box of extents ``size`` (3,) turned by ``quat``."""
    w, x, y, z = quat
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return np.abs(R) @ np.asarray(size, np.float64)


def _spot(rng: np.random.Generator, s: Support, pts: np.ndarray, ext: np.ndarray,
          cam: CameraView) -> np.ndarray | None:
    """(2,) a point of support ``s`` near one of its visible grid points ``pts`` where an
    object of world extents ``ext`` (3,) fits inside the free area and projects into the
    image; None when it does not fit."""
    x0, y0, x1, y1 = s.rect
    half = 0.5 * ext[:2]
    lo, hi = np.array([x0, y0]) + half, np.array([x1, y1]) - half
    if np.any(lo > hi) or ext[2] > s.clearance:
        return None
    cell = np.array([(x1 - x0) / 8, (y1 - y0) / 8])
    for _ in range(20):
        xy = pts[int(rng.integers(len(pts)))][:2] + rng.uniform(-0.5, 0.5, 2) * cell
        xy = np.clip(xy, lo, hi)
        if in_view(np.array([[*xy, s.z + 0.5 * ext[2]]]), cam, margin_px=4.0)[0]:
            break
    return xy


def _drop(rng: np.random.Generator, name: str, instance: int, xy: np.ndarray,
          size: np.ndarray, s: Support, placed: list, gap: tuple[float, float], *,
          pose: str, quat: np.ndarray, height: float, stack: bool = True) -> Drop | None:
    """A drop at ``xy`` on ``s`` in orientation ``quat`` (of family ``pose``, ``height``
    metres tall); with ``stack``, above anything already dropped whose bounding sphere it
    would overlap (``placed``: (xy, radius, top z), appended to). None when that leaves
    no room under the surface above (``s.clearance``)."""
    radius = 0.5 * float(np.linalg.norm(size))
    kind = pose
    z = s.z + float(rng.uniform(*gap))
    for pxy, pr, ptop in placed if stack else ():
        if np.linalg.norm(pxy - xy) < pr + radius:
            z = max(z, ptop + 0.01)
    if z + height > s.z + s.clearance:
        return None
    placed.append((np.asarray(xy, np.float64), radius, z + 2 * radius))
    return Drop(name=name, instance=instance, pos=(float(xy[0]), float(xy[1]), z),
                quat=tuple(float(v) for v in quat), support=s.name, support_z=float(s.z),
                pose=kind)
