"""EMG processing: analytic signals, the marker elevation, and the raw Seth 2019 channels."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.validation import emg as E
from msk_pipeline.validation.references import DEFAULT_REFERENCE_DIR

SHARED = Path(__file__).resolve().parents[2] / "shared" / "reference"
needs_shared = pytest.mark.skipif(not (SHARED / "emg_deltoid_seth2019").is_dir(),
                                  reason="../shared/reference (raw Seth 2019 EMG and TRC) is absent")
FS = 1000.0
T = np.arange(0, 3, 1 / FS)


def test_bandpass_removes_drift_and_keeps_the_emg_band():
    slow, emg = np.sin(2 * np.pi * 2 * T), np.sin(2 * np.pi * 120 * T)
    out = E.bandpass(slow + emg, FS)
    core = slice(500, 2500)
    assert np.std(out[core] - emg[core]) < 0.03          # 2 Hz attenuated by > 30 dB
    with pytest.raises(Exception, match="Nyquist"):
        E.bandpass(emg, FS, high_hz=600)


def test_envelope_of_a_sine_burst_is_its_rms_amplitude():
    amp = 2.0
    x = amp * np.sin(2 * np.pi * 90 * T)
    env = E.emg_envelope(x, FS)
    # rectified sine mean = 2A/pi, RMS of the smoothed rectified signal -> about 2A/pi
    assert env[1000:2000].mean() == pytest.approx(2 * amp / np.pi, rel=0.05)
    assert E.moving_rms(x, FS, window_s=0.2)[1000:2000].mean() == pytest.approx(amp / np.sqrt(2), rel=0.01)


def test_envelope_is_proportional_to_the_amplitude():
    rng = np.random.default_rng(0)
    noise = rng.normal(size=T.size)
    e1, e3 = E.emg_envelope(noise, FS), E.emg_envelope(3 * noise, FS)
    assert np.allclose(e3, 3 * e1, rtol=1e-9, atol=1e-12)


def test_onset_of_a_step_in_activity():
    t = np.arange(0, 4, 0.01)
    env = np.where(t >= 2.0, 1.0, 0.01) + 0.001 * np.sin(t * 40)
    assert E.emg_onset(t, env, baseline_mask=t < 1.0) == pytest.approx(2.0, abs=0.011)
    elev = np.where(t > 2.5, 10 + 30 * (t - 2.5), 10.0)
    assert E.movement_onset(t, elev) == pytest.approx(2.5 + 5 / 30, abs=0.011)


def _model(angles, force, activation=None):
    return pd.DataFrame({"movement": "abduction", "angle_deg": angles, "line_id": "AC1", "part": "AC",
                         "force_n": force, "activation": force / force.max() if activation is None else activation})


def test_compare_emg_perfect_and_inverted_patterns():
    ang = np.arange(0, 91, 1.0)
    emg_curve = pd.DataFrame({"part": "AC", "muscle": "MD", "angle_deg": np.arange(2.5, 90, 5.0)})
    emg_curve["emg_mean"] = emg_curve["angle_deg"] / 90
    emg_curve["emg_norm"] = E.normalise_to_max(emg_curve["emg_mean"])
    up = E.model_part_curves(_model(ang, 1 + ang), movement="abduction")
    down = E.model_part_curves(_model(ang, 100 - ang), movement="abduction")
    r_up = E.compare_emg(emg_curve, up, movement="abduction").set_index("line_id")
    r_down = E.compare_emg(emg_curve, down, movement="abduction").set_index("line_id")
    assert r_up.loc["", "pearson_r_force"] == pytest.approx(1.0, abs=1e-3)
    assert r_down.loc["", "pearson_r_force"] == pytest.approx(-1.0, abs=1e-3)
    assert r_up.loc["AC1", "onoff_agreement"] > r_down.loc["AC1", "onoff_agreement"]


def test_insignificant_lines_are_flagged():
    ang = np.arange(0, 91, 1.0)
    m = E.model_part_curves(_model(ang, np.full(ang.size, 1e-4)), movement="abduction")
    assert not m["significant"].any()


def test_vendored_table_is_complete_and_normalised():
    t = pd.read_csv(DEFAULT_REFERENCE_DIR / "emg" / "seth2019_emg_by_elevation.csv")
    assert set(t["trial"]) == {"ABD01", "ABD02", "ABD03", "ABD21", "FLX01", "FLX02", "FLX03", "FLX21"}
    assert set(t["part"]) == {"AC", "CL", "SC"}
    assert t["emg_norm"].between(0, 1).all()
    # Quick facts of the data set: averaged envelopes rise from 0 to 90 deg; in FLX, AD is largest
    c = E.mean_emg_curves(t, movement="flexion")
    at85 = c[c["angle_deg"] == 87.5].set_index("part")["emg_mean"]
    assert at85["CL"] > at85["SC"]
    ab = E.mean_emg_curves(t, movement="abduction").query("part == 'AC'").sort_values("angle_deg")
    assert ab["emg_mean"].iloc[-1] > 3 * ab["emg_mean"].iloc[0]


@needs_shared
def test_elevation_from_markers_matches_the_providers_derived_column():
    t, markers = E.read_trc(SHARED / "mocap_upper_limb" / "seth2019_ABD01.trc")
    ours = E.humerothoracic_elevation(markers)
    d = pd.read_csv(SHARED / "emg_deltoid_seth2019" / "seth2019_derived_100Hz.csv").query("trial == 'ABD01'")
    assert len(d) == len(ours)
    assert np.abs(ours - d["ht_elevation_deg"].to_numpy()).max() < 0.01
    assert 145 < ours.max() < 160


@needs_shared
def test_raw_channels_give_the_vendored_table_and_plausible_onsets():
    import importlib.util
    spec = importlib.util.spec_from_file_location("vendor", Path(__file__).resolve().parents[1] / "scripts"
                                                  / "vendor_references.py")
    vendor = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(vendor)
    frames, extra, info = vendor.process_seth(SHARED / "emg_deltoid_seth2019", SHARED / "mocap_upper_limb")
    table = vendor.emg_table(frames, extra, info)
    stored = pd.read_csv(DEFAULT_REFERENCE_DIR / "emg" / "seth2019_emg_by_elevation.csv")
    assert len(table) == len(stored)
    assert np.allclose(table["emg_norm"].to_numpy(), stored["emg_norm"].to_numpy(), atol=1e-5)
    # our envelope against the provider's independent envelope (different window): same shape
    d = pd.read_csv(SHARED / "emg_deltoid_seth2019" / "seth2019_derived_100Hz.csv").query("trial == 'ABD02'")
    r = np.corrcoef(frames["ABD02"]["env_MD"].to_numpy(), d["emg_env_MD"].to_numpy())[0, 1]
    assert r > 0.9
    on = E.trial_onsets({k: frames[k] for k in ("ABD01", "ABD02")}).set_index(["trial", "muscle"])
    ev = pd.read_csv(SHARED / "emg_deltoid_seth2019" / "seth2019_events_derived.csv").set_index("trial")
    for trial in ("ABD01", "ABD02"):
        for m in ("AD", "MD"):
            ours = on.loc[(trial, m), "onset_minus_movement_onset_s"]
            assert ours < 0                                   # anticipatory, as Wickham 2010 report for MD
            assert abs(ours - ev.loc[trial, f"{m}_onset_minus_movement_onset_s"]) < 0.1
