"""The lighting sweep's sequence: what is rendered (the stage, the paths, the lighting ramp).

The sequence: the living room, the target object on the coffee table, the rig about a metre
away. Motion ``carry``: the object is carried to and fro along the table (one sinusoidal
cycle over the sweep, at most ~1 cm per frame, turning to and fro by 20 degrees about its
vertical axis, its front towards the rig); ``pan``: the object stands still (turning by
11 degrees) and the rig pans across it. The lighting ramps linearly
from ``normal`` to ``dark`` (or ``different_colour``) over the frames (``scenes.lighting.ramp``)
and then stays at the end lighting for the last ``hold`` frames (default a sixth), so that
the dark end of the summary's weights, and part of the dark half, is the end lighting
itself rather than the last steps of the ramp.
Ground truth is the tight box of the target's pixels in the segmentation.

A sweep is configured by ``SweepConfig``; ``render_sequence`` renders its frames one at a
time with the true box of each; ``stream_seed`` derives every random stream of a sweep
from its seed and names. The tracking and scoring are in ``sweep.tracking``, the fixed
levels in ``sweep.levels``.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from pfmf.experiments.peers import PEER_NAMES
from pfmf.scenes import lighting as L
from pfmf.scenes.catalogue import OBJECT_NAMES, get_object
from pfmf.scenes.room import living_room, supports_of
from pfmf.scenes.viewpoints import look_at
from pfmf.sim.lighting import apply as apply_lighting
from pfmf.sim.rig import RigConfig, SensorRig
from pfmf.sim.world import build_world

from pfmf.errors import InputError, UnknownNameError

TARGETS = ("dark", "different_colour")
MOTIONS = ("carry", "pan")
PF_TRACKERS = ("proposed", "colour_only", "extended")
"""The particle-filter trackers: the paper's two and ours (``extended``: its preset's tracker
section, the loop's motion settings; docs/results/follow.md)."""
DEFAULT_TRACKERS = ("proposed", "colour_only", "camshift", "mil", "csrt", "kcf")
#: the sweep's stage: the coffee table seen from about a metre east of it
TABLE_CENTRE = (-0.75, 0.0)
RIG_EYE = (0.25, 0.0, 1.05)
#: yaw that turns the catalogue objects' body y axis (the front of the boxes) to the rig
BASE_YAW = np.pi / 2
INSTANCE = 1


@dataclass(frozen=True)
class SweepConfig:
    """One lighting sweep."""

    object: str
    """Target object (catalogue name)."""
    frames: int
    """Frames in the sequence (count, >= 2)."""
    to: str = "dark"
    """Lighting at the end of the ramp: ``dark`` or ``different_colour``."""
    motion: str = "carry"
    """``carry`` (object moves along the table) or ``pan`` (the rig pans)."""
    trackers: tuple[str, ...] = DEFAULT_TRACKERS
    """Trackers run side by side (ours first)."""
    plugins: tuple[tuple[str, str], ...] = ()
    """User trackers run after them: (name, ``package.module:factory``) each
    (``experiments.plugins``, docs/plugins.md)."""
    seed: int = 0
    """Seed of the sensor noise and of every tracker's random stream."""
    quality: str = "fast"
    """Render quality preset of ``sim.world``."""
    hold: int | None = None
    """Frames at the end lighting after the ramp (count, >= 0; the ramp takes the others).
    None: a sixth of the frames (``default_hold``), so that the dark end is frames at the
    end lighting and not the last steps of the ramp."""

    def __post_init__(self) -> None:
        if self.object not in OBJECT_NAMES:
            raise UnknownNameError("object", self.object, OBJECT_NAMES)
        if int(self.frames) != self.frames or self.frames < 2:
            raise InputError(f"--frames must be an integer >= 2, got {self.frames!r}")
        if self.to not in TARGETS:
            raise UnknownNameError("sweep end lighting", self.to, TARGETS)
        if self.hold is not None and (int(self.hold) != self.hold or not
                                      0 <= self.hold <= self.frames - 2):
            raise InputError(f"--hold must be an integer from 0 to frames - 2 = "
                             f"{self.frames - 2} (the ramp needs 2 frames), got {self.hold!r}")
        if self.motion not in MOTIONS:
            raise UnknownNameError("motion", self.motion, MOTIONS)
        for t in self.trackers:
            if t not in PF_TRACKERS + PEER_NAMES:
                raise UnknownNameError("tracker", t, PF_TRACKERS + PEER_NAMES)
        for name, _ in self.plugins:
            if name in PF_TRACKERS + PEER_NAMES:
                raise InputError(f"user tracker name {name!r} is a built-in tracker's; give "
                                 "another with name=package.module:factory")


def stream_seed(seed: int, *names: str) -> np.random.Generator:
    """A random stream from the run seed and names alone (order of trackers irrelevant)."""
    words = [int(seed) & 0xFFFFFFFF, int(seed) >> 32] + [zlib.crc32(s.encode()) for s in names]
    return np.random.default_rng(np.random.SeedSequence(words))


