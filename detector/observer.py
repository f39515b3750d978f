"""The observer protocol: how the detector and tracker report what they do.

The detector calls these hooks when an observer is given and skips them entirely when it is
``None`` (so an absent observer costs nothing). The rerun observer in
``experiments/recording/observer.py`` implements it; tests can implement it to inspect a run.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Observer(Protocol):
    def on_iteration(
        self,
        *,
        object_name: str,
        iteration: int,
        particles_xy: np.ndarray,
        likelihoods: np.ndarray,
        window_wh: np.ndarray,
        weights: dict[str, float],
        distances: dict[str, np.ndarray],
    ) -> None:
        """One detection iteration finished.

        particles_xy (N, 2) float pixel positions in the reference CCD; likelihoods (N,);
        window_wh (N, 2) window width/height in pixels; weights {"colour", "texture",
        "depth"} -> w_f of eq. 5; distances feature -> (N,) best Bhattacharyya distance.
        """

    def on_map(self, *, object_name: str, probability_map: np.ndarray, threshold: float) -> None:
        """The eq. 6 probability map (H, W) float32 in [0, 1] and the candidate threshold."""

    def on_detections(
        self, *, object_name: str, candidates: list[Any], detections: list[Any]
    ) -> None:
        """Candidate regions and final detections (``detector.detect.Detection``)."""

    def on_track_step(
        self,
        *,
        object_name: str,
        frame_index: int,
        particles_xy: np.ndarray,
        likelihoods: np.ndarray,
        box_xywh: tuple[float, float, float, float] | None,
        weights: dict[str, float],
        lost: bool,
    ) -> None:
        """One tracking step finished (box None when lost)."""
