"""The local executor: the work items of a run in this process or in a pool of processes.

An executor (this one or ``executor.ray``'s, chosen by ``executor.choice.make_executor``)
maps a top-level (picklable) function over tasks and yields ``(index, result)`` as each
task finishes, in completion order; callers key results by index, so the outcome never
depends on the order or the number of workers. Tasks must be self-contained (paths and
seeds, not open files or models).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

from pfmf.errors import InputError, PfmfError


def _worker_init() -> None:
    """Keep each worker on one thread: the pool itself is the parallelism."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import cv2  # here, in the worker: the pfmf command's start does not load OpenCV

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
