"""The self-contained HTML report of a run (one file, images embedded as base64 PNG).

:func:`render_report` is pure: a :class:`ReportContent` in, HTML text out, through the Jinja2
template ``resources/templates/report.html.j2`` (autoescaped).  The page reads top down: what was
run, its headline results, its warnings and one verdict per validation source (the first screen);
then the figures by section and the interactive 3-D view; then the tables, collapsed; the thesis
reproduction (thesis subjects only); references; provenance and the configuration last.  The same
content gives the same bytes; the date comes from ``SOURCE_DATE_EPOCH`` when set (see
:func:`report_date`), else today's UTC date.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import os
import re
from dataclasses import dataclass, field

import jinja2
import numpy as np
import pandas as pd
from markupsafe import Markup

from msk_pipeline.config.load import Run
from msk_pipeline.config.run import MovementConfig
from msk_pipeline.config.subject import SubjectConfig
from msk_pipeline.core.crossings import crossed
from msk_pipeline.resources import resource_path
from msk_pipeline.validation.metrics import PATH_MODEL_CORRIDOR, PATH_MODEL_METHOD, VERDICT_RULES


@dataclass
class Figure:
    section: str
    name: str          # file stem, named after the thesis figure (e.g. fig9_6_moment_arms_abduction)
    caption: str
    png: bytes
    svg: bytes | None = None
    markers: tuple[str, ...] = ()   # "<line_id>:<angle>" of the torus-plane crossings marked on it


@dataclass
class ReportContent:
    run_name: str
    date: str
    package_version: str
    config_text: str
    inputs: pd.DataFrame                     # artefact, stage, sha256
    summary: pd.DataFrame
    metrics: pd.DataFrame
    reproduction: pd.DataFrame
    references: pd.DataFrame                 # source, citation, caveat
    figures: list[Figure] = field(default_factory=list)
    emg_comparison: pd.DataFrame | None = None
    emg_onsets: pd.DataFrame | None = None
    reproduction_markdown: str | None = None  # the thesis reproduction (shown for a thesis subject only)
    derived_parameters: pd.DataFrame | None = None
    sensitivity: dict[str, pd.DataFrame] = field(default_factory=dict)
    extra_tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    headline: list[str] = field(default_factory=list)   # paragraphs shown with the run's results
    subject: str = ""                        # what was run: subject, movement, path model
    movement: str = ""
    path_model: str = ""
    results: pd.DataFrame | None = None      # headline results of the run (result, value, detail): run_results
    warnings: pd.DataFrame | None = None     # plausibility warnings (code, severity, ..., message); None: not run
    interactive: str | None = None           # HTML of the interactive 3-D view (validation.interactive)
    interactive_caption: str = ""
    thesis_subject: bool = False             # show the thesis reproduction block


def report_date() -> str:
    """ISO date of the report: from ``SOURCE_DATE_EPOCH`` when set (reproducible builds), else today (UTC)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch and epoch.strip().isdigit():
        return _dt.datetime.fromtimestamp(int(epoch), tz=_dt.UTC).date().isoformat()
    return _dt.datetime.now(tz=_dt.UTC).date().isoformat()


