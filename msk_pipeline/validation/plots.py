"""Figures of the validation report, named after the thesis figures (matplotlib, Agg backend).

Every function takes data frames / arrays and returns a :class:`matplotlib.figure.Figure` in
constrained layout, its legends outside the axes (tests/test_figure_layout.py checks every
legend and text against the figure and the other axes);
:func:`figure_bytes` renders it to PNG and SVG bytes that do not change between runs
(fixed SVG hash salt, no dates or software versions in the metadata).

Frames and units: curves in the units of their columns (mm, N, deg); 3-D points in the
global frame in metres (X lateral, Y superior, Z posterior), drawn with lateral, anterior
and superior as the plot axes.
"""

from __future__ import annotations

import contextlib
import io
import re
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib import transforms

STYLE: dict[Any, Any] = {   # rc keys (matplotlib types them as literals)
    "svg.hashsalt": "msk-pipeline", "svg.fonttype": "path", "font.size": 8, "axes.titlesize": 9,
    "axes.labelsize": 8, "legend.fontsize": 6.5, "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.2,
    "figure.dpi": 100, "savefig.dpi": 110, "axes.spines.top": False, "axes.spines.right": False,
    "path.simplify": False,
}
PART_ORDER = ("AC", "CL", "SC")
PART_NAMES = {"AC": "acromial (middle)", "CL": "clavicular (anterior)", "SC": "scapular (posterior)"}
PART_COLOURS = {"AC": "#c0392b", "CL": "#1f5fa8", "SC": "#2e8b57"}
MODEL_COLOUR = "#1f5fa8"
REF_COLOURS = ["#7f7f7f", "#e69f00", "#56b4e9", "#cc79a7", "#009e73", "#d55e00"]
QUANTITY_LABELS = {"length": "length [mm]", "length_rel0": "length / length at 0 deg [-]",
                   "moment_arm": "moment arm [mm] (+ elevates)", "force": "force [N]"}


def figure_bytes(fig, formats=("png", "svg")) -> dict[str, bytes]:
    """PNG and/or SVG bytes of a figure (deterministic), and close it.

    The layout is computed once (the layout engine run as ``Figure.draw`` runs it, without the draw
    around it) and then frozen, so the formats do not each redo it (unless a colorbar ties the figure
    to its layout engine).
    """
    out = {}
    meta = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None}}
    with matplotlib.rc_context(STYLE):
        engine = fig.get_layout_engine()
        if engine is not None:
            fig.set_dpi(STYLE["savefig.dpi"])
            with contextlib.suppress(ValueError):   # as Figure.draw runs it, without drawing the figure
                engine.execute(fig)
            with contextlib.suppress(RuntimeError):
                fig.set_layout_engine("none")
        for fmt in formats:
            buf = io.BytesIO()
            fig.savefig(buf, format=fmt, metadata=meta[fmt])
            out[fmt] = buf.getvalue()
    plt.close(fig)
    return out


