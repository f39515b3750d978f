"""The ``extended`` method's verifier: which object a candidate box shows, from cues the
paper's three histograms leave out.

A box becomes one descriptor (``describe``), made of cue blocks (``CUES``):

- ``grey``: a histogram of oriented gradients (``hog``) of the box's grey image resized to
  32 x 32: 8-px cells, 9 unsigned orientations, 2 x 2-cell blocks each normalised (L2-Hys),
  so the light level cancels: the object's grey structure, its print, edges and outline;
- ``colour``: the box's chromaticity relative to the frame's mean colour (grey world), as
  a 6 x 6 histogram, and its mean brightness against the frame's: the colour as far as a
  cast lets it be told;
- ``shape``: metric shape from the registered depth, which no light changes: the box's
  width and height in metres at its median depth, the depth relief inside it on a 6 x 6 grid
  (metres from the median, over the box's metric size) and the share of valid depth;
- ``light``: what the whole frame's light is (log mean brightness, mean chromaticity), so
  the classifier can weigh the other cues by the light they were seen in.

A small multilayer perceptron (``Verifier``: one ReLU hidden layer, softmax over the 18
objects and ``BACKGROUND``) maps a descriptor to class probabilities; a candidate of object
o scores p(o | box). It is trained by ``train`` (Adam on the cross-entropy, seeded), on
views the testbed renders (``pfmf.experiments.extended``). Its parameters are plain arrays
(``to_arrays`` / ``from_arrays``), stored beside the database (``DB.verifiers.npz``,
tied to the database's bytes).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pfmf.errors import FileFormatError, InputError, UnknownNameError
from pfmf.fileio import atomic_write_bytes, file_digest, load_npz

BACKGROUND = "background"
"""The class of a box that shows no object of the database."""

HOG_SIZE = 32
"""Side in pixels the box's grey image is resized to for its gradients."""
GRID = 6
"""Cells per side of the depth relief and of the chromaticity histogram."""

HOG_CELL = 8
"""Side of a gradient cell, pixels of the resized box."""
HOG_BINS = 9
"""Unsigned orientation bins over 0-180 degrees."""
_CELLS = HOG_SIZE // HOG_CELL
_HOG_LEN = HOG_BINS * 4 * (_CELLS - 1) ** 2
CUES: dict[str, int] = {"grey": _HOG_LEN, "colour": GRID * GRID + 1, "shape": 3 + GRID * GRID,
                        "light": 3}
"""Cue -> its descriptor length, in descriptor order."""
DESCRIPTOR_LEN = sum(CUES.values())


def cue_columns(cues: Sequence[str]) -> np.ndarray:
    """Indices of the descriptor columns of ``cues`` (unknown cue: error listing them)."""
    cols, start = [], 0
    for name, n in CUES.items():
        if name in cues:
            cols.extend(range(start, start + n))
        start += n
    for c in cues:
        if c not in CUES:
            raise UnknownNameError("verifier cue", c, CUES)
    return np.asarray(cols, dtype=np.int64)


@dataclass(frozen=True, eq=False)
class FrameCues:
    """What ``describe`` needs of one frame, computed once for all its boxes."""

    grey: np.ndarray
    """(H, W) uint8 grey image."""
    chroma: np.ndarray
    """(H, W, 2) float32 r and g chromaticity of the colour divided by the frame's mean."""
    brightness: np.ndarray
    """(H, W) float32 channel sum over the frame's mean channel sum."""
    depth: np.ndarray
    """(H, W) float32 registered depth, metres (NaN invalid)."""
    fx: float
    """Horizontal focal length, pixels."""
    fy: float
    """Vertical focal length, pixels."""
    light: np.ndarray
    """(3,) log mean brightness and mean r, g chromaticity of the raw frame."""


