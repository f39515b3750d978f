"""Search policies: what the robot does each tick, given the frame.

The protocol (built-in and user policies alike, ``--policy package.module:factory`` made by
``factory(object_name, seed)``): ``reset(info)`` at the start, ``act(obs, info) -> action``
each tick, where ``obs`` is the rig observation (``experiments.robot_env``: colour, depth,
tof_depth, neck, base) and the action a dict: ``velocity`` (5,) pan and tilt rates (rad/s),
forward and left speeds (m/s, robot frame) and turn rate (rad/s); ``stop`` 0 (go on), 1
(stop: the object is in ``box``), 2 (the object is not in the room); ``box`` (x, y, w, h)
pixels of the colour image. ``info`` holds ``object``, ``tick``, ``time_s``, ``K``,
``T_world_ccd`` and ``floor`` (the room's free-floor grid: the robot knows the furniture,
never the objects).

Built-in: ``scan`` (``ScanPolicy``: look around with the neck at each of a few viewpoints
spread over the free floor, detect on every frame, approach a candidate, confirm it from
the approach pose, centre it, stop; "not here" when every viewpoint is scanned),
``survey`` (``SurveyPolicy``: the same candidates, approach, confirmation and stop, but it
looks where objects can be: points spread over the room's support surfaces, each seen
from a viewpoint within the detector's working range, the fewest viewpoints that see them
all visited nearest first),
``random`` (random velocities, a stop at a random tick on the detector's best box: the
floor) and ``oracle`` (knows where the object is: drives the shortest path to the nearest
pose that sees it, aims, stops on its true box: the bound).
"""

from __future__ import annotations

import math

import numpy as np
from pfmf.experiments.search.stage import SearchStage
from pfmf.experiments.sweep.sequence import gt_box
from pfmf.scenes.room import supports_of

POLICIES = ("scan", "survey", "random", "oracle")
"""Built-in policy names."""
SCAN_PANS_DEG = (-140.0, -100.0, -60.0, -20.0, 20.0, 60.0, 100.0, 140.0)
"""Pan angles of one scan, degrees (the field of view is 40 deg wide)."""
SCAN_TILTS_DEG = (-25.0, 2.0)
"""Tilt rows of one scan, degrees (30 deg tall each)."""
VIEWPOINTS = 3
"""Most scan viewpoints per episode (the start is the first)."""
VIEWPOINT_SPACING_M = 1.2
"""Viewpoints at least this far apart, metres."""
MERGE_M = 0.3
"""Detections whose 3D points lie this close are one candidate, metres."""
APPROACH_RANGE_M = (0.7, 1.5)
"""The approach pose sees the candidate from this far (lens to point), metres."""
SECOND_VIEW_M = 0.4
"""The confirming view is at least this far from where the candidate was first seen."""
CONFIRM_TICKS = 3
"""Ticks at the approach pose to see the candidate again before it is dropped."""
CENTRE_DEG = 4.0
"""The stop box's centre within this angle of the image centre, degrees."""
CENTRE_TICKS = 3
"""Most ticks spent centring."""
LOOKAHEAD = 6
"""Path cells ahead of the nearest one that the base steers to."""
ARRIVED_M = 0.08
"""Path end reached within this distance, metres."""
LOOK_SPACING_M = 0.8
"""Look points of the survey lie on a grid this fine over each support surface, metres."""
LOOK_RANGE_M = (0.8, 1.8)
"""A survey viewpoint sees its look points from this far (lens to point), metres."""
LOOK_ABOVE_M = 0.08
"""Look points lie this far above their surface (at most half its clearance), metres."""
VIEW_STRIDE = 4
"""Survey viewpoints are chosen among every this-many-th free floor cell in x and y."""
AIM_DEG = 3.0
"""The neck is on a look point when within this angle of it in pan and tilt, degrees."""
AIM_TICKS = 2
"""Ticks spent turning to one look point beyond those the neck needs at its top rate."""

_GO = 0
_HERE = 1
_NOT_HERE = 2