def natural_key(text) -> tuple:
    """Sort key that orders numbers inside names by value: SC1, SC2, ..., SC10.

    >>> sorted(["SC10", "SC2", "SC1"], key=natural_key)
    ['SC1', 'SC2', 'SC10']
    """
    return tuple((0, int(t), "") if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", str(text)) if t)


#: distinguishable dark colours and line styles of the lines within one part (the reference corridors use
#: the light REF_COLOURS with dotted means, the part's total is thick black)
LINE_PALETTE = ("#1f4e9c", "#c0392b", "#1e8449", "#7d3c98", "#a04000", "#117a65")
LINE_STYLES = ("-", "--", "-.", (0, (6, 1.5, 1, 1.5, 1, 1.5)))
#: points between the bottom of an axes and the top of a legend put under it (room for tick labels and x label)
BELOW_AXES_PT = 30.0


def line_styles(n: int) -> list[dict]:
    """Colour and line style of ``n`` lines, all (colour, style) pairs distinct up to 24 lines."""
    k = len(LINE_PALETTE)
    return [{"color": LINE_PALETTE[i % k], "ls": LINE_STYLES[(i // k) % len(LINE_STYLES)]} for i in range(n)]


def _legend_below(ax, *, leave_out=frozenset()):
    """The axes' legend (but the labels in ``leave_out``) under its x label, in two columns (three for more
    than eight labels); constrained layout keeps it inside the figure."""
    kept = [(h, lab) for h, lab in zip(*ax.get_legend_handles_labels(), strict=True) if lab not in leave_out]
    ncol = 3 if len(kept) > 8 else 2
    if kept:
        handles, labels = zip(*kept, strict=True)
        where = transforms.offset_copy(ax.transAxes, fig=ax.figure, y=-BELOW_AXES_PT, units="points")
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=where, ncol=ncol,
                  fontsize=STYLE["legend.fontsize"], frameon=False, handlelength=2.6, columnspacing=1.0)


def _shared_legend(fig, axes, *, ncol: int = 4, where: str = "outside lower center", only=None):
    """One legend for the whole figure: every label of ``axes`` (or those in ``only``) once, outside the axes."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if only is None or lab in only:
                seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc=where, ncol=min(ncol, len(seen)),
                   fontsize=STYLE["legend.fontsize"], frameon=False, handlelength=2.6)


def _figure(ncols: int, nrows: int = 1, *, width: float = 10.0, height: float = 3.2, **kw):
    with matplotlib.rc_context(STYLE):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width, height * nrows), squeeze=False, layout="constrained",
                                 **kw)
    return fig, axes


def _parts(curves: pd.DataFrame) -> list[str]:
    present = list(dict.fromkeys(curves["part"])) if len(curves) else []
    return [p for p in PART_ORDER if p in present] + sorted((p for p in present if p not in PART_ORDER),
                                                            key=natural_key)


#: style of the marker at a line's torus-plane crossing (docs/interpretation.md, "Torus-plane crossings")
CROSSING_STYLE = {"marker": "D", "ms": 4.5, "mfc": "white", "mew": 1.3, "ls": "none", "zorder": 5}
CROSSING_GID = "crossing"


def _mark_crossings(ax, curve: pd.DataFrame, line_id: str, angles, colour) -> None:
    """A marker on a line's curve (columns angle_deg, value) at each of its crossing angles [deg].

    Each marker's gid is ``crossing:<line_id>:<angle>``, so tests and :func:`crossing_markers` can
    find it without looking at pixels; the first one of an axes carries the legend label.
    """
    a, v = curve["angle_deg"].to_numpy(float), curve["value"].to_numpy(float)
    for angle in angles or ():
        if not (a.size and a.min() - 1e-9 <= angle <= a.max() + 1e-9):
            continue
        first = not any(str(x.get_gid() or "").startswith(CROSSING_GID) for x in ax.get_lines())
        ax.plot([angle], [np.interp(angle, a, v)], color=colour, gid=f"{CROSSING_GID}:{line_id}:{angle:.3f}",
                label="torus-plane crossing" if first else None, **CROSSING_STYLE)


def crossing_markers(fig) -> list[str]:
    """``<line_id>:<angle>`` of every crossing marker drawn on a figure (see :func:`_mark_crossings`)."""
    return [str(x.get_gid()).split(":", 1)[1] for ax in fig.axes for x in ax.get_lines()
            if str(x.get_gid() or "").startswith(CROSSING_GID + ":")]


def _label(source: str, labels: dict[str, str] | None) -> str:
    return (labels or {}).get(source, source)


def _bands(ax, refs: pd.DataFrame, part: str, sources, max_angle: float, first_colour: int = 0,
           labels: dict[str, str] | None = None) -> None:
    """Reference corridors of ``part`` (one colour per source, min-max filled, mean dotted)."""
    for k, src in enumerate(sources or [], start=first_colour):
        r = refs[(refs["source"] == src) & (refs["part"] == part)].sort_values("angle_deg")
        r = r[r["angle_deg"] <= max_angle + 1e-9]
        if r.empty:
            continue
        col = REF_COLOURS[k % len(REF_COLOURS)]
        ax.fill_between(r["angle_deg"], r["min"], r["max"], color=col, alpha=0.25, lw=0,
                        label=f"{_label(src, labels)} (range)")
        ax.plot(r["angle_deg"], r["mean"], color=col, ls=":", lw=1.0, label=f"{_label(src, labels)} (mean)")


def curves_in_corridors(curves: pd.DataFrame, references: pd.DataFrame, *, movement: str, quantity: str,
                        title: str, sources: list[str] | None = None, model_aggregate: str | None = None,
                        point_sources: list[str] | None = None, parts: list[str] | None = None,
                        crossings: dict[str, list[float]] | None = None, labels: dict[str, str] | None = None):
    """Model lines of each part over reference bands (one panel per part, its legend under it).

    ``curves``: long table (``metrics.model_curves``); ``references``: corridor rows.  Bands
    are drawn for ``sources`` (each one colour, range filled, mean dotted); references with
    few angles (``point_sources``) as mean +/- half-band error bars.  ``model_aggregate``
    ('part_sum', ...) adds the aggregated part curve as a thick black line.  ``crossings``
    (line_id -> angles [deg]) puts a marker on each line's curve at its torus-plane crossings.
    Lines of a part differ in colour and line style and are listed in natural order (SC1, SC2,
    ..., SC10); ``labels`` maps a source to its legend text (author and year).
    """
    from msk_pipeline.validation.metrics import aggregate_curves

    sel = curves[(curves["movement"] == movement) & (curves["quantity"] == quantity)]
    parts = parts or _parts(sel) or list(PART_ORDER)
    fig, axes = _figure(len(parts), height=4.2)
    refs = references[(references["movement"] == movement) & (references["quantity"] == quantity)]
    top = sel["angle_deg"].max() if len(sel) else 90
    for ax, part in zip(axes[0], parts, strict=True):
        ax.set_title(f"{part}: {PART_NAMES.get(part, part)}")
        _bands(ax, refs, part, sources, top, labels=labels)
        for k, src in enumerate(point_sources or []):
            r = refs[(refs["source"] == src) & (refs["part"] == part)].sort_values("angle_deg")
            r = r[r["angle_deg"] <= top + 1e-9]
            if r.empty:
                continue
            ax.errorbar(r["angle_deg"], r["mean"], yerr=[r["mean"] - r["min"], r["max"] - r["mean"]], fmt="s",
                        ms=3, capsize=2, color=REF_COLOURS[(k + 3) % len(REF_COLOURS)],
                        label=f"{_label(src, labels)} (mean, range)")
        p = sel[sel["part"] == part]
        lines = sorted(p["line_id"].unique(), key=natural_key)
        for lid, style in zip(lines, line_styles(len(lines)), strict=True):
            c = p[p["line_id"] == lid].sort_values("angle_deg")
            ax.plot(c["angle_deg"], c["value"], lw=1.0, label=lid, **style)
            _mark_crossings(ax, c, lid, (crossings or {}).get(lid), style["color"])
        if model_aggregate and len(p):
            a = aggregate_curves(p, model_aggregate).sort_values("angle_deg")
            ax.plot(a["angle_deg"], a["value"], color="k", lw=2.2, alpha=0.8,
                    label=f"{part} {model_aggregate.replace('_', ' ')}")
        ax.set_xlabel(f"{movement} angle [deg]")
        ax.set_ylabel(QUANTITY_LABELS.get(quantity, quantity))
    # references and markers: one legend for the figure; the lines of a part: under its panel
    shared = {lab for ax in axes[0] for h, lab in zip(*ax.get_legend_handles_labels(), strict=True)
              if not isinstance(h, matplotlib.lines.Line2D) or h.get_gid() or lab.endswith("(mean)")}
    for ax in axes[0]:
        _legend_below(ax, leave_out=shared)
    fig.suptitle(title)
    _shared_legend(fig, axes[0], ncol=2 if len(shared) > 4 else 4, only=shared)
    return fig


def lines_per_part(curves: pd.DataFrame, *, movement: str, quantity: str, title: str,
                   crossings: dict[str, list[float]] | None = None):
    """Every line of every part (Figs. 8.11-8.13, 8.15-8.17), crossings marked as in :func:`curves_in_corridors`."""
    return curves_in_corridors(curves, curves.iloc[0:0].assign(source=[], min=[], max=[], mean=[]),
                               movement=movement, quantity=quantity, title=title, crossings=crossings)


def versus_path_models(curves: pd.DataFrame, others: pd.DataFrame, *, movement: str, quantity: str, title: str,
                       crossings: dict[str, list[float]] | None = None, references: pd.DataFrame | None = None,
                       sources: list[str] | None = None, labels: dict[str, str] | None = None,
                       own: str = "torus-obstacle"):
    """The run's lines (blue) against the grey corridor of other path models on the same subject.

    ``others``: long table with a ``path_model`` column (``movement, angle_deg, line_id, part,
    quantity, value``); the corridor spans all lines of the part in all other path models
    (Figs. 9.12 and 9.13: via-point and obstacle-set models as grey corridors).  ``crossings``
    marks the torus-plane crossings on the blue lines; ``references`` and ``sources`` add
    reference corridors as in :func:`curves_in_corridors`.  One legend for the figure.
    """
    sel = curves[(curves["movement"] == movement) & (curves["quantity"] == quantity)]
    oth = others[(others["movement"] == movement) & (others["quantity"] == quantity)] if len(others) else others
    parts = _parts(sel) or list(PART_ORDER)
    fig, axes = _figure(len(parts), height=3.6)
    refs = None if references is None else references[(references["movement"] == movement)
                                                      & (references["quantity"] == quantity)]
    for ax, part in zip(axes[0], parts, strict=True):
        ax.set_title(f"{part}: {PART_NAMES.get(part, part)}")
        if refs is not None:
            _bands(ax, refs, part, sources, sel["angle_deg"].max() if len(sel) else 90, first_colour=1, labels=labels)
        if len(oth):
            o = oth[oth["part"] == part]
            for k, (pm, g) in enumerate(o.groupby("path_model", sort=True)):
                band = g.groupby("angle_deg")["value"].agg(["min", "max"]).reset_index()
                ax.fill_between(band["angle_deg"], band["min"], band["max"], color=str(0.3 + 0.2 * k), alpha=0.35,
                                lw=0, label=f"{pm} (range of the part's lines)")
        p = sel[sel["part"] == part]
        for j, lid in enumerate(sorted(p["line_id"].unique(), key=natural_key)):
            c = p[p["line_id"] == lid].sort_values("angle_deg")
            ax.plot(c["angle_deg"], c["value"], color=MODEL_COLOUR, lw=1.0,
                    label=f"{own} (each line)" if j == 0 else None)
            _mark_crossings(ax, c, lid, (crossings or {}).get(lid), MODEL_COLOUR)
        ax.set_xlabel(f"{movement} angle [deg]")
        ax.set_ylabel(QUANTITY_LABELS.get(quantity, quantity))
    fig.suptitle(title)
    _shared_legend(fig, axes[0])
    return fig


def emg_versus_force(emg_curves: dict[str, pd.DataFrame], model_curves: dict[str, pd.DataFrame], *, part: str,
                     title: str, movements: list[str] | None = None):
    """Normalised EMG and normalised model force / activation of one part, one panel per movement.

    ``emg_curves[movement]``: :func:`msk_pipeline.validation.emg.mean_emg_curves`;
    ``model_curves[movement]``: :func:`msk_pipeline.validation.emg.model_part_curves`;
    ``movements``: the panels (default: :func:`emg_movements`, those with both EMG and model curves).
    """
    movements = movements or emg_movements(emg_curves, model_curves, part)
    fig, axes = _figure(max(len(movements), 1), width=4.6 * max(len(movements), 1), height=3.4)
    colour = PART_COLOURS.get(part, MODEL_COLOUR)
    for ax, mov in zip(axes[0], movements, strict=False):
        ax.set_title(f"{part} in {mov}")
        e = emg_curves[mov]
        e = e[e["part"] == part].sort_values("angle_deg")
        scale = 1.0 / e["emg_mean"].max() if e["emg_mean"].max() > 0 else 1.0
        ax.fill_between(e["angle_deg"], e["emg_min"] * scale, e["emg_max"] * scale, color="0.6", alpha=0.35,
                        lw=0, label="EMG, range of trials")
        ax.plot(e["angle_deg"], e["emg_norm"], color="k", marker="o", ms=2.5, label="EMG (mean, normalised)")
        m = model_curves[mov]
        m = m[m["part"] == part]
        whole = m[m["line_id"] == ""].sort_values("angle_deg")
        for j, lid in enumerate(sorted((x for x in m["line_id"].unique() if x), key=natural_key)):
            c = m[(m["line_id"] == lid) & m["significant"]].sort_values("angle_deg")
            if len(c):
                ax.plot(c["angle_deg"], c["force_norm"], color=colour, lw=0.6, alpha=0.6,
                        label="line force (normalised)" if j == 0 else None)
        ax.plot(whole["angle_deg"], whole["force_norm"], color=colour, lw=2, label="part force (normalised)")
        ax.plot(whole["angle_deg"], whole["activation_norm"], color="#e69f00", lw=1.2, ls="--",
                label="activation (normalised)")
        ax.set_xlim(0, 90)
        ax.set_ylim(-0.05, 1.1)
        ax.set_xlabel("elevation angle [deg] (EMG: humerothoracic)")
        ax.set_ylabel("normalised [-]")
    fig.suptitle(title)
    _shared_legend(fig, axes[0], ncol=2 if len(movements) < 2 else 3)
    return fig


def emg_movements(emg_curves: dict[str, pd.DataFrame], model_curves: dict[str, pd.DataFrame], part: str) -> list[str]:
    """The movements with both EMG and model curves of ``part`` (the panels of :func:`emg_versus_force`)."""
    def has(curves, mov):
        c = curves.get(mov)
        return c is not None and bool((c["part"] == part).any())
    return [m for m in sorted(model_curves) if has(emg_curves, m) and has(model_curves, m)
            and bool((model_curves[m]["line_id"] == "").any())]


#: (column prefix, legend label, colour, line style) of the moments figure
MOMENT_LINES = (("required", "required (inverse dynamics)", "k", "-"),
                ("muscle", "deltoid (sum of the lines)", MODEL_COLOUR, "-"),
                ("reserve", "reserve torque", "#d55e00", "--"),
                ("residual", "residual (left to other structures)", "#009e73", ":"))
MOMENT_AXES = (("axis", "about the movement axis"), ("x", "about global X (lateral)"),
               ("y", "about global Y (superior)"), ("z", "about global Z (posterior)"))
#: the columns of moments.csv the figure draws (an older or partial table without them: no figure)
MOMENT_COLUMNS = tuple(f"{line[0]}_{axis[0]}_nm" for line in MOMENT_LINES for axis in MOMENT_AXES)


def moments_figure(moments: pd.DataFrame, *, movement: str, title: str):
    """Required, muscle, reserve and residual moment about the GH centre per axis against angle (moments.csv).

    One panel per axis (the movement axis, then global X, Y, Z); against time when the angle is
    not monotonic (a recorded movement).
    """
    m = moments[moments["movement"] == movement]
    angle = m["angle_deg"].to_numpy(float)
    by_angle = angle.size < 2 or bool(np.all(np.diff(angle) > 0) or np.all(np.diff(angle) < 0))
    x, xlabel = (angle, f"{movement} angle [deg]") if by_angle else (m["time_s"].to_numpy(float), "time [s]")
    fig, axes = _figure(2, 2, width=9.0, height=2.9, sharex=True)
    for ax, (axis, name) in zip(axes.flat, MOMENT_AXES, strict=True):
        for prefix, label, colour, ls in MOMENT_LINES:
            ax.plot(x, m[f"{prefix}_{axis}_nm"].to_numpy(float), color=colour, ls=ls, lw=1.3, label=label)
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_title(name)
        ax.set_ylabel("moment [N m]")
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    fig.suptitle(title)
    _shared_legend(fig, axes.flat)
    return fig


# --- 3-D views ---------------------------------------------------------------------------------------

#: (title, elevation, azimuth, the plot axis seen end-on: its ticks are hidden) of the five views of Fig. 8.8
VIEWS_5 = (("right side", 0, 0, "x"), ("front", 0, 90, "y"), ("back", 0, -90, "y"), ("top", 90, -90, "z"),
           ("oblique", 25, 50, ""))
BONE_COLOURS = {"humerus": "#e8d48b", "scapula": "#cfc1a6", "clavicle": "#b9cbd8"}
INSIDE = "#ff00ff"          # the parts of paths inside a bone
AXIS_LABELS = ("lateral [mm]", "anterior [mm]", "superior [mm]")


def _to_plot(p):
    """Global (X lateral, Y superior, Z posterior) -> plot axes (lateral, anterior, superior)."""
    p = np.asarray(p, float)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def _draw_model(ax, points, tori_g, parts, meshes=None, humerus_axis=None, *, highlight=(), inside=None,
                highlight_bones=()):
    """Bones (one colour each; ``highlight_bones`` opaque, the others faint), lines in their part's colour
    (``highlight``: the indices drawn thick, the others faint) and ``inside``: per line the points of its
    path inside a bone (magenta)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]

    for name, (verts, faces) in (meshes or {}).items():
        tri = _to_plot(np.asarray(verts)[np.asarray(faces)]) * 1000
        alpha = (0.45 if name in highlight_bones else 0.12) if len(highlight_bones) else 0.25
        ax.add_collection3d(Poly3DCollection(tri, facecolors=BONE_COLOURS.get(name, "#e8d48b"), linewidths=0,
                                             alpha=alpha, shade=True, axlim_clip=True))
    if humerus_axis is not None:
        h = _to_plot(np.asarray(humerus_axis)) * 1000
        ax.plot(h[:, 0], h[:, 1], h[:, 2], color="#b8860b", lw=4, alpha=0.5)
    ends: dict[str, list] = {}                  # colour -> per line (origin, insertion[, torus centre])
    for i, part in enumerate(parts):
        col = PART_COLOURS.get(part, MODEL_COLOUR)
        p = _to_plot(points[i]) * 1000
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p) == 0:
            continue
        faint = bool(len(highlight)) and i not in highlight
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=col, lw=0.6 if faint else (2.2 if len(highlight) else 1.2),
                alpha=0.35 if faint else 1.0)
        ends.setdefault(col, []).append((p[0], p[-1]))
        if tori_g is not None and np.all(np.isfinite(tori_g[i])):
            ends[col][-1] += (_to_plot(tori_g[i]) * 1000,)
    for col, rows in ends.items():              # one artist per marker and part (cheaper to draw than one each)
        for k, marker in enumerate("o^x"):
            q = np.array([r[k] for r in rows if len(r) > k])
            if len(q):
                ax.plot(q[:, 0], q[:, 1], q[:, 2], ls="none", marker=marker, ms=3.5, color=col)
    for q in (inside or {}).values():
        q = _to_plot(np.asarray(q)) * 1000
        if len(q):
            ax.plot(q[:, 0], q[:, 1], q[:, 2], ls="none", marker="o", ms=2.5, color=INSIDE, zorder=6)
    ax.plot([0], [0], [0], ls="none", color="k", ms=5, marker="+")


def _equal_axes(ax, pts):
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return
    c = (pts.max(0) + pts.min(0)) / 2
    r = max((pts.max(0) - pts.min(0)).max() / 2, 1.0)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1), zoom=0.86)  # room inside the axes for the tick and axis labels


