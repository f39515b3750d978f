"""Reading folders of RGB-D frames for the tracker.

Two layouts are read:

- **clip** (the Princeton RGB-D Tracking Benchmark's raw format, as in
  ``shared/data/rgbd-clip-face/``): ``rgb/N.png`` 8-bit BGR, ``depth/N.png`` 16-bit with the
  bits rotated (millimetres = ``((v >> 3) | (v << 13)) & 0xFFFF``, 0 = no reading),
  ``param.txt`` (fx, fy, cx, cy, one per line; depth registered to colour) and optionally
  ``init.txt`` (the first frame's box x, y, w, h).
- **rendered**: a frame directory written by ``sim.io.write_frame`` (``frame.json``,
  ``colour.png``, ``depth.png``...), or a folder whose sub-directories are such frame
  directories (sorted by name); read with ``sim.io.read_frame``.

Frames are numbered by their file stem (``10.png`` after ``9.png``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pfmf.sim.io import read_frame

from pfmf.errors import FileFormatError, InputError
from pfmf.fileio import read_png


@dataclass(frozen=True, eq=False)
class RgbdFrame:
    """One RGB-D frame: what the detector reads (duck-typed like ``sim.frame.Frame``)."""

    colour: np.ndarray
    """(H, W, 3) uint8 BGR image."""
    depth: np.ndarray
    """(H, W) float32 metres registered to ``colour``; NaN where there is no reading."""
    K: np.ndarray
    """(3, 3) float64 pinhole intrinsics of the colour camera, pixels."""
    name: str
    """Frame name (the file stem or directory name)."""
    time: float = 0.0
    """Frame index in the folder (frames)."""


def decode_rotated_depth(v: np.ndarray) -> np.ndarray:
    """Princeton benchmark depth PNG values (H, W) uint16 -> metres float32, NaN invalid."""
    v = np.asarray(v)
    if v.dtype != np.uint16:
        raise InputError(f"rotated depth must be uint16, got {v.dtype}")
    v32 = v.astype(np.uint32)
    mm = ((v32 >> 3) | (v32 << 13)) & 0xFFFF
    out = mm.astype(np.float32) / 1000.0
    out[mm == 0] = np.nan
    return out


def encode_rotated_depth(depth_m: np.ndarray) -> np.ndarray:
    """Inverse of ``decode_rotated_depth``: metres (NaN invalid) -> uint16 rotated values."""
    d = np.asarray(depth_m, dtype=np.float64)
    mm = np.where(np.isfinite(d), np.rint(d * 1000.0), 0).clip(0, 0xFFFF).astype(np.uint32)
    return (((mm << 3) | (mm >> 13)) & 0xFFFF).astype(np.uint16)


def _read_numbers(path: Path, n: int, what: str) -> list[float]:
    if not path.is_file():
        raise FileFormatError(path, "file not found")
    tokens = path.read_text(encoding="utf-8").replace(",", " ").split()
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        raise FileFormatError(path, f"expected {n} numbers ({what}), got {tokens!r}") from None
    if len(values) != n:
        raise FileFormatError(path, f"expected {n} numbers ({what}), got {len(values)}")
    return values


def _stem_key(p: Path) -> tuple[int, int | str]:
    return (0, int(p.stem)) if p.stem.isdigit() else (1, p.stem)


class RgbdFolder:
    """A folder of RGB-D frames (clip or rendered layout); frames are read on demand."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_dir():
            raise FileFormatError(self.path, "not a directory of RGB-D frames")
        self.init_box_xywh: tuple[float, float, float, float] | None = None
        self._frame_dirs: list[Path] = []
        self._pairs: list[tuple[Path, Path]] = []
        if (self.path / "rgb").is_dir():
            self.layout = "clip"
            self._open_clip()
        elif (self.path / "frame.json").is_file():
            self.layout = "rendered"
            self._frame_dirs = [self.path]
        else:
            self.layout = "rendered"
            self._frame_dirs = sorted(
                (d for d in self.path.iterdir() if (d / "frame.json").is_file()),
                key=_stem_key)
            if not self._frame_dirs:
                raise FileFormatError(
                    self.path, "neither a clip folder (rgb/, depth/, param.txt) nor a frame "
                    "directory (frame.json) nor a folder of frame directories")

    def _open_clip(self) -> None:
        fx, fy, cx, cy = _read_numbers(self.path / "param.txt", 4, "fx, fy, cx, cy")
        self.K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dtype=np.float64)
        if (self.path / "init.txt").is_file():
            x, y, w, h = _read_numbers(self.path / "init.txt", 4, "x, y, w, h")
            self.init_box_xywh = (x, y, w, h)
        rgb = sorted((self.path / "rgb").glob("*.png"), key=_stem_key)
        if not rgb:
            raise FileFormatError(self.path / "rgb", "no PNG frames")
        for p in rgb:
            d = self.path / "depth" / p.name
            if not d.is_file():
                raise FileFormatError(d, f"depth frame missing for {p}")
            self._pairs.append((p, d))

    def __len__(self) -> int:
        return len(self._pairs) if self.layout == "clip" else len(self._frame_dirs)

    @property
    def names(self) -> list[str]:
        """Frame names in order."""
        if self.layout == "clip":
            return [p.stem for p, _ in self._pairs]
        return [d.name for d in self._frame_dirs]

    def frame(self, i: int):
        """Frame ``i`` (an ``RgbdFrame``, or a ``sim.frame.Frame`` for rendered folders)."""
        if not 0 <= i < len(self):
            raise InputError(f"frame index {i} out of range [0, {len(self)})")
        if self.layout == "rendered":
            return read_frame(self._frame_dirs[i])
        rgb_path, depth_path = self._pairs[i]
        colour = read_png(rgb_path, dtype=np.uint8, channels=3)
        raw = read_png(depth_path, dtype=np.uint16, channels=1, shape=colour.shape[:2])
        return RgbdFrame(colour=colour, depth=decode_rotated_depth(raw), K=self.K,
                         name=rgb_path.stem, time=float(i))

    def __iter__(self) -> Iterator:
        for i in range(len(self)):
            yield self.frame(i)
