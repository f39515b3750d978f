"""Where a recording goes: ``--rrd PATH`` (file) and/or ``--connect [ADDR]`` (viewer).

Everything is checked before the run starts: an unwritable path or an unreachable viewer
raises ``InputError`` naming it.
"""

from __future__ import annotations

import os
import socket
import sys
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import rerun as rr

from pfmf.errors import InputError

DEFAULT_GRPC_URL = "rerun+http://127.0.0.1:9876/proxy"
_ADDRESS_FORMS = "'default', 'rerun+http://HOST:PORT/proxy', 'rerun+https://...', 'HOST:PORT'"


def check_rrd_path(path: str | os.PathLike) -> Path:
    """Make sure ``path`` can be written (creating its folder); raise InputError naming it."""
    p = Path(path).expanduser()
    if p.is_dir():
        raise InputError(f"--rrd {str(p)!r} is a directory; give a file path such as run.rrd")
    parent = p.parent if str(p.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--rrd {str(p)!r}: cannot create folder {str(parent)!r} ({exc.strerror})"
                         ) from exc
    existed = p.exists()
    try:  # really probe: os.access says yes to root even on read-only trees
        with open(p, "ab"):
            pass
    except OSError as exc:
        raise InputError(f"--rrd {str(p)!r} is not writable ({exc.strerror})") from exc
    if not existed:
        p.unlink(missing_ok=True)
    return p


def grpc_url(address: str) -> str | None:
    """``--connect`` value -> gRPC url (None = rerun's default viewer address)."""
    a = address.strip()
    if a == "default":
        return None
    if a.startswith(("rerun+http://", "rerun+https://")):
        return a
    host, sep, port = a.rpartition(":")
    if sep and host and port.isdigit() and "/" not in a:
        return f"rerun+http://{host}:{port}/proxy"
    raise InputError(f"--connect {address!r} is not a viewer address; valid forms: {_ADDRESS_FORMS}")


def check_viewer_reachable(url: str | None, *, timeout_s: float = 2.0) -> None:
    """Raise InputError unless something accepts TCP connections at the viewer's address."""
    parts = urlsplit((url or DEFAULT_GRPC_URL).removeprefix("rerun+"))
    host = parts.hostname or "127.0.0.1"
    port = parts.port or (443 if parts.scheme == "https" else 80)
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise InputError(
            f"--connect {url or 'default'}: no rerun viewer is listening at {host}:{port} "
            f"({exc.strerror or exc}); start one with `rerun` (or `rerun --port {port}`), "
            "or use --rrd PATH") from exc


def open_recording(
    args: Any, *, application_id: str = "pfmf", recording_id: str | None = None
) -> rr.RecordingStream | None:
    """A recording stream for ``args.rrd`` (file) and/or ``args.connect`` (viewer), or None.

    Everything is validated before the stream is made, so a bad path fails before the run.
    """
    path = getattr(args, "rrd", None)
    connect = getattr(args, "connect", None)
    if path is None and connect is None:
        return None
    sinks: list[Any] = []
    if path is not None:
        sinks.append(rr.FileSink(str(check_rrd_path(path))))
    if connect is not None:
        url = grpc_url(connect)
        check_viewer_reachable(url)
        sinks.append(rr.GrpcSink(url))
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    rec.set_sinks(*sinks)
    return rec


def close_recording(rec: rr.RecordingStream | None) -> None:
    """Flush everything to the sinks and close them (the .rrd file is complete after this)."""
    if rec is None:
        return
    try:
        rec.flush(timeout_sec=30.0)
    except RuntimeError as exc:  # a viewer that went away must not fail a finished run
        print(f"pfmf: warning: recording not fully delivered: {exc}", file=sys.stderr)
    rec.disconnect()