def action(velocity=(0.0, 0.0, 0.0, 0.0, 0.0), stop: int = _GO, box=None) -> dict:
    """A policy's action as the environment takes it."""
    return {"velocity": np.asarray(velocity, np.float32).reshape(5), "stop": int(stop),
            "box": np.asarray(box if box is not None else (0.0, 0.0, 1.0, 1.0),
                              np.float32).reshape(4)}


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def aim(world, point) -> tuple[float, float, float]:
    """(pan, tilt, turn) that point the head at world ``point`` from the base's pose now:
    pan and tilt targets (radians, clipped to the stops) and a base turn direction (-1, 0,
    1) when the point is beyond the pan range."""
    b = world.base_state()
    lo, hi = world.neck_limits()
    dx, dy = point[0] - b.x_m, point[1] - b.y_m
    pan = _wrap(math.atan2(dy, dx) - b.yaw_rad)
    tilt = math.atan2(point[2] - world.robot.lens_height_m, math.hypot(dx, dy))
    turn = 0.0 if lo[0] <= pan <= hi[0] else math.copysign(1.0, pan)
    return (float(np.clip(pan, lo[0], hi[0])), float(np.clip(tilt, lo[1], hi[1])), turn)


def neck_rates(world, pan: float, tilt: float) -> tuple[float, float]:
    """Pan and tilt rates (rad/s) that bring the neck to ``pan``, ``tilt`` in about one
    tick (within the rate limit)."""
    n = world.neck_state()
    rate = math.radians(world.robot.neck_rate_deg_s)
    t = world.robot.tick_s
    return (float(np.clip((pan - n.pan_rad) / t, -rate, rate)),
            float(np.clip((tilt - n.tilt_rad) / t, -rate, rate)))


def steer(world, path_xy: np.ndarray, floor=None) -> tuple[float, float, bool]:
    """(forward, left) speeds in the robot's frame (m/s) along ``path_xy`` ((N, 2) world
    metres) from the base's position now, and whether its end is reached; with ``floor``
    (a ``FloorGrid``) it steers to the farthest of the next path points that a straight
    free segment reaches."""
    b = world.base_state()
    p = np.array([b.x_m, b.y_m])
    if not len(path_xy):
        return 0.0, 0.0, True
    end = path_xy[-1]
    if np.linalg.norm(end - p) <= ARRIVED_M:
        return 0.0, 0.0, True
    i = int(np.argmin(np.linalg.norm(path_xy - p, axis=1)))
    j = min(i + LOOKAHEAD, len(path_xy) - 1)
    while j > i + 1 and floor is not None and not floor.segment_free(p, path_xy[j]):
        j -= 1  # no corner cutting: the farthest point in straight free sight
    wp = path_xy[j]
    d = wp - p
    dist = float(np.linalg.norm(d))
    speed = min(world.robot.base_speed_m_s, dist / world.robot.tick_s) if dist > 0 else 0.0
    vx, vy = (d / max(dist, 1e-9)) * speed
    c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
    return float(c * vx + s * vy), float(-s * vx + c * vy), False


def box_point(frame, box) -> np.ndarray | None:
    """World point (3,) at the median registered depth of the box's central third, or
    None without valid depth there."""
    x, y, w, h = (float(v) for v in box)
    H, W = frame.depth.shape
    x0, x1 = int(max(0, x + w / 3)), int(min(W, x + 2 * w / 3 + 1))
    y0, y1 = int(max(0, y + h / 3)), int(min(H, y + 2 * h / 3 + 1))
    patch = np.asarray(frame.depth[y0:y1, x0:x1], float)
    patch = patch[np.isfinite(patch) & (patch > 0)]
    if not patch.size:
        return None
    z = float(np.median(patch))
    K = frame.K
    u, v = x + w / 2, y + h / 2
    p = np.array([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z, 1.0])
    return (frame.T_world_ccd @ p)[:3]


def _path_xy(stage: SearchStage, cells) -> np.ndarray:
    return np.array([stage.floor.xy_of(c) for c in cells]).reshape(-1, 2)