def default_hold(frames: int) -> int:
    """Frames held at the end lighting when ``SweepConfig.hold`` is None: a sixth."""
    return max(0, min(frames // 6, frames - 2))


def hold_frames(cfg: SweepConfig) -> int:
    """The sweep's frames at the end lighting (``SweepConfig.hold`` or its default)."""
    return default_hold(cfg.frames) if cfg.hold is None else int(cfg.hold)


# --- the stage -------------------------------------------------------------------------------

def object_path(n: int, motion: str) -> tuple[np.ndarray, np.ndarray]:
    """Per frame the object's (x, y) on the table (n, 2) metres and yaw (n,) radians."""
    t = np.arange(n) / max(n - 1, 1)
    if motion == "pan":
        xy = np.tile(np.asarray(TABLE_CENTRE, float), (n, 1))
        return xy, BASE_YAW + 0.2 * np.sin(2 * np.pi * t)
    amp = min(0.28, 0.009 * max(n - 1, 1) / (2 * np.pi))  # <= 9 mm per frame
    xy = np.c_[np.full(n, TABLE_CENTRE[0]), TABLE_CENTRE[1] + amp * np.sin(2 * np.pi * t)]
    return xy, BASE_YAW + 0.35 * np.sin(2 * np.pi * t)


def rig_path(n: int, motion: str) -> np.ndarray:
    """Per frame the rig pose T_world_rig (n, 4, 4): fixed (carry) or panning (pan)."""
    t = np.arange(n) / max(n - 1, 1)
    swing = 0.18 * np.sin(2 * np.pi * t) if motion == "pan" else np.zeros(n)
    return np.stack([look_at(RIG_EYE, (TABLE_CENTRE[0], TABLE_CENTRE[1] + s, 0.5))
                     for s in swing])


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))


def gt_box(segmentation: np.ndarray, instance: int) -> tuple[float, float, float, float] | None:
    """Tight (x, y, w, h) box of ``instance`` in the segmentation (None when not seen)."""
    ys, xs = np.nonzero(np.asarray(segmentation) == instance)
    if xs.size == 0:
        return None
    x0, y0 = int(xs.min()), int(ys.min())
    return float(x0), float(y0), float(xs.max() + 1 - x0), float(ys.max() + 1 - y0)


@dataclass(frozen=True, eq=False)
class SweepFrame:
    """One rendered frame of a sequence with what scoring needs."""

    t: int
    """Frame index."""
    frame: object
    """The ``sim.frame.Frame``."""
    light_level: float
    """Light level (1 = normal)."""
    gt_box: tuple[float, float, float, float] | None
    """True box of the target, pixels (None when not visible)."""


def build_stage(obj: str, *, quality: str):
    """The compiled world (living room + target on the coffee table) and its lamps."""
    room = living_room()
    table = next(s for s in supports_of(room) if s.name == "coffee_table")
    asset = get_object(obj)
    z = table.z - float(asset.rest_height_m) + 0.002
    frag = asset.world_fragment(INSTANCE, (TABLE_CENTRE[0], TABLE_CENTRE[1], z),
                                yaw_quat(BASE_YAW))
    desc = room.merged(frag, name=f"sweep_{obj}")
    world = build_world(desc, rig=RigConfig(), T_world_rig=rig_path(1, "carry")[0],
                        quality=quality)
    return world, desc.lamps, z


def lighting_schedule(lamps, to: str, n: int, *, levels: Sequence[float] | None = None,
                      hold: int = 0):
    """(lightings, light levels): the ramp normal -> ``to`` over ``n - hold`` frames, then
    ``hold`` frames at ``to``; or, with ``levels``, normal scaled to each level."""
    normal = L.preset("normal", lamps)
    if levels is not None:
        seq = [normal.scaled(float(v), name=f"level {v:g}") for v in levels]
    else:
        if not 0 <= hold <= max(n - 2, 0):
            raise InputError(f"hold must be in [0, {max(n - 2, 0)}] frames (the ramp needs 2 "
                             f"of the {n}), got {hold}")
        end = L.preset(to, lamps)
        seq = L.ramp(normal, end, n - hold) + [end] * hold
    return seq, [float(L.light_level(x, reference=normal)) for x in seq]


def render_sequence(cfg: SweepConfig, rng: np.random.Generator, *,
                    lightings=None, n: int | None = None) -> Iterator[SweepFrame]:
    """Render the sweep's frames one at a time (nothing is kept)."""
    n = cfg.frames if n is None else n
    world, lamps, z = build_stage(cfg.object, quality=cfg.quality)
    if lightings is None:
        hold = hold_frames(cfg) if n == cfg.frames else default_hold(n)
        lightings, levels = lighting_schedule(lamps, cfg.to, n, hold=hold)
    else:
        normal = L.preset("normal", lamps)
        levels = [float(L.light_level(x, reference=normal)) for x in lightings]
    xy, yaw = object_path(n, cfg.motion)
    rigs = rig_path(n, cfg.motion)
    rig = SensorRig(world, world.rig)
    body = f"{cfg.object}_{INSTANCE}"
    for k in range(n):
        world.set_body_pose(body, (xy[k, 0], xy[k, 1], z), yaw_quat(yaw[k]))
        world.set_rig_pose(rigs[k])
        apply_lighting(world.model, lightings[k % len(lightings)])
        frame = rig.capture(rng)
        yield SweepFrame(k, frame, levels[k % len(levels)], gt_box(frame.segmentation, INSTANCE))
