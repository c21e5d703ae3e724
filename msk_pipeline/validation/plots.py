"""Figures of the validation report, named after the thesis figures (matplotlib, Agg backend).

Every function takes data frames / arrays and returns a :class:`matplotlib.figure.Figure`;
:func:`figure_bytes` renders it to PNG and SVG bytes that do not change between runs
(fixed SVG hash salt, no dates or software versions in the metadata).

Frames and units: curves in the units of their columns (mm, N, deg); 3-D points in the
global frame in metres (X lateral, Y superior, Z posterior), drawn with lateral, anterior
and superior as the plot axes.
"""

from __future__ import annotations

import io
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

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
    """PNG and/or SVG bytes of a figure (deterministic), and close it."""
    out = {}
    meta = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None}}
    with matplotlib.rc_context(STYLE):
        for fmt in formats:
            buf = io.BytesIO()
            fig.savefig(buf, format=fmt, metadata=meta[fmt])
            out[fmt] = buf.getvalue()
    plt.close(fig)
    return out


def _legend(ax, **kw):
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**{"fontsize": STYLE["legend.fontsize"], **kw})


def _tight(fig):
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        fig.tight_layout()


def _figure(ncols: int, nrows: int = 1, *, width: float = 10.0, height: float = 3.2, **kw):
    with matplotlib.rc_context(STYLE):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width, height * nrows), squeeze=False, **kw)
    return fig, axes


def _line_colours(n: int, part: str):
    base = matplotlib.colors.to_rgb(PART_COLOURS.get(part, MODEL_COLOUR))
    return [tuple(c * (0.55 + 0.45 * k / max(n - 1, 1)) for c in base) for k in range(n)]


def _parts(curves: pd.DataFrame) -> list[str]:
    present = list(dict.fromkeys(curves["part"])) if len(curves) else []
    return [p for p in PART_ORDER if p in present] + sorted(p for p in present if p not in PART_ORDER)


def _empty(ax, text: str):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=7, color="0.4", wrap=True)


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


def _bands(ax, refs: pd.DataFrame, part: str, sources, max_angle: float, first_colour: int = 0) -> None:
    """Reference corridors of ``part`` (one colour per source, min-max filled, mean dashed)."""
    for k, src in enumerate(sources or [], start=first_colour):
        r = refs[(refs["source"] == src) & (refs["part"] == part)].sort_values("angle_deg")
        r = r[r["angle_deg"] <= max_angle + 1e-9]
        if r.empty:
            continue
        col = REF_COLOURS[k % len(REF_COLOURS)]
        ax.fill_between(r["angle_deg"], r["min"], r["max"], color=col, alpha=0.25, lw=0, label=f"{src} (min-max)")
        ax.plot(r["angle_deg"], r["mean"], color=col, ls="--", lw=0.8)


