"""Stage ``validate``: compare a run with references, EMG and the thesis; write the report.

Reads (through :class:`~msk_pipeline.io.manifest.RunFolder`, hash-checked) ``lengths.csv``
(required), ``moment_arms.csv``, ``simulation.csv``, ``derived_parameters.csv``, ``paths.npz``
and, when present, the sensitivity tables; computes the straight-line, via-point (and
obstacle-set) paths of the same subject for Figs. 9.12-9.13; writes ``validation.csv`` into the
run folder and ``report.html``, ``validation.csv`` and ``figures/*.png|svg`` into
``run.report_folder``.
"""

from __future__ import annotations

import yaml
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline import __version__
from msk_pipeline.config.load import Run
from msk_pipeline.core.crossings import crossed, crossing_angles
from msk_pipeline.core.model import A_REST
from msk_pipeline.errors import MskError
from msk_pipeline.io.atomic import atomic_write_bytes, atomic_write_text, csv_bytes
from msk_pipeline.io.manifest import RunFolder, config_hash
from msk_pipeline.model.comparison import other_path_models, path_model_differences
from msk_pipeline.model.simulation import kinematics_of
from msk_pipeline.stages.inputs import model_of
from msk_pipeline.validation import emg as E
from msk_pipeline.validation import plots as P
from msk_pipeline.validation.metrics import (PATH_MODEL_CORRIDOR, PATH_MODEL_METHOD, VERDICT_RULES, model_curves,
                                             moment_arms_from_lengths, path_model_corridor_shares, summarise,
                                             validate_curves)
from msk_pipeline.validation.references import DEFAULT_REFERENCE_DIR, load_references
from msk_pipeline.validation.report import Figure, ReportContent, render_report, report_date

STAGE = "validate"
REPO = Path(__file__).resolve().parents[2]
OPTIONAL = ("moment_arms.csv", "simulation.csv", "derived_parameters.csv", "paths.npz", "crossings.csv")
SENSITIVITY = ("sensitivity_oat.csv", "sensitivity_sobol.csv", "sensitivity_morris.csv")
#: the shipped path models; a run is compared with the ones it does not use
PATH_MODELS = ("torus", "via_point", "straight", "obstacle_set")
CROSSING_CAPTION = (" Diamonds (in the line's colour) mark where each line's origin crosses its torus plane "
                    "(crossings.csv): past that angle the via-point moment arm of the subject's data changes sign.")


def _read_optional(folder: RunFolder, name: str):
    if not (folder.root / name).exists():
        return None
    return folder.read_npz(name) if name.endswith(".npz") else folder.read_csv(name)


def _poses(run: Run, paths: dict, angles=(0.0, 45.0, 90.0)):
    """Poses at the frames nearest ``angles``, their humerus rotations (3, 3) and the model.

    A pose is (label, points (n, K, 3), tori global (n, 3), humerus axis (2, 3)).
    """
    kin = kinematics_of(run)
    model = model_of(run)
    a = np.asarray(paths["angles_deg"], float)
    poses, rotations = [], []
    for target in angles:
        if a.size == 0 or abs(a - target).min() > 2.0:
            continue
        i = int(np.argmin(abs(a - target)))
        R = kin.at_angles(np.array([a[i]]))[0]
        tori = paths.get("tori_h_m")
        tori_g = None if tori is None else (np.asarray(tori[i]) - model.gh_h) @ R.T
        axis = np.stack([np.zeros(3), R @ np.array([0.0, 0.0, 0.30])])
        poses.append((f"{kin.movement} {a[i]:g} deg", np.asarray(paths["points_m"][i]), tori_g, axis))
        rotations.append(R)
    return poses, rotations, model


def _plot_meshes(run: Run, rotations: list[np.ndarray], max_faces: int = 2500) -> list[dict] | None:
    """Decimated bone meshes (global frame, m) for the 3-D views, one dict per humerus orientation."""
    if run.subject.meshes is None:
        return None
    import fast_simplification

    from msk_pipeline.stages.anatomy import BONES, global_meshes
    bones = {}
    for name, mesh in global_meshes(run, BONES)[0].items():
        v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        if len(f) > max_faces:
            v, f = fast_simplification.simplify(v, f, target_reduction=1.0 - max_faces / len(f))
        bones[name] = (v, f)
    out = []
    for R in rotations:
        move = R @ A_REST.T                     # rest pose -> this pose, about the GH centre
        out.append({name: ((v @ move.T) if name == "humerus" else v, f) for name, (v, f) in bones.items()})
    return out


FORMATS = ("png", "svg")


