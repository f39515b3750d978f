"""Rerun recordings: sinks (file, viewer, both) and path and address checks, the
``pfmf view`` command; and the helpers other recording tests read recordings back with
(rerun's own ``rerun rrd verify`` and ``rerun.chunk.RrdReader``)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import types
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from pfmf.detector.observer import Observer
from pfmf.experiments.commands import view
from pfmf.experiments.recording.observer import RerunObserver
from pfmf.experiments.recording.sinks import (
    check_rrd_path,
    close_recording,
    grpc_url,
    open_recording,
)
from pfmf.experiments.recording.synthetic import synthetic_frame

from pfmf.errors import FileFormatError, InputError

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


@pytest.mark.parametrize("argv, needle", [
    (["view", "/nonexistent/run.rrd"], "does not exist"),
    (["view", str(Path(__file__).resolve().parents[2] / "pyproject.toml")],
     "not a rerun recording"),
])
def test_pfmf_view_errors_through_the_cli(argv, needle, capsys):
    from pfmf.experiments.cli import main

    assert main(argv) == 2
    assert needle in capsys.readouterr().err
