"""The TOF + twin-CCD sensor rig: its frozen configuration (the cameras' own in
``sim.cameras``), its camera geometry, and the ``SensorRig`` that renders Frames.

Rig frame (``T_world_rig``): the TOF's optical centre in OpenCV axes (x right, y down,
z forward). ``ccd_left`` sits at x = -baseline/2, ``ccd_right`` at x = +baseline/2, both
looking along the rig's z axis (a calibrated, rectified rig).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from pfmf.scenes.lighting import Lighting, light_level, preset
from pfmf.sim import gl, noise, registration
from pfmf.sim import lighting as _lighting
from pfmf.sim.cameras import CcdConfig, TofConfig
from pfmf.sim.frame import CameraInfo, Frame

from pfmf.errors import InputError, RenderBackendError, UnknownNameError

#: the rig's MuJoCo camera names, in render order
CAMERA_NAMES: tuple[str, ...] = ("ccd_left", "ccd_right", "tof")


@dataclass(frozen=True)
class RigConfig:
    """The whole rig: one TOF between two CCDs, calibrated together."""

    tof: TofConfig = field(default_factory=TofConfig)
    """The time-of-flight camera."""
    ccd: CcdConfig = field(default_factory=CcdConfig)
    """The two colour cameras."""
    baseline_m: float = 0.1
    """Distance between the two CCD optical centres, metres (TOF in the middle)."""
    ccd_offset_m: tuple[float, float] = (0.0, 0.0)
    """(y, z) offset of both CCDs from the TOF centre in rig axes, metres."""
    noise: bool = True
    """Apply the sensor noise models (False: ideal TOF depth and colour)."""


def pinhole_K(width: int, height: int, hfov_deg: float, vfov_deg: float | None = None) -> np.ndarray:
    """(3, 3) intrinsics with the principal point at the image centre; ``vfov_deg`` None
    gives square pixels."""
    fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    fy = fx if vfov_deg is None else (height / 2.0) / math.tan(math.radians(vfov_deg) / 2.0)
    # OpenCV convention: pixel centres at integer coordinates, so the image centre is at
    # (W - 1) / 2, (H - 1) / 2
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def camera_K(config: RigConfig, name: str) -> np.ndarray:
    """(3, 3) intrinsics of camera ``name`` (``ccd_left``, ``ccd_right``, ``tof``), pixels."""
    if name == "tof":
        t = config.tof
        return pinhole_K(t.width, t.height, t.hfov_deg, t.vfov_deg)
    if name in ("ccd_left", "ccd_right"):
        c = config.ccd
        return pinhole_K(c.width, c.height, c.hfov_deg)
    raise UnknownNameError("camera", name, CAMERA_NAMES)


def camera_size(config: RigConfig, name: str) -> tuple[int, int]:
    """(width, height) of camera ``name``, pixels."""
    if name == "tof":
        return config.tof.width, config.tof.height
    if name in ("ccd_left", "ccd_right"):
        return config.ccd.width, config.ccd.height
    raise UnknownNameError("camera", name, CAMERA_NAMES)


def T_rig_cam(config: RigConfig, name: str) -> np.ndarray:
    """(4, 4) pose of camera ``name`` in the rig frame (OpenCV axes), metres."""
    T = np.eye(4)
    if name == "tof":
        return T
    if name not in ("ccd_left", "ccd_right"):
        raise UnknownNameError("camera", name, CAMERA_NAMES)
    sign = -1.0 if name == "ccd_left" else 1.0
    T[:3, 3] = (sign * config.baseline_m / 2.0, *config.ccd_offset_m)
    return T




@dataclass(frozen=True, eq=False)
class IdealCapture:
    """Noise-free renders of the rig at one instant (the input of the sensor models)."""

    raw_left: np.ndarray
    """(H, W, 3) uint8 BGR render of the left CCD under the lights times ``boost``."""
    raw_right: np.ndarray
    """(H, W, 3) uint8 BGR render of the right CCD under the lights times ``boost``."""
    boost: float
    """Factor the lights were raised by for the colour renders (>= 1; dim rooms)."""
    tof_depth: np.ndarray
    """(h, w) float32 true planar depth at the TOF, metres; NaN where no surface."""
    tof_nir_albedo: np.ndarray
    """(h, w) float32 near-infrared albedo of the surface seen by each TOF pixel."""
    segmentation: np.ndarray
    """(H, W) int32 instance id seen by each left-CCD pixel (0 = room / nothing)."""

    def radiance(self, camera: str, ccd: CcdConfig) -> np.ndarray:
        """(H, W, 3) float32 linear BGR radiance of the true lighting at ``camera``."""
        raw = {"ccd_left": self.raw_left, "ccd_right": self.raw_right}
        if camera not in raw:
            raise UnknownNameError("colour camera", camera, raw)
        return noise.ccd_radiance(raw[camera], boost=self.boost,
                                  table=noise.linearise_table(ccd.gamma), gamma=ccd.gamma)


class SensorRig:
    """Renders a World through the TOF + twin-CCD rig; ``capture`` gives Frames.

    Holds two offscreen renderers (CCD and TOF size); ``close()`` frees them. The rig's
    cameras follow ``world.set_rig_pose`` (in a ``sim.robot.RobotWorld``, the robot's
    joints); lighting is whatever the world's model is set to (``sim.lighting.apply``).
    """

    def __init__(self, world, config: RigConfig | None = None):
        import mujoco

        config = world.rig if config is None else config
        if config != world.rig:
            raise InputError("the SensorRig config differs from the one the world's cameras "
                             "were compiled with; build the world with this RigConfig")
        self.world = world
        self.config = config
        m = world.model
        try:
            self._ccd = mujoco.Renderer(m, config.ccd.height, config.ccd.width)
            self._tof = mujoco.Renderer(m, config.tof.height, config.tof.width)
        except Exception as exc:  # noqa: BLE001  (no GL context: say what to install)
            raise RenderBackendError(f"cannot create offscreen renderers ({exc}); "
                                     f"{gl.PACKAGES_HINT}") from None
        self._geom_type = int(mujoco.mjtObj.mjOBJ_GEOM)
        self._flag_segment = int(mujoco.mjtRndFlag.mjRND_SEGMENT)
        self._flag_idcolor = int(mujoco.mjtRndFlag.mjRND_IDCOLOR)
        self.K = {n: camera_K(config, n) for n in CAMERA_NAMES}
        self._rays = noise.ray_norms(self.K["tof"], config.tof.width, config.tof.height)
        self._normal_table = noise.normal_table()
        self._lin_table = noise.linearise_table(config.ccd.gamma)
        self._normal = preset("normal", world.desc.lamps)
        # per-rig constants of the sensor models: the calibration, the right CCD's
        # quarter-size z-buffer intrinsics, and the CCD table of the last boost
        self._T_cam_tof = {n: self.T_cam_tof(n) for n in CAMERA_NAMES}
        self._K_right4 = registration.scaled_K(self.K["ccd_right"], 0.25)
        self._ccd_tables: dict[float, np.ndarray] = {}
        # look-up tables indexed by geom id + 1 (index 0: nothing hit)
        self._inst_lut = np.concatenate([[0], world.geom_instance]).astype(np.int32)
        self._nir_lut = np.concatenate([[0.0], world.geom_nir_albedo]).astype(np.float32)

    # --- lifetime ---
    def close(self) -> None:
        """Free the renderers (idempotent)."""
        for r in (self._ccd, self._tof):
            r.close()

    def __enter__(self) -> SensorRig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- geometry ---
    def T_cam_tof(self, name: str) -> np.ndarray:
        """(4, 4) transform from the TOF frame to camera ``name`` (the rig calibration)."""
        return np.linalg.inv(T_rig_cam(self.config, name))

    def camera_info(self, name: str) -> CameraInfo:
        """Intrinsics, size and current world pose of camera ``name``."""
        w, h = camera_size(self.config, name)
        return CameraInfo(name=name, K=self.K[name].copy(), width=w, height=h,
                          T_world_cam=self.world.T_world_cam(name))

    # --- ideal renders ---
    def _segment(self, renderer, table: np.ndarray) -> np.ndarray:
        """(H, W) ``table[geom id + 1]`` for the geom each pixel sees (``table[0]``: nothing,
        or not a geom), from one segmentation render of ``renderer``'s current scene.

        The render is ``mujoco.Renderer``'s segmentation pass (the scene's segment and
        id-colour flags on), decoded straight through a look-up table of the scene's geoms
        instead of through the renderer's general (object id, type) image."""
        scene = renderer.scene
        flags = scene.flags.copy()
        scene.flags[self._flag_segment] = True
        scene.flags[self._flag_idcolor] = True
        try:
            rgb = renderer.render()
        finally:
            np.copyto(scene.flags, flags)
        # id colour = segid + 1 in (r, g, b) bytes, little end first; 0: nothing
        n = scene.ngeom
        lut = np.full(max(n + 1, 256), table[0], dtype=table.dtype)
        for geom in scene.geoms[:n]:
            if geom.segid != -1 and geom.objtype == self._geom_type:
                lut[geom.segid + 1] = table[geom.objid + 1]
        r, g, b = cv2.split(rgb)
        if cv2.countNonZero(g) == 0 and cv2.countNonZero(b) == 0:
            return cv2.LUT(r, lut[:256])
        code = r.astype(np.int64) | (g.astype(np.int64) << 8) | (b.astype(np.int64) << 16)
        return lut[code]

    def _depth(self, renderer) -> np.ndarray:
        renderer.enable_depth_rendering()
        try:
            d = renderer.render()
        finally:
            renderer.disable_depth_rendering()
        zfar = self.world.model.vis.map.zfar * self.world.model.stat.extent
        return np.where(d < 0.999 * zfar, d, np.nan).astype(np.float32)

    def render_depth(self, camera: str) -> np.ndarray:
        """(H, W) float32 true planar depth of any rig camera (NaN: nothing), for checks."""
        if camera not in CAMERA_NAMES:
            raise UnknownNameError("camera", camera, CAMERA_NAMES)
        r = self._tof if camera == "tof" else self._ccd
        r.update_scene(self.world.data, camera=camera)
        return self._depth(r)

    def render_ideal(self) -> IdealCapture:
        """The noise-free renders the sensor models start from."""
        m, data = self.world.model, self.world.data
        peak = _lighting.peak_level(m)
        # render dim rooms with the lights raised, scale back in the camera model: the
        # renderer is linear in the lights, and 8 bits would not resolve a dark room
        boost = float(np.clip(0.5 / peak, 1.0, 256.0)) if peak > 0 else 1.0
        if boost != 1.0:
            _lighting.scale_model_lights(m, boost)
        try:
            self._ccd.update_scene(data, camera="ccd_left")
            left = cv2.cvtColor(self._ccd.render(), cv2.COLOR_RGB2BGR)
            seg = self._segment(self._ccd, self._inst_lut)
            self._ccd.update_scene(data, camera="ccd_right")
            right = cv2.cvtColor(self._ccd.render(), cv2.COLOR_RGB2BGR)
        finally:
            if boost != 1.0:
                _lighting.scale_model_lights(m, 1.0 / boost)
        self._tof.update_scene(data, camera="tof")
        tof_depth = self._depth(self._tof)
        alb = self._segment(self._tof, self._nir_lut)
        return IdealCapture(raw_left=left, raw_right=right, boost=boost, tof_depth=tof_depth,
                            tof_nir_albedo=alb, segmentation=seg)

    # --- sensor models ---
    def sense(self, ideal: IdealCapture, *, rng: np.random.Generator, time: float = 0.0
              ) -> Frame:
        """Apply the TOF and CCD models to ``ideal`` (no noise when ``config.noise`` is
        False; draws in order TOF, left CCD, right CCD) and register the depth."""
        cfg = self.config
        Kt = self.K["tof"]
        d_true = ideal.tof_depth
        d_fill = np.where(np.isfinite(d_true), d_true, np.float32(2.0 * cfg.tof.max_range_m))
        cos_inc = noise.cos_incidence(d_fill, Kt, jump_m=cfg.tof.flying_jump_m)
        amp = noise.tof_amplitude(d_true, ideal.tof_nir_albedo, cos_inc, self._rays)
        table = self._ccd_table(ideal.boost)
        if cfg.noise:
            tof = noise.tof_noise(rng, d_true, amp, self._rays, cfg.tof, table=self._normal_table)
        else:
            tof = noise.tof_kernel(d_true, amp, self._rays, cfg.tof, z=None, u_fly=None,
                                   mix=None)
        left, right = (self._ccd_image(raw, table, rng)
                       for raw in (ideal.raw_left, ideal.raw_right))
        size = (cfg.ccd.width, cfg.ccd.height)
        jump = cfg.tof.flying_jump_m
        T_l, T_r = self._T_cam_tof["ccd_left"], self._T_cam_tof["ccd_right"]
        depth, zb_left = registration.register(tof, Kt, self.K["ccd_left"], T_l, size,
                                               jump_m=jump)
        # the right CCD only colours what the left cannot see: a quarter-size z-buffer
        K_r4 = self._K_right4
        size4 = (cfg.ccd.width // 4, cfg.ccd.height // 4)
        _, zb_right = registration.register(tof, Kt, K_r4, T_r, size4, upsample=1,
                                            jump_m=jump, fill=False)
        pts = noise.backproject_valid(tof, Kt)
        colours, source = registration.colour_points(pts, views=[
            (T_l, self.K["ccd_left"], left, self.K["ccd_left"], zb_left),
            (T_r, self.K["ccd_right"], right, K_r4, zb_right)])
        current = _lighting.current(self.world.model)
        return Frame(
            colour=left, colour_right=right, depth=depth, tof_depth=tof,
            K=self.K["ccd_left"].copy(),
            cameras={n: self.camera_info(n) for n in CAMERA_NAMES},
            segmentation=ideal.segmentation, points_tof=pts, points_colour=colours,
            points_source=source, tof_amplitude=amp, instances=dict(self.world.instances),
            lighting=current.to_dict(),
            light_level=light_level(current, reference=self._normal),
            time=float(time))

    def _ccd_table(self, boost: float) -> np.ndarray:
        """``noise.ccd_table`` of this rig's CCD at ``boost`` (the last boost's is kept)."""
        table = self._ccd_tables.get(boost)
        if table is None:
            table = noise.ccd_table(self.config.ccd, boost=boost, lin_table=self._lin_table,
                                    noise=self.config.noise)
            self._ccd_tables = {boost: table}
        return table

    def _ccd_image(self, raw: np.ndarray, table: np.ndarray,
                   rng: np.random.Generator) -> np.ndarray:
        """One CCD's image of render ``raw`` (BGR) through the camera model ``table``."""
        ccd = self.config.ccd
        x = noise.bayer_mosaic(raw) if ccd.bayer else raw
        x = noise.ccd_noise(rng, x, table) if self.config.noise else noise.ccd_apply(x, table, None)
        return noise.demosaic(x) if ccd.bayer else x

    def capture(self, rng: np.random.Generator, *, time: float = 0.0,
                lighting: Lighting | None = None) -> Frame:
        """One Frame of the world as it is now (pose, objects); with ``lighting`` given it
        is applied first and recorded under its own name in the Frame."""
        if lighting is not None:
            _lighting.apply(self.world.model, lighting)
        frame = self.sense(self.render_ideal(), rng=rng, time=time)
        if lighting is None:
            return frame
        return replace(frame, lighting=lighting.to_dict())
