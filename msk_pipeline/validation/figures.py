"""The catalogue of the report's figures: one entry per figure, what it shows and what it needs.

An :class:`Entry` names its figure (a file stem, with the thesis figure it corresponds to where
there is one), says what it shows (its caption), which plot of :mod:`~msk_pipeline.validation.plots`
draws it and what it needs (:data:`NEEDS`: curves of a quantity, the other path models, the EMG,
the model, the 3-D poses...).  :func:`build_figures` draws every entry whose needs are met, once
per movement of the curves (``per="movement"``), per deltoid part (``"part"``) or once (``"run"``).

Pure: the stage reads the artefacts and the meshes and hands them in as :class:`FigureInputs`.
"""

from __future__ import annotations

import contextlib
import io
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import pandas as pd

from msk_pipeline.core.crossings import crossing_angles
from msk_pipeline.core.kinematics import Kinematics
from msk_pipeline.core.model import A_REST, ShoulderModel
from msk_pipeline.errors import MskError
from msk_pipeline.io.atomic import npz_bytes
from msk_pipeline.io.cache import BytesStore, code_key, content_key
from msk_pipeline.validation import plots as P
from msk_pipeline.validation.anatomy import PENETRATION_TOLERANCE_MM, penetrating_lines, sample_polyline
from msk_pipeline.validation.emg import PARTS, EmgComparison
from msk_pipeline.validation.metrics import PATH_MODEL_CORRIDOR, PATH_MODEL_METHOD
from msk_pipeline.validation.report import Figure

CROSSING_CAPTION = (" Diamonds (in the line's colour) mark where each line's origin crosses its torus plane "
                    "(crossings.csv): past that angle the via-point moment arm of the subject's data changes sign.")
OPENSIM_MODELS = ["opensim_MoBL_ARMS_41", "opensim_Wu_shoulder_via_points", "opensim_TSM_Seth2019_subject",
                  "opensim_DAS4_v4"]


@dataclass
class FigureInputs:
    """What the figures are drawn from (None: not available for this run)."""
    curves: pd.DataFrame                       # model curves (movement, angle_deg, line_id, part, quantity, value)
    references: pd.DataFrame
    movement: str = ""                         # the run's movement (name of its poses figure)
    own: str = "torus"                         # the run's path model
    others: pd.DataFrame | None = None         # lengths (and forces) of the other path models, long table
    emg: EmgComparison | None = None
    crossings: pd.DataFrame | None = None      # crossings.csv
    model_arms: pd.DataFrame | None = None     # moment arms of every path model (the run's first)
    model: ShoulderModel | None = None
    kinematics: Kinematics | None = None
    paths: dict | None = None                  # paths.npz
    bones: dict | None = None                  # bone meshes, global frame, m, rest pose
    penetration: pd.DataFrame | None = None    # anatomy_penetration
    moments: pd.DataFrame | None = None        # moments.csv


@dataclass
class _Views:
    """The 3-D material derived from :class:`FigureInputs` once: poses, decimated bones, penetrating lines."""
    poses: list = field(default_factory=list)  # (label, points (n, K, 3), tori global (n, 3), humerus axis (2, 3))
    meshes: list | None = None                 # per pose: bone name -> (vertices, faces)
    penetrating: dict | None = None            # frame, selection, angle, text, meshes of the penetrating lines


@dataclass(frozen=True)
class Entry:
    """One figure of the report.

    ``name`` and ``caption`` may hold ``{movement}``, ``{part}``, ``{part_name}``, ``{own}``,
    ``{method}`` and, in ``name``, ``{fig}``: the thesis figure of this movement or part in
    ``fig`` (``"fig9_6_"``), or nothing.  ``plot(inputs, views, key)`` returns a matplotlib figure;
    ``vector``: also written as SVG (the 3-D views are PNG only: thousands of bone faces).
    ``depends(inputs, views, key)``: all that the figure is drawn from (``key`` too, if the plot uses
    it), when that is less than the run (the model alone: the same for every movement of a subject);
    :func:`build_figures` then keeps its bytes in its ``cache`` under a key of that, of the entry's
    name, the formats, the code and matplotlib's version.
    """
    name: str
    section: str
    caption: str | Callable[[_Views], str]
    plot: Callable[[FigureInputs, _Views, str], object]
    needs: tuple[str, ...]
    per: str = "movement"
    fig: Mapping[str, str] = field(default_factory=dict)
    vector: bool = True
    depends: Callable[[FigureInputs, _Views, str], object] | None = None


