"""The stages in order, and make-like reruns of only what changed."""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from pathlib import Path

from msk_pipeline.config.load import Run
from msk_pipeline.errors import ConfigError, Diagnostics
from msk_pipeline.io.atomic import sha256_file
from msk_pipeline.io.manifest import RunFolder


@dataclass(frozen=True)
class Stage:
    name: str            # CLI name
    module: str          # msk_pipeline.stages.<module>
    function: str        # run function taking a Run
    outputs: tuple[str, ...]
    needs_meshes: bool = False
    help: str = ""
    in_run: bool = True  # run by `msk run` (export-osim is not: it is asked for by name)

    def load(self):
        return getattr(importlib.import_module(f"msk_pipeline.stages.{self.module}"), self.function)


STAGES: tuple[Stage, ...] = (
    Stage("clean-mesh", "clean_mesh", "run_clean_mesh", ("mesh_report.csv",), True,
          "Repair and remesh the subject's raw meshes; writes meshes/*.ply and mesh_report.csv."),
    Stage("attachments", "attachments", "run_attachments", ("attachments.csv", "pcsa.csv", "frames.csv"), True,
          "PCSA, number of lines, and attachment points by k-means; writes attachments.csv, pcsa.csv, frames.csv."),
    Stage("tori", "tori", "run_tori", ("tori.csv", "bone_ellipse.csv"), True,
          "Torus centres and radii from the muscle sections in the joint plane; writes tori.csv, bone_ellipse.csv."),
    Stage("simulate", "simulate", "run_simulate",
          ("paths.npz", "lengths.csv", "simulation.npz", "simulation.csv", "moments.csv",
           "derived_parameters.csv", "diagnostics.csv", "crossings.csv"), False,
          "Paths, inverse dynamics and static optimisation; writes paths.npz, lengths.csv, simulation.npz/csv, "
          "moments.csv, derived_parameters.csv, diagnostics.csv, crossings.csv."),
    Stage("moment-arms", "moment_arms", "run_moment_arms", ("moment_arms.csv",), False,
          "Moment arms by polynomial fit, finite differences and line of action; writes moment_arms.csv."),
    Stage("validate", "validate", "run_validate", ("validation.csv",), False,
          "Compare with literature, published models and EMG; writes validation.csv and reports/<run>/report.html."),
    Stage("export-osim", "export_osim", "run_export_osim", ("osim_export.csv", "osim_fit.csv"), False,
          "OpenSim model, movement and results; writes exports/<run>/<run>.osim, .mot, *.sto "
          "(beside the output root) and osim_export.csv, osim_fit.csv.", in_run=False),
    Stage("sensitivity", "sensitivity", "run_sensitivity",
          ("sensitivity_failures.csv",), False,
          "One-at-a-time, Sobol and Morris sensitivity; writes sensitivity_*.csv and plots."),
)
STAGE_BY_NAME = {s.name: s for s in STAGES}


def has_meshes(run: Run) -> bool:
    return run.subject.meshes is not None


def is_fresh(run: Run, stage: Stage) -> bool:
    """True when the stage's outputs exist, are intact, and were made from the current inputs.

    An input recorded in an output's manifest entry is either another artefact
    of the run folder (compared with its current manifest hash) or a file
    (compared with its current content hash); the subject file and the run
    config are always inputs.  An output whose stage did not finish (killed,
    or run outside :func:`run_stage`) has no ``run_config_sha256`` and is not
    fresh.
    """
    folder = RunFolder(run.folder)
    manifest = folder.load()["artefacts"]
    from msk_pipeline import __version__
    config_digest = sha256_file(run.config_path)
    subject_digest = sha256_file(run.subject_path)
    for name in stage.outputs:
        entry = manifest.get(name)
        target = run.folder / name
        if entry is None or not target.is_file() or entry.get("package_version") != __version__:
            return False
        if sha256_file(target) != entry.get("sha256"):
            return False
        for key, digest in (entry.get("inputs") or {}).items():
            if key in manifest:
                if manifest[key].get("sha256") != digest:
                    return False
            elif key == "subject":
                if subject_digest != digest:
                    return False
            elif key == "config":
                if config_digest != digest:
                    return False
            elif Path(key).is_file():
                if sha256_file(key) != digest:
                    return False
        if entry.get("run_config_sha256") != config_digest:
            return False
        if entry.get("subject_sha256") not in (None, subject_digest):
            return False
    return True


def record_run_config(run: Run, stage: Stage, diagnostics: Diagnostics | None = None) -> None:
    """Tie the stage's outputs to the run config and subject file that produced them.

    Also records the stage's diagnostics (one line per kind) so that a rerun
    that finds the outputs fresh can still report them (and ``--strict`` can
    still refuse them).
    """
    folder = RunFolder(run.folder)
    data = folder.load()
    digest = sha256_file(run.config_path)
    subject_digest = sha256_file(run.subject_path)
    summary = diagnostics.summary() if diagnostics else []
    n_items = len(diagnostics.items) if diagnostics else 0
    for name in stage.outputs:
        if name in data["artefacts"]:
            data["artefacts"][name]["run_config_sha256"] = digest
            data["artefacts"][name]["subject_sha256"] = subject_digest
            data["artefacts"][name]["diagnostics"] = summary
            data["artefacts"][name]["n_diagnostics"] = n_items
    folder._save(data)


def recorded_diagnostics(run: Run, stage: Stage) -> tuple[int, list[str]]:
    """(number of cases, summary lines) recorded by the last complete run of ``stage``."""
    artefacts = RunFolder(run.folder).load()["artefacts"]
    for name in stage.outputs:
        entry = artefacts.get(name)
        if entry and entry.get("n_diagnostics"):
            return int(entry["n_diagnostics"]), list(entry.get("diagnostics") or [])
    return 0, []


def run_stage(run: Run, stage: Stage, **kwargs) -> tuple[list, Diagnostics, float]:
    """Run one stage; returns what it wrote, its diagnostics and the time it took.

    A :class:`ConfigError` raised by a stage without naming a file is about
    the subject (the run config was validated on loading): it gets the
    subject file's name.
    """
    start = time.perf_counter()
    try:
        result = stage.load()(run, **kwargs)
    except ConfigError as exc:
        if exc.file is None:
            raise ConfigError(exc.message, file=str(run.subject_path), field=exc.field) from exc
        raise
    written, diag = (result if isinstance(result, tuple) else (result, Diagnostics()))
    if written:
        record_run_config(run, stage, diag)
    return list(written or []), diag, time.perf_counter() - start
