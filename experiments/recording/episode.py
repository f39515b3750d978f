"""Recordings of closed-loop follow episodes (``pfmf follow --rrd``), on a ``RerunObserver``'s
stream beside what the observer logs of the first head's frames and tracker.

Every head of the episode drives its own run; each is logged under its own entity path so
that heads compare in one view. Per tick (timelines ``frame`` = the tick and ``sim_time``,
the episode's simulated time; a head's later run is filed at the same times)::

    world/follow/target/path                 LineStrips3D, the target's true path so far
                                             (its centre of mass, world metres)
    world/follow/target/position             Points3D, the target now
    world/follow/<head>/base                 Transform3D T_world_base (MuJoCo body
                                             ``robot_base``: x forward, y left, z up)
    world/follow/<head>/base/pan             Transform3D T_base_pan (``robot_pan``)
    world/follow/<head>/base/pan/tilt        Transform3D T_pan_tilt (``robot_tilt``)
    .../<link>/shapes/{boxes,cylinders}      the link's MuJoCo geoms in its frame (static)
    .../tilt/ccd_left                        Transform3D T_tilt_ccd + Pinhole (static): the
                                             reference CCD's frustum, coloured per head
    .../tilt/ccd_left/view/colour            Image (JPEG) the head's capture
    .../tilt/ccd_left/view/box               Boxes2D, the head's box (its colour)
    .../tilt/ccd_left/view/true_box          Boxes2D, the true box (white)
    plots/follow/<quantity>/<head>           Scalars: ``QUANTITIES``

The transforms come from MuJoCo's body poses at the capture (``RobotWorld.link_poses``),
so the recorded head turns as the simulated one did. The angles are follow.json's rows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr

FOLLOW = "world/follow"
PLOTS = "plots/follow"

#: quantity -> (its follow.json row field, None for the neck's actual rates; its title)
QUANTITIES: dict[str, tuple[str | None, str]] = {
    "error_deg": ("error_deg", "Angle to the target, deg"),
    "pan_error_deg": ("pan_error_deg", "Pan error, deg"),
    "tilt_error_deg": ("tilt_error_deg", "Tilt error, deg"),
    "pan_deg": ("pan_deg", "Pan angle, deg"),
    "tilt_deg": ("tilt_deg", "Tilt angle, deg"),
    "pan_cmd_deg_s": ("pan_cmd_deg_s", "Pan rate commanded, deg/s"),
    "tilt_cmd_deg_s": ("tilt_cmd_deg_s", "Tilt rate commanded, deg/s"),
    "pan_rate_deg_s": (None, "Pan rate actual, deg/s"),
    "tilt_rate_deg_s": (None, "Tilt rate actual, deg/s"),
    "iou": ("iou", "IoU of the head's box with the true box"),
}
"""The per-head time series, ``plots/follow/<quantity>/<head>``."""

#: the links drawn, parent first: entity part -> MuJoCo body
LINKS: tuple[tuple[str, str], ...] = (("base", "robot_base"), ("pan", "robot_pan"),
                                      ("tilt", "robot_tilt"))

#: head colours (RGB), in the order heads are first logged
HEAD_COLOURS: tuple[tuple[int, int, int], ...] = (
    (0, 200, 255), (255, 90, 60), (120, 220, 60), (230, 80, 220), (255, 200, 0),
    (170, 170, 170), (80, 120, 255), (0, 170, 130))
GEOM_KINDS = {6: "boxes", 5: "cylinders"}
"""MuJoCo geom types drawn (``mjtGeom.mjGEOM_BOX``, ``mjGEOM_CYLINDER``) -> entity name."""
_TRUE_RGB = (255, 255, 255)
_TARGET_RGB = (255, 60, 200)


def _part(name: str) -> str:
    return rr.escape_entity_path_part(str(name))


def link_path(head: str, link: str = "tilt") -> str:
    """Entity path of ``head``'s ``link`` (``base``, ``pan`` or ``tilt``)."""
    parts = [p for p, _ in LINKS]
    return f"{FOLLOW}/{_part(head)}/" + "/".join(parts[:parts.index(link) + 1])