class ScanPolicy:
    """Scan, approach, confirm, centre, stop (see the module docstring)."""

    name = "scan"

    def __init__(self, stage: SearchStage, detector, object_name: str,
                 rng: np.random.Generator):
        self.stage, self.detector, self.object = stage, detector, object_name
        self.rng = rng

    # --- planning ----------------------------------------------------------------------
    def _viewpoints(self, start_cell) -> list[tuple[int, int]]:
        fl = self.stage.floor
        dist = fl.distances(start_cell)
        reach = np.isfinite(dist)
        X, Y = fl.centres()
        chosen = [tuple(start_cell)]
        while len(chosen) < VIEWPOINTS:
            pts = np.array([fl.xy_of(c) for c in chosen])
            d = np.min(np.hypot(X[..., None] - pts[:, 0], Y[..., None] - pts[:, 1]), axis=-1)
            d = np.where(reach, d, -1.0)
            r, c = np.unravel_index(int(np.argmax(d)), d.shape)
            if d[r, c] < VIEWPOINT_SPACING_M:
                break
            chosen.append((int(r), int(c)))
        return chosen

    def reset(self, info: dict) -> None:
        w = self.stage.world
        b = w.base_state()
        self.viewpoints = self._viewpoints(self.stage.floor.cell_of((b.x_m, b.y_m)))
        self.vp = 0
        self.scan = self._scan_plan()
        self.mode = "scan"
        self.candidates: list[dict] = []
        self.rejected: list[np.ndarray] = []
        self.current = None
        self.path = np.zeros((0, 2))
        self.wait = 0
        self.detections: list = []
        self.last_box = None

    def _scan_plan(self) -> list[tuple[float, float]]:
        plan = []
        for i, pan in enumerate(SCAN_PANS_DEG):
            tilts = SCAN_TILTS_DEG if i % 2 == 0 else SCAN_TILTS_DEG[::-1]
            plan += [(math.radians(pan), math.radians(t)) for t in tilts]
        return plan

    # --- seeing -------------------------------------------------------------------------
    def _detect(self, frame) -> list[tuple[tuple, float, np.ndarray]]:
        dets = self.detector.detect(frame, self.object, self.rng)
        out = []
        for box, score in dets[:3]:
            p = box_point(frame, box)
            if p is not None:
                out.append((box, score, p))
        self.detections = out
        return out

    def _note(self, dets, where_xy) -> None:
        for _box, score, p in dets:
            if any(np.linalg.norm(p - r) < MERGE_M for r in self.rejected):
                continue
            for c in self.candidates:
                if np.linalg.norm(c["point"] - p) < MERGE_M:
                    n = c["hits"]
                    c["point"] = (c["point"] * n + p) / (n + 1)
                    c["hits"] = n + 1
                    c["score"] = max(c["score"], score)
                    break
            else:
                self.candidates.append({"point": p, "hits": 1, "score": score,
                                        "seen_from": np.asarray(where_xy, float)})

    def _reject(self, cand) -> None:
        self.rejected.append(cand["point"])
        self.candidates = [c for c in self.candidates if c is not cand]
        self.current = None

    def _plan_approach(self, cand) -> bool:
        st = self.stage
        goals = st.seeing_cells(cand["point"], max_range_m=APPROACH_RANGE_M[1],
                                min_range_m=APPROACH_RANGE_M[0])
        X, Y = st.floor.centres()
        sx, sy = cand["seen_from"]
        goals &= np.hypot(X - sx, Y - sy) >= SECOND_VIEW_M
        b = st.world.base_state()
        cells, length = st.floor.path(st.floor.free_cell_at((b.x_m, b.y_m)), goals)
        if not cells:
            return False
        self.path = _path_xy(st, cells)
        return True

    # --- acting -------------------------------------------------------------------------
    def _look(self, point, fwd=0.0, left=0.0):
        w = self.stage.world
        pan, tilt, turn = aim(w, point)
        pr, tr = neck_rates(w, pan, tilt)
        return action((pr, tr, fwd, left, turn * math.radians(w.robot.base_turn_deg_s) / 2))

    def act(self, obs, info) -> dict:
        st, w = self.stage, self.stage.world
        frame = info["frame"]
        b = w.base_state()
        here = (b.x_m, b.y_m)
        dets = self._detect(frame)
        if self.mode in ("scan", "drive"):
            self._note(dets, here)
            live = [c for c in self.candidates]
            if live:
                cand = max(live, key=lambda c: (c["score"], c["hits"]))
                if self._plan_approach(cand):
                    self.current, self.mode = cand, "approach"
                else:
                    self._reject(cand)
        if self.mode == "approach":
            fwd, left, done = steer(w, self.path, st.floor)
            if not done:
                return self._look(self.current["point"], fwd, left)
            self.mode, self.wait = "confirm", 0
            return self._look(self.current["point"])
        if self.mode in ("confirm", "centre"):
            p = self.current["point"]
            match = [d for d in dets if np.linalg.norm(d[2] - p) < MERGE_M + 0.1]
            if not match:
                self.wait += 1
                if self.wait >= (CONFIRM_TICKS if self.mode == "confirm" else CENTRE_TICKS):
                    if self.mode == "centre" and self.last_box is not None:
                        self.mode = "stop"
                        return action(stop=_HERE, box=self.last_box)
                    self._reject(self.current)
                    self.mode = "scan"
                    return self._scan_step()
                return self._look(p)
            box, _, q = max(match, key=lambda d: d[1])
            self.current["point"] = q
            self.last_box = box
            if self.mode == "confirm":
                self.mode, self.wait = "centre", 0
            K = frame.K
            off = math.degrees(math.atan(math.hypot(box[0] + box[2] / 2 - K[0, 2],
                                                    box[1] + box[3] / 2 - K[1, 2]) / K[0, 0]))
            if off <= CENTRE_DEG:
                self.mode = "stop"
                return action(stop=_HERE, box=box)
            self.wait += 1
            if self.wait >= CENTRE_TICKS:
                self.mode = "stop"
                return action(stop=_HERE, box=box)
            return self._look(q)
        if self.mode == "drive":
            fwd, left, done = steer(w, self.path, st.floor)
            if not done:
                pr, tr = neck_rates(w, 0.0, math.radians(SCAN_TILTS_DEG[0]))
                return action((pr, tr, fwd, left, 0.0))
            self.mode = "scan"
            self.scan = self._scan_plan()
        return self._scan_step()

    def _scan_step(self) -> dict:
        st, w = self.stage, self.stage.world
        if self.scan:
            pan, tilt = self.scan.pop(0)
            pr, tr = neck_rates(w, pan, tilt)
            return action((pr, tr, 0.0, 0.0, 0.0))
        # this viewpoint is done: drive to the next one, or answer
        self.vp += 1
        while self.vp < len(self.viewpoints):
            b = w.base_state()
            goal = np.zeros(st.floor.shape, bool)
            goal[self.viewpoints[self.vp]] = True
            cells, _ = st.floor.path(st.floor.free_cell_at((b.x_m, b.y_m)), goal)
            if cells:
                self.path = _path_xy(st, cells)
                self.mode = "drive"
                fwd, left, _ = steer(w, self.path, st.floor)
                pr, tr = neck_rates(w, 0.0, math.radians(SCAN_TILTS_DEG[0]))
                return action((pr, tr, fwd, left, 0.0))
            self.vp += 1
        self.mode = "not_here"
        return action(stop=_NOT_HERE)