def _figure(section, name, caption, fig) -> Figure:
    """A report figure; one that marks torus-plane crossings says so in its caption and lists them."""
    markers = tuple(P.crossing_markers(fig))
    b = P.figure_bytes(fig, FORMATS)
    return Figure(section=section, name=name, caption=caption + (CROSSING_CAPTION if markers else ""),
                  png=b["png"], svg=b.get("svg"), markers=markers)


def build_figures(curves, references, others, emg_curves, model_emg, *, run: Run | None = None,
                  paths: dict | None = None, crossings: pd.DataFrame | None = None,
                  model_arms: pd.DataFrame | None = None) -> tuple[list[Figure], list[str]]:
    """All figures of the report for the movements present in ``curves``.

    ``crossings`` (crossings.csv) puts a marker at each line's torus-plane crossing on every
    moment-arm and force figure; ``model_arms`` (moment arms of every path model, with a
    ``path_model`` column; the first model is the run's) adds the moment arms of the path models.
    """
    figs, notes = [], []
    movements = sorted(curves["movement"].unique())
    mnum = {"abduction": ("8_11", "8_12", "8_13"), "flexion": ("8_15", "8_16", "8_17")}
    for mov in movements:
        have = set(curves.loc[curves["movement"] == mov, "quantity"])
        cross = crossing_angles(crossings[crossings["movement"] == mov]) if crossings is not None else {}
        if "force" in have:
            figs.append(_figure("Muscle forces", f"fig9_3_forces_{mov}", f"Line forces in {mov} against the "
                                "Seth 2019 RMR part-force band (a model estimate: activation x F0, humerothoracic "
                                "angle); black: part total. Thesis Fig. 9.3 used literature corridors [2,70,96,98,110].",
                                P.curves_in_corridors(curves, references, movement=mov, quantity="force",
                                                      title=f"Muscle forces, {mov}", sources=["seth2019_rmr_tsm"],
                                                      model_aggregate="part_sum", crossings=cross)))
        if "moment_arm" in have:
            num = "9_6" if mov == "abduction" else "9_7"
            figs.append(_figure("Moment arms", f"fig{num}_moment_arms_{mov}", f"Moment arms in {mov} (+ elevates) "
                                "against the pooled corridor of four OpenSim models (grey) and Ackland 2010 "
                                "(mean +/- SD; shoulders after reverse arthroplasty: loose band only).",
                                P.curves_in_corridors(curves, references, movement=mov, quantity="moment_arm",
                                                      title=f"Moment arms, {mov}", sources=["opensim_4models"],
                                                      point_sources=["ackland2010_rtsa"], crossings=cross)))
        if "length_rel0" in have:
            figs.append(_figure("Muscle lengths", f"lengths_rel0_opensim_{mov}", f"Relative lengths in {mov} "
                                "against each OpenSim model (bands over the model's elements of the part).",
                                P.curves_in_corridors(curves, references, movement=mov, quantity="length_rel0",
                                                      title=f"Relative lengths, {mov}",
                                                      sources=["opensim_MoBL_ARMS_41", "opensim_Wu_shoulder_via_points",
                                                               "opensim_TSM_Seth2019_subject", "opensim_DAS4_v4"])))
        if others is not None and len(others):
            if "length" in have:
                figs.append(_figure("Other path models", f"fig9_13_lengths_path_models_{mov}", "Lengths of the "
                                    "torus-obstacle lines (blue) against the straight-line, via-point (and "
                                    "obstacle-set) paths of the same subject (grey corridors).",
                                    P.versus_path_models(curves, others, movement=mov, quantity="length",
                                                         title=f"Lengths vs other path models, {mov}")))
            if "force" in have and (others["quantity"] == "force").any():
                figs.append(_figure("Other path models", f"fig9_12_forces_path_models_{mov}", "Forces of the "
                                    "torus-obstacle lines (blue) against the other path models of the same subject "
                                    "(grey corridors).",
                                    P.versus_path_models(curves, others, movement=mov, quantity="force",
                                                         title=f"Forces vs other path models, {mov}",
                                                         crossings=cross)))
        if model_arms is not None and (model_arms["movement"] == mov).any():
            own = model_arms["path_model"].iloc[0]
            figs.append(_figure("Other path models", f"moment_arms_path_models_{mov}", "Moment arms of the "
                                f"{own} lines (blue) against the other path models of the same subject (grey "
                                "corridors) and the pooled corridor of four OpenSim models (orange); "
                                f"{PATH_MODEL_METHOD}.",
                                P.versus_path_models(model_arms[model_arms["path_model"] == own],
                                                     model_arms[model_arms["path_model"] != own], movement=mov,
                                                     quantity="moment_arm", crossings=cross, references=references,
                                                     sources=[PATH_MODEL_CORRIDOR],
                                                     title=f"Moment arms of the path models, {mov}")))
        for q, num in zip(("force", "length", "moment_arm"), mnum.get(mov, ("", "", ""))):
            if q in have:
                name = f"fig{num}_{q}_per_line_{mov}" if num else f"{q}_per_line_{mov}"
                figs.append(_figure("Results per line", name, f"{q.replace('_', ' ')} of every line in {mov}.",
                                    P.lines_per_part(curves, movement=mov, quantity=q,
                                                     title=f"{q.replace('_', ' ')} per line, {mov}",
                                                     crossings=cross if q != "length" else None)))
    if model_emg:
        for part, num in (("AC", "9_9"), ("CL", "9_10"), ("SC", "9_11")):
            figs.append(_figure("EMG", f"fig{num}_emg_{part}", f"Normalised EMG of the {P.PART_NAMES[part]} deltoid "
                                "(Seth 2019, 3 unloaded trials, raising phase, humerothoracic elevation) and the "
                                "model's normalised force and activation of part " + part + ".",
                                P.emg_versus_force(emg_curves, model_emg, part=part, title=f"EMG vs force, {part}")))
    if run is not None and paths is not None:
        try:
            poses, rotations, model = _poses(run, paths)
        except (MskError, KeyError, ValueError) as exc:
            notes.append(f"3-D views skipped: {exc}")
            poses, rotations, model = [], [], None
        parts = list(model.line_parts) if model is not None else []
        meshes = None
        if poses:
            try:
                meshes = _plot_meshes(run, rotations)
            except (MskError, KeyError, ValueError, ImportError) as exc:
                notes.append(f"bones not drawn in the 3-D views: {exc}")
        if poses:
            kind = run.config.movement.name
            rest = poses[0]
            figs.append(_figure("Model geometry", "fig8_8_model_views_rest", "The model at rest from five "
                                "viewpoints: lines (o origin, ^ insertion), torus centres (x), humerus axis.",
                                P.model_views(rest[1], rest[2], parts, title="Model at rest",
                                              humerus_axis_m=rest[3], meshes=meshes[0] if meshes else None)))
            num = {"abduction": "fig8_10", "flexion": "fig8_14"}.get(kind, "poses")
            figs.append(_figure("Model geometry", f"{num}_poses_{kind}", f"The lines at 0, 45 and 90 deg of {kind}.",
                                P.model_poses(poses, parts, title=f"{kind}: 0, 45, 90 deg",
                                              meshes_of_pose=meshes)))
        if model is not None:
            origin_h = model.origin_g @ A_REST + model.gh_h
            e = model.bone_ellipse
            figs.append(_figure("Model geometry", "fig7_13_torus_cross_section", "Torus centres and circles of "
                                "radius R in the humerus x-y plane, humeral section used by the bone correction, and "
                                "the origins at rest projected on that plane.",
                                P.torus_cross_section(model.torus_h * 1000, model.torus_radius * 1000, parts,
                                                      model.line_ids, ellipse=(e.center[0] * 1000, e.center[1] * 1000,
                                                                               e.a * 1000, e.b * 1000),
                                                      origins_h_mm=origin_h * 1000,
                                                      title="Torus centres (humerus frame)")))
            figs.append(_figure("Model geometry", "fig8_5_attachments", "Attachment points by part: origins "
                                "(global frame) and insertions (humerus frame).",
                                P.attachments_view(model.origin_g * 1000, model.insertion_h * 1000, parts,
                                                   model.line_ids, title="Muscle attachments")))
    return figs, notes


