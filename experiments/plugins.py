"""Your own tracker or detector in the testbed: the protocols, the loader, the adapters.

A plugin is named by ``package.module:factory`` (optionally ``name=package.module:factory``
on the command line). The loader imports the module, finds the factory, calls it and checks
that what it returns has the protocol's methods; every mistake is one ``InputError`` (or
``UnknownNameError``) saying what is valid. The contract, the frame's fields and the factory
signatures are in ``docs/plugins.md``:

- tracker: ``factory(object_name, seed)`` -> an object with ``init(frame, box_xywh)`` and
  ``update(frame) -> box_xywh | None`` (``pfmf sweep --tracker``, ``pfmf follow --tracker``);
- detector: ``factory(object_names, seed, database)`` -> an object with
  ``detect(frame, object_name) -> [(box_xywh, score), ...]`` (``pfmf table1 --detector``,
  ``pfmf search --detector``);
- policy: ``factory(object_name, seed)`` -> an object with ``reset(info)`` and
  ``act(obs, info) -> action`` (``pfmf search --policy``; ``experiments.search.policy``).

``frame`` is a ``PluginFrame``: the rig frame's ``colour``, ``depth`` and ``K`` only (no
ground truth), read-only. Boxes are (x, y, w, h) in pixels of the colour image.
The current directory is on the import path while a plugin is loaded (as ``python -m``
has it), so ``examples.template_tracker:make`` works from the repository's root.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from pfmf.errors import InputError, UnknownNameError

Box = tuple[float, float, float, float]

#: the methods each kind of plugin must have
PROTOCOL_METHODS = {"tracker": ("init", "update"), "detector": ("detect",),
                    "policy": ("reset", "act")}
#: how pfmf calls each kind's factory
FACTORY_CALLS = {"tracker": "factory(object_name, seed)",
                 "detector": "factory(object_names, seed, database)",
                 "policy": "factory(object_name, seed)"}


@dataclass(frozen=True, eq=False)
class PluginFrame:
    """What a plugin sees of one rig capture (read-only arrays, no ground truth)."""

    colour: np.ndarray
    """(H, W, 3) uint8 BGR image of the reference (left) CCD."""
    depth: np.ndarray
    """(H, W) float32 metres (planar z) registered to the colour image; NaN where invalid."""
    K: np.ndarray
    """(3, 3) float64 intrinsics of the colour camera (pixels)."""

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the colour image, pixels."""
        return int(self.colour.shape[1]), int(self.colour.shape[0])


def _read_only(a, dtype) -> np.ndarray:
    v = np.asarray(a, dtype=dtype).view()
    v.flags.writeable = False
    return v


def plugin_frame(frame) -> PluginFrame:
    """The ``PluginFrame`` of a ``sim.frame.Frame`` (or anything with colour, depth, K)."""
    return PluginFrame(colour=_read_only(frame.colour, np.uint8),
                       depth=_read_only(frame.depth, np.float32),
                       K=_read_only(frame.K, np.float64))


@runtime_checkable
class TrackerPlugin(Protocol):
    """A tracker: started on one box, then asked for the box in each following frame."""

    def init(self, frame: PluginFrame, box_xywh: Box) -> None:
        """Start on ``box_xywh`` (the true box) in ``frame``."""

    def update(self, frame: PluginFrame) -> Box | None:
        """The target's box in ``frame``, or None when the tracker reports it lost."""


@runtime_checkable
class DetectorPlugin(Protocol):
    """A detector: every place an object is in a frame, with a confidence."""

    def detect(self, frame: PluginFrame, object_name: str) -> list[tuple[Box, float]]:
        """(box_xywh, score) per detection of ``object_name``; score in [0, 1], higher is
        surer; an empty list when the object is not seen."""


# --- the loader --------------------------------------------------------------------------------

def parse_spec(text: str, *, kind: str) -> tuple[str, str]:
    """``[name=]package.module:factory`` -> (name, path); the name is the path when not given."""
    name, sep, path = text.partition("=")
    if not sep:
        name, path = text, text
    name, path = name.strip(), path.strip()
    _split_path(path, kind=kind)
    if not name:
        raise InputError(f"{kind} {text!r}: the name before '=' is empty; use "
                         f"name=package.module:factory or package.module:factory")
    return name, path


_EXAMPLES = {"tracker": "template_tracker", "detector": "colour_detector",
             "policy": "search_policy"}


