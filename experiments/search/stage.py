"""The world of a search episode and its ticks: a room synthesised as the scene sets are
(targets and loose clutter dropped and settled on the room's supports), the robot at a
random free pose, the condition's light, and the step that applies a policy's command.

Rooms: an episode (object, index, present) draws 2-4 other catalogue objects as
distractors; with ``present`` the sought object is placed with them (``synthesise_spec``
with every drawn object placed), without it only they are. The room depends on (seed,
object, index, present) alone, not on the condition, so the three conditions search the
same room. The start pose is drawn on the free floor (``search.floor``).

Per tick (``SearchEpisode.step``) the command is held for one control tick of physics; a
base command that would carry the base off the free floor within the tick is refused
(zero base rates), so every policy drives collision-free. Success at a stop: the stop box
has IoU >= ``SUCCESS_IOU`` with the object's true box in that frame (segmentation), the
object is within ``SUCCESS_RANGE_M`` of the rig and visible.
"""

from __future__ import annotations

import pfmf.sim.gl  # noqa: F401  (chooses MuJoCo's offscreen backend before mujoco loads)

# isort: split
import math
import zlib
from dataclasses import dataclass

import mujoco
import numpy as np
from pfmf.experiments import metrics
from pfmf.experiments.robot_env import observation_bounds, rig_observation
from pfmf.experiments.search.floor import FloorGrid, floor_grid
from pfmf.experiments.sweep.sequence import gt_box
from pfmf.scenes.catalogue import OBJECT_NAMES, get_object
from pfmf.scenes.conditions import CONDITIONS
from pfmf.scenes.placement import CameraView, clutter_size
from pfmf.scenes.room import living_room, supports_of
from pfmf.scenes.spec import SceneSpec
from pfmf.scenes.synthesis import synthesise_spec
from pfmf.scenes.viewpoints import VIEWPOINT_NAMES, get_viewpoint
from pfmf.sim import lighting as sim_lighting
from pfmf.sim.drops import DropSettler
from pfmf.sim.rig import RigConfig, SensorRig, T_rig_cam, camera_K, camera_size
from pfmf.sim.robot import RobotConfig, build_robot_world

from pfmf.errors import InputError, UnknownNameError

SUCCESS_IOU = 0.5
"""Least IoU of the stop box with the true box for a success."""
SUCCESS_RANGE_M = 2.0
"""Largest distance from the rig to the object at a successful stop, metres."""
TICK_S = 0.5
"""Simulated seconds per control tick of a search."""
MAX_TICKS = 100
"""Default time limit of an episode, ticks."""
START_TILT_DEG = -15.0
"""Tilt of the head at the start, degrees."""
VIEW_MARGIN_DEG = 3.0
"""A pose sees a point when the neck can bring it this far inside the image, degrees."""
_VISIBLE_GROUPS = np.array([1, 1, 1, 0, 0, 0], np.uint8)
"""Geom groups a sight line can hit (the rendered ones; collision-only parts are group 3)."""
ANSWERS = ("here", "not_here")
"""A policy's answers: stop on a box (``here``) or say the object is not in the room."""


def episode_stream(seed: int, *names) -> np.random.Generator:
    """A random stream from the run seed and an episode's names alone."""
    words = [int(seed) & 0xFFFFFFFF, (int(seed) >> 32) & 0xFFFFFFFF]
    words += [zlib.crc32(str(n).encode()) for n in names]
    return np.random.default_rng(np.random.SeedSequence(words))


def check_object(name: str) -> str:
    if name not in OBJECT_NAMES:
        raise UnknownNameError("object", name, OBJECT_NAMES)
    return name


def check_condition(name: str) -> str:
    if name not in CONDITIONS:
        raise UnknownNameError("condition", name, CONDITIONS)
    return name


class RoomSynthesiser:
    """Synthesises search rooms (what a worker keeps between episodes)."""

    def __init__(self):
        self.rig = RigConfig()
        self.room = living_room()
        self.supports = supports_of(self.room)
        self.objects = {n: get_object(n) for n in OBJECT_NAMES}
        K = camera_K(self.rig, "ccd_left")
        w, h = camera_size(self.rig, "ccd_left")
        T_rc = T_rig_cam(self.rig, "ccd_left")
        vps = [get_viewpoint(n) for n in VIEWPOINT_NAMES]
        self.views = [(v.name, CameraView(K, w, h, v.T_world_rig @ T_rc)) for v in vps]
        self.settler = DropSettler(self.room, self.rig, objects=self.objects,
                                   viewpoints={v.name: v.T_world_rig for v in vps})

    def spec(self, seed: int, obj: str, index: int, present: bool) -> SceneSpec:
        """The room of episode (``obj``, ``index``, ``present``) of run ``seed``."""
        check_object(obj)
        rng = episode_stream(seed, "room", obj, index, "present" if present else "absent")
        others = [n for n in OBJECT_NAMES if n != obj]
        for _ in range(8):
            k = int(rng.integers(2, 5))
            names = [others[int(i)] for i in rng.choice(len(others), size=k, replace=False)]
            if present:
                names.insert(int(rng.integers(len(names) + 1)), obj)
            sizes = {n: self.objects[n].size_m for n in names}
            spec, _ = synthesise_spec(
                int(seed), int(rng.integers(2 ** 31)), settle=self.settler,
                viewpoints=self.views, supports=self.supports, sizes=sizes,
                lamps=self.room.lamps, n_range=(len(names), len(names)))
            placed = {t.name for t in spec.targets}
            if (obj in placed) == present:
                return spec
        raise InputError(f"no room with {obj!r} {'placed' if present else 'absent'} after "
                         f"8 syntheses (seed {seed}, episode {index})")


