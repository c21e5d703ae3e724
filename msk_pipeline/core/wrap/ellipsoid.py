"""Shortest path over an ellipsoid: a discrete geodesic found by a Riemannian Newton method.

There is no closed form.  The arc is a polyline of ``nodes`` points on the
surface (tangent-plane Newton steps, radial retraction onto the surface),
started from the affine image of the sphere solution, solved coarse to fine;
see :func:`wrap_ellipsoid` and docs/interpretation.md, "Ellipsoid wrap speed".
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg.lapack import dgbsv

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.vectors import cross, norm, perpendicular, unit
from msk_pipeline.core.wrap.base import Wrap, chord_points, finish
from msk_pipeline.core.wrap.sphere import wrap_sphere

#: The coarse level of :func:`_geodesics` has ``(nodes - 1) // COARSE`` segments (at least 4) ...
COARSE = 4
#: ... and is solved to this reduced-gradient tolerance (the fine level then corrects it).
COARSE_TOL = 1e-6
#: An extra start whose nodes all come within ``SNAP`` step limits (0.1 x a quarter of the
#: smallest semi-axis, 0.9 mm on the benchmark's ellipsoid) of the converged main start of its
#: problem is taken as the same geodesic and stopped (distinct geodesics found there lie
#: >= 60 mm apart).
SNAP = 0.1


def _ellipsoid_objective(x: np.ndarray, p: np.ndarray, s: np.ndarray, m: int) -> np.ndarray:
    """F = |x0 - p| + |x_last - s| + sqrt(m sum |dx|^2) for nodes x (A, K, 3)."""
    d = np.diff(x, axis=1)
    e = np.einsum("akc,akc->a", d, d)
    return (np.linalg.norm(x[:, 0] - p, axis=-1) + np.linalg.norm(x[:, -1] - s, axis=-1)
            + np.sqrt(m * e))


def _retract(x: np.ndarray, inv_a2: np.ndarray) -> np.ndarray:
    """Radial projection of points (..., 3) onto the ellipsoid sum(x^2 / a^2) = 1."""
    return x / np.sqrt(_dot(x * x, inv_a2))[..., None]


def wrap_ellipsoid(p: ArrayLike, s: ArrayLike, semi_axes: ArrayLike, *, arc_points: int = 8, nodes: int = 25,
                   tol: float = 1e-11, max_iter: int = 150) -> Wrap:
    """Shortest path from ``p`` to ``s`` (S + (3,), ellipsoid principal frame) over an ellipsoid.

    The wrap is active when the chord enters the ellipsoid (an affine map to
    the unit sphere decides it exactly).  The surface part is a polyline of
    ``nodes`` points on the surface minimising
    ``F = |x_1 - P| + sqrt((K-1) sum |x_{j+1} - x_j|^2) + |x_K - S|``
    (the square-root energy equals the polyline length at equal spacing and
    forces it, so nodes cannot bunch).  Steps: Newton on the tangent planes of
    the nodes with the Lagrange multipliers of ``sum(x^2/a^2) = 1`` in the
    Hessian (block tridiagonal plus rank one: one LAPACK band solve for all
    paths and Sherman-Morrison), radial retraction onto the surface,
    backtracking on ``F``.  The end nodes are held on the tangent ellipses of
    ``P`` and ``S`` (the polar planes ``x . M P = 1``), so the straight parts
    are tangent and ``dL/dP = unit(P - x_1)`` (virtual work) holds up to the
    discretisation (the polar plane moves with ``P``; its multiplier is of
    order ``(arc angle / (K-1))^2``; measured < 2e-5 m on moment arms with 25
    nodes).  Start: the sphere solution of the affine image, mapped back
    (tangent lines map to tangent lines), solved first with a quarter of the
    segments (at least 4) and interpolated (cubic) to ``nodes``; the result is
    the ``nodes``-node solution (the coarse level only shortens the way there).
    Nearly opposite attachments (in the sphere image, > 150 deg apart) have
    competing geodesics: four more starts (on the coarse level; those within
    the coarse discretisation error of the best and distinct from it are
    refined too), the shortest kept, flagged :data:`PathFlag.AMBIGUOUS`; a
    longer geodesic can still be picked there (length jumps < 0.5 mm seen
    over the pole of an ellipsoid centred at the GH centre).  Converged when
    the reduced gradient (dimensionless) is below ``tol`` (``max_iter`` per
    level); else :data:`PathFlag.NOT_CONVERGED`.  The discretisation shortens
    the arc by about ``arc * (arc_angle/(K-1))^2 / 24`` (chords of a curve);
    25 nodes give < 20 um on a 50 mm arc.

    >>> import numpy as np
    >>> w = wrap_ellipsoid(np.array([0.0, 2.0, 0.0]), np.array([0.5, -2.0, 0.0]), np.ones(3), nodes=41)
    >>> ws = wrap_sphere(np.array([0.0, 2.0, 0.0]), np.array([0.5, -2.0, 0.0]), 1.0)
    >>> bool(abs(w.length - ws.length) < 1e-3)
    True
    """
    p = np.asarray(p, dtype=float)
    s = np.asarray(s, dtype=float)
    shape = np.broadcast_shapes(p.shape, s.shape)
    lead = shape[:-1]
    a = np.broadcast_to(np.asarray(semi_axes, dtype=float), shape)
    p, s = np.broadcast_to(p, shape).reshape(-1, 3), np.broadcast_to(s, shape).reshape(-1, 3)
    a = a.reshape(-1, 3)
    # affine image: unit sphere
    sph = wrap_sphere(p / a, s / a, 1.0, arc_points=2)
    active = sph.active.copy()
    flags = sph.flags & ~PathFlag.LIFT_OFF
    # tiny arcs (chord grazing the surface, image arc < 1e-3 rad): straight; the length differs
    # by O(r theta^3) < 1e-10 r, and Newton would fight round-off amplified by (K-1)/G
    tiny = active & (sph.arc < 1e-3)
    active &= ~tiny
    n_all = p.shape[0]
    length = np.linalg.norm(s - p, axis=-1)
    arc = np.zeros(n_all)
    q = np.array(s)
    t = np.array(p)
    arc_pts = chord_points(p, s, arc_points)
    tan_q = np.zeros((n_all, 3))
    tan_t = np.zeros((n_all, 3))
    idx = np.flatnonzero(active)
    if idx.size:
        m = nodes - 1
        x, conv, near = _geodesics(p[idx], s[idx], a[idx], nodes, tol=tol, max_iter=max_iter)
        flags[idx[near]] |= PathFlag.AMBIGUOUS
        d = np.diff(x, axis=1)
        g_len = np.sqrt(m * np.einsum("akc,akc->a", d, d))
        length[idx] = (np.linalg.norm(x[:, 0] - p[idx], axis=-1) + np.linalg.norm(x[:, -1] - s[idx], axis=-1)
                       + g_len)
        arc[idx] = g_len
        q[idx] = x[:, 0]
        t[idx] = x[:, -1]
        tan_q[idx] = -unit(d[:, 0])
        tan_t[idx] = unit(d[:, -1])
        # resample the nodes to arc_points (equal spacing), back on the surface
        arc_pts[idx] = _retract(_resample(x, arc_points), 1.0 / (a[idx, None, :] ** 2))
        flags[idx] |= np.where(conv, 0, PathFlag.NOT_CONVERGED)
    out = finish(p, s, length, arc, q, t, arc_pts, active, flags, tan_q, tan_t)
    return Wrap(**{f.name: getattr(out, f.name).reshape(lead + getattr(out, f.name).shape[1:])
                   for f in fields(Wrap)})


def _resample(x: np.ndarray, k: int, *, cubic: bool = False) -> np.ndarray:
    """Polylines x (A, K, 3) resampled at k equally spaced parameters (A, k, 3).

    Linear, or cubic (Catmull-Rom through the nodes, ends extrapolated linearly).
    """
    n = x.shape[1]
    u = np.linspace(0.0, n - 1.0, k)
    j0 = np.minimum(np.floor(u).astype(int), n - 2)
    t = u - j0
    if not cubic:
        w = np.zeros((k, n))
        w[np.arange(k), j0] = 1.0 - t
        w[np.arange(k), j0 + 1] += t
    else:
        # Catmull-Rom weights of nodes j0-1 .. j0+2; ghost nodes x_-1 = 2 x_0 - x_1, x_n = 2 x_n-1 - x_n-2
        t2, t3 = t * t, t * t * t
        cw = 0.5 * np.stack([-t3 + 2 * t2 - t, 3 * t3 - 5 * t2 + 2, -3 * t3 + 4 * t2 + t, t3 - t2], axis=1)
        w = np.zeros((k, n + 2))
        for i in range(4):
            np.add.at(w, (np.arange(k), j0 + i), cw[:, i])
        w[:, 1] += 2.0 * w[:, 0]
        w[:, 2] -= w[:, 0]
        w[:, n] += 2.0 * w[:, n + 1]
        w[:, n - 1] -= w[:, n + 1]
        w = w[:, 1:n + 1]
    return w @ x


def _starts(pu: np.ndarray, su: np.ndarray, a: np.ndarray, near: np.ndarray,
            k: int) -> tuple[np.ndarray, np.ndarray]:
    """Start polylines of k nodes: the problem of each start (S,) and its nodes (S, k, 3), in order.

    First the sphere solution of every affine image (``pu``, ``su``: unit-sphere images of
    the attachments), then for the problems ``near`` the wraps around unit spheres shifted
    across the P-S line (four directions), mapped back.
    """
    owner = np.arange(len(pu))
    x0 = wrap_sphere(pu, su, 1.0, arc_points=k).arc_points * a[:, None, :]
    if near.size:
        axis_ps = unit(su[near] - pu[near])
        e1 = perpendicular(axis_ps)
        e2 = cross(axis_ps, e1)
        off = np.concatenate([0.35 * e1, -0.35 * e1, 0.35 * e2, -0.35 * e2])
        alt = wrap_sphere(np.tile(pu[near], (4, 1)) - off, np.tile(su[near], (4, 1)) - off, 1.0, arc_points=k)
        ok = alt.active
        own = np.tile(near, 4)[ok]
        owner = np.concatenate([owner, own])
        x0 = np.concatenate([x0, (alt.arc_points[ok] + off[ok][:, None, :]) * a[own][:, None, :]])
    return owner, x0


def _first_best(owner: np.ndarray, f: np.ndarray, n: int) -> np.ndarray:
    """Per problem, the index of its start with the least ``f``; a later one only if shorter by > 1e-15."""
    order = np.argsort(owner, kind="stable")
    own = owner[order]
    first = np.searchsorted(own, np.arange(n))
    rank = np.arange(own.size) - first[own]
    best = order[first]
    for r in range(1, int(rank.max()) + 1 if rank.size else 1):
        cand = order[rank == r]
        better = f[cand] < f[best[owner[cand]]] - 1e-15
        best[owner[cand[better]]] = cand[better]
    return best


def _chord_error(x: np.ndarray) -> np.ndarray:
    """Twice the estimated shortfall of the polylines x (A, K, 3) against the curves they sample.

    A chord ``h`` of a curve of curvature ``kappa`` is short by ``h^3 kappa^2 / 24`` and
    the polyline turns by ``kappa h`` at a node: ``sum h theta^2 / 24``, doubled.
    """
    d = np.diff(x, axis=1)
    h = norm(d)
    u = d / h[..., None]
    theta2 = ((u[:, 1:] - u[:, :-1]) ** 2).sum(-1)
    return (0.5 * (h[:, 1:] + h[:, :-1]) * theta2).sum(-1) / 12.0


def _geodesics(p: np.ndarray, s: np.ndarray, a: np.ndarray, nodes: int, *, tol: float,
               max_iter: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete geodesics of ``nodes`` nodes (A, nodes, 3) of active wraps, converged (A,), near (A,).

    Coarse to fine: every start is first solved with ``(nodes-1)//COARSE`` segments (at
    least 4), where a Newton iteration is cheap (the extra starts after the main ones,
    stopped where they reach the main solution, :data:`SNAP`); per problem the starts
    whose coarse length is within the two chord errors (:func:`_chord_error`) of the best
    and whose nodes differ from it are kept, resampled to ``nodes`` and solved again; the
    least fine length wins (:func:`_first_best`).
    """
    n = p.shape[0]
    pu, su = p / a, s / a
    cosang = (pu * su).sum(-1) / (norm(pu) * norm(su))
    near = cosang < np.cos(np.radians(150.0))
    kc = max(5, (nodes - 1) // COARSE + 1)
    owner, x0 = _starts(pu, su, a, np.flatnonzero(near), min(kc, nodes))
    if kc < nodes:
        xc, cc = _ellipsoid_newton(p, s, a, x0[:n], tol=COARSE_TOL, max_iter=max_iter)
        if owner.size > n:
            alt = owner[n:]
            xa, ca = _ellipsoid_newton(p[alt], s[alt], a[alt], x0[n:], tol=COARSE_TOL, max_iter=max_iter,
                                       ref=np.where(cc[alt, None, None], xc[alt], np.nan))
            xc, cc = np.concatenate([xc, xa]), np.concatenate([cc, ca])
        fc = np.where(cc, _ellipsoid_objective(xc, p[owner], s[owner], kc - 1), np.inf)
        err = _chord_error(xc)
        best = _first_best(owner, fc, n)
        bo = best[owner]
        same = np.abs(xc - xc[bo]).max(axis=(1, 2)) < 1e-6 * a[owner].max(axis=1)
        keep = (np.arange(owner.size) == bo) | ((fc <= fc[bo] + err[bo] + err) & ~same)
        owner, x0 = owner[keep], _resample(xc[keep], nodes, cubic=True)
    x, conv = _ellipsoid_newton(p[owner], s[owner], a[owner], x0, tol=tol, max_iter=max_iter)
    f = np.where(conv, _ellipsoid_objective(x, p[owner], s[owner], nodes - 1), np.inf)
    best = _first_best(owner, f, n)
    return x[best], conv[best], near


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Dot products over the last axis (of length 3); faster than einsum or (u * v).sum(-1) here."""
    return u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1] + u[..., 2] * v[..., 2]


def _spd_solve(h: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Newton step ``x = h^-1 g`` for symmetric (A, N, N), kept a descent direction.

    Where ``x . g <= 0`` (``h`` indefinite, e.g. near a saddle between two
    geodesics) the step uses ``|h|`` (eigenvalues replaced by their absolute
    values, floored), which moves down along negative curvature.  Only those
    few matrices are decomposed (eigh is slow with threaded BLAS).
    """
    x = np.linalg.solve(h, g[..., None])[..., 0]
    bad = ~((x * g).sum(axis=-1) > 0)
    if bad.any():
        w, v = np.linalg.eigh(h[bad])
        aw = np.abs(w)
        aw = np.maximum(aw, 1e-8 * aw.max(axis=1, keepdims=True) + 1e-300)
        coef = np.einsum("anm,an->am", v, g[bad]) / aw
        x[bad] = np.einsum("anm,am->an", v, coef)
    return x


def _retract_end(y: np.ndarray, e: np.ndarray, inv_a2: np.ndarray) -> np.ndarray:
    """Project points y (A, 3) onto the tangent ellipse of the external points e (A, 3).

    For the ellipsoid ``x^T M x = 1`` the tangent points seen from ``e`` lie on the
    polar plane ``x . (M e) = 1``; the section is an ellipse with centre
    ``c = M^-1 w / (w^T M^-1 w)``, ``w = M e``.  ``y`` goes to the plane, then is
    scaled about ``c`` onto the ellipsoid.
    """
    w = e * inv_a2
    yp = y + ((1.0 - (y * w).sum(-1)) / (w * w).sum(-1))[:, None] * w
    minv_w = w / inv_a2
    c = minv_w / (w * minv_w).sum(-1)[:, None]
    d = yp - c
    # (c + t d)^T M (c + t d) = 1 with c^T M d = 0 (d lies in the plane)
    cmc = (c * c * inv_a2).sum(-1)
    dmd = (d * d * inv_a2).sum(-1)
    tt = np.sqrt(np.maximum(1.0 - cmc, 0.0) / np.where(dmd > 0, dmd, 1.0))
    return c + tt[:, None] * d


def _retract_all(x: np.ndarray, p: np.ndarray, s: np.ndarray, inv_a2: np.ndarray) -> np.ndarray:
    out = _retract(x, inv_a2[:, None, :])
    out[:, 0] = _retract_end(x[:, 0], p, inv_a2)
    out[:, -1] = _retract_end(x[:, -1], s, inv_a2)
    return out


class _Blocks:
    """The reduced Hessian ``B - c r r^T`` of :func:`_ellipsoid_newton` for A problems of K nodes.

    ``B`` is block tridiagonal with 2 x 2 blocks: diagonal ``[[d11, d12], [d12, d22]]``
    (A, K) each, upper ``[[u11, u12], [u21, u22]]`` (A, K-1) each (node k to k+1), lower
    the transposes; ``c`` (A,), ``r`` (A, K, 2).
    """

    def __init__(self, d: tuple[np.ndarray, ...], u: tuple[np.ndarray, ...], c: np.ndarray, r: np.ndarray):
        self.d, self.u, self.c, self.r = d, u, c, r

    def banded(self, rhs: np.ndarray) -> tuple[np.ndarray, int]:
        """``B^-1 rhs`` for rhs (nr, A, K, 2): one LAPACK band solve (kl = ku = 3) of all problems."""
        (d11, d12, d22), (u11, u12, u21, u22) = self.d, self.u
        n_prob, k = d11.shape
        n = n_prob * k * 2
        # column (node, dof); rows 3..9 of LAPACK's band storage (rows 0..2: its workspace)
        ab = np.empty((n_prob, k, 2, 10))
        ab[:, :, 0, 3] = 0.0
        ab[:, :, 1, 9] = 0.0
        ab[:, 0, :, 3:6] = 0.0                   # nothing above the first node or below the last
        ab[:, -1, :, 7:10] = 0.0
        ab[:, :, 0, 6] = d11
        ab[:, :, 1, 6] = d22
        ab[:, :, 1, 5] = d12
        ab[:, :, 0, 7] = d12
        ab[:, 1:, 0, 4] = u11
        ab[:, 1:, 1, 3] = u12
        ab[:, 1:, 0, 5] = u21
        ab[:, 1:, 1, 4] = u22
        ab[:, :-1, 0, 8] = u11
        ab[:, :-1, 1, 7] = u21
        ab[:, :-1, 0, 9] = u12
        ab[:, :-1, 1, 8] = u22
        nr = rhs.shape[0]
        _lub, _piv, z, info = dgbsv(3, 3, ab.reshape(n, 10).T, rhs.reshape(nr, n).T,
                                    overwrite_ab=1, overwrite_b=1)
        return z.T.reshape(nr, n_prob, k, 2), int(info)

    def dense(self, sel: np.ndarray) -> np.ndarray:
        """The matrices of problems ``sel`` as dense (len(sel), 2K, 2K)."""
        (d11, d12, d22), (u11, u12, u21, u22) = ((v[sel] for v in t) for t in (self.d, self.u))
        n_prob, k = d11.shape
        rr = self.r[sel].reshape(n_prob, 2 * k)
        h = -self.c[sel, None, None] * rr[:, :, None] * rr[:, None, :]
        h5 = h.reshape(n_prob, k, 2, k, 2)
        i, i0 = np.arange(k), np.arange(k - 1)
        for (ra, cb), v in (((0, 0), d11), ((0, 1), d12), ((1, 0), d12), ((1, 1), d22)):
            h5[:, i, ra, i, cb] += v
        for (ra, cb), v in (((0, 0), u11), ((0, 1), u12), ((1, 0), u21), ((1, 1), u22)):
            h5[:, i0, ra, i0 + 1, cb] += v
            h5[:, i0 + 1, cb, i0, ra] += v
        return h

    def solve(self, g: np.ndarray) -> np.ndarray:
        """Newton step ``x = (B - c r r^T)^-1 g`` (g (A, K, 2)), kept a descent direction.

        Band LU of ``B`` (right-hand sides ``g`` and ``r``) and Sherman-Morrison for
        the rank-one term.  Where the step is not a descent direction (``x . g <= 0``,
        the matrix indefinite) or not finite, the dense matrix is solved by
        :func:`_spd_solve`.
        """
        n_prob = g.shape[0]
        z, info = self.banded(np.stack([g, self.r]))
        gf, rf = g.reshape(n_prob, -1), self.r.reshape(n_prob, -1)
        bg, br = z[0].reshape(n_prob, -1), z[1].reshape(n_prob, -1)
        with np.errstate(all="ignore"):
            coef = self.c * (rf * bg).sum(-1) / (1.0 - self.c * (rf * br).sum(-1))
            x = bg + coef[:, None] * br
            bad = ~((x * gf).sum(-1) > 0) | ~np.isfinite(x).all(axis=-1)
        if info != 0:                             # a zero pivot: LAPACK stopped there, solve all densely
            bad[:] = True
        if bad.any():
            sel = np.flatnonzero(bad)
            x[sel] = _spd_solve(self.dense(sel), gf[sel])
        return x.reshape(g.shape)


def _ellipsoid_newton(p: np.ndarray, s: np.ndarray, a: np.ndarray, x0: np.ndarray, *, tol: float,
                      max_iter: int, ref: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Riemannian Newton for the discrete geodesic; returns nodes (A, K, 3) and converged (A,).

    Interior nodes move on the ellipsoid (2 degrees of freedom each); the end
    nodes move on the tangent ellipses of ``p`` and ``s`` (1 each), so the
    straight parts stay tangent and never cut into the obstacle (with the end
    nodes free on the surface the tangent point would be a degenerate,
    third-order stationary point and Newton could slide into the obstacle).
    Tangent bases: ``t1`` along the path (the end nodes: along their tangent
    ellipse), ``t2 = n x t1`` (zero at the end nodes).
    """
    n_prob, k, _ = x0.shape
    m = k - 1
    inv_a2 = 1.0 / (a * a)                                     # (A, 3), M = diag(inv_a2)
    a_max = a.max(axis=1)
    cap = 0.25 * a.min(axis=1)                                 # steps: at most a quarter of the smallest semi-axis
    lapd = np.full(k, 2.0)                                     # diagonal of the path Laplacian
    lapd[[0, -1]] = 1.0
    x = _retract_all(x0, p, s, inv_a2)
    f = _ellipsoid_objective(x, p, s, m)
    conv = np.zeros(n_prob, dtype=bool)
    live = np.arange(n_prob)
    for _ in range(max_iter):
        if live.size == 0:
            break
        xl, pl, sl, ia = x[live], p[live], s[live], inv_a2[live]
        dd = xl[:, 1:] - xl[:, :-1]
        lx = np.empty_like(xl)                                 # path Laplacian (1, 2, .., 2, 1; -1 beside) @ x
        lx[:, 0] = -dd[:, 0]
        lx[:, 1:-1] = dd[:, :-1] - dd[:, 1:]
        lx[:, -1] = dd[:, -1]
        G = np.maximum(np.sqrt(m * np.einsum("akc,akc->a", dd, dd)), 1e-300)
        cg = m / G
        va, vb = xl[:, 0] - pl, xl[:, -1] - sl
        la, lb = norm(va), norm(vb)
        ua, ub = va / la[:, None], vb / lb[:, None]
        grad = cg[:, None, None] * lx
        grad[:, 0] += ua
        grad[:, -1] += ub
        nrm = xl * ia[:, None, :]                              # gradients of (x^T M x - 1) / 2
        nn2 = _dot(nrm, nrm)
        lam = _dot(grad, nrm) / nn2                            # least-squares multipliers
        nhat = nrm / np.sqrt(nn2)[..., None]
        t1 = np.empty_like(xl)
        t1[:, 1:-1] = dd[:, 1:] + dd[:, :-1]
        t1[:, 1:-1] -= _dot(t1[:, 1:-1], nhat[:, 1:-1])[..., None] * nhat[:, 1:-1]
        for j, e in ((0, pl), (k - 1, sl)):                    # end nodes: surface + polar plane
            w = e * ia
            n_ = nrm[:, j]
            g_ = grad[:, j]
            a11, a12, a22 = (n_ * n_).sum(-1), (n_ * w).sum(-1), (w * w).sum(-1)
            b1, b2 = (g_ * n_).sum(-1), (g_ * w).sum(-1)
            lam[:, j] = (a22 * b1 - a12 * b2) / (a11 * a22 - a12 * a12)
            t1[:, j] = cross(n_, w)
        t1 /= np.sqrt(_dot(t1, t1))[..., None]
        t2 = cross(nhat, t1)
        t2[:, [0, -1]] = 0.0
        rg = np.stack([_dot(t1, grad), _dot(t2, grad)], axis=-1)   # reduced gradient (A, K, 2)
        res = np.abs(rg).reshape(live.size, -1).max(axis=1)
        done = res < tol * (1.0 + a_max[live] / G)            # round-off grows as 1/G
        if done.any():
            conv[live[done]] = True
            keep = ~done
            if not keep.any():
                break
            live = live[keep]
            xl, pl, sl, ia, lx, G, cg = xl[keep], pl[keep], sl[keep], ia[keep], lx[keep], G[keep], cg[keep]
            ua, la, ub, lb, lam, t1, t2, rg = ua[keep], la[keep], ub[keep], lb[keep], lam[keep], t1[keep], \
                t2[keep], rg[keep]
        # reduced Hessian of the Lagrangian: (m/G) lap (x) I - (m^2/G^3) lx lx^T + (I - u u^T)/l on the
        # end nodes - lam M, in the bases (t1, t2); the unused direction of each end node: unit diagonal
        c = cg[:, None]
        w1, w2 = t1 * ia[:, None, :], t2 * ia[:, None, :]
        d11 = c * lapd - lam * _dot(w1, t1)
        d12 = -lam * _dot(w1, t2)
        d22 = c * lapd - lam * _dot(w2, t2)
        d11[:, 0] += (1.0 - _dot(t1[:, 0], ua) ** 2) / la
        d11[:, -1] += (1.0 - _dot(t1[:, -1], ub) ** 2) / lb
        d22[:, [0, -1]] = 1.0
        t1a, t1b, t2a, t2b = t1[:, :-1], t1[:, 1:], t2[:, :-1], t2[:, 1:]
        hess = _Blocks((d11, d12, d22), (-c * _dot(t1a, t1b), -c * _dot(t1a, t2b), -c * _dot(t2a, t1b),
                                        -c * _dot(t2a, t2b)),
                       cg * cg / G, np.stack([_dot(t1, lx), _dot(t2, lx)], axis=-1))
        step = hess.solve(rg)
        dx = -(t1 * step[..., :1] + t2 * step[..., 1:])
        big = np.abs(dx).max(axis=(1, 2)) / cap[live]
        dx = dx / np.maximum(big, 1.0)[:, None, None]
        f_old = f[live]
        f_ok = f_old * (1.0 + 1e-14)                           # decrease, or no increase beyond round-off
        trial = _retract_all(xl + dx, pl, sl, ia)             # the full step first, for all
        f_new = _ellipsoid_objective(trial, pl, sl, m)
        accepted = f_new < f_ok
        x_new = np.where(accepted[:, None, None], trial, xl)
        f_new = np.where(accepted, f_new, f_old)
        todo = np.flatnonzero(~accepted)
        if todo.size:                                          # then 29 halvings at once, first decrease
            alphas = 0.5 ** np.arange(1, 30)
            nt, na = todo.size, alphas.size
            rep = np.repeat(todo, na)
            trial = _retract_all(xl[rep] + np.tile(alphas, nt)[:, None, None] * dx[rep], pl[rep], sl[rep], ia[rep])
            ft = _ellipsoid_objective(trial, pl[rep], sl[rep], m).reshape(nt, na)
            okm = ft < f_ok[todo][:, None]
            hit = okm.any(axis=1)
            first = np.argmax(okm, axis=1)
            if hit.any():
                rows = np.flatnonzero(hit) * na + first[hit]
                x_new[todo[hit]] = trial[rows]
                f_new[todo[hit]] = ft.reshape(-1)[rows]
                accepted[todo[hit]] = True
        x[live] = x_new
        f[live] = f_new
        # no decrease possible at machine precision (tiny arcs: the energy term amplifies
        # round-off by (K-1)/G): stop; converged if the residual is small
        stuck = ~accepted
        if stuck.any():
            conv[live[stuck]] = np.abs(rg[stuck]).reshape(int(stuck.sum()), -1).max(axis=1) < 1e-6
            live = live[accepted]
        if ref is not None:                                    # in the basin of a known solution: take it
            hit = np.abs(x[live] - ref[live]).max(axis=(1, 2)) < SNAP * cap[live]
            x[live[hit]] = ref[live[hit]]
            conv[live[hit]] = True
            live = live[~hit]
    return x, conv
