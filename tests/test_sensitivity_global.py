"""Global analysis: Sobol indices against the Ishigami function's closed form, Morris on linear models."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.config.sensitivity import SensitivityConfig
from msk_pipeline.sensitivity import global_analysis as ga
from msk_pipeline.stages.sensitivity import run_sensitivity
from tests.test_sensitivity_toy import make_run, toy_simulate


def ishigami(X, a=7.0, b=0.1):
    return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])


def ishigami_indices(a=7.0, b=0.1):
    """Closed-form first-order and total indices (Ishigami & Homma 1990; Sobol' & Levitan 1999)."""
    v1 = 0.5 * (1 + b * np.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * np.pi**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def test_sobol_indices_of_the_ishigami_function():
    problem = ga.salib_problem(["x1", "x2", "x3"], [(-np.pi, np.pi)] * 3)
    X = ga.sobol_design(problem, n=2048, second_order=False, seed=ga.salib_seed(0, "t"))
    assert X.shape == (2048 * 5, 3)
    t = ga.sobol_table(problem, X, ishigami(X)[:, None], output_names=["y"], second_order=False, seed=5)
    s1, st = ishigami_indices()
    np.testing.assert_allclose(t["S1"], s1, atol=0.03)
    np.testing.assert_allclose(t["ST"], st, atol=0.03)
    # the intervals are half-widths that cover the truth at this sample size
    assert np.all(np.abs(t["ST"] - st) <= 2.5 * t["ST_conf"] + 0.005)


def test_second_order_index_of_a_pure_interaction():
    # y = x1 * x2 on [-1, 1]^2 plus x3: V(x1 x2) = 1/9, V(x3) = 1/3 -> S12 = 0.25, S1 = S2 = 0
    problem = ga.salib_problem(["x1", "x2", "x3"], [(-1.0, 1.0)] * 3)
    X = ga.sobol_design(problem, n=1024, second_order=True, seed=3)
    assert X.shape == (1024 * 8, 3)
    y = X[:, 0] * X[:, 1] + X[:, 2]
    t1, t2 = ga.sobol_tables(problem, X, y[:, None], output_names=["y"], second_order=True, seed=3)
    s12 = t2[(t2["parameter"] == "x1") & (t2["parameter_2"] == "x2")]["S2"].item()
    assert s12 == pytest.approx(0.25, abs=0.05)
    np.testing.assert_allclose(t1["S1"], [0.0, 0.0, 0.75], atol=0.05)


def test_morris_elementary_effects_of_a_linear_model():
    # y = 3 x1 - 2 x2 + 0 x3: every elementary effect of x_i is c_i (hi - lo), so mu* = |c_i| (hi - lo)
    # and sigma = 0 (SALib scales the step to the unit cube)
    bounds = [(0.0, 2.0), (-1.0, 1.0), (5.0, 6.0)]
    problem = ga.salib_problem(["x1", "x2", "x3"], bounds)
    X = ga.morris_design(problem, trajectories=10, levels=4, seed=2)
    assert X.shape == (40, 3)
    y = 3 * X[:, 0] - 2 * X[:, 1]
    t = ga.morris_table(problem, X, y[:, None], output_names=["y"], levels=4, seed=2)
    np.testing.assert_allclose(t["mu_star"], [6.0, 4.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(t["mu"], [6.0, -4.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(t["sigma"], 0.0, atol=1e-9)


def test_constant_output_has_no_indices():
    problem = ga.salib_problem(["a", "b"], [(0.0, 1.0)] * 2)
    X = ga.sobol_design(problem, n=16, second_order=False, seed=1)
    t = ga.sobol_table(problem, X, np.zeros((len(X), 1)), output_names=["off"], second_order=False)
    assert not t["varies"].any() and t["S1"].isna().all()


def test_salib_seed_is_never_zero_and_is_stable():
    seeds = {ga.salib_seed(s, "sobol") for s in range(200)}
    assert 0 not in seeds and len(seeds) == 200
    assert ga.salib_seed(4, "x") == ga.salib_seed(4, "x") != ga.salib_seed(4, "y")


def test_global_stage_on_the_toy(tmp_path):
    # Small Sobol and Morris studies through the stage: tables per line and part, plots, and facts of
    # the toy: the movement duration does not change a static-dominated peak much, the scapular
    # part never varies, and F_max (caps far above the toy forces) has no effect at all.
    run = make_run(tmp_path)
    params = [{"name": "mass", "targets": ["subject.segment.mass_kg"], "low_pct": -5, "high_pct": 5},
              {"name": "torus_z", "targets": ["subject.muscles.*.parts.*.lines.*.torus_mm.2"],
               "low_pct": -5, "high_pct": 5},
              {"name": "f_max", "targets": ["subject.muscles.*.parts.*.f_max_n"], "low_pct": -20, "high_pct": 20}]
    cfg = SensitivityConfig.model_validate({
        "movements": None, "oat": {"enabled": False}, "parameters": params,
        "sobol": {"n": 32, "second_order": False, "resamples": 20}, "morris": {"trajectories": 6}})
    paths = run_sensitivity(run, jobs=1, evaluator=toy_simulate, config=cfg, progress=False)
    names = {p.name for p in paths}
    assert {"sensitivity_sobol.csv", "sensitivity_morris.csv", "sensitivity_sobol_abduction.png",
            "sensitivity_morris_abduction.png"} <= names
    s = pd.read_csv(run.folder / "sensitivity_sobol.csv")
    assert set(s["output_kind"]) == {"line", "part"} and len(s) == (12 + 3) * 3
    assert not s[s["part"] == "SC"]["varies"].any()
    ac = s[(s["output_id"] == "AC") & (s["output_kind"] == "part")].set_index("parameter")
    assert ac.loc["f_max", "ST"] == pytest.approx(0.0, abs=1e-12)
    assert ac.loc["mass", "ST"] > 0.05 and ac.loc["torus_z", "ST"] > 0.05
    m = pd.read_csv(run.folder / "sensitivity_morris.csv")
    mac = m[(m["output_id"] == "AC") & (m["output_kind"] == "part")].set_index("parameter")
    assert mac.loc["f_max", "mu_star_n"] == 0.0 and mac.loc["mass", "mu_star_n"] > 0.0
    png = (run.folder / "sensitivity_sobol_abduction.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # same table, same figure bytes (no timestamps in the PNG)
    from msk_pipeline.sensitivity.plots import sobol_bars
    assert sobol_bars(s[s["movement"] == "abduction"], title="t") == sobol_bars(s[s["movement"] == "abduction"],
                                                                              title="t")
