"""Figures of the experiments, drawn with matplotlib's headless Agg backend.

Every function takes plain arrays / dicts (what the JSON outputs hold) and writes one PNG
atomically; none of them reads experiment files itself.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless; set before pyplot is imported
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pfmf.experiments.report import ordered  # noqa: E402

from pfmf.fileio import atomic_write_bytes  # noqa: E402

#: one colour per method / tracker, stable across figures
COLOURS = {
    "proposed": "tab:blue", "colour_only": "tab:red", "extended": "seagreen",
    "texture_only": "tab:olive",
    "depth_only": "tab:brown", "fixed_weights": "tab:purple", "no_parts": "tab:pink",
    "fixed_scale": "tab:gray", "no_white_balance": "gold", "no_colour_smoothing": "teal",
    "camshift": "tab:orange", "mil": "tab:green", "oracle": "darkviolet", "still": "tab:gray",
    "csrt": "tab:cyan", "kcf": "black",
    "colour": "tab:red", "texture": "tab:olive", "depth": "tab:brown",
}
LABELS = {"colour_only": "colour only (previous)", "proposed": "proposed",
          "extended": "extended (ours)"}


def _save(fig: plt.Figure, path: str | os.PathLike) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def pr_curves(
    path: str | os.PathLike,
    curves: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    *,
    title: str,
    points: Mapping[str, tuple[float, float]] | None = None,
) -> Path:
    """Precision against recall, one line per method.

    curves: method -> (recall (K,), precision (K,)) as the score threshold falls;
    points: method -> (recall, precision) at the operating threshold (marked)."""
    fig, ax = plt.subplots(figsize=(4.8, 4.2))
    for m, (r, p) in curves.items():
        c = COLOURS.get(m)
        if len(r):
            ax.plot(r, p, "-", color=c, label=LABELS.get(m, m), lw=1.6)
        if points and m in points:
            ax.plot(*points[m], "o", color=c, ms=6, mec="k")
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="recall", ylabel="precision", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def sweep_figure(
    path: str | os.PathLike,
    *,
    t: Sequence[float],
    light_level: Sequence[float],
    weights: Mapping[str, Sequence[float]],
    ious: Mapping[str, Sequence[float]],
    title: str,
) -> Path:
    """Figure-6-like: the three feature weights (top) and each tracker's IoU (bottom) against
    frame, the light level drawn on both (dashed, right axis)."""
    t = np.asarray(t, float)
    fig, (ax_w, ax_i) = plt.subplots(2, 1, figsize=(7.5, 5.6), sharex=True)
    for f, w in weights.items():
        ax_w.plot(t, np.asarray(w, float), color=COLOURS.get(f), label=f"w {f}", lw=1.6)
    ax_w.set(ylabel="feature weight (eq. 5)", ylim=(-0.03, 1.05), title=title)
    for name, v in ious.items():
        lw = 2.0 if name == "proposed" else 1.2
        ax_i.plot(t, np.asarray(v, float), color=COLOURS.get(name), label=LABELS.get(name, name),
                  lw=lw)
    ax_i.axhline(0.5, color="k", lw=0.6, ls=":")
    ax_i.set(xlabel="frame", ylabel="IoU with true box", ylim=(-0.03, 1.05))
    for ax in (ax_w, ax_i):
        ax2 = ax.twinx()
        ax2.plot(t, np.asarray(light_level, float), "k--", lw=1.0, label="light level")
        ax2.set(ylim=(-0.03, 1.05), ylabel="light level")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="lower left", fontsize=7, ncol=3)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def success_plot(
    path: str | os.PathLike,
    curves: Mapping[str, tuple[Sequence[float], Sequence[float], float]],
    *,
    title: str,
) -> Path:
    """Success plot: tracker -> (thresholds, success fraction, AUC) as lines."""
    fig, ax = plt.subplots(figsize=(4.8, 4.0))
    for name, (thr, s, auc) in curves.items():
        ax.plot(thr, s, color=COLOURS.get(name), label=f"{LABELS.get(name, name)} [{auc:.2f}]",
                lw=2.0 if name == "proposed" else 1.2)
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="IoU threshold", ylabel="success rate",
           title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def level_figure(
    path: str | os.PathLike,
    *,
    levels: Sequence[float],
    f_measure: Mapping[str, Sequence[float]],
    title: str,
) -> Path:
    """Detection F-measure against fixed light level, one line per method."""
    fig, ax = plt.subplots(figsize=(4.8, 3.8))
    for m, f in f_measure.items():
        ax.plot(levels, f, "o-", color=COLOURS.get(m), label=LABELS.get(m, m))
    ax.set(xlim=(-0.02, max(1.02, max(levels, default=1) + 0.02)), ylim=(0, 1.02),
           xlabel="light level", ylabel="F-measure", title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def table1_bars(
    path: str | os.PathLike,
    conditions: Mapping[str, Mapping[str, Mapping[str, float]]],
    paper: Mapping[str, Mapping[str, Mapping[str, float]]],
) -> Path:
    """F-measure per condition: ours and the paper's, both methods, as grouped bars."""
    conds = ordered(conditions)
    methods = ["colour_only", "proposed"] + (
        ["extended"] if any("extended" in conditions[c] for c in conds) else [])
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    x = np.arange(len(conds))
    w = 0.4 / len(methods)
    for i, m in enumerate(methods):
        ours = [conditions[c].get(m, {}).get("f_measure", np.nan) for c in conds]
        theirs = [paper.get(c, {}).get(m, {}).get("f_measure", np.nan) for c in conds]
        off = (i - (len(methods) - 1) / 2) * 2 * w
        ax.bar(x + off - w / 2, ours, w, color=COLOURS[m], label=f"{LABELS.get(m, m)}: ours")
        if np.isfinite(theirs).any():  # the paper has no row of ours
            ax.bar(x + off + w / 2, theirs, w, color=COLOURS[m], alpha=0.35, hatch="//",
                   label=f"{LABELS.get(m, m)}: paper")
    ax.set_xticks(x, [c.replace("_", " ") for c in conds])
    ax.set(ylim=(0, 1.25), ylabel="F-measure", title="Table 1: F-measure per condition")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return _save(fig, path)


