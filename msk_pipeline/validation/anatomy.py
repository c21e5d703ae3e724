"""Anatomical checks of muscle paths against meshes (thesis Sections 9.1 and 9.2).

Pure functions: they take ``trimesh.Trimesh`` objects and arrays, never files.
Conventions (decided here, docs/notes/obstacle_set.md):

* meshes and points are in the **global frame in metres** (origin at the GH
  centre, X lateral, Y superior, Z posterior).  Bones are given in the rest
  pose; the humerus moves with the humerus rotation of each frame, scapula
  and clavicle are fixed.  Convert scan-frame meshes (mm) with the front
  end's scan->global transform and a factor 1e-3 before calling;
* polylines are sampled densely (``spacing`` in m) at the midpoints of equal
  sub-segments, each sample carrying its share of the length;
* results are pandas DataFrames with unit-suffixed columns (mm, share in 1),
  ready for validation.csv.
"""

from __future__ import annotations

import contextlib
import json
import sys

import numpy as np
import pandas as pd
import trimesh

from msk_pipeline.core.model import A_REST
from msk_pipeline.io.cache import BytesStore, code_key, content_key
from msk_pipeline.mesh import queries
from msk_pipeline.mesh.queries import contains, group_max_distance, keep_inside_grid

#: frames checked at once by :func:`bone_penetration` (bounds its memory, not its answer)
FRAME_CHUNK = 8
#: points of the first exact distance query of :func:`_max_distance` (its cost, not its answer: the
#: one-ring bound nearly always equals the distance, so a few points a group settle its maximum)
FIRST_ASK = 32


def sample_polyline(points: np.ndarray, spacing: float = 5e-4) -> tuple[np.ndarray, np.ndarray]:
    """Dense samples of polylines ``points`` (..., K, 3) and the length each one carries.

    Every segment is cut into the same number of pieces (enough for the longest
    segment to have pieces <= ``spacing``); samples are the pieces' midpoints.
    Returns ``(samples (..., M, 3), weights (..., M))`` with ``weights.sum(-1)``
    the polyline length.

    >>> import numpy as np
    >>> s, w = sample_polyline(np.array([[0.0, 0, 0], [0.01, 0, 0], [0.01, 0.02, 0]]), 1e-3)
    >>> s.shape, round(float(w.sum()), 12)
    ((40, 3), 0.03)
    """
    p = np.asarray(points, dtype=float)
    return _sample(p, _pieces(p, spacing))


def _pieces(p: np.ndarray, spacing: float) -> int:
    """Pieces per segment: enough for the longest segment of all polylines ``p`` to have pieces <= ``spacing``."""
    seg_len = np.linalg.norm(np.diff(p, axis=-2), axis=-1)
    return max(int(np.ceil(seg_len.max() / spacing)) if seg_len.size else 1, 1)