def curves_in_corridors(curves: pd.DataFrame, references: pd.DataFrame, *, movement: str, quantity: str,
                        title: str, sources: list[str] | None = None, model_aggregate: str | None = None,
                        point_sources: list[str] | None = None, parts: list[str] | None = None,
                        crossings: dict[str, list[float]] | None = None):
    """Model lines of each part over reference bands (one panel per part).

    ``curves``: long table (``metrics.model_curves``); ``references``: corridor rows.  Bands
    are drawn for ``sources`` (each one colour, min-max filled, mean dashed); references with
    few angles (``point_sources``) as mean +/- half-band error bars.  ``model_aggregate``
    ('part_sum', ...) adds the aggregated part curve as a thick line.  ``crossings``
    (line_id -> angles [deg]) puts a marker on each line's curve at its torus-plane crossings.
    """
    from msk_pipeline.validation.metrics import aggregate_curves

    sel = curves[(curves["movement"] == movement) & (curves["quantity"] == quantity)]
    parts = parts or _parts(sel) or list(PART_ORDER)
    fig, axes = _figure(len(parts))
    refs = references[(references["movement"] == movement) & (references["quantity"] == quantity)]
    for ax, part in zip(axes[0], parts, strict=True):
        ax.set_title(f"{part}: {PART_NAMES.get(part, part)}")
        _bands(ax, refs, part, sources, sel["angle_deg"].max() if len(sel) else 90)
        for k, src in enumerate(point_sources or []):
            r = refs[(refs["source"] == src) & (refs["part"] == part)].sort_values("angle_deg")
            r = r[r["angle_deg"] <= (sel["angle_deg"].max() if len(sel) else 90) + 1e-9]
            if r.empty:
                continue
            ax.errorbar(r["angle_deg"], r["mean"], yerr=[r["mean"] - r["min"], r["max"] - r["mean"]], fmt="s",
                        ms=3, capsize=2, color=REF_COLOURS[(k + 3) % len(REF_COLOURS)], label=f"{src} (mean, band)")
        p = sel[sel["part"] == part]
        lines = sorted(p["line_id"].unique())
        for lid, col in zip(lines, _line_colours(len(lines), part), strict=True):
            c = p[p["line_id"] == lid].sort_values("angle_deg")
            ax.plot(c["angle_deg"], c["value"], color=col, lw=1.0, label=lid)
            _mark_crossings(ax, c, lid, (crossings or {}).get(lid), col)
        if model_aggregate and len(p):
            a = aggregate_curves(p, model_aggregate).sort_values("angle_deg")
            ax.plot(a["angle_deg"], a["value"], color="k", lw=2.0, label=f"{part} {model_aggregate.replace('_', ' ')}")
        if p.empty:
            _empty(ax, f"no model {quantity} for {part}")
        ax.set_xlabel(f"{movement} angle [deg]")
        ax.set_ylabel(QUANTITY_LABELS.get(quantity, quantity))
        _legend(ax, loc="best", ncol=2)
    fig.suptitle(title)
    _tight(fig)
    return fig


def lines_per_part(curves: pd.DataFrame, *, movement: str, quantity: str, title: str,
                   crossings: dict[str, list[float]] | None = None):
    """Every line of every part (Figs. 8.11-8.13, 8.15-8.17), crossings marked as in :func:`curves_in_corridors`."""
    return curves_in_corridors(curves, curves.iloc[0:0].assign(source=[], min=[], max=[], mean=[]),
                               movement=movement, quantity=quantity, title=title, crossings=crossings)


def versus_path_models(curves: pd.DataFrame, others: pd.DataFrame, *, movement: str, quantity: str, title: str,
                       crossings: dict[str, list[float]] | None = None, references: pd.DataFrame | None = None,
                       sources: list[str] | None = None):
    """Torus-model lines (blue) against the grey corridor of other path models on the same subject.

    ``others``: long table with a ``path_model`` column (``movement, angle_deg, line_id, part,
    quantity, value``); the corridor spans all lines of the part in all other path models
    (Figs. 9.12 and 9.13: via-point and obstacle-set models as grey corridors).  ``crossings``
    marks the torus-plane crossings on the blue lines; ``references`` and ``sources`` add
    reference corridors as in :func:`curves_in_corridors`.
    """
    sel = curves[(curves["movement"] == movement) & (curves["quantity"] == quantity)]
    oth = others[(others["movement"] == movement) & (others["quantity"] == quantity)] if len(others) else others
    parts = _parts(sel) or list(PART_ORDER)
    fig, axes = _figure(len(parts))
    refs = None if references is None else references[(references["movement"] == movement)
                                                      & (references["quantity"] == quantity)]
    for ax, part in zip(axes[0], parts, strict=True):
        ax.set_title(f"{part}: {PART_NAMES.get(part, part)}")
        if refs is not None:
            _bands(ax, refs, part, sources, sel["angle_deg"].max() if len(sel) else 90, first_colour=1)
        if len(oth):
            o = oth[oth["part"] == part]
            for k, (pm, g) in enumerate(o.groupby("path_model", sort=True)):
                band = g.groupby("angle_deg")["value"].agg(["min", "max"]).reset_index()
                ax.fill_between(band["angle_deg"], band["min"], band["max"], color=str(0.45 + 0.2 * k), alpha=0.35,
                                lw=0, label=f"{pm} (all {part} lines)")
        p = sel[sel["part"] == part]
        for j, lid in enumerate(sorted(p["line_id"].unique())):
            c = p[p["line_id"] == lid].sort_values("angle_deg")
            ax.plot(c["angle_deg"], c["value"], color=MODEL_COLOUR, lw=1.0, label="torus-obstacle" if j == 0 else None)
            _mark_crossings(ax, c, lid, (crossings or {}).get(lid), MODEL_COLOUR)
        if p.empty:
            _empty(ax, f"no model {quantity}")
        ax.set_xlabel(f"{movement} angle [deg]")
        ax.set_ylabel(QUANTITY_LABELS.get(quantity, quantity))
        _legend(ax, loc="best")
    fig.suptitle(title)
    _tight(fig)
    return fig


