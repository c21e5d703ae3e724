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
from msk_pipeline.core.model import A_REST
from msk_pipeline.core.obstacle_set import FLAG_INACTIVE
from msk_pipeline.errors import MskError
from msk_pipeline.io.atomic import atomic_write_bytes, atomic_write_text, csv_bytes
from msk_pipeline.io.manifest import RunFolder, config_hash
from msk_pipeline.stages.model_build import build_model
from msk_pipeline.stages.simulate import forces_for_paths, kinematics_of, paths_of
from msk_pipeline.validation import emg as E
from msk_pipeline.validation import plots as P
from msk_pipeline.validation.metrics import model_curves, summarise, validate_curves
from msk_pipeline.validation.references import DEFAULT_REFERENCE_DIR, load_references
from msk_pipeline.validation.report import Figure, ReportContent, render_report, report_date

STAGE = "validate"
REPO = Path(__file__).resolve().parents[2]
OPTIONAL = ("moment_arms.csv", "simulation.csv", "derived_parameters.csv", "paths.npz")
SENSITIVITY = ("sensitivity_oat.csv", "sensitivity_sobol.csv", "sensitivity_morris.csv")
OTHER_PATH_MODELS = ("straight", "via_point", "obstacle_set")


def _read_optional(folder: RunFolder, name: str):
    if not (folder.root / name).exists():
        return None
    return folder.read_npz(name) if name.endswith(".npz") else folder.read_csv(name)


def other_path_models(run: Run, *, with_forces: bool = True) -> tuple[pd.DataFrame, list[str], dict[str, float]]:
    """Lengths (and forces) of the other path models on the run's subject and movement (long table).

    Also returns the notes on the path models that could not be compared and, per line, the
    first angle [deg] at which its obstacle-set path lifts off its obstacle (NaN: never; empty
    when the obstacle set was not computed).
    """
    notes, frames, lift_off = [], [], {}
    model = build_model(run)
    kin = kinematics_of(run)
    parts = np.array(model.line_parts)
    for pm in OTHER_PATH_MODELS:
        try:
            res = paths_of(run, model, kin.rotation, path_model=pm, with_points=False)
        except (ImportError, NotImplementedError, MskError, ValueError) as exc:
            notes.append(f"path model {pm!r} not compared: {exc.__class__.__name__}: {exc}")
            continue
        if pm == "obstacle_set":
            off = (res.flags & FLAG_INACTIVE) != 0
            lift_off = {lid: (float(kin.angles_deg[np.argmax(off[:, j])]) if off[:, j].any() else np.nan)
                        for j, lid in enumerate(model.line_ids)}
        quantities = {"length": res.lengths * 1000.0}
        if with_forces:
            try:
                quantities["force"] = forces_for_paths(run, model, kin, res).total_force_n
            except (MskError, ValueError, np.linalg.LinAlgError) as exc:
                notes.append(f"forces of path model {pm!r} not computed: {exc}")
        for q, values in quantities.items():
            f, n = values.shape
            frames.append(pd.DataFrame({
                "path_model": pm, "movement": kin.movement, "angle_deg": np.repeat(kin.angles_deg, n),
                "line_id": np.tile(np.array(model.line_ids), f), "part": np.tile(parts, f), "quantity": q,
                "value": values.reshape(-1)}))
    out = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=["path_model", "movement", "angle_deg", "line_id", "part", "quantity", "value"])
    return out, notes, lift_off


def path_model_differences(others: pd.DataFrame, lengths: pd.DataFrame,
                           simulation: pd.DataFrame | None) -> pd.DataFrame:
    """Per other path model and line: the largest difference from this run's model in length (and
    force) and the angle where it occurs."""
    own = {"length": lengths.set_index(["angle_deg", "line_id"])["length_mm"]}
    if simulation is not None:
        own["force"] = simulation.set_index(["angle_deg", "line_id"])["force_n"]
    rows = []
    for (pm, q, lid), g in others.groupby(["path_model", "quantity", "line_id"], sort=True):
        if q not in own:
            continue
        ref = own[q].reindex(list(zip(g["angle_deg"], g["line_id"]))).to_numpy(float)
        diff = g["value"].to_numpy(float) - ref
        if not np.isfinite(diff).any():
            continue
        i = int(np.nanargmax(np.abs(diff)))
        rows.append({"path_model": pm, "quantity": q, "line_id": lid, "part": g["part"].iloc[0],
                     "max_abs_difference": float(abs(diff[i])), "signed_difference": float(diff[i]),
                     "at_angle_deg": float(g["angle_deg"].iloc[i]),
                     "units": "mm" if q == "length" else "N"})
    return pd.DataFrame(rows)


def _poses(run: Run, paths: dict, angles=(0.0, 45.0, 90.0)):
    """Poses at the frames nearest ``angles``, their humerus rotations (3, 3) and the model.

    A pose is (label, points (n, K, 3), tori global (n, 3), humerus axis (2, 3)).
    """
    kin = kinematics_of(run)
    model = build_model(run)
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
    b = P.figure_bytes(fig, FORMATS)
    return Figure(section=section, name=name, caption=caption, png=b["png"], svg=b.get("svg"))


