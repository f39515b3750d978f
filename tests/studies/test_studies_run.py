"""Every probe in studies/ still runs as a script, end to end, on a tiny scene set: its
command line parses, it reads the project's files, and it prints its table (slow)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from pfmf.experiments.cli import main

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("e2e_studies")]

ROOT = Path(__file__).resolve().parents[2]
OBJECTS = "coffee_mug,ball,tea_box"
STUDIES = ("colour_constancy", "detection_ceiling", "detection_diagnostics",
           "false_detections", "feature_auc", "target_verdicts", "texture_light",
           "tracker_sweeps", "extended_verifier")
"""Every probe; ``extended_verifier`` runs in tests/experiments/test_extended_end_to_end.py,
beside the database whose verifiers it needs."""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("studies")
    assert main(["scenes", "--count", "1", "--out", str(root / "scenes"), "--objects", OBJECTS,
                 "--seed", "3", "--no-progress", "--workers", "2"]) == 0
    assert main(["learn", "--out", str(root / "db.npz"), "--seed", "0", "--objects", OBJECTS,
                 "--calibration-scenes", "2", "--workers", "2", "--no-progress"]) == 0
    assert main(["table1", "--scenes", str(root / "scenes"), "--db", str(root / "db.npz"),
                 "--out", str(root / "table1"), "--objects", OBJECTS, "--no-progress",
                 "--workers", "2"]) == 0
    return root


def _run(name: str, *args: str, cwd: Path) -> str:
    """Run ``studies/<name>.py`` as a user would, from outside the checkout."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run([sys.executable, str(ROOT / "studies" / f"{name}.py"), *args],
                         capture_output=True, text=True, cwd=cwd, env=env, timeout=600)
    assert out.returncode == 0, f"{name}: exit {out.returncode}\n{out.stderr[-3000:]}"
    return out.stdout


def _table_rows(text: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in text.splitlines()
            if line.startswith("|") and not line.startswith("|---")]


def test_every_study_is_covered_here():
    assert {p.stem for p in (ROOT / "studies").glob("*.py")} == set(STUDIES)


def test_colour_constancy(tiny):
    out = _run("colour_constancy", "--scenes", str(tiny / "scenes"), "--db",
               str(tiny / "db.npz"), "--limit", "1", cwd=tiny)
    assert len(_table_rows(out)) >= 2


def test_detection_ceiling(tiny):
    out = _run("detection_ceiling", "--scenes", str(tiny / "scenes"), "--db",
               str(tiny / "db.npz"), "--limit", "1", "--stride", "40", "--workers", "2",
               cwd=tiny)
    rows = _table_rows(out)
    assert {"normal", "different_colour", "dark"} <= {r[0] for r in rows}


def test_detection_diagnostics_collect_then_analyse(tiny):
    lines = tiny / "diag.jsonl"
    _run("detection_diagnostics", "collect", "--scenes", str(tiny / "scenes"), "--db",
         str(tiny / "db.npz"), "--per-condition", "1", "--out", str(lines), "--workers", "2",
         "--objects", "tea_box", cwd=tiny)
    # one line per (scene, condition, method, object): 3 conditions x 2 methods x 1 object
    assert len(lines.read_text().splitlines()) == 6
    out = _run("detection_diagnostics", "analyse", str(lines), cwd=tiny)
    assert out.splitlines()[0].split()[:3] == ["condition", "method", "current"]
    assert "detector at min_score" in out


def test_false_detections(tiny):
    out = _run("false_detections", "--run", str(tiny / "table1"), "--scenes",
               str(tiny / "scenes"), cwd=tiny)
    assert _table_rows(out)


def test_feature_auc(tiny):
    out = _run("feature_auc", "--scenes", str(tiny / "scenes"), "--db", str(tiny / "db.npz"),
               "--limit", "1", "--random", "5", cwd=tiny)
    rows = {line.split()[0]: line.split() for line in out.splitlines()[1:]
            if not line.startswith(" ")}
    assert set(rows) == {"normal", "different_colour", "dark"}
    for r in rows.values():  # AUCs of colour, texture, depth and the combined cost
        assert all(0.0 <= float(v) <= 1.0 for v in r[2:6])


def test_target_verdicts(tiny):
    out = _run("target_verdicts", "--scenes", str(tiny / "scenes"), "--db",
               str(tiny / "db.npz"), "--limit", "1", "--workers", "2", "--seed", "0",
               cwd=tiny)
    assert len([r for r in _table_rows(out) if r[0] != "condition"]) == 3


def test_texture_light(tiny):
    out = _run("texture_light", "--scenes", str(tiny / "scenes"), "--sigmas", "0,1.5",
               "--count", "1", cwd=tiny)
    lines = [line for line in out.splitlines() if line.startswith("sigma ")]
    assert [line.split()[1] for line in lines] == ["0.00", "1.50"]
    assert all(line.count("AUC") == 3 for line in lines)


def test_tracker_sweeps(tiny):
    out = _run("tracker_sweeps", "--db", str(tiny / "db.npz"), "--objects", "tea_box",
               "--frames", "8", "--workers", "1", "--trackers", "proposed,camshift", cwd=tiny)
    rows = _table_rows(out)
    assert any(r[0] == "tea_box" for r in rows)
