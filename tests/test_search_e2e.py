"""pfmf search end to end (short episodes): the command's files, a recording, the same
results with one or two workers, a rerun that redoes nothing; pfmf/ObjectSearch-v0:
check_env, a random and the built-in policies, seeded determinism."""

import json
import subprocess

import numpy as np
import pytest
from pfmf.experiments.cli import main

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("e2e_search")]


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    root = tmp_path_factory.mktemp("search_db")
    assert main(["learn", "--out", str(root / "db.npz"), "--seed", "0", "--objects", "tea_box",
                 "--calibration-scenes", "0", "--no-progress"]) == 0
    return root / "db.npz"


def _search(db, out, *extra):
    argv = ["search", "--object", "tea_box", "--condition", "normal", "--episodes", "1",
            "--absent", "1", "--ticks", "24", "--seed", "7", "--db", str(db), "--out", str(out),
            *extra]
    assert main(argv) == 0
    return json.loads((out / "search.json").read_text())


def test_the_command_writes_its_files_and_does_not_depend_on_workers(db, tmp_path):
    one = _search(db, tmp_path / "one", "--workers", "1", "--rrd", str(tmp_path / "s.rrd"))
    assert len(one["records"]) == 2
    assert {r["present"] for r in one["records"]} == {True, False}
    for name in ("search.json", "search.md", "search_records.jsonl", "run.json"):
        assert (tmp_path / "one" / name).is_file()
    maps = sorted(p.name for p in (tmp_path / "one" / "maps").iterdir())
    assert maps == ["tea_box_normal_a00.png", "tea_box_normal_p00.png"]
    rec = next(r for r in one["records"] if r["present"])
    assert rec["shortest_m"] is not None and rec["ticks_to_stop"] <= 24
    assert rec["blocked_ticks"] == 0  # the scan policy drives on the free floor
    verify = subprocess.run(["rerun", "rrd", "verify", str(tmp_path / "s.rrd")],
                            capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr
    _search(db, tmp_path / "two", "--workers", "2")
    a = (tmp_path / "one" / "search.json").read_text().replace(str(tmp_path / "one"), "OUT")
    b = (tmp_path / "two" / "search.json").read_text().replace(str(tmp_path / "two"), "OUT")
    assert a == b
    before = (tmp_path / "one" / "search_records.jsonl").read_bytes()
    _search(db, tmp_path / "one")  # everything is there: nothing is redone
    assert (tmp_path / "one" / "search_records.jsonl").read_bytes() == before


gym = pytest.importorskip("gymnasium")
from pfmf.experiments.robot_env import run_policy  # noqa: E402


@pytest.fixture(scope="module")
def env():
    import pfmf.experiments.search.gym_env  # noqa: F401  (registers the id)
    e = gym.make("pfmf/ObjectSearch-v0", render_mode="rgb_array", max_episode_steps=10,
                 rooms=1)
    yield e
    e.close()


def test_check_env_passes(env):
    from gymnasium.utils.env_checker import check_env
    check_env(env.unwrapped, skip_render_check=False)


def test_random_and_builtin_policies(env, db):
    from pfmf.experiments.search.detectors import SearchDetector
    from pfmf.experiments.search.gym_env import BuiltinPolicy
    _, r_random, _, _, _ = run_policy(env, None, 1)
    assert r_random <= 1.0
    _, r_oracle, term, _, info = run_policy(env, BuiltinPolicy(env.unwrapped, "oracle"), 1)
    assert term and info["answer"] == "here" and info["judged"]["success"]
    assert r_oracle > 0.8 and r_oracle >= r_random
    seen, r_scan, term, trunc, _ = run_policy(
        env, BuiltinPolicy(env.unwrapped, "scan", detector=SearchDetector("proposed", db)), 1)
    assert (term or trunc) and np.isfinite(r_scan)
    assert env.render().shape == (480, 640, 3)
    assert env.observation_space.contains(seen[-1])


def test_same_seed_same_observations(env):
    a, ra, *_ = run_policy(env, None, 5)
    b, rb, *_ = run_policy(env, None, 5)
    assert ra == rb and len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for k in x:
            assert np.array_equal(x[k], y[k])


class _Blind:
    """A search detector that never fires."""

    def __init__(self, *args, **kwargs):
        pass

    def detect(self, frame, object_name, rng):
        return []


def test_the_survey_looks_at_its_points_and_answers_in_time(db, monkeypatch):
    """With a detector that never fires, the survey answers "not here" within the limit,
    driving on the free floor, after nearly every look point it planned was in the middle
    of some frame: projected with the frame's own pose and intrinsics into the central
    60 % of the image's width and height."""
    from pfmf.experiments.search import run as R

    monkeypatch.setattr(R, "SearchDetector", _Blind)
    views, plans = [], []

    def on_tick(k, frame, row, policy, ep):
        if k == 0:
            plans.extend(np.asarray(p) for looks in policy.looks for p in looks)
        views.append((frame.T_world_ccd.copy(), frame.K.copy(), frame.depth.shape))

    task = R.EpisodeTask(seed=7, object="tea_box", condition="normal", index=0,
                         present=False, detector="proposed", policy="survey",
                         db_path=str(db), ticks=100, tick_s=0.5, quality="fast", out_dir=None)
    rec = R.run_episode(task, on_tick=on_tick)
    assert rec["answer"] == "not_here" and rec["blocked_ticks"] == 0
    assert len(plans) >= 10

    def in_middle(p):
        for T, K, (h, w) in views:
            q = T[:3, :3].T @ (p - T[:3, 3])
            if q[2] <= 0:
                continue
            u, v = K[0, 0] * q[0] / q[2] + K[0, 2], K[1, 1] * q[1] / q[2] + K[1, 2]
            if 0.2 * w <= u <= 0.8 * w and 0.2 * h <= v <= 0.8 * h:
                return True
        return False

    assert np.mean([in_middle(p) for p in plans]) >= 0.9


def test_the_oracle_stops_once_its_path_is_driven(db, monkeypatch):
    """A room where the oracle's path ends at the edge of the free floor beside the coffee
    table (seed 2028, the book, room 2): once there it aims and stops on the true box within
    a few ticks, instead of pushing the base against the table until the time limit."""
    from pfmf.experiments.search import run as R

    monkeypatch.setattr(R, "SearchDetector", _Blind)
    task = R.EpisodeTask(seed=2028, object="book", condition="normal", index=2, present=True,
                         detector="proposed", policy="oracle", db_path=str(db), ticks=100,
                         tick_s=0.5, quality="fast", out_dir=None)
    rec = R.run_episode(task)
    assert rec["answer"] == "here" and rec["success"]
    assert rec["ticks_to_stop"] <= rec["modes"].index("centre") + 6