def _reproduction(metrics: pd.DataFrame) -> pd.DataFrame:
    r = metrics[metrics["role"] == "reproduction"]
    cols = ["movement", "part", "line_id", "quantity", "aggregate", "units", "model_value", "ref_value", "ref_min",
            "ref_max", "verdict", "caveat"]
    out = r[cols].rename(columns={"ref_value": "thesis_value", "ref_min": "thesis_min", "ref_max": "thesis_max"})
    return out.reset_index(drop=True)


def path_model_arms(lengths: pd.DataFrame, others: pd.DataFrame | None, own: str) -> pd.DataFrame:
    """Moment arms of every path model (``path_model`` column, the run's own ``own`` first), all by
    :data:`~msk_pipeline.validation.metrics.PATH_MODEL_METHOD` from their lengths."""
    keys = ["movement", "angle_deg", "line_id", "part"]
    frames = [lengths[keys].assign(path_model=own, quantity="length", value=lengths["length_mm"].to_numpy(float))]
    if others is not None and len(others):
        frames.append(others[others["quantity"] == "length"])
    arms = moment_arms_from_lengths(pd.concat(frames, ignore_index=True))
    order = {pm: k for k, pm in enumerate([own, *PATH_MODELS])}
    return arms.sort_values("path_model", key=lambda c: c.map(order), kind="stable").reset_index(drop=True)