def _axes_3d(ax, end_on: str = "") -> None:
    """Labelled axes with few ticks; the axis seen end-on gets no ticks nor label (they would pile up)."""
    for name, axis, label in zip("xyz", (ax.xaxis, ax.yaxis, ax.zaxis), AXIS_LABELS, strict=True):
        if name == end_on:
            axis.set_ticks([])
            axis.set_label_text("")
            continue
        axis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
        axis.set_label_text(label)
        axis.labelpad = 2
    ax.tick_params(labelsize=6, pad=0)


def _key(fig, grid: tuple[int, int, int], parts, meshes=None, *, tori: bool = True, axis: bool = True,
         highlight_bones=(), inside=False):
    """The colour key of a 3-D figure of ``grid`` = (rows, columns, panels): parts, markers, bones; in the
    first empty cell of the grid, or beside the panels when the grid is full."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = [
        Line2D([], [], color=PART_COLOURS.get(p, MODEL_COLOUR), lw=1.5, label=f"{p}: {PART_NAMES.get(p, p)}")
        for p in dict.fromkeys(parts)]
    handles += [Line2D([], [], color="0.3", marker="o", ls="none", ms=4, label="origin"),
                Line2D([], [], color="0.3", marker="^", ls="none", ms=4, label="insertion")]
    if tori:
        handles.append(Line2D([], [], color="0.3", marker="x", ls="none", ms=4, label="torus centre"))
    if axis:
        handles.append(Line2D([], [], color="#b8860b", lw=4, alpha=0.5, label="humerus axis"))
    handles.append(Line2D([], [], color="k", marker="+", ls="none", ms=5, label="GH centre"))
    if inside:
        handles.append(Line2D([], [], color=INSIDE, marker="o", ls="none", ms=3, label="path inside a bone"))
    for name in (meshes or {}):
        handles.append(Patch(color=BONE_COLOURS.get(name, "#e8d48b"), alpha=0.6,
                             label=f"{name} (entered)" if name in highlight_bones else name))
    kw = {"handles": handles, "fontsize": STYLE["legend.fontsize"] + 1, "frameon": False}
    nrows, ncols, n = grid
    if n < nrows * ncols:
        cell = fig.add_subplot(nrows, ncols, n + 1)
        cell.axis("off")
        cell.legend(loc="center", **kw)
    else:
        fig.legend(loc="outside right upper", **kw)


def model_views(points_m, tori_g_m, parts, *, title: str, views=VIEWS_5, meshes=None, humerus_axis_m=None,
                highlight=(), inside=None, highlight_bones=()):
    """One pose from several viewpoints (Fig. 8.8): lines, origins (o), insertions (^), torus centres (x).

    ``points_m`` (n, K, 3) global polylines, ``tori_g_m`` (n, 3) global torus centres or None,
    ``parts`` (n,) part of each line, ``meshes`` {name: (vertices (V, 3) global m, faces (T, 3))};
    ``highlight``: indices of lines drawn thick (the others faint), ``inside``: line -> its points
    inside a bone (magenta), ``highlight_bones``: the bones they enter (opaque, the others faint).
    Three panels a row; the colour key in the first empty cell (or beside the panels).
    """
    ncols = min(3, len(views))
    nrows = -(-len(views) // ncols)
    with matplotlib.rc_context(STYLE):
        full = len(views) == nrows * ncols
        fig = plt.figure(figsize=(3.6 * ncols + 1.6 * full, 3.5 * nrows), layout="constrained")
        allp = _to_plot(np.asarray(points_m).reshape(-1, 3)) * 1000
        for k, (name, elev, azim, end_on) in enumerate(views):
            ax = fig.add_subplot(nrows, ncols, k + 1, projection="3d")
            _draw_model(ax, np.asarray(points_m), tori_g_m, parts, meshes, humerus_axis_m, highlight=highlight,
                        inside=inside, highlight_bones=highlight_bones)
            _equal_axes(ax, allp)
            ax.view_init(elev=elev, azim=azim)
            ax.set_title(name)
            _axes_3d(ax, end_on)
        _key(fig, (nrows, ncols, len(views)), parts, meshes, tori=tori_g_m is not None, axis=humerus_axis_m is not None,
             highlight_bones=highlight_bones, inside=bool(inside))
        fig.suptitle(title)
    return fig


def model_poses(poses: list[tuple[str, np.ndarray, np.ndarray | None, np.ndarray | None]], parts, *, title: str,
                view=(15, 35), meshes_of_pose=None):
    """Several poses side by side (Figs. 8.10 and 8.14), three a row, one colour key (as in :func:`model_views`).

    ``poses``: (label, points (n, K, 3), tori (n, 3) or None, humerus axis (2, 3) or None), global m.
    """
    ncols = min(3, len(poses))
    nrows = -(-len(poses) // ncols)
    meshes = meshes_of_pose or [None] * len(poses)
    with matplotlib.rc_context(STYLE):
        full = len(poses) == nrows * ncols
        fig = plt.figure(figsize=(3.8 * ncols + 1.6 * full, 3.7 * nrows), layout="constrained")
        allp = _to_plot(np.concatenate([np.asarray(p[1]).reshape(-1, 3) for p in poses])) * 1000
        for k, (label, pts, tori, axis) in enumerate(poses):
            ax = fig.add_subplot(nrows, ncols, k + 1, projection="3d")
            _draw_model(ax, np.asarray(pts), tori, parts, meshes[k], axis)
            _equal_axes(ax, allp)
            ax.view_init(elev=view[0], azim=view[1])
            ax.set_title(label)
            _axes_3d(ax)
        _key(fig, (nrows, ncols, len(poses)), parts, meshes[0], tori=poses[0][2] is not None,
             axis=poses[0][3] is not None)
        fig.suptitle(title)
    return fig


def torus_cross_section(torus_h_mm, radius_mm, parts, line_ids, *, ellipse=None, origins_h_mm=None, title: str):
    """Torus centres (and circles of radius R) in the humerus x-y plane (Figs. 7.13 / 8.5 style).

    ``ellipse`` = (centre x, centre y, a, b) in mm: the humeral section of the bone correction.
    ``origins_h_mm`` (n, 3): origins at rest in the humerus frame, drawn as projections.
    """
    fig, axes = _figure(1, width=5.5, height=6.0)
    ax = axes[0, 0]
    t = np.asarray(torus_h_mm, float)
    for i, (part, lid) in enumerate(zip(parts, line_ids, strict=True)):
        col = PART_COLOURS.get(part, MODEL_COLOUR)
        ax.scatter(t[i, 0], t[i, 1], color=col, marker="x", s=20)
        ax.add_patch(matplotlib.patches.Circle((t[i, 0], t[i, 1]), radius_mm[i], fill=False, color=col, lw=0.5,
                                               alpha=0.5))
        ax.annotate(lid, (t[i, 0], t[i, 1]), fontsize=6, xytext=(2, 2), textcoords="offset points")
        if origins_h_mm is not None:
            o = np.asarray(origins_h_mm, float)[i]
            ax.scatter(o[0], o[1], color=col, marker="o", s=8)
    if ellipse is not None:
        cx, cy, a, b = ellipse
        ax.add_patch(matplotlib.patches.Ellipse((cx, cy), 2 * a, 2 * b, fill=True, color="#e8d48b", alpha=0.6,
                                                label="humerus section"))
    for part in dict.fromkeys(parts):
        ax.scatter([], [], color=PART_COLOURS.get(part, MODEL_COLOUR), marker="x", label=f"{part} torus centres")
    ax.scatter([], [], color="0.3", marker="o", s=8, label="origins at rest (projected)")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("humerus x (lateral) [mm]")
    ax.set_ylabel("humerus y (posterior) [mm]")
    ax.set_title(title)
    _shared_legend(fig, [ax], ncol=3)
    return fig


def attachments_view(origins_g_mm, insertions_h_mm, parts, line_ids, *, title: str):
    """Attachment clusters: origins (global frame, top view) and insertions (humerus frame, lateral view)."""
    fig, axes = _figure(2, width=8.0, height=4.0)
    o, ins = np.asarray(origins_g_mm, float), np.asarray(insertions_h_mm, float)
    for i, (part, lid) in enumerate(zip(parts, line_ids, strict=True)):
        col = PART_COLOURS.get(part, MODEL_COLOUR)
        axes[0, 0].scatter(o[i, 0], -o[i, 2], color=col, s=12)
        axes[0, 0].annotate(lid, (o[i, 0], -o[i, 2]), fontsize=6, xytext=(2, 2), textcoords="offset points")
        axes[0, 1].scatter(ins[i, 1], ins[i, 2], color=col, s=12)
        axes[0, 1].annotate(lid, (ins[i, 1], ins[i, 2]), fontsize=6, xytext=(2, 2), textcoords="offset points")
    axes[0, 0].set_title("origins, top view (global)")
    axes[0, 0].set_xlabel("lateral X [mm]")
    axes[0, 0].set_ylabel("anterior -Z [mm]")
    axes[0, 1].set_title("insertions (humerus frame)")
    axes[0, 1].set_xlabel("humerus y (posterior) [mm]")
    axes[0, 1].set_ylabel("humerus z (distal) [mm]")
    axes[0, 1].invert_yaxis()
    for ax in axes[0]:
        ax.set_aspect("equal", adjustable="datalim")
    for part in dict.fromkeys(parts):
        axes[0, 0].scatter([], [], color=PART_COLOURS.get(part, MODEL_COLOUR), s=12,
                           label=f"{part}: {PART_NAMES.get(part, part)}")
    fig.suptitle(title)
    _shared_legend(fig, axes[0], ncol=3)
    return fig

