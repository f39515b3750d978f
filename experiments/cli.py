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
import sys

from detector.errors import PfmfError

#: command -> (module, runs the detector?)
COMMANDS: dict[str, tuple[str, bool]] = {
    "demo": ("experiments.commands.demo", True),
    "objects": ("experiments.commands.objects", False),
    "render": ("experiments.commands.render", False),
    "scenes": ("experiments.commands.scenes", False),
    "learn": ("experiments.commands.learn", False),
    "detect": ("experiments.commands.detect", True),
    "track": ("experiments.commands.track", True),
    "table1": ("experiments.commands.table1", True),
    "sweep": ("experiments.commands.sweep", True),
    "bench": ("experiments.commands.bench", False),
    "view": ("experiments.commands.view", False),
}


def _command_name(argv: list[str]) -> str | None:
    for a in argv:
        if not a.startswith("-"):
            return a
    return None


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser; with ``only`` set, just that command's module is imported."""
    parser = argparse.ArgumentParser(
        prog="pfmf",
        description="Multi-feature particle-filter detection and tracking testbed "
        "(MuJoCo living room, TOF + twin-CCD rig, rerun recordings).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module_name, runs_detector) in COMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name, help=f"(see pfmf {name} --help)", add_help=False)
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
    only = name if name in COMMANDS else None
    parser = build_parser(only=only) if only or name is None else build_parser(only="objects")
    if name is not None and name not in COMMANDS:
        parser.error(f"unknown command {name!r}; valid commands: {', '.join(COMMANDS)}")
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except PfmfError as exc:
        print(f"pfmf {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pfmf {args.command}: interrupted; run the same command again to resume",
              file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