def _split_path(path: str, *, kind: str) -> tuple[str, str]:
    module, sep, attr = path.partition(":")
    if not sep or not module.strip() or not attr.strip() or ":" in attr:
        raise InputError(f"{kind} factory {path!r}: expected package.module:factory (a module "
                         "to import, one colon, the name of a callable in it), for example "
                         f"examples.{_EXAMPLES.get(kind, 'colour_detector')}:make")
    return module.strip(), attr.strip()


def _check_kind(kind: str) -> tuple[str, ...]:
    if kind not in PROTOCOL_METHODS:
        raise UnknownNameError("plugin kind", kind, PROTOCOL_METHODS)
    return PROTOCOL_METHODS[kind]


def _import(module: str, path: str, kind: str):
    here = os.getcwd()
    if here not in sys.path and "" not in sys.path:
        sys.path.insert(0, here)  # as ``python -m`` has it
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise InputError(f"{kind} factory {path!r}: cannot import module {module!r} "
                         f"({type(exc).__name__}: {exc}); run from the folder that holds "
                         "it or put that folder on PYTHONPATH") from exc
    except Exception as exc:
        raise InputError(f"{kind} factory {path!r}: importing module {module!r} raised "
                         f"{type(exc).__name__}: {exc}") from exc


def load_factory(path: str, *, kind: str) -> Callable[..., object]:
    """The factory at ``package.module:factory`` (``factory`` may be dotted, e.g.
    ``Class.create``), wrapped: calling it calls the factory and checks that the object
    returned has the ``kind``'s methods (``PROTOCOL_METHODS``)."""
    methods = _check_kind(kind)
    module_name, attr = _split_path(path, kind=kind)
    obj = _import(module_name, path, kind)
    for i, part in enumerate(attr.split(".")):
        if not hasattr(obj, part):
            owner = ".".join([module_name, *attr.split(".")[:i]])
            valid = sorted(n for n in dir(obj) if not n.startswith("_")
                           and callable(getattr(obj, n, None)))
            err = UnknownNameError("factory", attr, valid)
            err.args = (f"{kind} factory {path!r}: {owner!r} has no attribute {part!r}; its "
                        f"callables: {', '.join(valid) or 'none'}",)
            raise err
        obj = getattr(obj, part)
    if not callable(obj):
        raise InputError(f"{kind} factory {path!r}: {attr!r} is a {type(obj).__name__}, not "
                         "a callable (a function or class that returns the "
                         f"{kind}; docs/plugins.md)")
    factory = obj

    def make(*args):
        try:
            made = factory(*args)
        except Exception as exc:
            raise InputError(f"{kind} factory {path!r} raised {type(exc).__name__}: {exc} "
                             f"(pfmf calls {FACTORY_CALLS[kind]})") from exc
        missing = [m for m in methods if not callable(getattr(made, m, None))]
        if missing:
            raise InputError(f"{kind} factory {path!r} returned a {type(made).__name__} "
                             f"without the method(s) {', '.join(missing)}; a {kind} needs "
                             f"{', '.join(methods)} (docs/plugins.md)")
        return made

    make.__name__ = f"make_{kind}"
    make.__doc__ = f"Call {path} and check the {kind} it returns."
    return make


def parse_specs(values: Iterable[str] | None, *, kind: str,
                reserved: Sequence[str] = ()) -> tuple[tuple[str, str], ...]:
    """(name, path) per ``[name=]package.module:factory`` in ``values`` (each may be a comma
    list); names must differ from each other and from ``reserved`` (the built-in ones)."""
    out: dict[str, str] = {}
    for value in values or ():
        for text in (t.strip() for t in value.split(",")):
            if not text:
                continue
            name, path = parse_spec(text, kind=kind)
            if name in reserved:
                raise InputError(f"{kind} name {name!r} is a built-in one (built-in names: "
                                 f"{', '.join(sorted(reserved))}); give another with "
                                 "name=package.module:factory")
            if name in out:
                raise InputError(f"{kind} name {name!r} is taken (by {out[name]}); give "
                                 "another with name=package.module:factory")
            out[name] = path
    return tuple(out.items())


# --- checking what a plugin returns -------------------------------------------------------------

