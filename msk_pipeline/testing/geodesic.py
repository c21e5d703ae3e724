"""Brute-force shortest paths around convex obstacles, to check the closed forms.

Two independent methods, both slow and simple (tests and benchmarks only):

* :func:`graph_shortest_path`: Dijkstra on a graph whose nodes are dense
  surface samples, edges the chords between near neighbours, plus
  visibility edges from the two attachments to every sample they see.
  Error: the zig-zag of the graph (a few tenths of a percent of the wrapped
  part for ~20 000 samples and 40 neighbours), always on the long side for
  the surface part, the chords under the surface on the short side.
* :func:`polyline_shortest_path`: a polyline of ``n`` free points from ``P``
  to ``S`` whose length is minimised by SLSQP subject to every point, and
  the quarter points of every segment, lying outside the obstacle
  (``g(x) >= 0``), and no segment longer than three times the mean (so no
  chord can jump across the obstacle).  The polyline stays outside a convex
  obstacle, so it is never shorter than the true shortest path and is longer
  by about ``L_arc (h kappa)^2 / 12`` (a circumscribed polygon; ``h`` the
  spacing, ``kappa`` the normal curvature).

Obstacles are given as implicit functions (:func:`ellipsoid_implicit`,
:func:`cylinder_implicit`; a sphere is an ellipsoid with equal semi-axes).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree


def ellipsoid_implicit(semi_axes):
    """``g(x) = sum(x^2 / a^2) - 1`` (>= 0 outside) and its gradient, ellipsoid frame."""
    inv = 1.0 / np.asarray(semi_axes, dtype=float) ** 2

    def g(x):
        return (x * x * inv).sum(axis=-1) - 1.0

    def dg(x):
        return 2.0 * x * inv

    return g, dg


def cylinder_implicit(radius: float):
    """``g(x) = (x^2 + y^2) / r^2 - 1`` for the cylinder about local Z."""
    w = np.array([1.0, 1.0, 0.0]) / radius**2

    def g(x):
        return (x * x * w).sum(axis=-1) - 1.0

    def dg(x):
        return 2.0 * x * w

    return g, dg


def ellipsoid_samples(semi_axes, n: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    """Quasi-uniform points (Fibonacci sphere mapped onto the ellipsoid) and outward unit normals."""
    a = np.asarray(semi_axes, dtype=float)
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5**0.5) * i
    rxy = np.sqrt(1.0 - z * z)
    u = np.stack([rxy * np.cos(phi), rxy * np.sin(phi), z], axis=1)
    x = u * a
    nrm = x / a**2
    return x, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def graph_shortest_path(points: np.ndarray, normals: np.ndarray, p, s, *, k: int = 40) -> float:
    """Length of the shortest path ``p -> s`` in a surface-sample graph of a convex obstacle.

    A sample ``x`` is visible from an outside point ``e`` when ``(e - x) . n(x) >= 0``
    (the segment leaves the convex surface outwards).  The chord ``p -> s`` itself
    is not an edge: use this for wraps that are active.
    """
    pts = np.asarray(points, dtype=float)
    nrm = np.asarray(normals, dtype=float)
    n = len(pts)
    tree = cKDTree(pts)
    dist, nb = tree.query(pts, k=k + 1)
    rows = np.repeat(np.arange(n), k)
    cols = nb[:, 1:].ravel()
    w = dist[:, 1:].ravel()
    src, dst = n, n + 1
    extra_r, extra_c, extra_w = [], [], []
    for node, e in ((src, np.asarray(p, float)), (dst, np.asarray(s, float))):
        vis = np.flatnonzero(((e - pts) * nrm).sum(axis=1) >= 0)
        extra_r.append(np.full(vis.size, node))
        extra_c.append(vis)
        extra_w.append(np.linalg.norm(pts[vis] - e, axis=1))
    r = np.concatenate([rows] + extra_r)
    c = np.concatenate([cols] + extra_c)
    ww = np.concatenate([w] + extra_w)
    graph = coo_matrix((np.r_[ww, ww], (np.r_[r, c], np.r_[c, r])), shape=(n + 2, n + 2)).tocsr()
    d = dijkstra(graph, indices=src)
    return float(d[dst])


def polyline_shortest_path(p, s, implicit, *, n: int = 60, x0: np.ndarray | None = None,
                           maxiter: int = 500) -> tuple[float, np.ndarray]:
    """Shortest polyline ``p -> s`` with ``n`` free points kept outside the obstacle (SLSQP).

    Start (unless ``x0`` is given): the chord sampled at ``n`` points, points
    inside pushed out along the implicit function's gradient.  Returns the
    length and the points (n, 3).
    """
    g, dg = implicit
    p = np.asarray(p, dtype=float)
    s = np.asarray(s, dtype=float)
    if x0 is None:
        t = (np.arange(n) + 1.0) / (n + 1.0)
        x0 = p + (s - p) * t[:, None]
        for _ in range(200):                       # push outside by gradient steps
            val = g(x0)
            ins = val < 1e-3
            if not ins.any():
                break
            gr = dg(x0[ins])
            x0[ins] -= ((val[ins] - 1e-3) / (gr * gr).sum(axis=1))[:, None] * gr
    x0 = np.asarray(x0, dtype=float)

    def length(z):
        x = np.vstack([p, z.reshape(-1, 3), s])
        return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum())

    def grad(z):
        x = np.vstack([p, z.reshape(-1, 3), s])
        d = np.diff(x, axis=0)
        u = d / np.linalg.norm(d, axis=1, keepdims=True)
        return (u[:-1] - u[1:]).ravel()

    fracs = np.array([0.25, 0.5, 0.75])                 # points inside each segment kept outside too
    h_max = 3.0 * length(x0.ravel()) / (len(x0) + 1)     # no long chord may jump across the obstacle

    def inner(z):
        x = np.vstack([p, z.reshape(-1, 3), s])
        return x[:-1, None, :] + (x[1:] - x[:-1])[:, None, :] * fracs[:, None]

    def cons(z):
        x = np.vstack([p, z.reshape(-1, 3), s])
        seg = np.linalg.norm(np.diff(x, axis=0), axis=1)
        return np.concatenate([g(z.reshape(-1, 3)), g(inner(z)).ravel(), h_max - seg])

    def cons_jac(z):
        return _constraint_jacobian(z.reshape(-1, 3), p, s, fracs, dg, inner(z))

    res = minimize(length, x0.ravel(), jac=grad, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                   options={"maxiter": maxiter, "ftol": 1e-14})
    return float(res.fun), res.x.reshape(-1, 3)


def _constraint_jacobian(x, p, s, fracs, dg, ins):
    """Jacobian of the constraints of :func:`polyline_shortest_path` at the free points ``x`` (m, 3):
    the implicit function at the points and at ``fracs`` of every segment (``ins``), the segment lengths."""
    m = len(x)
    full = np.vstack([p, x, s])
    J = np.zeros((m, x.size))
    gr = dg(x)
    for j in range(3):
        J[np.arange(m), 3 * np.arange(m) + j] = gr[:, j]
    gi = dg(ins)                                         # (m+1, 3, 3)
    Ji = np.zeros((m + 1, len(fracs), x.size))
    for seg in range(m + 1):
        for fi, f in enumerate(fracs):
            if seg >= 1:                                 # start point = free point seg-1
                Ji[seg, fi, 3 * (seg - 1):3 * seg] += (1 - f) * gi[seg, fi]
            if seg < m:                                  # end point = free point seg
                Ji[seg, fi, 3 * seg:3 * seg + 3] += f * gi[seg, fi]
    d = np.diff(full, axis=0)
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    Js = np.zeros((m + 1, x.size))
    for seg in range(m + 1):
        if seg >= 1:
            Js[seg, 3 * (seg - 1):3 * seg] += u[seg]
        if seg < m:
            Js[seg, 3 * seg:3 * seg + 3] -= u[seg]
    return np.vstack([J, Ji.reshape(-1, x.size), Js])
