"""Attachment areas, their k-means points and the pairing into lines (thesis Sections 6.3, 8.2.2).

An attachment area is either a footprint mesh or the part of the muscle
surface within a contact tolerance of a bone, inside a box region.  The area is
covered by nodes about ``spacing_mm`` (1 mm) apart, evenly spread over each
triangle and weighted by the area they stand for (the thesis uses the nodes of a
regular 1 mm mesh, Section 8.2.2).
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


@dataclass(frozen=True)
class SurfaceNodes:
    """Nodes of a surface: points (N, 3), the area each stands for (N,), parent triangles (N, 3, 3)."""

    points: np.ndarray
    areas: np.ndarray
    triangles: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, mask) -> "SurfaceNodes":
        mask = np.asarray(mask)
        return SurfaceNodes(self.points[mask], self.areas[mask], self.triangles[mask])

    @property
    def area(self) -> float:
        return float(self.areas.sum())

    @property
    def centroid(self) -> np.ndarray:
        """Area-weighted centroid of the nodes."""
        return np.average(self.points, axis=0, weights=self.areas)


def subdivide_triangles(triangles, max_edge: float) -> np.ndarray:
    """Split triangles (N, 3, 3) at the midpoint of their longest edge until no edge exceeds ``max_edge``.

    Longest-edge bisection keeps the pieces well shaped and, unlike a uniform
    split by the longest edge, does not over-refine slivers; the area is kept
    exactly.  (The pieces need not be conforming: only their centroids and
    areas are used.)

    >>> t = np.array([[[0, 0, 0], [4, 0, 0], [0, 4, 0]]], dtype=float)
    >>> s = subdivide_triangles(t, 1.5)
    >>> bool(np.linalg.norm(s - np.roll(s, 1, axis=1), axis=2).max() <= 1.5), len(s)
    (True, 32)
    """
    tri = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
    if len(tri) == 0 or not np.isfinite(max_edge):
        return tri
    done = []
    while len(tri):
        # edge k joins vertex k and vertex k+1
        edge = np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2)
        longest = edge.max(axis=1)
        ok = longest <= max_edge
        done.append(tri[ok])
        tri, edge = tri[~ok], edge[~ok]
        if not len(tri):
            break
        k = np.argmax(edge, axis=1)
        idx = np.arange(len(tri))
        a = tri[idx, k]
        b = tri[idx, (k + 1) % 3]
        c = tri[idx, (k + 2) % 3]
        m = 0.5 * (a + b)
        tri = np.concatenate([np.stack([a, m, c], axis=1), np.stack([m, b, c], axis=1)])
    return np.concatenate(done)


#: Plastic-number (R2) sequence constants: a deterministic, evenly spread point set in a square.
_PHI2 = 1.32471795724474602596
_R2 = np.array([1.0 / _PHI2, 1.0 / _PHI2 ** 2])


def triangle_nodes(triangles, *, spacing_mm: float = 1.0) -> SurfaceNodes:
    """About one node per ``spacing_mm`` of surface, spread evenly over each triangle.

    A triangle of area A and longest edge e gets ``n = max(ceil(1.155 A / s^2),
    ceil(e / s))`` nodes (the density of a regular triangular lattice of step s,
    and at least one per s along slivers), placed by the R2 low-discrepancy
    sequence mapped uniformly onto the triangle; each carries ``A / n``.  The
    node's parent triangle is kept for projections.

    >>> t = np.array([[[0, 0, 0], [10, 0, 0], [0, 10, 0]]], dtype=float)
    >>> n = triangle_nodes(t, spacing_mm=1.0)
    >>> len(n), round(n.area, 9)
    (58, 50.0)
    """
    tri = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
    if len(tri) == 0:
        return SurfaceNodes(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3, 3)))
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = area > 0
    tri, area = tri[keep], area[keep]
    longest = np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2).max(axis=1)
    s2 = spacing_mm * spacing_mm
    n = np.maximum(np.ceil(1.1547 * area / s2 - 1e-9), np.ceil(longest / spacing_mm - 1e-9))
    n = np.maximum(n, 1).astype(int)
    owner = np.repeat(np.arange(len(tri)), n)
    k = np.arange(len(owner)) - np.repeat(np.cumsum(n) - n, n)
    uv = np.mod(0.5 + (k[:, None] + 1) * _R2, 1.0)
    su = np.sqrt(uv[:, 0])
    w = np.c_[1.0 - su, su * (1.0 - uv[:, 1]), su * uv[:, 1]]
    parent = tri[owner]
    pts = np.einsum("nk,nkd->nd", w, parent)
    return SurfaceNodes(pts, (area / n)[owner], parent)


def surface_nodes(mesh: trimesh.Trimesh, *, spacing_mm: float = 1.0, faces=None) -> SurfaceNodes:
    """Nodes of (the ``faces`` subset of) ``mesh``, about one per ``spacing_mm``, see :func:`triangle_nodes`.

    >>> import trimesh
    >>> n = surface_nodes(trimesh.creation.box((10, 10, 10)), spacing_mm=1.0)
    >>> round(n.area, 6), bool(abs(len(n) - 1.155 * 600) < 60)
    (600.0, True)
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
    def of_mesh(cls, mesh: trimesh.Trimesh, *, max_edge_mm: float = 2.0) -> "TriangleSoupDistance":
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
        cd, _ = self.tree.query(p, k=1)
        inside = cd <= tolerance_mm
        unsure = np.flatnonzero(~inside & (cd - self.reach <= tolerance_mm))
        if len(unsure):
            d, _ = self.query(p[unsure], within=tolerance_mm)
            inside[unsure] = d <= tolerance_mm
        return inside