def check_box(value, *, where: str, lost_ok: bool = True) -> Box | None:
    """A plugin's box as 4 floats: finite, w and h > 0 (None stays None if ``lost_ok``)."""
    if value is None and lost_ok:
        return None
    try:
        box = tuple(float(v) for v in np.asarray(value, float).reshape(-1))
    except (TypeError, ValueError):
        box = ()
    if len(box) != 4 or not all(math.isfinite(v) for v in box) or box[2] <= 0 or box[3] <= 0:
        raise InputError(f"{where} returned {value!r}; a box is (x, y, w, h): 4 finite numbers "
                         "in pixels with w, h > 0"
                         + (" (or None when the target is lost)" if lost_ok else ""))
    return box


class PluginTracker:
    """A user tracker behind the peer interface (``experiments.peers``): the frame handed
    on as a ``PluginFrame``, each box checked, an exception raised again naming the
    tracker and the frame (frames counted from 0 at ``init``)."""

    steps_on_first_frame = False

    def __init__(self, name: str, path: str, tracker: object):
        self.name = name
        self.path = path
        self._tracker = tracker
        self._frame = -1

    def _where(self, call: str) -> str:
        return f"tracker {self.name!r} ({self.path}) {call} on frame {self._frame}"

    def init(self, frame, box_xywh: Box) -> None:
        self._frame = 0
        try:
            self._tracker.init(plugin_frame(frame), tuple(float(v) for v in box_xywh))
        except Exception as exc:
            raise InputError(f"{self._where('init')} raised {type(exc).__name__}: {exc}"
                             ) from exc

    def update(self, frame) -> Box | None:
        self._frame += 1
        try:
            out = self._tracker.update(plugin_frame(frame))
        except Exception as exc:
            raise InputError(f"{self._where('update')} raised {type(exc).__name__}: {exc}"
                             ) from exc
        return check_box(out, where=self._where("update"))

    @property
    def note_camera_motion(self):
        """The user tracker's optional ``note_camera_motion(H)`` hook (the follow loop's
        ego-motion; docs/plugins.md), errors named like ``update``'s; AttributeError
        when it has none, so the loop leaves it out."""
        hook = getattr(self._tracker, "note_camera_motion", None)
        if hook is None:
            raise AttributeError("note_camera_motion")

        def call(H) -> None:
            try:
                hook(np.array(H, dtype=np.float64))
            except Exception as exc:
                raise InputError(f"{self._where('note_camera_motion')} raised "
                                 f"{type(exc).__name__}: {exc}") from exc
        return call


def make_plugin_tracker(name: str, path: str, *, object_name: str, seed: int) -> PluginTracker:
    """Load ``path``, call its factory with ``(object_name, seed)``, wrap the tracker."""
    return PluginTracker(name, path, load_factory(path, kind="tracker")(object_name, int(seed)))


_DETECTORS: dict[tuple, object] = {}


def plugin_detector(path: str, *, object_names: Sequence[str], seed: int, database: str):
    """The detector of ``path`` made by ``factory(object_names, seed, database)``, made once
    per process for the same arguments (workers reuse it across scenes)."""
    key = (path, tuple(object_names), int(seed), str(database))
    if key not in _DETECTORS:
        _DETECTORS.clear()  # one user detector set at a time
        _DETECTORS[key] = load_factory(path, kind="detector")(tuple(object_names), int(seed),
                                                               str(database))
    return _DETECTORS[key]


def run_plugin_detector(detector, name: str, path: str, frame: PluginFrame, object_name: str,
                        *, where: str) -> list[dict]:
    """One query of a user detector as detections.jsonl's ``detections`` (box, score)."""
    label = f"detector {name!r} ({path}) on {where}, object {object_name!r}"
    try:
        found = detector.detect(frame, object_name)
        items = list(found)
    except Exception as exc:
        raise InputError(f"{label} raised {type(exc).__name__}: {exc}") from exc
    out = []
    for i, item in enumerate(items):
        try:
            box, score = item
            score = float(score)
        except (TypeError, ValueError):
            raise InputError(f"{label}: detection {i} is {item!r}; each must be a pair "
                             "(box_xywh, score)") from None
        box = check_box(box, where=f"{label}, detection {i},", lost_ok=False)
        if not 0.0 <= score <= 1.0:
            raise InputError(f"{label}: detection {i} has score {score!r}; scores are in "
                             "[0, 1]")
        out.append({"box": list(box), "score": score})
    return out
