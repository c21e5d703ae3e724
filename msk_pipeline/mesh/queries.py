"""Exact mesh queries with few exact calls: largest point-to-surface distances, and inside tests.

The exact distance of a point to a triangle mesh (``trimesh.proximity.closest_point``) costs an
R-tree search and a closest-point test per candidate triangle; the largest distance of many
points (the Hausdorff check of clean-mesh, the deepest point of a path inside a bone) needs it
only for the points that can be the largest.  :func:`one_ring_distance` gives every point an
upper bound of its distance, nearly always equal to it: the exact distance to the triangles
around the mesh vertex nearest to it.  :func:`group_max_distance` then queries exactly only the
points whose bound reaches the largest exact distance found so far in their group, so the
maxima are those of the exact query on every point (the same numbers, not an approximation).

The exact query picks, among two candidate triangles whose squared distances differ by less
than ``trimesh.tol.merge``, the one facing the point; its distance may then exceed the true one
by that much in the square.  The bounds carry that slack, so no point is left out that could be
the largest.

Inside tests (:func:`contains`): a grid over the mesh's box marks every cell that a triangle's
bounding box touches; each connected region of unmarked cells holds no surface, so all its points
are inside or all outside, which two ray tests (``mesh.contains``) of its cells decide.  Only the
points in marked cells (near the surface) or in a region whose two tests disagree are tested
with ``mesh.contains`` themselves.

>>> import numpy as np, trimesh
>>> ball = trimesh.creation.icosphere(3, radius=10.0)
>>> pts = np.array([[0.0, 0, 0], [0, 0, 4], [0, 0, 30], [1, 1, 1]])
>>> exact = trimesh.proximity.closest_point(ball, pts)[1]
>>> best = group_max_distance(ball, pts, np.array([0, 0, 1, 1]), 2,
...                           exact=lambda p: trimesh.proximity.closest_point(ball, p)[1])
>>> bool(best[0] == exact[:2].max()) and bool(best[1] == exact[2:].max())
True
>>> cloud = np.random.default_rng(0).uniform(-12, 12, (2000, 3))
>>> bool((contains(ball, cloud) == ball.contains(cloud)).all())
True
"""

from __future__ import annotations

import hashlib
import io
from collections.abc import Callable

import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial import cKDTree

from msk_pipeline.io.cache import BytesStore

#: points per block of :func:`one_ring_distance` (bounds its memory)
CHUNK = 50_000
#: points asked of the exact query in its first call by :func:`group_max_distance`
FIRST_ASK = 2000
#: most cells of the grid of :func:`contains`
GRID_CELLS = 2_000_000


def _mesh_key(mesh: trimesh.Trimesh) -> bytes:
    return hashlib.blake2b(np.ascontiguousarray(mesh.vertices).tobytes()
                           + np.ascontiguousarray(mesh.faces).tobytes(), digest_size=16).digest()


def cached(mesh: trimesh.Trimesh, name: str, build: Callable):
    """``build(mesh)``, kept on the mesh object for as long as its vertices and faces stay the same."""
    key = _mesh_key(mesh)
    store = mesh.__dict__.setdefault("_msk_queries", {})
    if name not in store or store[name][0] != key:
        store[name] = (key, build(mesh))
    return store[name][1]


def keep_inside_grid(mesh: trimesh.Trimesh, store: BytesStore, code: str) -> bool:
    """Give ``mesh`` the grid of :func:`contains` from ``store`` if it is there, else build it and put
    it there; True when it came from ``store``.  The key: the mesh's vertices and faces, the grid's
    parameters, ``code`` (a key of the code that builds it) and the ray tester that votes."""
    mesh_key = _mesh_key(mesh)
    key = "inside_grid-" + hashlib.sha256(b"".join([
        mesh_key, repr((GRID_CELLS, trimesh.__version__, trimesh.ray.has_embree)).encode(), code.encode()])).hexdigest()
    data = store.get(key)
    if data is not None:
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                grid = (z["origin"], float(z["h"]), z["state"])
        except (OSError, ValueError, KeyError):
            pass                                      # unreadable: built again and replaced
        else:
            mesh.__dict__.setdefault("_msk_queries", {})["inside_grid"] = (mesh_key, grid)
            return True
    origin, h, state = cached(mesh, "inside_grid", _inside_grid)
    buf = io.BytesIO()
    np.savez_compressed(buf, origin=origin, h=np.float64(h), state=state)
    store.put(key, buf.getvalue())
    return False