def look_points(supports) -> np.ndarray:
    """(N, 3) world points over the support surfaces (``scenes.room.Support``): the centres
    of a grid of about ``LOOK_SPACING_M`` cells over each surface's free rectangle, at
    ``LOOK_ABOVE_M`` above it (at most half its clearance)."""
    pts = []
    for sup in supports:
        x0, y0, x1, y1 = sup.rect
        nx = max(1, math.ceil((x1 - x0) / LOOK_SPACING_M - 1e-9))
        ny = max(1, math.ceil((y1 - y0) / LOOK_SPACING_M - 1e-9))
        z = sup.z + min(LOOK_ABOVE_M, sup.clearance / 2)
        for i in range(nx):
            for j in range(ny):
                pts.append((x0 + (i + 0.5) * (x1 - x0) / nx, y0 + (j + 0.5) * (y1 - y0) / ny, z))
    return np.array(pts, float).reshape(-1, 3)


def cover(sees: np.ndarray, start: int | None = None) -> list[tuple[int, list[int]]]:
    """Greedy set cover: ``sees`` (V, N) bool, viewpoint v sees point n -> [(viewpoint,
    the points it is the first to cover)], the viewpoint covering the most points still
    uncovered first (ties: the lower index), until none covers more; with ``start`` that
    viewpoint comes first with everything it sees."""
    left = sees.any(axis=0)
    out = []
    if start is not None:
        got = np.flatnonzero(sees[start] & left)
        if got.size:
            out.append((int(start), got.tolist()))
            left &= ~sees[start]
    while left.any():
        gain = (sees & left[None, :]).sum(axis=1)
        v = int(np.argmax(gain))
        if gain[v] == 0:
            break
        out.append((v, np.flatnonzero(sees[v] & left).tolist()))
        left &= ~sees[v]
    return out


