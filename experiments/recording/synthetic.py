"""A small, geometrically consistent synthetic rig frame and particle run (numpy only).

For checking and benchmarking recordings without MuJoCo: a room corner (floor, back wall)
with one box-shaped target in front of the rig, seen by the TOF and the two CCDs with the
intrinsics of ``sim.rig``'s defaults; depth, point cloud, colours and segmentation agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pfmf.sim.frame import CameraInfo, Frame

_CV_FROM_ZUP = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class SyntheticScene:
    """Geometry of the synthetic scene, in the rig (TOF, OpenCV axes) frame."""

    wall_z_m: float = 3.0
    """Distance of the back wall along the optical axis, metres."""
    floor_y_m: float = 0.6
    """Height of the rig above the floor (floor plane y = +floor_y_m), metres."""
    target_centre_m: tuple[float, float, float] = (0.1, 0.25, 1.3)
    """Centre of the target's front face, metres."""
    target_size_m: tuple[float, float] = (0.25, 0.3)
    """Width and height of the target's front face, metres."""
    baseline_m: float = 0.1
    """Distance between the two CCDs, metres."""


def _K(width: int, height: int, hfov_deg: float, vfov_deg: float) -> np.ndarray:
    fx = width / 2 / np.tan(np.radians(hfov_deg) / 2)
    fy = height / 2 / np.tan(np.radians(vfov_deg) / 2)
    return np.array([[fx, 0, width / 2], [0, fy, height / 2], [0, 0, 1.0]])


def _raycast(K: np.ndarray, w: int, h: int, cam_x: float, s: SyntheticScene):
    """Planar depth (h, w) and surface id (0 wall, 1 floor, 2 target) from camera at x=cam_x."""
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    rx = (u - K[0, 2]) / K[0, 0]
    ry = (v - K[1, 2]) / K[1, 1]
    z = np.full((h, w), s.wall_z_m)
    sid = np.zeros((h, w), np.int32)
    with np.errstate(divide="ignore"):
        zf = np.where(ry > 1e-6, s.floor_y_m / ry, np.inf)
    floor = zf < z
    z[floor], sid[floor] = zf[floor], 1
    cx, cy, cz = s.target_centre_m
    tw, th = s.target_size_m
    X, Y = rx * cz + cam_x, ry * cz
    hit = (np.abs(X - cx) < tw / 2) & (np.abs(Y - cy) < th / 2) & (cz < z)
    z[hit], sid[hit] = cz, 2
    return z, sid, rx, ry


def _shade(sid: np.ndarray, rx: np.ndarray, ry: np.ndarray, z: np.ndarray, light: float,
           rng: np.random.Generator) -> np.ndarray:
    """BGR uint8 colours of the three surfaces (checker wall, wood floor, red target)."""
    X, Y = rx * z, ry * z
    checker = ((np.floor(X / 0.25) + np.floor(Y / 0.25)) % 2)[..., None]
    wall = 150 + 40 * checker * np.array([1.0, 1.0, 1.0])
    floor = np.array([60.0, 100.0, 150.0]) * (0.8 + 0.2 * np.sin(X * 30)[..., None])
    target = np.array([40.0, 40.0, 210.0]) * (0.85 + 0.15 * checker)
    img = np.where((sid == 0)[..., None], wall, np.where((sid == 1)[..., None], floor, target))
    img = img * light + rng.normal(0.0, 3.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def synthetic_frame(rng: np.random.Generator, *, light_level: float = 1.0,
                    T_world_rig: np.ndarray | None = None,
                    scene: SyntheticScene = SyntheticScene()) -> Frame:
    """A Frame of the synthetic scene (TOF 176 x 144, CCDs 640 x 480), instance 1 = "target"."""
    s = scene
    if T_world_rig is None:
        T_world_rig = np.eye(4)
        T_world_rig[:3, :3] = _CV_FROM_ZUP.T
        T_world_rig[:3, 3] = (0.0, 0.0, s.floor_y_m)
    Kc, Kt = _K(640, 480, 60.0, 46.8), _K(176, 144, 43.6, 34.6)
    cams = {}
    for name, K, w, h, dx in (("ccd_left", Kc, 640, 480, -s.baseline_m / 2),
                              ("ccd_right", Kc, 640, 480, s.baseline_m / 2),
                              ("tof", Kt, 176, 144, 0.0)):
        T_rig_cam = np.eye(4)
        T_rig_cam[0, 3] = dx
        cams[name] = CameraInfo(name, K, w, h, T_world_rig @ T_rig_cam)
    zl, sl, rxl, ryl = _raycast(Kc, 640, 480, -s.baseline_m / 2, s)
    zr, sr, rxr, ryr = _raycast(Kc, 640, 480, s.baseline_m / 2, s)
    zt, _, rxt, ryt = _raycast(Kt, 176, 144, 0.0, s)
    colour = _shade(sl, rxl, ryl, zl, light_level, rng)
    colour_right = _shade(sr, rxr, ryr, zr, light_level, rng)
    tof = (zt + rng.normal(0.0, 0.01, zt.shape)).astype(np.float32)
    pts = np.stack([rxt * tof, ryt * tof, tof], axis=-1).reshape(-1, 3).astype(np.float32)
    # colour each TOF point from the left CCD (shifted by +baseline/2 in its frame)
    u = Kc[0, 0] * (pts[:, 0] + s.baseline_m / 2) / pts[:, 2] + Kc[0, 2]
    v = Kc[1, 1] * pts[:, 1] / pts[:, 2] + Kc[1, 2]
    inside = (u >= 0) & (u < 640) & (v >= 0) & (v < 480)
    ui, vi = np.clip(u.astype(int), 0, 639), np.clip(v.astype(int), 0, 479)
    pcol = np.where(inside[:, None], colour[vi, ui], 0).astype(np.uint8)
    depth = zl.astype(np.float32)
    depth[:, :6] = np.nan  # the registered TOF does not cover the left border
    return Frame(colour=colour, colour_right=colour_right, depth=depth, tof_depth=tof, K=Kc,
                 cameras=cams, segmentation=np.where(sl == 2, 1, 0).astype(np.int32),
                 points_tof=pts, points_colour=pcol,
                 points_source=np.where(inside, 0, -1).astype(np.int8),
                 instances={1: "target"}, light_level=float(light_level))


def target_box(frame: Frame) -> tuple[float, float, float, float]:
    """(x, y, w, h) pixel box of instance 1 in ``frame.segmentation``."""
    ys, xs = np.nonzero(frame.segmentation == 1)
    return (float(xs.min()), float(ys.min()), float(xs.max() - xs.min() + 1),
            float(ys.max() - ys.min() + 1))


def converging_particles(rng: np.random.Generator, box_xywh, n: int, iteration: int,
                         size: tuple[int, int] = (640, 480)) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) particles drawn ever closer to the box centre and their (n,) likelihoods."""
    x, y, w, h = box_xywh
    centre = np.array([x + w / 2, y + h / 2])
    spread = np.array(size, float) / (1.0 + 2.0 * iteration)
    xy = np.clip(centre + rng.normal(0.0, 1.0, (n, 2)) * spread, 0, np.array(size) - 1)
    d2 = np.sum(((xy - centre) / np.array([w, h])) ** 2, axis=1)
    return xy, np.exp(-2.0 * d2)
