"""Rendering objects on their own: the learning-phase capture (an object shown to the rig
against a plain background, turned through several views and held at several distances)
and the per-target "alone" pixel counts that the ground truth's visible fraction needs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from pfmf.sim.frame import Frame

from pfmf.errors import InputError

#: MuJoCo geom group used to hide geoms from a render (never used by any world)
_HIDDEN_GROUP = 5


def segmentation_renderer(world, camera: str = "ccd_left") -> mujoco.Renderer:
    """A segmentation-mode renderer of ``world`` at the size of rig camera ``camera``."""
    from pfmf.sim.rig import camera_size

    w, h = camera_size(world.rig, camera)
    r = mujoco.Renderer(world.model, height=h, width=w)
    r.enable_segmentation_rendering()
    return r


def instance_segmentation(world, renderer: mujoco.Renderer, camera: str = "ccd_left",
                          *, visible_geoms: np.ndarray | None = None) -> np.ndarray:
    """(H, W) int32 instance ids seen by rig camera ``camera`` (0 = room / nothing).
    With ``visible_geoms`` (ngeom,) bool, every other geom is left out of the render."""
    model = world.model
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[0] = 1
    saved = None
    if visible_geoms is not None:
        saved = model.geom_group.copy()
        model.geom_group[~np.asarray(visible_geoms, bool)] = _HIDDEN_GROUP
    try:
        renderer.update_scene(world.data, camera=world.camera_ids[camera], scene_option=opt)
        seg = renderer.render()
    finally:
        if saved is not None:
            model.geom_group[:] = saved
    obj, typ = seg[..., 0], seg[..., 1]
    is_geom = (typ == int(mujoco.mjtObj.mjOBJ_GEOM)) & (obj >= 0)
    out = np.zeros(obj.shape, np.int32)
    out[is_geom] = world.geom_instance[obj[is_geom]]
    return out


def alone_pixel_counts(world, render_depth, camera: str = "ccd_left") -> dict[int, int]:
    """Instance id -> pixels the target covers in ``camera`` when rendered with every
    other geom (room and other targets) hidden. ``render_depth(camera) -> (H, W)`` depth
    with NaN where nothing is hit (``SensorRig.render_depth``): with only the target
    drawn, its pixels are the finite ones, so no renderer of our own is needed."""
    model = world.model
    visual = model.geom_group == 0
    saved = model.geom_group.copy()
    out = {}
    try:
        for inst in sorted(world.instances):
            model.geom_group[:] = saved
            model.geom_group[visual & (world.geom_instance != inst)] = _HIDDEN_GROUP
            out[int(inst)] = int(np.count_nonzero(np.isfinite(render_depth(camera))))
    finally:
        model.geom_group[:] = saved
    return out


# ----------------------------------------------------------------------------- learning
@dataclass(frozen=True, eq=False)
class LearningView:
    """One capture of the learning phase."""

    frame: Frame
    """The rig frame (``frame.colour`` is the left CCD image the database learns from)."""
    mask: np.ndarray
    """(H, W) bool pixels of the object in the left CCD image."""
    view_index: int
    """Index of the view (0 .. views - 1)."""
    yaw_deg: float
    """Turn of the object about its vertical axis, degrees."""
    pitch_deg: float
    """Tilt of the object's top towards the rig, degrees."""
    distance_m: float
    """Distance from the left CCD to the object's centre, metres."""
    lying: bool = False
    """The object was shown lying on its side (its vertical axis across the image)."""


DEFAULT_DISTANCES_M: tuple[float, ...] = (0.5, 0.7, 1.0, 1.5, 2.2)
"""Distances of the reference pyramid, metres (0.7 m is the main one)."""

_PITCH_CYCLE_DEG = (10.0, 35.0, 20.0, 45.0, 0.0, 30.0, 15.0, 40.0, 5.0, 25.0)
"""Tilts of successive views, degrees (a robot mostly sees objects from above)."""


def view_angles(views: int) -> list[tuple[float, float]]:
    """(yaw, pitch) in degrees of ``views`` views: yaw evenly around the circle, pitch
    cycling through 0-45 degrees."""
    if int(views) != views or views < 1:
        raise InputError(f"views must be a positive integer, got {views!r}")
    return [(360.0 * k / views, _PITCH_CYCLE_DEG[k % len(_PITCH_CYCLE_DEG)])
            for k in range(int(views))]


