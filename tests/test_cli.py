"""The pfmf command line: the registry, errors that list valid values, lazy imports."""

import importlib
import subprocess
import sys

import pytest
from pfmf.experiments import cli


@pytest.mark.parametrize("name", sorted(cli.COMMANDS))
def test_every_command_module_has_the_protocol(name):
    module = importlib.import_module(cli.COMMANDS[name][0])
    assert isinstance(module.HELP, str) and module.HELP
    assert callable(module.add_arguments) and callable(module.run)


@pytest.mark.parametrize("name", sorted(cli.COMMANDS))
def test_every_command_has_help_and_seed(name, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main([name, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--seed" in out
    if cli.COMMANDS[name][1]:  # runs the detector
        assert "--rrd" in out and "--connect" in out


def test_unknown_command_lists_the_valid_ones(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["frobnicate"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "frobnicate" in err
    for name in cli.COMMANDS:
        assert name in err


def test_top_level_help_imports_no_command_module():
    code = (
        "import sys\n"
        "from pfmf.experiments import cli\n"
        "try:\n"
        "    cli.main(['--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(sorted(m for m in sys.modules if m.startswith('pfmf.experiments.commands.')"
        " or m in ('mujoco', 'rerun')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"