T = TypeVar("T")


def _given(value: T | None) -> T:
    """An input that the entry's needs guarantee (they are checked before it is drawn)."""
    assert value is not None
    return value


def _has_curves(quantity: str) -> Callable[[FigureInputs, _Views, str], bool]:
    return lambda inp, v, key: quantity in set(inp.curves.loc[inp.curves["movement"] == key, "quantity"])


#: need -> is it met for (inputs, views, movement or part)
NEEDS: dict[str, Callable[[FigureInputs, _Views, str], bool]] = {
    **{q: _has_curves(q) for q in ("force", "length", "length_rel0", "moment_arm")},
    "others": lambda inp, v, key: inp.others is not None and len(inp.others) > 0,
    "others_force": lambda inp, v, key: inp.others is not None and bool((inp.others["quantity"] == "force").any()),
    "model_arms": lambda inp, v, key: inp.model_arms is not None and bool((inp.model_arms["movement"] == key).any()),
    "emg": lambda inp, v, key: inp.emg is not None and bool(P.emg_movements(inp.emg.curves, inp.emg.model, key)),
    "moments": lambda inp, v, key: (inp.moments is not None and set(P.MOMENT_COLUMNS) <= set(inp.moments)
                                    and bool((inp.moments["movement"] == key).any())),
    "model": lambda inp, v, key: inp.model is not None,
    "poses": lambda inp, v, key: bool(v.poses),
    "penetrating_lines": lambda inp, v, key: v.penetrating is not None,
}


def _cross(inp: FigureInputs, movement: str) -> dict:
    c = inp.crossings
    return crossing_angles(c[c["movement"] == movement]) if c is not None else {}


#: legend text of the reference sources (author and year; validation/references.py has the full citations)
SOURCE_LABELS = {
    "seth2019_rmr_tsm": "Seth et al. 2019 (TSM, RMR)",
    "opensim_4models": "4 OpenSim models",
    "ackland2010_rtsa": "Ackland et al. 2010 (RTSA)",
    "opensim_MoBL_ARMS_41": "Saul et al. 2015 (MoBL-ARMS)",
    "opensim_Wu_shoulder_via_points": "Wu et al. 2016 (via points)",
    "opensim_TSM_Seth2019_subject": "Seth et al. 2019 (TSM)",
    "opensim_DAS4_v4": "Chadwick et al. 2014 (DAS)",
}
FOUR_MODELS = "Saul et al. 2015, Wu et al. 2016, Seth et al. 2019 and Chadwick et al. 2014"


def _in_corridors(quantity: str, title: str, options: Callable[[FigureInputs, str], dict]):
    """The model curves of ``quantity`` in the reference corridors; ``options(inputs, movement)``: the
    plot's sources, aggregate and crossings."""
    return lambda inp, v, mov: P.curves_in_corridors(inp.curves, inp.references, movement=mov, quantity=quantity,
                                                     title=f"{title}, {mov}", labels=SOURCE_LABELS,
                                                     **options(inp, mov))


def _per_line(quantity: str, crossings: bool):
    label = quantity.replace("_", " ")
    return lambda inp, v, mov: P.lines_per_part(inp.curves, movement=mov, quantity=quantity,
                                                title=f"{label.capitalize()} of every line, {mov}",
                                                crossings=_cross(inp, mov) if crossings else None)


def _versus_others(quantity: str, title: str, crossings: bool):
    return lambda inp, v, mov: P.versus_path_models(inp.curves, inp.others, movement=mov, quantity=quantity,
                                                    title=f"{title}, {mov}", own=inp.own,
                                                    crossings=_cross(inp, mov) if crossings else None)


def _path_model_arms(inp: FigureInputs, v: _Views, mov: str):
    arms = _given(inp.model_arms)
    own = arms["path_model"].iloc[0]
    return P.versus_path_models(arms[arms["path_model"] == own], arms[arms["path_model"] != own], movement=mov,
                                quantity="moment_arm", crossings=_cross(inp, mov), references=inp.references,
                                sources=[PATH_MODEL_CORRIDOR], labels=SOURCE_LABELS, own=own,
                                title=f"Moment arms of the path models, {mov}")


def _emg(inp: FigureInputs, v: _Views, part: str):
    emg = _given(inp.emg)
    return P.emg_versus_force(emg.curves, emg.model, part=part,
                              title=f"{P.PART_NAMES.get(part, part).capitalize()} deltoid: EMG and model force")


