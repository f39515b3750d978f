"""The object database a worker process reads: read once, read again when the file changes.

Every stage's work items (a Table 1 scene, a room bank's scene, a sweep's light level) name
the database by path; a run's tasks all use one database, which takes a good part of a
scene's time to read, so each worker process keeps the last one it read.
"""

from __future__ import annotations

import os

from pfmf.detector.calibration import load_calibrations
from pfmf.detector.database import load_database

_DATABASE: dict[str, tuple[tuple, dict, dict]] = {}  # this process's last database read


def worker_database(path: str) -> tuple[dict, dict]:
    """(models, calibrations) of the database at ``path``, read once per worker process and
    read again when the file changes (its size, modification time or inode)."""
    st = os.stat(path)
    stamp = (st.st_size, st.st_mtime_ns, st.st_ino)
    hit = _DATABASE.get(path)
    if hit is None or hit[0] != stamp:
        _DATABASE.clear()  # one database at a time
        _DATABASE[path] = hit = (stamp, load_database(path), load_calibrations(path))
    return hit[1], hit[2]