@dataclass
class Stop:
    """How an episode ended."""

    answer: str | None
    """``here``, ``not_here`` or None (time limit)."""
    box: list[float] | None
    """The stop box (x, y, w, h), pixels, or None."""
    tick: int
    """Tick of the decision."""


def floor_items(spec: SceneSpec, *, below_m: float = 0.3) -> list[tuple[float, float, float]]:
    """(x, y, radius) of the targets and clutter resting below ``below_m`` (on the floor):
    loose obstacles the base must drive around, metres."""
    out = []
    for t in spec.targets:
        if t.pos[2] < below_m:
            out.append((t.pos[0], t.pos[1], 0.5 * float(np.linalg.norm(
                get_object(t.name).size_m))))
    for c in spec.clutter:
        if c.pos[2] < below_m:
            out.append((c.pos[0], c.pos[1], 0.5 * float(np.linalg.norm(clutter_size(c.kind)))))
    return out


class SearchStage:
    """A compiled search room: ``world`` (a ``sim.robot.RobotWorld``), ``sensor`` (its
    rig), ``floor`` (the free-floor grid), the sought object's ``instance`` (0 when absent)
    and body."""

    def __init__(self, spec: SceneSpec, obj: str, *, quality: str = "fast",
                 tick_s: float = TICK_S):
        self.spec, self.object = spec, check_object(obj)
        desc = spec.world_desc()
        self.desc = desc
        self.floor: FloorGrid = floor_grid(desc, obstacles=floor_items(spec))
        self.world = build_robot_world(desc, rig=RigConfig(), robot=RobotConfig(
            tick_s=tick_s, tilt_deg=START_TILT_DEG), quality=quality)
        self.sensor = SensorRig(self.world)
        self.K = self.sensor.K["ccd_left"]
        self.instance = next((t.instance for t in spec.targets if t.name == obj), 0)
        self.body = None
        if self.instance:
            self.body = next(b.name for b in desc.bodies if b.instance == self.instance)
        m = self.world.model
        self._body_id = m.body(self.body).id if self.body else -1
        self.bounds = observation_bounds(self.world, self.sensor, base=True)
        self._goals = None

    def close(self) -> None:
        self.sensor.close()

    def object_centre(self) -> np.ndarray | None:
        """The sought object's centre of mass now (3,), world metres (None when absent)."""
        if self._body_id < 0:
            return None
        return self.world.data.xipos[self._body_id].copy()

    # --- what can be seen from where ------------------------------------------------------
    def sees(self, xy, point, *, target_body: int = -1, tol_m: float = 0.05) -> bool:
        """Whether a rig at lens height over floor point ``xy`` can see world ``point``: the
        neck can aim at it (tilt range plus half the field of view, ``VIEW_MARGIN_DEG``
        inside) and the sight line is clear (first hit on ``target_body`` or within
        ``tol_m`` of the point; the robot's own body is passed through)."""
        lens = np.array([xy[0], xy[1], self.world.robot.lens_height_m])
        v = np.asarray(point, float) - lens
        dist = float(np.linalg.norm(v))
        if dist < 1e-6:
            return False
        elev = math.degrees(math.asin(v[2] / dist))
        lo, hi = self.world.robot.tilt_range_deg
        half_v = math.degrees(math.atan(self.K[1, 2] / self.K[1, 1]))
        if not lo - half_v + VIEW_MARGIN_DEG <= elev <= hi + half_v - VIEW_MARGIN_DEG:
            return False
        u = v / dist
        start, travelled = lens, 0.0
        m, d_ = self.world.model, self.world.data
        for _ in range(4):  # the robot's own geoms are passed through
            geom = np.array([-1], np.int32)
            d = mujoco.mj_ray(m, d_, start, u, _VISIBLE_GROUPS, 1, -1, geom)
            if d < 0 or travelled + d >= dist - tol_m:
                return True
            g = int(geom[0])
            if not self.world.robot_geoms[g]:
                return target_body >= 0 and int(m.geom_bodyid[g]) == target_body
            travelled += d + 1e-3
            start = lens + u * travelled
        return False

    def seeing_cells(self, point, *, max_range_m: float = SUCCESS_RANGE_M,
                     min_range_m: float = 0.0, target_body: int = -1) -> np.ndarray:
        """(ny, nx) bool: free cells from which ``point`` is seen (``sees``) within
        ``min_range_m`` .. ``max_range_m`` of the lens."""
        X, Y = self.floor.centres()
        h = self.world.robot.lens_height_m
        r = np.sqrt((X - point[0]) ** 2 + (Y - point[1]) ** 2 + (h - point[2]) ** 2)
        cand = self.floor.free & (r <= max_range_m) & (r >= min_range_m)
        out = np.zeros_like(cand)
        for rr, cc in zip(*np.nonzero(cand), strict=True):
            out[rr, cc] = self.sees((X[rr, cc], Y[rr, cc]), point, target_body=target_body)
        return out

    def goal_cells(self) -> np.ndarray:
        """(ny, nx) bool: free cells that see the sought object within the success range
        (all False when it is absent)."""
        if self._goals is None:
            c = self.object_centre()
            self._goals = (np.zeros(self.floor.shape, bool) if c is None else
                           self.seeing_cells(c, target_body=self._body_id))
        return self._goals