def _range(values) -> str:
    v = np.asarray(values, float)
    return f"{v.min():+.0f}" if np.isclose(v.min(), v.max(), atol=0.5) else f"{v.min():+.0f} to {v.max():+.0f}"


def crossing_headline(run: Run, crossings: pd.DataFrame | None, shares: pd.DataFrame, model_arms: pd.DataFrame,
                      references: pd.DataFrame) -> list[str]:
    """What the top of the report says when the run passes a prime mover's torus-plane crossing (else nothing).

    Names the lines and angles, gives every path model's corridor share past the crossing
    (``moment_arm_corridor_share_past_crossing``) and says which one stays inside the corridor
    (share >= the ``corridor_agrees`` verdict threshold), with the moment arms at the last angle.
    """
    c = crossed(crossings, prime_movers_only=True) if crossings is not None else None
    if c is None or c.empty:
        return []
    m = run.config.movement
    movement = str(c["movement"].iloc[0])
    names = ", ".join(f"{r.line_id} ({float(r.crossing_deg):.1f} deg)"
                      for r in c.sort_values("crossing_deg").itertuples())
    text = [f"Torus-plane crossing: in this run ({movement}, {m.start_deg:g}-{m.stop_deg:g} deg) the prime movers "
            f"{names} pass the angle at which their origin crosses their torus plane. Past it the via-point moment "
            "arm of the subject's data is negative: a geometric property of the data, not of the wrap "
            "(crossings.csv; docs/interpretation.md, 'Torus-plane crossings')."]
    past = shares[(shares["quantity"] == "moment_arm_corridor_share_past_crossing") & (shares["part"] == "")
                  & (shares["movement"] == movement)].sort_values(
        ["fraction_inside", "sign_agreement", "path_model"], ascending=[False, False, True], kind="stable")
    if past.empty:
        return text
    best = past.iloc[0]
    score = ["fraction_inside", "sign_agreement"]
    tied = past[(past[score].fillna(-1) == best[score].fillna(-1)).all(axis=1)]["path_model"].tolist()
    leaders = " and ".join(tied)
    listing = ", ".join(f"{r.path_model} {r.fraction_inside:.2f} inside and {r.sign_agreement:.2f} with its sign"
                        for r in past.itertuples())
    if best["fraction_inside"] >= VERDICT_RULES["corridor_agrees"]:
        verdict = (f"{leaders} {'stay' if len(tied) > 1 else 'stays'} inside the published-model corridor past "
                   "the crossing")
    else:
        verdict = (f"no shipped path model stays inside it past the crossing; {leaders} "
                   f"{'come' if len(tied) > 1 else 'comes'} closest ({best['fraction_inside']:.2f} inside, "
                   f"{best['sign_agreement']:.2f} with the corridor's sign)")
    last = float(model_arms.loc[model_arms["movement"] == movement, "angle_deg"].max())
    refs = references[(references["source"] == PATH_MODEL_CORRIDOR) & (references["quantity"] == "moment_arm")
                      & (references["movement"] == movement) & np.isclose(references["angle_deg"], last)]
    own = model_arms["path_model"].iloc[0]
    at_end = []
    for part in sorted(set(c["part"])):
        arms = model_arms[(model_arms["movement"] == movement) & (model_arms["part"] == part)
                          & np.isclose(model_arms["angle_deg"], last)]
        models = dict.fromkeys([*tied, own])
        vals = "; ".join(f"{pm} {_range(arms.loc[arms['path_model'] == pm, 'value'])} mm" for pm in models
                         if (arms["path_model"] == pm).any())
        ref = refs[refs["part"] == part]
        band = f" (corridor {ref['min'].iloc[0]:+.0f} to {ref['max'].iloc[0]:+.0f} mm)" if len(ref) else ""
        at_end.append(f"{part} lines at {last:g} deg: {vals}{band}")
    text.append(f"Share of these lines' moment arms inside the pooled corridor of four OpenSim models past their "
                f"crossing ({int(best['n_points'])} points): {listing}; {verdict}. {'. '.join(at_end)}. "
                f"Moment arms here: {PATH_MODEL_METHOD}; "
                "corridor shares per path model are rows of validation.csv (role path_model).")
    return text


