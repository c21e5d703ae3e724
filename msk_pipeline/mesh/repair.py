"""Cleaning raw segmentation meshes: the HyperMesh step of thesis Section 8.2.1.

The thesis cleaned the 3D Slicer meshes by hand in HyperMesh ("protuberances,
depressions, protrusions and holes", "very small elements (c. hundredths of
millimeters)").  :func:`clean_mesh` does the same with field-standard
libraries, in this order:

1. weld vertices with identical positions (trimesh);
2. drop degenerate and duplicate faces (trimesh);
3. drop specks: connected components whose area is below
   ``options.speck_fraction`` of the largest component's area;
4. decimate when the mesh has more faces than equilateral triangles of the
   target edge would need (fast-simplification, quadric error metrics); this
   also collapses the 0.01 mm slivers;
5. repair holes, self-intersections and degeneracies (MeshFix via pymeshfix);
   open surfaces (attachment footprints) get only their small holes filled;
6. smooth without shrinking (Taubin lambda/mu filter, trimesh), closed surfaces
   only; the number of passes is halved until the smoothing adds no
   self-intersection (thin muscle borders) and moves no vertex by more than
   half the Hausdorff budget (coarse meshes);
7. split edges longer than 1.5 target edges (manifold3d ``refine_to_length``;
   ``trimesh.remesh.subdivide_to_size`` for open surfaces): coarse input, and
   flat regions that the decimation left coarse.  Splitting does not move the
   surface.

Then the guarantees are checked and a :class:`~msk_pipeline.errors.MeshError`
naming the mesh and the failing check is raised when one fails: a closed
surface must come out watertight with positive volume, its volume may change by
at most ``options.max_volume_change`` and the Hausdorff distance between input
and output may be at most ``options.max_hausdorff_mm``.

The reference for the volume is the input after steps 1-3 with each hole
closed by a fan of triangles from the centroid of its rim; the reference for
the Hausdorff distance is the input after steps 1-3, where output points facing
an input hole (their closest input point lies on the hole's rim) are not
counted, since the input says nothing there.

>>> import trimesh
>>> raw = trimesh.creation.icosphere(4, radius=20.0)
>>> clean, log = clean_mesh(raw, target_edge_mm=3.0, name="ball")
>>> clean.is_watertight, abs(log["volume_change"]) < 0.02, log["hausdorff_mm"] < 1.0
(True, True, True)
>>> 2.0 < log["after"]["edge_median_mm"] < 4.5
True
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import trimesh

from msk_pipeline.config.mesh import CleanMeshOptions
from msk_pipeline.errors import MeshError
from msk_pipeline.mesh.metrics import (
    boundary_face_edges,
    count_self_intersections,
    directed_hausdorff_mm,
    edge_counts,
    face_components,
    mesh_metrics,
)
from msk_pipeline.mesh.queries import used_vertices

#: Faces of an equilateral triangle of unit edge per unit area: 1 / (sqrt(3) / 4).
_FACES_PER_AREA = 4.0 / np.sqrt(3.0)

#: Taubin filter (trimesh convention): 0 < 1/lamb - 1/nu < 0.1.
TAUBIN_LAMBDA = 0.5
TAUBIN_NU = 0.52

#: Faces thinner than this many target edges are counted as slivers (log only).
SLIVER_FACTOR = 0.05

#: Edges longer than this many target edges are split (step 7).
MAX_EDGE_FACTOR = 1.5

#: Most faces a clean mesh may need (area / edge^2, before any work): about 1 GB in the repair.
MAX_FACES = 2_000_000


def _mesh(vertices, faces) -> trimesh.Trimesh:
    m = trimesh.Trimesh(vertices=np.asarray(vertices, dtype=np.float64),
                        faces=np.asarray(faces, dtype=np.int64), process=False, validate=False)
    m.remove_unreferenced_vertices()
    return m


def _fail(name: str, file: str | None, check: str, detail: str) -> MeshError:
    return MeshError(f"check '{check}' failed: {detail}", file=file, field=f"mesh {name}")


def weld_and_drop(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, dict]:
    """Steps 1-2: weld identical vertices, drop degenerate and duplicate faces."""
    m = _mesh(mesh.vertices, mesh.faces)
    n_v = len(m.vertices)
    m.merge_vertices(merge_tex=True, merge_norm=True)
    welded = n_v - len(m.vertices)
    n_f = len(m.faces)
    m.update_faces(m.nondegenerate_faces())
    degenerate = n_f - len(m.faces)
    n_f = len(m.faces)
    m.update_faces(m.unique_faces())
    duplicate = n_f - len(m.faces)
    m.remove_unreferenced_vertices()
    return m, {"welded_vertices": int(welded), "degenerate_faces": int(degenerate),
               "duplicate_faces": int(duplicate)}


def face_heights(mesh: trimesh.Trimesh) -> np.ndarray:
    """Smallest altitude of each face (2 area / longest edge), in mesh units.

    >>> float(face_heights(trimesh.Trimesh([[0, 0, 0], [4, 0, 0], [0, 3, 0]], [[0, 1, 2]]))[0])
    2.4
    """
    tri = np.asarray(mesh.triangles, dtype=float)
    longest = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2).max(axis=1)
    return np.divide(2.0 * mesh.area_faces, longest, out=np.zeros(len(tri)), where=longest > 0)


def drop_specks(mesh: trimesh.Trimesh, *, fraction: float) -> tuple[trimesh.Trimesh, dict]:
    """Step 3: keep components whose area is at least ``fraction`` of the largest's."""
    labels = face_components(mesh)
    if len(labels) == 0:
        return mesh, {"components": 0, "specks": 0}
    areas = np.bincount(labels, weights=mesh.area_faces)
    keep = areas >= fraction * areas.max()
    # zero-area components (coincident double triangles) are specks whatever the fraction
    keep &= areas > 0
    m = _mesh(mesh.vertices, mesh.faces[keep[labels]])
    return m, {"components": int(len(areas)), "specks": int((~keep).sum()),
               "speck_area_mm2": float(areas[~keep].sum())}


