"""``pfmf scenes``: bad input, determinism, resume of a half-written set, COCO export."""

import json
import shutil

import numpy as np
import pytest
from pfmf.experiments.cli import main


@pytest.mark.parametrize("argv,needle", [
    (["--count", "-1"], "--count must be >= 1"),
    (["--count", "0"], "--count must be >= 1"),
    (["--count", "1", "--objects", "banana"], "yellow_plush"),
    (["--count", "1", "--viewpoints", "garage"], "table_from_east"),
    (["--count", "1", "--conditions", "sunset"], "different_colour"),
    (["--count", "1", "--quality", "ultra"], "fast"),
    (["--count", "1", "--workers", "0"], "--workers"),
])
def test_bad_input_is_named(tmp_path, capsys, argv, needle):
    rc = main(["scenes", "--out", str(tmp_path / "set"), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err, err
    assert not (tmp_path / "set" / "normal").exists()


def _run(out, *extra, seed=0, count=2):
    rc = main(["scenes", "--count", str(count), "--seed", str(seed), "--out", str(out),
               "--no-progress", *extra])
    assert rc == 0


def _bytes(out, name):
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob(name))}


@pytest.mark.slow
def test_set_is_deterministic_resumable_and_exported(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    _run(a, count=3)
    from pfmf.scenes.conditions import CONDITIONS

    for cond in CONDITIONS:
        for i in range(3):
            d = a / cond / f"{i:03d}"
            for f in ("colour.png", "depth.png", "segmentation.png", "frame.json", "scene.xml",
                      "gt.json", "spec.json", ".complete"):
                assert (d / f).is_file(), d / f
    # the conditions look as they should: dark is dark (mean grey <= 12), the cast shifts
    import cv2

    for i in range(3):
        grey = {c: cv2.imread(str(a / c / f"{i:03d}" / "colour.png")).mean() for c in CONDITIONS}
        assert grey["dark"] <= 12.0 < grey["normal"]
        seg = {c: (a / c / f"{i:03d}" / "segmentation.png").read_bytes() for c in CONDITIONS}
        assert len(set(seg.values())) == 1  # same placement in every condition
    index = json.loads((a / "index.json").read_text())
    assert index["complete"] and index["count"] == 3 and len(index["scenes"]) == 3
    gt_a, spec_a = _bytes(a, "gt.json"), _bytes(a, "spec.json")
    assert len(gt_a) == 9

    # a half-written copy: one scene lost its marker and a file, another its directory
    shutil.copytree(a, b)
    (b / "dark" / "001" / ".complete").unlink()
    (b / "dark" / "001" / "gt.json").unlink()
    shutil.rmtree(b / "normal" / "002")
    before = (b / "normal" / "000" / "colour.png").stat().st_mtime_ns
    _run(b, count=3)
    assert _bytes(b, "gt.json") == gt_a and _bytes(b, "spec.json") == spec_a
    assert (b / "normal" / "000" / "colour.png").stat().st_mtime_ns == before  # not redone
    assert (b / "dark" / "001" / "gt.json").is_file()

    # same seed elsewhere, two workers: byte-identical ground truth, specs and export
    _run(c, "--workers", "2", count=3)
    assert (c / "annotations.json").read_bytes() == (a / "annotations.json").read_bytes()
    assert _bytes(c, "gt.json") == gt_a and _bytes(c, "spec.json") == spec_a
    d = tmp_path / "d"
    _run(d, seed=1, count=3)
    assert _bytes(d, "spec.json") != spec_a

    # resuming with another seed is refused
    assert main(["scenes", "--count", "3", "--seed", "9", "--out", str(a), "--no-progress"]) == 2

    # COCO export agrees with the gt files and the segmentation
    from pfmf.scenes.groundtruth import rle_decode

    from pfmf.fileio import read_png

    coco = json.loads((a / "annotations.json").read_text())
    assert len(coco["images"]) == 9 and len(coco["categories"]) == 18
    n_visible = sum(1 for blob in gt_a.values() for o in json.loads(blob)["objects"]
                    if o["visible_pixels"] > 0)
    assert len(coco["annotations"]) == n_visible
    img = {im["id"]: im for im in coco["images"]}
    for ann in coco["annotations"]:
        seg = read_png(a / img[ann["image_id"]]["file_name"].replace("colour.png", "segmentation.png"))
        mask = rle_decode(ann["segmentation"])
        assert np.array_equal(mask, seg == ann["instance"])
        assert ann["area"] == mask.sum()