def offending_lines_figure(run: Run, paths: dict, penetration: pd.DataFrame, tolerance_mm: float = 0.5):
    """3-D views of the lines that pass through a bone, at the frame where each goes deepest."""
    bad = penetration[penetration["inside_length_mm"] > tolerance_mm]
    if bad.empty:
        return None
    worst = bad.loc[bad.groupby("line_id")["inside_length_mm"].idxmax()]
    frame = int(worst["frame"].mode().iloc[0])           # the frame most of them share
    ids = [str(x) for x in paths["line_ids"]]
    sel = [ids.index(lid) for lid in worst["line_id"]]
    angle = float(np.asarray(paths["angles_deg"])[frame])
    meshes = _plot_meshes(run, [kinematics_of(run).at_angles(np.array([angle]))[0]])
    parts = [str(paths["parts"][j]) for j in sel]
    text = ", ".join(f"{r.line_id} ({r.bone}, {r.inside_length_mm:.1f} mm)" for r in worst.itertuples())
    return _figure("Anatomical checks", "anatomy_penetrating_lines",
                   f"Lines passing through a bone by more than {tolerance_mm:g} mm, drawn at "
                   f"{angle:g} deg with the bones: {text} (length inside at each line's worst frame).",
                   P.model_views(np.asarray(paths["points_m"][frame])[sel], None, parts,
                                 title=f"Penetrating lines at {angle:g} deg",
                                 meshes=meshes[0] if meshes else None))


def _r_verdict(value: float) -> str:
    return "agrees" if value >= 0.7 else "partly" if value >= 0.3 else "disagrees"