def emg_versus_force(emg_curves: dict[str, pd.DataFrame], model_curves: dict[str, pd.DataFrame], *, part: str,
                     title: str):
    """Normalised EMG and normalised model force / activation of one part, abduction and flexion panels.

    ``emg_curves[movement]``: :func:`msk_pipeline.validation.emg.mean_emg_curves`;
    ``model_curves[movement]``: :func:`msk_pipeline.validation.emg.model_part_curves`.
    """
    movements = ["abduction", "flexion"]
    fig, axes = _figure(2, width=8.0)
    for ax, mov in zip(axes[0], movements, strict=True):
        ax.set_title(f"{part} in {mov}")
        e = emg_curves.get(mov)
        m = model_curves.get(mov)
        drew = False
        if e is not None and len(e):
            e = e[e["part"] == part].sort_values("angle_deg")
            if len(e):
                scale = 1.0 / e["emg_mean"].max() if e["emg_mean"].max() > 0 else 1.0
                ax.fill_between(e["angle_deg"], e["emg_min"] * scale, e["emg_max"] * scale, color="0.6", alpha=0.35,
                                lw=0, label="EMG, range of trials")
                ax.plot(e["angle_deg"], e["emg_norm"], color="k", marker="o", ms=2.5, label="EMG (mean, normalised)")
                drew = True
        if m is not None and len(m):
            m = m[m["part"] == part]
            whole = m[m["line_id"] == ""].sort_values("angle_deg")
            for j, lid in enumerate(sorted(x for x in m["line_id"].unique() if x)):
                c = m[(m["line_id"] == lid) & m["significant"]].sort_values("angle_deg")
                if len(c):
                    ax.plot(c["angle_deg"], c["force_norm"], color=PART_COLOURS.get(part, MODEL_COLOUR), lw=0.6,
                            alpha=0.6, label="line force (normalised)" if j == 0 else None)
            if len(whole):
                ax.plot(whole["angle_deg"], whole["force_norm"], color=PART_COLOURS.get(part, MODEL_COLOUR), lw=2,
                        label="part force (normalised)")
                ax.plot(whole["angle_deg"], whole["activation_norm"], color="#e69f00", lw=1.2, ls="--",
                        label="activation (normalised)")
                drew = True
        if not drew:
            _empty(ax, f"no EMG or model data for {mov}")
        ax.set_xlim(0, 90)
        ax.set_ylim(-0.05, 1.1)
        ax.set_xlabel("elevation angle [deg] (EMG: humerothoracic)")
        ax.set_ylabel("normalised [-]")
        _legend(ax, loc="upper left")
    fig.suptitle(title)
    _tight(fig)
    return fig


# --- 3-D views ---------------------------------------------------------------------------------------

#: (title, elevation, azimuth) of the five views of Fig. 8.8
VIEWS_5 = (("right side", 0, 0), ("front", 0, 90), ("back", 0, -90), ("top", 90, -90), ("general", 25, 50))


