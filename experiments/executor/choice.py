"""Which executor a run uses (``--executor``) and how many workers (``--workers``).

``make_executor`` turns the command-line choice into an executor (``executor.local`` or
``executor.ray``); ``default_workers`` is the default of every ``--workers``: the cores this
process may run on. Results never depend on the count (every task derives its random
stream from its own names and results are keyed by task index).
"""

from __future__ import annotations

import os
from typing import Any

from pfmf.experiments.executor.local import LocalExecutor
from pfmf.experiments.executor.ray import RayExecutor

from pfmf.errors import InputError, UnknownNameError

EXECUTORS = ("local", "ray")


def default_workers() -> int:
    """The cores this process may run on (its CPU affinity where the system has one, else
    the machine's count), at least 1."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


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
        return RayExecutor(address=address, num_cpus=None if address else workers)
    raise UnknownNameError("executor", name, EXECUTORS)
