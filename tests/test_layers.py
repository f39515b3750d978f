"""The layers point one way (shared/STYLE.md, items 15 and 16).

Every module of the packages is parsed with ``ast`` and every import it makes is checked,
at the top of the file and inside functions alike: ``import x``, ``from x import y`` and
relative imports.

- The base, ``pfmf.errors`` and ``pfmf.fileio``, imports no pfmf subpackage.
- Besides the standard library, the base, ``pfmf.scenes`` and ``pfmf.detector`` import only
  numpy and OpenCV, ``pfmf.sim`` also MuJoCo (scenes describe, never render).
- ``pfmf.scenes`` < ``pfmf.sim`` < ``pfmf.experiments``: a package imports the base, itself
  and the packages before it, never one after it.
- ``pfmf.detector`` imports the base and itself only (not scenes, sim or experiments).
- No module imports the facade ``pfmf`` (``pfmf/__init__.py``) for a name: a name is
  imported from the module where it lives. The facade itself is exempt from every rule.
- No module imports the old top-level names ``sim``, ``detector``, ``scenes``,
  ``experiments``.
- No circle between packages (every package and subpackage is a node, its own modules
  the node's imports) and no circle among the modules of one package.

The checks are functions of ``{module: [(imported module, "file:line"), ...]}``, so that a
made-up module with a bad import can show that they fail.
"""

from __future__ import annotations

import ast
import sys
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

BASE = ("pfmf.errors", "pfmf.fileio")
FACADE = "pfmf"
OLD_NAMES = ("sim", "detector", "scenes", "experiments")

#: layer -> the layers it may import (besides itself)
ALLOWED: dict[str, tuple[str, ...]] = {
    "base": ("base",),
    "pfmf.scenes": ("base",),
    "pfmf.sim": ("base", "pfmf.scenes"),
    "pfmf.detector": ("base",),
    "pfmf.experiments": ("base", "pfmf.scenes", "pfmf.sim", "pfmf.detector"),
}

#: layer -> the third-party packages it may import (None: any); the standard library is free
THIRD_PARTY: dict[str, tuple[str, ...] | None] = {
    "base": ("numpy", "cv2"),
    "pfmf.scenes": ("numpy", "cv2"),
    "pfmf.sim": ("numpy", "cv2", "mujoco"),
    "pfmf.detector": ("numpy", "cv2"),
    "pfmf.experiments": None,
}

Imports = Mapping[str, Sequence[tuple[str, str]]]


# --- reading the tree ---

def package_dirs(root: Path = ROOT) -> dict[str, Path]:
    """Package name -> folder, from pyproject.toml's ``[tool.setuptools.package-dir]``."""
    conf = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    return {pkg: root / d for pkg, d in conf["tool"]["setuptools"]["package-dir"].items()}


def module_files(root: Path = ROOT) -> dict[str, Path]:
    """Module name -> file of every module of the packages (``pkg.sub`` for an
    ``__init__.py``); a folder mapped to its own package is not also read as a child."""
    dirs = package_dirs(root)
    claimed = {d.resolve() for d in dirs.values()}
    out: dict[str, Path] = {}
    for pkg, folder in dirs.items():
        for f in sorted(folder.rglob("*.py")):
            parts = f.relative_to(folder).with_suffix("").parts
            if any(folder.joinpath(*parts[:k]).resolve() in claimed
                   for k in range(1, len(parts))):
                continue  # inside another mapped package (read under that one)
            name = ".".join((pkg, *parts)).removesuffix(".__init__")
            out[name] = f
    return out


def _is_package(name: str, files: Mapping[str, Path]) -> bool:
    return files[name].name == "__init__.py"