class SurveyPolicy(ScanPolicy):
    """Candidates, approach, confirmation and stop as ``ScanPolicy``; the looking is aimed:
    at every point of ``look_points`` that some viewpoint sees within ``LOOK_RANGE_M``,
    from the fewest viewpoints that see them all (``cover``; the start first with what it
    sees), visited in nearest-first order along the free floor."""

    name = "survey"

    def reset(self, info: dict) -> None:
        super().reset(info)  # its viewpoints and their look points from ``_viewpoints``
        self.aiming, self.aim_limit = 0, AIM_TICKS

    def _viewpoints(self, start_cell) -> list[tuple[int, int]]:
        """The survey's viewpoints, the start first; their look points go to
        ``self.looks`` (one list per viewpoint, empty for a start that sees none)."""
        st = self.stage
        start = tuple(start_cell)
        pts = look_points(supports_of(st.desc))
        cells = [start] + [tuple(map(int, c)) for c in np.argwhere(st.floor.free)
                           if c[0] % VIEW_STRIDE == 0 and c[1] % VIEW_STRIDE == 0
                           and tuple(c) != start]
        h = st.world.robot.lens_height_m
        xy = np.array([st.floor.xy_of(c) for c in cells])
        rng3 = np.sqrt(((xy[:, None, :] - pts[None, :, :2]) ** 2).sum(-1)
                       + (h - pts[None, :, 2]) ** 2)
        sees = (rng3 >= LOOK_RANGE_M[0]) & (rng3 <= LOOK_RANGE_M[1])
        for v, n in zip(*np.nonzero(sees), strict=True):
            sees[v, n] = st.sees(xy[v], pts[n])
        plan = cover(sees, start=0)
        order = [plan.pop(0) if plan and plan[0][0] == 0 else (0, [])]
        while plan:  # nearest first along the floor
            dist = st.floor.distances(cells[order[-1][0]])
            k = min(range(len(plan)), key=lambda i: dist[cells[plan[i][0]]])
            if not np.isfinite(dist[cells[plan[k][0]]]):
                break
            order.append(plan.pop(k))
        self.looks = [[pts[n] for n in ns] for _, ns in order]
        return [cells[v] for v, _ in order]

    def _scan_plan(self) -> list:
        """This viewpoint's look points in one sweep of the pan, from the end nearer the
        neck's pan now."""
        looks = getattr(self, "looks", None)
        if looks is None or self.vp >= len(looks) or not looks[self.vp]:
            return []
        w = self.stage.world
        pans = [aim(w, p)[0] for p in looks[self.vp]]
        plan = [looks[self.vp][i] for i in np.argsort(pans, kind="stable")]
        now = w.neck_state().pan_rad
        return plan if abs(min(pans) - now) <= abs(max(pans) - now) else plan[::-1]

    def _scan_step(self) -> dict:
        w = self.stage.world
        step = math.radians(w.robot.neck_rate_deg_s) * w.robot.tick_s
        while self.scan:
            p = self.scan[0]
            pan, tilt, turn = aim(w, p)
            n = w.neck_state()
            if self.aiming == 0:  # the ticks this point may take: the travel, and a margin
                travel = max(abs(pan - n.pan_rad), abs(tilt - n.tilt_rad))
                self.aim_limit = AIM_TICKS + math.ceil(travel / step) + (2 if turn else 0)
            on = (abs(pan - n.pan_rad) <= math.radians(AIM_DEG)
                  and abs(tilt - n.tilt_rad) <= math.radians(AIM_DEG) and not turn)
            if on or self.aiming >= self.aim_limit:  # this tick's frame looked at it
                self.scan.pop(0)
                self.aiming = 0
                continue
            self.aiming += 1
            return self._look(p)
        return super()._scan_step()


class OraclePolicy:
    """Drives the shortest path to the nearest pose that sees the object within the
    success range, aims at it, stops on its true box (segmentation); says "not here" at
    once when the object is absent (or no such pose is reachable)."""

    name = "oracle"

    def __init__(self, stage: SearchStage, detector, object_name: str,
                 rng: np.random.Generator):
        self.stage = stage
        self.detections: list = []

    def reset(self, info: dict) -> None:
        st = self.stage
        b = st.world.base_state()
        cells, _ = st.floor.path(st.floor.cell_of((b.x_m, b.y_m)), st.goal_cells())
        self.path = _path_xy(st, cells)
        self.mode = "approach" if cells else "not_here"
        self.wait = 0

    def act(self, obs, info) -> dict:
        st, w = self.stage, self.stage.world
        if self.mode == "not_here":
            return action(stop=_NOT_HERE)
        centre = st.object_centre()
        if self.mode == "centre":  # the path's end was reached: the base stays, the neck aims
            fwd, left, done = 0.0, 0.0, True
        else:
            fwd, left, done = steer(w, self.path, st.floor)
        pan, tilt, turn = aim(w, centre)
        n = w.neck_state()
        aimed = abs(pan - n.pan_rad) < math.radians(2) and abs(tilt - n.tilt_rad) < math.radians(2)
        if done:
            self.mode = "centre"
            box = gt_box(info["frame"].segmentation, st.instance)
            if aimed and box is not None:
                self.mode = "stop"
                return action(stop=_HERE, box=box)
            self.wait += 1
            if self.wait > 4:
                self.mode = "stop"
                return action(stop=_HERE, box=box) if box is not None else action(
                    stop=_NOT_HERE)
        pr, tr = neck_rates(w, pan, tilt)
        return action((pr, tr, fwd, left, turn * math.radians(w.robot.base_turn_deg_s) / 2))


