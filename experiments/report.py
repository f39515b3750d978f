"""Markdown of the experiments: Table 1 beside the paper's, sweep summaries, the demo report.

Pure text from the JSON documents the experiments write; no experiment is run here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from pfmf.fileio import read_json

#: the paper's Table 1 (Attamimi et al. 2018): previous method = colour only
PAPER_TABLE1: dict = {
    "normal": {
        "colour_only": {"recall": 0.825, "precision": 0.623, "f_measure": 0.651},
        "proposed": {"recall": 0.863, "precision": 0.825, "f_measure": 0.837},
    },
    "different_colour": {
        "colour_only": {"recall": 0.059, "precision": 0.059, "f_measure": 0.059},
        "proposed": {"recall": 0.775, "precision": 0.488, "f_measure": 0.552},
    },
    "dark": {
        "colour_only": {"recall": 0.0, "precision": 0.0, "f_measure": 0.0},
        "proposed": {"recall": 0.605, "precision": 0.483, "f_measure": 0.516},
    },
}
METRICS = ("recall", "precision", "f_measure")
METHOD_LABEL = {"proposed": "proposed", "colour_only": "colour only (previous)",
                "extended": "extended (ours)"}


CONDITION_ORDER = ("normal", "different_colour", "dark")
TRACKER_ORDER = ("proposed", "colour_only", "camshift", "mil", "csrt", "kcf")


def ordered(mapping: Mapping, order: Sequence[str] = CONDITION_ORDER) -> list:
    """The keys of ``mapping`` in ``order`` first, then the rest sorted (JSON files sort
    their keys)."""
    return [k for k in order if k in mapping] + sorted(k for k in mapping if k not in order)


def lights_in_order(conditions) -> list[str]:
    """``conditions`` with normal light first, the others by name (as reports list them)."""
    return sorted(conditions, key=lambda c: (c != "normal", c))


def _f(v: object) -> str:
    return "-" if v is None else f"{float(v):.3f}"


def _cond(c: str) -> str:
    return c.replace("_", " ")


def _per_condition(per_cond: Mapping[str, int]) -> str:
    return ", ".join(f"{per_cond[c]} {_cond(c)}" for c in ordered(per_cond))


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A Markdown table; cells are str()-ed."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def cells_table(conditions: Mapping[str, Mapping[str, Mapping]], methods: Sequence[str],
                paper: Mapping | None = None) -> str:
    """Rows condition x method: recall, precision, F (with the paper's beside when given)
    and the counts."""
    header = ["scenes", "method"]
    for m in METRICS:
        header += [m.replace("_", "-"), "paper"] if paper is not None else [m.replace("_", "-")]
    header += ["true detected", "detected", "true regions"]
    rows = []
    for c in ordered(conditions):
        per = conditions[c]
        for m in methods:
            if m not in per:
                continue
            cell = per[m]
            row = [_cond(c), METHOD_LABEL.get(m, m)]
            for k in METRICS:
                row.append(_f(cell[k]))
                if paper is not None:
                    row.append(_f(paper.get(c, {}).get(m, {}).get(k)))
            row += [cell["true_detected"], cell["detected"], cell["true_regions"]]
            rows.append(row)
    return markdown_table(header, rows)


def table1_markdown(doc: Mapping) -> str:
    """table1.md: ours beside the paper's, the centre rule, ablations, per-object F."""
    methods = [m for m in ("colour_only", "proposed", "extended") if m in doc["methods"]]
    methods += list(doc.get("user_detectors", {}))
    per_cond = doc.get("scenes_per_condition", {})
    parts = [
        "# Table 1: detection rate in the three kinds of scenes\n",
        f"{doc['scenes']} scenes ({_per_condition(per_cond)})"
        f" x {len(doc['objects'])} objects x {len(methods)} methods, seed {doc['seed']}. "
        f"Match rule: {doc['match_rule']}. The paper's figures (Attamimi et al. 2018, "
        "Table 1) are beside ours.\n",
        _partial_note(doc),
        _calibration_note(doc) + _user_detectors_note(doc),
        cells_table(doc["conditions"], methods, doc.get("paper", PAPER_TABLE1)),
        "\n## Looser rule: centre of the detection inside the true box\n",
        cells_table(doc["centre_rule"]["conditions"], methods),
    ]
    if doc.get("exclusive"):
        parts += ["\n## One label per region (IoU rule, clashing objects resolved by score)\n",
                  f"Match rule: {doc['exclusive']['match_rule']}.\n",
                  cells_table(doc["exclusive"]["conditions"], methods)]
    abl = doc.get("ablations")
    if abl:
        parts += ["\n## Ablations (IoU rule; `proposed` with one thing changed, `extended_*` with "
                  "a verifier trained without one cue or in normal light only)\n",
                  ablation_table(doc, abl)]
    if doc.get("sizes"):
        parts += ["\n## By apparent size (IoU rule)\n", size_table(doc["sizes"], methods)]
    if doc.get("per_object") and "proposed" in methods:
        parts += ["\n## F-measure per object (IoU rule)\n", per_object_table(doc)]
    return "\n".join(parts)


def size_table(sizes: Mapping, methods: Sequence[str]) -> str:
    """Rows condition x method: F (recall / precision) and true regions per size range."""
    ranges = sorted(sizes["ranges"], key=lambda k: sizes["ranges"][k][0])  # small first

    def edge(v: float | None) -> str:  # a square edge as side^2 (COCO's 32^2, 96^2)
        if v is None:
            return "inf"
        side = math.isqrt(int(v))
        return f"{side}^2" if v and side * side == v else f"{v:g}"

    header = ["scenes", "method"] + [
        f"{k} [{edge(sizes['ranges'][k][0])}, {edge(sizes['ranges'][k][1])}) px: "
        "F (R / P), true regions" for k in ranges]
    rows = []
    for c in ordered(sizes["conditions"]):
        per = sizes["conditions"][c]
        for m in methods:
            if m not in per:
                continue
            rows.append([_cond(c), METHOD_LABEL.get(m, m)] + [
                f"{per[m][k]['f_measure']:.3f} ({per[m][k]['recall']:.2f} / "
                f"{per[m][k]['precision']:.2f}), {per[m][k]['true_regions']}" for k in ranges])
    return (f"Match rule: {sizes['match_rule']}.\n\n" + markdown_table(header, rows))


def _user_detectors_note(doc: Mapping) -> str:
    """The user detectors of the run (docs/plugins.md), when it has any."""
    users = doc.get("user_detectors")
    if not users:
        return ""
    return ("\nUser detectors (docs/plugins.md), scored like the built-in methods, without "
            "calibrated thresholds or room check: "
            + ", ".join((f"`{p}`" if n == p else f"{n} = `{p}`") for n, p in users.items()) + ".\n")


def _calibration_note(doc: Mapping) -> str:
    """Which methods ran with per-object thresholds from the database's calibration."""
    cal = doc.get("calibration")
    if cal is None:
        return ""
    done = {m: c for m, c in cal.items() if c}
    if not done:
        return ("Score threshold: `min_score` for every object (the database holds no "
                "calibration).\n")
    c0 = next(iter(done.values()))
    rest = [m for m, c in cal.items() if not c]
    text = (f"Score thresholds: per object, learnt by the calibration step of the learning "
            f"phase (quantile {c0['quantile']:g} of each object's best score in the "
            f"{c0['scenes']} normal-light calibration scenes without it, seed {c0['seed']}; "
            f"never below `min_score`) for {', '.join(done)}.")
    borrowed = {m: c["calibration_of"] for m, c in done.items() if c.get("calibration_of")}
    if borrowed:
        text += " " + "; ".join(f"{m} runs with {o}'s thresholds and room banks, then its "
                                "verifier" for m, o in borrowed.items()) + "."
    if rest:
        text += f" Without calibration (`min_score` for every object): {', '.join(rest)}."
    banks = {m: sum(c.get("room_windows", {}).values()) for m, c in done.items()
             if c.get("room_min_score") is not None}
    if banks:
        first = done[next(iter(banks))]
        lights = lights_in_order(first.get("room_windows_by_light", {}))  # JSON sorts keys
        lit = "" if not lights else f", rendered in {lights[0]} light" if len(lights) == 1 \
            else f", rendered in {', '.join(lights[:-1])} and {lights[-1]} light"
        text += (" Room check: a detection is dropped when a window of its object's room bank "
                 f"(its candidates on the room in the calibration scenes{lit}, "
                 f"scores down to {first['room_min_score']:g}) fits its box better "
                 "than its model; windows per method: "
                 + ", ".join(f"{m} {n}" for m, n in sorted(banks.items())) + ".")
    return text + "\n"


def _partial_note(doc: Mapping) -> str:
    p = doc.get("partial")
    if not p:
        return ""
    return (f"**Partial run:** {p['scenes_scored']} of the set's {p['scenes_in_set']} scenes "
            "have every query done and are scored here.\n")


def ablation_table(doc: Mapping, abl: Mapping) -> str:
    """F-measure (recall / precision) per condition of each ablation beside proposed."""
    conds = ordered(doc["conditions"])
    names = [m for m in ("proposed", "colour_only", "extended") if m in doc["methods"]] + list(
        abl["methods"])
    rows = []
    for m in names:
        src = doc["conditions"] if m in doc["methods"] else abl["conditions"]
        row = [METHOD_LABEL.get(m, m)]
        for c in conds:
            cell = src.get(c, {}).get(m)
            row.append("-" if cell is None else
                       f"{cell['f_measure']:.3f} ({cell['recall']:.2f} / {cell['precision']:.2f})")
        rows.append(row)
    return markdown_table(["method"] + [f"{_cond(c)}: F (R / P)" for c in conds], rows)


def per_object_table(doc: Mapping) -> str:
    conds = ordered(doc["per_object"])
    methods = [m for m in ("proposed", "colour_only", "extended") if m in doc["methods"]]
    methods += list(doc.get("user_detectors", {}))
    header = ["object"] + [f"{_cond(c)} {METHOD_LABEL.get(m, m).split(' ')[0]}"
                           for c in conds for m in methods]
    rows = []
    for o in doc["objects"]:
        row = [o]
        for c in conds:
            for m in methods:
                cell = doc["per_object"][c].get(m, {}).get(o)
                row.append("-" if cell is None or cell["true_regions"] == 0 and
                           cell["detected"] == 0 else _f(cell["f_measure"]))
        rows.append(row)
    cal = doc.get("calibration") or {}
    calibrated = [m for m in methods if cal.get(m)]
    if calibrated:  # the score threshold each object was held to, per method
        header += [f"threshold {METHOD_LABEL.get(m, m).split(' ')[0]}" for m in calibrated]
        for o, row in zip(doc["objects"], rows, strict=True):
            row += [f"{cal[m]['thresholds'].get(o, float('nan')):.3f}" for m in calibrated]
    return markdown_table(header, rows)


def _frames_note(w: Mapping) -> str:
    if "end_frames" not in w:
        return ""
    how = "held at the end lighting" if w.get("end_held") else "the last tenth"
    return f" (mean of frames {w['end_frames']}, {how})"


def sweep_markdown(doc: Mapping) -> str:
    """Summary of one sweep: success rate and AUC per tracker, whole sweep and dark half."""
    s = doc["summary"]
    rows = []
    for name in ordered(s["trackers"], TRACKER_ORDER):
        v = s["trackers"][name]
        rows.append([METHOD_LABEL.get(name, name), _f(v["all"]["success_rate"]),
                     _f(v["all"]["auc"]), _f(v["dark_half"]["success_rate"]),
                     _f(v["dark_half"]["auc"])])
    w = s.get("weights", {})
    lines = [
        f"Object `{doc['object']}`, {len(doc['frames'])} frames, lighting "
        f"{doc['from']} -> {doc['to']}, motion: {doc['motion']}"
        + (f"; the last {doc['hold']} frames held at {doc['to']}" if doc.get("hold") else "")
        + ".\n",
        markdown_table(["tracker", "success (all)", "AUC (all)", "success (dark half)",
                        "AUC (dark half)"], rows),
    ]
    if w:
        lines.append(
            f"\nWeights: colour {w['colour_start']:.2f} at the start -> {w['colour_end']:.2f} "
            f"at the end{_frames_note(w)} (ratio {w['colour_ratio']:.2f}); depth min "
            f"{w['depth_min']:.2f}; "
            f"texture {w['texture_start']:.2f} -> {w['texture_end']:.2f}.\n")
    if "ahead_of_every_peer_dark_half" in s:
        behind = s.get("not_ahead_dark_half", [])
        verdict = ("ahead of every peer" if s["ahead_of_every_peer_dark_half"] else
                   "not ahead of " + ", ".join(METHOD_LABEL.get(n, n) for n in behind))
        lines.append(f"\nDark half: {METHOD_LABEL.get(doc['tracker'], doc['tracker'])} is "
                     f"{verdict} (higher success rate, or the same and a higher AUC).\n")
    if s.get("skipped"):
        lines.append("\n" + "\n".join(f"- {n}" for n in s["skipped"]) + "\n")
    if doc.get("plugins"):
        lines.append("\nUser trackers (docs/plugins.md): " + ", ".join(
            (f"`{p}`" if n == p else f"{n} = `{p}`") for n, p in doc["plugins"].items()) + ".\n")
    return "\n".join(lines)


def demo_report(out, *, timings: Mapping[str, float], rrd: str,
                follow_heads: Sequence[str] | None = None) -> str:
    """DIR/report.md of the demo from DIR/table1/table1.json, DIR/sweep/sweep.json and
    DIR/follow/follow.json (its heads in the order ``follow_heads``, the order of the follow
    run); images linked relative to DIR."""
    out = Path(out)
    t1 = read_json(out / "table1" / "table1.json", required=("conditions", "methods"))
    sw = read_json(out / "sweep" / "sweep.json", required=("frames", "summary"))
    fo = read_json(out / "follow" / "follow.json", required=("episode", "runs"))
    methods = [m for m in ("colour_only", "proposed", "extended") if m in t1["methods"]]
    per_cond = t1.get("scenes_per_condition", {})
    total = sum(timings.values())
    parts = [
        "# pfmf demo report\n",
        f"Seed {t1['seed']}. Everything below was made by `pfmf demo` in {total:.0f} s "
        f"({', '.join(f'{k} {v:.0f} s' for k, v in timings.items())}). The rerun recording "
        f"of the sweep is `{rrd}` (`pfmf view {rrd}`), that of the follow episode "
        "`follow/follow.rrd`.\n",
        "## Detection: Table 1 on a small scene set\n",
        f"{t1['scenes']} scenes ({_per_condition(per_cond)}) "
        f"x {len(t1['objects'])} objects x {len(methods)} methods. {t1['match_rule']}. "
        "With so few scenes the figures are rough; `pfmf table1` on `pfmf scenes --count "
        "100` is the full protocol.\n",
        _calibration_note(t1),
        cells_table(t1["conditions"], methods, t1.get("paper", PAPER_TABLE1)),
        "\nLooser rule (centre of the detection inside the true box):\n",
        cells_table(t1["centre_rule"]["conditions"], methods),
        *(["\nBy apparent size (IoU rule):\n",
           size_table(t1["sizes"], methods)] if t1.get("sizes") else []),
        "\n![F-measure per condition](table1/table1_f.png)\n",
        " ".join(f"![PR {c}](table1/pr_{c}.png)" for c in ordered(t1["conditions"])) + "\n",
        "\n## Tracking: lighting sweep with peer trackers\n",
        sweep_markdown(sw),
        "\n![sweep](sweep/sweep.png)\n\n![success plot](sweep/success.png)\n",
        "\n## Closed loop: a robot head follows the carried target\n",
        follow_section(fo, follow_heads),
        "\n## Files\n",
        "- `scenes/`: the scene set (`index.json`, `<condition>/<NNN>/`)\n"
        "- `db.npz`: the object database of the learning phase\n"
        "- `table1/`: `table1.json`, `table1.md`, `detections.jsonl`, `pr_curves.json`, PNGs\n"
        "- `sweep/`: `sweep.json`, `sweep.md`, `sweep.png`, `success.png`\n"
        "- `follow/`: `follow.json`, `follow.md`, `follow.png`, `success.png`, `contact.png`, "
        "`follow.rrd` (rerun recording of the episode, every head; its Follow tab)\n"
        f"- `{Path(rrd).name}`: rerun recording of the sweep\n",
    ]
    return "\n".join(parts)


def follow_section(doc: Mapping, heads: Sequence[str] | None = None) -> str:
    """The demo's follow episode (``pfmf follow``'s follow.json): per head, the share of ticks
    in view and centred, the mean pan and tilt error; the angle-error plot and the contact
    sheet linked (relative to DIR). ``heads``: the run's order (its first head's frames
    are the contact sheet); follow.json's keys are sorted."""
    ep = doc["episode"]
    order = ordered(doc["runs"], tuple(heads) if heads else TRACKER_ORDER + ("oracle", "still"))
    rows = []
    for name in order:
        s = doc["runs"][name]["summary"]
        until = "-" if s["ticks_until_lost"] is None else s["ticks_until_lost"]
        rows.append([METHOD_LABEL.get(name, name), f"{s['in_view']:.2f}", f"{s['centred']:.2f}",
                     f"{s['pan_error_deg']:.1f}", f"{s['tilt_error_deg']:.1f}", until])
    sheet = (f"contact sheet, {METHOD_LABEL.get(heads[0], heads[0])}" if heads
             else "contact sheet, the first head")
    return (f"`pfmf follow`: {ep['object']} carried across the room ({ep['motion']}) while "
            f"the light fades to dark ({ep['light']}), {ep['ticks']} ticks of {ep['tick_s']} s; "
            "each head drives its own run of the same episode (same seed, motion and light); "
            "the oracle is the servo fed the true box, a bound. In view: any target pixel in "
            f"the left CCD; centred: within {doc['centred_deg']:g} deg of the optical axis; "
            "errors: mean absolute angle of the true target from the axis; until lost: first "
            "tick of 10 lost in a row (- never). One short episode: a sketch, not a "
            "benchmark (`pfmf follow --sweep` runs every object).\n\n"
            + markdown_table(["head", "in view", "centred", "pan err deg", "tilt err deg",
                              "until lost"], rows)
            + "\n![angle error and light level](follow/follow.png)\n\n"
            f"![{sheet}](follow/contact.png)\n")
