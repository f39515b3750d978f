"""``pfmf follow --rrd``: the episode's recording, read back with rerun's own tools and
checked against follow.json (two outputs of one run, the same numbers); follow.json is the
same with and without the recording."""

import json
import math

import pfmf.sim.gl  # noqa: F401  (chooses MuJoCo's offscreen backend before mujoco loads)

# isort: split
import mujoco
import numpy as np
import pytest
import rerun.blueprint as rrb
from pfmf.experiments.cli import main
from pfmf.experiments.recording.blueprint import build_blueprint
from pfmf.experiments.recording.episode import (
    GEOM_KINDS,
    QUANTITIES,
    camera_path,
    eye_beside,
    link_path,
)
from test_recording import read_back, rrd_verify

HEADS = ("proposed", "camshift", "oracle", "still")


def test_geom_kinds_are_mujocos():
    assert GEOM_KINDS == {int(mujoco.mjtGeom.mjGEOM_BOX): "boxes",
                          int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinders"}


def test_blueprint_gains_the_follow_tab_only_for_an_episode():
    plain = build_blueprint(["tea_box"])
    follow = build_blueprint(["tea_box"], follow_heads=HEADS,
                             follow_eye=eye_beside((0.6, -1.3), 90.0))
    assert isinstance(plain, rrb.Blueprint) and isinstance(follow, rrb.Blueprint)
    top = follow.root_container
    assert isinstance(top, rrb.Tabs)
    assert [c.name for c in top.contents][0] == "Follow (closed loop)"
    assert not isinstance(plain.root_container, rrb.Tabs)


def test_eye_beside_sits_left_of_the_robot_and_looks_ahead():
    pos, look = eye_beside((0.6, -1.3), 90.0, left_m=1.7, ahead_m=0.3, up_m=2.3, look_m=1.3)
    assert np.allclose(pos, (0.6 - 1.7, -1.3 + 0.3, 2.3))   # facing +y: left is -x
    assert np.allclose(look, (0.6, -1.3 + 1.3, 0.7))


def _mat(flat) -> np.ndarray:
    """rerun's Mat3x3 (column-major, 9 values) -> (3, 3)."""
    return np.asarray(flat, np.float64).reshape(3, 3).T


@pytest.mark.slow
@pytest.mark.xdist_group("e2e_follow")
def test_follow_rrd_holds_the_episode_and_leaves_follow_json_alone(tmp_path):
    base = ["follow", "--object", "tea_box", "--motion", "carry", "--light", "fade_dark",
            "--ticks", "3", "--trackers", ",".join(HEADS), "--no-progress"]
    rrd = tmp_path / "a" / "follow.rrd"
    assert main(base + ["--out", str(tmp_path / "a"), "--rrd", str(rrd)]) == 0
    db = str(tmp_path / "a" / "db.npz")
    assert main(base + ["--out", str(tmp_path / "b"), "--db", db]) == 0
    a = (tmp_path / "a" / "follow.json").read_bytes()
    assert a == (tmp_path / "b" / "follow.json").read_bytes()

    rrd_verify(rrd)
    rows = read_back(rrd)
    doc = json.loads(a)
    for head in HEADS:
        for link in ("base", "pan", "tilt"):
            assert link_path(head, link) in {p.lstrip("/") for p in rows}
        cam = "/" + camera_path(head)
        assert any("Pinhole:image_from_camera" in r for r in rows[cam])
        assert len([r for r in rows[cam + "/view/colour"] if not r["_static"]]) == 3
        ticks = doc["runs"][head]["ticks"]
        for q, (field, _) in QUANTITIES.items():
            got = {r["frame"]: r["Scalars:scalars"][0]
                   for r in rows[f"/plots/follow/{q}/{head}"] if not r["_static"]}
            assert sorted(got) == [0, 1, 2], (q, head)
            if field is not None:
                assert [got[k] for k in range(3)] == [t[field] for t in ticks], (q, head)
        # the links' transforms (MuJoCo body poses) turn by the joint angles in follow.json
        pan = {r["frame"]: _mat(r["Transform3D:mat3x3"][0])
               for r in rows["/" + link_path(head, "pan")] if not r["_static"]}
        tilt = {r["frame"]: _mat(r["Transform3D:mat3x3"][0])
                for r in rows["/" + link_path(head, "tilt")] if not r["_static"]}
        for k, t in enumerate(ticks):
            R, S = pan[k], tilt[k]
            assert math.degrees(math.atan2(R[1, 0], R[0, 0])) == pytest.approx(t["pan_deg"],
                                                                              abs=1e-4)
            assert math.degrees(math.atan2(S[2, 0], S[0, 0])) == pytest.approx(t["tilt_deg"],
                                                                              abs=1e-4)
    path = [r for r in rows["/world/follow/target/path"] if not r["_static"]]
    last = max(path, key=lambda r: r["frame"])["LineStrips3D:strips"][0]
    first = doc["runs"][HEADS[0]]["ticks"]
    assert np.allclose(last, [t["target"] for t in first], atol=1e-6)
    # the first head's frames and tracker as the observer logs them
    assert "/world/rig/ccd_left/colour" in rows and "/plots/light_level" in rows
    assert any(p.startswith("/world/rig/ccd_left/tea_box/particles") for p in rows)
    assert "/world/rig/ccd_left/tea_box/track" in rows


def test_follow_rrd_refused_with_sweep(tmp_path, capsys):
    code = main(["follow", "--sweep", "--objects", "tea_box", "--trackers", "oracle",
                 "--out", str(tmp_path), "--rrd", str(tmp_path / "x.rrd"), "--no-progress"])
    assert code == 2
    assert "--rrd" in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists()