def boundary_loops(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Directed boundary edges (k, 2) as they run in their faces, and a loop label per edge."""
    faces = np.asarray(mesh.faces, dtype=np.int64)
    nv = len(mesh.vertices)
    mask = boundary_face_edges(faces, nv).ravel()
    if not mask.any():
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    bedges = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)[mask]
    graph = scipy.sparse.coo_matrix((np.ones(len(bedges)), (bedges[:, 0], bedges[:, 1])), shape=(nv, nv))
    _, vlabel = scipy.sparse.csgraph.connected_components(graph, directed=False)
    _, loop = np.unique(vlabel[bedges[:, 0]], return_inverse=True)
    return bedges, loop


def reoriented_faces(mesh: trimesh.Trimesh) -> int:
    """How many faces of a closed surface point inwards: the faces whose winding must be flipped so that
    every edge-connected piece is consistently wound with its normals outwards (positive volume).

    Faces joined by a manifold edge are consistent when they run that edge in opposite directions;
    each face is taken twice (as it is, flipped) and joined to its neighbours' matching copies, so a
    connected component of that graph is one consistent orientation of a piece.  Non-orientable
    pieces and edges of more than two faces are left out.

    >>> box = trimesh.creation.box((10.0, 10.0, 10.0))
    >>> reoriented_faces(box), reoriented_faces(trimesh.Trimesh(box.vertices, box.faces[:, ::-1]))
    (0, 12)
    >>> faces = box.faces.copy(); faces[:3] = faces[:3, ::-1]
    >>> reoriented_faces(trimesh.Trimesh(box.vertices, faces, process=False))
    3
    """
    faces = np.asarray(mesh.faces, dtype=np.int64)
    m = len(faces)
    if m == 0:
        return 0
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = np.sort(directed, axis=1) @ np.array([int(faces.max()) + 1, 1], dtype=np.int64)
    _, edge, count = np.unique(key, return_inverse=True, return_counts=True)
    shared = np.flatnonzero(count[edge] == 2)
    shared = shared[np.argsort(edge[shared], kind="stable")]
    a, b = shared[0::2], shared[1::2]
    fa, fb = a // 3, b // 3
    flip = directed[a, 0] == directed[b, 0]          # same direction: one of the two is inverted
    rows = np.concatenate([fa, fa + m])
    cols = np.concatenate([np.where(flip, fb + m, fb), np.where(flip, fb, fb + m)])
    graph = scipy.sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(2 * m, 2 * m))
    _, label = scipy.sparse.csgraph.connected_components(graph, directed=False)
    as_is, flipped = label[:m], label[m:]
    piece = np.minimum(as_is, flipped)
    sign = np.where(as_is == piece, 1.0, -1.0)
    v = np.asarray(mesh.vertices, dtype=float)
    v = v - v[used_vertices(faces, len(v))].mean(axis=0)
    volume = np.einsum("ij,ij->i", v[faces[:, 0]], np.cross(v[faces[:, 1]], v[faces[:, 2]]))
    _, piece = np.unique(piece, return_inverse=True)
    outward = np.bincount(piece, weights=sign * volume) >= 0
    final = np.where(outward[piece], sign, -sign)
    return int(((final < 0) & (as_is != flipped)).sum())


def capped_volume(mesh: trimesh.Trimesh) -> float:
    """Enclosed volume with every hole closed by a fan from the centroid of its rim.

    Equals ``mesh.volume`` for a watertight mesh; for a mesh with small holes
    it is the volume of the obvious patch-up.

    >>> box = trimesh.creation.box((10.0, 10.0, 10.0))
    >>> top = box.face_normals[:, 2] > 0.5          # remove the top side: a square hole
    >>> open_box = trimesh.Trimesh(box.vertices, box.faces[~top], process=False)
    >>> round(capped_volume(open_box), 6)
    1000.0
    """
    v = np.asarray(mesh.vertices, dtype=float)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0:
        return 0.0
    origin = v[used_vertices(f, len(v))].mean(axis=0)
    v = v - origin
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0
    bedges, loop = boundary_loops(mesh)
    if len(bedges):
        cnt = np.bincount(loop)
        centroid = np.stack([np.bincount(loop, weights=v[bedges[:, 0], k]) / cnt for k in range(3)], axis=1)
        c = centroid[loop]
        # cap triangle (c, j, i) runs against the boundary edge (i, j)
        vol += np.einsum("ij,ij->i", c, np.cross(v[bedges[:, 1]], v[bedges[:, 0]])).sum() / 6.0
    return float(vol)


def decimate(mesh: trimesh.Trimesh, *, n_faces: int, preserve_border: bool = False) -> trimesh.Trimesh:
    """Quadric-error decimation (fast-simplification) to about ``n_faces`` faces."""
    import fast_simplification

    if len(mesh.faces) <= n_faces:
        return mesh
    v, f = fast_simplification.simplify(np.asarray(mesh.vertices, dtype=np.float64),
                                        np.asarray(mesh.faces, dtype=np.int32),
                                        target_count=int(max(n_faces, 4)), agg=7.0,
                                        preserve_border=preserve_border)
    return _mesh(v, f)


def meshfix_closed(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """MeshFix repair of a closed surface: fill holes, remove self-intersections and degeneracies."""
    import pymeshfix

    fix = pymeshfix.MeshFix(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32))
    fix.repair(joincomp=False, remove_smallest_components=False)
    return _mesh(fix.points, fix.faces)


def fill_small_holes(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, int]:
    """MeshFix fill of every boundary loop but the longest (the border of an open surface)."""
    import pymeshfix

    bedges, loop = boundary_loops(mesh)
    if len(bedges) == 0 or loop.max() == 0:
        return mesh, 0
    sizes = np.sort(np.bincount(loop))
    nbe = int(sizes[-1] - 1)
    if sizes[-2] >= sizes[-1]:   # two borders of the same length: fill only the strictly shorter ones
        nbe = int(sizes[sizes < sizes[-1]].max()) if (sizes < sizes[-1]).any() else 0
    if nbe <= 0:
        return mesh, 0
    tin = pymeshfix.PyTMesh()
    tin.set_quiet(True)
    tin.load_array(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32))
    filled = tin.fill_small_boundaries(nbe=nbe, refine=True)
    v, f = tin.return_arrays()
    return _mesh(v, f), int(filled)


def smooth(mesh: trimesh.Trimesh, *, iterations: int, max_shift_mm: float = np.inf
           ) -> tuple[trimesh.Trimesh, int]:
    """Taubin lambda/mu smoothing with ``iterations`` pairs, halved until it is harmless.

    Harmless: it adds no self-intersection (on thin sheets such as muscle
    borders a strong smoothing pulls the two sides through each other) and
    moves no vertex by more than ``max_shift_mm`` (coarse meshes, whose
    vertices are far apart).  Returns the mesh and the number of pairs used
    (0: not smoothed).
    """
    base = count_self_intersections(mesh)
    v0 = np.asarray(mesh.vertices, dtype=float)
    n = int(iterations)
    while n > 0:
        out = mesh.copy()
        trimesh.smoothing.filter_taubin(out, lamb=TAUBIN_LAMBDA, nu=TAUBIN_NU, iterations=2 * n)
        shift = np.linalg.norm(np.asarray(out.vertices) - v0, axis=1).max()
        if shift <= max_shift_mm and count_self_intersections(out) <= max(base, 0):
            return out, n
        n //= 2
    return mesh, 0


def refine(mesh: trimesh.Trimesh, *, edge_mm: float, closed: bool) -> trimesh.Trimesh:
    """Split long edges into pieces of about ``edge_mm`` without moving the surface.

    Closed surfaces: manifold3d ``refine_to_length`` (conforming, adds interior
    vertices so that new edges are also about that long).  Open surfaces:
    ``trimesh.remesh.subdivide_to_size``.
    """
    if closed:
        import manifold3d

        solid = manifold3d.Manifold(manifold3d.Mesh64(
            vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float64),
            tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint64)))
        if solid.status() == manifold3d.Error.NoError:
            out = solid.refine_to_length(float(edge_mm)).to_mesh64()
            return _mesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=edge_mm,
                                            max_iter=20)
    out = _mesh(v, f)
    out.merge_vertices()
    return out


def target_face_count(area_mm2: float, edge_mm: float) -> int:
    """Faces of a mesh of equilateral triangles of edge ``edge_mm`` covering ``area_mm2``.

    >>> target_face_count(433.0127, 1.0)
    1000
    """
    return int(round(area_mm2 * _FACES_PER_AREA / edge_mm**2))


def _resample_and_check(m, reference, *, ref_volume, target_edge_mm, closed, options, name, file,
                        seed, steps, repair_first, last=True):
    """Steps 4-7 and the guarantees; ``repair_first`` runs MeshFix before the decimation.

    When another attempt follows (``last`` false), a failed input->output Hausdorff distance raises
    at once: the output->input half is measured only when the error would be shown or the check
    may pass (the same outcome, one distance query less)."""
    n_target = max(target_face_count(reference.area, target_edge_mm), 20)
    steps["sliver_faces"] = int((face_heights(m) < SLIVER_FACTOR * target_edge_mm).sum())
    steps["strategy"] = "repair-then-decimate" if repair_first else "decimate-then-repair"
    if closed and repair_first:
        m = meshfix_closed(m)
    # 4. decimation of meshes finer than the target (also collapses slivers and 0.01 mm faces)
    if len(m.faces) > n_target:
        m = decimate(m, n_faces=n_target, preserve_border=not closed)
        steps["decimated_faces"] = int(len(m.faces))
    # 5. repair
    if not closed:
        m, steps["holes_filled"] = fill_small_holes(m)
    elif not repair_first:
        m = meshfix_closed(m)
    if len(m.faces) == 0:
        raise _fail(name, file, "repair", "MeshFix removed every face (the surface is beyond repair)")
    # 6. smoothing without shrinking
    if closed and options.smoothing_iterations:
        m, steps["smoothing_iterations"] = smooth(m, iterations=options.smoothing_iterations,
                                                  max_shift_mm=0.5 * options.max_hausdorff_mm)
    # 7. split edges longer than the target (coarse input, flat regions left coarse by the
    #    decimation); splitting does not move the surface
    edges, _ = edge_counts(m.faces, len(m.vertices))
    lengths = np.linalg.norm(m.vertices[edges[:, 0]] - m.vertices[edges[:, 1]], axis=1)
    if len(lengths) and lengths.max() > MAX_EDGE_FACTOR * target_edge_mm:
        m = refine(m, edge_mm=MAX_EDGE_FACTOR * target_edge_mm, closed=closed)
        steps["refined_faces"] = int(len(m.faces))
    if closed and m.volume < 0:
        m.invert()
    m = _mesh(m.vertices, m.faces)
    after = mesh_metrics(m)

    # guarantees
    if closed:
        if not after["watertight"]:
            raise _fail(name, file, "watertight",
                        f"{after['n_boundary_edges']} boundary and {after['n_nonmanifold_edges']} "
                        "non-manifold edges after repair; expected a closed surface")
        if not after["volume_mm3"] > 0:
            raise _fail(name, file, "volume", "the repaired surface encloses no volume")
        change = after["volume_mm3"] / ref_volume - 1.0
        if abs(change) > options.max_volume_change:
            raise _fail(name, file, "volume change",
                        f"volume changed by {100 * change:+.2f} % ({ref_volume:.1f} -> "
                        f"{after['volume_mm3']:.1f} mm3); expected at most "
                        f"{100 * options.max_volume_change:.2f} %")
    else:
        change = float("nan")
    h_in = directed_hausdorff_mm(reference, m, seed=seed)
    if not last and h_in > options.max_hausdorff_mm:
        raise _fail(name, file, "hausdorff", f"input->output Hausdorff distance {h_in:.3f} mm")
    h_out = directed_hausdorff_mm(m, reference, seed=seed, ignore_boundary_of_b=True)
    hausdorff = max(h_in, h_out)
    if hausdorff > options.max_hausdorff_mm:
        raise _fail(name, file, "hausdorff",
                    f"Hausdorff distance input-output is {hausdorff:.3f} mm (input->output "
                    f"{h_in:.3f}, output->input {h_out:.3f}); expected at most "
                    f"{options.max_hausdorff_mm:g} mm")
    return m, after, float(change), hausdorff, h_in, h_out


def clean_mesh(mesh: trimesh.Trimesh, *, target_edge_mm: float, closed: bool = True,
               options: CleanMeshOptions | None = None, name: str | None = None,
               file: str | None = None, seed: int = 0, edge_field: str = "target_edge_mm"
               ) -> tuple[trimesh.Trimesh, dict]:
    """Clean a raw mesh (mm) and return the clean mesh and a log of what was done.

    Parameters
    ----------
    mesh : raw surface in millimetres (not modified).
    target_edge_mm : edge length of the output (thesis: bones and muscles ~2 mm,
        attachment footprints 1 mm).
    closed : the mesh bounds a solid (bone, muscle envelope); ``False`` for an
        open footprint patch, which is not hole-filled at its border nor smoothed.
    options : speck threshold, smoothing and the guarantees (defaults of
        :class:`~msk_pipeline.config.mesh.CleanMeshOptions`).
    name, file : how the mesh is named in errors (default ``mesh.metadata``).
    seed : seed of the surface sampling of the Hausdorff check.
    edge_field : how the target edge is named in errors (the config field it comes from).

    Returns
    -------
    (clean, log) where ``log`` holds ``before``/``after`` metrics
    (:func:`~msk_pipeline.mesh.metrics.mesh_metrics`), ``steps`` (counts per
    step), ``reference_volume_mm3``, ``volume_change`` (signed fraction),
    ``hausdorff_mm`` and its two directed parts.

    Raises
    ------
    MeshError naming the mesh and the check that failed, or, before any work, when
    the target edge would need more than :data:`MAX_FACES` faces (a unit slip).
    """
    options = options or CleanMeshOptions()
    name = name or mesh.metadata.get("name") or "mesh"
    file = file or mesh.metadata.get("file")
    if not (target_edge_mm > 0 and np.isfinite(target_edge_mm)):
        raise MeshError(f"target edge {target_edge_mm!r} mm must be positive", file=file, field=f"mesh {name}")
    # on a throw-away view: trimesh caches the adjacency it needs on the mesh, hundreds of MB for 1 M faces
    view = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False, validate=False)
    estimate = target_face_count(float(view.area), target_edge_mm)
    if estimate > MAX_FACES:
        raise MeshError(f"its {view.area:.4g} mm2 surface at {edge_field} = {target_edge_mm:g} mm needs about "
                        f"{estimate:.3g} faces, at most {MAX_FACES}: raise {edge_field} or check the unit of "
                        "the mesh (meshes.unit)", file=file, field=f"mesh {name}")
    steps: dict = {}
    before = mesh_metrics(view)
    del view

    m, info = weld_and_drop(mesh)
    steps.update(info)
    if len(m.faces) == 0:
        raise _fail(name, file, "faces", "no face is left after removing degenerate and duplicate faces")
    m, info = drop_specks(m, fraction=options.speck_fraction)
    steps.update(info)
    reference = m
    if closed:
        steps["reoriented_faces"] = reoriented_faces(reference)
    ref_volume = abs(capped_volume(reference)) if closed else float("nan")
    if closed and not ref_volume > 0:
        raise _fail(name, file, "volume", "the input encloses no volume; expected a closed surface")

    attempts = (False, True) if closed else (False,)
    for k, repair_first in enumerate(attempts):
        try:
            m_out, after, change, hausdorff, h_in, h_out = _resample_and_check(
                m, reference, ref_volume=ref_volume, target_edge_mm=target_edge_mm, closed=closed,
                options=options, name=name, file=file, seed=seed, steps=steps, repair_first=repair_first,
                last=k == len(attempts) - 1)
            break
        except MeshError:
            if k == len(attempts) - 1:
                raise
    m = m_out
    m.metadata["name"] = name
    log = {"name": name, "closed": closed, "target_edge_mm": float(target_edge_mm),
           "before": before, "after": after, "steps": steps,
           "reference_volume_mm3": ref_volume, "volume_change": float(change),
           "hausdorff_mm": hausdorff, "hausdorff_in_to_out_mm": h_in, "hausdorff_out_to_in_mm": h_out}
    return m, log
