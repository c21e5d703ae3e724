"""Shortest path over an ellipsoid: a discrete geodesic found by a Riemannian Newton method.

There is no closed form.  The arc is a polyline of ``nodes`` points on the
surface (tangent-plane Newton steps, radial retraction onto the surface),
started from the affine image of the sphere solution; see :func:`wrap_ellipsoid`.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
from numpy.typing import ArrayLike

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.vectors import cross, norm, perpendicular, unit
from msk_pipeline.core.wrap.base import Wrap, chord_points, finish
from msk_pipeline.core.wrap.sphere import wrap_sphere


def _ellipsoid_objective(x: np.ndarray, p: np.ndarray, s: np.ndarray, m: int) -> np.ndarray:
    """F = |x0 - p| + |x_last - s| + sqrt(m sum |dx|^2) for nodes x (A, K, 3)."""
    d = np.diff(x, axis=1)
    e = np.einsum("akc,akc->a", d, d)
    return (np.linalg.norm(x[:, 0] - p, axis=-1) + np.linalg.norm(x[:, -1] - s, axis=-1)
            + np.sqrt(m * e))


def _retract(x: np.ndarray, inv_a2: np.ndarray) -> np.ndarray:
    """Radial projection of points (..., 3) onto the ellipsoid sum(x^2 / a^2) = 1."""
    qv = np.einsum("...c,...c->...", x * x, inv_a2)
    return x / np.sqrt(qv)[..., None]


def wrap_ellipsoid(p: ArrayLike, s: ArrayLike, semi_axes: ArrayLike, *, arc_points: int = 8, nodes: int = 25,
                   tol: float = 1e-11, max_iter: int = 150) -> Wrap:
    """Shortest path from ``p`` to ``s`` (S + (3,), ellipsoid principal frame) over an ellipsoid.

    The wrap is active when the chord enters the ellipsoid (an affine map to
    the unit sphere decides it exactly).  The surface part is a polyline of
    ``nodes`` points on the surface minimising
    ``F = |x_1 - P| + sqrt((K-1) sum |x_{j+1} - x_j|^2) + |x_K - S|``
    (the square-root energy equals the polyline length at equal spacing and
    forces it, so nodes cannot bunch).  Start: the sphere solution of the
    affine image, mapped back (tangent lines map to tangent lines).  Steps:
    Newton on the tangent planes of the nodes with the Lagrange multipliers
    of ``sum(x^2/a^2) = 1`` in the Hessian, radial retraction onto the
    surface, backtracking on ``F``.  The end nodes are held on the tangent
    ellipses of ``P`` and ``S`` (the polar planes ``x . M P = 1``), so the
    straight parts are tangent and ``dL/dP = unit(P - x_1)`` (virtual work)
    holds up to the discretisation (the polar plane moves with ``P``; its
    multiplier is of order ``(arc angle / (K-1))^2``; measured < 2e-5 m on moment
    arms with 25 nodes).  Nearly opposite attachments (in the sphere image,
    > 150 deg apart) have competing geodesics: four more starts, the shortest
    kept, flagged :data:`PathFlag.AMBIGUOUS`; a longer geodesic can still be picked
    there (length jumps < 0.5 mm seen over the pole of an ellipsoid centred at the
    GH centre).  Converged when the reduced gradient
    (dimensionless) is below ``tol``; else :data:`PathFlag.NOT_CONVERGED`.  The
    discretisation shortens the arc by about ``arc * (arc_angle/(K-1))^2 / 24``
    (chords of a curve); 25 nodes give < 20 um on a 50 mm arc.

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
    sph = wrap_sphere(p / a, s / a, 1.0, arc_points=nodes)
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
        x, conv = _ellipsoid_newton(p[idx], s[idx], a[idx], sph.arc_points[idx] * a[idx, None, :],
                                    tol=tol, max_iter=max_iter)
        # attachments nearly opposite (in the sphere image): several geodesics compete; start
        # also from the wraps around unit spheres shifted across the P-S line, keep the shortest
        pu, su = p[idx] / a[idx], s[idx] / a[idx]
        cosang = (pu * su).sum(-1) / (norm(pu) * norm(su))
        near = np.flatnonzero(cosang < np.cos(np.radians(150.0)))
        if near.size:
            f_best = _ellipsoid_objective(x[near], p[idx][near], s[idx][near], m)
            f_best = np.where(conv[near], f_best, np.inf)
            axis_ps = unit(su[near] - pu[near])
            e1 = perpendicular(axis_ps)
            e2 = cross(axis_ps, e1)
            # the four starts in one batch (one Newton run), compared in order afterwards
            starts = []
            for off in (0.35 * e1, -0.35 * e1, 0.35 * e2, -0.35 * e2):
                alt = wrap_sphere(pu[near] - off, su[near] - off, 1.0, arc_points=nodes)
                ok = alt.active
                if ok.any():
                    sel = near[ok]
                    starts.append((ok, sel, (alt.arc_points[ok] + off[ok][:, None, :]) * a[idx][sel][:, None, :]))
            if starts:
                sel_all = np.concatenate([st[1] for st in starts])
                xs, cs = _ellipsoid_newton(p[idx][sel_all], s[idx][sel_all], a[idx][sel_all],
                                           np.concatenate([st[2] for st in starts]), tol=tol, max_iter=max_iter)
                fs = np.where(cs, _ellipsoid_objective(xs, p[idx][sel_all], s[idx][sel_all], m), np.inf)
                pos = 0
                for ok, sel, _x0 in starts:
                    xk, fk = xs[pos:pos + sel.size], fs[pos:pos + sel.size]
                    pos += sel.size
                    better = fk < f_best[ok] - 1e-15
                    if better.any():
                        x[sel[better]] = xk[better]
                        conv[sel[better]] = True
                        tmp = f_best[ok]
                        tmp[better] = fk[better]
                        f_best[ok] = tmp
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
        u = np.linspace(0.0, nodes - 1.0, arc_points)
        j0 = np.minimum(np.floor(u).astype(int), nodes - 2)
        w = (u - j0)[:, None]
        res = x[:, j0] * (1 - w) + x[:, j0 + 1] * w
        arc_pts[idx] = _retract(res, 1.0 / (a[idx, None, :] ** 2))
        flags[idx] |= np.where(conv, 0, PathFlag.NOT_CONVERGED)
    out = finish(p, s, length, arc, q, t, arc_pts, active, flags, tan_q, tan_t)
    return Wrap(**{f.name: getattr(out, f.name).reshape(lead + getattr(out, f.name).shape[1:])
                   for f in fields(Wrap)})


