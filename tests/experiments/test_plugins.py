"""Your own tracker or detector: the loader's every error, the adapters' checks, the runs
with a user tracker (sweep, follow) and a user detector (Table 1), and the two examples through
the command line (slow)."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from pfmf.experiments import plugins as P
from pfmf.experiments.cli import main

from pfmf.errors import InputError, UnknownNameError

ROOT = Path(__file__).resolve().parents[2]

FAKE = textwrap.dedent('''
    class Good:
        def init(self, frame, box):
            self.box, self.n = box, 0
        def update(self, frame):
            self.n += 1
            return self.box

    class Raising(Good):
        def update(self, frame):
            self.n += 1
            if self.n == 3:
                raise RuntimeError("lost my marbles")
            return self.box

    class BadBox(Good):
        def update(self, frame):
            return (1.0, 2.0, 0.0, 5.0)

    class NoUpdate:
        def init(self, frame, box):
            pass

    class Det:
        def __init__(self, names, seed, database):
            self.names, self.seed, self.database = names, seed, database
        def detect(self, frame, name):
            assert frame.colour.ndim == 3 and name in self.names
            return [((10, 10, 20, 20), 0.9)]

    class Scored(Det):
        def __init__(self, out):
            self.out = out
        def detect(self, frame, name):
            return self.out

    def good(object_name, seed):
        return Good()

    def raising(object_name, seed):
        return Raising()

    def bad_box(object_name, seed):
        return BadBox()

    def any_good(*args):
        return Good()

    def no_update(object_name, seed):
        return NoUpdate()

    def explodes(*args):
        raise ValueError("bad weights file")

    def detector(object_names, seed, database):
        return Det(object_names, seed, database)

    NOT_CALLABLE = 3
''')


@pytest.fixture
def fake(tmp_path, monkeypatch):
    """Modules ``fake_plugins`` (factories good and bad) and ``broken_plugin`` (raises on
    import) on the import path."""
    (tmp_path / "fake_plugins.py").write_text(FAKE)
    (tmp_path / "broken_plugin.py").write_text("raise RuntimeError('no GPU here')\n")
    for name in ("fake_plugins", "broken_plugin"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


# --- the loader ---------------------------------------------------------------------------------

@pytest.mark.parametrize("path", ["fake_plugins", "fake_plugins.good", ":good", "fake_plugins:",
                                  "fake_plugins:good:x", ""])
def test_a_malformed_path_names_the_form(path):
    with pytest.raises(InputError, match="expected package.module:factory"):
        P.load_factory(path, kind="tracker")


def test_an_unknown_kind_lists_the_kinds():
    with pytest.raises(UnknownNameError, match="detector, policy, tracker"):
        P.load_factory("fake_plugins:good", kind="segmenter")


def test_a_module_that_does_not_import_is_named_with_its_error(fake):
    with pytest.raises(InputError, match=r"cannot import module 'no_such_pkg_q\.mod' "
                                         r"\(ModuleNotFoundError: .*PYTHONPATH"):
        P.load_factory("no_such_pkg_q.mod:make", kind="tracker")
    with pytest.raises(InputError, match="importing module 'broken_plugin' raised "
                                         "RuntimeError: no GPU here"):
        P.load_factory("broken_plugin:make", kind="detector")


def test_a_missing_attribute_lists_the_callables(fake):
    with pytest.raises(UnknownNameError, match="has no attribute 'nope'; its callables: .*"
                                               "any_good, bad_box, detector, explodes, good, no_update, raising") as e:
        P.load_factory("fake_plugins:nope", kind="tracker")
    assert "NOT_CALLABLE" not in str(e.value)
    with pytest.raises(UnknownNameError, match="'fake_plugins.Good' has no attribute 'make'"):
        P.load_factory("fake_plugins:Good.make", kind="tracker")


def test_a_factory_that_is_not_callable_is_refused(fake):
    with pytest.raises(InputError, match="'NOT_CALLABLE' is a int, not a callable"):
        P.load_factory("fake_plugins:NOT_CALLABLE", kind="tracker")


def test_a_factory_that_raises_is_named_with_its_error(fake):
    make = P.load_factory("fake_plugins:explodes", kind="tracker")
    with pytest.raises(InputError, match="tracker factory 'fake_plugins:explodes' raised "
                                         "ValueError: bad weights file") as e:
        make("tea_box", 0)
    assert isinstance(e.value.__cause__, ValueError)


def test_what_the_factory_returns_must_have_the_methods(fake):
    with pytest.raises(InputError, match="returned a NoUpdate without the method.s. update; "
                                         "a tracker needs init, update"):
        P.load_factory("fake_plugins:no_update", kind="tracker")("tea_box", 0)
    with pytest.raises(InputError, match="returned a Good without the method.s. detect"):
        P.load_factory("fake_plugins:any_good", kind="detector")(("tea_box",), 0, "db.npz")
    with pytest.raises(InputError, match=r"TypeError: .*pfmf calls factory\(object_names, "
                                         r"seed, database\)"):
        P.load_factory("fake_plugins:good", kind="detector")(("tea_box",), 0, "db.npz")
    with pytest.raises(InputError, match="returned a Det without the method.s. init, update"):
        P.load_factory("fake_plugins:detector", kind="tracker")(("tea_box",), 0, "db.npz")


def test_a_good_factory_gives_an_object_of_the_protocol(fake):
    tr = P.load_factory("fake_plugins:good", kind="tracker")("tea_box", 0)
    assert isinstance(tr, P.TrackerPlugin)
    det = P.load_factory("fake_plugins:detector", kind="detector")(("a", "b"), 3, "db.npz")
    assert isinstance(det, P.DetectorPlugin) and det.names == ("a", "b") and det.seed == 3
    assert isinstance(P.load_factory("fake_plugins:Good", kind="tracker")(), P.TrackerPlugin)


def test_specs_take_names_repeats_and_comma_lists():
    got = P.parse_specs(["a.b:c", "mine=x.y:z, other=x.y:w"], kind="tracker",
                        reserved=("proposed",))
    assert got == (("a.b:c", "a.b:c"), ("mine", "x.y:z"), ("other", "x.y:w"))
    with pytest.raises(InputError, match="'mine' is taken"):
        P.parse_specs(["mine=a.b:c,mine=a.b:d"], kind="tracker")
    with pytest.raises(InputError, match="'proposed' is a built-in one .built-in names: "
                                         "proposed."):
        P.parse_specs(["proposed=a.b:c"], kind="detector", reserved=("proposed",))
    with pytest.raises(InputError, match="name before '=' is empty"):
        P.parse_specs(["=a.b:c"], kind="tracker")
    assert P.parse_specs(None, kind="tracker") == ()


# --- the adapters -------------------------------------------------------------------------------

class _Frame:
    def __init__(self, h=48, w=64):
        self.colour = np.full((h, w, 3), 120, np.uint8)
        self.depth = np.full((h, w), 1.5, np.float32)
        self.K = np.eye(3)
        self.segmentation = np.zeros((h, w), np.int32)  # ground truth: not handed on


def test_the_plugin_frame_holds_colour_depth_K_only_and_read_only():
    f = P.plugin_frame(_Frame())
    assert not hasattr(f, "segmentation") and f.size == (64, 48)
    assert f.colour.dtype == np.uint8 and f.depth.dtype == np.float32 and f.K.shape == (3, 3)
    for a in (f.colour, f.depth, f.K):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 0


def test_a_tracker_that_raises_mid_run_is_named_with_the_frame(fake):
    tr = P.make_plugin_tracker("mine", "fake_plugins:raising", object_name="tea_box", seed=0)
    tr.init(_Frame(), (1, 2, 10, 10))
    assert tr.update(_Frame()) == (1.0, 2.0, 10.0, 10.0)
    tr.update(_Frame())
    with pytest.raises(InputError, match=r"tracker 'mine' \(fake_plugins:raising\) update on "
                                         "frame 3 raised RuntimeError: lost my marbles"):
        tr.update(_Frame())


def test_a_tracker_box_must_be_a_box(fake):
    tr = P.make_plugin_tracker("bb", "fake_plugins:bad_box", object_name="tea_box", seed=0)
    tr.init(_Frame(), (1, 2, 10, 10))
    with pytest.raises(InputError, match="frame 1 returned .*4 finite numbers in pixels with "
                                         "w, h > 0 .or None"):
        tr.update(_Frame())


@pytest.mark.parametrize("out, problem", [
    ([((1, 2, 3),)], "must be a pair"),
    ([((1, 2, 3, 4), 1.5)], r"score 1\.5; scores are in \[0, 1\]"),
    ([(None, 0.5)], "4 finite numbers"),
    ([((1, 2, -3, 4), 0.5)], "w, h > 0"),
    (7, "raised TypeError"),
])
def test_a_detector_output_must_be_box_score_pairs(fake, out, problem):
    import fake_plugins

    with pytest.raises(InputError, match=r"detector 'd' \(p:m\) on scene normal/000, object "
                                         rf"'mug'.*{problem}"):
        P.run_plugin_detector(fake_plugins.Scored(out), "d", "p:m", P.plugin_frame(_Frame()),
                              "mug", where="scene normal/000")
    good = P.run_plugin_detector(fake_plugins.Scored([((1, 2, 3, 4), 0.5)]), "d", "p:m",
                                 P.plugin_frame(_Frame()), "mug", where="x")
    assert good == [{"box": [1.0, 2.0, 3.0, 4.0], "score": 0.5}]


# --- the runs -----------------------------------------------------------------------------------

def test_a_user_tracker_runs_beside_the_peers_and_is_summarised(fake):
    from pfmf.experiments.sweep.tracking import make_trackers, summarise, track_frames
    from test_sweep_tracking import _frames

    trackers, _ = make_trackers(("camshift",), None, seed=0, object_name="target",
                                plugins=(("still", "fake_plugins:good"),))
    doc = track_frames(_frames(), trackers)
    assert list(doc["peers"]) == ["still"] and len(doc["peers"]["still"]["box"]) == 12
    assert doc["peers"]["still"]["box"][5] == doc["frames"][0]["gt_box"]  # it never moves
    assert "still" in summarise(doc)["trackers"]
    trackers, _ = make_trackers(("camshift",), None, seed=0, object_name="target",
                                plugins=(("oops", "fake_plugins:raising"),))
    with pytest.raises(InputError, match="tracker 'oops' .* on frame 3 raised"):
        track_frames(_frames(), trackers)


def test_a_sweep_refuses_a_user_tracker_named_as_a_built_in():
    from pfmf.experiments.sweep.sequence import SweepConfig

    with pytest.raises(InputError, match="'mil' is a built-in tracker's"):
        SweepConfig(object="tea_box", frames=4, plugins=(("mil", "a.b:c"),))


def test_table1_scores_a_user_detector_as_one_more_method(fake, tmp_path):
    from pfmf.experiments.table1 import protocol as T
    from test_table1_protocol import OBJECTS, _run, fake_runner, make_scene_set

    make_scene_set(tmp_path / "scenes")
    seen = []

    def runner(task):
        assert task.user is not None and task.user.objects == OBJECTS
        seen.extend(m for m, _, _ in task.queries)
        return fake_runner(task)

    plain = _run(tmp_path, "plain")
    doc = _run(tmp_path, "mine", runner=runner, detectors=(("mine", "fake_plugins:detector"),))
    assert set(seen) == {"proposed", "colour_only", "mine"}
    assert doc["methods"] == ["proposed", "colour_only", "mine"]
    assert doc["user_detectors"] == {"mine": "fake_plugins:detector"}
    for c, per in plain["conditions"].items():  # the built-in rows are untouched
        assert {m: v for m, v in doc["conditions"][c].items() if m != "mine"} == per
        assert set(doc["centre_rule"]["conditions"][c]) == set(per) | {"mine"}
    md = (tmp_path / "mine" / "table1.md").read_text()
    assert "| normal | mine |" in md and "User detectors" in md
    assert "User detectors" not in (tmp_path / "plain" / "table1.md").read_text()
    with pytest.raises(InputError, match="'proposed' is a built-in method's"):
        _run(tmp_path, "clash", detectors=(("proposed", "fake_plugins:detector"),))
    with pytest.raises(InputError, match="without the method.s. detect"):
        _run(tmp_path, "bad", detectors=(("bad", "fake_plugins:any_good"),))
    assert T.UserDetectors((("m", "fake_plugins:detector"),), ("a",), 0, "db").make()["m"][0] \
        == "fake_plugins:detector"


def test_bad_plugin_flags_fail_before_any_work(tmp_path, capsys):
    assert main(["sweep", "--object", "tea_box", "--out", str(tmp_path / "s"),
                 "--tracker", "examples.template_tracker"]) == 2
    assert "expected package.module:factory" in capsys.readouterr().err
    assert not (tmp_path / "s" / "db.npz").exists()
    assert main(["sweep", "--object", "tea_box", "--out", str(tmp_path / "s"),
                 "--levels", "1", "--tracker", "examples.template_tracker:make"]) == 2
    assert "not with --levels" in capsys.readouterr().err
    assert main(["table1", "--scenes", str(tmp_path), "--out", str(tmp_path / "t"),
                 "--detector", "examples.colour_detector:nope"]) == 2
    assert "its callables: ColourDetector, load_database, make" in capsys.readouterr().err


def test_bad_follow_tracker_flags_fail_before_any_work(tmp_path, capsys):
    out = tmp_path / "f"
    assert main(["follow", "--object", "tea_box", "--ticks", "6", "--out", str(out),
                 "--tracker", "nocolon"]) == 2
    assert "expected package.module:factory" in capsys.readouterr().err
    assert not out.exists()
    assert main(["follow", "--object", "tea_box", "--ticks", "6", "--out", str(out),
                 "--tracker", "oracle=examples.template_tracker:make"]) == 2
    err = capsys.readouterr().err
    assert "'oracle' is a built-in one" in err and "still" in err and "mil" in err
    assert not out.exists()


@pytest.mark.parametrize("command, flag", [("sweep", "--tracker"), ("table1", "--detector"),
                                           ("follow", "--tracker")])
def test_the_flags_are_in_the_help(command, flag, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = capsys.readouterr().out
    assert flag in text and "PACKAGE.MODULE:FACTORY" in text and "docs/plugins.md" in text


# --- the examples through the command line (slow) -----------------------------------------------

@pytest.mark.slow
@pytest.mark.xdist_group("e2e_plugins")
def test_the_example_tracker_runs_in_pfmf_sweep(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)  # as a user runs it: from the repository's root
    monkeypatch.delitem(sys.modules, "examples.template_tracker", raising=False)
    out = tmp_path / "sweep"
    assert main(["sweep", "--object", "tea_box", "--frames", "8", "--out", str(out),
                 "--trackers", "proposed,mil", "--no-progress",
                 "--tracker", "examples.template_tracker:make"]) == 0
    doc = json.loads((out / "sweep.json").read_text())
    name = "examples.template_tracker:make"
    assert doc["plugins"] == {name: name} and set(doc["peers"]) == {"mil", name}
    assert len(doc["peers"][name]["iou"]) == 8
    assert doc["summary"]["trackers"][name]["all"]["frames"] == 7
    assert f"| {name} |" in (out / "sweep.md").read_text()
    assert (out / "success.png").stat().st_size > 0


@pytest.mark.slow
@pytest.mark.xdist_group("e2e_plugins")
def test_the_example_tracker_drives_a_head_in_pfmf_follow(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)  # as a user runs it: from the repository's root
    monkeypatch.delitem(sys.modules, "examples.template_tracker", raising=False)
    out = tmp_path / "follow"
    name = "examples.template_tracker:make"
    assert main(["follow", "--object", "tea_box", "--motion", "roll", "--light", "lamp_off",
                 "--ticks", "6", "--trackers", "oracle", "--tracker", name, "--out", str(out),
                 "--no-progress"]) == 0
    doc = json.loads((out / "follow.json").read_text())
    assert set(doc["runs"]) == {"oracle", name} and doc["plugins"] == {name: name}
    run = doc["runs"][name]
    assert len(run["ticks"]) == 6
    assert set(run["summary"]) >= {"in_view", "centred", "pan_error_deg", "auc"}
    assert f"| {name} |" in (out / "follow.md").read_text()
    # the sweep: the user tracker is one more column, resumed by its name
    sweep = tmp_path / "sweep"
    args = ["follow", "--sweep", "--objects", "tea_box", "--motion", "roll", "--light",
            "lamp_off", "--ticks", "4", "--trackers", "oracle", "--tracker", f"mine={name}",
            "--out", str(sweep), "--no-progress"]
    assert main(args) == 0 and main(args) == 0
    doc = json.loads((sweep / "follow_sweep.json").read_text())
    assert doc["heads"] == ["oracle", "mine"] and set(doc["mean"]) == {"oracle", "mine"}
    assert len((sweep / "follow_records.jsonl").read_text().splitlines()) == 1


@pytest.fixture(scope="module")
def tiny_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_plugins")
    objects = "tea_box,ball"
    assert main(["scenes", "--count", "1", "--out", str(root / "scenes"), "--objects", objects,
                 "--seed", "3", "--no-progress"]) == 0
    assert main(["learn", "--out", str(root / "db.npz"), "--seed", "0", "--objects", objects,
                 "--calibration-scenes", "0", "--no-progress"]) == 0
    return root


@pytest.mark.slow
@pytest.mark.xdist_group("e2e_plugins")
def test_the_example_detector_runs_in_pfmf_table1(tiny_set, monkeypatch):
    monkeypatch.chdir(ROOT)
    root = tiny_set

    def table1(out, *extra):
        assert main(["table1", "--scenes", str(root / "scenes"), "--db", str(root / "db.npz"),
                     "--out", str(root / out), "--methods", "proposed", "--workers", "2",
                     "--no-progress", *extra]) == 0
        return json.loads((root / out / "table1.json").read_text())

    plain = table1("plain")
    doc = table1("mine", "--detector", "hs=examples.colour_detector:make")
    assert doc["methods"] == ["proposed", "hs"]
    assert doc["user_detectors"] == {"hs": "examples.colour_detector:make"}
    assert set(doc["calibration"]) == {"proposed"}
    lines = (root / "mine" / "detections.jsonl").read_text().splitlines()
    recs = [json.loads(line) for line in lines]
    mine = [r for r in recs if r["method"] == "hs"]
    assert len(mine) == 3 * 2 and all(0 <= d["score"] <= 1 for r in mine
                                      for d in r["detections"])
    # the built-in method's records are those of a run without the user detector
    builtin = sorted(line for line, r in zip(lines, recs, strict=True)
                     if r["method"] == "proposed")
    assert builtin == sorted((root / "plain" / "detections.jsonl").read_text().splitlines())
    for c, per in plain["conditions"].items():
        assert doc["conditions"][c]["proposed"] == per["proposed"]
        assert set(doc["conditions"][c]) == {"proposed", "hs"}
    assert "| normal | hs |" in (root / "mine" / "table1.md").read_text()
    # a rerun resumes: nothing runs again, the same table
    before = (root / "mine" / "table1.json").read_bytes()
    table1("mine", "--detector", "hs=examples.colour_detector:make")
    assert (root / "mine" / "detections.jsonl").read_text().splitlines() == lines
    assert (root / "mine" / "table1.json").read_bytes() == before