def bench_growth(path: str | os.PathLike, growth: Mapping) -> Path:
    """``pfmf bench``'s detection time against particles and against image size (two
    panels); ``growth``: the bench document's ``growth``."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(8.5, 3.6))
    a.plot([x["particles"] for x in growth["particles"]], [x["ms"] for x in growth["particles"]],
           "o-")
    a.set(xlabel="particles", ylabel="detection query, ms", title="against particle count")
    px = [x["width"] * x["height"] / 1e6 for x in growth["image_size"]]
    b.plot(px, [x["ms"] for x in growth["image_size"]], "o-", color="tab:red")
    for x, row in zip(px, growth["image_size"], strict=True):
        b.annotate(f"{row['width']}x{row['height']}", (x, row["ms"]), fontsize=7)
    b.set(xlabel="megapixels", ylabel="detection query, ms", title="against image size")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def follow_figure(
    path: str | os.PathLike,
    *,
    t: Sequence[float],
    light_level: Sequence[float],
    errors: Mapping[str, Sequence[float]],
    centred_deg: float,
    title: str,
) -> Path:
    """A follow episode: each head's angular error of the true target (degrees, log scale)
    against time, the centred limit dotted, the light level dashed on the right axis."""
    t = np.asarray(t, float)
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for name, e in errors.items():
        ax.plot(t, np.maximum(np.asarray(e, float), 0.05), color=COLOURS.get(name),
                label=LABELS.get(name, name), lw=2.0 if name == "proposed" else 1.2,
                ls="--" if name in ("oracle", "still") else "-")
    ax.axhline(centred_deg, color="k", lw=0.6, ls=":")
    ax.set(yscale="log", xlabel="time, s", ylabel="angle to target, deg", title=title)
    ax2 = ax.twinx()
    ax2.plot(t, np.asarray(light_level, float), "k--", lw=1.0, label="light level")
    ax2.set(ylim=(-0.03, 1.3), ylabel="light level")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=7, ncol=4)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)
