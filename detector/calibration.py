"""Per-object score thresholds learnt from scenes that do not hold the object.

One ``candidates.min_score`` for every object lets through the objects whose models match
some part of the room well (a red toy car on a red-patterned rug, a white cup among white
crockery): on the tuning scenes most false detections were of objects absent from the
scene, and a handful of objects made most of them. A *calibration* runs the detector, as
Table 1 does, on normal-light scenes rendered for it (the learning light; never the test
scenes) and takes, per object, the ``quantile`` of its *null scores* -- the best detection
score it reached in each scene that does not contain it (0 where it found nothing). The
object's threshold is that, never below ``min_score``; the configuration's
``calibration.object_min_scores`` carries it into the detector.

A calibration belongs to one method (its scores are that configuration's) and is stored in
the database (``save_calibrations`` / ``load_calibrations``: extra ``.npz`` keys under
``calibration/``; a database without them loads as uncalibrated). With it goes the method's
room bank (``detector.room``): per object, the windows its candidates fell on in the
calibration frames, under ``calibration/<method>/room/<object>/<feature>`` (B x M float32
histograms) and ``.../sources`` (B calibration frames), the objects listed in
``calibration/<method>/room_objects``; a calibration without them has no room check.
"""

from __future__ import annotations

import io
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pfmf.detector.config import FEATURES, DetectorConfig, with_overrides
from pfmf.detector.room import RoomBank

from pfmf.errors import FileFormatError, InputError
from pfmf.fileio import load_npz

#: npz key prefix of the calibrations in a database
KEY = "calibration"


@dataclass(frozen=True)
class Calibration:
    """One method's per-object thresholds and how they were made."""

    method: str
    """Method (preset name) whose scores were calibrated."""
    thresholds: Mapping[str, float]
    """Object -> smallest detection score kept (in [0, 1])."""
    quantile: float
    """Quantile of the null scores taken (fraction)."""
    scenes: int
    """Calibration scenes the null scores came from (count)."""
    null_counts: Mapping[str, int] = field(default_factory=dict)
    """Object -> null scores behind its threshold (scenes without it; count)."""
    seed: int = 0
    """Seed of the calibration scene set."""
    room: Mapping[str, RoomBank] = field(default_factory=dict)
    """Object -> its room bank (objects without room windows are left out)."""
    room_min_score: float | None = None
    """Smallest candidate score the room windows were collected down to (None: no bank)."""

    def apply(self, config: DetectorConfig) -> DetectorConfig:
        """``config`` with these thresholds as its ``calibration.object_min_scores``."""
        return with_overrides(config, {"calibration.object_min_scores": tuple(sorted(
            (str(n), float(t)) for n, t in self.thresholds.items()))})

    def info(self) -> dict:
        """Everything but the thresholds, as JSON values."""
        return {"method": self.method, "quantile": self.quantile, "scenes": self.scenes,
                "seed": self.seed, "null_counts": dict(self.null_counts),
                "room_min_score": self.room_min_score,
                "room_windows": {n: len(b) for n, b in sorted(self.room.items())}}


def null_scores(records: Iterable[Mapping], present: Mapping[tuple[str, str], set[str]]
                ) -> dict[str, list[float]]:
    """Object -> best detection score of each query made in a scene without that object.

    ``records``: Table 1 records (``condition``, ``scene``, ``object``, ``detections`` with
    ``score``); ``present``: (condition, scene) -> names of the objects with a box there
    (difficult ones included: a scene that holds the object at all is no null sample)."""
    out: dict[str, list[float]] = {}
    for r in records:
        key = (r["condition"], r["scene"])
        if key not in present:
            raise InputError(f"record of scene {key} has no ground truth")
        if r["object"] in present[key]:
            continue
        out.setdefault(r["object"], []).append(
            max([float(d["score"]) for d in r["detections"]] or [0.0]))
    return out


def check_quantile(quantile: float) -> float:
    """``quantile`` if it can be a calibration's (in (0, 1]), else InputError."""
    if not 0 < quantile <= 1:
        raise InputError(f"calibration quantile must be in (0, 1], got {quantile}")
    return quantile


def thresholds_from(nulls: Mapping[str, Sequence[float]], *, quantile: float, floor: float
                    ) -> dict[str, float]:
    """Object -> max(``floor``, the ``quantile`` of its null scores) (numpy's linear
    quantile). An object without null scores gets ``floor``."""
    check_quantile(quantile)
    return {n: max(float(floor), float(np.quantile(np.asarray(v, float), quantile)) if len(v)
                   else float(floor))
            for n, v in nulls.items()}


def calibrate(method: str, records: Sequence[Mapping], present, *, config: DetectorConfig,
              objects: Sequence[str], quantile: float, seed: int = 0) -> Calibration:
    """A method's calibration from its records on a calibration scene set."""
    nulls = null_scores([r for r in records if r["method"] == method], present)
    thr = thresholds_from({o: nulls.get(o, []) for o in objects}, quantile=quantile,
                          floor=config.candidates.min_score)
    return Calibration(method=method, thresholds=thr, quantile=float(quantile),
                       scenes=len(present), seed=int(seed),
                       null_counts={o: len(nulls.get(o, [])) for o in objects})


# --- in the database -------------------------------------------------------------------

