"""``pfmf view FILE.rrd``: open a recording in the rerun viewer (native, or web on loopback)."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from pfmf.errors import FileFormatError, InputError

HELP = "open a rerun recording (.rrd) in the viewer (--web: web viewer on 127.0.0.1)"
#: The first bytes of every .rrd / .rbl file rerun writes.
RRD_MAGIC = (b"RRF2", b"RRF1", b"RRF0")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", metavar="FILE.rrd", help="recording written with --rrd")
    parser.add_argument("--web", action="store_true",
                        help="serve the web viewer on 127.0.0.1 instead of opening a window")
    parser.add_argument("--port", type=int, default=9090,
                        help="web viewer HTTP port with --web (0: any free port; default 9090)")
    parser.add_argument("--grpc-port", type=int, default=9876,
                        help="port of the viewer's gRPC server with --web (default 9876)")


def check_rrd_file(path: str | os.PathLike) -> Path:
    """Return the path of an existing rerun recording; raise naming it otherwise."""
    p = Path(path).expanduser()
    if not p.exists():
        raise InputError(f"recording {str(p)!r} does not exist (write one with --rrd PATH)")
    if not p.is_file():
        raise InputError(f"recording {str(p)!r} is not a file")
    with open(p, "rb") as fh:
        head = fh.read(4)
    if head not in RRD_MAGIC:
        raise FileFormatError(p, f"not a rerun recording (starts with {head!r}, "
                                 f"expected one of {', '.join(repr(m) for m in RRD_MAGIC)})")
    return p


def viewer_command(path: Path, *, web: bool, port: int = 9090, grpc_port: int = 9876
                   ) -> list[str]:
    """The rerun CLI invocation (through ``python -m rerun``, the CLI shipped with the SDK).

    With ``web`` everything (web page and gRPC server) binds to 127.0.0.1 only.
    """
    cmd = [sys.executable, "-m", "rerun"]
    if web:
        cmd += ["--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(port),
                "--port", str(grpc_port)]
    return [*cmd, str(path)]


def run(args: argparse.Namespace) -> int:
    path = check_rrd_file(args.path)
    for flag, port in (("--port", args.port), ("--grpc-port", args.grpc_port)):
        if not 0 <= port <= 65535:
            raise InputError(f"{flag} {port} is not a port; valid: 0 (any free) to 65535")
    cmd = viewer_command(path, web=args.web, port=args.port, grpc_port=args.grpc_port)
    if args.web and args.port:
        print(f"serving {path} at http://127.0.0.1:{args.port} (Ctrl-C to stop)", flush=True)
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt:
        return 0