def _views_at_rest(inp: FigureInputs, v: _Views, key: str):
    label, points, tori, axis = v.poses[0]
    return P.model_views(points, tori, list(_given(inp.model).line_parts), title=f"The model at {label}",
                         humerus_axis_m=axis, meshes=v.meshes[0] if v.meshes else None)


def _pose_angles(v: _Views) -> str:
    return ", ".join(label.split(" deg")[0].split()[-1] for label, *_ in v.poses)


def _model_poses(inp: FigureInputs, v: _Views, mov: str):
    return P.model_poses(v.poses, list(_given(inp.model).line_parts), title=f"{mov}: {_pose_angles(v)} deg",
                         meshes_of_pose=v.meshes)


def _torus_cross_section(inp: FigureInputs, v: _Views, key: str):
    m = _given(inp.model)
    e = m.bone_ellipse
    return P.torus_cross_section(m.torus_h * 1000, m.torus_radius * 1000, list(m.line_parts), m.line_ids,
                                 ellipse=(e.center[0] * 1000, e.center[1] * 1000, e.a * 1000, e.b * 1000),
                                 origins_h_mm=(m.origin_g @ A_REST + m.gh_h) * 1000,
                                 title="Torus centres (humerus frame)")


def _torus_cross_section_of(inp: FigureInputs, v: _Views, key: str) -> tuple:
    m = _given(inp.model)
    e = m.bone_ellipse
    return (m.torus_h, m.torus_radius, m.line_parts, m.line_ids, e.center, e.a, e.b, m.origin_g, A_REST, m.gh_h)


def _attachments_of(inp: FigureInputs, v: _Views, key: str) -> tuple:
    m = _given(inp.model)
    return m.origin_g, m.insertion_h, m.line_parts, m.line_ids


def _penetrating(inp: FigureInputs, v: _Views, key: str):
    p, paths = _given(v.penetrating), _given(inp.paths)
    parts = [str(x) for x in paths["parts"]]
    return P.model_views(np.asarray(paths["points_m"][p["frame"]]), None, parts, meshes=p["meshes"],
                         highlight=p["selection"], inside=p["inside"], highlight_bones=p["bones"],
                         title=f"Lines through a bone at {p['angle']:g} deg")


def _moments(inp: FigureInputs, v: _Views, mov: str):
    return P.moments_figure(_given(inp.moments), movement=mov, title=f"Moments about the gleno-humeral centre, {mov}")


