"""The validate stage and the HTML report on a synthetic run (lengths from the real path core)."""

import base64
import os
import re
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.config.load import load_run_config
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.paths import compute_paths
from msk_pipeline.io.atomic import atomic_write_text
from msk_pipeline.io.manifest import RunFolder
from msk_pipeline.model.build import build_model
from msk_pipeline.stages import validate as V
from msk_pipeline.validation import interactive as I
from msk_pipeline.validation import plots as P
from msk_pipeline.validation import report as T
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
                   "rotation": kin.rotation,
                   "tori_h_m": res.tori_h, "line_ids": np.array(model.line_ids), "parts": np.array(model.line_parts)}
    folder.write_csv("lengths.csv", pd.concat(L, ignore_index=True), stage="paths")
    folder.write_csv("moment_arms.csv", pd.concat(M, ignore_index=True), stage="moment-arms")
    if with_simulation:
        folder.write_csv("simulation.csv", pd.concat(S, ignore_index=True), stage="simulate")
        kin = movement_kinematics(movement, step_deg=step_deg)
        folder.write_csv("moments.csv", pd.DataFrame({"movement": movement, "angle_deg": kin.angles_deg,
                                                      "reserve_share": 0.0, "residual_share": 0.0,
                                                      "joint_reaction_n": 100.0}), stage="simulate")
    if with_paths and npz is not None:
        folder.write_npz("paths.npz", npz, stage="paths")
    return run


UMASK = 0o027        # the fixture's run: group may read, others nothing


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setattr(V, "FORMATS", ("png",))
    mp.setenv("SOURCE_DATE_EPOCH", "1700000000")
    tmp = tmp_path_factory.mktemp("run")
    old = os.umask(UMASK)
    try:
        run = make_run(tmp, step_deg=5.0, movements=("abduction",))
        RunFolder(run.folder).write_csv("sensitivity_oat.csv", pd.DataFrame({"parameter": ["mass"],
                                                                            "effect_pct": [2.7]}), stage="sensitivity")
        written = V.run_validate(run)
    finally:
        os.umask(old)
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
    markup = re.sub(r"<script\b.*?</script>", "", html, flags=re.S)      # plotly.js names URLs in its code
    assert not re.search(r'(src|href)="https?://', markup)
    assert not re.search(r"<script[^>]*\ssrc=", html)                      # no script loaded from anywhere
    for needle in ("fig9_6_moment_arms_abduction", "fig9_9_emg_AC", "fig9_13_lengths_path_models_abduction",
                   "fig8_8_model_views_rest", "Reproduction of the thesis", "sensitivity_oat", "CC BY 4.0",
                   "2023-11-14"):
        assert needle in html, needle


def test_the_stage_report_reads_top_down(report):
    """The stage's report (a thesis subject): the summary first, the 3-D view once, the reproduction rendered."""
    run, _ = report
    page = Page.of((run.report_folder / "report.html").read_text())
    assert page.order == ["summary", "figures", "tables", "reproduction", "references", "appendix"]
    summary = page.text["summary"]
    assert "thesis_deltoid" in summary and "abduction 0-90 deg" in summary and "torus" in summary
    assert "peak force, AC" in summary and "reserve share" in summary
    assert "Ackland et al. 2010 (ackland2010_rtsa)" in summary
    html = (run.report_folder / "report.html").read_text()
    assert html.count("Plotly.newPlot") == 1 and html.count('id="pose-view-plotlyjs"') == 1  # plotly.js once
    assert "**" not in page.text["reproduction"]


def test_the_report_files_respect_the_umask(report):
    """Written under umask 027: files 0640 and folders 0750, as a plain open() and mkdir() give them."""
    run, written = report
    report_files = [p for p in run.report_folder.rglob("*") if p.is_file()]
    assert len(report_files) >= 10
    modes = {p.stat().st_mode & 0o777 for p in [*report_files, *map(Path, written)]}
    assert modes == {0o666 & ~UMASK}
    folders = {p.stat().st_mode & 0o777 for p in [run.report_folder, run.report_folder / "figures"]}
    assert folders == {0o777 & ~UMASK}


