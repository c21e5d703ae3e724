"""A synthetic right shoulder shaped like the thesis subject, exported as raw segmentation meshes.

The thesis meshes (MRI of one volunteer, Section 8.2) are not available; this
generator builds simple solids with manifold3d that put the thesis data where
it belongs (global frame, mm: origin at the gleno-humeral centre, X lateral,
Y superior, Z posterior; the humerus at rest, its frame at the centre of gravity
GH + (0, -135.51, 0) mm):

* humerus: 306 mm long, a spherical head of radius 24 mm centred at the GH
  centre, greater tubercle, a shaft, epicondyles and a deltoid tuberosity
  under the insertions of Table 8.3;
* scapula: glenoid, neck, body, spine under the scapular origins and an
  acromion under the acromial origins (Table 8.2 with the subject's
  ``origin_offset_mm``); clavicle under the clavicular origins;
* deltoid parts AC, CL, SC: for neighbouring lines (ordered round the humerus
  by their torus centre) the hulls of spheres at origin, torus centre
  (Table 8.4) and insertion, unioned per part; the caps touch the bones at the
  attachments and the section in the horizontal plane through the GH centre
  runs through the part's torus centres.  The sphere radius is tuned so that
  volume / mean line length (origin -> torus centre -> insertion) equals the
  PCSA of Table 8.1 (Eq. 7.12, pennation neglected).

Everything is then placed in a scan frame that is not the model frame (a
BodyParts3D-like LPS frame in mm: +X subject left, +Y posterior, +Z superior,
with a small rotation and an offset) and given the defects of a segmentation
export (vertex noise, holes, slivers, 0.01 mm triangles, duplicated vertices
and faces, specks).  The pure functions return arrays; only
:func:`write_synthetic_subject` touches files.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from msk_pipeline.core.model import A_REST
from msk_pipeline.mesh.frames import apply, homogeneous

#: Humerus of the thesis subject (Table 8.5 length, Section 8.2.3 head), mm.
HUMERUS_LENGTH_MM = 306.0
HEAD_RADIUS_MM = 24.0
COG_BELOW_GH_MM = 135.51

#: Scan frame: LPS axes (x_lps = -X lateral, y_lps = Z posterior, z_lps = Y superior) ...
R_LPS = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
#: ... turned by a small rotation (rotation vector, degrees) and moved to a body-like position (mm).
SCAN_ROTVEC_DEG = np.array([2.5, 4.0, 5.5])
SCAN_OFFSET_MM = np.array([-190.0, -75.0, 1310.0])

#: Which file format each raw mesh is written in (mixed on purpose).
RAW_FILES = {"humerus": "humerus.stl", "scapula": "scapula.ply", "clavicle": "clavicle.obj",
             "part_AC": "deltoid_acromial.ply", "part_CL": "deltoid_clavicular.stl",
             "part_SC": "deltoid_scapular.obj"}


@dataclass(frozen=True)
class Lines:
    """Lines of action of the subject (mm): origins in the global frame, the rest in the humerus frame."""

    ids: tuple[str, ...]
    parts: tuple[str, ...]
    origin_g: np.ndarray      # (n, 3)
    insertion_h: np.ndarray   # (n, 3)
    torus_h: np.ndarray       # (n, 3)
    gh_h: np.ndarray          # (3,)
    pcsa_cm2: dict            # part id -> PCSA


def lines_from_subject(subject) -> Lines:
    """The thesis tables of a :class:`~msk_pipeline.config.subject.SubjectConfig` as arrays (mm)."""
    ids, parts, o, i, t, pcsa = [], [], [], [], [], {}
    offset = np.asarray(subject.origin_offset_mm, dtype=float)
    for part in subject.parts:
        pcsa[part.id] = part.pcsa_cm2
        for line in part.lines:
            ids.append(line.id)
            parts.append(part.id)
            o.append(np.asarray(line.origin_mm) + offset)
            i.append(line.insertion_mm)
            t.append(line.torus_mm)
    return Lines(tuple(ids), tuple(parts), np.array(o, float), np.array(i, float), np.array(t, float),
                 np.asarray(subject.frames.gh_center_humerus_mm, dtype=float), pcsa)


def humerus_to_global(points_h: np.ndarray, gh_h: np.ndarray) -> np.ndarray:
    """Humerus-frame points (mm) to the global frame at rest: ``A_REST (p_h - gh_h)``."""
    return (np.asarray(points_h, dtype=float) - gh_h) @ A_REST.T


def scan_transform() -> np.ndarray:
    """4x4 homogeneous transform from the model global frame (mm) to the scan frame (mm)."""
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_rotvec(np.deg2rad(SCAN_ROTVEC_DEG)).as_matrix() @ R_LPS
    return homogeneous(rot, SCAN_OFFSET_MM)


# -- solids ----------------------------------------------------------------------------------

def _m3d():
    import manifold3d

    return manifold3d


def _sphere(center, radius: float, segments: int = 32):
    return _m3d().Manifold.sphere(float(radius), segments).translate(tuple(float(c) for c in center))


def _ellipsoid(center, radii, segments: int = 48):
    return _m3d().Manifold.sphere(1.0, segments).scale(tuple(float(r) for r in radii)).translate(
        tuple(float(c) for c in center))


def _hull(spheres):
    return _m3d().Manifold.batch_hull(list(spheres))


def _union(solids):
    m3d = _m3d()
    return m3d.Manifold.batch_boolean(list(solids), m3d.OpType.Add)


def _chain(points, radius: float, segments: int = 32):
    """Union of capsules between consecutive points."""
    balls = [_sphere(p, radius, segments) for p in points]
    return _union([_hull([a, b]) for a, b in zip(balls, balls[1:], strict=False)])


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _attachment_geometry(lines: Lines) -> dict:
    """Attachment points, torus centres and their outward directions, global frame (mm)."""
    ins = humerus_to_global(lines.insertion_h, lines.gh_h)
    tor = humerus_to_global(lines.torus_h, lines.gh_h)
    d_origin = _unit(tor - lines.origin_g)                   # leaves the bone towards the torus
    radial = ins * np.array([1.0, 0.0, 1.0])
    n_ins = _unit(radial)                                    # out of the humeral shaft
    return {"origin": lines.origin_g, "insertion": ins, "torus": tor, "d_origin": d_origin, "n_ins": n_ins}


def bone_solids(lines: Lines) -> dict:
    """Humerus, scapula and clavicle as manifold3d solids in the global frame (mm)."""
    g = _attachment_geometry(lines)
    parts = np.array(lines.parts)
    bottom = HEAD_RADIUS_MM - HUMERUS_LENGTH_MM
    # humerus
    ins, n_ins = g["insertion"], g["n_ins"]
    rho = 3.0
    tuber_balls = [_sphere(p - rho * n, rho, 24) for p, n in zip(ins, n_ins, strict=True)]
    y0, y1 = ins[:, 1].min() - 12.0, ins[:, 1].max() + 12.0
    tuber_balls += [_sphere((0.0, y0, 0.0), 10.0), _sphere((0.0, y1, 0.0), 10.0)]
    humerus = _union([
        _sphere((0.0, 0.0, 0.0), HEAD_RADIUS_MM, 64),
        _hull([_sphere((0.0, -10.0, 0.0), 19.0, 48), _sphere((0.0, -48.0, 0.0), 11.5, 48)]),
        _sphere((11.0, -13.0, -3.0), 11.0, 40),                                  # greater tubercle
        _hull([_sphere((0.0, -48.0, 0.0), 11.0, 48), _sphere((0.0, bottom + 22.0, 0.0), 10.0, 48)]),
        _ellipsoid((0.0, bottom + 14.0, 0.0), (30.0, 14.0, 15.0)),              # epicondyles
        _hull(tuber_balls),                                                      # deltoid tuberosity
    ])
    # scapula: acromion under the acromial origins, spine under the scapular origins
    o, d = g["origin"], g["d_origin"]
    bone_r = 4.0
    under = o - bone_r * d
    ac = under[parts == "AC"]
    ac = ac[np.argsort(ac[:, 2])]                  # anterior -> posterior
    sc = under[parts == "SC"]
    sc = sc[np.argsort(-sc[:, 0])]                 # lateral -> medial
    acromion = _union([_chain(ac, bone_r),
                       _hull([_sphere(p, bone_r) for p in ac] + [_sphere(p + (-14.0, 4.0, 0.0), bone_r) for p in ac])])
    spine = _chain(np.vstack([ac[-1], sc, [[-105.0, 25.0, 72.0]]]), 5.0)
    scapula = _union([
        _ellipsoid((-31.0, 0.0, 2.0), (5.0, 19.0, 13.0)),                         # glenoid
        _hull([_sphere((-31.0, 0.0, 2.0), 9.0), _sphere((-45.0, 2.0, 12.0), 9.0)]),  # neck
        _hull([_sphere((-45.0, 5.0, 12.0), 3.0), _sphere((-110.0, 25.0, 68.0), 3.0),
               _sphere((-95.0, -110.0, 58.0), 3.0)]),                             # body
        spine, acromion,
    ])
    # clavicle
    cl = under[parts == "CL"] - 3.0 * d[parts == "CL"]
    cl = cl[np.argsort(-cl[:, 0])]
    clavicle = _chain(np.vstack([[[-4.0, 58.0, -6.0]], cl, [[-95.0, 66.0, -58.0], [-140.0, 52.0, -74.0]]]), 7.0)
    return {"humerus": humerus, "scapula": scapula, "clavicle": clavicle}


def _part_solid(geom: dict, idx: np.ndarray, radius: float, segments: int):
    o = geom["origin"][idx] + radius * geom["d_origin"][idx]
    t = geom["torus"][idx]
    i = geom["insertion"][idx] + radius * geom["n_ins"][idx]
    order = np.argsort(np.arctan2(t[:, 2], t[:, 0]))
    o, t, i = o[order], t[order], i[order]
    ball = lambda p: _sphere(p, radius, segments)  # noqa: E731
    if len(idx) == 1:
        return _union([_hull([ball(o[0]), ball(t[0])]), _hull([ball(t[0]), ball(i[0])])])
    pieces = []
    for a in range(len(idx) - 1):
        b = a + 1
        pieces.append(_hull([ball(o[a]), ball(o[b]), ball(t[a]), ball(t[b])]))
        pieces.append(_hull([ball(t[a]), ball(t[b]), ball(i[a]), ball(i[b])]))
    return _union(pieces)


def line_lengths_mm(lines: Lines) -> np.ndarray:
    """Length of each line origin -> torus centre -> insertion at rest (mm)."""
    g = _attachment_geometry(lines)
    return (np.linalg.norm(g["torus"] - g["origin"], axis=1)
            + np.linalg.norm(g["insertion"] - g["torus"], axis=1))


def muscle_solids(lines: Lines, *, segments: int = 24) -> tuple[dict, dict]:
    """Deltoid part envelopes (global frame, mm) with volume = PCSA x mean line length.

    Returns the solids and per-part facts (radius, target and actual volume, length).
    """
    g = _attachment_geometry(lines)
    parts = np.array(lines.parts)
    lengths = line_lengths_mm(lines)
    solids, facts = {}, {}
    for pid in dict.fromkeys(lines.parts):
        idx = np.flatnonzero(parts == pid)
        length = float(lengths[idx].mean())
        target = lines.pcsa_cm2[pid] * 100.0 * length       # cm2 -> mm2, times mm
        lo, hi = 0.5, 25.0
        for _ in range(14):                                  # bisection on the sphere radius
            mid = 0.5 * (lo + hi)
            if _part_solid(g, idx, mid, 16).volume() < target:
                lo = mid
            else:
                hi = mid
        radius = 0.5 * (lo + hi)
        solid = _part_solid(g, idx, radius, segments)
        solids[f"part_{pid}"] = solid
        facts[pid] = {"sphere_radius_mm": radius, "mean_line_length_mm": length,
                      "target_volume_mm3": target, "volume_mm3": float(solid.volume()),
                      "pcsa_cm2_table": lines.pcsa_cm2[pid],
                      "pcsa_cm2_volume_over_length": float(solid.volume()) / length / 100.0}
    return solids, facts


def to_arrays(solid, *, edge_mm: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a manifold3d solid, refined to ``edge_mm`` if given."""
    if edge_mm is not None:
        solid = solid.refine_to_length(float(edge_mm))
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties, dtype=float)[:, :3], np.asarray(mesh.tri_verts, dtype=np.int64)


