"""Quality metrics of a triangle surface mesh, and the Hausdorff distance between two.

All lengths are in the mesh's unit (millimetres in the mesh front end).

>>> import trimesh
>>> m = mesh_metrics(trimesh.creation.box((10.0, 10.0, 10.0)))
>>> m["n_faces"], m["n_components"], m["n_boundary_edges"], m["watertight"], m["volume_mm3"]
(12, 1, 0, True, 1000.0)
>>> a = trimesh.creation.icosphere(3, radius=10.0)
>>> round(hausdorff_mm(a, a.copy().apply_translation([0.5, 0.0, 0.0])), 2)
0.5
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import trimesh

from msk_pipeline.mesh.queries import cached, group_max_distance, used_vertices

#: Column order of :func:`mesh_metrics` (and of ``mesh_report.csv``).
METRIC_KEYS = ("n_vertices", "n_faces", "edge_min_mm", "edge_median_mm", "edge_max_mm",
               "n_components", "n_boundary_edges", "n_nonmanifold_edges",
               "n_self_intersecting_faces", "watertight", "volume_mm3", "area_mm2")


#: Most points :func:`max_distance_to_surface` bounds at once (memory: about 2 kB per point).
MAX_BLOCK = 16_384


def edge_counts(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (k, 2) and how many faces use each (k,).

    >>> e, c = edge_counts(np.array([[0, 1, 2], [0, 2, 3]]), 4)
    >>> e.tolist(), c.tolist()
    ([[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]], [1, 2, 1, 1, 1])
    """
    faces = np.asarray(faces, dtype=np.int64)
    if faces.size == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    n = np.int64(max(n_vertices, 1))
    ukey, counts = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    return np.stack([ukey // n, ukey % n], axis=1), counts


def face_components(mesh: trimesh.Trimesh) -> np.ndarray:
    """Connected-component label of each face (faces sharing a vertex are connected)."""
    faces = np.asarray(mesh.faces, dtype=np.int64)
    n = len(mesh.vertices)
    if len(faces) == 0:
        return np.zeros(0, dtype=np.int64)
    rows = faces[:, [0, 1, 2]].ravel()
    cols = faces[:, [1, 2, 0]].ravel()
    graph = scipy.sparse.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n))
    _, labels = scipy.sparse.csgraph.connected_components(graph, directed=False)
    # renumber so that labels run 0..k-1 in order of first face
    _, first, inverse = np.unique(labels[faces[:, 0]], return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first))
    return order[inverse]


def count_self_intersections(mesh: trimesh.Trimesh) -> int:
    """Number of triangles that intersect another (MeshFix ``select_intersecting_triangles``).

    Returns -1 when MeshFix cannot load the mesh (e.g. it is not manifold).
    """
    import pymeshfix

    if len(mesh.faces) == 0:
        return 0
    try:
        tin = pymeshfix.PyTMesh()
        tin.set_quiet(True)
        tin.load_array(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32))
        return int(len(tin.select_intersecting_triangles()))
    except Exception:  # pragma: no cover - depends on MeshFix internals
        return -1