def _to_plot(p):
    """Global (X lateral, Y superior, Z posterior) -> plot axes (lateral, anterior, superior)."""
    p = np.asarray(p, float)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def _draw_model(ax, points, tori_g, parts, meshes=None, humerus_axis=None):
    for verts, faces in (meshes or {}).values():
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]
        faces = np.asarray(faces)
        step = max(1, len(faces) // 2500)
        tri = _to_plot(np.asarray(verts)[faces[::step]]) * 1000
        ax.add_collection3d(Poly3DCollection(tri, facecolor="#e8d48b", edgecolor="none", alpha=0.35))
    if humerus_axis is not None:
        h = _to_plot(np.asarray(humerus_axis)) * 1000
        ax.plot(h[:, 0], h[:, 1], h[:, 2], color="#b8860b", lw=4, alpha=0.5)
    for i, part in enumerate(parts):
        col = PART_COLOURS.get(part, MODEL_COLOUR)
        p = _to_plot(points[i]) * 1000
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p) == 0:
            continue
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=col, lw=1.2)
        ax.scatter(*p[0], color=col, s=8, marker="o")
        ax.scatter(*p[-1], color=col, s=8, marker="^")
        if tori_g is not None and np.all(np.isfinite(tori_g[i])):
            t = _to_plot(tori_g[i]) * 1000
            ax.scatter(*t, color=col, s=10, marker="x")
    ax.scatter(0, 0, 0, color="k", s=12, marker="+")


def _equal_axes(ax, pts):
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return
    c = (pts.max(0) + pts.min(0)) / 2
    r = max((pts.max(0) - pts.min(0)).max() / 2, 1.0)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))


def model_views(points_m, tori_g_m, parts, *, title: str, views=VIEWS_5, meshes=None, humerus_axis_m=None):
    """One pose from several viewpoints (Fig. 8.8): lines, origins (o), insertions (^), torus centres (x).

    ``points_m`` (n, K, 3) global polylines, ``tori_g_m`` (n, 3) global torus centres or None,
    ``parts`` (n,) part of each line, ``meshes`` {name: (vertices (V, 3) global m, faces (T, 3))}.
    """
    with matplotlib.rc_context(STYLE):
        fig = plt.figure(figsize=(3.0 * len(views), 3.3))
        allp = _to_plot(np.asarray(points_m).reshape(-1, 3)) * 1000
        for k, (name, elev, azim) in enumerate(views):
            ax = fig.add_subplot(1, len(views), k + 1, projection="3d")
            _draw_model(ax, np.asarray(points_m), tori_g_m, parts, meshes, humerus_axis_m)
            _equal_axes(ax, allp)
            ax.view_init(elev=elev, azim=azim)
            ax.set_title(name)
            ax.set_xlabel("lat [mm]", labelpad=-8)
            ax.set_ylabel("ant [mm]", labelpad=-8)
            ax.set_zlabel("sup [mm]", labelpad=-8)
            ax.tick_params(labelsize=5, pad=-3)
        fig.suptitle(title)
        _tight(fig)
    return fig


def model_poses(poses: list[tuple[str, np.ndarray, np.ndarray | None, np.ndarray | None]], parts, *, title: str,
                view=(15, 35), meshes_of_pose=None):
    """Several poses side by side (Figs. 8.10 and 8.14: 0, 45 and 90 deg).

    ``poses``: (label, points (n, K, 3), tori (n, 3) or None, humerus axis (2, 3) or None), global m.
    """
    with matplotlib.rc_context(STYLE):
        fig = plt.figure(figsize=(3.3 * len(poses), 3.5))
        allp = _to_plot(np.concatenate([np.asarray(p[1]).reshape(-1, 3) for p in poses])) * 1000
        for k, (label, pts, tori, axis) in enumerate(poses):
            ax = fig.add_subplot(1, len(poses), k + 1, projection="3d")
            _draw_model(ax, np.asarray(pts), tori, parts, (meshes_of_pose or [None] * len(poses))[k], axis)
            _equal_axes(ax, allp)
            ax.view_init(elev=view[0], azim=view[1])
            ax.set_title(label)
            ax.tick_params(labelsize=5, pad=-3)
        fig.suptitle(title)
        _tight(fig)
    return fig


def torus_cross_section(torus_h_mm, radius_mm, parts, line_ids, *, ellipse=None, origins_h_mm=None, title: str):
    """Torus centres (and circles of radius R) in the humerus x-y plane (Figs. 7.13 / 8.5 style).

    ``ellipse`` = (centre x, centre y, a, b) in mm: the humeral section of the bone correction.
    ``origins_h_mm`` (n, 3): origins at rest in the humerus frame, drawn as projections.
    """
    fig, axes = _figure(1, width=5.0, height=5.0)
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
    _legend(ax, loc="best")
    ax.set_title(title)
    _tight(fig)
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
    fig.suptitle(title)
    _tight(fig)
    return fig

