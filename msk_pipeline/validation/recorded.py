"""The validation of a recorded movement (issue 13): its summary, its warnings, the trial's own EMG
against the model over time, and the report's content.

The validate stage reads the run's artefacts and the trial's EMG file and hands them here; nothing
here reads or writes a file.  A recorded run has no literature corridors, other path models,
group-mean EMG or anatomical checks (:data:`RECORDED_NOTE`).  :func:`validate_recorded` gives what
the stage writes:

* ``validation.csv``: :func:`recorded_summary` (per part the peak force, when and at what elevation;
  the largest reserve share) and, with ``movement.emg``, the rows of
  :func:`msk_pipeline.validation.emg_trial.trial_rows`;
* the figures against time (:mod:`~msk_pipeline.validation.recorded_figures`) and the trial-EMG figure;
* ``warnings.csv``: :func:`recorded_warnings`, the checks of :mod:`msk_pipeline.model.warnings` that
  hold on a time series (reserve share above 10 %, negative forces), the torus-plane crossings, a
  scapula that moves while the model keeps the clavicle fixed to it, gleno-humeral elevation past
  120 deg, and force rates no muscle's activation can follow (:data:`ACTIVATION_TAU_S`; the
  force jump per degree of a parametric run is undefined where the elevation turns back).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from msk_pipeline.model.warnings import (
    FIXED_SCAPULA_ELEVATION_DEG,
    WARNING_COLUMNS,
    negative_force_warnings,
    reserve_warnings,
)
from msk_pipeline.validation import emg_trial as ET
from msk_pipeline.validation import report as T
from msk_pipeline.validation.emg_trial_plots import trial_emg_figure
from msk_pipeline.validation.plots import figure_bytes
from msk_pipeline.validation.recorded_figures import recorded_figures

#: columns of validation.csv, in order
ORDER = ["role", "source", "quantity", "movement", "part", "line_id", "path_model"]

RECORDED_NOTE = ("recorded movement: the literature corridors, the other path models, the group-mean EMG and the "
                 "anatomical checks are not compared (the corridors are curves against a prescribed abduction or "
                 "flexion angle from rest; a recorded elevation rises and falls in a plane that moves, "
                 "docs/interpretation.md 'Recorded movements'); the trial's own EMG is compared by time")

#: first-order activation dynamics, rising and falling time constants [s] (Thelen 2003, J Biomech Eng
#: 125:70-77, the defaults of OpenSim's Thelen2003Muscle): a line's force can rise at most at about
#: capacity / 15 ms and fall at about capacity / 50 ms; a faster change is the optimiser moving load
#: between lines, not a muscle
ACTIVATION_TAU_S = {"rise": 0.015, "fall": 0.05}
#: a scapulothoracic angle whose range over the trial exceeds this is a moving scapula [deg]
SCAPULA_RANGE_DEG = 5.0


def recorded_summary(sim: Mapping[str, np.ndarray], movement: str, own: str) -> pd.DataFrame:
    """validation.csv of a recorded run: per part, the peak force, when and at what elevation, and the
    largest reserve share."""
    force, parts = np.asarray(sim["force_n"], float), np.array([str(p) for p in sim["parts"]])
    t, elev = np.asarray(sim["time_s"], float), np.asarray(sim["angles_deg"], float)
    rows = []
    for part in dict.fromkeys(parts):
        total = force[:, parts == part].sum(axis=1)
        k = int(np.argmax(total))
        rows += [{"quantity": q, "part": part, "model_value": v, "units": u} for q, v, u in
                 (("peak_part_force", float(total[k]), "N"), ("peak_part_force_time", float(t[k]), "s"),
                  ("peak_part_force_elevation", float(elev[k]), "deg"))]
    required = np.asarray(sim["required_moment_nm"], float)
    share = np.linalg.norm(np.asarray(sim["reserve_moment_nm"], float), axis=1) / np.maximum(
        np.linalg.norm(required, axis=1), 1e-12)
    rows.append({"quantity": "peak_reserve_share", "part": "", "model_value": float(share.max()), "units": "-"})
    out = pd.DataFrame(rows).assign(role="recorded", source="model", movement=movement, line_id="", path_model=own)
    return out[ORDER + ["model_value", "units"]]


# --- warnings ----------------------------------------------------------------------------------------

def _row(code: str, movement: str, subject: str, elevation: np.ndarray, value: float, threshold: float,
         unit: str, message: str) -> dict:
    return {"code": code, "severity": "warning", "movement": movement, "subject": subject,
            "first_angle_deg": float(np.min(elevation)), "last_angle_deg": float(np.max(elevation)),
            "n_frames": int(np.size(elevation)), "value": float(value), "threshold": float(threshold),
            "unit": unit, "message": message}


def _times(t: np.ndarray) -> str:
    return f"{float(np.min(t)):.2f}-{float(np.max(t)):.2f} s"


def _degrees(a: np.ndarray) -> str:
    lo, hi = f"{float(np.min(a)):.0f}", f"{float(np.max(a)):.0f}"
    return lo if lo == hi else f"{lo}-{hi}"


def force_rate_warnings(sim: Mapping[str, np.ndarray], movement: str) -> list[dict]:
    """Per part, frames where a line force changes faster than its activation allows: a rise above
    ``capacity / ACTIVATION_TAU_S['rise']`` or a fall above ``capacity / ACTIVATION_TAU_S['fall']``
    (capacity: the line's largest force at that frame, ``capacity_n``), between consecutive frames."""
    t, f = np.asarray(sim["time_s"], float), np.asarray(sim["force_n"], float)
    cap = np.asarray(sim["capacity_n"], float)
    elev = np.asarray(sim["angles_deg"], float)
    rate = np.diff(f, axis=0) / np.diff(t)[:, None]
    cap_mid = np.maximum(cap[1:], cap[:-1])
    limit = np.where(rate >= 0, cap_mid / ACTIVATION_TAU_S["rise"], cap_mid / ACTIVATION_TAU_S["fall"])
    ratio = np.abs(rate) / np.maximum(limit, 1e-12)
    parts, ids = np.array([str(p) for p in sim["parts"]]), np.array([str(x) for x in sim["line_ids"]])
    rows = []
    for part in dict.fromkeys(parts):
        cols = np.flatnonzero(parts == part)
        fast = ratio[:, cols] > 1.0
        if not fast.any():
            continue
        frames = np.flatnonzero(fast.any(axis=1))
        k, j = np.unravel_index(int(np.argmax(np.where(fast, ratio[:, cols], 0.0))), fast.shape)
        rows.append(_row("force_rate", movement, part, elev[frames], float(np.abs(rate[k, cols[j]])),
                         float(limit[k, cols[j]]), "N/s",
                         f"line forces change faster than activation allows at {frames.size} step(s) "
                         f"({_times(t[frames])}), worst {abs(rate[k, cols[j]]):.0f} N/s in {ids[cols[j]]} at "
                         f"{t[k]:.2f} s (limit {limit[k, cols[j]]:.0f} N/s: capacity over the activation time "
                         "constant, Thelen 2003): static optimisation moves the load between lines abruptly"))
    return rows


def crossing_warnings(crossings: pd.DataFrame, movement: str) -> list[dict]:
    """One row per part whose lines pass their torus plane during the trial (crossings.csv)."""
    rows = []
    done = crossings[np.isfinite(pd.to_numeric(crossings["crossing_deg"], errors="coerce"))]
    for part, group in done.groupby(done["part"].astype(str), sort=True):
        a = group["crossing_deg"].astype(float).to_numpy()
        prime = group[group["prime_mover"].astype(str).str.lower() == "true"]
        rows.append(_row("torus_plane_crossing", movement, str(part), a, float(len(group)), 0.0, "crossings",
                         f"{len(group)} torus-plane crossing(s) of {', '.join(sorted(set(group['line_id'])))} at "
                         f"{_degrees(a)} deg of elevation ({len(prime)} of prime movers): past the "
                         "plane the via-point moment arm changes sign (docs/interpretation.md, 'Torus-plane "
                         "crossings')"))
    return rows


def scapula_warnings(sim: Mapping[str, np.ndarray], movement: str) -> list[dict]:
    """The scapula moving in the data (a scapulothoracic range above :data:`SCAPULA_RANGE_DEG`) while the
    model keeps the clavicle fixed to it; gleno-humeral elevation above 120 deg (Inman et al. 1944)."""
    rows = []
    elev = np.asarray(sim["angles_deg"], float)
    st = np.asarray(sim.get("scapulothoracic_deg", np.zeros((len(elev), 3))), float)
    span = np.ptp(st, axis=0)
    if np.any(span > SCAPULA_RANGE_DEG):
        names = ("protraction", "lateral rotation", "posterior tilt")
        rows.append(_row("scapula_moves", movement, "", elev, float(span.max()), SCAPULA_RANGE_DEG, "deg",
                         "the scapula moves in the trial (" + ", ".join(f"{n} range {s:.0f} deg" for n, s in
                                                                       zip(names, span, strict=True))
                         + "): the model's frame follows it, but the clavicle (so the clavicular origins) is "
                           "fixed to the scapula and the GH centre's translation is neglected"))
    if "glenohumeral_deg" in sim:
        gh = np.asarray(sim["glenohumeral_deg"], float)[:, 1]
        high = gh > FIXED_SCAPULA_ELEVATION_DEG
        if high.any():
            rows.append(_row("glenohumeral_elevation", movement, "", elev[high], float(gh.max()),
                             FIXED_SCAPULA_ELEVATION_DEG, "deg",
                             f"gleno-humeral elevation reaches {gh.max():.0f} deg (above "
                             f"{FIXED_SCAPULA_ELEVATION_DEG:g} deg at {int(high.sum())} frame(s)): beyond the joint's "
                             "share of arm elevation (Inman et al. 1944); check the scapula markers"))
    return rows


def recorded_warnings(sim: Mapping[str, np.ndarray], movement: str, *, moments: pd.DataFrame | None = None,
                      simulation: pd.DataFrame | None = None, crossings: pd.DataFrame | None = None) -> pd.DataFrame:
    """warnings.csv of a recorded run (:data:`~msk_pipeline.model.warnings.WARNING_COLUMNS`; the angles are
    the humerothoracic elevations of the frames concerned), sorted by code and part."""
    rows = force_rate_warnings(sim, movement) + scapula_warnings(sim, movement)
    if moments is not None and "reserve_share" in moments:
        rows += reserve_warnings(moments, movement)
    if simulation is not None and "force_n" in simulation:
        rows += negative_force_warnings(simulation, movement)
    if crossings is not None and len(crossings):
        rows += crossing_warnings(crossings, movement)
    out = pd.DataFrame(rows, columns=WARNING_COLUMNS)
    return out.sort_values(["code", "movement", "subject"], kind="stable").reset_index(drop=True)


# --- the trial's EMG ---------------------------------------------------------------------------------

def emg_channels(configured: Mapping[str, str], parts) -> dict[str, str]:
    """Part id -> EMG column: the configured ones, else the Seth 2019 channels of the model's parts."""
    present = {str(p) for p in parts}
    return dict(configured) or {p: c for p, c in ET.SETH2019_CHANNELS.items() if p in present}


@dataclass(frozen=True)
class TrialEmg:
    """The trial's EMG compared with the model: rows of validation.csv, the figure, notes."""

    rows: pd.DataFrame | None
    figures: list[T.Figure]
    notes: list[str]


def trial_emg(emg: ET.EmgRecording | None, channels: Mapping[str, str], sim: Mapping[str, np.ndarray], *,
              movement: str, own: str, whole_trial: bool, formats=("png", "svg")) -> TrialEmg:
    """The trial's own EMG (``emg``, None: no ``movement.emg``) against the model over time
    (:func:`~msk_pipeline.validation.emg_trial.compare_trial`); the phases and the rest before the movement
    need the whole trial (``whole_trial``)."""
    if emg is None:
        return TrialEmg(None, [], [])
    if not whole_trial:
        return TrialEmg(None, [], ["EMG of the trial not compared: the phases and the rest before the movement "
                                   "need the whole trial (movement.window: whole)"])
    forces, moment, elevation = ET.simulation_inputs(sim)
    cmp = ET.compare_trial(emg, channels, elevation, forces=forces, moment=moment, trial=movement,
                           movement=movement)
    png = figure_bytes(trial_emg_figure(cmp), formats)
    name = emg.path.replace("\\", "/").rsplit("/", 1)[-1]
    figure = T.Figure(section="EMG", name=f"emg_trial_{movement}", png=png["png"], svg=png.get("svg"),
                      caption=f"EMG envelopes of {name} (normalised to the trial's maximum, delayed by the "
                              f"EMD {ET.EMD_FIXED_S * 1000:.0f} ms) and the model's part forces (normalised) "
                              "against time, raising and lowering shaded; docs/interpretation.md 'EMG in the "
                              "same trial'")
    return TrialEmg(ET.trial_rows(cmp, path_model=own), [figure], list(cmp.notes))


# --- the report ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RecordedValidation:
    """What the validate stage writes for a recorded run, and the report's notes."""

    table: pd.DataFrame          # validation.csv
    warnings: pd.DataFrame       # warnings.csv
    figures: list[T.Figure]
    notes: list[str]


def validate_recorded(sim: Mapping[str, np.ndarray], tables: Mapping[str, pd.DataFrame], *, movement: str,
                      own: str, emg: ET.EmgRecording | None = None, channels: Mapping[str, str] | None = None,
                      whole_trial: bool = True, formats=("png", "svg")) -> RecordedValidation:
    """The validation of a recorded run from its ``simulation.npz`` arrays, its csv artefacts by name
    (``moments.csv``, ``simulation.csv``, ``crossings.csv``, ``moment_arms.csv`` where present) and the
    trial's EMG (``emg``, ``channels``: :func:`trial_emg`)."""
    compared = trial_emg(emg, channels or {}, sim, movement=movement, own=own, whole_trial=whole_trial,
                         formats=formats)
    table = pd.concat([recorded_summary(sim, movement, own), compared.rows], ignore_index=True)
    for column, empty in (("verdict", ""), ("fraction_inside", np.nan)):   # validation.csv's columns
        if column not in table:
            table[column] = empty
    warnings = recorded_warnings(sim, movement, moments=tables.get("moments.csv"),
                                 simulation=tables.get("simulation.csv"), crossings=tables.get("crossings.csv"))
    figures = recorded_figures(dict(sim), tables.get("moment_arms.csv"), movement=movement, formats=formats)
    return RecordedValidation(table, warnings, figures + compared.figures, [RECORDED_NOTE, *compared.notes])


def recorded_report(v: RecordedValidation, *, run_name: str, date: str, package_version: str, config_text: str,
                    inputs: pd.DataFrame, facts: Mapping[str, str], tables: Mapping[str, pd.DataFrame]
                    ) -> T.ReportContent:
    """The report content of a recorded run (``facts``: :func:`~msk_pipeline.validation.report.run_facts`)."""
    return T.ReportContent(
        run_name=run_name, date=date, package_version=package_version, config_text=config_text, inputs=inputs,
        summary=v.table, metrics=v.table, warnings=v.warnings, reproduction=pd.DataFrame(),
        references=pd.DataFrame(), figures=v.figures, derived_parameters=tables.get("derived_parameters.csv"),
        notes=v.notes, subject=facts["subject"], movement=facts["movement"], path_model=facts["path_model"],
        results=T.run_results(tables.get("simulation.csv"), tables.get("moments.csv")))