def camera_path(head: str) -> str:
    """Entity path of ``head``'s reference CCD (the pinhole on its tilt link)."""
    return f"{link_path(head)}/ccd_left"


def eye_beside(base_xy, yaw_deg: float, *, left_m: float = 1.7, ahead_m: float = 0.3,
               up_m: float = 2.3, look_m: float = 1.3) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(position, look target) of a 3D view's eye ``left_m`` to the left of, ``ahead_m``
    ahead of and ``up_m`` above a robot at ``base_xy`` (metres) heading ``yaw_deg``,
    looking at a point ``look_m`` in front of it at table height: the robot, its turning
    head and the room it faces in one view."""
    c, s = float(np.cos(np.radians(yaw_deg))), float(np.sin(np.radians(yaw_deg)))
    x, y = (float(v) for v in base_xy)
    return ((x + ahead_m * c - left_m * s, y + ahead_m * s + left_m * c, up_m),
            (x + look_m * c, y + look_m * s, 0.7))


def _transform(T: np.ndarray) -> rr.Transform3D:
    T = np.asarray(T, np.float64)
    return rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3])


def link_shapes(model, body: str) -> dict[str, dict]:
    """The box and cylinder geoms of MuJoCo body ``body`` in its own frame -> kind ->
    {"centres" (M, 3), "quats" (M, 4) xyzw, "sizes" (M, 3) half sizes / (radius,
    half length, 0), "rgba" (M, 4) uint8}."""
    b = model.body(body).id
    out: dict[str, dict[str, list]] = {}
    for g in np.flatnonzero(model.geom_bodyid == b):
        kind = GEOM_KINDS.get(int(model.geom_type[g]))
        if kind is None:
            continue
        m = int(model.geom_matid[g])
        rgba = model.mat_rgba[m] if m >= 0 else model.geom_rgba[g]
        q = model.geom_quat[g]
        a = out.setdefault(kind, {"centres": [], "quats": [], "sizes": [], "rgba": []})
        a["centres"].append(np.array(model.geom_pos[g], np.float64))
        a["quats"].append(np.array([q[1], q[2], q[3], q[0]], np.float64))
        a["sizes"].append(np.array(model.geom_size[g], np.float64))
        a["rgba"].append(np.round(np.clip(rgba, 0, 1) * 255).astype(np.uint8))
    return {k: {f: np.asarray(v) for f, v in a.items()} for k, a in out.items()}


class EpisodeRecording:
    """Logs the heads' runs of one follow episode through ``observer`` (a
    ``recording.observer.RerunObserver``: its stream and its timelines); ``model``: the
    episode's ``mujoco.MjModel`` (the robot's geoms); ``desc``: its ``WorldDesc``, whose
    fixed room is logged (``recording.world``).

    ``log_tick`` once per head and tick; the target's path is taken from the first head
    logged (every run of an episode moves the target alike)."""

    def __init__(self, observer, model, desc=None, *, jpeg_quality: int = 80):
        self.observer, self.rec, self.model = observer, observer.rec, model
        if desc is not None:
            observer.log_world(desc)
        self.jpeg_quality = int(jpeg_quality)
        self.heads: list[str] = []
        self._path: list[list[float]] = []
        self._static_done = False

    def _log_static(self) -> None:
        rec = self.rec
        rec.log(f"{FOLLOW}/target/path", rr.LineStrips3D.from_fields(
            colors=[_TARGET_RGB], radii=[0.006]), static=True)
        self._static_done = True

    def _add_head(self, head: str, T_tilt_ccd: np.ndarray, K: np.ndarray,
                  size: tuple[int, int]) -> None:
        rec = self.rec
        rgb = HEAD_COLOURS[len(self.heads) % len(HEAD_COLOURS)]
        self.heads.append(head)
        h = _part(head)
        for q in QUANTITIES:
            rec.log(f"{PLOTS}/{q}/{h}", rr.SeriesLines(colors=[rgb], names=[head],
                                                       widths=[2.0]), static=True)
        for part, body in LINKS:
            path = link_path(head, part)
            rec.log(path, rr.TransformAxes3D(0.12), static=True)
            for kind, a in link_shapes(self.model, body).items():
                common = {"centers": a["centres"], "quaternions": a["quats"],
                          "colors": a["rgba"], "fill_mode": rr.components.FillMode.Solid}
                if kind == "boxes":
                    shape = rr.Boxes3D(half_sizes=a["sizes"], **common)
                else:
                    shape = rr.Cylinders3D(radii=a["sizes"][:, 0],
                                           lengths=2.0 * a["sizes"][:, 1], **common)
                rec.log(f"{path}/shapes/{kind}", shape, static=True)
        cam = camera_path(head)
        rec.log(cam, _transform(T_tilt_ccd), static=True)
        rec.log(cam, rr.Pinhole(image_from_camera=np.asarray(K, np.float64),
                                resolution=list(size), camera_xyz=rr.ViewCoordinates.RDF,
                                image_plane_distance=0.3, color=[*rgb, 255]), static=True)

    def colour_of(self, head: str) -> tuple[int, int, int]:
        """The head's colour (RGB) in the recording."""
        return HEAD_COLOURS[self.heads.index(head) % len(HEAD_COLOURS)]

    def log_tick(self, head: str, k: int, frame, row: Mapping, links: Mapping[str, np.ndarray],
                 neck_rates_rad_s: Sequence[float]) -> None:
        """Head ``head``'s tick ``k``: ``frame`` (its capture), ``row`` (its follow.json
        row), ``links`` (``RobotWorld.link_poses()`` at the capture) and the neck's actual
        (pan, tilt) rates at the capture, rad/s."""
        rec = self.rec
        if not self._static_done:
            self._log_static()
        if head not in self.heads:
            T_tilt_ccd = np.linalg.inv(links["robot_tilt"]) @ frame.T_world_ccd
            h, w = np.shape(frame.colour)[:2]
            self._add_head(head, T_tilt_ccd, frame.K, (w, h))
        self.observer.set_frame(k)
        hp = _part(head)
        for q, (field, _) in QUANTITIES.items():
            if field is None:
                v = np.degrees(neck_rates_rad_s[0 if q.startswith("pan") else 1])
            else:
                v = row[field]
            if v is not None and np.isfinite(v):
                rec.log(f"{PLOTS}/{q}/{hp}", rr.Scalars(float(v)))
        parent = np.eye(4)
        for part, body in LINKS:
            T = links[body]
            rec.log(link_path(head, part), _transform(np.linalg.inv(parent) @ T))
            parent = T
        if head == self.heads[0]:
            self._path.append([float(v) for v in row["target"]])
            rec.log(f"{FOLLOW}/target/path", rr.LineStrips3D([self._path]))
            rec.log(f"{FOLLOW}/target/position", rr.Points3D(
                [row["target"]], colors=[_TARGET_RGB], radii=0.03, labels=["target"]))
        if not self.observer.keeps(k):
            return
        view = f"{camera_path(head)}/view"
        rec.log(f"{view}/colour", rr.Image(np.ascontiguousarray(frame.colour),
                                           color_model="BGR").compress(
                                               jpeg_quality=self.jpeg_quality))
        for name, box, rgb in (("box", row["box"], self.colour_of(head)),
                               ("true_box", row["gt_box"], _TRUE_RGB)):
            arr = np.zeros((0, 4)) if box is None else np.asarray(box, float).reshape(1, 4)
            rec.log(f"{view}/{name}", rr.Boxes2D(
                array=arr, array_format=rr.Box2DFormat.XYWH,
                labels=[head if name == "box" else "true"] * len(arr), colors=[rgb],
                radii=1.5, show_labels=True, draw_order=30.0))
