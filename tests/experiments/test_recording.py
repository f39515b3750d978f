"""Rerun recordings: sinks and path checks, pure helpers, and recordings read back with
rerun's own tools (``rerun rrd verify`` and ``rerun.chunk.RrdReader``)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import types
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import pytest

from detector.errors import FileFormatError, InputError
from detector.observer import Observer
from experiments.commands import view
from experiments.recording import (
    FEATURES,
    RerunObserver,
    boxes_and_labels,
    boxes_from_segmentation,
    check_rrd_path,
    close_recording,
    colourise_map,
    grpc_url,
    likelihood_style,
    open_recording,
    subsample_indices,
)
from experiments.recording_synthetic import converging_particles, synthetic_frame, target_box

ENV = {**os.environ, "RERUN_ANALYTICS": "0"}
CCD = "/world/rig/ccd_left"


def _args(rrd=None, connect=None):
    return types.SimpleNamespace(rrd=None if rrd is None else str(rrd), connect=connect)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_back(path: Path) -> dict[str, list[dict]]:
    """Entity path -> rows (column name -> value, plus ``_static``), via rerun's RrdReader."""
    from rerun.chunk import RrdReader

    rows: dict[str, list[dict]] = defaultdict(list)
    for chunk in RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        table = {}
        for name in batch.schema.names:
            if name == "log_time" or name.startswith("rerun.controls"):
                continue
            if name.endswith(":buffer"):  # image bytes: only their presence matters here
                table[name] = ["<bytes>"] * batch.num_rows
            else:
                table[name] = batch.column(name).to_pylist()
        n = chunk.num_rows
        for i in range(n):
            row = {k: v[i] for k, v in table.items()}
            row["_static"] = bool(chunk.is_static)
            rows[str(chunk.entity_path)].append(row)
    return rows


def rrd_verify(path: Path) -> None:
    out = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(path)],
                         capture_output=True, text=True, env=ENV, timeout=120)
    assert out.returncode == 0, out.stderr + out.stdout


# ----------------------------------------------------------------------------- sinks


def test_no_recording_when_neither_flag_is_given():
    assert open_recording(_args()) is None


def _unwritable(tmp_path: Path, kind: str) -> Path:
    if kind == "directory":
        return tmp_path
    if kind == "parent_is_a_file":
        (tmp_path / "plain").write_text("x")
        return tmp_path / "plain" / "run.rrd"
    return Path("/proc/pfmf_no_such_dir/run.rrd")  # read-only filesystem, folder not creatable


@pytest.mark.parametrize("kind", ["directory", "parent_is_a_file", "read_only_fs"])
def test_unwritable_rrd_path_fails_before_the_run_naming_it(tmp_path, kind):
    bad = _unwritable(tmp_path, kind)
    with pytest.raises(InputError) as err:
        open_recording(_args(rrd=bad))
    assert str(bad) in str(err.value)


def test_read_only_existing_file_is_refused():
    target = Path("/proc/version")  # exists, cannot be opened for writing even by root
    with pytest.raises(InputError, match="/proc/version"):
        check_rrd_path(target)


def test_path_check_creates_folder_but_leaves_no_file(tmp_path):
    p = tmp_path / "new" / "deeper" / "run.rrd"
    assert check_rrd_path(p) == p
    assert p.parent.is_dir() and not p.exists()


@pytest.mark.parametrize("address, url", [
    ("default", None),
    ("rerun+http://127.0.0.1:9876/proxy", "rerun+http://127.0.0.1:9876/proxy"),
    ("rerun+https://example.org/proxy", "rerun+https://example.org/proxy"),
    ("127.0.0.1:9999", "rerun+http://127.0.0.1:9999/proxy"),
])
def test_connect_addresses(address, url):
    assert grpc_url(address) == url


@pytest.mark.parametrize("address", ["http://x:1", "nonsense", "host:port", "a/b:12"])
def test_bad_connect_address_lists_valid_forms(address):
    with pytest.raises(InputError, match="valid forms"):
        grpc_url(address)


def test_connect_to_nothing_fails_before_the_run():
    port = _free_port()
    with pytest.raises(InputError, match=f"127.0.0.1:{port}"):
        open_recording(_args(connect=f"rerun+http://127.0.0.1:{port}/proxy"))


