"""Ground truth of a scene from its segmentation: each target's visible-pixel box, its
visible fraction and whether it is ``difficult``; and the COCO-style export of a set.

Pure numpy. The visible fraction is the number of the target's pixels in the scene's
segmentation over the number it covers when rendered alone from the same camera
(``sim.capture.alone_pixel_counts``), so it measures occlusion by the room and by the
other targets.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from pfmf.errors import InputError

MIN_VISIBLE_FRACTION = 0.3
"""Targets less visible than this are ``difficult``."""

MIN_BOX_PX = 20
"""Targets whose visible box is narrower or lower than this (pixels) are ``difficult``."""


def instance_boxes(segmentation: np.ndarray, ids: Iterable[int]) -> dict[int, tuple[list[int], int]]:
    """Instance id -> (box [x, y, w, h] of its pixels, pixel count) in an (H, W) id image;
    ids with no pixel get ([0, 0, 0, 0], 0). Box corners are inclusive pixel indices,
    so one pixel gives w = h = 1."""
    seg = np.asarray(segmentation)
    if seg.ndim != 2:
        raise InputError(f"segmentation must be (H, W), got shape {seg.shape}")
    out = {}
    for i in ids:
        m = seg == int(i)
        rows = np.flatnonzero(m.any(axis=1))
        if rows.size == 0:
            out[int(i)] = ([0, 0, 0, 0], 0)
            continue
        cols = np.flatnonzero(m.any(axis=0))
        out[int(i)] = ([int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1),
                        int(rows[-1] - rows[0] + 1)], int(m.sum()))
    return out


def scene_objects(segmentation: np.ndarray, instances: Mapping[int, str],
                  alone_pixels: Mapping[int, int], *,
                  min_fraction: float = MIN_VISIBLE_FRACTION,
                  min_box_px: int = MIN_BOX_PX) -> list[dict]:
    """The ``objects`` of gt.json: for every target instance (ascending id) ``{"name",
    "instance", "box": [x, y, w, h], "visible_pixels", "visible_fraction", "difficult",
    "truncated"}``. ``alone_pixels``: instance id -> its pixel count when rendered alone
    (from the same camera, so the image border cuts both alike: ``truncated`` says the
    box touches the border)."""
    boxes = instance_boxes(segmentation, sorted(instances))
    H, W = np.asarray(segmentation).shape
    out = []
    for i in sorted(instances):
        box, n = boxes[i]
        alone = int(alone_pixels.get(i, 0))
        frac = 0.0 if alone <= 0 else min(1.0, n / alone)
        difficult = frac < min_fraction or min(box[2], box[3]) < min_box_px
        x, y, w, h = box
        truncated = n > 0 and (x == 0 or y == 0 or x + w == W or y + h == H)
        out.append({"name": instances[i], "instance": int(i), "box": box,
                    "visible_pixels": n, "visible_fraction": round(frac, 4),
                    "difficult": bool(difficult), "truncated": bool(truncated)})
    return out


def rle_encode(mask: np.ndarray) -> dict:
    """COCO uncompressed RLE of an (H, W) bool mask: ``{"size": [H, W], "counts": [...]}``,
    run lengths in column-major order starting with a run of zeros."""
    m = np.asarray(mask, bool)
    flat = m.T.reshape(-1).astype(np.int8)
    change = np.flatnonzero(np.diff(flat)) + 1
    edges = np.concatenate([[0], change, [flat.size]])
    counts = np.diff(edges).tolist()
    if flat.size and flat[0]:
        counts = [0, *counts]
    return {"size": [int(m.shape[0]), int(m.shape[1])], "counts": [int(c) for c in counts]}


def rle_decode(rle: Mapping) -> np.ndarray:
    """The (H, W) bool mask of an uncompressed COCO RLE (inverse of ``rle_encode``)."""
    h, w = (int(v) for v in rle["size"])
    counts = np.asarray(rle["counts"], np.int64)
    values = np.arange(counts.size) % 2 == 1
    flat = np.repeat(values, counts)
    if flat.size != h * w:
        raise InputError(f"RLE counts sum to {flat.size}, expected {h * w}")
    return flat.reshape(w, h).T


def coco_export(scenes: Iterable[Mapping], categories: Iterable[str]) -> dict:
    """COCO-style ground truth of a scene set.

    ``scenes``: per rendered scene ``{"file_name", "width", "height", "condition",
    "index", "objects" (gt.json objects), "masks"?: instance id -> RLE}``; ``categories``:
    the object names (category id = position + 1). Difficult objects are kept with
    ``iscrowd = 0`` and ``"difficult": true`` (scorers usually ignore them); invisible
    ones (no pixel) are left out."""
    cats = list(categories)
    cat_id = {n: k + 1 for k, n in enumerate(cats)}
    images, anns = [], []
    for img_id, s in enumerate(scenes, start=1):
        images.append({"id": img_id, "file_name": s["file_name"], "width": int(s["width"]),
                       "height": int(s["height"]), "condition": s["condition"],
                       "scene_index": int(s["index"])})
        masks = s.get("masks", {})
        for o in s["objects"]:
            if o["visible_pixels"] <= 0:
                continue
            if o["name"] not in cat_id:
                raise InputError(f"object {o['name']!r} is not a category; valid: {', '.join(cats)}")
            ann = {"id": len(anns) + 1, "image_id": img_id, "category_id": cat_id[o["name"]],
                   "bbox": [float(v) for v in o["box"]], "area": float(o["visible_pixels"]),
                   "iscrowd": 0, "difficult": bool(o["difficult"]),
                   "visible_fraction": float(o["visible_fraction"]),
                   "truncated": bool(o.get("truncated", False)),
                   "instance": int(o["instance"])}
            if int(o["instance"]) in masks:
                ann["segmentation"] = masks[int(o["instance"])]
            anns.append(ann)
    return {"info": {"description": "pfmf synthesised living-room scenes"},
            "images": images, "annotations": anns,
            "categories": [{"id": cat_id[n], "name": n, "supercategory": "object"}
                           for n in cats]}
