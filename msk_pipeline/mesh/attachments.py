"""Attachment areas, their k-means points and the pairing into lines (thesis Sections 6.3, 8.2.2).

An attachment area is either a footprint mesh or the part of the muscle
surface within a contact tolerance of a bone, inside a box region.  The area is
cut into a ~``spacing_mm`` (1 mm) surface mesh; its nodes are the piece
centroids, weighted by piece area (the thesis uses the nodes of a regular 1 mm
mesh, Section 8.2.2).
Weighted k-means (scikit-learn, fixed seed) gives one point per line; each
point is projected onto the area surface.  Origins and insertions are paired
by a minimum-total-distance assignment (no crossings for points in a plane),
and torus centres are assigned to lines by minimum total path length.

All lengths in mm; the functions are pure (arrays and meshes in, arrays out).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from msk_pipeline.errors import MskError
from msk_pipeline.mesh.frames import principal_axis


@dataclass(frozen=True)
class SurfaceNodes:
    """Nodes of a surface mesh: piece centroids (N, 3), piece areas (N,), pieces (N, 3, 3)."""

    points: np.ndarray
    areas: np.ndarray
    triangles: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, mask) -> SurfaceNodes:
        mask = np.asarray(mask)
        return SurfaceNodes(self.points[mask], self.areas[mask], self.triangles[mask])

    @property
    def area(self) -> float:
        return float(self.areas.sum())

    @property
    def centroid(self) -> np.ndarray:
        """Area-weighted centroid of the nodes."""
        return np.average(self.points, axis=0, weights=self.areas)


def _strips(tri: np.ndarray, n: int) -> np.ndarray:
    """Cut triangles (M, 3, 3) whose first edge is the shortest into n strips parallel to it."""
    u, v, w = tri[:, 0], tri[:, 1], tri[:, 2]
    f = (np.arange(n + 1) / n)[None, :, None]
    L = w[:, None] + (u - w)[:, None] * f          # (M, n+1, 3) from w towards u
    R = w[:, None] + (v - w)[:, None] * f          # from w towards v
    # strip i is the quad L_i, L_i+1, R_i+1, R_i; the first strip is the triangle at w
    first = np.stack([L[:, :-1], L[:, 1:], R[:, 1:]], axis=2)       # (M, n, 3, 3)
    second = np.stack([L[:, :-1], R[:, 1:], R[:, :-1]], axis=2)[:, 1:]
    return np.concatenate([first.reshape(-1, 3, 3), second.reshape(-1, 3, 3)])


def _barycentric_pattern(n: int) -> np.ndarray:
    """Weights (n^2, 3, 3) cutting a triangle into n^2 similar ones (each edge in n parts)."""
    tris = []
    for i in range(n):
        for j in range(n - i):
            tris.append(((i, j), (i + 1, j), (i, j + 1)))
            if j < n - i - 1:
                tris.append(((i + 1, j), (i + 1, j + 1), (i, j + 1)))
    return np.array([[[n - p - q, p, q] for p, q in t] for t in tris], dtype=float) / n


def _edges(tri: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2)   # edge k: vertex k -> k+1


def subdivide_triangles(triangles, max_edge: float) -> np.ndarray:
    """Split triangles (N, 3, 3) so that no edge exceeds ``max_edge``; the surface is unchanged.

    Slivers are first cut into strips parallel to their shortest edge, into
    pieces about as long as they are wide (or ``max_edge``); then every piece
    is cut regularly into ``n^2`` similar triangles, ``n = ceil(longest / max_edge)``.
    So a sliver of length e gives about ``e / max_edge`` pieces, not its square.
    The pieces need not be conforming.

    >>> t = np.array([[[0, 0, 0], [4, 0, 0], [0, 4, 0]]], dtype=float)
    >>> s = subdivide_triangles(t, 1.5)
    >>> bool(np.linalg.norm(s - np.roll(s, 1, axis=1), axis=2).max() <= 1.5), len(s)
    (True, 16)
    >>> len(subdivide_triangles([[[0, 0, 0], [120, 0, 0], [0, 0.25, 0]]], 1.0)) < 300
    True
    """
    tri = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
    if len(tri) == 0 or not np.isfinite(max_edge):
        return tri
    edge = _edges(tri)
    width = np.maximum(edge.min(axis=1), max_edge)
    n = np.ceil(1.1 * edge.max(axis=1) / width - 1e-9).astype(int)
    thin = n > 2
    if thin.any():
        t, e = tri[thin], edge[thin]
        k = np.argmin(e, axis=1)
        t = t[np.arange(len(t))[:, None], (k[:, None] + np.arange(3)) % 3]   # shortest edge first
        cut = np.concatenate([_strips(t[n[thin] == m], int(m)) for m in np.unique(n[thin])])
        tri = np.concatenate([tri[~thin], cut])
    m = np.maximum(1, np.ceil(_edges(tri).max(axis=1) / max_edge - 1e-9)).astype(int)
    out = [tri[m == 1]]
    for k in np.unique(m[m > 1]):
        w = _barycentric_pattern(int(k))
        out.append(np.einsum("pij,njd->npid", w, tri[m == k]).reshape(-1, 3, 3))
    return np.concatenate(out)


def triangle_nodes(triangles, *, spacing_mm: float = 1.0) -> SurfaceNodes:
    """Nodes of triangles (N, 3, 3) cut to pieces no longer than ``spacing_mm``.

    The pieces (:func:`subdivide_triangles`) form a ~1 mm surface mesh of the
    area; a node is a piece centroid, weighted by the piece area, and the piece
    is kept for projections onto the area.

    >>> t = np.array([[[0, 0, 0], [10, 0, 0], [0, 10, 0]]], dtype=float)
    >>> n = triangle_nodes(t, spacing_mm=1.0)
    >>> round(n.area, 9), bool(np.linalg.norm(n.triangles - n.points[:, None], axis=2).max() < 1.0)
    (50.0, True)
    """
    tri = subdivide_triangles(triangles, spacing_mm)
    if len(tri) == 0:
        return SurfaceNodes(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3, 3)))
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = area > 0
    return SurfaceNodes(tri[keep].mean(axis=1), area[keep], tri[keep])


def surface_nodes(mesh: trimesh.Trimesh, *, spacing_mm: float = 1.0, faces=None) -> SurfaceNodes:
    """Nodes of (the ``faces`` subset of) ``mesh`` on a ~``spacing_mm`` mesh, see :func:`triangle_nodes`.

    >>> import trimesh
    >>> n = surface_nodes(trimesh.creation.box((10, 10, 10)), spacing_mm=1.0)
    >>> round(n.area, 6)
    600.0
    """
    tri = np.asarray(mesh.triangles)
    if faces is not None:
        tri = tri[np.asarray(faces)]
    return triangle_nodes(tri, spacing_mm=spacing_mm)


class TriangleSoupDistance:
    """Exact unsigned distance from points to a set of triangles (mm).

    The triangles are first subdivided to ``max_edge_mm``; a KD-tree on their
    centroids proposes candidates, and the exact closest point on each candidate
    (``trimesh.triangles.closest_point``) decides.  Candidates are widened until
    every triangle that could be closer has been tested, so the result is exact.
    """

    def __init__(self, triangles, *, max_edge_mm: float = 2.0):
        tri = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
        if len(tri) == 0:
            raise MskError("distance to an empty surface")
        self.triangles = subdivide_triangles(tri, max_edge_mm)
        self.centroids = self.triangles.mean(axis=1)
        self.reach = float(np.linalg.norm(self.triangles - self.centroids[:, None], axis=2).max())
        self.tree = cKDTree(self.centroids)

    @classmethod
    def of_mesh(cls, mesh: trimesh.Trimesh, *, max_edge_mm: float = 2.0) -> TriangleSoupDistance:
        return cls(np.asarray(mesh.triangles), max_edge_mm=max_edge_mm)

    def query(self, points, *, within: float = np.inf, k: int = 8):
        """Return ``(distance (N,), closest point (N, 3))``.

        Distances up to ``within`` are exact; a point farther away gets some
        distance above ``within`` (a cheap upper bound), which keeps contact
        tests fast.
        """
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        n_tri = len(self.triangles)
        dist = np.full(len(p), np.inf)
        closest = np.zeros((len(p), 3))
        todo = np.arange(len(p))
        k = min(k, n_tri)
        while len(todo):
            cd, ci = self.tree.query(p[todo], k=k)
            cd = cd.reshape(len(todo), -1)
            ci = ci.reshape(len(todo), -1)
            q = np.repeat(p[todo], ci.shape[1], axis=0)
            cp = trimesh.triangles.closest_point(self.triangles[ci.ravel()], q)
            d = np.linalg.norm(cp - q, axis=1).reshape(len(todo), -1)
            j = np.argmin(d, axis=1)
            better = d[np.arange(len(todo)), j] < dist[todo]
            idx = todo[better]
            dist[idx] = d[better, j[better]]
            closest[idx] = cp.reshape(len(todo), -1, 3)[better, j[better]]
            # an untested triangle has its centroid beyond cd[:, -1], so it is at least
            # cd[:, -1] - reach away: only then can it beat the best found (or matter at all)
            bound = cd[:, -1] - self.reach
            unsure = (bound < dist[todo]) & (bound <= within) & (k < n_tri)
            todo = todo[unsure]
            k = min(4 * k, n_tri)
        return dist, closest


    def within(self, points, tolerance_mm: float) -> np.ndarray:
        """Mask of points at most ``tolerance_mm`` from the surface (exact).

        The nearest triangle centroid bounds the distance from above (it lies on
        the surface) and, less the triangles' reach, from below; only points in
        between get the exact test.
        """
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        cd, _ = self.tree.query(p, k=1, distance_upper_bound=tolerance_mm + self.reach)
        inside = cd <= tolerance_mm
        unsure = np.flatnonzero(~inside & (cd - self.reach <= tolerance_mm))
        if len(unsure):
            d, _ = self.query(p[unsure], within=tolerance_mm)
            inside[unsure] = d <= tolerance_mm
        return inside


def contact_nodes(muscle: trimesh.Trimesh, bone: TriangleSoupDistance, *, tolerance_mm: float,
                  spacing_mm: float = 1.0) -> SurfaceNodes:
    """Nodes of the muscle surface within ``tolerance_mm`` of the bone surface.

    Faces of the muscle that may come that close are cut to ``spacing_mm``
    pieces (:func:`triangle_nodes`); a piece counts when its centroid is within
    the tolerance.
    """
    tri = np.asarray(muscle.triangles)
    cen = tri.mean(axis=1)
    reach = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1)
    # the surface distance is at least cd - bone.reach; farther faces cannot touch
    cd, _ = bone.tree.query(cen, k=1, distance_upper_bound=tolerance_mm + bone.reach + reach.max())
    nodes = triangle_nodes(tri[cd - bone.reach - reach <= tolerance_mm], spacing_mm=spacing_mm)
    if len(nodes) == 0:
        return nodes
    return nodes.subset(bone.within(nodes.points, tolerance_mm))


def box_mask(points, lo, hi) -> np.ndarray:
    """Points (N, 3) inside the box ``lo <= p <= hi``; ``None``/NaN bounds are open.

    >>> box_mask([[0, 0, 0], [2, 0, 0]], [None, -1, None], [1, None, None]).tolist()
    [True, False]
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    lo = np.array([np.nan if x is None else x for x in lo], dtype=float)
    hi = np.array([np.nan if x is None else x for x in hi], dtype=float)
    ok = np.ones(len(p), dtype=bool)
    for a in range(3):
        if np.isfinite(lo[a]):
            ok &= p[:, a] >= lo[a]
        if np.isfinite(hi[a]):
            ok &= p[:, a] <= hi[a]
    return ok


