"""Running experiment tasks on Ray: a local instance or an existing cluster.

Ray is an optional extra (``pip install -e '.[cluster]'``). One Ray task per work item (a
scene of Table 1, a level of a sweep); the function and tasks are the same top-level,
self-contained ones the local pool runs, and every task derives its random stream from its
own names, so the results are identical to a local run with the same seed.

Failures: a task whose worker dies or that raises an unexpected error is submitted again, up
to ``retries`` times, each retry reported on stderr; a project error (``PfmfError``: bad
input) is not retried but raised at once, since running it again cannot help.

On an existing cluster: install pfmf (``pip install -e '.[cluster]'``) on every node, start
the head with ``ray start --head`` and the workers with ``ray start --address HEAD:6379``, then
``pfmf table1 ... --executor ray --address HEAD:6379``. Paths given to the command (scene
set, database, output folder) must be visible to every node at the same path (a shared file
system); results come back to the driver, which alone writes the output files.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from pfmf.experiments.executor.local import TaskError

from pfmf.errors import InputError, PfmfError

#: environment every Ray worker gets (offscreen rendering, one thread per task)
WORKER_ENV = {
    "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "RAY_DEDUP_LOGS": "0",
}


def _import_ray() -> Any:
    try:
        import ray  # here: Ray is an optional extra, needed only when this executor is made
    except ImportError as exc:
        raise InputError(
            "--executor ray needs Ray: pip install -e '.[cluster]' "
            f"({type(exc).__name__}: {exc})"
        ) from None
    return ray


def _call(fn: Callable[[Any], Any], task: Any) -> Any:
    """What each Ray task runs (a top-level function, so Ray can ship it)."""
    try:
        import cv2  # here, in the Ray worker (as executor.local's pool initialiser does)

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover - cv2 is a dependency
        pass
    return fn(task)


@dataclass
class RayExecutor:
    """Maps a function over tasks as Ray tasks, yielding ``(index, result)`` on completion."""

    address: str | None = None
    """Ray cluster address (``HOST:6379`` or ``ray://HOST:10001``); None starts a local one."""
    num_cpus: int | None = None
    """CPUs of a local instance (None: all of this machine's); ignored with ``address``."""
    retries: int = 2
    """How many times a failed task is submitted again before the run fails."""
    name: str = "ray"
    """Executor name, as given to ``--executor``."""

    def __post_init__(self) -> None:
        if self.retries < 0:
            raise InputError(f"retries must be >= 0, got {self.retries}")
        if self.num_cpus is not None and self.num_cpus < 1:
            raise InputError(f"--workers must be at least 1, got {self.num_cpus}")
        self._ray = _import_ray()
        self._started_here = False

    def _ensure_started(self) -> None:
        ray = self._ray
        if ray.is_initialized():
            return
        kwargs: dict[str, Any] = {
            "runtime_env": {"env_vars": dict(WORKER_ENV)},
            "log_to_driver": False,
            "include_dashboard": False,
        }
        if self.address is not None:
            kwargs["address"] = self.address
            kwargs.pop("include_dashboard")
        else:
            kwargs["num_cpus"] = self.num_cpus
        try:
            ray.init(**kwargs)
        except ConnectionError as exc:
            raise InputError(f"cannot reach the Ray cluster at {self.address!r}: {exc}") from None
        self._started_here = True

    def shutdown(self) -> None:
        """Stop the Ray instance this executor started (a cluster it joined keeps running)."""
        if self._started_here and self._ray.is_initialized():
            self._ray.shutdown()
        self._started_here = False

    def map_unordered(
        self, fn: Callable[[Any], Any], tasks: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Yield (index into tasks, fn(task)) as tasks complete, retrying failed ones."""
        if not tasks:
            return
        self._ensure_started()
        ray = self._ray
        remote = ray.remote(max_retries=0, num_cpus=1)(_call)
        fn_ref = ray.put(fn)
        refs: dict[Any, int] = {}
        attempts = [0] * len(tasks)
        for i, task in enumerate(tasks):
            refs[remote.remote(fn_ref, task)] = i
        try:
            while refs:
                done, _ = ray.wait(list(refs), num_returns=1)
                ref = done[0]
                i = refs.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as exc:  # RayTaskError, worker crash, ...
                    cause = getattr(exc, "cause", None) or exc
                    if isinstance(cause, PfmfError):
                        raise cause from None
                    attempts[i] += 1
                    if attempts[i] > self.retries:
                        raise TaskError(
                            f"task {i} failed after {attempts[i]} attempts: "
                            f"{type(cause).__name__}: {cause}"
                        ) from exc
                    print(
                        f"ray: task {i} failed ({type(cause).__name__}: {cause}); "
                        f"retry {attempts[i]} of {self.retries}",
                        file=sys.stderr,
                    )
                    refs[remote.remote(fn_ref, tasks[i])] = i
                    continue
                yield i, result
        finally:
            for ref in refs:
                ray.cancel(ref, force=True)
