"""The room as one more rival: a bank of the windows an object's candidates fell on in
frames that do not hold it.

Most false detections kept by the calibrated detector are absent objects on the room (a
tea box on a shelf of books, a soda can on a red cushion): their boxes fit the object's
model about as well as its true boxes do, and better than any other object's model, so
neither the score threshold nor the rival check (the configuration's
``candidates.rival_margin``) drops them. The room itself can: a ``RoomBank`` holds, per
object, the whole-window histograms (colour, texture, depth, read by that object's rules,
``likelihood.window_rules``) of its candidates on the room in the calibration frames --
scenes without the object, boxes overlapping no true box (IoU < ``ROOM_IOU``). At detection
time a candidate is dropped when the bank window that fits its box best fits it better than
the object's own model does, by more than ``candidates.room_margin``, in the same
weight-normalised eq. 3 exponent as the rival check (``-sum_f w_f lambda_f D_f^2 / sum_f
w_f``, the query's final eq. 5 weights).

The bank is made of the calibration scenes under every light they are rendered in (normal,
cast and dark); the check's effect on the reference run: ``docs/results/detector_config.md``
(``candidates.room_margin``).

The calibration step (``experiments.calibration``) makes the bank and stores it with the
method's thresholds (``detector.calibration``); each window carries its ``source`` (the
calibration frame, ``<condition>/<scene>``) so that a scene's own windows, under every
light it was rendered in, can be left out when the thresholds are learnt with the check in
place.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from pfmf.detector import likelihood as lk
from pfmf.detector.config import FEATURES, DetectorConfig
from pfmf.detector.features import bhattacharyya_from_sqrt
from pfmf.detector.windows.histograms import window_histograms

from pfmf.errors import InputError

#: a calibration candidate overlapping a true box by this much or more is no room window (IoU)
ROOM_IOU = 0.1


@dataclass(frozen=True, eq=False)
class RoomBank:
    """One object's room windows."""

    object: str
    """Object name."""
    histograms: Mapping[str, np.ndarray]
    """Feature -> (B, M) float32 L1-normalised whole-window histograms, one row per window."""
    sources: np.ndarray
    """(B,) str: the calibration frame of each window (``<condition>/<scene>``)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "sources", np.asarray(self.sources, dtype=np.str_).reshape(-1))
        b = len(self.sources)
        for f, h in self.histograms.items():
            if f not in FEATURES:
                raise InputError(f"room bank of {self.object!r}: unknown feature {f!r}; valid "
                                 f"features: {', '.join(FEATURES)}")
            if not isinstance(h, np.ndarray) or h.ndim != 2 or h.shape[0] != b:
                raise InputError(f"room bank of {self.object!r}: {f} must be ({b}, M), got "
                                 f"{getattr(h, 'shape', type(h).__name__)}")
        object.__setattr__(self, "_sqrt", {
            f: np.sqrt(np.maximum(np.asarray(h, np.float32), 0)) for f, h in
            self.histograms.items()})

    def __len__(self) -> int:
        return len(self.sources)

    def sqrt(self, feature: str) -> np.ndarray:
        """(B, M) square roots of ``feature``'s rows (for ``bhattacharyya_from_sqrt``)."""
        return self._sqrt[feature]

    def without(self, scene: str) -> RoomBank:
        """The bank without the windows of calibration scene ``scene`` (its ``<NNN>``) under
        any light."""
        keep = np.array([s.rsplit("/", 1)[-1] != scene for s in self.sources.tolist()], bool)
        return RoomBank(self.object, {f: h[keep] for f, h in self.histograms.items()},
                        self.sources[keep])


def stack_banks(name: str, parts: Sequence[tuple[str, Mapping[str, np.ndarray]]],
                features: Sequence[str]) -> RoomBank | None:
    """One object's bank from (source, feature -> (k, M) histograms) pieces, in order; None
    when they hold no window."""
    parts = [(s, h) for s, h in parts if len(h[features[0]])]
    if not parts:
        return None
    hist = {f: np.concatenate([np.asarray(h[f], np.float32) for _, h in parts])
            for f in features}
    return RoomBank(name, hist, [s for s, h in parts for _ in range(len(h[features[0]]))])


def window_readings(ff, depth_m: np.ndarray, K: np.ndarray, model, xy: np.ndarray,
                    config: DetectorConfig):
    """(own eq. 3 evaluation, feature -> (N, M) whole-window histograms) of ``model``'s own
    windows at positions xy (N, 2): the depth-sized window (or, for fixed-scale
    configurations, the best scale's) read by the model's rules -- what the bank holds and
    what the check compares with it."""
    features = config.likelihood.features
    ev = lk.evaluate(ff, depth_m, K, model, lk.references(model, features), xy, config)
    wh = ev.histograms  # the depth-sized windows' own rows; the fixed-scale search keeps none
    if wh is None:
        wh = window_histograms(ff, ev.boxes_xywh, **lk.window_rules(model),
                               features=tuple(features))
    return ev, {f: np.asarray(getattr(wh, f), np.float32) for f in features}


def room_fits(histograms: Mapping[str, np.ndarray], bank: RoomBank,
              weights: Mapping[str, float], config: DetectorConfig) -> np.ndarray:
    """(N,) best weight-normalised eq. 3 exponent over the bank's windows of N windows'
    ``histograms`` (feature -> (N, M)); -inf where the bank is empty."""
    n = len(next(iter(histograms.values())))
    if not len(bank):
        return np.full(n, -np.inf)
    distances = {}  # feature -> (N, B)
    for f in config.likelihood.features:
        if f not in bank.histograms:
            raise InputError(f"room bank of {bank.object!r} has no {f} windows; it holds "
                             f"{', '.join(bank.histograms) or 'none'}")
        a = np.sqrt(np.maximum(np.asarray(histograms[f], np.float32), 0))
        distances[f] = bhattacharyya_from_sqrt(a, bank.sqrt(f))
    return lk.normalised_log_likelihood(distances, weights, config.likelihood.lambdas).max(axis=1)


def room_verdicts(ff, depth_m: np.ndarray, K: np.ndarray, model, xy: np.ndarray,
                  weights: Mapping[str, float], bank: RoomBank, config: DetectorConfig
                  ) -> tuple[np.ndarray, np.ndarray]:
    """((N,) bool beaten, (N,) own fit) of candidates at positions xy (N, 2): beaten where
    the ``bank`` window that fits the candidate's window best does so better than
    ``model``, by more than ``config.candidates.room_margin``; the own fit is the model's
    weight-normalised eq. 3 exponent there (what the rival check compares with)."""
    ev, hists = window_readings(ff, depth_m, K, model, xy, config)
    mine = lk.normalised_log_likelihood(ev.distances, weights, config.likelihood.lambdas)
    return room_fits(hists, bank, weights, config) - mine > config.candidates.room_margin, mine