@pytest.mark.parametrize("umask", [0o002, 0o022, 0o077])
def test_atomic_writes_give_the_mode_of_a_plain_open(tmp_path, umask):
    old = os.umask(umask)
    try:
        atomic_write_text(tmp_path / "atomic.txt", "x")
        with open(tmp_path / "plain.txt", "w") as fh:          # the independent reference: the OS's own rule
            fh.write("x")
    finally:
        os.umask(old)
    assert (tmp_path / "atomic.txt").stat().st_mode == (tmp_path / "plain.txt").stat().st_mode
    assert (tmp_path / "atomic.txt").stat().st_mode & 0o777 == 0o666 & ~umask


# --- render_report of hand-made content --------------------------------------------------------------

class Page(HTMLParser):
    """The ids of the top-level <section>s in document order and the text of each."""

    def __init__(self):
        super().__init__()
        self.order: list[str] = []
        self.text: dict[str, str] = {}
        self.depth = 0
        self.tags: dict[str, list[str]] = {}

    @classmethod
    def of(cls, html: str) -> "Page":
        page = cls()
        page.feed(html)
        return page

    def handle_starttag(self, tag, attrs):
        if tag == "section":
            self.depth += 1
            if self.depth == 1:
                self.order.append(dict(attrs).get("id", ""))
                self.text[self.order[-1]] = ""
        if self.depth and self.order:
            self.tags.setdefault(self.order[-1], []).append(tag)

    def handle_endtag(self, tag):
        if tag == "section":
            self.depth -= 1

    def handle_data(self, data):
        if self.depth and self.order:
            self.text[self.order[-1]] += data


def hand_warnings() -> pd.DataFrame:
    return pd.DataFrame({
        "code": ["reserve_share", "force_jump"], "severity": ["info", "warning"], "movement": "abduction",
        "subject": "s", "first_angle_deg": [60.0, 80.0], "last_angle_deg": [90.0, 81.0], "n_frames": [31, 2],
        "value": [0.4, 63.0], "threshold": [0.1, 30.0], "unit": ["-", "N/deg"],
        "message": ["reserve above 10 % of the required moment", "AC5: force changes by 63 N/deg <between> frames"]})


def hand_metrics() -> pd.DataFrame:
    rows = [("opensim_4models", "moment_arm", "AC1", 0.95, "agrees"), ("opensim_4models", "moment_arm", "AC2", 0.5,
            "partly"), ("opensim_4models", "length", "SC1", 0.1, "disagrees"),
            ("ackland2010_rtsa", "moment_arm", "CL1", 0.0, "disagrees"), ("ackland2010_rtsa", "moment_arm", "CL2", 0.25,
            "disagrees"), ("thesis_t9_1_helm", "peak_force", "", np.nan, "n/a"),
            ("seth2019_emg", "emg_pearson_r_force", "", np.nan, "agrees")]
    t = pd.DataFrame(rows, columns=["source", "quantity", "line_id", "fraction_inside", "verdict"])
    t = t.assign(role="validation", movement="abduction", part=t["line_id"].str[:2], n_points=10.0,
                 path_model="torus", model_value=0.91, caveat=["", "", "", "", "", "", "Pearson r; Seth et al. 2019"])
    other = t.iloc[:3].assign(path_model="straight", verdict="agrees")    # another path model: not this run's
    return pd.concat([t, other], ignore_index=True)


