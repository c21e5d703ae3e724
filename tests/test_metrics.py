"""Corridor metrics against analytic cases and a brute-force count."""

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.validation.metrics import aggregate_curves, corridor_metrics, model_curves, summarise, validate_curves
from msk_pipeline.validation.references import validate_corridors

ANG = np.arange(0, 91, 1.0)


def test_curve_inside_and_outside_by_a_known_distance():
    lo, hi = np.sin(np.radians(ANG)) * 10, np.sin(np.radians(ANG)) * 10 + 4
    mid = (lo + hi) / 2
    inside = corridor_metrics(ANG, mid, ANG, lo, hi, mid)
    assert inside["fraction_inside"] == 1.0 and inside["max_excursion"] == 0.0 and inside["rmse_to_mean"] == 0.0
    above = corridor_metrics(ANG, hi + 3.0, ANG, lo, hi, mid)
    assert above["fraction_inside"] == 0.0
    assert above["max_excursion"] == pytest.approx(3.0)
    assert above["rmse_to_mean"] == pytest.approx(5.0)         # 2 (half width) + 3


def test_fraction_inside_equals_a_brute_force_count():
    rng = np.random.default_rng(3)
    ref_angles = np.sort(rng.uniform(0, 90, 40))
    lo = rng.normal(0, 1, 40)
    hi = lo + rng.uniform(0.1, 2, 40)
    model = rng.normal(0.5, 1.2, len(ANG))
    got = corridor_metrics(ANG, model, ref_angles, lo, hi, (lo + hi) / 2)["fraction_inside"]
    count = 0
    for a, l_, h in zip(ref_angles, lo, hi, strict=True):
        k = int(np.floor(a))
        v = model[k] + (model[k + 1] - model[k]) * (a - k)        # linear interpolation by hand
        count += l_ <= v <= h
    assert got == pytest.approx(count / len(ref_angles))


def test_reference_angles_outside_the_model_range_are_ignored():
    m = corridor_metrics([0, 60], [1.0, 1.0], [30, 120], [0, 5], [2, 6], [1, 5.5])
    assert m["n_points"] == 1 and m["fraction_inside"] == 1.0


def test_sign_agreement_and_peak_angle():
    ref = np.where(ANG < 50, 10.0, -10.0)
    same = corridor_metrics(ANG, ref * 0.5, ANG, ref - 1, ref + 1, ref, signed=True)
    flipped = corridor_metrics(ANG, -ref, ANG, ref - 1, ref + 1, ref, signed=True)
    assert same["sign_agreement"] == 1.0 and flipped["sign_agreement"] == 0.0
    bump = corridor_metrics(ANG, -(ANG - 37.0) ** 2, ANG, ref - 1, ref + 1, -(ANG - 61.0) ** 2)
    assert bump["peak_angle_model_deg"] == 37.0 and bump["peak_angle_ref_deg"] == 61.0


def _curves():
    n = len(ANG)
    lengths = pd.DataFrame({"movement": "abduction", "angle_deg": np.tile(ANG, 2),
                            "line_id": ["A1"] * n + ["A2"] * n, "part": "AC",
                            "length_mm": np.concatenate([200 - 0.3 * ANG, 180 - 0.2 * ANG])})
    sim = lengths.drop(columns="length_mm").assign(force_n=np.concatenate([ANG / 3, np.sin(np.radians(ANG)) * 10]))
    return model_curves(lengths=lengths, simulation=sim)


def test_validate_curves_rest_length_and_peak_force():
    refs = validate_corridors(pd.DataFrame([
        dict(source="t", citation="c", movement="abduction", angle_deg=0, part="AC", quantity="rest_length",
             aggregate="part_mean", min=185, max=195, mean=190, units="mm", sign_convention="n/a"),
        dict(source="t", citation="c", movement="abduction", angle_deg=None, part="AC", quantity="peak_force",
             aggregate="part_max", min=None, max=None, mean=30, units="N", sign_convention="n/a"),
        dict(source="t", citation="c", movement="abduction", angle_deg=None, part="AC", quantity="peak_force_angle",
             aggregate="part_max", min=None, max=None, mean=60, units="deg", sign_convention="n/a"),
    ]))
    out = validate_curves(_curves(), refs).set_index("quantity")
    assert out.loc["rest_length", "model_value"] == pytest.approx(190.0)       # mean of 200 and 180
    assert out.loc["rest_length", "verdict"] == "agrees"
    assert out.loc["peak_force", "model_value"] == pytest.approx(30.0)         # A1 at 90 deg
    assert out.loc["peak_force_angle", "model_value"] == 90.0
    assert out.loc["peak_force_angle", "verdict"] == "disagrees"               # 30 deg off


def test_length_rel0_starts_at_one_and_sum_aggregate():
    c = _curves()
    rel = c[c["quantity"] == "length_rel0"]
    assert np.allclose(rel[rel["angle_deg"] == 0]["value"], 1.0)
    s = aggregate_curves(c[c["quantity"] == "force"], "part_sum")
    assert s[s["angle_deg"] == 90]["value"].iloc[0] == pytest.approx(30 + 10)


def test_summary_ranks_agreeing_groups_first():
    t = pd.DataFrame({"source": ["a", "a", "b", "b"], "role": "validation", "quantity": "length",
                      "movement": "abduction", "part": "AC", "verdict": ["disagrees", "disagrees", "agrees", "partly"],
                      "fraction_inside": [0, 0, 1, 0.5], "caveat": ""})
    s = summarise(t)
    assert s["source"].tolist() == ["b", "a"] and s["score"].tolist() == [0.75, 0.0]
