"""Installed, the project claims one import name, ``pfmf``: the wheel carries every
subpackage under it, imports outside the checkout, and offers the public API."""

import re
import subprocess
import sys
import sysconfig
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"pfmf": "pfmf", "pfmf.sim": "sim", "pfmf.detector": "detector",
           "pfmf.scenes": "scenes", "pfmf.experiments": "experiments"}


def _declared_packages() -> list[str]:
    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["tool"]["setuptools"]["packages"]


def _packages_on_disk() -> set[str]:
    found = set()
    for name, folder in FOLDERS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            found.add(".".join((name, *rel.parts)))
    return found


def test_every_package_folder_is_declared():
    assert set(_declared_packages()) == _packages_on_disk()


def test_package_dir_maps_the_four_folders():
    with open(ROOT / "pyproject.toml", "rb") as f:
        assert tomllib.load(f)["tool"]["setuptools"]["package-dir"] == FOLDERS


def test_public_api_names_resolve():
    import pfmf

    assert pfmf.__all__ == sorted(pfmf.__all__)
    for name in pfmf.__all__:
        assert getattr(pfmf, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        pfmf.nonexistent  # noqa: B018


def test_importing_the_detector_loads_neither_mujoco_nor_rerun():
    code = ("import sys, pfmf, pfmf.detector.detect, pfmf.detector.track\n"
            "print(sorted(m for m in ('mujoco', 'rerun') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


@pytest.mark.slow
def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    """``pip wheel .`` builds a wheel of ``pfmf`` alone; installed into a fresh environment
    it imports from that environment (not the checkout) and the ``pfmf`` command runs."""
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "-w", str(wheels), str(ROOT)], check=True)
    (wheel,) = wheels.glob("pfmf-*.whl")
    import zipfile

    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"pfmf"}
    for package in _declared_packages():
        assert f"{package.replace('.', '/')}/__init__.py" in names
    env = tmp_path / "env"
    venv.EnvBuilder(with_pip=False).create(env)
    py = env / "bin" / "python"
    # the dependencies come from the running interpreter's site-packages (a venv's too, which
    # system_site_packages would skip for its base's), listed after the env's own; their .pth
    # files are not run, so an editable pfmf there stays out; pfmf comes from the wheel
    env_site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                              capture_output=True, text=True, check=True).stdout.strip()
    deps = dict.fromkeys(sysconfig.get_path(k) for k in ("purelib", "platlib"))
    (Path(env_site) / "running_interpreter.pth").write_text("".join(f"{d}\n" for d in deps))
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet",
                    "--no-deps", str(wheel)], check=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = subprocess.run([str(py), "-c", "import pfmf; print(pfmf.__file__); "
                          "print(len(pfmf.__all__))"], capture_output=True, text=True,
                         check=True, cwd=elsewhere)
    where, count = out.stdout.split()
    assert Path(where).is_relative_to(env) and int(count) > 10
    for old in ("experiments", "detector", "sim", "scenes"):
        gone = subprocess.run([str(py), "-c", f"import {old}"], capture_output=True,
                              text=True, cwd=elsewhere)
        assert gone.returncode != 0 and re.search(rf"No module named '{old}'", gone.stderr)
    objects = subprocess.run([str(env / "bin" / "pfmf"), "objects"], capture_output=True,
                             text=True, check=True, cwd=elsewhere)
    assert "tea_box" in objects.stdout
