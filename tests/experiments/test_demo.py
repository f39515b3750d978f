"""pfmf demo end to end (slow), on a reduced set: outputs, formats, an independent recount,
the follow episode."""

from __future__ import annotations

import json

import pytest
from pfmf.experiments.cli import main
from test_table1_protocol import brute_force

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("e2e_demo")]


def test_demo_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--scenes-per-condition", "1", "--frames", "8",
                 "--objects", "ball,coffee_mug,tea_box,bowl", "--object", "cereal_box",
                 "--calibration-scenes", "2", "--follow-ticks", "12", "--no-progress"]) == 0
    said = capsys.readouterr().out
    assert str(out / "report.md") in said and str(out / "demo.rrd") in said
    report = (out / "report.md").read_text()
    assert "| normal | proposed |" in report and "| proposed |" in report
    for rel in ("table1/table1_f.png", "table1/pr_normal.png", "sweep/sweep.png",
                "sweep/success.png", "follow/follow.png", "follow/contact.png"):
        assert f"({rel})" in report and (out / rel).stat().st_size > 5000, rel
    assert (out / "demo.rrd").read_bytes()[:3] == b"RRF"
    assert (out / "follow" / "follow.rrd").read_bytes()[:3] == b"RRF"
    assert "follow/follow.rrd" in report and str(out / "follow") in said
    t1 = json.loads((out / "table1" / "table1.json").read_text())
    assert set(t1["objects"]) == {"coffee_mug", "cereal_box", "bowl", "ball", "tea_box"}
    want = brute_force(out / "table1" / "detections.jsonl", out / "scenes")
    for c, per in t1["conditions"].items():
        for m, cell in per.items():
            assert [cell["true_detected"], cell["detected"], cell["true_regions"]] == want[c][m]
    # the size table of table1.json is in the report, cell for cell
    assert "By apparent size" in report
    for c, per in t1["sizes"]["conditions"].items():
        for m, cells in per.items():
            for k, v in cells.items():
                assert f"{v['f_measure']:.3f} ({v['recall']:.2f} / {v['precision']:.2f}), " \
                       f"{v['true_regions']}" in report, (c, m, k)
    assert {m: c["scenes"] for m, c in t1["calibration"].items()} == {
        "proposed": 2, "colour_only": 2}
    sw = json.loads((out / "sweep" / "sweep.json").read_text())
    assert len(sw["frames"]) == 8 and sw["object"] == "cereal_box"
    # the follow episode: the sweep's target carried to dark, proposed, MIL and the oracle
    fo = json.loads((out / "follow" / "follow.json").read_text())
    assert fo["episode"] == {"object": "cereal_box", "motion": "carry", "light": "fade_dark",
                             "ticks": 12, "tick_s": 0.1}
    assert set(fo["runs"]) == {"proposed", "mil", "oracle"}
    assert "## Closed loop" in report
    section = report.split("## Closed loop", 1)[1].split("\n## ", 1)[0]
    assert "| head | in view | centred | pan err deg | tilt err deg | until lost |" in section
    at = {}
    for name, run in fo["runs"].items():
        s = run["summary"]
        assert len(run["ticks"]) == 12
        at[name] = section.index(f"| {name} |")
        assert f"| {name} | {s['in_view']:.2f} | {s['centred']:.2f} | " \
               f"{s['pan_error_deg']:.1f} | {s['tilt_error_deg']:.1f} |" in section, name
    # rows in the run's order (follow.json sorts its keys); the contact sheet is proposed's
    assert at["proposed"] < at["mil"] < at["oracle"] and "contact sheet, proposed" in section
    # a second run keeps every stage and rewrites the report only
    assert main(["demo", "--out", str(out), "--scenes-per-condition", "1", "--frames", "8",
                 "--objects", "ball,coffee_mug,tea_box,bowl", "--object", "cereal_box",
                 "--calibration-scenes", "2", "--follow-ticks", "12", "--no-progress"]) == 0
    assert capsys.readouterr().out.count("already done, kept") == 5