def hand_content(*, thesis: bool, interactive: str | None = "<div id='pose-view'>view</div>") -> T.ReportContent:
    ang = np.arange(0.0, 91.0, 10.0)
    sim = pd.DataFrame({"movement": "abduction", "angle_deg": np.repeat(ang, 2), "line_id": ["AC1", "SC1"] * len(ang),
                        "part": ["AC", "SC"] * len(ang), "force_n": np.concatenate([[a, 90 - a] for a in ang])})
    moments = pd.DataFrame({"angle_deg": ang, "reserve_share": ang / 100, "residual_share": 0.0,
                            "joint_reaction_n": 100 + ang})
    refs = pd.DataFrame({"source": ["ackland2010_rtsa", "opensim_4models"],
                         "citation": ["Ackland DC, Roshan-Zamir S, Richardson M, Pandy MG (2010) Moment arms. J 92:1",
                                      "MoBL: Saul KR et al. (2015) C 18:1; Holzbaur KRS, Murray WM, Delp SL (2005) A"],
                         "caveat": ["after arthroplasty", ""]})
    big = pd.DataFrame({"line_id": [f"L{i}" for i in range(72)], "difference_mm": np.arange(72.0)})
    fig = T.Figure("Moment arms", "moment_arms_abduction", "moment arms against the corridor", b"\x89PNG fake")
    return T.ReportContent(
        run_name="hand", date="2024-01-01", package_version="0", config_text="name: hand\nsecret_order: last",
        inputs=pd.DataFrame({"artefact": ["lengths.csv"], "stage": ["simulate"], "sha256": ["ab" * 32]}),
        summary=pd.DataFrame({"source": ["opensim_4models"], "score": [0.5]}), metrics=hand_metrics(),
        reproduction=pd.DataFrame({"quantity": ["rest_length"], "verdict": ["agrees"]}), references=refs,
        figures=[fig], reproduction_markdown="# Reproduction\n\nUpper-arm mass **3.051 kg**.\n\n| a | b |\n|---|---|\n"
        "| 1 | `x` |\n", extra_tables={"path_model_differences": big}, subject="subj (meshes; right side)",
        movement="abduction 0-90 deg", path_model="torus", results=T.run_results(sim, moments),
        warnings=hand_warnings(), interactive=interactive, interactive_caption="19 poses", thesis_subject=thesis)


def test_sections_come_in_reading_order_and_the_first_holds_the_summary():
    html = T.render_report(hand_content(thesis=True))
    page = Page.of(html)
    assert page.order == ["summary", "figures", "tables", "reproduction", "references", "appendix"]
    first = page.text["summary"]
    for needle in ("subj (meshes; right side)", "abduction 0-90 deg", "torus",            # what was run
                   "peak force, AC", "90.0 N", "AC1 at 90 deg", "peak force, SC", "SC1 at 0 deg",  # per part
                   "peak 90%, median 45%", "above 10 % at 8 of 10 frames", "190 N",        # reserve, reaction
                   "AC5: force changes by 63 N/deg <between> frames", "80-81 deg, 2 frames",  # warnings
                   "Ackland et al. 2010 (ackland2010_rtsa)", "Saul et al. 2015; Holzbaur et al. 2005"):
        assert needle in first, needle
    assert first.index("force changes") < first.index("reserve above")          # warnings before infos
    assert "<between>" not in html and "&lt;between&gt;" in html                 # autoescaped
    # the verdict sentences: counts, best and worst
    assert "1 of 3 curves agree, 1 partly (length, moment arm)" in first
    assert "best moment arm AC1 (abduction), 95% inside" in first
    assert "worst length SC1 (abduction), 10% inside" in first
    assert "0 of 2 curves agree" in first and "thesis_t9_1_helm" not in first    # n/a rows are not rated
    assert "Seth et al. 2019 (seth2019_emg): agrees: 1 of 1 curves agree" in first   # named from its caveat
    assert "best emg pearson r force (abduction), agrees at 0.91." in first          # a value, not a share
    # figures before the tables; the 72-row table folded away; hashes and config only in the appendix
    assert "L71" in page.text["tables"] and page.tags["tables"].count("details") >= 4
    assert "ab" * 32 in page.text["appendix"] and "secret_order" in page.text["appendix"]
    for early in ("summary", "figures", "tables"):
        assert "ab" * 32 not in page.text[early] and "secret_order" not in page.text[early]
    assert html.count("<div id='pose-view'>") == 1 and page.text["figures"].count("19 poses") == 1


def test_no_thesis_reproduction_for_another_subject():
    page = Page.of(T.render_report(hand_content(thesis=False)))
    assert "reproduction" not in page.order
    assert "3.051" not in "".join(page.text.values())
    assert "not of this one" in page.text["tables"]          # the run-vs-thesis table says whose numbers they are


def test_markdown_is_rendered_not_shown_raw():
    html = T.render_report(hand_content(thesis=True))
    page = Page.of(html)
    assert "**" not in page.text["reproduction"] and "<strong>3.051 kg</strong>" in html
    assert "<code>x</code>" in html and "strong" in page.tags["reproduction"] and "table" in page.tags["reproduction"]