class RandomPolicy:
    """Random velocities within the limits each tick; at a tick drawn at the start, a stop
    on the detector's best box of that frame ("not here" without one)."""

    name = "random"

    def __init__(self, stage: SearchStage, detector, object_name: str,
                 rng: np.random.Generator, ticks: int = 100):
        self.stage, self.detector, self.object, self.rng = stage, detector, object_name, rng
        self.ticks = ticks
        self.detections: list = []

    def reset(self, info: dict) -> None:
        self.stop_at = int(self.rng.integers(1, max(2, self.ticks)))
        self.mode = "wander"

    def act(self, obs, info) -> dict:
        w = self.stage.world
        if info["tick"] >= self.stop_at:
            dets = self.detector.detect(info["frame"], self.object, self.rng)
            self.detections = [(b, s, None) for b, s in dets]
            self.mode = "stop"
            return action(stop=_HERE, box=dets[0][0]) if dets else action(stop=_NOT_HERE)
        rate = math.radians(w.robot.neck_rate_deg_s)
        v = w.robot.base_speed_m_s
        turn = math.radians(w.robot.base_turn_deg_s)
        lo = np.array([-rate, -rate, -v, -v, -turn])
        return action(self.rng.uniform(lo, -lo))


class PluginPolicy:
    """A user policy (``factory(object_name, seed)``) behind the built-ins' interface: it
    sees the observation and the public part of ``info`` (no frame, no ground truth)."""

    def __init__(self, name: str, policy: object):
        self.name, self._policy = name, policy
        self.mode = "user"
        self.detections: list = []

    @staticmethod
    def _public(info: dict) -> dict:
        return {k: v for k, v in info.items() if k != "frame"}

    def reset(self, info: dict) -> None:
        self._policy.reset(self._public(info))

    def act(self, obs, info) -> dict:
        from pfmf.errors import InputError

        a = self._policy.act(obs, self._public(info))
        try:
            out = action(a["velocity"], int(a.get("stop", 0)), a.get("box"))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"policy {self.name!r} returned {a!r}; an action is a dict with "
                             "velocity (5 numbers), stop (0, 1, 2) and box (x, y, w, h) "
                             f"({type(exc).__name__}: {exc})") from None
        if out["stop"] not in (0, 1, 2) or not np.all(np.isfinite(out["velocity"])):
            raise InputError(f"policy {self.name!r} returned stop={out['stop']!r} or a "
                             "non-finite velocity; stop is 0 (go on), 1 (here) or 2 (not here)")
        return out


def make_policy(name: str, stage: SearchStage, detector, object_name: str, *,
                rng: np.random.Generator, seed: int, ticks: int):
    """The policy called ``name`` (``POLICIES`` or ``package.module:factory``)."""
    if name == "scan":
        return ScanPolicy(stage, detector, object_name, rng)
    if name == "survey":
        return SurveyPolicy(stage, detector, object_name, rng)
    if name == "oracle":
        return OraclePolicy(stage, detector, object_name, rng)
    if name == "random":
        return RandomPolicy(stage, detector, object_name, rng, ticks=ticks)
    from pfmf.experiments.plugins import load_factory

    return PluginPolicy(name, load_factory(name, kind="policy")(object_name, int(seed)))


def check_policy(name: str) -> str:
    """``name`` if built-in, else the plugin loaded once (one clear error if it fails)."""
    from pfmf.errors import UnknownNameError

    if name in POLICIES:
        return name
    if ":" not in name:
        err = UnknownNameError("policy", name, POLICIES)
        err.args = (f"unknown policy {name!r}; valid policies: {', '.join(POLICIES)} or "
                    "package.module:factory",)
        raise err
    from pfmf.experiments.plugins import load_factory

    load_factory(name, kind="policy")("tea_box", 0)
    return name