def _tangent_basis(nrm: np.ndarray) -> np.ndarray:
    """(..., 3, 2) orthonormal tangent vectors for unit normals (..., 3)."""
    t1 = perpendicular(nrm)
    t2 = np.cross(nrm, t1)
    return np.stack([t1, t2], axis=-1)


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


def _reduced_hessian(tb: np.ndarray, lx: np.ndarray, G: np.ndarray, ua: np.ndarray, la: np.ndarray,
                     ub: np.ndarray, lb: np.ndarray, lam: np.ndarray, ia: np.ndarray,
                     m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hessian of the Lagrangian in the tangent bases ``tb`` (A, K, 3, 2), in blocks.

    ``H = (m/G) lap (x) I (lap: the path Laplacian) - (m^2/G^3) lx lx^T + (I - u u^T)/l`` on the end nodes
    ``- 2 lam_k diag(1/a^2)`` on the diagonal.  The Laplacian is tridiagonal, so
    the reduced Hessian is ``B - c r r^T``: ``B`` block tridiagonal with 2 x 2
    blocks (diagonal ``d`` (A, K, 2, 2), upper ``u`` (A, K-1, 2, 2), lower ``u^T``)
    and a rank-one term, ``c = m^2/G^3`` (A,), ``r`` (A, K, 2).  The unused
    direction of each end node gets a unit diagonal.
    """
    r = (tb * lx[..., None]).sum(axis=-2)                     # (A, K, 2)
    c_m = (m / G)[:, None, None, None]
    k = tb.shape[1]
    lapd = np.full(k, 2.0)
    lapd[0] = lapd[-1] = 1.0
    tbt = np.swapaxes(tb, 2, 3)
    ttb = tbt @ tb
    tmt = tbt @ (tb * ia[:, None, :, None])
    d = c_m * lapd[None, :, None, None] * ttb - 2.0 * lam[:, :, None, None] * tmt
    ta = (tb[:, 0] * ua[..., None]).sum(axis=-2)
    d[:, 0] += (ttb[:, 0] - ta[:, :, None] * ta[:, None, :]) / la[:, None, None]
    tbb = (tb[:, -1] * ub[..., None]).sum(axis=-2)
    d[:, -1] += (ttb[:, -1] - tbb[:, :, None] * tbb[:, None, :]) / lb[:, None, None]
    d[:, 0, 1, 1] = 1.0
    d[:, -1, 1, 1] = 1.0
    d = 0.5 * (d + np.swapaxes(d, 2, 3))
    u = -c_m * tbt[:, :-1] @ tb[:, 1:]
    return d, u, m * m / G**3, r


def _dense(d: np.ndarray, u: np.ndarray, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The reduced Hessian of :func:`_reduced_hessian` as a dense (A, 2K, 2K) matrix."""
    n_prob, k = d.shape[:2]
    h = -c[:, None, None, None, None] * (r[:, :, :, None, None] * r[:, None, None, :, :])
    diag = np.arange(k)
    i0 = np.arange(k - 1)
    h[:, diag, :, diag, :] += np.moveaxis(d, 1, 0)
    h[:, i0, :, i0 + 1, :] += np.moveaxis(u, 1, 0)
    h[:, i0 + 1, :, i0, :] += np.moveaxis(np.swapaxes(u, 2, 3), 1, 0)
    return h.reshape(n_prob, 2 * k, 2 * k)


def _inv2(m2: np.ndarray) -> np.ndarray:
    """Inverses of 2 x 2 matrices (..., 2, 2)."""
    det = m2[..., 0, 0] * m2[..., 1, 1] - m2[..., 0, 1] * m2[..., 1, 0]
    out = np.empty_like(m2)
    out[..., 0, 0] = m2[..., 1, 1]
    out[..., 1, 1] = m2[..., 0, 0]
    out[..., 0, 1] = -m2[..., 0, 1]
    out[..., 1, 0] = -m2[..., 1, 0]
    return out / det[..., None, None]


def _structured_solve(d: np.ndarray, u: np.ndarray, c: np.ndarray, r: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Newton step ``x = (B - c r r^T)^-1 g`` (g (A, K, 2)), kept a descent direction.

    Block-tridiagonal elimination of ``B`` (Thomas algorithm on 2 x 2 blocks,
    right-hand sides ``g`` and ``r``) and Sherman-Morrison for the rank-one
    term.  Where the step is not a descent direction (``x . g <= 0``, ``h``
    indefinite) or not finite, the dense matrix is rebuilt and solved by
    :func:`_spd_solve`.
    """
    n_prob, k = d.shape[:2]
    rhs = np.stack([g, r], axis=-1)                            # (A, K, 2, 2)
    ut = np.swapaxes(u, 2, 3)
    dinv = np.empty_like(d)
    y = np.empty_like(rhs)
    with np.errstate(all="ignore"):
        dinv[:, 0] = _inv2(d[:, 0])
        y[:, 0] = rhs[:, 0]
        for i in range(1, k):
            lo = ut[:, i - 1] @ dinv[:, i - 1]
            dinv[:, i] = _inv2(d[:, i] - lo @ u[:, i - 1])
            y[:, i] = rhs[:, i] - lo @ y[:, i - 1]
        z = np.empty_like(rhs)
        z[:, -1] = dinv[:, -1] @ y[:, -1]
        for i in range(k - 2, -1, -1):
            z[:, i] = dinv[:, i] @ (y[:, i] - u[:, i] @ z[:, i + 1])
        bg, br = z[..., 0].reshape(n_prob, -1), z[..., 1].reshape(n_prob, -1)
        rf, gf = r.reshape(n_prob, -1), g.reshape(n_prob, -1)
        coef = c * (rf * bg).sum(-1) / (1.0 - c * (rf * br).sum(-1))
        x = bg + coef[:, None] * br
        bad = ~((x * gf).sum(-1) > 0) | ~np.isfinite(x).all(axis=-1)
    if bad.any():
        x[bad] = _spd_solve(_dense(d[bad], u[bad], c[bad], r[bad]), gf[bad])
    return x.reshape(n_prob, k, 2)


def _ellipsoid_newton(p: np.ndarray, s: np.ndarray, a: np.ndarray, x0: np.ndarray, *, tol: float,
                      max_iter: int) -> tuple[np.ndarray, np.ndarray]:
    """Riemannian Newton for the discrete geodesic; returns nodes (A, K, 3) and converged (A,).

    Interior nodes move on the ellipsoid (2 degrees of freedom each); the end
    nodes move on the tangent ellipses of ``p`` and ``s`` (1 each), so the
    straight parts stay tangent and never cut into the obstacle (with the end
    nodes free on the surface the tangent point would be a degenerate,
    third-order stationary point and Newton could slide into the obstacle).
    """
    n_prob, k, _ = x0.shape
    m = k - 1
    inv_a2 = 1.0 / (a * a)                                     # (A, 3), M = diag(inv_a2)
    x = _retract_all(x0, p, s, inv_a2)
    f = _ellipsoid_objective(x, p, s, m)
    conv = np.zeros(n_prob, dtype=bool)
    gave_up = np.zeros(n_prob, dtype=bool)
    for _ in range(max_iter):
        live = np.flatnonzero(~conv & ~gave_up)
        if live.size == 0:
            break
        xl, pl, sl, ia = x[live], p[live], s[live], inv_a2[live]
        A = live.size
        dd = np.diff(xl, axis=1)
        lx = np.zeros_like(xl)                                 # path Laplacian (1, 2, .., 2, 1; -1 beside) @ x
        lx[:, :-1] -= dd
        lx[:, 1:] += dd
        G = np.maximum(np.sqrt(m * np.einsum("akc,akc->a", dd, dd)), 1e-300)
        va = xl[:, 0] - pl
        la = norm(va)
        ua = va / la[:, None]
        vb = xl[:, -1] - sl
        lb = norm(vb)
        ub = vb / lb[:, None]
        grad = (m / G)[:, None, None] * lx
        grad[:, 0] += ua
        grad[:, -1] += ub
        nrm = 2.0 * xl * ia[:, None, :]                        # gradients of the surface constraint
        nn2 = (nrm * nrm).sum(-1)
        lam = (grad * nrm).sum(-1) / nn2                       # least-squares multipliers
        nhat = nrm / np.sqrt(nn2)[..., None]
        tb = _tangent_basis(nhat)                              # (A, K, 3, 2)
        for j, e in ((0, pl), (k - 1, sl)):                    # end nodes: surface + polar plane
            w = e * ia
            n_ = nrm[:, j]
            g_ = grad[:, j]
            a11, a12, a22 = (n_ * n_).sum(-1), (n_ * w).sum(-1), (w * w).sum(-1)
            b1, b2 = (g_ * n_).sum(-1), (g_ * w).sum(-1)
            det = a11 * a22 - a12 * a12
            lam[:, j] = (a22 * b1 - a12 * b2) / det
            tb[:, j, :, 0] = unit(cross(n_, w))
            tb[:, j, :, 1] = 0.0
        rg = (tb * grad[..., None]).sum(axis=-2)              # reduced gradient (A, K, 2)
        res = np.abs(rg).reshape(A, -1).max(axis=1)
        done = res < tol * (1.0 + (1.0 / np.sqrt(ia)).max(axis=1) / G)   # round-off grows as 1/G
        conv[live[done]] = True
        keep = ~done
        if not keep.any():
            break
        live = live[keep]
        xl, pl, sl, ia, A = xl[keep], pl[keep], sl[keep], ia[keep], int(keep.sum())
        lx, G, ua, la, ub, lb = lx[keep], G[keep], ua[keep], la[keep], ub[keep], lb[keep]
        lam, tb, rg = lam[keep], tb[keep], rg[keep]
        step = -_structured_solve(*_reduced_hessian(tb, lx, G, ua, la, ub, lb, lam, ia, m), rg)
        dx = (tb * step[:, :, None, :]).sum(axis=-1)
        # limit steps to a fraction of the ellipsoid's smallest semi-axis
        big = np.abs(dx).max(axis=(1, 2)) / (0.25 * (1.0 / np.sqrt(ia)).min(axis=1))
        dx = dx / np.maximum(big, 1.0)[:, None, None]
        f_old = f[live]
        alpha = 1.0
        accepted = np.zeros(A, dtype=bool)
        x_new = xl.copy()
        f_new = f_old.copy()
        todo = np.arange(A)
        for _bt in range(2):                                   # only the not yet accepted problems
            trial = _retract_all(xl[todo] + alpha * dx[todo], pl[todo], sl[todo], ia[todo])
            ft = _ellipsoid_objective(trial, pl[todo], sl[todo], m)
            ok = ft < f_old[todo]
            x_new[todo[ok]] = trial[ok]
            f_new[todo[ok]] = ft[ok]
            accepted[todo[ok]] = True
            todo = todo[~ok]
            if todo.size == 0:
                break
            alpha *= 0.5
        if todo.size:                                          # the other 28 halvings at once, first decrease
            alphas = alpha * 0.5 ** np.arange(28)
            nt, na = todo.size, alphas.size
            rep = np.repeat(todo, na)
            trial = _retract_all(xl[rep] + np.tile(alphas, nt)[:, None, None] * dx[rep], pl[rep], sl[rep], ia[rep])
            ft = _ellipsoid_objective(trial, pl[rep], sl[rep], m).reshape(nt, na)
            okm = ft < f_old[todo][:, None]
            hit = okm.any(axis=1)
            first = np.argmax(okm, axis=1)
            if hit.any():
                rows = np.flatnonzero(hit) * na + first[hit]
                x_new[todo[hit]] = trial[rows]
                f_new[todo[hit]] = ft.reshape(-1)[rows]
                accepted[todo[hit]] = True
        # no decrease possible at machine precision (tiny arcs: the energy term amplifies
        # round-off by (K-1)/G): stop; converged if the residual is small
        stuck = ~accepted
        if stuck.any():
            conv[live[stuck]] = np.abs(rg[stuck]).reshape(int(stuck.sum()), -1).max(axis=1) < 1e-6
            gave_up[live[stuck]] = True
        x[live] = x_new
        f[live] = f_new
    return x, conv