def kmeans_centres(points, n_clusters: int, *, weights=None, seed: int = 0, n_init: int = 10,
                   what: str = "area"):
    """Weighted k-means (scikit-learn ``KMeans``, Lloyd) of ``points`` (N, d).

    Returns ``(centres (n_clusters, d), labels (N,))``.  Fewer points than
    clusters, or zero clusters, raise :class:`MskError` naming ``what``.

    >>> import numpy as np
    >>> pts = np.r_[np.zeros((5, 2)), np.ones((5, 2)) * 10]
    >>> c, _ = kmeans_centres(pts, 2, seed=0)
    >>> sorted(c[:, 0].round(6).tolist())
    [0.0, 10.0]
    """
    from sklearn.cluster import KMeans
    from threadpoolctl import threadpool_limits

    p = np.asarray(points, dtype=float)
    if n_clusters < 1:
        raise MskError(f"{what}: zero lines asked; a part needs at least one line")
    if len(p) < n_clusters:
        raise MskError(f"{what}: {len(p)} node(s) for {n_clusters} lines; the area is too small "
                       "(check the region, the contact tolerance or grid_spacing_mm)")
    km = KMeans(n_clusters=n_clusters, n_init=n_init, random_state=seed)
    # one OpenMP thread: the same result on any machine, and on small inputs much faster
    # than the default pool (which spins on oversubscribed CI runners)
    with threadpool_limits(limits=1, user_api="openmp"):
        km.fit(p, sample_weight=None if weights is None else np.asarray(weights, dtype=float))
    return np.asarray(km.cluster_centers_, dtype=float), np.asarray(km.labels_)


