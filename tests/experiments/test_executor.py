"""The local executor and the resumable JSON-lines store."""

from __future__ import annotations

import operator

import pytest
from pfmf.experiments.executor.choice import make_executor
from pfmf.experiments.executor.local import LocalExecutor, TaskError
from pfmf.experiments.executor.records import RecordWriter, read_records

from pfmf.errors import InputError, UnknownNameError


@pytest.mark.parametrize("workers", [1, 2])
def test_map_unordered_returns_every_result_by_index(workers):
    tasks = list(range(-7, 0))
    got = dict(LocalExecutor(workers=workers).map_unordered(operator.neg, tasks))
    assert got == {i: -t for i, t in enumerate(tasks)}


@pytest.mark.parametrize("workers", [1, 2])
def test_task_failure_is_reported_with_its_index(workers):
    with pytest.raises(TaskError, match="task 1 failed: TypeError"):
        list(LocalExecutor(workers=workers).map_unordered(operator.inv, [1, 1.5, 2]))


def test_bad_executor_arguments():
    with pytest.raises(InputError, match="at least 1"):
        make_executor("local", workers=0)
    with pytest.raises(UnknownNameError, match="local, ray"):
        make_executor("dask")
    with pytest.raises(InputError, match="--address"):
        make_executor("local", address="127.0.0.1:6379")


def test_records_roundtrip_and_truncated_tail(tmp_path):
    p = tmp_path / "r.jsonl"
    with RecordWriter(p, 0) as w:
        w.write([{"a": 1}, {"a": 2}])
    recs, n = read_records(p, ("a",))
    assert recs == [{"a": 1}, {"a": 2}] and n == p.stat().st_size
    p.write_bytes(p.read_bytes() + b'{"a": 3')  # killed mid-line
    recs, n2 = read_records(p, ("a",))
    assert recs == [{"a": 1}, {"a": 2}] and n2 == n
    with RecordWriter(p, n2) as w:
        w.write([{"a": 4}])
    assert read_records(p, ("a",))[0] == [{"a": 1}, {"a": 2}, {"a": 4}]


def test_invalid_line_ends_what_is_trusted(tmp_path):
    p = tmp_path / "r.jsonl"
    p.write_text('{"a": 1}\n{"b": 2}\n{"a": 3}\n')
    recs, n = read_records(p, ("a",))
    assert recs == [{"a": 1}] and n == len('{"a": 1}\n')
    assert read_records(tmp_path / "none.jsonl") == ([], 0)


def test_sigterm_stops_the_workers_too(tmp_path):
    """``kill`` of a command running a pool (the CLI turns SIGTERM into an interrupt): the
    command stops within seconds and no worker runs on, orphaned."""
    import os
    import signal
    import subprocess
    import sys
    import textwrap
    import time

    (tmp_path / "slowtask.py").write_text(textwrap.dedent("""
        import os, pathlib, sys, time
        def work(i):
            pathlib.Path(sys.argv[1], f"{os.getpid()}.pid").write_text("")
            time.sleep(60)
            return i
    """))
    script = textwrap.dedent("""
        import sys
        from pfmf.experiments.executor import local as E
        import slowtask
        E.interrupt_on_sigterm()
        try:
            list(E.LocalExecutor(workers=2).map_unordered(slowtask.work, [1, 2, 3, 4]))
        except KeyboardInterrupt:
            sys.exit(130)
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]))
    proc = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], env=env)
    try:
        deadline = time.monotonic() + 60
        while len(list(tmp_path.glob("*.pid"))) < 2:
            assert time.monotonic() < deadline, "the workers did not start"
            assert proc.poll() is None, proc.returncode
            time.sleep(0.1)
        pids = [int(p.stem) for p in tmp_path.glob("*.pid")]
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 130
        assert time.monotonic() - t0 < 20
        for pid in pids:
            with pytest.raises(ProcessLookupError):
                os.kill(pid, 0)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_every_workers_option_defaults_to_the_cores_this_process_may_use():
    import os

    from pfmf.experiments import cli
    from pfmf.experiments.executor.choice import default_workers

    cores = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
             else os.cpu_count())
    assert default_workers() == cores
    required = {"scenes": ["--count", "1", "--out", "o"], "learn": ["--out", "db.npz"],
                "calibrate": ["--db", "db.npz"], "table1": ["--scenes", "s", "--out", "o"],
                "sweep": ["--object", "mug", "--out", "o"], "demo": ["--out", "o"]}
    for name, argv in required.items():
        args = cli.build_parser(only=name).parse_args([name, *argv])
        assert args.workers == cores, name
