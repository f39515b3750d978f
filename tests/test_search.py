"""pfmf search: the free-floor grid and its shortest paths, SPL, the success rule, the
figures, resume and bad input (no rendering; the episodes themselves are in
test_search_e2e.py)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from pfmf.experiments.search import floor as F
from pfmf.experiments.search import run as R
from pfmf.experiments.search.stage import SearchEpisode
from pfmf.scenes.description import BodyDesc, GeomDesc, WorldDesc

from pfmf.errors import InputError, UnknownNameError


def _grid(free: np.ndarray, cell: float = 0.1) -> F.FloorGrid:
    return F.FloorGrid(origin=(0.0, 0.0), cell_m=cell, occupied=~free, free=free,
                       clear_m=np.where(free, 1.0, 0.0))


def _brute_force(free: np.ndarray, start, cell: float) -> np.ndarray:
    """Shortest 8-connected path lengths by relaxing every edge until nothing changes
    (Bellman-Ford: no priority queue), diagonals only between two free side cells."""
    ny, nx = free.shape
    d = np.full(free.shape, np.inf)
    if free[start]:
        d[start] = 0.0
    changed = True
    while changed:
        changed = False
        for r in range(ny):
            for c in range(nx):
                if not free[r, c] or not np.isfinite(d[r, c]):
                    continue
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        rr, cc = r + dr, c + dc
                        if (dr, dc) == (0, 0) or not (0 <= rr < ny and 0 <= cc < nx):
                            continue
                        if not free[rr, cc]:
                            continue
                        if dr and dc and not (free[r, cc] and free[rr, c]):
                            continue
                        step = cell * (math.sqrt(2) if dr and dc else 1.0)
                        if d[r, c] + step < d[rr, cc] - 1e-12:
                            d[rr, cc] = d[r, c] + step
                            changed = True
    return d


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_shortest_paths_match_a_brute_force_search(seed):
    rng = np.random.default_rng(seed)
    free = rng.random((9, 11)) > 0.3
    free[0, 0] = True
    g = _grid(free)
    d = g.distances((0, 0))
    np.testing.assert_allclose(d, _brute_force(free, (0, 0), 0.1), atol=1e-9)
    goals = np.zeros_like(free)
    goals[np.isfinite(d) & (d > 0)] = True
    if goals.any():
        cells, length = g.path((0, 0), goals)
        assert length == pytest.approx(d[goals].min())
        steps = sum(0.1 * math.hypot(a[0] - b[0], a[1] - b[1])
                    for a, b in zip(cells, cells[1:], strict=False))
        assert steps == pytest.approx(length)
        assert all(free[c] for c in cells)


def test_on_an_empty_grid_the_path_is_the_octile_distance():
    g = _grid(np.ones((20, 30), bool), cell=0.05)
    d = g.distances((2, 3))
    # 7 rows and 20 columns away: 7 diagonal steps and 13 straight ones
    assert d[9, 23] == pytest.approx(0.05 * (13 + 7 * math.sqrt(2)))
    assert F.octile_m((2, 3), (9, 23), 0.05) == pytest.approx(d[9, 23])


def test_no_corner_is_cut_and_walls_block():
    free = np.ones((3, 3), bool)
    free[0, 1] = free[1, 0] = False  # (0, 0) -> (1, 1) only through both side cells
    g = _grid(free)
    assert not np.isfinite(g.distances((0, 0))[1, 1])
    cells, length = g.path((0, 0), np.ones_like(free) & ~np.eye(3, dtype=bool))
    assert cells == [] and length == math.inf


def _room(*bodies) -> WorldDesc:
    return WorldDesc("box_room", bodies=tuple(bodies), lamps=(),
                     info={"room_size_m": [4.0, 3.0, 2.5]})


def test_a_table_footprint_is_occupied_and_kept_clear_of():
    table = BodyDesc("table", geoms=(GeomDesc("top", "box", size=(0.5, 0.25, 0.02),
                                              pos=(0.0, 0.0, 0.45)),), pos=(1.0, 0.5, 0.0))
    rug = BodyDesc("rug", geoms=(GeomDesc("rug", "box", size=(1.0, 1.0, 0.005),
                                          pos=(0.0, 0.0, 0.005)),))
    g = F.floor_grid(_room(table, rug), cell_m=0.05, clearance_m=0.3)
    X, Y = g.centres()
    inside = (np.abs(X - 1.0) <= 0.5) & (np.abs(Y - 0.5) <= 0.25)
    assert np.array_equal(g.occupied, inside)  # the rug on the floor blocks nothing
    # every free cell keeps the clearance from the table and the walls
    dx = np.maximum(np.abs(X - 1.0) - 0.5, 0)
    dy = np.maximum(np.abs(Y - 0.5) - 0.25, 0)
    to_table = np.hypot(dx, dy)
    to_wall = np.minimum(np.minimum(X + 2, 2 - X), np.minimum(Y + 1.5, 1.5 - Y))
    assert np.all(np.minimum(to_table, to_wall)[g.free] >= 0.3 - 0.05)
    assert g.is_free((-1.0, 0.0)) and not g.is_free((1.0, 0.5)) and not g.is_free((1.9, 0))


def test_the_living_room_floor_has_its_furniture():
    from pfmf.scenes.room import living_room

    g = F.floor_grid(living_room())
    assert not g.is_free((-1.85, 0.0))  # the sofa
    assert not g.is_free((-0.75, -0.1))  # the coffee table
    assert g.is_free((0.8, -0.5))  # the open floor
    assert 0.2 < g.free.mean() < 0.6


def test_spl_by_hand():
    assert R.spl_of(True, 2.0, 4.0) == pytest.approx(0.5)
    assert R.spl_of(True, 2.0, 1.5) == pytest.approx(1.0)  # max(shortest, taken)
    assert R.spl_of(False, 2.0, 2.0) == 0.0
    assert R.spl_of(True, 0.0, 0.7) == 1.0  # the start already saw it


def _judge(box, *, gt=(100, 100, 50, 40), dist=1.5):
    seg = np.zeros((240, 320), np.int32)
    if gt is not None:
        x, y, w, h = gt
        seg[y:y + h, x:x + w] = 3
    T = np.eye(4)
    stage = SimpleNamespace(instance=3, object_centre=lambda: np.array([0.0, 0.0, dist]))
    ep = SearchEpisode.__new__(SearchEpisode)
    ep.stage = stage
    ep.frame = SimpleNamespace(segmentation=seg, T_world_ccd=T)
    return ep.judge(box)


def test_success_needs_iou_range_and_visibility():
    assert _judge([100, 100, 50, 40])["success"]
    # IoU exactly 0.5: the box is the true one widened to twice its width
    j = _judge([100, 100, 100, 40])
    assert j["iou"] == pytest.approx(0.5) and j["success"]
    assert not _judge([100, 100, 101, 40])["success"]
    assert not _judge([100, 100, 50, 40], dist=2.05)["success"]
    assert not _judge([100, 100, 50, 40], gt=None)["success"]


def _rec(obj, cond, present, answer, success, sf=(0, 0, 0), spl=None):
    return {"object": obj, "condition": cond, "index": 0, "present": present,
            "answer": answer, "success": success, "false_stop": answer == "here" and not success,
            "correct_not_here": (not present) and answer == "not_here", "spl": spl,
            "ticks_to_stop": 10, "sim_s": 5.0,
            "single_frame": {"tp": sf[0], "fp": sf[1], "fn": sf[2]}}


def test_the_figures_of_a_group():
    recs = [_rec("a", "normal", True, "here", True, (1, 0, 0), 0.5),
            _rec("a", "normal", True, "here", False, (0, 1, 1), 0.0),
            _rec("a", "normal", True, None, False, (0, 0, 1), 0.0),
            _rec("a", "normal", False, "not_here", False, (0, 0, 0)),
            _rec("a", "normal", False, "here", False, (0, 2, 0))]
    f = R.figures(recs)
    assert f["episodes"] == 3 and f["absent_episodes"] == 2
    assert f["success"] == pytest.approx(1 / 3)
    assert f["spl"] == pytest.approx(0.5 / 3)
    assert f["false_stops"] == 2 and f["time_limit"] == 1
    assert f["correct_not_here"] == pytest.approx(0.5)
    assert f["single_frame_f"] == pytest.approx(2 * 1 / (2 * 1 + 3 + 2))


def _fake_runner(task):
    ok = (len(task.object) + task.index) % 2 == 0
    return {"object": task.object, "condition": task.condition, "index": task.index,
            "present": task.present, "answer": "here" if task.present else "not_here",
            "success": ok and task.present, "false_stop": task.present and not ok,
            "correct_not_here": not task.present, "spl": 0.5 if ok else 0.0,
            "ticks_to_stop": 5, "sim_s": 2.5, "single_frame": {"tp": 1, "fp": 0, "fn": 0},
            "path": [], "modes": []}


class _Killed(KeyboardInterrupt):
    pass


def test_a_killed_run_resumes_to_the_same_result(tmp_path):
    args = dict(episodes=2, absent=1, seed=4, detector="proposed", policy="scan",
                db_path="db.npz", ticks=10, tick_s=0.5, log=lambda *_: None)
    objs, conds = ("tea_box", "teapot"), ("normal", "dark")
    whole = R.run_search(objs, conds, out=tmp_path / "a", runner=_fake_runner, **args)
    calls = []

    def dies(task):
        if len(calls) == 5:
            raise _Killed
        calls.append(task.key)
        return _fake_runner(task)

    with pytest.raises(_Killed):
        R.run_search(objs, conds, out=tmp_path / "b", runner=dies, **args)
    with open(tmp_path / "b" / R.RECORDS, "ab") as f:
        f.write(b'{"object": "tea_bo')  # a line cut off by the kill
    again = []
    R.run_search(objs, conds, out=tmp_path / "b", runner=lambda t: again.append(t.key)
                 or _fake_runner(t), **args)
    assert len(again) == 12 - 5 and not set(again) & set(calls)
    assert (tmp_path / "a" / "search.json").read_bytes().replace(b"/a", b"") == \
        (tmp_path / "b" / "search.json").read_bytes().replace(b"/b", b"")
    assert whole["by_condition"]["normal"]["episodes"] == 4


def test_another_run_in_the_same_folder_is_refused(tmp_path):
    args = dict(episodes=1, absent=0, detector="proposed", policy="scan", db_path="db.npz",
                ticks=10, tick_s=0.5, log=lambda *_: None)
    R.run_search(("tea_box",), ("normal",), out=tmp_path, seed=1, runner=_fake_runner, **args)
    with pytest.raises(InputError, match="seed"):
        R.run_search(("tea_box",), ("normal",), out=tmp_path, seed=2, runner=_fake_runner,
                     **args)


@pytest.mark.parametrize("argv,what", [
    (["--object", "teacup"], "object"),
    (["--condition", "twilight"], "condition"),
    (["--policy", "wander"], "policy"),
    (["--detector", "nosuch"], "detector"),
])
def test_bad_names_get_one_clear_error(tmp_path, capsys, argv, what):
    from pfmf.experiments.cli import main

    assert main(["search", "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert f"unknown {what}" in err and "valid" in err


def test_a_bad_policy_path_gets_one_clear_error(tmp_path, capsys):
    from pfmf.experiments.cli import main

    assert main(["search", "--out", str(tmp_path), "--policy", "no_such_pkg.mod:make"]) == 2
    err = capsys.readouterr().err
    assert "cannot import module 'no_such_pkg.mod'" in err
    assert err.count("\n") == 1


def test_names_are_checked_by_the_library_too():
    from pfmf.experiments.search.detectors import check_detector
    from pfmf.experiments.search.policy import check_policy

    with pytest.raises(UnknownNameError, match="proposed"):
        check_detector("propsed")
    assert check_detector("pkg.mod:make") == "pkg.mod:make"
    with pytest.raises(UnknownNameError, match="scan, survey, random, oracle"):
        check_policy("spin")


def test_the_example_policy_loads_through_the_plugin_loader():
    from pfmf.experiments.search.policy import check_policy, make_policy

    assert check_policy("examples.search_policy:make") == "examples.search_policy:make"
    p = make_policy("examples.search_policy:make", None, None, "ball",
                    rng=np.random.default_rng(0), seed=0, ticks=10)
    obs = {"colour": np.zeros((480, 640, 3), np.uint8), "neck": np.zeros(4, np.float32)}
    p.reset({"time_s": 0.0, "frame": None})
    a = p.act(obs, {"time_s": 0.5, "frame": None})
    assert a["stop"] == 0 and a["velocity"].shape == (5,)


def test_look_points_tile_each_support_by_hand():
    from pfmf.experiments.search.policy import LOOK_ABOVE_M, look_points
    from pfmf.scenes.room import Support

    # 1.6 x 0.5 m at 0.8 m spacing: 2 x 1 cells, centres at x 0.4 and 1.2, y 0.25; a low
    # shelf (clearance 0.1) puts its point half its clearance up
    pts = look_points([Support("table", 0.45, (0.0, 0.0, 1.6, 0.5)),
                       Support("shelf", 0.1, (2.0, 2.0, 2.3, 2.2), clearance=0.1)])
    np.testing.assert_allclose(pts, [[0.4, 0.25, 0.45 + LOOK_ABOVE_M],
                                     [1.2, 0.25, 0.45 + LOOK_ABOVE_M],
                                     [2.15, 2.1, 0.15]])


def test_cover_is_the_greedy_set_cover():
    from pfmf.experiments.search.policy import cover

    sees = np.array([[1, 0, 0, 0, 0],
                     [0, 1, 1, 1, 0],
                     [0, 0, 0, 1, 1],
                     [0, 0, 0, 0, 0]], bool)
    # the most first (1: points 1-3), then 0 and 2 add one each: the lower index first
    assert cover(sees) == [(1, [1, 2, 3]), (0, [0]), (2, [4])]
    # the start first with all it sees, whatever the others cover
    assert cover(sees, start=2) == [(2, [3, 4]), (1, [1, 2]), (0, [0])]
    assert cover(sees, start=3) == [(1, [1, 2, 3]), (0, [0]), (2, [4])]
    assert cover(np.zeros((2, 3), bool)) == []


def test_a_path_starts_from_the_nearest_free_cell_at_the_edge():
    free = np.ones((5, 5), bool)
    free[2, 1:] = False  # a wall from column 1 on, row 2
    g = _grid(free)
    at = g.xy_of((2, 3))
    assert not g.free[g.cell_of(at)]
    near = g.free_cell_at(at + np.array([0.0, 0.04]))  # just above the wall's middle
    assert g.free[near] and near == (3, 3)
    assert g.free_cell_at(g.xy_of((0, 4))) == (0, 4)
