"""The ``pfmf`` command line.

Each command lives in its own module ``experiments/commands/<name>.py`` exposing
``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``; the module is only
imported when its command runs (``pfmf objects`` does not pay for MuJoCo or rerun).
Every command takes ``--seed``; commands that run the detector take ``--rrd`` and
``--connect`` (added here, so they are spelled the same everywhere).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from pfmf.experiments.executor.local import interrupt_on_sigterm

from pfmf.errors import PfmfError

#: command -> (module, runs the detector?, one-line summary for the top-level help)
COMMANDS: dict[str, tuple[str, bool, str]] = {
    "demo": ("pfmf.experiments.commands.demo", True, "the main job: scenes, database, Table 1, a sweep, report"),
    "objects": ("pfmf.experiments.commands.objects", False, "list the 18 catalogue objects"),
    "render": ("pfmf.experiments.commands.render", False, "render one rig frame to files"),
    "scenes": ("pfmf.experiments.commands.scenes", False, "synthesise a scene set in three conditions"),
    "learn": ("pfmf.experiments.commands.learn", False, "the learning phase: build the object database"),
    "calibrate": ("pfmf.experiments.commands.calibrate", False, "per-object score thresholds for a database"),
    "detect": ("pfmf.experiments.commands.detect", True, "detect database objects in one scene"),
    "track": ("pfmf.experiments.commands.track", True, "track a box through a folder of RGB-D frames"),
    "table1": ("pfmf.experiments.commands.table1", True, "the paper's Table 1 on a scene set"),
    "sweep": ("pfmf.experiments.commands.sweep", True, "a lighting-sweep tracking study with peers"),
    "follow": ("pfmf.experiments.commands.follow", True, "closed loop: a robot head follows a moving object"),
    "search": ("pfmf.experiments.commands.search", True, "active object search: find a named object in a room"),
    "bench": ("pfmf.experiments.commands.bench", False, "benchmarks, side by side with baselines"),
    "view": ("pfmf.experiments.commands.view", False, "open a rerun recording in the viewer"),
}


def _command_name(argv: list[str]) -> str | None:
    for a in argv:
        if not a.startswith("-"):
            return a
    return None


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser. Only the module of command ``only`` is imported (with ``None``, none is:
    the top-level help then lists every command without loading any)."""
    parser = argparse.ArgumentParser(
        prog="pfmf",
        description="Multi-feature particle-filter detection and tracking testbed "
        "(MuJoCo living room, TOF + twin-CCD rig, rerun recordings).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module_name, runs_detector, summary) in COMMANDS.items():
        if name != only:
            sub.add_parser(name, help=summary, add_help=False)
            continue
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
        if runs_detector:
            p.add_argument("--rrd", metavar="PATH", default=None,
                           help="save a rerun recording of the run to PATH")
            p.add_argument("--connect", metavar="ADDR", nargs="?", const="default",
                           default=None,
                           help="stream the recording to a running rerun viewer "
                                "(default address when ADDR is omitted)")
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    name = _command_name(argv)
    parser = build_parser(only=name if name in COMMANDS else None)
    if name is not None and name not in COMMANDS:
        parser.error(f"unknown command {name!r}; valid commands: {', '.join(COMMANDS)}")
    args = parser.parse_args(argv)
    previous = interrupt_on_sigterm()
    try:
        return int(args._run(args) or 0)
    except PfmfError as exc:
        print(f"pfmf {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pfmf {args.command}: interrupted; run the same command again to resume",
              file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