def test_the_thesis_subjects_are_the_tables_subjects_that_cite_it():
    subjects = REPO / "configs" / "subjects"
    from msk_pipeline.config.load import load_subject

    got = {p.stem: T.is_thesis_subject(load_subject(p)) for p in sorted(subjects.glob("*.yaml"))}
    assert got == {"bodyparts3d": False, "synthetic_shoulder": False, "thesis_deltoid": True,
                   "thesis_deltoid_literal": True, "template": False}


def test_without_plotly_the_report_says_why(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_plotly(name, *a, **k):
        if name.startswith("plotly"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_plotly)
    paths = {"points_m": np.zeros((2, 1, 3, 3)), "angles_deg": np.array([0.0, 1.0]), "line_ids": np.array(["A1"]),
             "parts": np.array(["AC"])}
    html, why = I.view_html(paths)
    assert html is None and "plotly not installed" in why
    page = Page.of(T.render_report(replace(hand_content(thesis=False, interactive=None), interactive_caption=why)))
    assert why in page.text["figures"]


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
    assert "<table>" in out and "<code>x</code>" in out and re.search(r"<h3[^>]*>Title</h3>", out)


def test_missing_lengths_is_a_clear_error(tmp_path):
    from msk_pipeline.errors import ArtefactError
    cfg = tmp_path / "c" / "run.yaml"
    cfg.parent.mkdir()
    subject = Path(__file__).resolve().parents[1] / "configs" / "subjects" / "thesis_deltoid.yaml"
    cfg.write_text(f"name: empty\nsubject: {subject}\nmovement: {{kind: abduction}}\n")
    with pytest.raises(ArtefactError, match="lengths.csv"):
        V.run_validate(load_run_config(cfg))


def test_the_3d_view_moves_the_humerus_with_the_insertions():
    """The view's humerus at every pose on the slider carries the paths' insertions (an independent check
    of the pose: compute_paths places the insertions, the view rotates the rest-pose bone)."""
    import trimesh

    run = load_run_config(REPO / "configs" / "thesis_abduction.yaml")
    model, kin = build_model(run), movement_kinematics("abduction", step_deg=2.0)
    res = compute_paths(model, kin.rotation, path_model="torus")
    paths = {"points_m": res.points, "angles_deg": kin.angles_deg, "rotation": kin.rotation,
             "line_ids": np.array(model.line_ids), "parts": np.array(model.line_parts)}
    moves = np.ptp(res.points[:, 0, [0, -1]], axis=0).max(axis=-1)       # origin fixed, insertion moving
    assert moves[0] < 1e-9 and moves[1] > 1e-3
    end = -1
    marker = trimesh.creation.icosphere(subdivisions=1, radius=0.002)
    marker.apply_translation(res.points[0, 0, end])                      # on the humerus at rest (0 deg)
    fig = I.pose_view(paths, {"humerus": marker, "scapula": trimesh.creation.box((0.01, 0.01, 0.01))}, every=5)
    shown = [int(a) for a in [f.name for f in fig.frames]]
    assert shown == list(range(0, 91, 10)) and len(kin.angles_deg) == 46      # every 5th frame and the last
    assert [s["label"] for s in fig.layout.sliders[0].steps] == [f.name for f in fig.frames]
    for frame in fig.frames:
        i = int(np.flatnonzero(kin.angles_deg == float(frame.name))[0])
        bone, line0 = frame.data[0], frame.data[1]
        centre = np.mean([bone.x, bone.y, bone.z], axis=1)
        assert np.allclose(centre, res.points[i, 0, end] * 1e3, atol=0.05)          # mm
        assert np.allclose(np.c_[line0.x, line0.y, line0.z], res.points[i, 0] * 1e3, atol=1e-3)
    assert len(fig.frames[0].data) == 1 + len(model.line_ids)             # the humerus and the lines move
    bones = {"humerus": trimesh.creation.icosphere(subdivisions=4)}       # 5120 faces: decimated
    first, again = I.view_html(paths, bones)[0], I.view_html(paths, bones)[0]
    assert first is not None and first == again                           # byte-stable
