"""The object database a worker process reads: read once, read again when the file changes.

Every stage's work items (a Table 1 scene, a room bank's scene, a sweep's light level) name
the database by path; a run's tasks all use one database, which takes a good part of a
scene's time to read, so each worker process keeps the last one it read.
"""

from __future__ import annotations

import os

from pfmf.detector.calibration import load_calibrations
from pfmf.detector.database import load_database
from pfmf.detector.verifier import load_verifiers, verifiers_path

from pfmf.errors import InputError

_LAST: dict[str, tuple[tuple, object]] = {}  # kind -> (stamp, what) this process read last


def _stamp(path) -> tuple:
    st = os.stat(path)
    return st.st_size, st.st_mtime_ns, st.st_ino


def _last(kind: str, stamp: tuple, load):
    """``load()``, kept per ``kind`` and made again when ``stamp`` changes (one database at a
    time)."""
    hit = _LAST.get(kind)
    if hit is None or hit[0] != stamp:
        _LAST[kind] = hit = (stamp, load())
    return hit[1]


def worker_database(path: str) -> tuple[dict, dict]:
    """(models, calibrations) of the database at ``path``, read once per worker process and
    read again when the file changes (its path, size, modification time or inode)."""
    return _last("database", (path, _stamp(path)),
                 lambda: (load_database(path), load_calibrations(path)))


def worker_verifiers(path: str) -> dict:
    """Name -> verifier stored for the database at ``path`` (``detector.verifier``), read
    once per worker process and again when it or the database changes."""
    side = verifiers_path(path)
    return _last("verifiers", (path, _stamp(path), _stamp(side) if side.is_file() else None),
                 lambda: load_verifiers(path))


def query_verifier(db_path: str, name: str, method: str):
    """The verifier ``name`` of the database at ``db_path`` for ``method``; a database
    without it raises InputError saying how to train it."""
    verifiers = worker_verifiers(db_path)
    if name not in verifiers:
        have = ", ".join(sorted(verifiers)) or "none"
        raise InputError(f"method {method} needs the verifier {name!r}, which the database "
                         f"{db_path} does not hold (it holds: {have}); train it with pfmf "
                         f"learn --methods {method}")
    return verifiers[name]