def contact_nodes(muscle: trimesh.Trimesh, bone: TriangleSoupDistance, *, tolerance_mm: float,
                  spacing_mm: float = 1.0) -> SurfaceNodes:
    """Nodes of the muscle surface within ``tolerance_mm`` of the bone surface.

    Faces of the muscle that may come that close get nodes every ``spacing_mm``
    (:func:`triangle_nodes`); a node counts when it is within the tolerance.
    """
    tri = np.asarray(muscle.triangles)
    cen = tri.mean(axis=1)
    reach = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1)
    cd, _ = bone.tree.query(cen, k=1)     # surface distance >= cd - bone.reach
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
    parents = np.unique(nodes.triangles.reshape(len(nodes), -1), axis=0).reshape(-1, 3, 3)
    _, on_area = TriangleSoupDistance(parents, max_edge_mm=np.inf).query(centres)
    return on_area


def pair_min_distance(a, b) -> np.ndarray:
    """Permutation ``perm`` with ``a[i] <-> b[perm[i]]`` minimising the total Euclidean distance.

    For points in a plane a minimum-total-length matching has no crossing
    segments, so neighbouring points of ``a`` go to neighbouring points of ``b``.

    >>> pair_min_distance([[0, 0], [1, 0]], [[1, 5], [0, 5]]).tolist()
    [1, 0]
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    rows, cols = linear_sum_assignment(cost)
    perm = np.empty(len(a), dtype=int)
    perm[rows] = cols
    return perm


def assign_tori(origins, insertions, tori) -> np.ndarray:
    """Torus index per line minimising the total path length origin -> torus -> insertion.

    All inputs in one frame, shapes (n, 3).
    """
    o = np.asarray(origins, dtype=float)
    i = np.asarray(insertions, dtype=float)
    t = np.asarray(tori, dtype=float)
    cost = (np.linalg.norm(o[:, None] - t[None], axis=2) + np.linalg.norm(t[None] - i[:, None], axis=2))
    rows, cols = linear_sum_assignment(cost)
    perm = np.empty(len(o), dtype=int)
    perm[rows] = cols
    return perm


def order_across(points, *, prefer) -> np.ndarray:
    """Order of ``points`` (n, 3) along their principal axis, oriented towards ``prefer``.

    ``prefer`` is a list of directions tried in turn; the first one not nearly
    perpendicular to the axis (|cos| > 0.3) fixes the sign.  Ties broken by index.
    """
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return np.arange(len(p))
    _, _, vt = np.linalg.svd(p - p.mean(axis=0), full_matrices=False)
    axis = vt[0]
    for d in prefer:
        c = float(axis @ np.asarray(d, float))
        if abs(c) > 0.3:
            axis = axis if c > 0 else -axis
            break
    else:
        c = float(axis @ np.asarray(prefer[0], float))
        axis = axis if c >= 0 else -axis
    return np.lexsort((np.arange(len(p)), np.round((p - p.mean(axis=0)) @ axis, 9)))