def emg_rows(cmp: pd.DataFrame, *, run: Run | None = None, emg_curves: dict | None = None,
             simulation: pd.DataFrame | None = None, others: pd.DataFrame | None = None) -> pd.DataFrame:
    """Rows of validation.csv from the EMG comparison (Section 9.5), each with its ``path_model``.

    Always: Pearson r of the run's part force and activation, with the onsets, per part.  Given
    ``emg_curves`` (movement -> :func:`~msk_pipeline.validation.emg.mean_emg_curves`) and
    ``simulation`` (simulation.csv), also, for the run's path model and for each path model in
    ``others`` (forces of :func:`other_path_models`): the MSE skill score of the normalised part force
    against a sin(theta) ramp (``emg_skill_vs_sin``) and against the movement-axis component of the
    required moment of ``run``'s simulation.npz (``emg_skill_vs_moment``), the Pearson r of the other
    path models, and the order of the three parts per angle bin against the EMG's
    (``emg_order_agreement``, ``emg_order_kendall_tau``); and the baselines' own Pearson r
    (``emg_pearson_r_sin``, ``emg_pearson_r_moment``, path_model '').
    """
    own = run.config.paths.model if run is not None else ""
    cite = "Seth et al. 2019, CC BY 4.0"
    rows = []
    for r in cmp[cmp["line_id"].isna() | (cmp["line_id"] == "")].itertuples() if "line_id" in cmp else []:
        for quantity, value in (("emg_pearson_r_force", r.pearson_r_force),
                                ("emg_pearson_r_activation", r.pearson_r_activation)):
            rows.append({"source": "seth2019_emg", "role": "validation", "movement": r.movement, "part": r.part,
                         "line_id": "", "quantity": quantity, "units": "-", "model_value": value,
                         "n_points": r.n_bins, "fraction_inside": r.onoff_agreement,
                         "peak_angle_model_deg": r.onset_force_deg, "peak_angle_ref_deg": r.onset_emg_deg,
                         "verdict": _r_verdict(value), "path_model": own,
                         "caveat": "Pearson r of the normalised part force (or activation) and the normalised "
                                   "EMG envelope over elevation; fraction_inside = on/off agreement; peak_angle_* "
                                   f"= onset angles (model, EMG); {cite}"})
    if not emg_curves or simulation is None:
        return pd.DataFrame(rows)
    moment = None
    if run is not None and (Path(run.folder) / "simulation.npz").exists():
        npz = RunFolder(run.folder).read_npz("simulation.npz")
        moment = E.axis_moment_curve(npz["angles_deg"], npz["required_moment_nm"], kinematics_of(run).axis)
    forces = {own: simulation}
    if others is not None and len(others):
        f = others[others["quantity"] == "force"]
        forces.update({pm: g.rename(columns={"value": "force_n"}) for pm, g in f.groupby("path_model", sort=True)})
    baseline_name = {"sin": "sin(theta)", "moment": "required movement-axis moment"}
    skill_note = ("MSE skill score 1 - MSE(model, EMG) / MSE({}, EMG) of the normalised part force at the EMG bins "
                  "(> 0: better than the baseline; docs/interpretation.md, 'EMG skill'); peak_angle_* = onset "
                  f"angles (model, EMG); {cite}")
    order_note = ("order of the normalised part forces AC, CL, SC against the normalised EMG of the middle, "
                  "anterior, posterior deltoid per 5-deg bin: {}; " + cite)
    for mov in sorted(set(simulation["movement"]) & set(emg_curves)):
        skills = {}
        for pm, table in forces.items():
            curves = E.force_curves_of(table, movement=mov)
            skills[pm] = skill = E.skill_against_baselines(emg_curves[mov], curves, movement=mov, moment=moment)
            for s in skill.to_dict("records"):
                base = {"source": "seth2019_emg", "role": "validation", "movement": mov, "part": s["part"],
                        "line_id": "", "units": "-", "n_points": s["n_bins"], "path_model": pm,
                        "peak_angle_model_deg": s["onset_force_deg"], "peak_angle_ref_deg": s["onset_emg_deg"]}
                for b, name in baseline_name.items():
                    if f"skill_vs_{b}" in s:
                        value = s[f"skill_vs_{b}"]
                        rows.append({**base, "quantity": f"emg_skill_vs_{b}", "model_value": value,
                                     "verdict": "n/a" if not np.isfinite(value) else
                                     "agrees" if value > 0 else "disagrees", "caveat": skill_note.format(name)})
                if pm != own:
                    rows.append({**base, "quantity": "emg_pearson_r_force", "model_value": s["pearson_r_force"],
                                 "verdict": _r_verdict(s["pearson_r_force"]),
                                 "caveat": f"Pearson r of the normalised part force and the normalised EMG; {cite}"})
            order = E.order_agreement(emg_curves[mov], curves, movement=mov)
            for quantity, value, good, fair, what in (
                    ("emg_order_agreement", order["fraction_same_order"], 0.8, 0.4,
                     "share of bins with the same strict order"),
                    ("emg_order_kendall_tau", order["mean_kendall_tau"], 0.6, 0.2, "mean Kendall tau-b over the bins")):
                rows.append({"source": "seth2019_emg", "role": "validation", "movement": mov, "part": "",
                             "line_id": "", "quantity": quantity, "units": "-", "model_value": value,
                             "n_points": order["n_bins"], "path_model": pm,
                             "verdict": "n/a" if not np.isfinite(value) else "agrees" if value >= good else
                             "partly" if value >= fair else "disagrees", "caveat": order_note.format(what)})
        # the baselines' own r: the same for every path model (read from the run's own skill table)
        for s in skills[own].to_dict("records"):
            for b, name in baseline_name.items():
                if f"pearson_r_{b}" in s:
                    rows.append({"source": "seth2019_emg", "role": "validation", "movement": mov, "part": s["part"],
                                 "line_id": "", "quantity": f"emg_pearson_r_{b}", "units": "-",
                                 "model_value": s[f"pearson_r_{b}"], "n_points": s["n_bins"], "path_model": "",
                                 "peak_angle_ref_deg": s["onset_emg_deg"], "verdict": _r_verdict(s[f"pearson_r_{b}"]),
                                 "caveat": f"Pearson r of the baseline ({name}, normalised) and the normalised EMG: "
                                           f"what r gives a curve with no muscle model in it; {cite}"})
    return pd.DataFrame(rows)