def calibration_arrays(calibrations: Iterable[Calibration]) -> dict[str, np.ndarray]:
    """The ``.npz`` arrays that hold ``calibrations`` (``calibration/methods``, then per
    method ``objects``, ``min_scores`` and ``info``, a JSON text)."""
    cals = list(calibrations)
    methods = [c.method for c in cals]
    if len(set(methods)) != len(methods):
        raise InputError(f"one calibration per method, got {methods}")
    arrays = {f"{KEY}/methods": np.array(methods, dtype=np.str_)}
    for c in cals:
        names = sorted(c.thresholds)
        arrays[f"{KEY}/{c.method}/objects"] = np.array(names, dtype=np.str_)
        arrays[f"{KEY}/{c.method}/min_scores"] = np.array(
            [c.thresholds[n] for n in names], dtype=np.float64)
        arrays[f"{KEY}/{c.method}/info"] = np.array(json.dumps(c.info(), sort_keys=True))
        arrays.update(room_arrays(f"{KEY}/{c.method}", c.room))
    return arrays


def room_arrays(base: str, room: Mapping[str, RoomBank]) -> dict[str, np.ndarray]:
    """The ``.npz`` arrays of one method's room banks under ``base``."""
    if not room:
        return {}
    arrays = {f"{base}/room_objects": np.array(sorted(room), dtype=np.str_)}
    for name, bank in sorted(room.items()):
        for f, h in bank.histograms.items():
            arrays[f"{base}/room/{name}/{f}"] = np.asarray(h, np.float32)
        arrays[f"{base}/room/{name}/sources"] = np.asarray(bank.sources, dtype=np.str_)
    return arrays


def _load_room(data, path: Path, base: str) -> dict[str, RoomBank]:
    """Object -> RoomBank of one method (empty when it has none)."""
    if f"{base}/room_objects" not in data.files:
        return {}
    out = {}
    for name in _text(data, path, f"{base}/room_objects", 1).tolist():
        sources = _text(data, path, f"{base}/room/{name}/sources", 1)
        hists = {}
        for f in FEATURES:
            key = f"{base}/room/{name}/{f}"
            if key not in data.files:
                continue
            h = data[key]
            if h.dtype.kind != "f" or h.ndim != 2 or h.shape[0] != len(sources) or not (
                    np.all(np.isfinite(h)) and np.all(h >= 0)):
                raise FileFormatError(path, f"expected {len(sources)} rows of finite "
                                      f"histogram bins >= 0, got {h.dtype} {h.shape}", field=key)
            hists[f] = h.astype(np.float32, copy=False)
        if not hists:
            raise FileFormatError(path, "room bank without any feature's windows (expected "
                                  f"one of {', '.join(FEATURES)})",
                                  field=f"{base}/room/{name}")
        out[str(name)] = RoomBank(str(name), hists, sources)
    return out


def load_calibrations(path: str | Path) -> dict[str, Calibration]:
    """Method -> Calibration stored in database ``path`` (empty when it holds none).

    Malformed calibration arrays raise FileFormatError naming the file and the key."""
    path = Path(path)
    out: dict[str, Calibration] = {}
    with load_npz(path) as data:
        if f"{KEY}/methods" not in data.files:
            return out
        for method in _text(data, path, f"{KEY}/methods", 1).tolist():
            base = f"{KEY}/{method}"
            names = _text(data, path, f"{base}/objects", 1).tolist()
            key = f"{base}/min_scores"
            thr = _get(data, path, key)
            if thr.dtype.kind != "f" or thr.shape != (len(names),) or not (
                    np.all((thr >= 0) & (thr <= 1))):
                raise FileFormatError(path, f"expected {len(names)} scores in [0, 1], got "
                                      f"{thr.dtype} {thr.shape}", field=key)
            try:
                info = json.loads(str(_text(data, path, f"{base}/info", 0)))
                cal = Calibration(method=str(method), thresholds=dict(zip(
                    names, (float(t) for t in thr), strict=True)),
                    quantile=float(info["quantile"]), scenes=int(info["scenes"]),
                    seed=int(info.get("seed", 0)),
                    null_counts={str(k): int(v) for k, v in info.get("null_counts", {}).items()},
                    room=_load_room(data, path, base),
                    room_min_score=(None if info.get("room_min_score") is None
                                    else float(info["room_min_score"])))
            except (ValueError, KeyError, TypeError) as exc:
                raise FileFormatError(path, f"calibration info is not the expected JSON "
                                      f"({exc})", field=f"{base}/info") from None
            out[cal.method] = cal
    return out


def _get(data, path: Path, key: str) -> np.ndarray:
    if key not in data.files:
        raise FileFormatError(path, "missing array", field=key)
    return data[key]


def _text(data, path: Path, key: str, ndim: int) -> np.ndarray:
    arr = _get(data, path, key)
    if arr.dtype.kind != "U" or arr.ndim != ndim:
        raise FileFormatError(path, f"expected a {ndim}-D text array, got {arr.ndim}-D "
                              f"{arr.dtype}", field=key)
    return arr


def save_calibrations(path: str | Path, calibrations: Iterable[Calibration]) -> Path:
    """Rewrite database ``path`` with ``calibrations`` added (a method already calibrated
    is replaced; the models' arrays are copied unchanged). Atomic."""
    from pfmf.fileio import atomic_write_bytes

    path = Path(path)
    keep = dict(load_calibrations(path))
    for c in calibrations:
        keep[c.method] = c
    with load_npz(path) as data:
        arrays = {k: data[k] for k in data.files if not k.startswith(f"{KEY}/")}
    arrays.update(calibration_arrays(keep.values()))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def calibrated(config: DetectorConfig, method: str, calibrations: Mapping[str, Calibration]
               ) -> DetectorConfig:
    """``config`` with ``method``'s thresholds applied, or unchanged when it has none."""
    cal = calibrations.get(method)
    return config if cal is None else cal.apply(config)


def room_banks(method: str, calibrations: Mapping[str, Calibration]) -> dict[str, RoomBank]:
    """Object -> room bank of ``method``'s calibration (empty when it has none)."""
    cal = calibrations.get(method)
    return {} if cal is None else dict(cal.room)
