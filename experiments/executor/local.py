"""Where the work items of an experiment run: in this process, a local process pool, or Ray.

An executor maps a top-level (picklable) function over tasks and yields ``(index, result)``
as each task finishes, in completion order; callers key results by index, so the outcome
never depends on the order or the number of workers. Tasks must be self-contained (paths
and seeds, not open files or models).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pfmf.errors import InputError, PfmfError, UnknownNameError
from pfmf.fileio import atomic_write_json, read_json

EXECUTORS = ("local", "ray")


def _worker_init() -> None:
    """Keep each worker on one thread: the pool itself is the parallelism."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover - cv2 is a dependency
        pass


class TaskError(PfmfError, RuntimeError):
    """A task failed (after its retries); names the task and the cause."""


@dataclass(frozen=True)
class LocalExecutor:
    """Runs tasks in this process (``workers == 1``) or in a pool of spawned processes."""

    workers: int = 1
    """Worker processes (count); 1 runs every task in this process."""
    name: str = "local"
    """Executor name, as given to ``--executor``."""

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise InputError(f"--workers must be at least 1, got {self.workers}")

    def map_unordered(
        self, fn: Callable[[Any], Any], tasks: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Yield (index into tasks, fn(task)) as tasks complete."""
        if self.workers == 1 or len(tasks) <= 1:
            for i, task in enumerate(tasks):
                try:
                    result = fn(task)
                except PfmfError:
                    raise
                except Exception as exc:
                    raise TaskError(f"task {i} failed: {type(exc).__name__}: {exc}") from exc
                yield i, result
            return
        ctx = multiprocessing.get_context("spawn")  # no inherited GL contexts or locks
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(tasks)), mp_context=ctx, initializer=_worker_init
        )
        try:
            # keep a bounded number in flight so an interrupt loses little
            pending: dict[Future, int] = {}
            it = iter(enumerate(tasks))
            for _ in range(2 * self.workers):
                nxt = next(it, None)
                if nxt is None:
                    break
                pending[pool.submit(fn, nxt[1])] = nxt[0]
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: pending[f]):
                    i = pending.pop(fut)
                    exc = fut.exception()
                    if exc is not None:
                        if isinstance(exc, PfmfError):
                            raise exc
                        raise TaskError(f"task {i} failed: {type(exc).__name__}: {exc}") from exc
                    nxt = next(it, None)
                    if nxt is not None:
                        pending[pool.submit(fn, nxt[1])] = nxt[0]
                    yield i, fut.result()
        except BaseException:  # interrupted (Ctrl-C, SIGTERM) or abandoned: stop the workers
            stop_workers(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def interrupt_on_sigterm():
    """Make a SIGTERM (``kill``) stop this process as Ctrl-C does, so that worker pools are
    shut down (``stop_workers``) and what was written stays resumable. Only from the main
    thread (signal's rule); returns the previous handler (None when none was set)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _raise_interrupt)


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate a pool's worker processes now, so that none runs on, orphaned, after the
    command stops (their unfinished tasks are lost; a resumed run does them again)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(timeout=5)


def make_executor(name: str, *, workers: int = 1, address: str | None = None) -> Any:
    """The executor called ``name``: ``local`` (``workers`` processes) or ``ray`` (a local
    instance of ``workers`` CPUs, or the cluster at ``address``; the cluster extra)."""
    if name == "local":
        if address is not None:
            raise InputError("--address is only for --executor ray")
        return LocalExecutor(workers=workers)
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    if name == "ray":
        from pfmf.experiments.ray_executor import RayExecutor  # Ray itself is imported lazily

        return RayExecutor(address=address, num_cpus=None if address else workers)
    raise UnknownNameError("executor", name, EXECUTORS)


# --- results kept as JSON lines, resumable ---------------------------------------------------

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


def file_digest(path: str | os.PathLike) -> str:
    """sha256 of a file (hex), to tie results to the database they came from."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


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
    import tempfile

    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".write-probe-"):
            pass
    except OSError as exc:
        raise InputError(f"{flag} {str(p)!r} cannot be written ({exc.strerror or exc}); "
                         "give a writable directory") from None
    return p