def _capture_world(obj, rig_config, backdrop_m: float, quality: str):
    from pfmf.scenes.description import BodyDesc, GeomDesc, LampDesc, MaterialDesc, WorldDesc
    from pfmf.scenes.spec import compose_world
    from pfmf.scenes.viewpoints import look_at
    from pfmf.sim.world import build_world

    wall = MaterialDesc("capture_backdrop", rgba=(0.55, 0.56, 0.58, 1.0), specular=0.0,
                        nir_albedo=0.7)
    backdrop = BodyDesc("backdrop", geoms=(
        GeomDesc("backdrop_wall", "box", (4.0, 0.02, 3.0), pos=(0.0, backdrop_m, 1.2),
                 material="capture_backdrop", rgba=wall.rgba),))
    lamps = (LampDesc("key", (0.8, -0.5, 2.4), (-0.3, 0.6, -0.7), cutoff_deg=70,
                      diffuse=(0.65, 0.63, 0.6)),
             LampDesc("fill", (-1.2, 0.2, 1.8), (0.6, 0.5, -0.4), cutoff_deg=70,
                      diffuse=(0.35, 0.35, 0.36)))
    room = WorldDesc("capture", bodies=(backdrop,), lamps=lamps, materials=(wall,),
                     extent=backdrop_m + 2.0)
    desc = compose_world(room, [(obj, 1, (0.0, 1.0, 1.2), (1.0, 0.0, 0.0, 0.0))],
                         name=f"capture_{obj.name}")
    T_world_rig = look_at((0.0, 0.0, 1.2), (0.0, 1.0, 1.2))
    world = build_world(desc, rig=rig_config, T_world_rig=T_world_rig, quality=quality)
    world.model.opt.gravity[:] = 0.0  # the object is held, it does not fall
    return world


def object_quat(yaw_deg: float, pitch_deg: float, *, lying: bool = False) -> np.ndarray:
    """(w, x, y, z) of an object turned by ``yaw_deg`` about world z, then tilted top
    towards the rig (which looks along world +y) by ``pitch_deg`` about world x. ``lying``:
    first laid on its side (90 degrees about the viewing axis, world y), so that the turn
    swings its long axis across the table and the tilt shows it from above, as a robot
    sees an object lying on a table."""
    from pfmf.scenes.placement import axis_angle_quat, quat_mul

    q = quat_mul(axis_angle_quat((1, 0, 0), np.radians(pitch_deg)),
                 axis_angle_quat((0, 0, 1), np.radians(yaw_deg)))
    if lying:
        q = quat_mul(q, axis_angle_quat((0, 1, 0), np.pi / 2))
    return q / np.linalg.norm(q)


def capture_object(
    name: str,
    *,
    rig_config,
    rng: np.random.Generator,
    views: int = 10,
    distances: Sequence[float] = DEFAULT_DISTANCES_M,
    lighting: str = "normal",
    quality: str = "fast",
    lying_views: int = 0,
) -> list[LearningView]:
    """Show catalogue object ``name`` to the rig as a user would: floating (no gravity)
    in front of a plain backdrop, centred on the left CCD's optical axis, turned through
    ``views`` (yaw, pitch) views at each of ``distances`` metres, then ``lying_views``
    more laid on its side (``object_quat(..., lying=True)``; yaws between the upright
    ones'). Returns the ``(views + lying_views) * len(distances)`` captures,
    distance-major, each with the object's mask."""
    from pfmf.scenes.catalogue import get_object
    from pfmf.scenes.lighting import preset as lighting_preset
    from pfmf.sim import lighting as lighting_mod
    from pfmf.sim.rig import SensorRig

    dists = [float(d) for d in distances]
    if not dists or min(dists) < 0.3 or max(dists) > 4.0:
        raise InputError(f"distances must be in [0.3, 4.0] m, got {list(distances)}")
    obj = get_object(name)
    world = _capture_world(obj, rig_config, backdrop_m=max(dists) + 1.5, quality=quality)
    lighting_mod.apply(world.model, lighting_preset(lighting, world.desc.lamps))
    T_ccd = world.T_world_cam("ccd_left")
    sensor = SensorRig(world, rig_config)
    if int(lying_views) != lying_views or lying_views < 0:
        raise InputError(f"lying_views must be an integer >= 0, got {lying_views!r}")
    poses = [(yaw, pitch, False) for yaw, pitch in view_angles(views)]
    if lying_views:
        step = 180.0 / lying_views  # a lying object looks the same turned by 180 degrees
        poses += [(step * (j + 0.5), pitch, True)
                  for j, (_, pitch) in enumerate(view_angles(int(lying_views)))]
    body = f"{name}_1"
    out = []
    for d in dists:
        centre = T_ccd[:3, 3] + d * T_ccd[:3, 2]
        for k, (yaw, pitch, lying) in enumerate(poses):
            world.set_body_pose(body, centre, object_quat(yaw, pitch, lying=lying))
            frame = sensor.capture(rng)
            out.append(LearningView(frame=frame, mask=frame.segmentation == 1, view_index=k,
                                    yaw_deg=yaw, pitch_deg=pitch, distance_m=d, lying=lying))
    return out