def mesh_metrics(mesh: trimesh.Trimesh, *, self_intersections: bool = True) -> dict:
    """Size, resolution and topology of a mesh (keys in :data:`METRIC_KEYS`, lengths in mm).

    ``volume_mm3`` is NaN unless the mesh is watertight.  ``n_self_intersecting_faces``
    is -1 when not measured.
    """
    faces = np.asarray(mesh.faces, dtype=np.int64)
    vertices = np.asarray(mesh.vertices, dtype=float)
    edges, counts = edge_counts(faces, len(vertices))
    if len(edges):
        lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
        e_min, e_med, e_max = float(lengths.min()), float(np.median(lengths)), float(lengths.max())
    else:
        e_min = e_med = e_max = float("nan")
    n_boundary = int((counts == 1).sum())
    n_nonmanifold = int((counts > 2).sum())
    labels = face_components(mesh)
    watertight = bool(len(faces) > 0 and n_boundary == 0 and n_nonmanifold == 0
                      and mesh.is_winding_consistent)
    volume = float(mesh.volume) if watertight else float("nan")
    return {
        "n_vertices": int(len(used_vertices(faces, len(vertices)))),
        "n_faces": int(len(faces)),
        "edge_min_mm": e_min,
        "edge_median_mm": e_med,
        "edge_max_mm": e_max,
        "n_components": int(labels.max() + 1) if len(labels) else 0,
        "n_boundary_edges": n_boundary,
        "n_nonmanifold_edges": n_nonmanifold,
        "n_self_intersecting_faces": count_self_intersections(mesh) if self_intersections else -1,
        "watertight": watertight,
        "volume_mm3": volume,
        "area_mm2": float(mesh.area),
    }


