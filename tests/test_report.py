"""The validate stage and the HTML report on a synthetic run (lengths from the real path core)."""

import base64
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.config.load import load_run_config
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.paths import compute_paths
from msk_pipeline.io.manifest import RunFolder
from msk_pipeline.model.build import build_model
from msk_pipeline.stages import validate as V
from msk_pipeline.validation import plots as P
from msk_pipeline.validation.report import markdown_html

# Synthetic run folders: lengths and moment arms from the real path core on the thesis subject;
# forces are a stand-in (activation grows with the moment arm), so these tests exercise the
# validation code, not the dynamics.
REPO = Path(__file__).resolve().parents[1]
SUBJECT = REPO / "configs" / "subjects" / "thesis_deltoid.yaml"


def make_run(tmp: Path, *, movement: str = "abduction", step_deg: float = 2.0, movements=("abduction", "flexion"),
             with_simulation: bool = True, with_paths: bool = True):
    tmp = Path(tmp)
    cfg = tmp / "configs" / "run.yaml"
    cfg.parent.mkdir(parents=True, exist_ok=True)
    cfg.write_text(f"name: synth\nsubject: {SUBJECT}\nmovement: {{kind: {movement}, step_deg: {step_deg}}}\n"
                   "output: {root: ../data/processed, reports: ../reports}\n")
    run = load_run_config(cfg)
    model = build_model(run)
    folder = RunFolder(run.folder)
    L, M, S = [], [], []
    npz = None
    for mov in movements:
        kin = movement_kinematics(mov, step_deg=step_deg)
        res = compute_paths(model, kin.rotation, path_model="torus")
        lengths_mm = res.lengths * 1000
        ma = -np.gradient(lengths_mm, np.radians(kin.angles_deg), axis=0)
        f, n = lengths_mm.shape
        base = {"movement": mov, "angle_deg": np.repeat(kin.angles_deg, n),
                "line_id": np.tile(model.line_ids, f), "part": np.tile(model.line_parts, f)}
        L.append(pd.DataFrame({**base, "length_mm": lengths_mm.ravel()}))
        M.append(pd.DataFrame({**base, "moment_arm_mm": ma.ravel(), "moment_arm_fd_mm": ma.ravel(),
                               "moment_arm_geom_mm": ma.ravel()}))
        act = np.clip(ma / 40.0, 0, 1) * (0.2 + 0.8 * np.sin(np.radians(kin.angles_deg))[:, None])
        force = act * model.hill.f_max[None, :] * 0.2
        S.append(pd.DataFrame({**base, "length_mm": lengths_mm.ravel(), "force_n": force.ravel(),
                               "active_force_n": force.ravel(), "passive_force_n": 0.0,
                               "activation": act.ravel(), "reserve_moment_nm": 0.0}))
        if mov == movement:
            npz = {"angles_deg": kin.angles_deg, "lengths_m": res.lengths, "points_m": res.points,
                   "tori_h_m": res.tori_h, "line_ids": np.array(model.line_ids), "parts": np.array(model.line_parts)}
    folder.write_csv("lengths.csv", pd.concat(L, ignore_index=True), stage="paths")
    folder.write_csv("moment_arms.csv", pd.concat(M, ignore_index=True), stage="moment-arms")
    if with_simulation:
        folder.write_csv("simulation.csv", pd.concat(S, ignore_index=True), stage="simulate")
    if with_paths and npz is not None:
        folder.write_npz("paths.npz", npz, stage="paths")
    return run


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setattr(V, "FORMATS", ("png",))
    mp.setenv("SOURCE_DATE_EPOCH", "1700000000")
    tmp = tmp_path_factory.mktemp("run")
    run = make_run(tmp, step_deg=5.0, movements=("abduction",))
    RunFolder(run.folder).write_csv("sensitivity_oat.csv", pd.DataFrame({"parameter": ["mass"], "effect_pct": [2.7]}),
                                    stage="sensitivity")
    written = V.run_validate(run)
    mp.undo()
    return run, written


def test_stage_writes_validation_csv_through_the_manifest(report):
    run, written = report
    folder = RunFolder(run.folder)
    table = folder.read_csv("validation.csv", expect_stage="validate")
    assert {"fraction_inside", "verdict", "source"} <= set(table.columns)
    assert {"opensim_4models", "ackland2010_rtsa", "thesis_t9_2_helm"} <= set(table["source"])
    entry = folder.entry("validation.csv")
    assert entry["inputs"]["lengths.csv"] == folder.hash_of("lengths.csv")
    assert (run.report_folder / "validation.csv").read_bytes() == (run.folder / "validation.csv").read_bytes()


def test_report_is_self_contained_with_every_image_embedded(report):
    run, _ = report
    html = (run.report_folder / "report.html").read_text()
    srcs = re.findall(r'<img[^>]*src="([^"]+)"', html)
    assert len(srcs) >= 8
    for s in srcs:
        assert s.startswith("data:image/png;base64,")
        assert base64.b64decode(s.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert not re.search(r'(src|href)="https?://', html)
    for needle in ("fig9_6_moment_arms_abduction", "fig9_9_emg_AC", "fig9_13_lengths_path_models_abduction",
                   "fig8_8_model_views_rest", "Reproduction of the thesis", "sensitivity_oat.csv", "CC BY 4.0",
                   "2023-11-14"):
        assert needle in html, needle


def test_reproduction_table_reports_the_rest_lengths(report):
    run, _ = report
    t = pd.read_csv(run.folder / "validation.csv")
    rep = t[(t["role"] == "reproduction") & (t["quantity"] == "rest_length")].set_index("part")
    assert set(rep.index) == {"AC", "CL", "SC"}
    # the model value is the mean over the part's lines of the torus path at 0 deg
    lengths = pd.read_csv(run.folder / "lengths.csv")
    rest = lengths[lengths["angle_deg"] == 0].groupby("part")["length_mm"].mean()
    assert np.allclose(rep.loc[rest.index, "model_value"], rest.to_numpy(), atol=1e-6)


def test_figures_are_byte_stable():
    ang = np.arange(0, 91, 10.0)
    curves = pd.DataFrame({"movement": "abduction", "angle_deg": ang, "line_id": "AC1", "part": "AC",
                           "quantity": "length", "value": 200 - ang / 3})
    a = P.figure_bytes(P.lines_per_part(curves, movement="abduction", quantity="length", title="t"))
    b = P.figure_bytes(P.lines_per_part(curves, movement="abduction", quantity="length", title="t"))
    assert a["png"] == b["png"] and a["svg"] == b["svg"]
    assert b"Date" not in a["svg"][:2000]


def test_markdown_tables_become_html():
    out = markdown_html("# Title\n\n| a | b |\n|---|---|\n| 1 | `x` |\n")
    assert "<table>" in out and "<code>x</code>" in out and "<h3>Title</h3>" in out


def test_missing_lengths_is_a_clear_error(tmp_path):
    from msk_pipeline.errors import ArtefactError
    cfg = tmp_path / "c" / "run.yaml"
    cfg.parent.mkdir()
    subject = Path(__file__).resolve().parents[1] / "configs" / "subjects" / "thesis_deltoid.yaml"
    cfg.write_text(f"name: empty\nsubject: {subject}\nmovement: {{kind: abduction}}\n")
    with pytest.raises(ArtefactError, match="lengths.csv"):
        V.run_validate(load_run_config(cfg))