def anatomy_rows(anatomy: dict, movement: str) -> pd.DataFrame:
    """Rows of validation.csv from the anatomical checks (role ``anatomy``)."""
    rows = []
    for r in anatomy["anatomy_envelope"].itertuples():
        rows.append({"source": "anatomy_envelope", "role": "anatomy", "movement": movement, "part": r.part,
                     "line_id": r.line_id, "quantity": "inside_share_rest", "units": "-",
                     "model_value": r.inside_share, "max_excursion": r.max_outside_mm,
                     "verdict": "agrees" if r.inside_share >= 0.9 else "partly" if r.inside_share >= 0.5
                     else "disagrees", "caveat": "share of the rest-pose path inside the part's envelope "
                     "(Section 9.1); max_excursion = largest distance outside, mm"})
    for r in anatomy["anatomy_penetration_summary"].itertuples():
        rows.append({"source": "anatomy_penetration", "role": "anatomy", "movement": movement, "part": "",
                     "line_id": r.worst_line_id, "quantity": f"inside_{r.bone}_mm", "units": "mm",
                     "model_value": r.max_inside_length_mm, "max_excursion": r.max_depth_mm,
                     "verdict": "agrees" if r.n_frames_penetrating == 0 else "disagrees",
                     "caveat": f"{r.n_lines_penetrating} line(s) in {r.n_frames_penetrating} frame(s) pass "
                     f"through the {r.bone} by more than 0.5 mm (Figs. 8.10, 8.14)"})
    for r in anatomy["anatomy_attachments"].itertuples():
        verdict = "agrees" if (r.in_region is not False and r.distance_mm <= 3.0) else "disagrees"
        rows.append({"source": "anatomy_attachments", "role": "anatomy", "movement": movement, "part": "",
                     "line_id": r.line_id, "quantity": f"{r.attachment}_distance_to_{r.bone}_mm", "units": "mm",
                     "model_value": r.distance_mm, "verdict": verdict,
                     "caveat": f"region {r.region or '-'}: {r.in_region} (Section 9.2)"})
    return pd.DataFrame(rows)