def test_observer_satisfies_the_protocol(tmp_path):
    rec = open_recording(_args(rrd=tmp_path / "p.rrd"))
    assert isinstance(RerunObserver(rec), Observer)
    close_recording(rec)


@pytest.mark.parametrize("log_every, max_particles", [(0, None), (1, 0), (-2, 5)])
def test_bad_rates_are_refused(tmp_path, log_every, max_particles):
    rec = open_recording(_args(rrd=tmp_path / "p.rrd"))
    with pytest.raises(InputError):
        RerunObserver(rec, log_every=log_every, max_particles=max_particles)
    close_recording(rec)


# ----------------------------------------------------------------------------- pure helpers


@pytest.mark.parametrize("n, k", [(0, 5), (10, None), (10, 10), (10, 3), (1000, 7), (7, 1)])
def test_subsample_indices(n, k):
    idx = subsample_indices(n, k)
    m = n if k is None else min(n, k)
    assert len(idx) == m and len(np.unique(idx)) == m
    assert np.all(np.diff(idx) > 0) and (m == 0 or (idx[0] == 0 and idx[-1] < n))
    if m:  # one index per stride (systematic sampling): brute force over the strides
        bins = np.floor(idx / (n / m)).astype(int)
        np.testing.assert_array_equal(bins, np.arange(m))


def test_likelihood_style_matches_opencv_viridis_and_is_monotone():
    lk = np.array([0.2, 0.0, 1.0, 0.5])
    radii, rgb = likelihood_style(lk, radius_px=(1.0, 5.0))
    np.testing.assert_allclose(radii, [1.8, 1.0, 5.0, 3.0], rtol=1e-6)
    lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_VIRIDIS)
    expect = lut[np.round(np.array([0.2, 0.0, 1.0, 0.5]) * 255).astype(int), 0, ::-1]
    np.testing.assert_array_equal(rgb, expect)
    # scale invariance: likelihoods are relative
    r2, c2 = likelihood_style(lk * 1e-9 + 3.0)
    r1, c1 = likelihood_style(lk)
    np.testing.assert_allclose(r1, r2, rtol=1e-5)
    np.testing.assert_array_equal(c1, c2)


def test_likelihood_style_constant_and_empty():
    radii, rgb = likelihood_style(np.full(5, 0.3))
    assert np.all(radii == radii[0]) and np.all(rgb == rgb[0])
    r0, c0 = likelihood_style(np.zeros(0))
    assert r0.shape == (0,) and c0.shape == (0, 3)


def test_colourise_map_equals_opencv():
    rng = np.random.default_rng(0)
    m = rng.random((30, 40)).astype(np.float32)
    m[0, 0] = np.nan
    out = colourise_map(m)
    u8 = np.round(np.nan_to_num(m) * 255).astype(np.uint8)
    np.testing.assert_array_equal(out, cv2.applyColorMap(u8, cv2.COLORMAP_VIRIDIS))


@pytest.mark.parametrize("seed", range(5))
def test_boxes_from_segmentation_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    seg = np.zeros((60, 80), np.int32)
    for inst in range(1, 6):
        x, y = rng.integers(0, 70), rng.integers(0, 50)
        seg[y:y + rng.integers(1, 10), x:x + rng.integers(1, 10)] = inst
    instances = {i: f"obj{i}" for i in range(1, 8)}  # 6 and 7 are not visible
    boxes, labels = boxes_from_segmentation(seg, instances)
    expect = {}
    for i in range(1, 8):
        ys, xs = np.nonzero(seg == i)
        if len(xs):
            expect[f"obj{i}"] = (xs.min(), ys.min(), xs.max() - xs.min() + 1,
                                 ys.max() - ys.min() + 1)
    assert labels == list(expect)
    np.testing.assert_array_equal(boxes, np.array(list(expect.values()), float).reshape(-1, 4))


def test_boxes_and_labels_accepts_detection_likes():
    det = types.SimpleNamespace(object="mug", box_xywh=(1, 2, 3, 4), score=0.5)
    boxes, labels = boxes_and_labels([det, (5, 6, 7, 8), {"box": (0, 0, 1, 1)}], "cand")
    np.testing.assert_array_equal(boxes, [[1, 2, 3, 4], [5, 6, 7, 8], [0, 0, 1, 1]])
    assert labels == ["mug 0.50", "cand", "cand"]