def used_vertices(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Sorted indices of the vertices that ``faces`` use (``np.unique(faces)``, in linear time).

    >>> used_vertices(np.array([[4, 1, 2], [2, 1, 0]]), 6).tolist()
    [0, 1, 2, 4]
    """
    mask = np.zeros(int(n_vertices), dtype=bool)
    mask[np.asarray(faces).ravel()] = True
    return np.flatnonzero(mask)


def _vertex_tree(mesh: trimesh.Trimesh) -> tuple[cKDTree, np.ndarray]:
    """A KD-tree of the referenced vertices and their indices into ``mesh.vertices``."""
    used = used_vertices(mesh.faces, len(mesh.vertices))
    return cKDTree(np.asarray(mesh.vertices, dtype=float)[used]), used


def one_ring_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Distance of each point to the triangles around its nearest vertex: at least its distance to
    the surface, and equal to it unless the closest triangle does not touch that vertex."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.full(len(points), np.inf)
    if len(points) == 0 or len(mesh.faces) == 0:
        return out
    tree, used = cached(mesh, "vertex_tree", _vertex_tree)
    ring = np.asarray(mesh.vertex_faces)                           # (V, k), padded with -1
    triangles = np.asarray(mesh.triangles, dtype=float)
    for start in range(0, len(points), CHUNK):
        p = points[start:start + CHUNK]
        faces = ring[used[tree.query(p)[1]]]                           # (c, k)
        rows, cols = np.nonzero(faces >= 0)
        close = trimesh.triangles.closest_point(triangles[faces[rows, cols]], p[rows])
        sq = np.full(faces.shape, np.inf)
        sq[rows, cols] = np.einsum("ij,ij->i", close - p[rows], close - p[rows])
        out[start:start + CHUNK] = np.sqrt(sq.min(axis=1))
    return out


def group_max_distance(mesh: trimesh.Trimesh, points: np.ndarray, groups: np.ndarray, n_groups: int, *,
                       exact: Callable[[np.ndarray], np.ndarray], first_ask: int = FIRST_ASK) -> np.ndarray:
    """Per group ``0..n_groups-1``, the largest ``exact(points)`` of its points (-inf: none or all NaN).

    ``exact`` maps (m, 3) points to their distances to ``mesh`` (NaN: not counted), each point's
    answer independent of the others.  It is called only on the points that can hold their
    group's maximum: first those with the largest bounds (about ``first_ask`` points in all, at least
    one a group), then, by growing ranks, those whose bound still exceeds their group's best.  The
    answer does not depend on ``first_ask``, only the number of points and calls of ``exact`` do.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    groups = np.asarray(groups, dtype=np.int64).ravel()
    best = np.full(n_groups, -np.inf)
    if len(points) == 0:
        return best
    bound = np.sqrt(one_ring_distance(mesh, points) ** 2 + trimesh.tol.merge)
    order = np.lexsort((-bound, groups))
    start = np.searchsorted(groups[order], np.arange(n_groups))
    rank = np.empty(len(points), dtype=np.int64)
    rank[order] = np.arange(len(points)) - start[groups[order]]
    done = np.zeros(len(points), dtype=bool)
    k = max(first_ask // n_groups, 1)          # few calls of ``exact``: each has a fixed cost (trimesh's set-up)
    while True:
        open_ = ~done & (bound > best[groups])
        if not open_.any():
            return best
        ask = np.flatnonzero(open_ & (rank < k))
        d = np.asarray(exact(points[ask]), dtype=float)
        ok = np.isfinite(d)
        np.maximum.at(best, groups[ask][ok], d[ok])
        done[ask] = True
        k *= 8


def _inside_grid(mesh: trimesh.Trimesh) -> tuple[np.ndarray, float, np.ndarray]:
    """Origin, cell size and per-cell state (1 inside, 0 outside, -1 test each point) of ``mesh``."""
    tri = np.asarray(mesh.triangles, dtype=float)
    lo, hi = np.asarray(mesh.bounds, dtype=float)
    edge = float(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).mean())
    h = max(0.5 * edge, float(np.prod(hi - lo + 1e-12) / GRID_CELLS) ** (1 / 3), 1e-12)
    origin = lo - h                                   # one unmarked layer of cells all around
    shape = np.floor((hi - origin) / h).astype(np.int64) + 2
    marked = np.zeros(shape, dtype=bool)
    first = np.floor((tri.min(axis=1) - origin) / h - 1e-6).astype(np.int64)   # closed cells touched
    last = np.floor((tri.max(axis=1) - origin) / h + 1e-6).astype(np.int64)
    span = last - first
    for d in np.ndindex(*(int(n) + 1 for n in span.max(axis=0))):
        sel = np.all(span >= d, axis=1)
        i, j, k = (first[sel] + d).T
        marked[i, j, k] = True
    labels, n = ndimage.label(~marked)                # 6-connected regions free of surface
    flat = labels.ravel()
    state = np.full(n + 1, -1, dtype=np.int8)
    if n:
        ids, head = np.unique(flat, return_index=True)
        _, tail = np.unique(flat[::-1], return_index=True)
        free = ids > 0
        cells = np.stack([head[free], len(flat) - 1 - tail[free]], axis=1)   # two cells of each region
        centres = origin + (np.stack(np.unravel_index(cells.ravel(), shape), axis=1) + 0.5) * h
        votes = np.asarray(mesh.contains(centres)).reshape(-1, 2)
        state[ids[free]] = np.where(votes[:, 0] == votes[:, 1], votes[:, 0], -1)
    return origin, h, state[labels]


def contains(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """``mesh.contains(points)``, with the ray test run only near the surface (module docstring);
    points outside the mesh's box are outside.  A mesh that is not watertight bounds no regions:
    every point in its box gets the ray test."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.zeros(len(pts), dtype=bool)
    lo, hi = mesh.bounds
    cand = np.flatnonzero(np.all((pts >= lo) & (pts <= hi), axis=1))
    if cand.size == 0:
        return out
    if not mesh.is_watertight:
        out[cand] = mesh.contains(pts[cand])
        return out
    origin, h, state = cached(mesh, "inside_grid", _inside_grid)
    cell = np.floor((pts[cand] - origin) / h).astype(np.int64)
    cell = np.minimum(np.maximum(cell, 0), np.array(state.shape) - 1)
    known = state[cell[:, 0], cell[:, 1], cell[:, 2]]
    out[cand] = known == 1
    test = cand[known < 0]
    if test.size:
        out[test] = mesh.contains(pts[test])
    return out