def boundary_face_edges(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Mask (m, 3) of the face edges (edge k: corner k -> k + 1) that no other face uses.

    >>> boundary_face_edges(np.array([[0, 1, 2], [0, 2, 3]]), 4).tolist()
    [[True, True, False], [False, True, True]]
    """
    faces = np.asarray(faces, dtype=np.int64)
    n = np.int64(max(n_vertices, 1))
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, edge, counts = np.unique(e[:, 0] * n + e[:, 1], return_inverse=True, return_counts=True)
    return (counts[edge] == 1).reshape(-1, 3)


def sample_points(mesh: trimesh.Trimesh, *, density_per_mm2: float = 1.0, min_points: int = 10000,
                  max_points: int = 100000, seed: int = 0) -> np.ndarray:
    """Area-weighted random surface points plus (up to ``max_points``) vertices, deterministic."""
    n = int(np.clip(mesh.area * density_per_mm2, min_points, max_points))
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    used = used_vertices(mesh.faces, len(mesh.vertices))
    verts = np.asarray(mesh.vertices)[used]
    if len(verts) > max_points:
        rng = np.random.default_rng(seed)
        verts = verts[np.sort(rng.choice(len(verts), max_points, replace=False))]
    return np.concatenate([np.asarray(pts, dtype=float), verts])


def prime_triangles_tree(mesh: trimesh.Trimesh) -> None:
    """Put trimesh's R-tree of the triangles' boxes (``mesh.triangles_tree``) into the mesh's cache,
    built from arrays in one call instead of trimesh's stream of one Python tuple per triangle
    (about 4 times faster; the same bulk loading, so the same tree and the same query answers).
    Does nothing when the tree is cached already or rtree cannot load arrays (libspatialindex < 2.1)."""
    import rtree

    mesh._cache.verify()                      # drops what a changed mesh had cached
    if "triangles_tree" in mesh._cache.cache or len(mesh.faces) == 0:
        return
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    try:
        tree = rtree.index.Index((np.arange(len(tri), dtype=np.int64), tri.min(axis=1), tri.max(axis=1)),
                                 properties=rtree.index.Property(dimension=3))
    except NotImplementedError:  # pragma: no cover - old libspatialindex: trimesh builds its own
        return
    mesh._cache["triangles_tree"] = tree


def distances_to_surface(points: np.ndarray, mesh: trimesh.Trimesh, *,
                         ignore_boundary: bool = False, chunk: int = 50000) -> np.ndarray:
    """Exact distance from each point to the surface (closest point on any triangle).

    With ``ignore_boundary`` a point whose closest surface point lies on a
    boundary edge of ``mesh`` gets NaN: it faces a hole or lies beyond the
    border of an open surface, where the surface says nothing.
    """
    points = np.asarray(points, dtype=float)
    out = np.empty(len(points))
    bmask = None
    if ignore_boundary:
        bmask = cached(mesh, "boundary_face_edges", lambda m: boundary_face_edges(m.faces, len(m.vertices)))
        if not bmask.any():
            bmask = None
    verts = np.asarray(mesh.vertices)
    scale = max(float(np.ptp(verts, axis=0).max()), 1.0)
    prime_triangles_tree(mesh)
    for start in range(0, len(points), chunk):
        p = points[start:start + chunk]
        closest, dist, tri = trimesh.proximity.closest_point(mesh, p)
        dist = np.asarray(dist, dtype=float)
        if bmask is not None:
            hit = bmask[tri]
            rows = np.flatnonzero(hit.any(axis=1))
            if len(rows):
                faces = np.asarray(mesh.faces)[tri[rows]]
                c = closest[rows]
                on = np.zeros(len(rows), dtype=bool)
                for k, (i, j) in enumerate(((0, 1), (1, 2), (2, 0))):
                    a, bb = verts[faces[:, i]], verts[faces[:, j]]
                    ab = bb - a
                    t = np.clip(np.einsum("ij,ij->i", c - a, ab) / np.maximum(
                        np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
                    d = np.linalg.norm(a + t[:, None] * ab - c, axis=1)
                    on |= hit[rows, k] & (d <= 1e-9 * scale)
                dist[rows[on]] = np.nan
        out[start:start + chunk] = dist
    return out


def max_distance_to_surface(points: np.ndarray, mesh: trimesh.Trimesh, *,
                            ignore_boundary: bool = False) -> float:
    """Exact ``max(distances_to_surface(points, mesh))`` (NaNs left out, 0 if none), computed fast.

    The exact distance is taken only for the points whose upper bound (the distance to the
    triangles around the nearest vertex, :func:`msk_pipeline.mesh.queries.group_max_distance`)
    reaches the largest exact distance found so far.  The points go in blocks of
    :data:`MAX_BLOCK` (each point's distance does not depend on the others, so the maximum is the
    same): the bounds of 50,000 points take about 110 MB at once, the peak of a worker of clean-mesh.
    A block has at least a sixteenth as many points as the mesh has faces: each call has a cost that
    grows with the mesh (a hash of it, a KD-tree of its vertices: 0.5 s for 1 M faces).
    """
    points = np.asarray(points, dtype=float)
    best = -np.inf
    size = max(MAX_BLOCK, len(mesh.faces) // 16)
    for start in range(0, len(points), size):
        block = points[start:start + size]
        far = group_max_distance(mesh, block, np.zeros(len(block), dtype=np.int64), 1, exact=lambda p: (
            distances_to_surface(p, mesh, ignore_boundary=ignore_boundary)))
        best = max(best, float(far[0]))
    return max(best, 0.0) if np.isfinite(best) else 0.0


def directed_hausdorff_mm(a: trimesh.Trimesh, b: trimesh.Trimesh, *, seed: int = 0,
                          ignore_boundary_of_b: bool = False, **sampling) -> float:
    """Largest distance from a point of surface ``a`` to surface ``b`` (sampled on ``a``)."""
    return max_distance_to_surface(sample_points(a, seed=seed, **sampling), b, ignore_boundary=ignore_boundary_of_b)


def hausdorff_mm(a: trimesh.Trimesh, b: trimesh.Trimesh, *, seed: int = 0, **sampling) -> float:
    """Symmetric Hausdorff distance between two surfaces, in the meshes' unit.

    Each surface is sampled (area-weighted random points, about one per mm^2,
    10,000 to 100,000, plus its vertices) and the exact point-to-triangle
    distance of every sample to the other surface is taken; the result is the
    largest of these.  It can only underestimate the true distance, by at most
    the covering radius of the samples (about 0.5-1 mm for one sample per mm^2,
    much less where the deviation varies smoothly, as it does after smoothing).
    Deterministic for a given ``seed``.
    """
    return max(directed_hausdorff_mm(a, b, seed=seed, **sampling),
               directed_hausdorff_mm(b, a, seed=seed, **sampling))
