"""SceneSpec: exact JSON round trip and errors that name the field or list valid names."""

import json

import pytest
from pfmf.scenes.conditions import CONDITIONS
from pfmf.scenes.spec import SceneSpec, TargetPose, load_spec, save_spec

from pfmf.errors import FileFormatError, InputError, UnknownNameError


def _lighting():
    lamp = {"name": "ceiling_lamp_a", "intensity": 1.0, "rgb": [0.5, 0.5, 0.5]}
    return {c: {"name": c, "ambient": [0.1] * 3, "headlight": [0.1] * 3, "lamps": [lamp]}
            for c in CONDITIONS}


def _spec():
    return SceneSpec(seed=3, index=7, viewpoint="table_from_east",
                     targets=(TargetPose("ball", 1, (0.1, 0.2, 0.5), (1.0, 0.0, 0.0, 0.0)),
                              TargetPose("book", 2, (-0.3, 0.1, 0.46), (0.5, 0.5, 0.5, 0.5))),
                     lighting=_lighting())


def test_round_trip_through_file_is_exact(tmp_path):
    s = _spec()
    save_spec(tmp_path / "spec.json", s)
    back = load_spec(tmp_path / "spec.json")
    assert back == s
    assert json.dumps(back.to_dict(), sort_keys=True) == json.dumps(s.to_dict(), sort_keys=True)


@pytest.mark.parametrize("field", ["version", "seed", "index", "viewpoint", "targets", "clutter", "lighting"])
def test_missing_top_level_field_is_named(tmp_path, field):
    d = _spec().to_dict()
    del d[field]
    (tmp_path / "spec.json").write_text(json.dumps(d))
    with pytest.raises(FileFormatError, match=field) as e:
        load_spec(tmp_path / "spec.json")
    assert "spec.json" in str(e.value)


@pytest.mark.parametrize("field", ["name", "instance", "pos", "quat"])
def test_missing_target_field_is_named(field):
    d = _spec().to_dict()
    del d["targets"][1][field]
    with pytest.raises(FileFormatError, match=rf"targets\[1\]\.{field}"):
        SceneSpec.from_dict(d)


@pytest.mark.parametrize("condition", CONDITIONS)
def test_missing_condition_lighting_is_named(condition):
    d = _spec().to_dict()
    del d["lighting"][condition]
    with pytest.raises(FileFormatError, match=f"lighting.{condition}"):
        SceneSpec.from_dict(d)


def test_unknown_names_list_valid_ones():
    d = _spec().to_dict()
    d["targets"][0]["name"] = "banana"
    with pytest.raises(UnknownNameError, match="yellow_plush"):
        SceneSpec.from_dict(d)
    d = _spec().to_dict()
    d["viewpoint"] = "garage"
    with pytest.raises(UnknownNameError, match="sofa_close"):
        SceneSpec.from_dict(d)
    d = _spec().to_dict()
    d["lighting"]["sunset"] = d["lighting"]["normal"]
    with pytest.raises(UnknownNameError, match="different_colour"):
        SceneSpec.from_dict(d)


def test_duplicate_instances_rejected():
    with pytest.raises(InputError, match="unique"):
        SceneSpec(seed=0, index=0, viewpoint="table_close", lighting=_lighting(),
                  targets=(TargetPose("ball", 1, (0, 0, 0), (1, 0, 0, 0)),
                           TargetPose("book", 1, (0, 0, 0), (1, 0, 0, 0))))


def test_malformed_pose_named():
    d = _spec().to_dict()
    d["targets"][0]["pos"] = [0.0, 1.0]
    with pytest.raises(FileFormatError, match="targets"):
        SceneSpec.from_dict(d)
