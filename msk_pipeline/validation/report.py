"""The self-contained HTML report of a run (one file, images embedded as base64 PNG).

:func:`render_report` is pure: a :class:`ReportContent` in, HTML text out.  The
same content gives the same bytes; the date comes from ``SOURCE_DATE_EPOCH``
when set (see :func:`report_date`), else today's UTC date.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import os
from dataclasses import dataclass, field

import pandas as pd

CSS = """
body{font-family:DejaVu Sans,Arial,sans-serif;font-size:13px;max-width:1150px;margin:1em auto;padding:0 1em;color:#222}
h1{font-size:22px}h2{font-size:18px;border-bottom:1px solid #ccc;margin-top:1.6em}h3{font-size:15px}
table{border-collapse:collapse;margin:.5em 0;font-size:11.5px}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f0f0f0}td.l,th.l{text-align:left}.agrees{background:#d8f0d8}.partly{background:#fbf0c8}
.disagrees{background:#f6d2d2}.caveat{color:#8a5a00;font-size:11px}figure{margin:1em 0}
figure img{max-width:100%;border:1px solid #eee}figcaption{font-size:12px;color:#444}pre{background:#f7f7f7;
padding:.5em;overflow-x:auto;font-size:11px}nav a{margin-right:1em}.small{font-size:11px;color:#555}
.headline{background:#fff4d6;border-left:4px solid #e69f00;padding:.4em .7em}
"""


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
    reproduction_markdown: str | None = None
    derived_parameters: pd.DataFrame | None = None
    sensitivity: dict[str, pd.DataFrame] = field(default_factory=dict)
    extra_tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    headline: list[str] = field(default_factory=list)   # paragraphs shown first, right after the title


def report_date() -> str:
    """ISO date of the report: from ``SOURCE_DATE_EPOCH`` when set (reproducible builds), else today (UTC)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch and epoch.strip().isdigit():
        return _dt.datetime.fromtimestamp(int(epoch), tz=_dt.timezone.utc).date().isoformat()
    return _dt.datetime.now(tz=_dt.timezone.utc).date().isoformat()


def table_html(df: pd.DataFrame | None, *, max_rows: int = 400, digits: int = 3) -> str:
    """A data frame as an HTML table; text columns left-aligned, verdict cells coloured.

    >>> "agrees" in table_html(pd.DataFrame({"verdict": ["agrees"], "x": [1.23456]}))
    True
    """
    if df is None or df.empty:
        return '<p class="small">(none)</p>'
    shown = df.head(max_rows)
    cols = list(shown.columns)
    head = "".join(f'<th class="{"l" if shown[c].dtype == object or str(shown[c].dtype).startswith("str") else ""}">'
                   f"{html.escape(str(c))}</th>" for c in cols)
    body = []
    for row in shown.itertuples(index=False):
        cells = []
        for c, v in zip(cols, row):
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
    more = f'<p class="small">{len(df) - max_rows} more rows in validation.csv</p>' if len(df) > max_rows else ""
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>{more}"


def markdown_html(text: str) -> str:
    """A very small Markdown subset (headings, pipe tables, paragraphs, code spans) as HTML."""
    out, table, para = [], [], []

    def flush_para():
        if para:
            out.append("<p>" + _inline(" ".join(para)) + "</p>")
            para.clear()

    def flush_table():
        if table:
            rows = [[c.strip() for c in r.strip().strip("|").split("|")] for r in table
                    if not set(r.replace("|", "").strip()) <= set("-: ")]
            if rows:
                head = "".join(f"<th class='l'>{_inline(c)}</th>" for c in rows[0])
                body = "".join("<tr>" + "".join(f"<td class='l'>{_inline(c)}</td>" for c in r) + "</tr>"
                               for r in rows[1:])
                out.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
            table.clear()

    for line in text.splitlines():
        s = line.strip()
        if s.startswith("|"):
            flush_para()
            table.append(s)
            continue
        flush_table()
        if not s:
            flush_para()
        elif s.startswith("#"):
            flush_para()
            level = min(len(s) - len(s.lstrip("#")) + 2, 6)
            out.append(f"<h{level}>{_inline(s.lstrip('#').strip())}</h{level}>")
        else:
            para.append(s)
    flush_table()
    flush_para()
    return "\n".join(out)


def _inline(s: str) -> str:
    parts = html.escape(s).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def _img(fig: Figure) -> str:
    data = base64.b64encode(fig.png).decode("ascii")
    marks = f' data-crossings="{html.escape(" ".join(fig.markers))}"' if fig.markers else ""
    return (f'<figure id="{html.escape(fig.name)}"{marks}><img alt="{html.escape(fig.name)}" '
            f'src="data:image/png;base64,{data}"><figcaption><b>{html.escape(fig.name)}</b>: '
            f"{html.escape(fig.caption)}</figcaption></figure>")


SECTIONS = ("Muscle forces", "Moment arms", "Muscle lengths", "Other path models", "EMG", "Model geometry",
            "Results per line", "Sensitivity")


def render_report(c: ReportContent) -> str:
    """The whole report as one HTML document."""
    e = html.escape
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>msk-pipeline report: "
             f"{e(c.run_name)}</title><style>{CSS}</style></head><body>",
             f"<h1>Validation report: {e(c.run_name)}</h1>",
             *(f"<p class='headline'>{e(text)}</p>" for text in c.headline),
             "<nav><a href='#provenance'>Provenance</a><a href='#reproduction'>Reproduction</a>"
             "<a href='#summary'>Validation summary</a><a href='#figures'>Figures</a>"
             "<a href='#references'>References</a></nav>"]
    parts.append("<h2 id='provenance'>Provenance</h2>")
    parts.append(f"<p>msk-pipeline {e(c.package_version)}; report date {e(c.date)}. Inputs (from the run "
                 "folder's manifest.json):</p>" + table_html(c.inputs))
    parts.append("<h3>Run configuration</h3><pre>" + e(c.config_text) + "</pre>")
    if c.derived_parameters is not None and len(c.derived_parameters):
        parts.append("<h3>Derived parameters</h3>" + table_html(c.derived_parameters))
    for note in c.notes:
        parts.append(f"<p class='caveat'>{e(note)}</p>")
    parts.append("<h2 id='reproduction'>Reproduction of the thesis</h2>")
    if c.reproduction_markdown:
        parts.append("<div>" + markdown_html(c.reproduction_markdown) + "</div>")
    parts.append("<p>This run against the numbers the thesis reports for its own model (Tables 9.1, 9.2, "
                 "Sections 8.6.1-8.6.2):</p>" + table_html(c.reproduction))
    parts.append("<h2 id='summary'>Validation summary</h2><p>Verdicts per reference, quantity, movement and "
                 "part, best first (score = (agrees + 0.5 partly) / curves). References with a caveat "
                 "(e.g. the Ackland 2010 band after reverse arthroplasty) are loose plausibility checks."
                 "</p>" + table_html(c.summary))
    if c.emg_comparison is not None:
        parts.append("<h3>EMG against normalised model force (Section 9.5)</h3>" + table_html(c.emg_comparison))
    if c.emg_onsets is not None and len(c.emg_onsets):
        parts.append("<h3>EMG onset relative to movement onset (Seth 2019 raw EMG, processed here)</h3>"
                     + table_html(c.emg_onsets))
    for name, df in c.extra_tables.items():
        parts.append(f"<h3>{e(name)}</h3>" + table_html(df))
    parts.append("<h3>All metrics</h3><details><summary>show</summary>" + table_html(c.metrics, max_rows=600)
                 + "</details>")
    parts.append("<h2 id='figures'>Figures</h2>")
    sections = list(SECTIONS) + sorted({f.section for f in c.figures} - set(SECTIONS))
    for sec in sections:
        figs = [f for f in c.figures if f.section == sec]
        if sec == "Sensitivity" and (c.sensitivity or figs):
            parts.append("<h3>Sensitivity</h3>")
            for name, df in c.sensitivity.items():
                parts.append(f"<h4>{e(name)}</h4>" + table_html(df, max_rows=60))
        elif figs:
            parts.append(f"<h3>{e(sec)}</h3>")
        parts.extend(_img(f) for f in figs)
    parts.append("<h2 id='references'>References and attribution</h2>" + table_html(c.references))
    parts.append("<p class='small'>EMG and motion capture: Seth A, Dong M, Matias R, Delp S (2019) Front "
                 "Neurorobot 13:90, data from github.com/ComputationalBiomechanicsLab/rmr-solver, licensed CC BY "
                 "4.0 (c) 2023 I. Belli, S. Joshi, J.M. Prendergast, I. Beck, C. Della Santina, L. Peternel, "
                 "A. Seth; processed (filtered, rectified, smoothed, binned) by msk-pipeline. Canonical source: "
                 "https://simtk.org/projects/thoracoscapular.</p>")
    parts.append("</body></html>\n")
    return "\n".join(parts)