CATALOGUE: tuple[Entry, ...] = (
    Entry("fig9_3_forces_{movement}", "Muscle forces",
          "Force of every line in {movement} (one colour and line style per line; black: the part's total) "
          "against the part-force range of Seth et al. 2019 (thoracoscapular model, rapid muscle redundancy "
          "solver: a model estimate, activation x maximal force, against humerothoracic elevation).",
          _in_corridors("force", "Muscle forces", lambda inp, mov: {
              "sources": ["seth2019_rmr_tsm"], "model_aggregate": "part_sum", "crossings": _cross(inp, mov)}),
          ("force",)),
    Entry("moments_{movement}", "Muscle forces",
          "Moments about the gleno-humeral centre in {movement}: the moment inverse dynamics requires, the "
          "deltoid lines' moment, the reserve torques and the residual the enforced equations leave to other "
          "structures (the rotator cuff, the joint), about the movement axis and the global X, Y and Z axes "
          "(moments.csv).",
          _moments, ("moments",)),
    Entry("{fig}moment_arms_{movement}", "Moment arms",
          "Moment arm of every line in {movement} (+ elevates) against the pooled range of four OpenSim shoulder "
          f"models ({FOUR_MODELS}) and Ackland et al. 2010 (mean and range; shoulders after reverse arthroplasty: "
          "a loose band only).",
          _in_corridors("moment_arm", "Moment arms", lambda inp, mov: {
              "sources": ["opensim_4models"], "point_sources": ["ackland2010_rtsa"], "crossings": _cross(inp, mov)}),
          ("moment_arm",), fig={"abduction": "fig9_6_", "flexion": "fig9_7_"}),
    Entry("lengths_rel0_opensim_{movement}", "Muscle lengths",
          "Length of every line in {movement} relative to its length at 0 deg, against the range over the part's "
          f"elements of each OpenSim model ({FOUR_MODELS}).",
          _in_corridors("length_rel0", "Relative lengths", lambda inp, mov: {"sources": OPENSIM_MODELS}),
          ("length_rel0",)),
    Entry("fig9_13_lengths_path_models_{movement}", "Other path models",
          "Length of every {own} line in {movement} (blue) against the range of the part's lines with each other "
          "path model on the same subject (grey bands).",
          _versus_others("length", "Lengths of the path models", False), ("others", "length")),
    Entry("fig9_12_forces_path_models_{movement}", "Other path models",
          "Force of every {own} line in {movement} (blue) against the range of the part's lines with each other "
          "path model on the same subject (grey bands).",
          _versus_others("force", "Forces of the path models", True), ("others_force", "force")),
    Entry("moment_arms_path_models_{movement}", "Other path models",
          "Moment arms of the {own} lines (blue) against the other path models of the same subject (grey "
          "bands) and the pooled range of four OpenSim models (orange); {method}.",
          _path_model_arms, ("model_arms",)),
    Entry("{fig}force_per_line_{movement}", "Results per line",
          "Force of every line in {movement}, one panel per deltoid part.",
          _per_line("force", True), ("force",), fig={"abduction": "fig8_11_", "flexion": "fig8_15_"}),
    Entry("{fig}length_per_line_{movement}", "Results per line",
          "Length of every line in {movement}, one panel per deltoid part.",
          _per_line("length", False), ("length",), fig={"abduction": "fig8_12_", "flexion": "fig8_16_"}),
    Entry("{fig}moment_arm_per_line_{movement}", "Results per line",
          "Moment arm of every line in {movement} (+ elevates), one panel per deltoid part.",
          _per_line("moment_arm", True), ("moment_arm",), fig={"abduction": "fig8_13_", "flexion": "fig8_17_"}),
    Entry("{fig}emg_{part}", "EMG",
          "Normalised EMG of the {part_name} deltoid (Seth et al. 2019: 3 unloaded trials, raising phase, against "
          "humerothoracic elevation; grey: range of the trials) and the model's normalised force and activation "
          "of part {part}, in the run's movement.",
          _emg, ("emg",), per="part", fig={"AC": "fig9_9_", "CL": "fig9_10_", "SC": "fig9_11_"}),
    Entry("fig8_8_model_views_rest", "Model geometry",
          lambda v: (f"The model at {v.poses[0][0]} from five viewpoints: lines coloured by part, origins (o), "
                     "insertions (^), torus centres (x), the humerus axis" + (" and the bones." if v.meshes else ".")),
          _views_at_rest, ("poses",), per="run", vector=False),
    Entry("{fig}poses_{movement}", "Model geometry",
          lambda v: (f"The lines at {_pose_angles(v)} deg: the start, middle and end of the run's range and every "
                     "torus-plane crossing of a line's origin (crossings.csv)."),
          _model_poses, ("poses",), per="run", fig={"abduction": "fig8_10_", "flexion": "fig8_14_"}, vector=False),
    Entry("fig7_13_torus_cross_section", "Model geometry",
          "Torus centres and circles of radius R in the humerus x-y plane, humeral section used by the bone "
          "correction, and the origins at rest projected on that plane.",
          _torus_cross_section, ("model",), per="run", depends=_torus_cross_section_of),
    Entry("fig8_5_attachments", "Model geometry",
          "Attachment points by part: origins (global frame) and insertions (humerus frame).",
          lambda inp, v, key: P.attachments_view(_given(inp.model).origin_g * 1000,
                                                 _given(inp.model).insertion_h * 1000,
                                                 list(_given(inp.model).line_parts), _given(inp.model).line_ids,
                                                 title="Muscle attachments"),
          ("model",), per="run", depends=_attachments_of),
    Entry("anatomy_penetrating_lines", "Anatomical checks",
          lambda v: (f"Lines passing through a bone by more than {PENETRATION_TOLERANCE_MM:g} mm, drawn thick at "
                     f"{_given(v.penetrating)['angle']:g} deg (the other lines faint) with the bones they enter (the "
                     "others faint); magenta: the parts of their paths inside a bone at that angle. "
                     f"{_given(v.penetrating)['text']} "
                     "(length inside at each line's worst frame)."),
          _penetrating, ("penetrating_lines",), per="run", vector=False),
)


#: faces of each bone in the 3-D views (decimated; enough for the shape, cheap to draw)
MESH_FACES = 1200
#: poses closer than this [deg] are shown once
POSE_MERGE_DEG = 2.0