def frame_cues(colour_bgr: np.ndarray, depth: np.ndarray, K: np.ndarray) -> FrameCues:
    """The per-frame part of the descriptors of ``colour_bgr`` (H, W, 3 uint8) with its
    registered ``depth`` (metres) and intrinsics ``K``."""
    c = colour_bgr.astype(np.float32)
    mean = c.reshape(-1, 3).mean(axis=0) + 1.0
    rel = c / mean
    total = rel.sum(axis=2) + 1e-3
    chroma = np.stack([rel[..., 2] / total, rel[..., 1] / total], axis=2)
    s = mean.sum()
    light = np.array([np.log(s / 3.0 / 255.0 + 1e-3), mean[2] / s, mean[1] / s], np.float32)
    return FrameCues(grey=cv2.cvtColor(colour_bgr, cv2.COLOR_BGR2GRAY), chroma=chroma,
                     brightness=(total / 3.0).astype(np.float32),
                     depth=np.asarray(depth, np.float32), fx=float(K[0, 0]), fy=float(K[1, 1]),
                     light=light)


def hog(grey: np.ndarray) -> np.ndarray:
    """(HOG_BINS * 4 * (cells - 1)^2,) float32 histogram of oriented gradients of a square
    ``grey`` image of side ``HOG_SIZE``: per ``HOG_CELL`` cell, the gradient magnitudes
    binned by unsigned orientation (split linearly between the two nearest bins); each 2 x 2
    block of cells (stride one cell) normalised to unit length, clipped at 0.2 and
    normalised again (Dalal and Triggs' L2-Hys)."""
    g = np.asarray(grey, np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=1)
    mag, ang = cv2.cartToPolar(gx, gy, angleInDegrees=True)
    pos = (ang % 180.0) / (180.0 / HOG_BINS) - 0.5
    lo = np.floor(pos)
    frac = pos - lo
    lo = lo.astype(np.int64) % HOG_BINS
    hi = (lo + 1) % HOG_BINS
    rows, cols = np.indices(g.shape)
    cell = (rows // HOG_CELL) * _CELLS + cols // HOG_CELL
    n = _CELLS * _CELLS * HOG_BINS
    hist = (np.bincount((cell * HOG_BINS + lo).ravel(), (mag * (1 - frac)).ravel(), n)
            + np.bincount((cell * HOG_BINS + hi).ravel(), (mag * frac).ravel(), n))
    hist = hist.reshape(_CELLS, _CELLS, HOG_BINS)
    blocks = np.concatenate([hist[:-1, :-1], hist[:-1, 1:], hist[1:, :-1], hist[1:, 1:]],
                            axis=2).reshape(-1, 4 * HOG_BINS)
    blocks /= np.sqrt((blocks ** 2).sum(axis=1, keepdims=True)) + 1e-3
    blocks = np.minimum(blocks, 0.2)
    blocks /= np.sqrt((blocks ** 2).sum(axis=1, keepdims=True)) + 1e-3
    return blocks.ravel().astype(np.float32)


def _clip_box(box, w: int, h: int) -> tuple[int, int, int, int]:
    x, y, bw, bh = (int(round(v)) for v in box)
    x0, y0 = min(max(x, 0), w - 1), min(max(y, 0), h - 1)
    x1, y1 = min(max(x + bw, x0 + 1), w), min(max(y + bh, y0 + 1), h)
    return x0, y0, x1, y1


def _histogram2d(x: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(len(edges) - 1)^2 float64 counts, row-major, of the points (x, y) in the square bins of
    ``edges``: ``np.histogram2d(x, y, bins=(edges, edges))[0].ravel()`` (its bin rule: each
    bin closed on the left, the last one closed on both sides; points outside dropped) without
    its general-purpose overhead."""
    n = len(edges) - 1
    i = np.searchsorted(edges, x, side="right")
    j = np.searchsorted(edges, y, side="right")
    i[x == edges[-1]] -= 1
    j[y == edges[-1]] -= 1
    inside = (i >= 1) & (i <= n) & (j >= 1) & (j <= n)
    return np.bincount((i[inside] - 1) * n + (j[inside] - 1), minlength=n * n).astype(np.float64)


def describe(cues: FrameCues, boxes_xywh) -> np.ndarray:
    """(N, DESCRIPTOR_LEN) float32 descriptors of ``boxes_xywh`` (N, 4) on one frame."""
    boxes = np.asarray(boxes_xywh, dtype=np.float64).reshape(-1, 4)
    h, w = cues.grey.shape
    out = np.empty((len(boxes), DESCRIPTOR_LEN), np.float32)
    edges = np.linspace(0.0, 1.0, GRID + 1)
    for i, b in enumerate(boxes):
        x0, y0, x1, y1 = _clip_box(b, w, h)
        grey = cv2.resize(cues.grey[y0:y1, x0:x1], (HOG_SIZE, HOG_SIZE),
                          interpolation=cv2.INTER_AREA)
        grad = hog(grey)
        ch = cues.chroma[y0:y1, x0:x1].reshape(-1, 2)
        hist = _histogram2d(ch[:, 0], ch[:, 1], edges) / max(len(ch), 1)
        bright = float(cues.brightness[y0:y1, x0:x1].mean())
        z = cues.depth[y0:y1, x0:x1]
        valid = np.isfinite(z) & (z > 0)
        share = float(valid.mean())
        zm = float(np.median(z[valid])) if valid.any() else 0.0
        wm, hm = (x1 - x0) * zm / cues.fx, (y1 - y0) * zm / cues.fy
        filled = np.where(valid, z, zm).astype(np.float32)
        relief = cv2.resize(filled, (GRID, GRID), interpolation=cv2.INTER_AREA) - zm
        relief = np.clip(relief / max(wm, hm, 0.02), -1.0, 1.0).ravel()
        out[i] = np.concatenate([grad, hist, [np.log1p(bright)], [wm, hm, share], relief,
                                 cues.light])
    return out


@dataclass(frozen=True, eq=False)
class Verifier:
    """A trained verifier: descriptor standardisation, the perceptron, its classes."""

    classes: tuple[str, ...]
    """Class names: the objects, then ``BACKGROUND``."""
    cues: tuple[str, ...]
    """The cues (``CUES``) it reads."""
    mean: np.ndarray
    """(D,) descriptor mean over the training set (of its cues' columns)."""
    scale: np.ndarray
    """(D,) descriptor standard deviation (floored)."""
    w1: np.ndarray
    """(D, H) hidden weights."""
    b1: np.ndarray
    """(H,) hidden biases."""
    w2: np.ndarray
    """(H, C) output weights."""
    b2: np.ndarray
    """(C,) output biases."""
    recipe: str = ""
    """What it was trained from and how, as its trainer describes it (empty: not
    recorded)."""

    def probabilities(self, descriptors: np.ndarray) -> np.ndarray:
        """(N, C) class probabilities of full descriptors (N, DESCRIPTOR_LEN)."""
        x = np.asarray(descriptors, np.float32)[:, cue_columns(self.cues)]
        return _forward(self._params(), (x - self.mean) / self.scale)[1]

    def score(self, descriptors: np.ndarray, object_name: str) -> np.ndarray:
        """(N,) probability that each box shows ``object_name``."""
        if object_name not in self.classes:
            raise UnknownNameError("verifier class", object_name, self.classes)
        return self.probabilities(descriptors)[:, self.classes.index(object_name)]

    def _params(self):
        return self.w1, self.b1, self.w2, self.b2

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Plain arrays for ``np.savez`` (``from_arrays`` reads them back)."""
        return {"classes": np.array(self.classes, dtype=np.str_),
                "cues": np.array(self.cues, dtype=np.str_), "mean": self.mean,
                "scale": self.scale, "w1": self.w1, "b1": self.b1, "w2": self.w2, "b2": self.b2,
                "recipe": np.array(self.recipe, dtype=np.str_)}

    @staticmethod
    def from_arrays(arrays: Mapping[str, np.ndarray], *, source: str = "verifier") -> Verifier:
        """The verifier stored by ``to_arrays``; a missing or inconsistent array raises
        FileFormatError naming ``source`` and the field."""
        need = ("classes", "cues", "mean", "scale", "w1", "b1", "w2", "b2")
        for k in need:
            if k not in arrays:
                raise FileFormatError(source, "missing array", field=k)
        v = {k: np.asarray(arrays[k]) for k in need}
        cues = tuple(str(c) for c in v["cues"].tolist())
        d = len(cue_columns(cues))
        shapes = {"mean": (d,), "scale": (d,), "w1": (d, v["b1"].shape[0]),
                  "w2": (v["b1"].shape[0], len(v["classes"])), "b2": (len(v["classes"]),)}
        for k, shape in shapes.items():
            if v[k].shape != shape:
                raise FileFormatError(source, f"shape {v[k].shape}, expected {shape}", field=k)
        recipe = np.asarray(arrays["recipe"]) if "recipe" in arrays else np.array("")
        if recipe.dtype.kind != "U" or recipe.ndim != 0:
            raise FileFormatError(source, "expected one text value", field="recipe")
        return Verifier(classes=tuple(str(c) for c in v["classes"].tolist()), cues=cues,
                        **{k: v[k].astype(np.float32) for k in need[2:]}, recipe=str(recipe))


def _forward(params, x):
    w1, b1, w2, b2 = params
    hid = np.maximum(x @ w1 + b1, 0.0)
    logits = hid @ w2 + b2
    logits -= logits.max(axis=1, keepdims=True)
    p = np.exp(logits)
    p /= p.sum(axis=1, keepdims=True)
    return hid, p


@dataclass(frozen=True)
class TrainingSettings:
    """How ``train`` fits the perceptron."""

    hidden: int = 128
    """Hidden units."""
    epochs: int = 40
    """Passes over the training set."""
    batch: int = 256
    """Samples per step."""
    learning_rate: float = 2e-3
    """Adam step size."""
    weight_decay: float = 1e-4
    """L2 penalty on the weights."""
    background_weight: float = 0.5
    """Loss weight of a background sample against an object's (there are many more)."""
    input_noise: float = 0.0
    """Std of the Gaussian noise added to each standardised descriptor per step (0: none)."""
    dropout: float = 0.0
    """Share of hidden units dropped per step (in [0, 1))."""

    def __post_init__(self):
        if self.hidden < 1 or self.epochs < 1 or self.batch < 1 or not self.learning_rate > 0:
            raise InputError(f"verifier training settings must be positive, got {self}")


def train(descriptors: np.ndarray, labels: Sequence[str], classes: Sequence[str], *,
          cues: Sequence[str] = tuple(CUES), seed: int = 0,
          settings: TrainingSettings = TrainingSettings()) -> Verifier:
    """Fit a ``Verifier`` of ``classes`` on descriptors (N, DESCRIPTOR_LEN) with their
    class ``labels`` (N,), reading only ``cues``; the same inputs and seed give the same
    arrays."""
    classes = tuple(classes)
    index = {c: i for i, c in enumerate(classes)}
    unknown = sorted(set(labels) - set(index))
    if unknown:
        raise InputError(f"labels {unknown} are not among the classes {list(classes)}")
    x = np.asarray(descriptors, np.float32)[:, cue_columns(cues)]
    y = np.array([index[s] for s in labels], dtype=np.int64)
    if len(x) != len(y) or not len(x):
        raise InputError(f"need as many labels as descriptors (>0), got {len(y)} and {len(x)}")
    mean = x.mean(axis=0)
    scale = np.maximum(x.std(axis=0), 1e-3)
    x = (x - mean) / scale
    rng = np.random.default_rng(seed)
    d, c, h = x.shape[1], len(classes), settings.hidden
    params = [rng.normal(0, np.sqrt(2.0 / d), (d, h)).astype(np.float32), np.zeros(h, np.float32),
              rng.normal(0, np.sqrt(1.0 / h), (h, c)).astype(np.float32), np.zeros(c, np.float32)]
    sample_w = np.where(y == index.get(BACKGROUND, -1), settings.background_weight, 1.0
                        ).astype(np.float32)
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    b1, b2, eps, step = 0.9, 0.999, 1e-8, 0
    for _ in range(settings.epochs):
        order = rng.permutation(len(x))
        for s in range(0, len(x), settings.batch):
            idx = order[s:s + settings.batch]
            xb, yb, wb = x[idx], y[idx], sample_w[idx]
            if settings.input_noise > 0:
                xb = xb + rng.normal(0, settings.input_noise, xb.shape).astype(np.float32)
            if settings.dropout > 0:
                keep = (rng.random(settings.hidden) >= settings.dropout) / (1 - settings.dropout)
                hid, p = _forward((params[0] * keep.astype(np.float32), params[1] * keep,
                                   params[2], params[3]), xb)
            else:
                hid, p = _forward(params, xb)
            g = p.copy()
            g[np.arange(len(idx)), yb] -= 1.0
            g *= (wb / wb.sum())[:, None]
            grads = [None, None, hid.T @ g, g.sum(axis=0)]
            gh = (g @ params[2].T) * (hid > 0)
            grads[0], grads[1] = xb.T @ gh, gh.sum(axis=0)
            grads[0] = grads[0] + settings.weight_decay * params[0]
            grads[2] = grads[2] + settings.weight_decay * params[2]
            step += 1
            for k, gk in enumerate(grads):
                m[k] = b1 * m[k] + (1 - b1) * gk
                v[k] = b2 * v[k] + (1 - b2) * gk * gk
                mh = m[k] / (1 - b1 ** step)
                vh = v[k] / (1 - b2 ** step)
                params[k] = (params[k] - settings.learning_rate * mh / (np.sqrt(vh) + eps)
                             ).astype(np.float32)
    return Verifier(classes=classes, cues=tuple(c for c in CUES if c in cues), mean=mean,
                    scale=scale, w1=params[0], b1=params[1], w2=params[2], b2=params[3])


def verifiers_path(db_path) -> Path:
    """The file holding the verifiers of database ``DB.npz``: ``DB.verifiers.npz`` beside it."""
    p = Path(db_path)
    return p.with_name(p.stem + ".verifiers.npz")


def save_verifiers(db_path, verifiers: Mapping[str, Verifier]) -> Path:
    """Store ``verifiers`` (name -> Verifier) for database ``db_path`` in
    ``verifiers_path(db_path)``, beside those already there (a name stored is replaced), as
    plain arrays ``<name>/<array>`` with ``names`` and the database's ``database_sha256``:
    the database itself is not rewritten, and a verifier is never used with a database it
    was not trained for. Atomic."""
    db_path = Path(db_path)
    try:
        keep = dict(load_verifiers(db_path))
    except FileFormatError:
        keep = {}  # made for another database: replaced whole
    keep.update(verifiers)
    arrays = {"names": np.array(sorted(keep), dtype=np.str_),
              "database_sha256": np.array(file_digest(db_path))}
    for name, ver in keep.items():
        if not name or "/" in name:
            raise InputError(f"a verifier's name must be a plain name, got {name!r}")
        arrays.update({f"{name}/{k}": v for k, v in ver.to_arrays().items()})
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write_bytes(verifiers_path(db_path), buf.getvalue())


def load_verifiers(db_path) -> dict[str, Verifier]:
    """Name -> Verifier stored for database ``db_path`` (empty when none is); a file made
    for another database, or malformed arrays, raise FileFormatError naming the file and
    the field."""
    path = verifiers_path(db_path)
    if not path.is_file():
        return {}
    with load_npz(path) as data:
        for key in ("names", "database_sha256"):
            if key not in data.files:
                raise FileFormatError(path, "missing array", field=key)
        if str(data["database_sha256"]) != file_digest(Path(db_path)):
            raise FileFormatError(path, f"made for another version of {db_path} (it was "
                                  "learnt or calibrated again since): train the verifiers "
                                  "again with pfmf learn --methods extended",
                                  field="database_sha256")
        names = data["names"]
        if names.dtype.kind != "U" or names.ndim != 1:
            raise FileFormatError(path, "expected a 1-D text array", field="names")
        out = {}
        for name in names.tolist():
            prefix = f"{name}/"
            arrays = {k[len(prefix):]: data[k] for k in data.files if k.startswith(prefix)}
            out[name] = Verifier.from_arrays(arrays, source=f"{path} {prefix}")
    return out
