"""The configuration's sections, the presets and changes by dotted name."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import pytest
from pfmf.detector.config import (
    PRESETS,
    DetectorConfig,
    TrackerConfig,
    override_names,
    preset,
    with_overrides,
)

from pfmf.errors import InputError, UnknownNameError

#: each ablation and the one field it changes from ``proposed``
ABLATIONS = {
    "colour_only": ("likelihood", "features", ("colour",)),
    "texture_only": ("likelihood", "features", ("texture",)),
    "depth_only": ("likelihood", "features", ("depth",)),
    "fixed_weights": ("likelihood", "adaptive_weights", False),
    "no_parts": ("windows", "use_parts", False),
    "fixed_scale": ("windows", "depth_window", False),
    "no_white_balance": ("frame", "white_balance", False),
    "no_colour_smoothing": ("frame", "colour_smooth_px", 0.0),
}


def _differences(a: DetectorConfig, b: DetectorConfig) -> list[tuple[str, str]]:
    return [(s.name, f.name) for s in dataclasses.fields(DetectorConfig)
            for f in dataclasses.fields(getattr(a, s.name))
            if getattr(getattr(a, s.name), f.name) != getattr(getattr(b, s.name), f.name)]


def test_presets_are_proposed_its_ablations_and_extended():
    extended = ["extended", "extended_no_grey", "extended_no_colour", "extended_no_shape",
                "extended_no_light", "extended_normal_light", "extended_no_proposals"]
    assert list(PRESETS) == ["proposed", *ABLATIONS, *extended]
    assert PRESETS["proposed"] == DetectorConfig()
    tracking = {("tracker", "diffusion_px"), ("tracker", "still_share"),
                ("tracker", "shape_search")}
    for name in extended:  # proposed's filter with its verifier on and its loop's motion
        diffs = set(_differences(PRESETS["proposed"], PRESETS[name]))
        assert ("verifier", "enabled") in diffs <= {("verifier", "enabled"),
                                                    ("verifier", "name"),
                                                    ("verifier", "proposals"), *tracking}
        assert tracking <= diffs
        assert PRESETS[name].verifier.name == (
            "extended" if name == "extended_no_proposals" else name)
        assert PRESETS[name].tracker.diffusion_px == 20.0
        assert PRESETS[name].tracker.still_share == 0.5 and PRESETS[name].tracker.shape_search
    # the proposals are on for all but their own ablation, which keeps the full verifier
    assert all(PRESETS[n].verifier.proposals for n in extended if n != "extended_no_proposals")
    assert _differences(PRESETS["extended"], PRESETS["extended_no_proposals"]) == [
        ("verifier", "proposals")]


@pytest.mark.parametrize("name", sorted(ABLATIONS))
def test_every_ablation_changes_one_field(name):
    section, field, value = ABLATIONS[name]
    assert _differences(PRESETS["proposed"], PRESETS[name]) == [(section, field)]
    assert getattr(getattr(preset(name), section), field) == value


def test_every_section_is_frozen():
    cfg = preset("proposed")
    for s in dataclasses.fields(DetectorConfig):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(getattr(cfg, s.name), dataclasses.fields(getattr(cfg, s.name))[0].name, 0)


def test_override_names_are_every_section_field():
    names = override_names()
    assert len(names) == len(set(names)) == sum(
        len(dataclasses.fields(getattr(DetectorConfig(), s.name)))
        for s in dataclasses.fields(DetectorConfig))
    assert "tracker.roi_margin" in names and "particles.n_particles" in names


def test_with_overrides_changes_the_named_fields_only():
    base = preset("proposed")
    got = with_overrides(base, {"tracker.roi_margin": 1.0, "candidates.min_score": 0.6,
                                "tracker.n_particles": 50})
    assert got.tracker.roi_margin == 1.0 and got.tracker.n_particles == 50
    assert got.candidates.min_score == 0.6
    assert _differences(base, got) == [("candidates", "min_score"),
                                       ("tracker", "n_particles"), ("tracker", "roi_margin")]
    assert got.particles is base.particles  # untouched sections are shared, not copied
    assert with_overrides(base, {}) == base


@pytest.mark.parametrize("name", ["roi_margin", "tracker_roi_margin", "tracker.nope",
                                  "tracker.roi_margin.x", "nope.roi_margin"])
def test_unknown_override_name_lists_the_valid_ones(name):
    with pytest.raises(UnknownNameError, match="tracker.roi_margin") as e:
        with_overrides(preset("proposed"), {name: 1.0})
    assert e.value.valid == sorted(override_names())


def test_bad_values_are_refused_by_their_section():
    with pytest.raises(InputError, match="tracker.online_rate"):
        with_overrides(preset("proposed"), {"tracker.online_rate": 2.0})
    with pytest.raises(InputError, match="map_first_iteration"):
        with_overrides(preset("proposed"), {"particles.n_iterations": 1})
    with pytest.raises(InputError, match="TrackerConfig"):
        DetectorConfig(tracker={"n_particles": 10})
    assert DetectorConfig(tracker=TrackerConfig(n_particles=10)).tracker.n_particles == 10


def test_diagnostics_set_takes_dotted_names():
    path = Path(__file__).resolve().parents[2] / "studies" / "detection_diagnostics.py"
    spec = importlib.util.spec_from_file_location("detection_diagnostics", path)
    dd = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(dd)
    got = dd.parse_overrides(["likelihood.lambda_depth=16", "likelihood.features=[\"colour\"]"])
    assert got == {"likelihood.lambda_depth": 16, "likelihood.features": ("colour",)}
    assert dd.config_of("proposed", got).likelihood.lambdas["depth"] == 16
    with pytest.raises(SystemExit, match="valid configuration fields: .*tracker.roi_margin"):
        dd.parse_overrides(["lambda_depth=16"])
