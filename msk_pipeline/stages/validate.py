"""Stage ``validate``: compare a run with references, EMG and the thesis; write the report.

Reads the run's artefacts (hash-checked; ``lengths.csv`` required) and, for a mesh subject, its
cleaned meshes; computes the other path models of the subject; hands all to the comparisons of
:mod:`msk_pipeline.validation` and its figure catalogue (:mod:`~msk_pipeline.validation.figures`);
writes ``validation.csv`` (and the anatomy and path-model tables) into the run folder, and
``report.html``, ``validation.csv`` and ``figures/*.png|svg`` into ``run.report_folder``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from msk_pipeline import __version__
from msk_pipeline.config.load import Run
from msk_pipeline.config.run import RecordedMovementConfig
from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.errors import ArtefactError, MskError
from msk_pipeline.io.atomic import atomic_write_bytes, atomic_write_text, csv_bytes, sha256_file
from msk_pipeline.io.cache import ValueCache
from msk_pipeline.io.manifest import RunFolder, config_hash
from msk_pipeline.io.progress import Progress, no_progress
from msk_pipeline.model.comparison import other_path_models, path_model_differences
from msk_pipeline.model.simulation import kinematics_of
from msk_pipeline.model.warnings import run_warnings
from msk_pipeline.stages.anatomy import subject_meshes
from msk_pipeline.stages.inputs import model_of
from msk_pipeline.validation import anatomy as A
from msk_pipeline.validation import emg as E
from msk_pipeline.validation import emg_trial as ET
from msk_pipeline.validation import interactive as I
from msk_pipeline.validation import metrics as M
from msk_pipeline.validation import recorded as R
from msk_pipeline.validation import report as T
from msk_pipeline.validation.figures import FigureInputs, build_figures
from msk_pipeline.validation.references import DEFAULT_REFERENCE_DIR, emg_references, load_references

STAGE = "validate"
OPTIONAL = ("moment_arms.csv", "simulation.csv", "derived_parameters.csv", "paths.npz", "crossings.csv",
            "moments.csv", "plausibility.csv", "sensitivity_oat.csv", "sensitivity_sobol.csv", "sensitivity_morris.csv")
FORMATS = ("png", "svg")
ORDER = R.ORDER


def user_reference_dirs(run: Run) -> list[Path]:
    """The user's corridor folders: ``reference/user/`` beside the run's output root (``data/reference/user/``
    for the shipped configs) and ``references/`` beside its config (missing ones are skipped)."""
    return [Path(run.folder).parent.parent / "reference" / "user", run.config_path.parent / "references"]


def _read(folder: RunFolder, notes: list[str] | None = None) -> tuple[dict, dict]:
    """The run's artefacts (name -> table or arrays; absent ones left out) and their manifest hashes.

    A sensitivity table that does not pass its check (written by another version, changed since) is left
    out with a note in ``notes``: ``msk run`` does not rerun the sensitivity stage, and the report stands
    without it; any other artefact must pass."""
    t = {"lengths.csv": folder.read_csv("lengths.csv")}
    for name in OPTIONAL:
        if (folder.root / name).exists():
            try:
                t[name] = folder.read_npz(name) if name.endswith(".npz") else folder.read_csv(name)
            except ArtefactError as exc:
                if not name.startswith("sensitivity_") or notes is None:
                    raise
                notes.append(f"{name} left out of the report: {exc} (`msk sensitivity`)")
    return t, {name: folder.hash_of(name) for name in t}


def _anatomy(run: Run, paths: dict | None, notes: list[str], cache: ValueCache) -> tuple[dict | None, dict | None]:
    """The anatomical checks and the bone meshes of a mesh subject (None, None for a tables subject)."""
    if run.subject.meshes is None or paths is None:
        return None, None
    try:
        bones, envelopes, to_global = subject_meshes(run, [str(p) for p in paths["parts"]])
        return A.anatomical_checks(paths, bones, envelopes, to_global, run.subject.meshes.parts,
                                   store=cache), bones
    except MskError as exc:
        notes.append(f"anatomical checks not run: {exc}")
        return None, None


def _other_path_models(run: Run, model: ShoulderModel, t: dict, notes: list[str]):
    """The other path models' lengths (and forces) and their largest differences from the run's own paths."""
    try:
        others, more, lift_off = other_path_models(run, model, with_forces="simulation.csv" in t)
    except (MskError, ImportError, ValueError) as exc:
        notes.append(f"other path models not compared: {exc}")
        return None, None
    notes += more
    if others.empty:
        return others, None
    differences = path_model_differences(others, t["lengths.csv"], t.get("simulation.csv"))
    if run.config.paths.model != "obstacle_set" and lift_off:
        differences["obstacle_lift_off_deg"] = np.where(
            differences["path_model"] == "obstacle_set", differences["line_id"].map(lift_off), np.nan)
    return others, differences


def _moment(folder: RunFolder, run: Run) -> pd.DataFrame | None:
    """The movement-axis required moment of simulation.csv's run (the EMG skill's second baseline)."""
    if not (folder.root / "simulation.npz").exists():
        return None
    npz = folder.read_npz("simulation.npz")
    return E.axis_moment_curve(npz["angles_deg"], npz["required_moment_nm"], kinematics_of(run).axis)


def _warnings(run: Run, t: dict, anatomy: dict | None) -> pd.DataFrame:
    """The plausibility warnings of a configured run (model.warnings; its scapula fixed, the default) from its
    tables (a recorded run's: validation.recorded)."""
    paths = t.get("paths.npz")
    return run_warnings(movement=run.config.movement.name, moments=t.get("moments.csv"),
                        plausibility=t.get("plausibility.csv"),
                        simulation=t.get("simulation.csv"), moment_arms=t.get("moment_arms.csv"),
                        penetration=anatomy.get("anatomy_penetration") if anatomy else None,
                        angles_deg=None if paths is None else paths["angles_deg"],
                        rotation=None if paths is None else paths["rotation"])


def _write(run: Run, folder: RunFolder, inputs: dict, tables: dict, figures: list) -> list[Path]:
    """The tables into the run folder, validation.csv and the figures into the report folder."""
    written = [folder.write_csv(f"{name}.csv", table, stage=STAGE, inputs=inputs, config_sha256=config_hash(run.config))
               for name, table in tables.items()]
    report_dir = Path(run.report_folder)
    written.append(atomic_write_bytes(report_dir / "validation.csv", csv_bytes(tables["validation"])))
    for fig in figures:
        for fmt, data in (("png", fig.png), ("svg", fig.svg)):
            if data is not None:
                written.append(atomic_write_bytes(report_dir / "figures" / f"{fig.name}.{fmt}", data))
    return written


def _trial_emg(run: Run, sim: dict) -> tuple[ET.EmgRecording | None, dict[str, str], dict[str, str]]:
    """The trial's EMG (``movement.emg``; None without it), its channels and ``{"emg": sha256}`` (recorded
    among validation.csv's inputs, so that editing the EMG file makes the stage stale)."""
    cfg = run.config.movement
    if not isinstance(cfg, RecordedMovementConfig) or cfg.emg is None:
        return None, {}, {}
    path = run.emg_path
    assert path is not None
    channels = R.emg_channels(cfg.emg.channels, sim["parts"])
    return (ET.read_emg(path, list(channels.values()), rate_hz=cfg.emg.rate_hz), channels,
            {"emg": sha256_file(path)})


def _validate_recorded(run: Run, folder: RunFolder, t: dict, inputs: dict) -> list[Path]:
    """The report of a recorded run (validation.recorded): its summary, warnings and figures against time."""
    sim = folder.read_npz("simulation.npz", expect_stage="simulate")
    movement = str(np.asarray(sim["movement"]).reshape(-1)[0])
    emg, channels, emg_hash = _trial_emg(run, sim)
    v = R.validate_recorded(sim, t, movement=movement, own=run.config.paths.model, emg=emg, channels=channels,
                            whole_trial=getattr(run.config.movement, "window", "whole") == "whole", formats=FORMATS)
    inputs = {**inputs, "simulation.npz": folder.hash_of("simulation.npz"), **emg_hash}
    written = _write(run, folder, inputs, {"validation": v.table, "warnings": v.warnings}, v.figures)
    content = R.recorded_report(v, run_name=run.config.name, date=T.report_date(), package_version=__version__,
                                config_text=_config_text(run), inputs=_inputs_table(folder), facts=T.run_facts(run),
                                tables=t)
    return [*written, atomic_write_text(Path(run.report_folder) / "report.html", T.render_report(content))]


def _config_text(run: Run) -> str:
    return (yaml.safe_dump(run.config.model_dump(mode="json"), sort_keys=True)
            + f"# subject: {run.subject.name} ({run.subject.citation})\n")


def _inputs_table(folder: RunFolder) -> pd.DataFrame:
    return pd.DataFrame([{"artefact": k, "stage": v.get("stage"), "sha256": v.get("sha256")}
                         for k, v in sorted(folder.load()["artefacts"].items())])


#: the checks of the validate stage, in order (what ``progress`` names)
CHECKS = ("references", "curves", "anatomy", "EMG", "other path models", "figures", "tables", "report")


def run_validate(run: Run, *, reference_dir: str | Path | None = DEFAULT_REFERENCE_DIR, user_dirs=None,
                 with_other_path_models: bool = True, progress: Progress = no_progress) -> list[Path]:
    """Validate one run; returns the paths written (run-folder tables, report files).

    ``progress(check, done, total)`` is called before each of :data:`CHECKS` and once at the end."""
    folder, own, notes = RunFolder(run.folder), run.config.paths.model, list[str]()
    step = iter(range(len(CHECKS)))

    def check() -> None:
        k = next(step)
        progress(CHECKS[k], k, len(CHECKS))

    t, inputs = _read(folder, notes)
    if run.config.movement.kind == "recorded":
        return _validate_recorded(run, folder, t, inputs)
    check()
    sim, crossings = t.get("simulation.csv"), t.get("crossings.csv")
    references = load_references(reference_dir=reference_dir,
                                 user_dirs=user_reference_dirs(run) if user_dirs is None else user_dirs)
    from msk_pipeline.validation.opensim_results import opensim_result_references  # a user's OpenSim .sto runs
    if not (osim_refs := opensim_result_references(user_reference_dirs(run) if user_dirs is None else user_dirs)).empty:
        references = pd.concat([references, osim_refs], ignore_index=True)
    check()
    curves = M.model_curves(lengths=t["lengths.csv"], moment_arms=t.get("moment_arms.csv"), simulation=sim)
    metrics = M.validate_curves(curves, references)
    summary = M.summarise(metrics[metrics["role"] == "validation"])
    check()
    cache = ValueCache(run.output_root, STAGE)     # what depends on the subject alone (io.cache)
    anatomy, bones = _anatomy(run, t.get("paths.npz"), notes, cache)
    check()
    emg_table, onsets = emg_references(reference_dir or DEFAULT_REFERENCE_DIR)
    emg = E.compare_run(emg_table, sim, onsets) if emg_table is not None and sim is not None else None
    if sim is None:
        notes.append("simulation.csv missing: forces and the EMG comparison are not validated")
    model = model_of(run)
    check()
    others, differences = _other_path_models(run, model, t, notes) if with_other_path_models else (None, None)
    model_arms = M.path_model_arms(t["lengths.csv"], others, own)
    shares = M.path_model_corridor_shares(model_arms, references, crossings)
    rows = [metrics, A.anatomy_rows(anatomy, run.config.movement.name) if anatomy else None]
    metrics = pd.concat(rows, ignore_index=True).assign(path_model=own)
    if emg is not None and emg.table is not None and not emg.table.empty:
        metrics = pd.concat([metrics, E.emg_rows(emg.table, own=own, emg_curves=emg.curves, simulation=sim,
                                                 others=others, moment=_moment(folder, run))], ignore_index=True)
    metrics = pd.concat([metrics, shares], ignore_index=True)
    out_csv = metrics.sort_values(ORDER, kind="stable")
    if crossings is None:
        notes.append("crossings.csv missing (rerun `msk simulate`): torus-plane crossings not marked")
    check()
    figures, more = build_figures(FigureInputs(
        curves, references, movement=run.config.movement.name, own=own, others=others, emg=emg,
        crossings=crossings, model_arms=model_arms, model=model, kinematics=kinematics_of(run),
        paths=t.get("paths.npz"), bones=bones, penetration=anatomy["anatomy_penetration"] if anatomy else None,
        moments=t.get("moments.csv")),
        formats=FORMATS, cache=cache)
    figures += [T.Figure(section="Sensitivity", name=png.stem, caption=f"{png.name} (sensitivity stage)",
                         png=png.read_bytes()) for png in sorted(folder.root.glob("sensitivity*.png"))]
    compared = {} if differences is None else {"path_model_differences": differences}
    check()
    warnings = _warnings(run, t, anatomy)
    written = _write(run, folder, inputs, {"validation": out_csv, "warnings": warnings, **(anatomy or {}), **compared},
                     figures)
    check()
    thesis = T.is_thesis_subject(run.subject)
    view, view_caption = I.view_html(t.get("paths.npz"), bones, cache=cache)
    content = T.ReportContent(
        run_name=run.config.name, date=T.report_date(), package_version=__version__,
        config_text=_config_text(run), inputs=_inputs_table(folder), summary=summary, metrics=out_csv,
        warnings=warnings, reproduction=T.reproduction_table(metrics),
        references=T.reference_list(references), figures=figures,
        emg_comparison=None if emg is None else emg.table, emg_onsets=None if emg is None else emg.onsets,
        reproduction_markdown=T.reproduction_markdown() if thesis else None, thesis_subject=thesis,
        derived_parameters=t.get("derived_parameters.csv"),
        sensitivity={k: v for k, v in t.items() if k.startswith("sensitivity_")}, notes=notes + more,
        headline=T.crossing_headline(run, crossings, shares, model_arms, references),
        extra_tables={"path_model_corridor_shares": shares[shares["line_id"] == ""][
            ["path_model", "movement", "part", "quantity", "n_points", "fraction_inside", "verdict"]],
            **compared, **{k: v for k, v in (anatomy or {}).items() if k != "anatomy_penetration"}},
        **T.run_facts(run), results=T.run_results(sim, t.get("moments.csv")), interactive=view,
        interactive_caption=view_caption)
    written.append(atomic_write_text(Path(run.report_folder) / "report.html", T.render_report(content)))
    progress("done", len(CHECKS), len(CHECKS))
    return written