def _pose_targets(inp: FigureInputs, angles: np.ndarray) -> list[tuple[float, str]]:
    """(angle, why) of the poses: start, middle, end of the run's range and every torus-plane crossing."""
    lo, hi = float(angles.min()), float(angles.max())
    targets = [(lo, "start"), ((lo + hi) / 2, "middle"), (hi, "end")]
    for lid, crossing in _cross(inp, _given(inp.kinematics).movement).items():
        targets += [(a, f"crossing {lid}") for a in crossing]
    merged: list[tuple[float, str]] = []
    for a, why in sorted(targets, key=lambda t: t[0]):
        if merged and abs(a - merged[-1][0]) < POSE_MERGE_DEG:
            merged[-1] = (merged[-1][0], f"{merged[-1][1]}, {why.removeprefix('crossing ')}")
        else:
            merged.append((a, why))
    return merged


def _poses(inp: FigureInputs) -> tuple[list, list]:
    """Poses at the frames nearest the :func:`_pose_targets` and their humerus rotations (3, 3)."""
    paths, model, kin = _given(inp.paths), _given(inp.model), _given(inp.kinematics)
    a = np.asarray(paths["angles_deg"], float)
    poses: list[tuple] = []
    rotations: list[np.ndarray] = []
    if a.size == 0:
        return poses, rotations
    for target, why in _pose_targets(inp, a):
        i = int(np.argmin(abs(a - target)))
        R = kin.at_angles(np.array([a[i]]))[0]
        tori = paths.get("tori_h_m")
        tori_g = None if tori is None else (np.asarray(tori[i]) - model.gh_h) @ R.T
        axis = np.stack([np.zeros(3), R @ np.array([0.0, 0.0, 0.30])])
        poses.append((f"{kin.movement} {a[i]:.0f} deg ({why})", np.asarray(paths["points_m"][i]), tori_g, axis))
        rotations.append(R)
    return poses, rotations


def plot_meshes(bones: dict | None, rotations: list[np.ndarray], max_faces: int = MESH_FACES) -> list[dict] | None:
    """Decimated bone meshes (global frame, m) for the 3-D views, one dict per humerus orientation."""
    if bones is None:
        return None
    import fast_simplification

    decimated = {}
    for name, mesh in bones.items():
        v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        if len(f) > max_faces:
            v, f = fast_simplification.simplify(v, f, target_reduction=1.0 - max_faces / len(f))
        decimated[name] = (v, f)
    out = []
    for R in rotations:
        move = R @ A_REST.T                     # rest pose -> this pose, about the GH centre
        out.append({name: ((v @ move.T) if name == "humerus" else v, f) for name, (v, f) in decimated.items()})
    return out


def _views(inp: FigureInputs) -> tuple[_Views, list[str]]:
    """Poses, decimated bones and the penetrating lines (each skipped with a note when it fails)."""
    views, notes = _Views(), list[str]()
    if inp.paths is None or inp.model is None or inp.kinematics is None:
        return views, notes
    rotations: list = []
    try:
        views.poses, rotations = _poses(inp)
    except (MskError, KeyError, ValueError) as exc:
        notes.append(f"3-D views skipped: {exc}")
    if views.poses:
        try:
            views.meshes = plot_meshes(inp.bones, rotations)
        except (MskError, KeyError, ValueError, ImportError) as exc:
            notes.append(f"bones not drawn in the 3-D views: {exc}")
    if inp.penetration is not None:
        try:
            views.penetrating = _penetrating_lines(inp)
        except (MskError, KeyError, ValueError, ImportError) as exc:
            notes.append(f"figure of the penetrating lines skipped: {exc}")
    return views, notes


def _penetrating_lines(inp: FigureInputs) -> dict | None:
    """The lines through a bone at the frame most of them share, with the bones at that pose."""
    worst = penetrating_lines(_given(inp.penetration))
    if worst.empty:
        return None
    paths = _given(inp.paths)
    frame = int(worst["frame"].mode().iloc[0])
    ids = [str(x) for x in paths["line_ids"]]
    angle = float(np.asarray(paths["angles_deg"])[frame])
    R = _given(inp.kinematics).at_angles(np.array([angle]))[0]
    meshes = plot_meshes(inp.bones, [R])
    selection = [ids.index(lid) for lid in worst["line_id"]]
    return {"frame": frame, "selection": selection, "angle": angle, "meshes": meshes[0] if meshes else None,
            "inside": _inside_points(inp.bones, np.asarray(paths["points_m"][frame]), worst, ids, R),
            "bones": sorted(set(worst["bone"])),
            "text": "; ".join(f"{r.line_id} enters the {r.bone} ({r.inside_length_mm:.1f} mm)"
                              for r in worst.itertuples())}


