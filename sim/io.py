"""Frame files (shared/DESIGN.md, "Files on disk"): write a Frame to a directory, read it
back.

A frame directory holds ``colour.png``, ``colour_right.png`` (8-bit BGR), ``depth.png``
(16-bit millimetres, registered to ``ccd_left``, 0 = invalid), ``tof_depth.png`` (16-bit
mm, TOF resolution), ``segmentation.png`` (16-bit instance ids), ``frame.json`` (cameras:
``K``, ``width``, ``height``, ``T_world_cam`` in OpenCV axes, MuJoCo ``name``; lighting,
light level, time, instances), ``points.npz`` (the coloured TOF point cloud and the TOF
amplitude; plain arrays, no pickle) and, when the world is given, ``scene.xml`` with its
``textures/``. Every write is atomic; reading names the file and field that is wrong.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from pfmf.sim.frame import CameraInfo, Frame

from pfmf.errors import FileFormatError, InputError
from pfmf.fileio import (
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_png,
    load_npz,
    read_json,
    read_png,
)

FORMAT_VERSION = 1
DEPTH_SCALE_M = 0.001
"""Metres per unit of the 16-bit depth PNGs."""
CAMERA_NAMES = ("ccd_left", "ccd_right", "tof")


def depth_to_mm(depth: np.ndarray) -> np.ndarray:
    """(H, W) float metres (NaN invalid) -> uint16 millimetres (0 invalid)."""
    d = np.asarray(depth, dtype=np.float64)
    mm = np.rint(np.where(np.isfinite(d), d, 0.0) / DEPTH_SCALE_M)
    if np.any(mm > 65535):
        raise InputError(f"depth beyond {65535 * DEPTH_SCALE_M:.3f} m cannot be stored")
    return np.clip(mm, 0, 65535).astype(np.uint16)


def mm_to_depth(mm: np.ndarray) -> np.ndarray:
    """uint16 millimetres (0 invalid) -> float32 metres (NaN invalid)."""
    d = mm.astype(np.float32) * np.float32(DEPTH_SCALE_M)
    d[mm == 0] = np.nan
    return d


def _camera_json(c: CameraInfo) -> dict:
    return {"name": c.name, "K": np.asarray(c.K).tolist(), "width": int(c.width),
            "height": int(c.height), "T_world_cam": np.asarray(c.T_world_cam).tolist()}


def write_frame(directory: str | os.PathLike, frame: Frame, world=None) -> Path:
    """Write ``frame`` (and ``world``'s ``scene.xml`` when given) into ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    if frame.segmentation.size and (frame.segmentation.min() < 0
                                    or frame.segmentation.max() > 65535):
        raise InputError("segmentation ids must be in [0, 65535] to be stored as 16-bit PNG")
    if world is not None:
        world.write_xml(d, "scene.xml")
    atomic_write_png(d / "colour.png", frame.colour)
    atomic_write_png(d / "colour_right.png", frame.colour_right)
    atomic_write_png(d / "depth.png", depth_to_mm(frame.depth))
    atomic_write_png(d / "tof_depth.png", depth_to_mm(frame.tof_depth))
    atomic_write_png(d / "segmentation.png", frame.segmentation.astype(np.uint16))
    buf = io.BytesIO()
    amp = frame.tof_amplitude if frame.tof_amplitude is not None else np.zeros((0, 0), np.float32)
    np.savez_compressed(buf, points_tof=frame.points_tof.astype(np.float32),
                        points_colour=frame.points_colour.astype(np.uint8),
                        points_source=frame.points_source.astype(np.int8),
                        tof_amplitude=amp.astype(np.float32))
    atomic_write_bytes(d / "points.npz", buf.getvalue())
    meta = {
        "version": FORMAT_VERSION,
        "depth_scale_m": DEPTH_SCALE_M,
        "reference_camera": "ccd_left",
        "cameras": {n: _camera_json(c) for n, c in frame.cameras.items()},
        "lighting": frame.lighting,
        "light_level": float(frame.light_level),
        "time": float(frame.time),
        "instances": {str(k): v for k, v in sorted(frame.instances.items())},
    }
    return atomic_write_json(d / "frame.json", meta)


