"""EMG skill scores against baselines, order of the parts, and their rows of validation.csv."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.validation import emg as E
from msk_pipeline.validation.emg import emg_rows
from msk_pipeline.validation.references import DEFAULT_REFERENCE_DIR

BINS = np.arange(7.5, 90.0, 5.0)
ANGLES = np.arange(0.0, 91.0)
EMG_TABLE = DEFAULT_REFERENCE_DIR / "emg" / "seth2019_emg_by_elevation.csv"


def emg_curves(shapes: dict[str, np.ndarray], normalise: bool = True) -> pd.DataFrame:
    return pd.concat([pd.DataFrame({"part": p, "muscle": E.MUSCLE_OF_PART[p], "angle_deg": BINS,
                                    "emg_norm": v / v.max() if normalise else v}) for p, v in shapes.items()],
                     ignore_index=True)


def simulation(movement: str, part_force: dict[str, np.ndarray]) -> pd.DataFrame:
    """Two lines per part sharing the part force equally (normalised part force = the given shape)."""
    rows = []
    for part, f in part_force.items():
        for k in (1, 2):
            rows.append(pd.DataFrame({"movement": movement, "angle_deg": ANGLES, "line_id": f"{part}{k}",
                                      "part": part, "force_n": f / 2, "activation": f / (2 * f.max())}))
    return pd.concat(rows, ignore_index=True)


def step(at_deg: float, x=BINS) -> np.ndarray:
    return 0.1 + 0.9 / (1 + np.exp(-(np.asarray(x) - at_deg) / 4.0))


def test_mse_skill_by_construction():
    ref = np.array([0.0, 0.5, 1.0])
    assert E.mse_skill(ref, ref, np.zeros(3)) == 1.0
    assert E.mse_skill(np.zeros(3), ref, np.zeros(3)) == 0.0
    # MSE 0.25 x 3 / 3 against the baseline's (0 + 0.25 + 1) / 3
    assert E.mse_skill(ref + 0.5, ref, np.zeros(3)) == pytest.approx(1 - 0.75 / 1.25)
    assert np.isnan(E.mse_skill(ref, ref, ref))


def test_a_model_that_is_the_emg_has_skill_1_and_the_sin_ramp_has_skill_0():
    shapes = {"AC": step(30), "CL": step(50), "SC": step(70)}
    curves = emg_curves(shapes)
    exact = E.model_part_curves(simulation("abduction", {p: step(a, ANGLES) for p, a in
                                                         (("AC", 30), ("CL", 50), ("SC", 70))}),
                                movement="abduction")
    ramp = E.model_part_curves(simulation("abduction", {p: np.sin(np.radians(ANGLES)) for p in shapes}),
                               movement="abduction")
    s_exact = E.skill_against_baselines(curves, exact, movement="abduction").set_index("part")
    s_ramp = E.skill_against_baselines(curves, ramp, movement="abduction").set_index("part")
    # the model is sampled at the bin centres by interpolation on a 1-deg grid: skill 1 to interpolation error
    assert (s_exact["skill_vs_sin"] > 0.999).all()
    assert np.allclose(s_ramp["skill_vs_sin"], 0.0, atol=1e-3)
    # r cannot tell them apart as well: the ramp correlates with every step
    assert (s_ramp["pearson_r_force"] > 0.65).all()
    assert np.allclose(s_ramp["pearson_r_force"], s_ramp["pearson_r_sin"], atol=1e-4)


def test_skill_against_the_required_moment():
    curves = emg_curves({"AC": step(40)})
    moment = pd.DataFrame({"angle_deg": ANGLES, "moment_nm": 4.0 * np.sin(np.radians(ANGLES)) ** 2})
    model = E.model_part_curves(simulation("flexion", {"AC": 4.0 * np.sin(np.radians(ANGLES)) ** 2}),
                                movement="flexion")
    s = E.skill_against_baselines(curves, model, movement="flexion", moment=moment).iloc[0]
    assert s["skill_vs_moment"] == pytest.approx(0.0, abs=1e-3)     # the model is the moment baseline
    assert s["skill_vs_sin"] != pytest.approx(0.0, abs=1e-2)


def levels(ac, cl, sc, switch_deg=None, after=None) -> pd.DataFrame:
    """Model part curves whose normalised values are the given levels (1 at 0 deg, the peak), switching to
    the levels ``after`` from ``switch_deg`` on."""
    force = {}
    for k, (p, v) in enumerate((("AC", ac), ("CL", cl), ("SC", sc))):
        f = np.full(ANGLES.size, v)
        if switch_deg is not None:
            f[ANGLES >= switch_deg] = after[k]
        f[0] = 1.0
        force[p] = f
    return E.model_part_curves(simulation("abduction", force), movement="abduction")


def test_order_of_the_parts():
    ramp = np.linspace(0.5, 0.95, BINS.size)
    curves = emg_curves({"AC": ramp, "CL": 0.6 * ramp, "SC": 0.3 * ramp}, normalise=False)   # MD > AD > PD
    same = E.order_agreement(curves, levels(0.9, 0.6, 0.3), movement="abduction")
    assert same == {"movement": "abduction", "n_bins": BINS.size, "fraction_same_order": 1.0,
                    "mean_kendall_tau": pytest.approx(1.0)}
    flipped = E.order_agreement(curves, levels(0.3, 0.6, 0.9), movement="abduction")
    assert flipped["fraction_same_order"] == 0.0 and flipped["mean_kendall_tau"] == pytest.approx(-1.0)
    one_swap = E.order_agreement(curves, levels(0.6, 0.9, 0.3), movement="abduction")
    assert one_swap["fraction_same_order"] == 0.0 and one_swap["mean_kendall_tau"] == pytest.approx(1 / 3)
    half = E.order_agreement(curves, levels(0.9, 0.6, 0.3, switch_deg=45.0, after=(0.3, 0.6, 0.9)),
                             movement="abduction")
    n_before = int((BINS < 45.0).sum())
    assert half["fraction_same_order"] == pytest.approx(n_before / BINS.size)
    assert half["mean_kendall_tau"] == pytest.approx((n_before - (BINS.size - n_before)) / BINS.size)
    # a part without force gives no order: those bins do not count as agreeing
    silent = E.order_agreement(curves, levels(0.0, 0.0, 0.0), movement="abduction")
    assert silent["fraction_same_order"] == 0.0 and np.isnan(silent["mean_kendall_tau"])


def test_emg_rows_per_path_model():
    shapes = {"AC": step(30), "CL": step(50), "SC": step(70)}
    curves = {"abduction": emg_curves(shapes)}
    exact = {p: step(a, ANGLES) for p, a in (("AC", 30), ("CL", 50), ("SC", 70))}
    sim = simulation("abduction", {p: np.sin(np.radians(ANGLES)) for p in shapes})
    other = simulation("abduction", exact)
    others = other.rename(columns={"force_n": "value"}).drop(columns="activation").assign(
        path_model="via_point", quantity="force")
    cmp = E.compare_emg(curves["abduction"], E.model_part_curves(sim, movement="abduction"), movement="abduction")
    rows = emg_rows(cmp, emg_curves=curves, simulation=sim, others=others)
    skill = rows[rows["quantity"] == "emg_skill_vs_sin"].set_index(["path_model", "part"])["model_value"]
    assert np.allclose(skill.loc[""].to_numpy(), 0.0, atol=1e-3)          # the run's force is the ramp
    assert (skill.loc["via_point"] > 0.999).all()
    order = rows[rows["quantity"] == "emg_order_agreement"].set_index("path_model")
    # the steps saturate together near 90 deg (near ties there); the ramp gives three equal parts: no order
    assert order.loc["via_point", "model_value"] >= 0.8 and order.loc["via_point", "part"] == ""
    assert order.loc["", "model_value"] == 0.0
    base = rows[rows["quantity"] == "emg_pearson_r_sin"]
    assert len(base) == 3 and (base["path_model"] == "").all()
    assert {"emg_pearson_r_force", "emg_pearson_r_activation"} <= set(rows["quantity"])
    assert rows["units"].eq("-").all()
    undefined = rows[rows["model_value"].isna()]
    assert list(zip(undefined["quantity"], undefined["path_model"], strict=True)) == [("emg_order_kendall_tau", "")]
    # without the EMG curves only the existing Pearson rows
    assert set(emg_rows(cmp)["quantity"]) == {"emg_pearson_r_force", "emg_pearson_r_activation"}


def test_the_sin_ramp_correlates_with_the_seth_envelopes_but_has_no_skill():
    table = pd.read_csv(EMG_TABLE)
    for movement in ("abduction", "flexion"):
        curves = E.mean_emg_curves(table, movement=movement)
        ramp = E.model_part_curves(simulation(movement, {p: np.sin(np.radians(ANGLES)) for p in E.PARTS}),
                                   movement=movement)
        s = E.skill_against_baselines(curves, ramp, movement=movement)
        assert (s["pearson_r_force"] > 0.8).all()                  # a high r from a model-free curve
        assert np.allclose(s["skill_vs_sin"], 0.0, atol=2e-3)