def _resolve(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The absolute module name a ``from`` import starts from."""
    if not node.level:
        return node.module or ""
    here = module.split(".") if is_package else module.split(".")[:-1]
    base = here[: len(here) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def read_imports(files: Mapping[str, Path], root: Path = ROOT) -> dict[str, list[tuple[str, str]]]:
    """Module -> every module it imports, with ``file:line``. ``from a import b`` is the
    module ``a.b`` when that is a module of the tree, else ``a``."""
    out: dict[str, list[tuple[str, str]]] = {}
    for module, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        rel = path.relative_to(root).as_posix()
        found: list[tuple[str, str]] = []
        for node in ast.walk(tree):
            where = f"{rel}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.Import):
                found += [(a.name, where) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                start = _resolve(node, module, _is_package(module, files))
                for a in node.names:
                    sub = f"{start}.{a.name}"
                    found.append((sub if sub in files else start, where))
        out[module] = sorted(found, key=lambda t: (int(t[1].rsplit(":", 1)[1]), t[0]))
    return out


# --- the rules ---

def _is_pfmf(name: str) -> bool:
    return name == FACADE or name.startswith(FACADE + ".")


def layer_of(name: str) -> str | None:
    """``base``, ``pfmf.scenes``, ``pfmf.sim``, ``pfmf.detector``, ``pfmf.experiments``, or
    None for a pfmf module that is in no layer (the facade, or an unknown one)."""
    if any(_within(name, b) for b in BASE):
        return "base"
    top = ".".join(name.split(".")[:2])
    return top if top in ALLOWED else None


def old_name_problems(imports: Imports) -> list[str]:
    """``file:line`` messages for every import of an old top-level name."""
    return [f"{where}: {module} imports {target!r}, the old top-level name; import "
            f"pfmf.{target}" for module, targets in imports.items() for target, where in targets
            if target.split(".")[0] in OLD_NAMES]


def layer_problems(imports: Imports) -> list[str]:
    """``file:line`` messages for every import that points up the layers, imports the
    facade, imports a pfmf module in no layer, or imports an old top-level name."""
    problems = old_name_problems({m: t for m, t in imports.items() if m != FACADE})
    for module, targets in imports.items():
        if module == FACADE:
            continue
        src = layer_of(module)
        if src is None:
            problems.append(f"{module} is in no layer (layers: {', '.join(ALLOWED)})")
            continue
        allowed = THIRD_PARTY[src]
        for target, where in targets:
            top = target.split(".")[0]
            if not _is_pfmf(target):
                if (allowed is not None and top not in allowed
                        and top not in sys.stdlib_module_names and top != "__future__"
                        and top not in OLD_NAMES):
                    problems.append(f"{where}: {module} imports {top}, which {src} may not use "
                                    f"({src} may use {', '.join(allowed)} and the standard "
                                    "library)")
                continue
            dst = layer_of(target)
            if target == FACADE:
                problems.append(f"{where}: {module} imports the facade 'pfmf'; import the "
                                "name from the module where it lives")
            elif dst is None:
                problems.append(f"{where}: {module} imports {target}, which is in no layer "
                                f"(layers: {', '.join(ALLOWED)})")
            elif dst != src and dst not in ALLOWED[src]:
                problems.append(f"{where}: {module} imports {target}, which points up the "
                                f"layers ({src} may import {', '.join(ALLOWED[src])} only)")
    return problems


def package_of(module: str, packages: Iterable[str]) -> str:
    """The innermost package in ``packages`` holding ``module`` (a package holds itself)."""
    best = ""
    for p in packages:
        if _within(module, p) and len(p) > len(best):
            best = p
    return best


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _cycles(edges: Mapping[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component of more than one node, each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(out)


def _describe(cycle: Sequence[str], edges: Mapping[str, dict[str, str]]) -> str:
    links = [f"{a} -> {b} ({edges[a][b]})" for a in cycle for b in cycle
             if b in edges.get(a, {})]
    return f"circle {' <-> '.join(cycle)}: " + "; ".join(links)


def package_circles(imports: Imports, packages: Iterable[str]) -> list[str]:
    """One message per circle between packages, naming one ``file:line`` per link.

    Every package and subpackage is a node, whose imports are its own modules' (not its
    subpackages'). An import between a package and one inside it is no link: the inner
    package is part of the outer (``scenes.catalogue`` lists ``scenes.objects``, whose
    modules build on ``scenes.meshes``); a circle through their modules is one of
    ``module_circles``. The facade is no node.
    """
    packages = sorted(p for p in packages if p != FACADE)
    edges: dict[str, dict[str, str]] = {}
    for module, targets in imports.items():
        a = package_of(module, packages)
        if not a:
            continue
        for target, where in targets:
            b = package_of(target, packages) if _is_pfmf(target) else ""
            if b and not _within(a, b) and not _within(b, a):
                edges.setdefault(a, {}).setdefault(b, where)
    return [_describe(c, edges) for c in _cycles({a: set(bs) for a, bs in edges.items()})]


def module_circles(imports: Imports, layer: str) -> list[str]:
    """One message per circle among the modules of ``layer`` (``base`` or a package with
    its subpackages), naming one ``file:line`` per link."""
    own = {m for m in imports if m != FACADE and layer_of(m) == layer}
    edges: dict[str, dict[str, str]] = {}
    for module in own:
        for target, where in imports[module]:
            if target in own and target != module:
                edges.setdefault(module, {}).setdefault(target, where)
    return [_describe(c, edges) for c in _cycles({a: set(bs) for a, bs in edges.items()})]


def backend_order_problems(sources: Mapping[str, str]) -> list[str]:
    """Modules outside ``pfmf.sim`` that import ``mujoco`` at their top level before any
    ``pfmf.sim`` import: there MuJoCo would load before ``pfmf.sim.gl`` chooses the
    offscreen backend (PITFALLS: ``MUJOCO_GL`` must be set before mujoco is imported)."""
    problems = []
    for module, source in sorted(sources.items()):
        if module == "pfmf.sim" or module.startswith("pfmf.sim."):
            continue  # pfmf.sim's __init__ imports the backend first
        for node in ast.parse(source).body:
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n == "pfmf.sim" or n.startswith("pfmf.sim.") for n in names):
                break
            if any(n == "mujoco" or n.startswith("mujoco.") for n in names):
                problems.append(f"{module}:{node.lineno} imports mujoco before pfmf.sim "
                                "(import pfmf.sim.gl first)")
                break
    return problems


# --- the tree ---

FILES = module_files()
IMPORTS = read_imports(FILES)
PACKAGES = sorted(m for m in FILES if _is_package(m, FILES))

def _fail(problems: list[str]) -> None:
    if problems:
        pytest.fail(f"{len(problems)} problem(s):\n" + "\n".join(problems), pytrace=False)


def test_the_tree_is_read():
    for name in ("pfmf.errors", "pfmf.fileio", "pfmf.scenes.lighting", "pfmf.sim.lighting",
                 "pfmf.detector.detect", "pfmf.experiments.cli", "pfmf.scenes.objects"):
        assert name in FILES
    assert "pfmf.scenes.lighting" in {t for t, _ in IMPORTS["pfmf.sim.lighting"]}
    assert all(layer_of(m) for m in FILES if m != FACADE)


def test_no_import_points_up_the_layers():
    _fail(layer_problems(IMPORTS))


def test_tests_and_scripts_use_no_old_name():
    """Outside the packages too (tests, benchmarks, studies, examples): only ``pfmf.*``."""
    files = {f.relative_to(ROOT).with_suffix("").as_posix(): f
             for d in ("tests", "benchmarks", "studies", "examples") if (ROOT / d).is_dir()
             for f in sorted((ROOT / d).rglob("*.py"))}
    _fail(old_name_problems(read_imports(files)))


def test_mujoco_loads_after_the_backend_is_chosen():
    _fail(backend_order_problems({m: f.read_text() for m, f in FILES.items()}))


def test_backend_order_check_fails_on_mujoco_first():
    bad = "import mujoco\nfrom pfmf.sim.rig import RigConfig\n"
    good = "import pfmf.sim.gl\nimport mujoco\n"
    assert backend_order_problems({"pfmf.experiments.bad": bad}) == [
        "pfmf.experiments.bad:1 imports mujoco before pfmf.sim (import pfmf.sim.gl first)"]
    assert backend_order_problems({"pfmf.experiments.good": good,
                                   "pfmf.sim.world": bad}) == []


def test_no_circle_between_packages():
    _fail(package_circles(IMPORTS, PACKAGES))


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_no_circle_among_the_modules_of_a_layer(layer):
    _fail(module_circles(IMPORTS, layer))


# --- the checks fail on a bad tree ---

def _with(extra: Imports) -> dict[str, list[tuple[str, str]]]:
    return {**{m: list(t) for m, t in IMPORTS.items()}, **extra}


@pytest.mark.parametrize(("module", "target", "says"), [
    ("pfmf.detector.bad", "pfmf.sim.rig", "points up the layers (pfmf.detector may import base only)"),
    ("pfmf.detector.bad", "pfmf.scenes.room", "points up the layers"),
    ("pfmf.scenes.bad", "pfmf.sim.lighting", "points up the layers (pfmf.scenes may import base only)"),
    ("pfmf.sim.bad", "pfmf.experiments.table1", "points up the layers"),
    ("pfmf.sim.bad", "pfmf.detector.detect", "points up the layers"),
    ("pfmf.errors", "pfmf.scenes.description", "points up the layers (base may import base only)"),
    ("pfmf.sim.bad", "pfmf", "imports the facade 'pfmf'"),
    ("pfmf.sim.bad", "pfmf.nowhere", "pfmf.nowhere, which is in no layer"),
    ("pfmf.experiments.bad", "detector.detect", "the old top-level name; import pfmf.detector.detect"),
    ("pfmf.scenes.bad", "scenes", "the old top-level name"),
    ("pfmf.scenes.bad", "mujoco", "imports mujoco, which pfmf.scenes may not use"),
    ("pfmf.detector.bad", "rerun.blueprint", "imports rerun, which pfmf.detector may not use"),
])
def test_a_bad_import_is_named_with_its_file_and_line(module, target, says):
    problems = layer_problems(_with({module: [(target, "bad.py:7")]}))
    assert len(problems) == 1, problems
    assert problems[0].startswith(f"bad.py:7: {module} imports ")
    assert says in problems[0]


def test_a_module_in_no_layer_is_named():
    assert layer_problems(_with({"pfmf.extra": [("numpy", "pfmf/extra.py:3")]})) == [
        "pfmf.extra is in no layer (layers: base, pfmf.scenes, pfmf.sim, pfmf.detector, "
        "pfmf.experiments)"]


def test_an_import_down_the_layers_passes():
    ok = {"pfmf.experiments.ok": [("pfmf.detector.detect", "ok.py:1"), ("pfmf.sim.rig", "ok.py:2")],
          "pfmf.sim.ok": [("pfmf.scenes.room", "ok.py:3"), ("pfmf.errors", "ok.py:4")],
          "pfmf.detector.ok": [("pfmf.fileio", "ok.py:5"), ("numpy", "ok.py:6"),
                               ("collections.abc", "ok.py:8")],
          "pfmf.sim.ok2": [("mujoco", "ok.py:9")],
          "pfmf.fileio": [("pfmf.errors", "ok.py:7")]}
    assert layer_problems(_with(ok)) == []


def test_a_circle_between_packages_is_named():
    bad = _with({"pfmf.scenes.bad": [("pfmf.sim.world", "scenes/bad.py:3")]})
    (circle,) = package_circles(bad, PACKAGES)
    assert circle.startswith("circle pfmf.scenes <-> pfmf.sim: ")
    assert "pfmf.scenes -> pfmf.sim (scenes/bad.py:3)" in circle
    assert "pfmf.sim -> pfmf.scenes (sim/" in circle


def test_a_circle_between_subpackages_is_named():
    bad = {"pfmf.experiments.table1": [("pfmf.experiments.calibration.bank", "t.py:1")],
           "pfmf.experiments.table1.scoring": [],
           "pfmf.experiments.calibration": [],
           "pfmf.experiments.calibration.bank": [("pfmf.experiments.table1.scoring", "b.py:2")]}
    packages = ["pfmf.experiments", "pfmf.experiments.table1", "pfmf.experiments.calibration"]
    assert package_circles(bad, packages) == [
        "circle pfmf.experiments.calibration <-> pfmf.experiments.table1: "
        "pfmf.experiments.calibration -> pfmf.experiments.table1 (b.py:2); "
        "pfmf.experiments.table1 -> pfmf.experiments.calibration (t.py:1)"]


def test_a_circle_among_modules_is_named():
    bad = {"pfmf.sim": [], "pfmf.sim.a": [("pfmf.sim.b", "sim/a.py:4")],
           "pfmf.sim.b": [("pfmf.sim.c", "sim/b.py:5")],
           "pfmf.sim.c": [("pfmf.sim.a", "sim/c.py:6")]}
    (circle,) = module_circles(bad, "pfmf.sim")
    assert circle.startswith("circle pfmf.sim.a <-> pfmf.sim.b <-> pfmf.sim.c: ")
    assert "pfmf.sim.c -> pfmf.sim.a (sim/c.py:6)" in circle


def test_relative_imports_are_resolved(tmp_path):
    (tmp_path / "pyproject.toml").write_text(
        '[tool.setuptools.package-dir]\n"pfmf" = "pfmf"\n"pfmf.detector" = "detector"\n')
    (tmp_path / "pfmf").mkdir()
    (tmp_path / "pfmf" / "__init__.py").write_text("")
    (tmp_path / "pfmf" / "errors.py").write_text("")
    (tmp_path / "detector" / "sub").mkdir(parents=True)
    (tmp_path / "detector" / "__init__.py").write_text("from . import a\n")
    (tmp_path / "detector" / "a.py").write_text("from .sub import b\nfrom ..errors import X\n")
    (tmp_path / "detector" / "sub" / "__init__.py").write_text("")
    (tmp_path / "detector" / "sub" / "b.py").write_text(
        "def f():\n    from .. import a\n    from ..a import g\n    import pfmf.sim.rig\n")
    files = module_files(tmp_path)
    got = read_imports(files, tmp_path)
    assert got["pfmf.detector"] == [("pfmf.detector.a", "detector/__init__.py:1")]
    assert got["pfmf.detector.a"] == [("pfmf.detector.sub.b", "detector/a.py:1"),
                                      ("pfmf.errors", "detector/a.py:2")]
    assert got["pfmf.detector.sub.b"] == [("pfmf.detector.a", "detector/sub/b.py:2"),
                                          ("pfmf.detector.a", "detector/sub/b.py:3"),
                                          ("pfmf.sim.rig", "detector/sub/b.py:4")]
    assert layer_problems(got) == [
        "detector/sub/b.py:4: pfmf.detector.sub.b imports pfmf.sim.rig, which points up the "
        "layers (pfmf.detector may import base only)"]
    assert module_circles(got, "pfmf.detector") == [
        "circle pfmf.detector.a <-> pfmf.detector.sub.b: pfmf.detector.a -> "
        "pfmf.detector.sub.b (detector/a.py:1); pfmf.detector.sub.b -> pfmf.detector.a "
        "(detector/sub/b.py:2)"]
    assert package_circles(got, ["pfmf.detector", "pfmf.detector.sub"]) == []
