"""The one-at-a-time study: draws, percentage changes, NS rule, and a known response."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.config.sensitivity import SensitivityConfig
from msk_pipeline.sensitivity.oat import draw_changes, oat_design, oat_table, percent_change
from msk_pipeline.stages.sensitivity import run_sensitivity
from tests.test_sensitivity_toy import make_run, toy_simulate


def test_draws_lie_in_the_thesis_range_with_both_signs():
    d = draw_changes("mass", draws=2000, min_pct=0.1, max_pct=5.0, seed=3)
    mag = np.abs(d)
    assert mag.min() >= 0.1 and mag.max() <= 5.0
    # uniform magnitude: mean 2.55 %, SD 4.9 / sqrt(12) = 1.41 %
    assert mag.mean() == pytest.approx(2.55, abs=0.1) and mag.std() == pytest.approx(1.414, abs=0.07)
    assert (d > 0).mean() == pytest.approx(0.5, abs=0.04)


def test_draws_are_seeded_and_keyed_by_input_name():
    a = draw_changes("mass", draws=5, seed=1)
    assert np.array_equal(a, draw_changes("mass", draws=5, seed=1))
    assert not np.array_equal(a, draw_changes("mass", draws=5, seed=2))
    # adding or reordering inputs leaves the draws of the others unchanged
    X1, _ = oat_design([("mass", 1), ("torus_z", 1)], draws=5, min_pct=0.1, max_pct=5.0, seed=1)
    X2, _ = oat_design([("torus_z", 1), ("extra", 1), ("mass", 1)], draws=5, min_pct=0.1, max_pct=5.0, seed=1)
    np.testing.assert_array_equal(X1[1:6, 0], X2[11:16, 2])
    np.testing.assert_array_equal(X1[6:11, 1], X2[1:6, 0])


def test_percent_change_and_table_statistics_by_hand():
    assert percent_change(np.array([11.0, 0.0]), np.array([10.0, 0.0]))[0] == pytest.approx(10.0)
    assert np.isnan(percent_change(np.array([1.0]), np.array([0.0]))[0])
    y = np.array([[10.0, 0.0, 100.0], [10.2, 0.0, 100.0 + 1e-4], [9.7, 0.0, 100.0 - 1e-4]])
    t = oat_table(y, np.array([-1, 0, 0]), input_names=["p"], output_names=["a", "off", "flat"],
                  output_kinds=["line"] * 3)
    a = t.iloc[0]
    assert a["mean_pct"] == pytest.approx(2.5) and a["sd_pct"] == pytest.approx(np.std([2, 3], ddof=1))
    assert a["mean_signed_pct"] == pytest.approx(-0.5) and a["significant"]
    assert not t.iloc[1]["significant"]                 # inactive line (baseline below min_force_n)
    assert not t.iloc[2]["significant"]                 # changes of 1e-4 % (thousandths): NS
    assert t.iloc[2]["mean_pct"] == pytest.approx(1e-4)


def test_oat_of_the_mass_reproduces_the_drawn_changes(tmp_path):
    # With the toy every force is proportional to the mass (inertia scaled with it), so the
    # percentage change of every active line's peak force equals the drawn change of the mass.
    run = make_run(tmp_path)
    cfg = SensitivityConfig.model_validate({
        "movements": ["abduction", "flexion"], "oat": {"draws": 6, "parameters": [
            {"name": "mass", "targets": ["subject.segment.mass_kg"]},
            {"name": "torus_z", "targets": ["subject.muscles.*.parts.*.lines.*.torus_mm.2"]}]},
        "sobol": {"enabled": False}, "morris": {"enabled": False}, "seed": 7})
    run_sensitivity(run, jobs=1, evaluator=toy_simulate, config=cfg, progress=False, plots=False)
    t = pd.read_csv(run.folder / "sensitivity_oat.csv")
    d = draw_changes("mass", draws=6, min_pct=0.1, max_pct=5.0, seed=7)[:, 0]
    m = t[(t["parameter"] == "mass") & t["significant"]]
    assert set(m["movement"]) == {"abduction", "flexion"} and len(m) == 20
    np.testing.assert_allclose(m["mean_pct"], np.abs(d).mean(), atol=2e-6)
    np.testing.assert_allclose(m["sd_pct"], np.abs(d).std(ddof=1), atol=2e-6)
    np.testing.assert_allclose(m["mean_signed_pct"], d.mean(), atol=2e-6)
    # the toy's scapular part is inactive: NS, as in Table 9.3
    sc = t[t["part"] == "SC"]
    assert len(sc) == 8 and not sc["significant"].any()
    assert list(t.columns[:7]) == ["movement", "line_id", "part", "parameter", "force", "summary", "base_n"]


def test_mean_summary_differs_from_peak(tmp_path):
    run = make_run(tmp_path)
    base = {"oat": {"draws": 2, "parameters": [{"name": "mass", "targets": ["subject.segment.mass_kg"]}]},
            "sobol": {"enabled": False}, "morris": {"enabled": False}, "movements": None}
    out = {}
    for summary in ("peak", "mean"):
        cfg = SensitivityConfig.model_validate({**base, "summary": summary})
        run_sensitivity(run, jobs=1, evaluator=toy_simulate, config=cfg, progress=False, plots=False)
        out[summary] = pd.read_csv(run.folder / "sensitivity_oat.csv")
    ac1 = {k: v[v["line_id"] == "AC1"].iloc[0] for k, v in out.items()}
    assert ac1["mean"]["base_n"] < ac1["peak"]["base_n"]
    assert ac1["mean"]["summary"] == "mean"
    # forces proportional to the mass: the same % change whatever the summary
    assert ac1["mean"]["mean_pct"] == pytest.approx(ac1["peak"]["mean_pct"], abs=1e-5)