def _sample(p: np.ndarray, sub: int) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints of ``sub`` equal pieces of every segment of polylines ``p`` and their lengths."""
    seg = np.diff(p, axis=-2)                                        # (..., K-1, 3)
    seg_len = np.linalg.norm(seg, axis=-1)
    t = (np.arange(sub) + 0.5) / sub
    samples = p[..., :-1, None, :] + seg[..., :, None, :] * t[:, None]
    weights = np.broadcast_to((seg_len / sub)[..., None], samples.shape[:-1])
    lead = p.shape[:-2]
    return samples.reshape(lead + (-1, 3)), np.array(weights).reshape(lead + (-1,))


def _distance(mesh: trimesh.Trimesh, pts: np.ndarray) -> np.ndarray:
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros(0)
    _, dist, _ = trimesh.proximity.closest_point(mesh, pts)
    return np.asarray(dist)


def _max_distance(mesh: trimesh.Trimesh, pts: np.ndarray, groups: np.ndarray, n_groups: int) -> np.ndarray:
    """Per group, the largest exact distance (:func:`_distance`) of its points to ``mesh``; 0 if none."""
    best = group_max_distance(mesh, pts, groups, n_groups, exact=lambda p: _distance(mesh, p), first_ask=FIRST_ASK)
    return np.maximum(best, 0.0)


def path_envelope_share(points: np.ndarray, line_ids, line_parts, envelopes: dict, *,
                        spacing: float = 5e-4) -> pd.DataFrame:
    """Per line, the share of its path inside its part's envelope mesh (rest pose, Section 9.1).

    ``points`` (n, K, 3) polylines (global, m); ``line_parts[i]`` names the key of
    ``envelopes`` (part id -> watertight mesh, global, m).  Columns: ``line_id``,
    ``part``, ``length_mm``, ``inside_share`` (0..1), ``outside_length_mm`` and
    ``max_outside_mm`` (largest distance of a sample outside the envelope to it).
    """
    samples, weights = sample_polyline(points, spacing)
    rows = []
    for i, (lid, part) in enumerate(zip(line_ids, line_parts, strict=True)):
        mesh = envelopes[part]
        ins = contains(mesh, samples[i])
        out = samples[i][~ins]
        total = float(weights[i].sum())
        inside_len = float(weights[i][ins].sum())
        rows.append({"line_id": lid, "part": part, "length_mm": total * 1e3,
                     "inside_share": inside_len / total if total > 0 else np.nan,
                     "outside_length_mm": (total - inside_len) * 1e3,
                     "max_outside_mm": float(_max_distance(mesh, out, np.zeros(len(out)), 1)[0]) * 1e3})
    return pd.DataFrame(rows)


def _samples_near(p: np.ndarray, seg: np.ndarray, t: np.ndarray, bounds, to_rest: np.ndarray | None):
    """The samples (as :func:`_sample` places them) of the segments of polylines ``p`` (f, n, K, 3) whose
    box, in the bone's frame, touches the bone's box ``bounds``; the others have no sample inside it.

    ``to_rest`` (f, 3, 3), if given, takes frame f's global row vectors to the bone's frame.  Returns the
    frame, line and segment index of each segment kept and its samples in the bone's frame (s * sub, 3),
    each computed as for all samples at once (the same numbers, not only the same points).
    """
    ends = p if to_rest is None else np.matmul(p, to_rest[:, None])
    lo, hi = np.asarray(bounds, dtype=float)
    margin = 1e-9 * (1.0 + float(np.abs(ends).max(initial=0.0)))    # rounding of samples vs their ends
    seg_lo = np.minimum(ends[..., :-1, :], ends[..., 1:, :])
    seg_hi = np.maximum(ends[..., :-1, :], ends[..., 1:, :])
    fi, li, ki = np.nonzero(np.all(seg_hi >= lo - margin, axis=-1) & np.all(seg_lo <= hi + margin, axis=-1))
    samples = p[fi, li, ki][:, None, :] + seg[fi, li, ki][:, None, :] * t[:, None]      # (s, sub, 3)
    if to_rest is not None:
        out = np.empty_like(samples)
        for f in np.unique(fi):
            rows = fi == f
            out[rows] = (samples[rows].reshape(-1, 3) @ to_rest[f]).reshape(-1, len(t), 3)
        samples = out
    return fi, li, ki, samples.reshape(-1, 3)


def bone_penetration(points: np.ndarray, rotation: np.ndarray, bones: dict, *, line_ids,
                     angles_deg=None, humerus: str = "humerus", spacing: float = 5e-4) -> pd.DataFrame:
    """Length of each path inside each bone and the deepest point, per frame and line.

    ``points`` (F, n, K, 3) polylines (global, m) at humerus orientations
    ``rotation`` (F, 3, 3); ``bones`` name -> mesh in the rest pose (global, m).
    The bone named ``humerus`` moves with the humerus: samples are taken back
    to the rest pose (``A_REST R_f^T p``) instead of moving the mesh.  Columns:
    ``frame``, ``angle_deg`` (if given), ``line_id``, ``bone``, ``inside_length_mm``,
    ``max_depth_mm`` (largest distance inside to the surface; 0 if none).
    """
    pts = np.asarray(points, dtype=float)
    rot = np.asarray(rotation, dtype=float)
    sub = _pieces(pts, spacing)                   # the same pieces for all frames, whatever the chunking
    n_f, n_l = pts.shape[:2]
    cols = ["frame"] + (["angle_deg"] if angles_deg is not None else []) + \
        ["line_id", "bone", "inside_length_mm", "max_depth_mm"]
    index = {"frame": np.repeat(np.arange(n_f), n_l), "line_id": [line_ids[i] for i in range(n_l)] * n_f}
    if angles_deg is not None:
        index["angle_deg"] = np.repeat(np.asarray(angles_deg, dtype=float), n_l)
    inside_len = {name: np.zeros((n_f, n_l)) for name in bones}
    max_depth = {name: np.zeros((n_f, n_l)) for name in bones}
    t = (np.arange(sub) + 0.5) / sub
    for f0 in range(0, n_f, FRAME_CHUNK):        # a few frames at a time: memory flat in the number of frames
        fs = slice(f0, min(f0 + FRAME_CHUNK, n_f))
        p = pts[fs]
        seg = np.diff(p, axis=-2)                                      # (f, n, K-1, 3)
        weights = np.broadcast_to((np.linalg.norm(seg, axis=-1) / sub)[..., None], seg.shape[:-1] + (sub,))
        shape = p.shape[:2] + (seg.shape[2] * sub,)                    # (f, n, M), as _sample
        weights = weights.reshape(shape)
        for name, mesh in bones.items():
            # p_rest = A_REST R^T p, as rows: p^T (R A_REST^T)
            to_rest = rot[fs] @ A_REST.T if name == humerus else None
            fi, li, ki, local = _samples_near(p, seg, t, mesh.bounds, to_rest)
            ins = np.zeros(shape, dtype=bool)
            m = (ki[:, None] * sub + np.arange(sub)).ravel()
            flag = contains(mesh, local)
            ins[np.repeat(fi, sub), np.repeat(li, sub), m] = flag
            group = (np.repeat(fi, sub) * shape[1] + np.repeat(li, sub))[flag]   # (frame, line) of each inside sample
            inside_len[name][fs] = (weights * ins).sum(axis=-1)
            max_depth[name][fs] = _max_distance(mesh, local[flag], group, shape[0] * shape[1]).reshape(shape[:2])
    tables = []
    for name in bones:
        table = dict(index, bone=name, inside_length_mm=inside_len[name].ravel() * 1e3,
                     max_depth_mm=max_depth[name].ravel() * 1e3)
        tables.append(pd.DataFrame({c: table[c] for c in cols}))
    if not tables:
        return pd.DataFrame([], columns=cols)
    return pd.concat(tables, ignore_index=True)


def penetration_summary(table: pd.DataFrame, *, tolerance_mm: float = 0.0) -> pd.DataFrame:
    """Per bone: how many frames and lines penetrate (inside length > ``tolerance_mm``), the
    deepest point and where.  Columns: ``bone``, ``n_frames_penetrating``, ``n_lines_penetrating``,
    ``max_inside_length_mm``, ``max_depth_mm``, ``worst_line_id``, ``worst_frame``."""
    rows = []
    for bone, g in table.groupby("bone", sort=True):
        pen = g[g["inside_length_mm"] > tolerance_mm]
        worst = g.loc[g["max_depth_mm"].idxmax()]
        rows.append({"bone": bone, "n_frames_penetrating": int(pen["frame"].nunique()),
                     "n_lines_penetrating": int(pen["line_id"].nunique()),
                     "max_inside_length_mm": float(g["inside_length_mm"].max()),
                     "max_depth_mm": float(g["max_depth_mm"].max()),
                     "worst_line_id": worst["line_id"] if len(pen) else "",
                     "worst_frame": int(worst["frame"]) if len(pen) else -1})
    return pd.DataFrame(rows)


def attachment_checks(points: np.ndarray, *, line_ids, attachment: str, bone_names, bones: dict,
                      regions=None, region_names=None, global_to_region: np.ndarray | None = None
                      ) -> pd.DataFrame:
    """Per attachment: distance to its bone's surface and whether it lies in its named region.

    ``points`` (n, 3) attachments in the rest pose (global, m); ``bone_names[i]``
    keys ``bones`` (meshes at rest, global, m).  ``regions[i]`` is ``None`` or a
    box ``(min_mm, max_mm)`` (3-tuples, ``None`` = unbounded, as
    ``msk_pipeline.config.mesh.RegionSpec``) in the frame reached by the 4x4
    ``global_to_region`` (default: the global frame in mm, i.e. ``diag(1000, 1000,
    1000, 1)``; pass ``inverse(scan_to_global) @ diag(1000, ...)`` for scan-frame
    regions).  Columns: ``line_id``, ``attachment``, ``bone``, ``distance_mm``,
    ``inside_bone``, ``region``, ``in_region`` (True / False / None when no region).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    T = np.diag([1000.0, 1000.0, 1000.0, 1.0]) if global_to_region is None else np.asarray(global_to_region)
    reg_pts = pts @ T[:3, :3].T + T[:3, 3]
    rows = []
    for i, lid in enumerate(line_ids):
        mesh = bones[bone_names[i]]
        dist = float(_distance(mesh, pts[i:i + 1])[0])
        inside = bool(contains(mesh, pts[i:i + 1])[0])
        in_region = None
        if regions is not None and regions[i] is not None:
            lo, hi = regions[i]
            ok = True
            for ax in range(3):
                if lo[ax] is not None and reg_pts[i, ax] < lo[ax]:
                    ok = False
                if hi[ax] is not None and reg_pts[i, ax] > hi[ax]:
                    ok = False
            in_region = ok
        rows.append({"line_id": lid, "attachment": attachment, "bone": bone_names[i],
                     "distance_mm": dist * 1e3, "inside_bone": inside,
                     "region": (region_names[i] if region_names is not None else ""), "in_region": in_region})
    return pd.DataFrame(rows)