def build_figures(curves, references, others, emg_curves, model_emg, *, run: Run | None = None,
                  paths: dict | None = None) -> tuple[list[Figure], list[str]]:
    """All figures of the report for the movements present in ``curves``."""
    figs, notes = [], []
    movements = sorted(curves["movement"].unique())
    mnum = {"abduction": ("8_11", "8_12", "8_13"), "flexion": ("8_15", "8_16", "8_17")}
    for mov in movements:
        have = set(curves.loc[curves["movement"] == mov, "quantity"])
        if "force" in have:
            figs.append(_figure("Muscle forces", f"fig9_3_forces_{mov}", f"Line forces in {mov} against the "
                                "Seth 2019 RMR part-force band (a model estimate: activation x F0, humerothoracic "
                                "angle); black: part total. Thesis Fig. 9.3 used literature corridors [2,70,96,98,110].",
                                P.curves_in_corridors(curves, references, movement=mov, quantity="force",
                                                      title=f"Muscle forces, {mov}", sources=["seth2019_rmr_tsm"],
                                                      model_aggregate="part_sum")))
        if "moment_arm" in have:
            num = "9_6" if mov == "abduction" else "9_7"
            figs.append(_figure("Moment arms", f"fig{num}_moment_arms_{mov}", f"Moment arms in {mov} (+ elevates) "
                                "against the pooled corridor of four OpenSim models (grey) and Ackland 2010 "
                                "(mean +/- SD; shoulders after reverse arthroplasty: loose band only).",
                                P.curves_in_corridors(curves, references, movement=mov, quantity="moment_arm",
                                                      title=f"Moment arms, {mov}", sources=["opensim_4models"],
                                                      point_sources=["ackland2010_rtsa"])))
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
                                                         title=f"Forces vs other path models, {mov}")))
        for q, num in zip(("force", "length", "moment_arm"), mnum.get(mov, ("", "", ""))):
            if q in have:
                name = f"fig{num}_{q}_per_line_{mov}" if num else f"{q}_per_line_{mov}"
                figs.append(_figure("Results per line", name, f"{q.replace('_', ' ')} of every line in {mov}.",
                                    P.lines_per_part(curves, movement=mov, quantity=q,
                                                     title=f"{q.replace('_', ' ')} per line, {mov}")))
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


def emg_rows(cmp: pd.DataFrame) -> pd.DataFrame:
    """Rows of validation.csv from the EMG comparison (Section 9.5): Pearson r and onsets per part."""
    rows = []
    for r in cmp[cmp["line_id"].isna() | (cmp["line_id"] == "")].itertuples() if "line_id" in cmp else []:
        for quantity, value in (("emg_pearson_r_force", r.pearson_r_force),
                                ("emg_pearson_r_activation", r.pearson_r_activation)):
            rows.append({"source": "seth2019_emg", "role": "validation", "movement": r.movement, "part": r.part,
                         "line_id": "", "quantity": quantity, "units": "-", "model_value": value,
                         "n_points": r.n_bins, "fraction_inside": r.onoff_agreement,
                         "peak_angle_model_deg": r.onset_force_deg, "peak_angle_ref_deg": r.onset_emg_deg,
                         "verdict": "agrees" if value >= 0.7 else "partly" if value >= 0.3 else "disagrees",
                         "caveat": "Pearson r of the normalised part force (or activation) and the normalised "
                                   "EMG envelope over elevation; fraction_inside = on/off agreement; peak_angle_* "
                                   "= onset angles (model, EMG); Seth et al. 2019, CC BY 4.0"})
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
    from msk_pipeline.validation.opensim_results import opensim_result_references  # a user's OpenSim .sto runs
    if not (own := opensim_result_references(user_dirs)).empty:
        references = pd.concat([references, own], ignore_index=True)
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

    if emg_cmp is not None and not emg_cmp.empty:
        metrics = pd.concat([metrics, emg_rows(emg_cmp)], ignore_index=True)

    others = None
    if with_other_path_models:
        try:
            others, more, lift_off = other_path_models(run, with_forces=sim is not None)
            notes += more
        except (MskError, ImportError, ValueError) as exc:
            notes.append(f"other path models not compared: {exc}")
    differences = None
    if others is not None and not others.empty:
        differences = path_model_differences(others, lengths, sim)
        if run.config.paths.model != "obstacle_set" and lift_off:
            differences["obstacle_lift_off_deg"] = np.where(
                differences["path_model"] == "obstacle_set", differences["line_id"].map(lift_off), np.nan)
    figures, more = build_figures(curves, references, others, emg_curves, model_emg, run=run,
                                  paths=opt["paths.npz"])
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
    out_csv = metrics.sort_values(["role", "source", "quantity", "movement", "part", "line_id"], kind="stable")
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
        derived_parameters=opt["derived_parameters.csv"], sensitivity=sens, notes=notes,
        extra_tables={**({"path_model_differences": differences} if differences is not None else {}),
                      **{k: v for k, v in (anatomy or {}).items() if k != "anatomy_penetration"}})
    written.append(atomic_write_text(report_dir / "report.html", render_report(content)))
    return written
