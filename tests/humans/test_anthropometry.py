"""Tests of posture.humans.anthropometry: presets, bodies, validation, the de Leva table."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from posture.exceptions import (
    InvalidInput,
    UnknownHuman,
)
from posture.humans.anthropometry import (
    Body,
    body,
    mass_from_stature,
    preset,
    preset_names,
    segment_length,
    segment_names,
    segment_parameters,
)

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

DATA = Path(__file__).resolve().parents[2] / "humans" / "anthropometry"


# ---------------------------------------------------------------- presets and bodies


def test_presets_load_and_validate():
    names = preset_names()
    assert set(names) == {f"{s}_p{p}" for s in ("male", "female") for p in (5, 50, 95)}
    raw = tomllib.loads((DATA / "presets.toml").read_text())
    bmi = raw["mass_rule"]["bmi"]
    for name in names:
        b = preset(name)
        assert isinstance(b, Body)
        assert b.name == name
        assert name.startswith(b.sex + "_")
        assert 0.5 < b.stature < 2.5 and 10 < b.mass < 300
        # Preset masses are the BMI rule rounded to 0.1 kg, not measured percentiles.
        assert b.mass == pytest.approx(bmi[b.sex] * b.stature**2, abs=0.05)
        assert b.mass == pytest.approx(mass_from_stature(b.stature, b.sex), abs=0.05)
    for sex in ("male", "female"):
        p5, p50, p95 = (preset(f"{sex}_p{p}") for p in (5, 50, 95))
        assert p5.stature < p50.stature < p95.stature
    for p in (5, 50, 95):
        assert preset(f"female_p{p}").stature < preset(f"male_p{p}").stature


def test_presets_file_says_statures_are_unverified_and_masses_a_rule():
    text = (DATA / "presets.toml").read_text().lower()
    assert "unverified" in text and "recalled" in text
    assert "not a measured percentile" in text


def test_unknown_preset_raises_with_valid_names():
    with pytest.raises(UnknownHuman) as info:
        preset("male_p99")
    assert info.value.name == "male_p99"
    assert set(info.value.valid) == set(preset_names())
    assert "male_p99" in str(info.value) and "female_p5" in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"stature": 0.0}, "stature"),
        ({"stature": float("nan")}, "stature"),
        ({"stature": float("inf")}, "stature"),
        ({"stature": -1.7}, "stature"),
        ({"stature": 2.5}, "stature"),
        ({"stature": "1.8"}, "stature"),
        ({"stature": True}, "stature"),
        ({"mass": -70.0}, "mass"),
        ({"mass": float("nan")}, "mass"),
        ({"mass": 10.0}, "mass"),
        ({"mass": 301.0}, "mass"),
        ({"sex": "x"}, "sex"),
        ({"sex": None}, "sex"),
    ],
)
def test_bad_body_values_raise_naming_the_field(kwargs, field):
    values = {"stature": 1.75, "mass": 75.0, "sex": "male"} | kwargs
    with pytest.raises(InvalidInput, match=field):
        Body(**values)
    with pytest.raises(InvalidInput, match=field):
        body(**values)


def test_body_sex_is_normalised_and_bmi():
    b = Body(stature=1.8, mass=81.0, sex=" Female ")
    assert b.sex == "female"
    assert b.bmi == pytest.approx(81.0 / 1.8**2)


def test_body_fills_missing_values():
    assert body(percentile=50, sex="female") == preset("female_p50")
    heavier = body(percentile=95, sex="male", mass=120.0)
    assert heavier.stature == preset("male_p95").stature and heavier.mass == 120.0
    ruled = body(stature=1.8, sex="male")
    assert ruled.mass == pytest.approx(mass_from_stature(1.8, "male"))
    ref = Body(stature=1.787, mass=74.712, sex="male", name="model")
    assert body(reference=ref) is ref
    # With a reference, a missing sex is the reference's.
    assert body(stature=1.7, reference=ref).sex == "male"
    assert body(percentile=5, reference=ref) == preset("male_p5")


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"percentile": 42, "sex": "male"}, "percentile"),
        ({"percentile": float("nan"), "sex": "male"}, "percentile"),
        ({"percentile": 50}, "sex"),
        ({"percentile": 50, "stature": 1.7, "sex": "male"}, "percentile"),
        ({"stature": 1.7}, "sex"),
        ({}, "stature"),
        ({"sex": "female"}, "stature"),
        ({"stature": 0.55, "sex": "female"}, "mass"),  # BMI rule gives < 10 kg
    ],
)
def test_body_bad_combinations_raise(kwargs, field):
    with pytest.raises(InvalidInput, match=field):
        body(**kwargs)


# ----------------------------------------------------------------- de Leva table


def test_deleva_table_is_self_consistent():
    raw = tomllib.loads((DATA / "deleva1996.toml").read_text())
    names = segment_names()
    assert set(names) == {
        "head", "trunk", "upper_trunk", "mid_trunk", "lower_trunk", "upper_arm",
        "forearm", "hand", "thigh", "shank", "foot",
    }  # fmt: skip
    limbs = ("upper_arm", "forearm", "hand", "thigh", "shank", "foot")
    for sex in ("male", "female"):
        stature = raw["reference"][sex]["stature"]
        p = {name: segment_parameters(name, sex) for name in names}
        for name in names:
            row = raw["segments"][name][sex]
            # The rounded ratio column is the length over the subject's stature.
            assert row["length_ratio"] == pytest.approx(row["length"] / stature, abs=5.1e-5)
            assert p[name].length_ratio == pytest.approx(row["length"] / stature, rel=1e-15)
            assert 0 < p[name].com_fraction < 1
            assert all(0 < r < 1 for r in p[name].radii)
        parts = ("upper_trunk", "mid_trunk", "lower_trunk")
        assert sum(p[s].mass_fraction for s in parts) == pytest.approx(
            p["trunk"].mass_fraction, abs=1e-4
        )
        assert sum(p[s].length for s in parts) == pytest.approx(p["trunk"].length, abs=1e-4)
        whole = (
            p["head"].mass_fraction
            + p["trunk"].mass_fraction
            + 2 * sum(p[s].mass_fraction for s in limbs)
        )
        assert whole == pytest.approx(1.0, abs=1.5e-4)


def test_segment_length_uses_the_ratio():
    b = Body(stature=1.6, mass=60.0, sex="female")
    assert segment_length("forearm", b) == pytest.approx(0.2643 / 1.735 * 1.6, rel=1e-12)
    with pytest.raises(InvalidInput, match="elbow"):
        segment_parameters("elbow", "male")