class SearchEpisode:
    """One episode in a stage: ``reset`` puts the robot at its start, ``observe`` captures
    a frame, ``step`` applies a command for a tick, ``judge`` scores a stop."""

    def __init__(self, stage: SearchStage, condition: str, *, ticks: int = MAX_TICKS,
                 noise_seed: int = 0):
        self.stage, self.condition = stage, check_condition(condition)
        if int(ticks) != ticks or ticks < 1:
            raise InputError(f"ticks must be an integer >= 1, got {ticks!r}")
        self.ticks = int(ticks)
        self.lighting = stage.spec.lighting_of(condition)
        self.noise_seed = int(noise_seed)

    def reset(self, start: tuple[float, float, float]) -> None:
        """Robot at rest at ``start`` (x, y metres, yaw radians), neck at pan 0 and the start
        tilt; the condition's light; the noise stream from its seed."""
        w = self.stage.world
        mujoco.mj_resetData(w.model, w.data)
        w.set_state(base_xy=start[:2], base_yaw=float(start[2]), pan=0.0,
                    tilt=math.radians(START_TILT_DEG))
        sim_lighting.apply(w.model, self.lighting)
        self.rng = np.random.default_rng(self.noise_seed)
        self.tick, self.time, self.path_m, self.blocked = 0, 0.0, 0.0, 0
        self.path = [[float(start[0]), float(start[1])]]
        self.frame = None

    def observe(self):
        """Capture the frame at the current state -> (frame, observation dict)."""
        f = self.stage.sensor.capture(self.rng, time=self.time)
        self.frame = f
        return f, rig_observation(f, self.stage.world, self.stage.bounds)

    def step(self, velocity) -> None:
        """Hold ``velocity`` (pan rate, tilt rate in rad/s; forward, left in m/s and turn in
        rad/s in the robot's frame) for one tick; the base command is refused when it
        would bring the base within touching distance of an obstacle
        (``FloorGrid.is_safe``) within the tick."""
        v = np.asarray(velocity, np.float64).reshape(5)
        if not np.all(np.isfinite(v)):
            raise InputError(f"velocity command must be finite, got {v.tolist()}")
        w = self.stage.world
        b = w.base_state()
        c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
        vmax = w.robot.base_speed_m_s
        vx, vy = (float(np.clip(c * v[2] - s * v[3], -vmax, vmax)),
                  float(np.clip(s * v[2] + c * v[3], -vmax, vmax)))
        tick = w.robot.tick_s
        fwd, left = v[2], v[3]
        fl = self.stage.floor
        if (vx or vy) and not all(fl.is_safe((b.x_m + vx * tick * t, b.y_m + vy * tick * t))
                                  for t in (0.25, 0.5, 0.75, 1.0)):
            fwd = left = 0.0
            self.blocked += 1
        w.command_neck(float(v[0]), float(v[1]))
        w.command_base(float(fwd), float(left), float(v[4]))
        self.time += w.step()
        nb = w.base_state()
        self.path_m += math.hypot(nb.x_m - b.x_m, nb.y_m - b.y_m)
        self.path.append([nb.x_m, nb.y_m])
        self.tick += 1

    def judge(self, box) -> dict:
        """The stop on ``box`` in the current frame: IoU with the true box, distance from
        the rig to the object, visible, success."""
        st = self.stage
        gt = gt_box(self.frame.segmentation, st.instance) if st.instance else None
        centre = st.object_centre()
        rig = self.frame.T_world_ccd[:3, 3]
        dist = None if centre is None else float(np.linalg.norm(centre - rig))
        iou = (metrics.iou(box, gt) if (box is not None and gt is not None) else 0.0)
        ok = bool(gt is not None and iou >= SUCCESS_IOU and dist is not None
                  and dist <= SUCCESS_RANGE_M)
        return {"gt_box": None if gt is None else [float(v) for v in gt], "iou": float(iou),
                "distance_m": dist, "visible": gt is not None, "success": ok}


def draw_start(stage: SearchStage, rng: np.random.Generator) -> tuple[float, float, float]:
    """A random free pose (x, y metres, yaw radians) in ``stage``'s room."""
    cells = np.argwhere(stage.floor.free)
    if not len(cells):
        raise InputError("the room has no free floor to start on")
    r, c = cells[int(rng.integers(len(cells)))]
    xy = stage.floor.xy_of((int(r), int(c)))
    return float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi))