# --- the validate stage's anatomical checks --------------------------------------------------------

#: a line "passes through a bone" when more than this length of it lies inside, mm
PENETRATION_TOLERANCE_MM = 0.5


def _rest_pose_checks(points: np.ndarray, line_ids, parts, bones: dict, envelopes: dict, global_to_scan: np.ndarray,
                      parts_spec: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The envelope shares and the attachment checks of the rest pose ``points`` (n, K, 3)."""
    envelope = path_envelope_share(points, line_ids, parts, envelopes)
    checks = []
    for end, index in (("origin", 0), ("insertion", -1)):
        specs = [getattr(parts_spec[p], end) for p in parts]
        regions = [None if s.region is None else (s.region.min_mm, s.region.max_mm) for s in specs]
        checks.append(attachment_checks(points[:, index], line_ids=line_ids, attachment=end,
                                        bone_names=[s.bone for s in specs], bones=bones, regions=regions,
                                        region_names=[s.region_name or "" for s in specs],
                                        global_to_region=global_to_scan))
    return envelope, pd.concat(checks, ignore_index=True)


def _code() -> str:
    """A key of the code the cached checks come from (this module, the mesh queries, trimesh's ray tester)."""
    return content_key(code_key(sys.modules[__name__], queries), trimesh.__version__, bool(trimesh.ray.has_embree))


def _rest_pose_key(code: str, points, line_ids, parts, bones, envelopes, global_to_scan, parts_spec) -> str:
    meshes = {name: (np.asarray(m.vertices), np.asarray(m.faces)) for name, m in {**bones, **envelopes}.items()}
    specs = {p: parts_spec[p].model_dump(mode="json") if hasattr(parts_spec[p], "model_dump") else repr(parts_spec[p])
             for p in sorted(set(parts))}
    return "rest_pose_checks-" + content_key(code, points, list(line_ids), list(parts), meshes, global_to_scan,
                                             json.dumps(specs, sort_keys=True))


def _tables_bytes(tables: tuple[pd.DataFrame, ...]) -> bytes:
    """The tables as JSON records (floats written exactly: ``repr`` round-trips)."""
    return json.dumps([{"columns": list(t.columns), "rows": t.to_dict("records")} for t in tables]).encode("utf-8")


def _tables_from(data: bytes) -> tuple[pd.DataFrame, ...]:
    """The tables of :func:`_tables_bytes`, built as the checks build them (a frame from a list of dicts)."""
    return tuple(pd.DataFrame(t["rows"], columns=t["columns"]) for t in json.loads(data))


def anatomical_checks(paths: dict, bones: dict, envelopes: dict, to_global: np.ndarray,
                      parts_spec: dict, *, store: BytesStore | None = None) -> dict[str, pd.DataFrame]:
    """Tables of the anatomical checks of a mesh subject's paths (``paths.npz``, Sections 9.1-9.2).

    ``bones`` and ``envelopes`` (part -> mesh): meshes in the global frame (m, rest pose);
    ``to_global``: the front end's scan -> global 4x4; ``parts_spec``: part -> its ``origin`` and
    ``insertion`` attachment specs (bone, region) of the subject file.  ``store`` (get and put bytes by
    key: ``msk_pipeline.io.cache.ValueCache``) keeps what depends on the subject alone between runs:
    the inside grid of each mesh and the rest-pose checks (envelope shares, attachments), keyed by
    the content of their inputs and the code; what comes from it is what would be computed.
    """
    line_ids = [str(x) for x in paths["line_ids"]]
    parts = [str(x) for x in paths["parts"]]
    points = np.asarray(paths["points_m"])
    global_to_scan = np.linalg.inv(to_global) @ np.diag([1000.0, 1000.0, 1000.0, 1.0])
    rest = (points[0], line_ids, parts, bones, envelopes, global_to_scan, parts_spec)
    cached = None
    if store is not None:
        code = _code()
        key = _rest_pose_key(code, *rest)
        if (data := store.get(key)) is not None:
            with contextlib.suppress(ValueError, KeyError, TypeError):
                cached = _tables_from(data)
        for mesh in {**bones, **({} if cached is not None else envelopes)}.values():
            keep_inside_grid(mesh, store, code)
    if cached is not None:
        envelope, attachments = cached
    else:
        envelope, attachments = _rest_pose_checks(*rest)
        if store is not None:
            store.put(key, _tables_bytes((envelope, attachments)))
    penetration = bone_penetration(points, np.asarray(paths["rotation"]), bones, line_ids=line_ids,
                                   angles_deg=np.asarray(paths["angles_deg"]))
    return {"anatomy_envelope": envelope,
            "anatomy_penetration_summary": penetration_summary(penetration, tolerance_mm=PENETRATION_TOLERANCE_MM),
            "anatomy_penetration": penetration,
            "anatomy_attachments": attachments}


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


def penetrating_lines(penetration: pd.DataFrame, tolerance_mm: float = PENETRATION_TOLERANCE_MM) -> pd.DataFrame:
    """The lines that pass through a bone by more than ``tolerance_mm``, each at its deepest frame."""
    bad = penetration[penetration["inside_length_mm"] > tolerance_mm]
    return bad.loc[bad.groupby("line_id")["inside_length_mm"].idxmax()]