def _camera_from_json(path: Path, name: str, c: object) -> CameraInfo:
    where = f"cameras.{name}"
    if not isinstance(c, dict):
        raise FileFormatError(path, "must be an object", field=where)
    for key in ("K", "width", "height", "T_world_cam"):
        if key not in c:
            raise FileFormatError(path, "missing field", field=f"{where}.{key}")
    try:
        K = np.array(c["K"], dtype=np.float64)
        T = np.array(c["T_world_cam"], dtype=np.float64)
        w, h = int(c["width"]), int(c["height"])
    except (TypeError, ValueError):
        raise FileFormatError(path, "not numeric", field=where) from None
    if K.shape != (3, 3):
        raise FileFormatError(path, f"must be 3 x 3, got shape {K.shape}", field=f"{where}.K")
    if T.shape != (4, 4):
        raise FileFormatError(path, f"must be 4 x 4, got shape {T.shape}",
                              field=f"{where}.T_world_cam")
    return CameraInfo(name=str(c.get("name", name)), K=K, width=w, height=h, T_world_cam=T)


def read_frame(directory: str | os.PathLike) -> Frame:
    """The Frame stored in ``directory`` by ``write_frame`` (depths to the millimetre)."""
    d = Path(directory)
    meta_path = d / "frame.json"
    meta = read_json(meta_path, required=("cameras", "instances"))
    cams = meta["cameras"]
    if not isinstance(cams, dict):
        raise FileFormatError(meta_path, "must be an object", field="cameras")
    for n in CAMERA_NAMES:
        if n not in cams:
            raise FileFormatError(meta_path, "missing field", field=f"cameras.{n}")
    cameras = {n: _camera_from_json(meta_path, n, cams[n]) for n in CAMERA_NAMES}
    left, right, tof = cameras["ccd_left"], cameras["ccd_right"], cameras["tof"]
    shape_l, shape_r, shape_t = (left.height, left.width), (right.height, right.width), \
        (tof.height, tof.width)
    colour = read_png(d / "colour.png", dtype=np.uint8, channels=3, shape=shape_l)
    colour_right = read_png(d / "colour_right.png", dtype=np.uint8, channels=3, shape=shape_r)
    depth = mm_to_depth(read_png(d / "depth.png", dtype=np.uint16, channels=1, shape=shape_l))
    tof_depth = mm_to_depth(read_png(d / "tof_depth.png", dtype=np.uint16, channels=1,
                                     shape=shape_t))
    seg = read_png(d / "segmentation.png", dtype=np.uint16, channels=1,
                   shape=shape_l).astype(np.int32)
    pts_path = d / "points.npz"
    if pts_path.is_file():
        with load_npz(pts_path) as z:
            try:
                pts = z["points_tof"].astype(np.float32)
                pcol = z["points_colour"].astype(np.uint8)
                psrc = z["points_source"].astype(np.int8)
                amp = z["tof_amplitude"].astype(np.float32)
            except (KeyError, ValueError, OSError) as exc:
                raise FileFormatError(pts_path, f"not a valid point file ({exc})") from None
        if pts.ndim != 2 or pts.shape[1:] != (3,) or len(pcol) != len(pts) \
                or len(psrc) != len(pts):
            raise FileFormatError(pts_path, "points_tof, points_colour and points_source "
                                  "must have matching (N, 3), (N, 3), (N,) shapes")
        amp = amp if amp.shape == shape_t else None
    else:  # a frame written by another tool: rebuild the (uncoloured) cloud from tof_depth
        from pfmf.sim.noise import backproject

        ok = np.isfinite(tof_depth)
        pts = backproject(np.where(ok, tof_depth, 0.0), tof.K)[ok]
        pcol = np.zeros((len(pts), 3), np.uint8)
        psrc = np.full(len(pts), -1, np.int8)
        amp = None
    try:
        instances = {int(k): str(v) for k, v in dict(meta["instances"]).items()}
    except (TypeError, ValueError):
        raise FileFormatError(meta_path, "ids must be integers", field="instances") from None
    return Frame(colour=colour, colour_right=colour_right, depth=depth, tof_depth=tof_depth,
                 K=left.K.copy(), cameras=cameras, segmentation=seg, points_tof=pts,
                 points_colour=pcol, points_source=psrc, tof_amplitude=amp,
                 instances=instances, lighting=meta.get("lighting"),
                 light_level=float(meta.get("light_level", 1.0)),
                 time=float(meta.get("time", 0.0)))