def test_synthetic_frame_is_consistent():
    f = synthetic_frame(np.random.default_rng(0))
    x, y, w, h = target_box(f)
    assert np.allclose(f.depth[int(y + h / 2), int(x + w / 2)], 1.3)
    # TOF points reproject into the TOF image at their own depth
    Kt = f.cameras["tof"].K
    uv = (Kt @ (f.points_tof / f.points_tof[:, 2:3]).T).T[:, :2]
    np.testing.assert_allclose(f.tof_depth[uv[:, 1].astype(int), uv[:, 0].astype(int)],
                               f.points_tof[:, 2], rtol=1e-5)


# ----------------------------------------------------------------------------- view


def test_view_rejects_missing_directory_and_non_rrd(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        view.check_rrd_file(tmp_path / "none.rrd")
    with pytest.raises(InputError, match="not a file"):
        view.check_rrd_file(tmp_path)
    txt = tmp_path / "notes.rrd"
    txt.write_text("hello")
    with pytest.raises(FileFormatError, match="notes.rrd"):
        view.check_rrd_file(txt)


def test_view_web_binds_loopback_only(tmp_path):
    cmd = view.viewer_command(tmp_path / "a.rrd", web=True, port=0, grpc_port=1234)
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1" and "--web-viewer" in cmd
    assert view.viewer_command(tmp_path / "a.rrd", web=False, port=0)[-1].endswith("a.rrd")


# ----------------------------------------------------------------------------- recordings


def _synthetic_detection(obs: RerunObserver, frame, frame_index: int, rng, *, n: int,
                         iterations: int, name: str = "target") -> None:
    box = target_box(frame)
    obs.begin_query(name, frame_index)
    for it in range(iterations):
        xy, lk = converging_particles(rng, box, n, it)
        obs.on_iteration(object_name=name, iteration=it, particles_xy=xy, likelihoods=lk,
                         window_wh=np.full((n, 2), 100.0),
                         weights={"colour": 1.0 - 0.1 * it, "texture": 0.5, "depth": 1.0},
                         distances={f: rng.random(n) for f in FEATURES})
    pmap = np.zeros(frame.depth.shape, np.float32)
    x, y, w, h = (int(v) for v in box)
    pmap[y:y + h, x:x + w] = 1.0
    obs.on_map(object_name=name, probability_map=pmap, threshold=0.5)
    det = types.SimpleNamespace(object=name, box_xywh=tuple(box), score=0.9)
    obs.on_detections(object_name=name, candidates=[det, (0, 0, 10, 10)], detections=[det])


def _frames_of(rows) -> list[int]:
    return sorted(r["frame"] for r in rows)


def test_detection_recording_reads_back(tmp_path):
    path = tmp_path / "det.rrd"
    rec = open_recording(_args(rrd=path), recording_id="det-test")
    obs = RerunObserver(rec, max_particles=40)
    rng = np.random.default_rng(1)
    frame = synthetic_frame(rng)
    obs.log_frame(frame, frame_index=0)
    for name in ("target", "other"):
        _synthetic_detection(obs, frame, 0, rng, n=150, iterations=4, name=name)
    obs.send_blueprint()
    close_recording(rec)
    rrd_verify(path)
    rows = read_back(path)

    parts = rows[f"{CCD}/target/particles"]
    assert len(parts) == 4 and sorted(r["iteration"] for r in parts) == [0, 1, 2, 3]
    assert all(len(r["Points2D:positions"]) == 40 and len(r["Points2D:radii"]) == 40
               and len(r["Points2D:colors"]) == 40 for r in parts)
    assert {r["frame"] for r in parts} == {0}
    for name in ("target", "other"):
        assert f"/maps/{name}/probability" in rows and f"{CCD}/{name}/detections" in rows
        det_row = rows[f"{CCD}/{name}/detections"][0]
        assert len(det_row["Boxes2D:half_sizes"]) == 1
        assert det_row["Boxes2D:labels"] == [f"{name} 0.90"]
        assert len(rows[f"{CCD}/{name}/candidates"][0]["Boxes2D:half_sizes"]) == 2
        for f in FEATURES:
            per_iter = rows[f"/plots/iterations/weights/{name}/{f}"]
            assert sum("Scalars:scalars" in r for r in per_iter) == 4
            per_frame = [r for r in rows[f"/plots/weights/{name}/{f}"] if "Scalars:scalars" in r]
            assert len(per_frame) == 1 and "iteration" not in per_frame[0]
    colour_w = [r["Scalars:scalars"][0] for r in rows["/plots/weights/target/colour"]
                if "Scalars:scalars" in r]
    assert colour_w == pytest.approx([0.7])  # the final iteration's weight
    gt = rows[f"{CCD}/ground_truth"][0]
    assert gt["Boxes2D:labels"] == ["target"]
    x, y, w, h = target_box(frame)
    np.testing.assert_allclose(gt["Boxes2D:half_sizes"][0], [w / 2, h / 2])
    np.testing.assert_allclose(gt["Boxes2D:centers"][0], [x + w / 2, y + h / 2])
    pts = rows["/world/rig/tof/points"][0]
    assert len(pts["Points3D:positions"]) == len(frame.points_tof)
    for entity, column in [(f"{CCD}/colour", "Image:buffer"),
                           (f"{CCD}/depth", "DepthImage:meter"),
                           ("/world/rig/tof/sensor/depth", "DepthImage:buffer"),
                           ("/world/rig", "Transform3D:translation"),
                           ("/plots/light_level", "Scalars:scalars")]:
        assert any(column in r and not r["_static"] for r in rows[entity]), entity
    assert rows[f"{CCD}/depth"][0]["DepthImage:meter"] == [1.0]
    for cam in ("ccd_left", "ccd_right"):
        pin = [r for r in rows[f"/world/rig/{cam}"] if "Pinhole:image_from_camera" in r]
        assert len(pin) == 1 and pin[0]["_static"]
    pin = rows["/world/rig/tof/sensor"][0]
    np.testing.assert_allclose(np.reshape(pin["Pinhole:image_from_camera"][0], (3, 3)).T,
                               frame.cameras["tof"].K, rtol=1e-6)
    assert all(r["_static"] for r in rows["/world"])


def test_template_logged_when_it_changes(tmp_path):
    """A tracker's template is logged when it is not the one last logged: a fixed one once;
    a new one at the next kept frame (log_every 2); None never."""
    path = tmp_path / "template.rrd"
    rec = open_recording(_args(rrd=path))
    obs = RerunObserver(rec, log_every=2)
    first = np.arange(48, dtype=np.float32).reshape(6, 8)
    second = first[::-1].copy()
    for k, t in enumerate([first, first, first, second, second, None, second]):
        obs.log_template(t, object_name="target", frame_index=k)
    obs.log_template(None, object_name="other", frame_index=0)
    obs.send_blueprint()
    close_recording(rec)
    rrd_verify(path)
    rows = read_back(path)
    assert _frames_of(rows["/tracker/target/template"]) == [0, 4]  # 3 is not kept
    assert "/tracker/other/template" not in rows


def test_stretched_grey_by_hand():
    from experiments.recording_helpers import stretched_grey

    g = np.array([[2.0, 4.0], [6.0, 10.0]])
    np.testing.assert_array_equal(stretched_grey(g), [[0, 64], [128, 255]])
    np.testing.assert_array_equal(stretched_grey(np.full((2, 3), 7.0)), np.full((2, 3), 128))
    assert stretched_grey(g).dtype == np.uint8


def test_tracking_recording_reads_back_with_rate_limit(tmp_path):
    path = tmp_path / "track.rrd"
    rec = open_recording(_args(rrd=path))
    obs = RerunObserver(rec, log_every=2, max_particles=25)
    rng = np.random.default_rng(2)
    n_frames = 7
    for k in range(n_frames):
        frame = synthetic_frame(rng, light_level=1.0 - k / n_frames)
        obs.log_frame(frame, frame_index=k)
        if k % 3 == 0:  # the prepared frame as a tracker logs it, after its step
            obs.log_prepared(255 - frame.colour, frame_index=k)
        xy, lk = converging_particles(rng, target_box(frame), 60, 3)
        lost = k == 4
        obs.on_track_step(object_name="target", frame_index=k, particles_xy=xy, likelihoods=lk,
                          box_xywh=None if lost else target_box(frame),
                          weights={"colour": 1.0 - k / n_frames, "texture": 0.4, "depth": 1.0},
                          lost=lost)
    obs.send_blueprint()
    close_recording(rec)
    rrd_verify(path)
    rows = read_back(path)
    kept = [0, 2, 4, 6]
    assert _frames_of(rows[f"{CCD}/target/particles"]) == kept
    assert all(len(r["Points2D:positions"]) == 25 for r in rows[f"{CCD}/target/particles"])
    assert _frames_of(rows[f"{CCD}/colour"]) == kept
    assert _frames_of(rows[f"{CCD}/prepared"]) == [0, 6]  # logged at 0, 3, 6; kept 0, 6
    assert _frames_of(rows["/world/rig"]) == kept
    with pytest.raises(InputError, match="prepared colour must be"):
        obs.log_prepared(frame.colour[:, :, 0], frame_index=0)
    track = {r["frame"]: r for r in rows[f"{CCD}/target/track"] if "Boxes2D:half_sizes" in r}
    assert len(track[4]["Boxes2D:half_sizes"]) == 0 and len(track[2]["Boxes2D:half_sizes"]) == 1
    light = {r["frame"]: r["Scalars:scalars"][0] for r in rows["/plots/light_level"]
             if "Scalars:scalars" in r}
    assert light == pytest.approx({k: 1.0 - k / n_frames for k in kept})
    lost = {r["frame"]: r["Scalars:scalars"][0] for r in rows["/plots/lost/target"]}
    assert lost == {0: 0.0, 2: 0.0, 4: 1.0, 6: 0.0}
    # static data once, however many frames
    assert len([r for r in rows["/world/rig/ccd_left"] if "Pinhole:resolution" in r]) == 1


def test_stale_query_results_are_cleared_and_track_steps_follow_begin_query(tmp_path):
    """A detection at frame 0 must not show at frame 1; a tracker counting its own steps
    from 0 is filed at the sequence's frame given to begin_query."""
    path = tmp_path / "clear.rrd"
    rec = open_recording(_args(rrd=path))
    obs = RerunObserver(rec)
    rng = np.random.default_rng(3)
    frames = [synthetic_frame(rng) for _ in range(3)]
    obs.log_frame(frames[0], frame_index=0)
    _synthetic_detection(obs, frames[0], 0, rng, n=30, iterations=2)
    for k in (1, 2):
        obs.log_frame(frames[k], frame_index=k)
        obs.begin_query("target", k)
        xy, lk = converging_particles(rng, target_box(frames[k]), 30, 3)
        obs.on_track_step(object_name="target", frame_index=k - 1, particles_xy=xy,
                          likelihoods=lk, box_xywh=target_box(frames[k]),
                          weights={"colour": 1.0, "texture": 1.0, "depth": 1.0}, lost=False)
    close_recording(rec)
    rows = read_back(path)
    dets = rows[f"{CCD}/target/detections"]
    assert [r["frame"] for r in dets if "Boxes2D:half_sizes" in r] == [0]
    assert sorted(r["frame"] for r in dets if "Clear:is_recursive" in r) == [1]
    assert sorted(r["frame"] for r in rows["/maps/target"] if "Clear:is_recursive" in r) == [1]
    track_rows = rows[f"{CCD}/target/track"]
    assert [r["frame"] for r in track_rows if "Clear:is_recursive" in r] == [2]
    track = [r["frame"] for r in rows[f"{CCD}/target/track"] if "Boxes2D:half_sizes" in r]
    assert track == [1, 2]


def test_file_and_viewer_sinks_together(tmp_path):
    """--rrd and --connect at once: a gRPC server on loopback receives, the file is whole."""
    import rerun_cli

    port = _free_port()
    exe = os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")
    server = subprocess.Popen([exe, "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
    try:
        for _ in range(100):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                server.poll()
                assert server.returncode is None, "rerun gRPC server did not start"
                import time

                time.sleep(0.1)
        path = tmp_path / "both.rrd"
        rec = open_recording(_args(rrd=path, connect=f"127.0.0.1:{port}"))
        obs = RerunObserver(rec)
        obs.log_frame(synthetic_frame(np.random.default_rng(0)), frame_index=0)
        close_recording(rec)
    finally:
        server.terminate()
        server.wait(timeout=10)
    rrd_verify(path)
    assert f"{CCD}/colour" in read_back(path)


def _model_and_frames():
    dm = pytest.importorskip("detector.model")
    frames = [synthetic_frame(np.random.default_rng(i)) for i in range(3)]
    views = [(f.colour, f.depth, f.segmentation == 1, f.K, 1.3) for f in frames]
    return dm.build_object_model("target", views), frames


def test_recording_does_not_change_detection_or_tracking(tmp_path):
    detect_mod = pytest.importorskip("detector.detect")
    track_mod = pytest.importorskip("detector.track")
    from detector.config import preset

    model, frames = _model_and_frames()
    cfg = preset("proposed")
    seq = [synthetic_frame(np.random.default_rng(10 + k), light_level=1 - 0.2 * k)
           for k in range(3)]

    def run(observer):
        rng = np.random.default_rng(7)
        if observer is not None:
            observer.begin_query("target", 0)
        dets, trace = detect_mod.detect(frames[0], model, config=cfg, rng=rng,
                                        observer=observer)
        tracker = track_mod.Tracker(model, dets[0], config=cfg, rng=rng, width=640,
                                    height=480, observer=observer)
        steps = []
        for k, f in enumerate(seq):
            if observer is not None:
                observer.log_frame(f, frame_index=k + 1)
            steps.append(tracker.step(f))
        return dets, trace, steps

    d0, t0, s0 = run(None)
    rec = open_recording(_args(rrd=tmp_path / "same.rrd"))
    d1, t1, s1 = run(RerunObserver(rec, max_particles=50))
    close_recording(rec)
    assert d0 == d1 and len(d0) >= 1
    for a, b in zip(t0.iterations, t1.iterations, strict=True):
        np.testing.assert_array_equal(a.particles_xy, b.particles_xy)
        np.testing.assert_array_equal(a.likelihoods, b.likelihoods)
    np.testing.assert_array_equal(t0.probability_map, t1.probability_map)
    for a, b in zip(s0, s1, strict=True):
        assert a.box_xywh == b.box_xywh and a.weights == b.weights and a.lost == b.lost
        np.testing.assert_array_equal(a.particles_xy, b.particles_xy)
    rrd_verify(tmp_path / "same.rrd")
    rows = read_back(tmp_path / "same.rrd")
    assert len(rows[f"{CCD}/target/particles"]) == cfg.n_iterations + len(seq)


@pytest.mark.slow
def test_web_viewer_serves_a_recording_on_loopback(tmp_path):
    """``rerun --web-viewer --bind 127.0.0.1`` answers HTTP on loopback for our file."""
    import time
    import urllib.request

    import rerun_cli

    path = tmp_path / "web.rrd"
    rec = open_recording(_args(rrd=path))
    RerunObserver(rec).log_frame(synthetic_frame(np.random.default_rng(0)), frame_index=0)
    close_recording(rec)
    web, grpc = _free_port(), _free_port()
    exe = os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")
    cmd = view.viewer_command(path, web=True, port=web, grpc_port=grpc)
    server = subprocess.Popen([exe, *cmd[3:]], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, env=ENV)
    try:
        body = b""
        for _ in range(100):
            try:
                body = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=1).read()
                break
            except OSError:
                time.sleep(0.2)
        assert b"<html" in body.lower() or b"<!doctype" in body.lower()
    finally:
        server.terminate()
        server.wait(timeout=10)


# ----------------------------------------------------------------------------- the room


def _rotz(deg: float) -> tuple[float, float, float, float]:
    h = np.radians(deg) / 2
    return (float(np.cos(h)), 0.0, 0.0, float(np.sin(h)))


def test_room_primitives_compose_body_and_geom_poses():
    from experiments.recording_world import world_primitives
    from scenes.description import BodyDesc, GeomDesc, MaterialDesc, TextureAsset, WorldDesc

    tex = TextureAsset("t", np.full((4, 4, 3), 128, np.uint8))
    desc = WorldDesc(
        name="tiny",
        bodies=(
            BodyDesc("b", geoms=(
                GeomDesc("g_box", "box", size=(0.1, 0.2, 0.3), pos=(1.0, 0.0, 0.0),
                         quat=_rotz(90), material="m"),
                GeomDesc("g_cyl", "cylinder", size=(0.05, 0.4), pos=(0.0, 0.0, 1.0)),
                GeomDesc("g_ball", "sphere", size=(0.2,), pos=(0.0, 1.0, 0.0)),
                GeomDesc("g_wall", "box", size=(2.0, 0.02, 1.3)),
                GeomDesc("g_mesh", "mesh", mesh="x"),  # not drawn
            ), pos=(0.5, 0.5, 0.0), quat=_rotz(90)),
            BodyDesc("free", geoms=(GeomDesc("obj", "box", size=(0.1, 0.1, 0.1)),), free=True),
        ),
        lamps=(), textures=(tex,), materials=(MaterialDesc("m", rgba=(1.0, 0.5, 1.0, 1.0),
                                                           texture="t"),))
    prims = world_primitives(desc)
    boxes = prims["boxes"]
    assert boxes["names"] == ["g_box", "g_wall"]  # free bodies and meshes are left out
    # body turned 90 deg about z: its +x axis points along world +y
    np.testing.assert_allclose(boxes["centres"][0], [0.5, 1.5, 0.0], atol=1e-12)
    # geom turned another 90 deg: 180 deg about z in all, xyzw = (0, 0, 1, 0)
    np.testing.assert_allclose(np.abs(boxes["quats_xyzw"][0]), [0, 0, 1, 0], atol=1e-12)
    np.testing.assert_array_equal(boxes["rgba"][0], [128, 64, 128, 255])
    assert list(boxes["shell"]) == [False, True]
    np.testing.assert_allclose(prims["ellipsoids"]["centres"][0], [-0.5, 0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(prims["ellipsoids"]["sizes"][0], [0.2, 0.2, 0.2])
    np.testing.assert_allclose(prims["cylinders"]["sizes"][0], [0.05, 0.4])


def test_quaternion_helpers_match_rotation_matrices():
    from experiments.recording_world import quat_mul, quat_rotate

    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = (q / np.linalg.norm(q) for q in rng.normal(size=(2, 4)))
        v = rng.normal(size=3)
        np.testing.assert_allclose(quat_rotate(quat_mul(a, b), v),
                                   quat_rotate(a, quat_rotate(b, v)), atol=1e-12)
        # against the axis-angle rotation matrix (Rodrigues) of a
        angle = 2 * np.arccos(np.clip(a[0], -1, 1))
        axis = a[1:] / np.linalg.norm(a[1:])
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
        np.testing.assert_allclose(quat_rotate(a, v), R @ v, atol=1e-12)


@pytest.mark.slow
def test_living_room_is_logged_statically(tmp_path):
    from scenes.room import living_room

    room = living_room()
    path = tmp_path / "room.rrd"
    rec = open_recording(_args(rrd=path))
    n = RerunObserver(rec).log_world(room)
    close_recording(rec)
    rrd_verify(path)
    rows = read_back(path)
    drawn = {"box", "ellipsoid", "sphere", "cylinder"}
    expect = sum(1 for b in room.bodies if not b.free for g in b.geoms
                 if g.type in drawn and g.visual)
    assert n == expect > 0
    room_rows = {k: v for k, v in rows.items() if k.startswith("/world/room/")}
    assert room_rows and all(r["_static"] for v in room_rows.values() for r in v)
    counted = sum(len(r.get("Boxes3D:half_sizes", r.get("Ellipsoids3D:half_sizes",
                                                            r.get("Cylinders3D:lengths", []))))
                  for v in room_rows.values() for r in v)
    assert counted == expect


def test_plain_rgbd_frame_logs_images_and_intrinsics(tmp_path):
    f = synthetic_frame(np.random.default_rng(0))
    plain = types.SimpleNamespace(colour=f.colour, depth=f.depth, K=f.K)
    path = tmp_path / "plain.rrd"
    rec = open_recording(_args(rrd=path))
    obs = RerunObserver(rec)
    for k in range(2):
        obs.log_frame(plain, frame_index=k)
    close_recording(rec)
    rows = read_back(path)
    assert _frames_of(rows[f"{CCD}/colour"]) == [0, 1]
    assert _frames_of(rows[f"{CCD}/depth"]) == [0, 1]
    pin = [r for r in rows[CCD] if "Pinhole:image_from_camera" in r]
    assert len(pin) == 1 and pin[0]["_static"]
    np.testing.assert_allclose(np.reshape(pin[0]["Pinhole:image_from_camera"][0], (3, 3)).T, f.K)
    assert "/world/rig/tof/points" not in rows and f"{CCD}/ground_truth" not in rows


@pytest.mark.parametrize("argv, needle", [
    (["view", "/nonexistent/run.rrd"], "does not exist"),
    (["view", str(Path(__file__).resolve().parents[2] / "pyproject.toml")],
     "not a rerun recording"),
])
def test_pfmf_view_errors_through_the_cli(argv, needle, capsys):
    from experiments.cli import main

    assert main(argv) == 2
    assert needle in capsys.readouterr().err