def _inside_points(bones: dict | None, points: np.ndarray, worst: pd.DataFrame, ids: list[str],
                   R: np.ndarray) -> dict[str, np.ndarray]:
    """Per penetrating line, the samples of its path (1 mm apart) inside the bone it enters, at humerus rotation R."""
    if bones is None:
        return {}
    out = {}
    for r in worst.itertuples():
        mesh = bones[r.bone]
        if r.bone == "humerus":                 # the bone at this pose, as in plot_meshes
            mesh = mesh.copy()
            mesh.vertices = np.asarray(mesh.vertices) @ (R @ A_REST.T).T
        line = points[ids.index(r.line_id)]
        samples, _ = sample_polyline(line[np.all(np.isfinite(line), axis=1)], 1e-3)
        out[str(r.line_id)] = samples[mesh.contains(samples)]
    return out


def _fields(key: str, own: str) -> dict[str, str]:
    return {"movement": key, "part": key, "part_name": P.PART_NAMES.get(key, ""), "own": own,
            "method": PATH_MODEL_METHOD}


def figure_name(entry: Entry, key: str) -> str:
    """The file stem of ``entry``'s figure for movement or part ``key`` (with its thesis figure, if any)."""
    return entry.name.format(fig=entry.fig.get(key, ""), **_fields(key, ""))


def _drawn(entry: Entry, inp: FigureInputs, views: _Views, key: str, formats: list[str]) -> dict:
    """The entry's figure for ``key`` as bytes (``png``, ``svg`` if asked) and its crossing ``markers``."""
    fig = entry.plot(inp, views, key)
    markers = tuple(P.crossing_markers(fig))
    return {**P.figure_bytes(fig, formats), "markers": markers}


def _cached_draw(entry: Entry, inp: FigureInputs, views: _Views, key: str, formats: list[str],
                 cache: BytesStore) -> dict:
    """:func:`_drawn`, kept in ``cache`` under a key of what ``entry.depends`` gives (and the code)."""
    import matplotlib

    assert entry.depends is not None
    ckey = "figure-" + content_key(code_key(sys.modules[__name__], P), matplotlib.__version__, entry.name,
                                   list(formats), entry.depends(inp, views, key))
    if (data := cache.get(ckey)) is not None:
        with contextlib.suppress(OSError, ValueError, KeyError), np.load(io.BytesIO(data), allow_pickle=False) as z:
            return {**{f: z[f].tobytes() for f in formats}, "markers": tuple(str(m) for m in z["markers"])}
    out = _drawn(entry, inp, views, key, formats)
    cache.put(ckey, npz_bytes({**{f: np.frombuffer(out[f], dtype=np.uint8) for f in formats},
                               "markers": np.array(out["markers"], dtype=str)}))
    return out


def _figure(entry: Entry, inp: FigureInputs, views: _Views, key: str, formats, cache: BytesStore | None = None
            ) -> Figure:
    """The entry's figure for ``key``; one that marks torus-plane crossings says so and lists them."""
    name = figure_name(entry, key)
    caption = entry.caption(views) if callable(entry.caption) else entry.caption.format(**_fields(key, inp.own))
    fmts = list(formats) if entry.vector else [f for f in formats if f != "svg"]
    b = (_cached_draw(entry, inp, views, key, fmts, cache) if cache is not None and entry.depends is not None
         else _drawn(entry, inp, views, key, fmts))
    markers = b["markers"]
    return Figure(section=entry.section, name=name, caption=caption + (CROSSING_CAPTION if markers else ""),
                  png=b["png"], svg=b.get("svg"), markers=markers)


def build_figures(inp: FigureInputs, *, formats=("png", "svg"), cache: BytesStore | None = None
                  ) -> tuple[list[Figure], list[str]]:
    """Every catalogue entry whose needs are met: per movement of the curves, per part, then per run.

    ``cache`` (get and put bytes by key: ``msk_pipeline.io.cache.ValueCache``) keeps the figures of the
    entries with ``depends`` between runs (the bytes that would be drawn)."""
    views, notes = _views(inp)
    keys = {"movement": sorted(inp.curves["movement"].unique()), "part": list(PARTS), "run": [inp.movement]}
    figures = [_figure(entry, inp, views, key, formats, cache)
               for per in ("movement", "part", "run") for key in keys[per]
               for entry in CATALOGUE if entry.per == per and all(NEEDS[n](inp, views, key) for n in entry.needs)]
    return figures, notes