def table_html(df: pd.DataFrame | None, *, max_rows: int = 400, digits: int = 3) -> Markup:
    """A data frame as an HTML table; text columns left-aligned, verdict cells coloured.

    >>> "agrees" in table_html(pd.DataFrame({"verdict": ["agrees"], "x": [1.23456]}))
    True
    """
    if df is None or df.empty:
        return Markup('<p class="small">(none)</p>')
    shown = df.head(max_rows)
    cols = list(shown.columns)
    head = "".join(f'<th class="{"l" if shown[c].dtype == object or str(shown[c].dtype).startswith("str") else ""}">'
                   f"{html.escape(str(c))}</th>" for c in cols)
    body = []
    for row in shown.itertuples(index=False):
        cells = []
        for v in row:
            if isinstance(v, float):
                text = "" if pd.isna(v) else f"{v:.{digits}g}" if abs(v) < 1e-3 and v != 0 else f"{v:.{digits}f}"
                cells.append(f"<td>{text}</td>")
            elif isinstance(v, (int,)) and not isinstance(v, bool):
                cells.append(f"<td>{v}</td>")
            else:
                s = "" if v is None else str(v)
                cls = s if s in ("agrees", "partly", "disagrees") else "l"
                cells.append(f'<td class="{cls}">{html.escape(s)}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    more = f'<p class="small">{len(df) - max_rows} more rows in the CSV file</p>' if len(df) > max_rows else ""
    return Markup(f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>{more}")


def markdown_html(text: str) -> Markup:
    """Markdown (tables, code spans, emphasis) as HTML, headings from level 3 (Python-Markdown).

    >>> str(markdown_html("mass **3.051 kg**"))
    '<p>mass <strong>3.051 kg</strong></p>'
    """
    import markdown

    return Markup(markdown.markdown(text, extensions=["tables", "toc"],
                                    extension_configs={"toc": {"baselevel": 3, "slugify": _slug}}))


def _slug(text: str, separator: str = "-") -> str:
    """A heading's id: lower-case words joined by ``separator``, prefixed so it meets no id of the page."""
    words = re.findall(r"[a-z0-9]+", text.lower())
    return "md" + separator + separator.join(words)


SECTIONS = ("Muscle forces", "Moment arms", "Muscle lengths", "Other path models", "EMG", "Model geometry",
            "Results per line", "Sensitivity")

_ENV: jinja2.Environment | None = None


def _template() -> jinja2.Template:
    global _ENV
    if _ENV is None:
        _ENV = jinja2.Environment(loader=jinja2.FileSystemLoader(str(resource_path("templates"))),
                                  autoescape=True, undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    return _ENV.get_template("report.html.j2")


def _tables(c: ReportContent) -> list[dict]:
    """The report's tables, each collapsible: title, rows, note and HTML."""
    other = "" if c.thesis_subject else "the thesis's numbers are those of its own subject, not of this one; "
    tables = [("validation_summary", "Validation summary per reference, quantity, movement and part", c.summary,
               "score = (agrees + 0.5 partly) / curves, best first"),
              ("reproduction", "This run against the numbers the thesis reports (Tables 9.1, 9.2, Sections "
               "8.6.1-8.6.2)", c.reproduction, other + "rows of validation.csv with role reproduction"),
              ("emg_comparison", "EMG against normalised model force (Section 9.5)", c.emg_comparison, ""),
              ("emg_onsets", "EMG onset relative to movement onset (Seth 2019 raw EMG, processed here)",
               c.emg_onsets, ""),
              *((name, name, df, f"{name}.csv in the run folder") for name, df in c.extra_tables.items()),
              ("derived_parameters", "Derived parameters", c.derived_parameters, "derived_parameters.csv"),
              *((name, name, df, "sensitivity stage") for name, df in c.sensitivity.items()),
              ("warnings", "Plausibility warnings, every column", c.warnings, ""),
              ("metrics", "All metrics (validation.csv)", c.metrics, "")]
    return [{"id": re.sub(r"[^a-z0-9_]+", "_", key.lower()), "title": title, "rows": len(df), "note": note,
             "html": table_html(df, max_rows=600)}
            for key, title, df, note in tables if df is not None and len(df)]


def render_report(c: ReportContent) -> str:
    """The whole report as one HTML document: the summary first, then figures, tables and the appendix."""
    sections = list(SECTIONS) + sorted({f.section for f in c.figures} - set(SECTIONS))
    ordered = [(sec, [f for f in c.figures if f.section == sec]) for sec in sections]
    number = iter(range(1, len(c.figures) + 1))
    figures = [(sec, [{"name": f.name, "caption": f.caption, "markers": f.markers, "number": next(number),
                       "data": base64.b64encode(f.png).decode("ascii")} for f in figs]) for sec, figs in ordered]
    thesis = c.thesis_subject and bool(c.reproduction_markdown)
    return _template().render(
        c=c, thesis=thesis,
        warnings=warning_rows(c.warnings), verdicts=source_verdicts(c.metrics, c.references, c.path_model),
        agrees_share=f"{VERDICT_RULES['corridor_agrees']:.0%}", partly_share=f"{VERDICT_RULES['corridor_partly']:.0%}",
        sections=[(sec, figs) for sec, figs in figures if figs], tables=_tables(c),
        reproduction_html=markdown_html(c.reproduction_markdown) if thesis and c.reproduction_markdown else "",
        references_html=table_html(_cited(c.references)), inputs_html=table_html(c.inputs))


# --- the first screen: what was run, its results, its warnings, one verdict per source -------------

def is_thesis_subject(subject: SubjectConfig) -> bool:
    """Whether ``subject`` is the thesis's own subject: typed in from its tables (no meshes) and citing it.

    Only such a subject has the thesis's lines, so only its report shows the reproduction of the thesis.
    """
    return subject.meshes is None and "havelkov" in subject.citation.lower()


def run_facts(run: Run) -> dict[str, str]:
    """What was run, in words: the subject, the movement and its range, the path model."""
    m, s = run.config.movement, run.subject
    if isinstance(m, MovementConfig):
        plane = f" in the plane at {m.plane_deg:g} deg" if m.plane_deg is not None else ""
        movement = f"{m.kind}{plane} {m.start_deg:g}-{m.stop_deg:g} deg every {m.step_deg:g} deg in {m.duration_s:g} s"
    else:
        load = f", {m.load_kg:g} kg in the hand" if m.load_kg else ""
        movement = f"recorded trial {m.file} ({m.window}{load})"
    return {"subject": f"{s.name} ({'meshes' if s.meshes is not None else 'tables'}; {s.side} side)",
            "movement": movement, "path_model": str(run.config.paths.model)}


def _at(angle: float, time_s: float | None = None) -> str:
    """Where a peak is: its angle, or for a recorded movement (frames in time) its time and elevation."""
    return f"at {angle:g} deg" if time_s is None else f"at {time_s:.2f} s ({angle:.1f} deg)"


def _times(table: pd.DataFrame) -> np.ndarray | None:
    """The frames' times of a recorded movement's table (it has ``frame``), else None."""
    return table["time_s"].to_numpy(float) if {"frame", "time_s"} <= set(table) else None


def run_results(simulation: pd.DataFrame | None, moments: pd.DataFrame | None) -> pd.DataFrame:
    """The headline numbers of a run: per part the largest line force and its angle (simulation.csv);
    the reserve share |reserve| / |required moment| (peak, with its angle, and median over the frames),
    the residual share and the peak joint reaction force (moments.csv).  Columns result, value, detail.

    >>> sim = pd.DataFrame({"movement": "abduction", "angle_deg": [0.0, 0.0, 10.0, 10.0],
    ...                     "line_id": ["A1", "A2", "A1", "A2"], "part": "A", "force_n": [1.0, 2.0, 5.0, 3.0]})
    >>> run_results(sim, None).iloc[0].tolist()
    ['peak force, A', '5.0 N', 'A1 at 10 deg']
    >>> run_results(sim.assign(frame=[0, 0, 1, 1], time_s=[0.0, 0.0, 0.5, 0.5]), None).iloc[0, 2]
    'A1 at 0.50 s (10.0 deg)'
    """
    rows = []
    if simulation is not None and len(simulation):
        several = simulation["movement"].nunique() > 1 if "movement" in simulation else False
        recorded = _times(simulation) is not None
        for part, g in simulation.groupby("part", sort=True):
            peak = g.loc[g["force_n"].idxmax()]
            rows.append((f"peak force, {part}", f"{peak['force_n']:.1f} N",
                         f"{peak['line_id']} {_at(float(peak['angle_deg']), peak['time_s'] if recorded else None)}"
                         + (f" of {peak['movement']}" if several else "")))
    if moments is not None and len(moments):
        ang, t = moments["angle_deg"].to_numpy(float), _times(moments)
        for col, label in (("reserve_share", "reserve share"), ("residual_share", "residual share")):
            if col in moments:
                share = moments[col].to_numpy(float)
                i = int(np.nanargmax(share))
                above = int((share > 0.10).sum())
                rows.append((f"{label} |{label.split()[0]}| / |required moment|",
                             f"peak {share[i]:.0%}, median {np.nanmedian(share):.0%}",
                             f"peak {_at(ang[i], None if t is None else t[i])}; "
                             f"above 10 % at {above} of {len(share)} frames"))
        if "joint_reaction_n" in moments:
            j = moments["joint_reaction_n"].to_numpy(float)
            i = int(np.nanargmax(j))
            rows.append(("peak joint reaction force", f"{j[i]:.0f} N", _at(ang[i], None if t is None else t[i])))
    return pd.DataFrame(rows, columns=["result", "value", "detail"])


SEVERITY_ORDER = {"error": 0, "warning": 1, "info": 2}


def warning_rows(warnings: pd.DataFrame | None) -> list[dict]:
    """The warnings as rows of the first screen (most severe first): severity, message, where."""
    if warnings is None or warnings.empty:
        return []
    rank = warnings["severity"].map(lambda s: SEVERITY_ORDER.get(str(s), len(SEVERITY_ORDER)))
    rows = []
    for w in warnings.assign(_rank=rank).sort_values("_rank", kind="stable").itertuples():
        where = [str(getattr(w, "movement", "") or "")]
        first, last = getattr(w, "first_angle_deg", np.nan), getattr(w, "last_angle_deg", np.nan)
        if pd.notna(first):
            where.append(f"{first:g} deg" if pd.isna(last) or last == first else f"{first:g}-{last:g} deg")
        n = getattr(w, "n_frames", np.nan)
        if pd.notna(n):
            where.append(f"{int(n)} frame{'s' if int(n) != 1 else ''}")
        rows.append({"severity": str(w.severity), "message": str(w.message), "where": ", ".join(x for x in where if x)})
    return rows


_YEAR = re.compile(r"\((\d{4})\)")


def short_citation(citation: str) -> str:
    """Author and year of each work a citation names ("Ackland et al. 2010"), without reference numbers.

    >>> short_citation("Ackland DC, Roshan-Zamir S, Richardson M, Pandy MG (2010) Moment arms. J Bone 92:1")
    'Ackland et al. 2010'
    >>> short_citation("MoBL: Saul KR et al. (2015) C 18:1; Holzbaur KRS, Delp SL (2005) Ann 33:8")
    'Saul et al. 2015; Holzbaur and Delp 2005'
    >>> short_citation("data via x.org; RMR activations: Belli I, Joshi S (2023) PLoS ONE")
    'Belli and Joshi 2023'
    >>> short_citation("van der Helm [98], as cited in Havelkova thesis Table 9.2")
    'van der Helm, as cited in Havelkova thesis Table 9.2'
    """
    out = []
    for work in citation.split(";"):
        work = re.sub(r"\s*\[\d+(?:[,-]\d+)*\]", "", work).strip()
        year = _YEAR.search(work)
        if not year:
            if work and not work.startswith(("data ", "http")):
                out.append(work)
            continue
        authors = work[:year.start()].rsplit(": ", 1)[-1].strip()      # after a label such as "MoBL: "
        names = [re.sub(r"(\s+[A-Z]{1,4})+$", "", a.replace("et al.", "").strip()) for a in authors.split(",")]
        names = [n for n in names if n]
        if not names:
            continue
        many = "et al." in authors or len(names) > 2
        who = f"{names[0]} et al." if many else " and ".join(names)
        out.append(f"{who} {year.group(1)}")
    return "; ".join(dict.fromkeys(out)) or citation


def _cited(references: pd.DataFrame) -> pd.DataFrame:
    """The reference list with its short (author, year) label first."""
    if references is None or references.empty or "citation" not in references:
        return references
    return references.assign(cited_as=references["citation"].map(short_citation))[
        ["cited_as", *references.columns]]


_RANK = {"agrees": 2, "partly": 1, "disagrees": 0}
_AUTHOR_YEAR = re.compile(r"\b[A-Z][a-z]+ et al\.? \d{4}")     # a source without a citation, named in its caveat


def _curve(r) -> str:
    what = str(r.line_id) if isinstance(r.line_id, str) and r.line_id else (
        f"{r.part} part" if isinstance(r.part, str) and r.part else "")
    return " ".join(x for x in (str(r.quantity).replace("_", " "), what, f"({r.movement})") if x)


def _at_most(cited: str, n: int) -> str:
    """The first ``n`` works of a short citation, and how many more.

    >>> _at_most("A 2001; B 2002; C 2003", 2)
    'A 2001; B 2002 and 1 more'
    """
    works = [w for w in cited.split("; ") if w]
    return "; ".join(works[:n]) + (f" and {len(works) - n} more" if len(works) > n else "")


def _how_close(r) -> str:
    """How close one rated curve is: the share of its angles inside the corridor, else its value."""
    if pd.notna(r.fraction_inside) and (r.n_points or 0) > 1 and not str(r.quantity).startswith("emg"):
        return f"{r.fraction_inside:.0%} inside"
    value, unit = getattr(r, "model_value", np.nan), str(getattr(r, "units", "") or "")
    unit = f" {unit}" if unit not in ("", "-", "nan") else ""
    return f"{r.verdict}" + (f" at {value:.3g}{unit}" if pd.notna(value) else "")


def source_verdicts(metrics: pd.DataFrame, references: pd.DataFrame, path_model: str = "") -> list[dict]:
    """One sentence per validation source: its verdict, how many curves agree, the best and the worst.

    Only the rows of the run's own ``path_model`` count (validation.csv also rates the other path
    models against the EMG).  The best and worst curves are ranked by verdict, then by the share of
    their angles inside the corridor.  Sources come best first (score = (agrees + 0.5 partly) / curves).
    """
    if metrics is None or metrics.empty or "role" not in metrics:
        return []
    rated = metrics[(metrics["role"] == "validation") & metrics["verdict"].isin(list(_RANK))]
    if path_model and "path_model" in rated:
        rated = rated[rated["path_model"] == path_model]
    labels = {} if references is None or references.empty else dict(
        zip(references["source"], references["citation"].map(short_citation), strict=True))
    out = []
    for source, g in rated.groupby("source", sort=True):
        n, counts = len(g), g["verdict"].value_counts()
        agrees, partly = int(counts.get("agrees", 0)), int(counts.get("partly", 0))
        score = (agrees + 0.5 * partly) / n
        verdict = ("agrees" if score >= VERDICT_RULES["corridor_agrees"] else
                   "partly" if score >= VERDICT_RULES["corridor_partly"] else "disagrees")
        word = {"agrees": "agrees", "partly": "agrees in part", "disagrees": "disagrees"}[verdict]
        ranked = g.assign(_r=g["verdict"].map(_RANK), _f=g["fraction_inside"].fillna(-1.0)).sort_values(
            ["_r", "_f"], ascending=False, kind="stable")
        best, worst = ranked.iloc[0], ranked.iloc[-1]
        quantities = ", ".join(sorted({str(q).replace("_", " ") for q in g["quantity"]}))
        text = (f"{word}: {agrees} of {n} curves agree, {partly} partly ({quantities}); "
                f"best {_curve(best)}, {_how_close(best)}")
        if n > 1:
            text += f"; worst {_curve(worst)}, {_how_close(worst)}"
        named = _AUTHOR_YEAR.findall(" ".join(map(str, g["caveat"]))) if "caveat" in g else []
        label = _at_most(labels.get(source, ""), 3) or (named[0] if named else "")
        out.append({"label": f"{label} ({source})" if label else str(source), "text": text + ".",
                    "verdict": verdict, "score": score})
    return sorted(out, key=lambda v: -v["score"])


# --- what the report says beside the tables --------------------------------------------------------

def reproduction_table(metrics: pd.DataFrame) -> pd.DataFrame:
    """The rows of ``metrics`` against the thesis's own numbers (role ``reproduction``), thesis_* columns."""
    r = metrics[metrics["role"] == "reproduction"]
    cols = ["movement", "part", "line_id", "quantity", "aggregate", "units", "model_value", "ref_value", "ref_min",
            "ref_max", "verdict", "caveat"]
    out = r[cols].rename(columns={"ref_value": "thesis_value", "ref_min": "thesis_min", "ref_max": "thesis_max"})
    return out.reset_index(drop=True)


def reference_list(references: pd.DataFrame) -> pd.DataFrame:
    """One row per reference source: its citation and its caveats."""
    return references.groupby("source", sort=True).agg(
        citation=("citation", "first"), caveat=("caveat", lambda s: "; ".join(sorted({c for c in s if c})))
    ).reset_index()


def reproduction_markdown() -> str | None:
    """The shipped reproduction document (``msk_pipeline/resources/reproduction.md``), None when absent."""
    path = resource_path("reproduction.md")
    return path.read_text(encoding="utf-8") if path.is_file() else None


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
    span = f"{m.start_deg:g}-{m.stop_deg:g} deg" if isinstance(m, MovementConfig) else "recorded trial"
    text = [f"Torus-plane crossing: in this run ({movement}, {span}) the prime movers "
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
