"""A run's files: results kept as JSON lines (resumable), what the lines were made with
(``run.json``), the digest tying them to a database, the output folder checked first.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

from pfmf.errors import InputError
from pfmf.fileio import atomic_write_json, read_json


def read_records(
    path: str | os.PathLike, required: Sequence[str] = ()
) -> tuple[list[dict], int]:
    """The complete, valid lines of a JSONL file and the byte length they span.

    A last line without its newline (the run was killed while writing it) or a line that is
    not a valid record ends what is trusted: it and everything after are to be redone.
    """
    path = Path(path)
    if not path.is_file():
        return [], 0
    data = path.read_bytes()
    records, good = [], 0
    while good < len(data):
        nl = data.find(b"\n", good)
        if nl < 0:
            break
        try:
            rec = json.loads(data[good:nl])
        except (json.JSONDecodeError, UnicodeDecodeError):
            break
        if not isinstance(rec, dict) or any(f not in rec for f in required):
            break
        records.append(rec)
        good = nl + 1
    return records, good


class RecordWriter:
    """Appends records to a JSONL file one flushed line at a time, after cutting off any
    untrusted tail."""

    def __init__(self, path: str | os.PathLike, valid_bytes: int):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "ab")  # noqa: SIM115 - closed in close()
        self._f.truncate(valid_bytes)
        self._f.seek(valid_bytes)

    def write(self, records: Iterable[dict]) -> None:
        for rec in records:
            self._f.write(json.dumps(rec, sort_keys=True, separators=(",", ":")).encode() + b"\n")
            self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> RecordWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()




def check_run_file(out_dir: Path, run: dict) -> None:
    """Write ``run.json`` (what the lines were made with) or check it matches this run."""
    path = out_dir / "run.json"
    if path.is_file():
        old = read_json(path)
        if old != run:
            diff = sorted(k for k in set(old) | set(run) if old.get(k) != run.get(k))
            raise InputError(
                f"{out_dir} holds results of another run (differs in: {', '.join(diff)}); "
                "use another --out, or delete its detections.jsonl and run.json to start over")
        return
    atomic_write_json(path, run)


def ensure_out_dir(path: str | os.PathLike, *, flag: str = "--out") -> Path:
    """Create the output directory and check a file can be written in it; InputError names
    the flag and the path otherwise (before any work is done)."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".write-probe-"):
            pass
    except OSError as exc:
        raise InputError(f"{flag} {str(p)!r} cannot be written ({exc.strerror or exc}); "
                         "give a writable directory") from None
    return p