def run_validate(run: Run, *, reference_dir: str | Path | None = DEFAULT_REFERENCE_DIR, user_dirs=None,
                 with_other_path_models: bool = True) -> list[Path]:
    """Validate one run; returns the paths written (run-folder validation.csv, report files)."""
    folder = RunFolder(run.folder)
    lengths = folder.read_csv("lengths.csv")
    inputs = {"lengths.csv": folder.hash_of("lengths.csv")}
    opt = {}
    for name in OPTIONAL:
        opt[name] = _read_optional(folder, name)
        if opt[name] is not None:
            inputs[name] = folder.hash_of(name)
    sens = {}
    for name in SENSITIVITY:
        if (folder.root / name).exists():
            sens[name] = folder.read_csv(name)
            inputs[name] = folder.hash_of(name)
    curves = model_curves(lengths=lengths, moment_arms=opt["moment_arms.csv"], simulation=opt["simulation.csv"])
    if user_dirs is None:
        user_dirs = [REPO / "data" / "reference" / "user", run.config_path.parent / "references"]
    references = load_references(reference_dir=reference_dir, user_dirs=user_dirs)
    metrics = validate_curves(curves, references)
    summary = summarise(metrics[metrics["role"] == "validation"])
    notes = []
    anatomy = None
    if run.subject.meshes is not None and opt["paths.npz"] is not None:
        from msk_pipeline.stages.anatomy import anatomical_checks
        try:
            anatomy = anatomical_checks(run, opt["paths.npz"])
        except MskError as exc:
            notes.append(f"anatomical checks not run: {exc}")
        if anatomy is not None:
            metrics = pd.concat([metrics, anatomy_rows(anatomy, run.config.movement.name)], ignore_index=True)

    emg_table_path = (Path(reference_dir) if reference_dir else DEFAULT_REFERENCE_DIR) / "emg" / \
        "seth2019_emg_by_elevation.csv"
    emg_curves, model_emg, emg_cmp, onsets = {}, {}, None, None
    sim = opt["simulation.csv"]
    if emg_table_path.exists() and sim is not None:
        table = pd.read_csv(emg_table_path)
        rows = []
        for mov in sorted(sim["movement"].unique()):
            emg_curves[mov] = E.mean_emg_curves(table, movement=mov)
            model_emg[mov] = E.model_part_curves(sim, movement=mov)
            rows.append(E.compare_emg(emg_curves[mov], model_emg[mov], movement=mov))
        emg_cmp = pd.concat(rows, ignore_index=True) if rows else None
        on_path = emg_table_path.parent / "seth2019_emg_onsets.csv"
        if on_path.exists():
            o = pd.read_csv(on_path)
            o = o[np.isclose(o["load_kg"], 0.0)]
            onsets = o.groupby(["movement", "muscle", "part"], sort=True)["onset_minus_movement_onset_s"].agg(
                ["mean", "min", "max"]).reset_index()
            onsets["wickham2010_md_abduction_s"] = np.where(
                (onsets["muscle"] == "MD") & (onsets["movement"] == "abduction"), E.WICKHAM_2010_MD_ONSET_S, np.nan)
    elif sim is None:
        notes.append("simulation.csv missing: forces and the EMG comparison are not validated")

    own_model = run.config.paths.model
    metrics["path_model"] = own_model

    others = None
    if with_other_path_models:
        try:
            others, more, lift_off = other_path_models(run, model_of(run), with_forces=sim is not None)
            notes += more
        except (MskError, ImportError, ValueError) as exc:
            notes.append(f"other path models not compared: {exc}")
    differences = None
    if others is not None and not others.empty:
        differences = path_model_differences(others, lengths, sim)
        if run.config.paths.model != "obstacle_set" and lift_off:
            differences["obstacle_lift_off_deg"] = np.where(
                differences["path_model"] == "obstacle_set", differences["line_id"].map(lift_off), np.nan)
    if emg_cmp is not None and not emg_cmp.empty:
        metrics = pd.concat([metrics, emg_rows(emg_cmp, run=run, emg_curves=emg_curves, simulation=sim,
                                               others=others)], ignore_index=True)
    model_arms = path_model_arms(lengths, others, own_model)
    shares = path_model_corridor_shares(model_arms, references, opt["crossings.csv"])
    metrics = pd.concat([metrics, shares], ignore_index=True)
    headline = crossing_headline(run, opt["crossings.csv"], shares, model_arms, references)
    if opt["crossings.csv"] is None:
        notes.append("crossings.csv missing (rerun `msk simulate`): torus-plane crossings not marked")
    figures, more = build_figures(curves, references, others, emg_curves, model_emg, run=run,
                                  paths=opt["paths.npz"], crossings=opt["crossings.csv"], model_arms=model_arms)
    notes += more
    if anatomy is not None:
        try:
            fig = offending_lines_figure(run, opt["paths.npz"], anatomy["anatomy_penetration"])
        except (MskError, KeyError, ValueError, ImportError) as exc:
            notes.append(f"figure of the penetrating lines skipped: {exc}")
            fig = None
        if fig is not None:
            figures.append(fig)
    report_dir = Path(run.report_folder)
    for png in sorted(folder.root.glob("sensitivity*.png")):
        figures.append(Figure(section="Sensitivity", name=png.stem, caption=f"{png.name} (sensitivity stage)",
                              png=png.read_bytes()))

    # artefacts
    out_csv = metrics.sort_values(["role", "source", "quantity", "movement", "part", "line_id", "path_model"],
                                  kind="stable")
    written = [folder.write_csv("validation.csv", out_csv, stage=STAGE, inputs=inputs,
                                config_sha256=config_hash(run.config))]
    extra = dict(anatomy or {})
    if differences is not None:
        extra["path_model_differences"] = differences
    for name, table in extra.items():
        written.append(folder.write_csv(f"{name}.csv", table, stage=STAGE, inputs=inputs,
                                        config_sha256=config_hash(run.config)))
    written.append(atomic_write_bytes(report_dir / "validation.csv", csv_bytes(out_csv)))
    for fig in figures:
        written.append(atomic_write_bytes(report_dir / "figures" / f"{fig.name}.png", fig.png))
        if fig.svg is not None:
            written.append(atomic_write_bytes(report_dir / "figures" / f"{fig.name}.svg", fig.svg))
    manifest = folder.load()["artefacts"]
    input_table = pd.DataFrame([{"artefact": k, "stage": v.get("stage"), "sha256": v.get("sha256")}
                                for k, v in sorted(manifest.items())])
    refs_used = references.groupby("source", sort=True).agg(
        citation=("citation", "first"), caveat=("caveat", lambda s: "; ".join(sorted({c for c in s if c})))
    ).reset_index()
    repro_md = REPO / "docs" / "reproduction.md"
    content = ReportContent(
        run_name=run.config.name, date=report_date(), package_version=__version__,
        config_text=yaml.safe_dump(run.config.model_dump(mode="json"), sort_keys=True)
        + f"# subject: {run.subject.name} ({run.subject.citation})\n",
        inputs=input_table, summary=summary, metrics=out_csv, reproduction=_reproduction(metrics),
        references=refs_used, figures=figures, emg_comparison=emg_cmp, emg_onsets=onsets,
        reproduction_markdown=repro_md.read_text() if repro_md.exists() else None,
        derived_parameters=opt["derived_parameters.csv"], sensitivity=sens, notes=notes, headline=headline,
        extra_tables={"path_model_corridor_shares": shares[shares["line_id"] == ""][
                          ["path_model", "movement", "part", "quantity", "n_points", "fraction_inside", "verdict"]],
                      **({"path_model_differences": differences} if differences is not None else {}),
                      **{k: v for k, v in (anatomy or {}).items() if k != "anatomy_penetration"}})
    written.append(atomic_write_text(report_dir / "report.html", render_report(content)))
    return written