# -- defects ---------------------------------------------------------------------------------

def add_segmentation_defects(vertices: np.ndarray, faces: np.ndarray, *, rng: np.random.Generator,
                             noise_mm: float = 0.2, n_holes: int = 4, hole_radius_mm: float = 1.0,
                             n_slivers: int = 40, n_tiny: int = 40, duplicate_fraction: float = 0.03,
                             n_duplicate_faces: int = 20, n_specks: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """The defects of a segmentation export, added to a clean closed mesh (mm).

    Vertex noise along the normals (uniform, amplitude ``noise_mm``), holes of
    radius ``hole_radius_mm``, slivers (a face split with a vertex 0.01 mm from
    an edge), 0.01 mm triangles (a vertex 0.01 mm from a corner), duplicated
    vertices (faces re-pointed to copies), duplicated faces and specks (tiny
    closed blobs 2-6 mm off the surface and coincident double triangles).
    """
    v = np.asarray(vertices, dtype=float).copy()
    f = np.asarray(faces, dtype=np.int64).copy()
    mesh = trimesh.Trimesh(v, f, process=False)
    normals = np.asarray(mesh.vertex_normals)
    v = v + normals * rng.uniform(-noise_mm, noise_mm, size=(len(v), 1))
    tri = v[f]
    # slivers and tiny triangles: split chosen faces in three around a new vertex
    chosen = rng.choice(len(f), size=n_slivers + n_tiny, replace=False)
    new_v: list[np.ndarray] = []
    new_f: list[list[int]] = []
    for k, fi in enumerate(chosen):
        a, b, c = tri[fi]
        if k < n_slivers:
            mid = 0.5 * (a + b)
            p = mid + 0.01 * _unit(c - mid)
        else:
            p = a + 0.01 * _unit((a + b + c) / 3.0 - a)
        pi = len(v) + len(new_v)
        new_v.append(p)
        ia, ib, ic = f[fi]
        new_f += [[ia, ib, pi], [ib, ic, pi], [ic, ia, pi]]
    keep = np.ones(len(f), dtype=bool)
    keep[chosen] = False
    # holes
    centroids = tri.mean(axis=1)
    for centre in centroids[rng.choice(len(f), size=n_holes, replace=False)]:
        keep &= np.linalg.norm(centroids - centre, axis=1) > hole_radius_mm
    f = np.vstack([f[keep], np.array(new_f, dtype=np.int64).reshape(-1, 3)])
    v = np.vstack([v, np.array(new_v).reshape(-1, 3)])
    # duplicated vertices: copies, with about half of the corners re-pointed to them
    dup = rng.choice(len(v), size=int(duplicate_fraction * len(v)), replace=False)
    copy_of = np.full(len(v), -1)
    copy_of[dup] = len(v) + np.arange(len(dup))
    v = np.vstack([v, v[dup]])
    flip = (copy_of[f] >= 0) & (rng.random(f.shape) < 0.5)
    f = np.where(flip, copy_of[f], f)
    # duplicated faces
    f = np.vstack([f, f[rng.choice(len(f), size=n_duplicate_faces, replace=False)]])
    # specks: small blobs off the surface, and coincident double triangles
    blob = trimesh.creation.icosphere(1, radius=1.0)
    for k in range(n_specks):
        j = rng.integers(len(vertices))
        centre = vertices[j] + normals[j] * rng.uniform(2.0, 6.0)
        bv = np.asarray(blob.vertices) * rng.uniform(0.2, 0.6) + centre
        f = np.vstack([f, np.asarray(blob.faces) + len(v)])
        v = np.vstack([v, bv])
        if k % 2 == 0:
            pts = centre + rng.normal(0.0, 0.3, size=(3, 3)) + 10.0 * normals[j]
            f = np.vstack([f, [[len(v), len(v) + 1, len(v) + 2], [len(v), len(v) + 2, len(v) + 1]]])
            v = np.vstack([v, pts])
    return v, f


def synthetic_shoulder(lines: Lines, *, seed: int = 0, raw_edge_mm: float = 1.0) -> tuple[dict, dict]:
    """Raw meshes ``{name: (vertices, faces)}`` in the scan frame (mm) and the ground truth.

    Deterministic for a given ``seed``.
    """
    rng = np.random.default_rng(seed)
    solids = bone_solids(lines)
    muscles, facts = muscle_solids(lines)
    solids.update(muscles)
    matrix = scan_transform()
    raw, clean_volumes = {}, {}
    for name in RAW_FILES:
        v, f = to_arrays(solids[name], edge_mm=raw_edge_mm)
        clean_volumes[name] = float(solids[name].volume())
        v, f = add_segmentation_defects(v, f, rng=rng)
        raw[name] = (apply(matrix, v), f)
    truth = ground_truth(lines, solids, facts, matrix, seed=seed, raw_edge_mm=raw_edge_mm)
    truth["solid_volume_mm3"] = clean_volumes
    return raw, truth


def ground_truth(lines: Lines, solids: dict, facts: dict, matrix: np.ndarray, *, seed: int,
                 raw_edge_mm: float) -> dict:
    """What the front end should find on the meshes, in the scan frame (mm) and the model frames."""
    g = _attachment_geometry(lines)
    rot = matrix[:3, :3]
    cog_g = np.array([0.0, -COG_BELOW_GH_MM, 0.0])
    surfaces = {n: trimesh.Trimesh(*to_arrays(s), process=False) for n, s in solids.items()
                if not n.startswith("part_")}
    bone_of = {"AC": "scapula", "SC": "scapula", "CL": "clavicle"}

    def gap(points, bone):
        _, dist, _ = trimesh.proximity.closest_point(surfaces[bone], points)
        inside = surfaces[bone].contains(points)
        return np.where(inside, -dist, dist)

    o_gap = np.concatenate([gap(g["origin"][[k]], bone_of[p]) for k, p in enumerate(lines.parts)])
    i_gap = gap(g["insertion"], "humerus")
    per_line = {}
    for k, lid in enumerate(lines.ids):
        per_line[lid] = {
            "part": lines.parts[k],
            "origin_global_mm": g["origin"][k], "insertion_humerus_mm": lines.insertion_h[k],
            "torus_humerus_mm": lines.torus_h[k],
            "origin_scan_mm": apply(matrix, g["origin"][k]),
            "insertion_scan_mm": apply(matrix, g["insertion"][k]),
            "torus_scan_mm": apply(matrix, g["torus"][k]),
            "origin_signed_gap_to_bone_mm": o_gap[k], "insertion_signed_gap_to_bone_mm": i_gap[k],
        }
    truth = {
        "description": "ground truth of the synthetic right shoulder (msk_pipeline.mesh.synth)",
        "seed": seed, "raw_edge_mm": raw_edge_mm, "unit": "mm",
        "scan_from_global": {"matrix_4x4": matrix,
                             "note": "p_scan = R p_global + t; global: origin GH centre, X lateral, "
                                     "Y superior, Z posterior (mm)"},
        "gh_center_scan_mm": matrix[:3, 3],
        "humerus_cog_scan_mm": apply(matrix, cog_g),
        "humerus_axis_scan": rot @ np.array([0.0, -1.0, 0.0]),
        "lateral_scan": rot[:, 0], "superior_scan": rot[:, 1], "posterior_scan": rot[:, 2],
        "humerus_top_scan_mm": apply(matrix, [0.0, HEAD_RADIUS_MM, 0.0]),
        "humerus_length_mm": HUMERUS_LENGTH_MM, "head_radius_mm": HEAD_RADIUS_MM,
        "gh_center_humerus_mm": lines.gh_h,
        "files": dict(RAW_FILES),
        "parts": facts,
        "lines": per_line,
    }
    return _jsonable(truth)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return round(float(obj), 6)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


def raw_file_bytes(vertices: np.ndarray, faces: np.ndarray, file_type: str) -> bytes:
    """Bytes of a raw mesh file (deterministic): binary STL, binary PLY, or OBJ with normals."""
    from msk_pipeline.io.meshes import mesh_bytes

    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    if file_type == "stl":
        return trimesh.exchange.stl.export_stl(mesh)
    if file_type == "ply":
        return mesh_bytes(mesh)
    if file_type == "obj":   # per-vertex normals: loaders split vertices where they differ
        text = trimesh.exchange.obj.export_obj(mesh, include_normals=True, include_color=False,
                                               include_texture=False, header=None, digits=6)
        return text.encode("utf-8")
    raise ValueError(f"unknown file type {file_type!r}")


def large_raw_mesh(n_faces: int = 1_000_000, *, seed: int = 0) -> trimesh.Trimesh:
    """A raw humerus-like mesh of about ``n_faces`` faces with segmentation defects (benchmark input)."""
    solid = _union([
        _sphere((0.0, 0.0, 0.0), HEAD_RADIUS_MM, 64),
        _hull([_sphere((0.0, -10.0, 0.0), 19.0, 48), _sphere((0.0, -48.0, 0.0), 11.5, 48)]),
        _hull([_sphere((0.0, -48.0, 0.0), 11.0, 48), _sphere((0.0, -260.0, 0.0), 10.0, 48)]),
        _ellipsoid((0.0, -268.0, 0.0), (30.0, 14.0, 15.0)),
    ])
    area = float(solid.surface_area())
    # manifold3d's refinement makes about 1.23x the faces of equilateral triangles of that edge
    edge = np.sqrt(1.23 * area * 4.0 / np.sqrt(3.0) / n_faces)
    v, f = to_arrays(solid, edge_mm=edge)
    rng = np.random.default_rng(seed)
    v, f = add_segmentation_defects(v, f, rng=rng, n_holes=20, n_slivers=400, n_tiny=400, n_specks=20)
    return trimesh.Trimesh(v, f, process=False, validate=False)


def write_synthetic_subject(out_dir: str | Path, subject, *, seed: int = 0,
                            raw_edge_mm: float = 1.0) -> list[Path]:
    """Write the raw meshes and ``ground_truth.json`` into ``out_dir`` (atomic, deterministic)."""
    from msk_pipeline.io.atomic import atomic_write_bytes

    out_dir = Path(out_dir)
    raw, truth = synthetic_shoulder(lines_from_subject(subject), seed=seed, raw_edge_mm=raw_edge_mm)
    written = []
    for name, filename in RAW_FILES.items():
        vertices, faces = raw[name]
        data = raw_file_bytes(vertices, faces, Path(filename).suffix.lstrip("."))
        written.append(atomic_write_bytes(out_dir / filename, data))
    text = json.dumps(truth, indent=2, sort_keys=True) + "\n"
    written.append(atomic_write_bytes(out_dir / "ground_truth.json", text.encode("utf-8")))
    return written
