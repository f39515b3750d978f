"""The follow loop: motions under physics, the visual servo, the figures, pfmf follow."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from pfmf.experiments.cli import main
from pfmf.experiments.follow.control import VisualServo
from pfmf.experiments.follow.loop import summarise_run
from pfmf.experiments.follow.stage import EpisodeWorld
from pfmf.scenes import episode as E
from pfmf.scenes.episode import Episode


def _run_physics(ew, seconds):
    out = []
    for _ in range(int(round(seconds / ew.episode.tick_s))):
        ew.advance()
        out.append(ew.target_position())
    return np.array(out)


def test_carry_lifts_carries_and_puts_down():
    ew = EpisodeWorld(Episode("tea_box", motion="carry", ticks=90))
    z0 = ew.target_position()[2]
    p = _run_physics(ew, 9.0)
    assert p[:, 2].max() > z0 + 0.4                      # lifted
    assert np.linalg.norm(p[-1, :2] - E.STAND_END) < 0.05  # put down on the TV stand
    assert abs(p[-1, 2] - p[-5, 2]) < 1e-3                # and at rest there, let go
    assert ew.world.data.eq_active[0] == 0


def test_roll_and_push_move_then_stop():
    ew = EpisodeWorld(Episode("ball", motion="roll", ticks=60))
    p = _run_physics(ew, 6.0)
    assert p[-1, 0] - p[0, 0] > 1.0                       # rolled east across the floor
    assert np.linalg.norm(p[-1] - p[-3]) < 0.01           # friction has stopped it
    ew = EpisodeWorld(Episode("tea_box", motion="push", ticks=50))
    p = _run_physics(ew, 5.0)
    assert p[-1, 1] - p[0, 1] > 0.4 and abs(p[-1, 2] - p[0, 2]) < 0.02  # along the table


def test_reset_restores_the_start():
    ew = EpisodeWorld(Episode("tea_box", motion="carry", ticks=30))
    start = ew.target_position(), ew.world.neck_state()
    ew.world.command_neck(0.5, 0.2)
    _run_physics(ew, 2.5)
    ew.reset()
    assert np.allclose(ew.target_position(), start[0]) and ew.world.neck_state() == start[1]


def test_servo_turns_towards_the_box():
    K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    frame = SimpleNamespace(depth=np.full((480, 640), np.nan, np.float32), T_world_ccd=np.eye(4))
    servo = VisualServo(K, gain=8.0)
    pan, tilt = servo.command(frame, (400, 200, 40, 40), 0.0)  # right of, above centre
    assert pan == pytest.approx(-8.0 * math.atan(100 / 500), rel=1e-6)
    assert tilt > 0
    assert servo.command(frame, None, 0.1) == (0.0, 0.0)


def test_servo_predicts_with_depth():
    K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    frame = SimpleNamespace(depth=np.full((480, 640), 2.0, np.float32), T_world_ccd=np.eye(4))
    servo = VisualServo(K, gain=8.0, lead_s=0.1, smoothing=0.0)
    servo.command(frame, (300, 220, 40, 40), 0.0)                  # centred
    pan, _ = servo.command(frame, (350, 220, 40, 40), 0.1)         # moving right
    assert pan < -8.0 * math.atan(50 / 500) * 1.5                  # leads the motion


def test_summary_counts_lost_and_refound():
    def row(in_view, iou):
        return {"in_view": in_view, "centred": in_view, "pan_error_deg": 1.0,
                "tilt_error_deg": -2.0, "box": None if iou is None else [0, 0, 1, 1],
                "iou": float("nan") if not in_view else (iou or 0.0)}
    rows = [row(True, 1.0)] * 5 + [row(True, None)] * 3 + [row(True, 0.8)] * 2 + \
        [row(False, None)] * 12
    s = summarise_run(rows, "mil")
    assert s["lost_events"] == 2 and s["refound_events"] == 1
    assert s["ticks_until_lost"] == 10 and s["in_view"] == pytest.approx(10 / 22)
    assert s["pan_error_deg"] == 1.0 and s["tilt_error_deg"] == 2.0
    assert summarise_run(rows, "oracle")["lost_events"] == 1


@pytest.mark.parametrize("flag,bad,valid", [("--motion", "throw", "carry"),
                                            ("--light", "disco", "lamp_off"),
                                            ("--trackers", "oracle,magic", "camshift")])
def test_bad_input_names_what_is_valid(tmp_path, capsys, flag, bad, valid):
    rc = main(["follow", "--object", "tea_box", flag, bad, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and bad.split(",")[-1] in err and valid in err


@pytest.mark.slow
@pytest.mark.xdist_group("e2e_follow")
def test_follow_command_writes_its_files_and_is_deterministic(tmp_path):
    args = ["follow", "--object", "tea_box", "--motion", "carry", "--light", "flicker",
            "--ticks", "10", "--trackers", "camshift,oracle,still", "--no-progress"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    for f in ("follow.json", "follow.md", "follow.png", "success.png", "contact.png"):
        assert (tmp_path / "a" / f).is_file()
    doc = json.loads((tmp_path / "a" / "follow.json").read_text())
    s = {n: r["summary"] for n, r in doc["runs"].items()}
    assert s["oracle"]["in_view"] == 1.0 and s["oracle"]["centred"] >= s["still"]["centred"]
    assert "| camshift |" in (tmp_path / "a" / "follow.md").read_text()
    assert main(args + ["--out", str(tmp_path / "b")]) == 0
    again = json.loads((tmp_path / "b" / "follow.json").read_text())
    assert again["runs"] == doc["runs"]


def test_diffusion_must_be_positive(tmp_path, capsys):
    rc = main(["follow", "--object", "tea_box", "--diffusion", "0", "--out", str(tmp_path)])
    assert rc == 2 and "--diffusion must be > 0" in capsys.readouterr().err


@pytest.mark.parametrize("share", ["-0.1", "1.5"])
def test_still_share_must_be_a_share(tmp_path, capsys, share):
    rc = main(["follow", "--object", "tea_box", "--still-share", share, "--out", str(tmp_path)])
    assert rc == 2 and "--still-share must be in [0, 1]" in capsys.readouterr().err


def test_loop_settings_name_only_what_is_given():
    from pfmf.experiments.follow.run import loop_settings, settings_text
    assert loop_settings(None, None) == {} and settings_text({}) == ""
    both = loop_settings(20, 0.5)
    assert both == {"diffusion_px": 20.0, "still_share": 0.5}
    assert settings_text(both) == (", particle-filter diffusion 20 px, particle-filter still "
                                   "share 0.5")
    assert loop_settings(None, 0.0) == {"still_share": 0.0}


def test_diffusion_reaches_the_particle_filters_only():
    from pfmf.detector.config import preset
    from pfmf.experiments.peers import ParticleFilterTracker
    from pfmf.experiments.sweep.tracking import make_trackers
    frame = SimpleNamespace(size=(640, 480))
    made, _ = make_trackers(("proposed", "colour_only", "camshift"), object(), seed=0,
                            pf_overrides={"tracker.diffusion_px": 20.0})
    for n in ("proposed", "colour_only"):
        made[n].init(frame, (300, 200, 40, 30))
        assert made[n].tracker.config.tracker.diffusion_px == 20.0
        assert made[n].tracker.config.likelihood == preset(n).likelihood
    plain = ParticleFilterTracker("proposed", object(), rng=np.random.default_rng(0))
    plain.init(frame, (300, 200, 40, 30))
    assert plain.tracker.config is preset("proposed")


def test_extended_is_a_particle_filter_head_with_its_presets_motion():
    from pfmf.experiments.follow.run import HEADS, needs_database
    from pfmf.experiments.sweep.sequence import SweepConfig
    from pfmf.experiments.sweep.tracking import make_trackers
    assert "extended" in HEADS and needs_database(["extended", "oracle"])
    assert SweepConfig(object="tea_box", frames=10, trackers=("extended", "mil")).trackers[0] \
        == "extended"
    made, _ = make_trackers(("extended",), object(), seed=0)
    made["extended"].init(SimpleNamespace(size=(640, 480)), (300, 200, 40, 30))
    t = made["extended"].tracker.config.tracker
    assert (t.diffusion_px, t.still_share) == (20.0, 0.5)


@pytest.mark.slow
@pytest.mark.xdist_group("e2e_follow")
def test_follow_sweep_resumes_after_a_kill(tmp_path, capsys):
    args = ["follow", "--sweep", "--objects", "tea_box,ball", "--ticks", "6", "--trackers",
            "oracle,still", "--out", str(tmp_path), "--no-progress"]
    assert main(args) == 0
    rec = tmp_path / "follow_records.jsonl"
    lines = rec.read_bytes().splitlines(keepends=True)
    assert len(lines) == 2
    rec.write_bytes(lines[0] + lines[1][:20])       # killed while writing the second record
    capsys.readouterr()
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "ball:" in out and "tea_box:" not in out  # only the unfinished object redone
    doc = json.loads((tmp_path / "follow_sweep.json").read_text())
    assert [r["object"] for r in doc["objects"]] == ["tea_box", "ball"]
    assert "| **mean** |" in (tmp_path / "follow_sweep.md").read_text()


def test_latency_delays_the_command_by_whole_ticks():
    from pfmf.experiments.follow.loop import Loop, controller_for
    ew = EpisodeWorld(Episode("tea_box", motion="carry", ticks=3))
    loop = Loop(ew)
    try:
        K = loop.rig.K["ccd_left"]
        now = loop.run("oracle", None, controller_for("oracle", K, gain=4.0, tick_s=0.1,
                                                      latency=0), seed=0)
        late = loop.run("oracle", None, controller_for("oracle", K, gain=4.0, tick_s=0.1,
                                                       latency=1), seed=0, latency=1)
    finally:
        loop.close()
    assert now[0]["pan_cmd_deg_s"] != 0.0
    assert late[0]["pan_cmd_deg_s"] == 0.0 and late[0]["tilt_cmd_deg_s"] == 0.0
    assert now[0]["box"] == late[0]["box"]   # the same first frame
    assert late[1]["pan_cmd_deg_s"] != 0.0    # the first frame's command, a tick late


class _HookRecorder:
    """A tracker that keeps its first box and records the camera motion it is told."""

    def __init__(self):
        self.told, self.frames = [], []

    def init(self, frame, box):
        self.box = tuple(box)
        self.frames.append(frame)

    def note_camera_motion(self, H):
        self.told.append(np.array(H))

    def update(self, frame):
        self.frames.append(frame)
        return self.box


def test_the_loop_tells_the_head_motion_that_moves_a_still_target_in_the_image():
    # the carried target stands still for its first second while the head centres it: the
    # homography the hook gets must carry the true box's centre from one frame to the next
    from pfmf.detector.ego_motion import apply_homography
    from pfmf.experiments.follow.loop import INSTANCE, Loop, controller_for
    from pfmf.experiments.sweep.sequence import gt_box
    ew = EpisodeWorld(Episode("tea_box", motion="carry", ticks=8))
    loop = Loop(ew)
    rec = _HookRecorder()
    try:
        K = loop.rig.K["ccd_left"]
        servo = controller_for("mine", K, gain=4.0, tick_s=0.1, latency=0)
        # the servo follows the true box (the oracle's), the recorder's box is ignored
        servo.command = (lambda c: lambda frame, box, t: c(
            frame, gt_box(frame.segmentation, INSTANCE), t))(servo.command)
        loop.run("mine", rec, servo, seed=0)
    finally:
        loop.close()
    assert len(rec.told) == 7 and len(rec.frames) == 8
    moved = []
    for H, a, b in zip(rec.told, rec.frames[:-1], rec.frames[1:], strict=True):
        ga, gb = gt_box(a.segmentation, INSTANCE), gt_box(b.segmentation, INSTANCE)
        ca = np.array(ga[:2]) + np.array(ga[2:]) / 2
        cb = np.array(gb[:2]) + np.array(gb[2:]) / 2
        pred = apply_homography(H, ca[None, :], offset=0.5)[0]
        moved.append(np.linalg.norm(cb - ca))
        assert np.linalg.norm(pred - cb) < 2.0, (ca, cb, pred)  # whole-pixel true boxes
    assert max(moved) > 4.0  # the head did turn


def test_a_tracker_without_the_hook_runs_as_before():
    from pfmf.experiments.follow.loop import Loop, controller_for
    from pfmf.experiments.plugins import make_plugin_tracker
    ew = EpisodeWorld(Episode("tea_box", motion="carry", ticks=14))
    loop = Loop(ew)
    try:
        K = loop.rig.K["ccd_left"]
        rows = {}
        for on in (True, False):
            tr = make_plugin_tracker("t", "examples.template_tracker:make",
                                     object_name="tea_box", seed=0)
            assert getattr(tr, "note_camera_motion", None) is None
            rows[on] = loop.run("t", tr, controller_for("t", K, gain=4.0, tick_s=0.1,
                                                        latency=0), seed=0, ego_motion=on)
    finally:
        loop.close()
    assert rows[True] == rows[False]


def test_shared_tightness_scores_every_head_on_the_same_ticks():
    from pfmf.experiments.follow.loop import shared_tightness
    nan = float("nan")
    # a holds ticks 0-3, b loses the target after tick 1, tick 3 has no true box:
    # both are scored on ticks 0 and 1 only
    got = shared_tightness({"a": [0.9, 0.7, 0.5, nan], "b": [0.6, 0.8, 0.0, nan]})
    assert got == pytest.approx({"a": 0.8, "b": 0.7})
    assert shared_tightness({"a": [0.0, nan], "b": [0.5, 0.5]}) == {"a": None, "b": None}
    assert shared_tightness({}) == {}