def attachment_points(nodes: SurfaceNodes, n_lines: int, *, seed: int = 0, n_init: int = 10,
                      what: str = "attachment area") -> np.ndarray:
    """One point per line on the area: area-weighted k-means centroids projected onto it."""
    if len(nodes) == 0:
        raise MskError(f"{what}: the attachment area is empty (no muscle surface within the "
                       "contact tolerance inside the region)")
    centres, _ = kmeans_centres(nodes.points, n_lines, weights=nodes.areas, seed=seed,
                                n_init=n_init, what=what)
    _, on_area = TriangleSoupDistance(nodes.triangles, max_edge_mm=np.inf).query(centres)
    return on_area


def _assignment(cost: np.ndarray) -> np.ndarray:
    """Column per row of the square ``cost`` matrix minimising the total cost."""
    rows, cols = linear_sum_assignment(cost)
    perm = np.empty(len(cost), dtype=int)
    perm[rows] = cols
    return perm


def pair_min_distance(a, b) -> np.ndarray:
    """Permutation ``perm`` with ``a[i] <-> b[perm[i]]`` minimising the total Euclidean distance.

    For points in a plane a minimum-total-length matching has no crossing
    segments, so neighbouring points of ``a`` go to neighbouring points of ``b``.

    >>> pair_min_distance([[0, 0], [1, 0]], [[1, 5], [0, 5]]).tolist()
    [1, 0]
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return _assignment(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))


def assign_tori(origins, insertions, tori) -> np.ndarray:
    """Torus index per line minimising the total path length origin -> torus -> insertion.

    All inputs in one frame, shapes (n, 3).
    """
    o = np.asarray(origins, dtype=float)
    i = np.asarray(insertions, dtype=float)
    t = np.asarray(tori, dtype=float)
    return _assignment(np.linalg.norm(o[:, None] - t[None], axis=2)
                       + np.linalg.norm(t[None] - i[:, None], axis=2))


def order_across(points, *, prefer) -> np.ndarray:
    """Order of ``points`` (n, 3) along their principal axis, oriented towards ``prefer``.

    ``prefer`` is a list of directions tried in turn; the first one not nearly
    perpendicular to the axis (|cos| > 0.3) fixes the sign.  Ties broken by index.
    """
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return np.arange(len(p))
    axis = principal_axis(p)
    for d in prefer:
        c = float(axis @ np.asarray(d, float))
        if abs(c) > 0.3:
            axis = axis if c > 0 else -axis
            break
    else:
        c = float(axis @ np.asarray(prefer[0], float))
        axis = axis if c >= 0 else -axis
    return np.lexsort((np.arange(len(p)), np.round((p - p.mean(axis=0)) @ axis, 9)))
