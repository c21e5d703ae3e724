"""Compiled kernel of :func:`msk_pipeline.core.optimisation._interior_point` (numba, extra ``fast``).

The same primal-dual interior point, on blocks of :data:`BLOCK` frames side by side (the loops
over a block's frames innermost, so that they vectorise), with every sum of a frame taken in
the numpy path's order (lines one by one, moment components one by one), so that each frame's
arithmetic is the numpy path's operation for operation and the results are the same
bits (tests/test_optimisation_backends.py).  Both write the Mehrotra centring ``(mu_aff / mu)^3``
as two products.  A general power ``x ** e`` would not match: numpy evaluates it with its own
vectorised routine, the kernel with the C library's ``pow``, and they differ in the last bit;
so the caller passes only cost exponents whose derivatives need products and ``sqrt``
(``optimisation.KERNEL_EXPONENTS``), where :func:`_power` takes numpy's exact special cases.
Importing this module compiles nothing; the first call compiles (or loads the cache in
``__pycache__``).  ``error_model="numpy"``: a division by zero gives inf or NaN, as in numpy,
instead of raising.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def _min(a: float, b: float) -> float:
    """``np.minimum``: NaN if either is NaN."""
    return a if (a < b or a != a) else b


@njit(cache=True, error_model="numpy", inline="always")
def _max(a: float, b: float) -> float:
    """``np.maximum``: NaN if either is NaN."""
    return a if (a > b or a != a) else b


@njit(cache=True, error_model="numpy", inline="always")
def _power(x: float, e: float) -> float:
    """``x ** e`` as numpy evaluates an array to a scalar power (its exact special cases)."""
    if e == 2.0:
        return x * x
    if e == 0.5:
        return math.sqrt(x)
    if e == 1.0:
        return x
    if e == -1.0:
        return 1.0 / x
    if e == 0.0:
        return 1.0
    return math.pow(x, e)


#: Frames solved side by side: the loops over a block's frames are innermost and vectorise (each
#: frame's arithmetic stays its own, in the same order), hiding the latency of the sums over lines.
BLOCK = 16


@njit(cache=True, error_model="numpy")
def _derivatives(v: np.ndarray, p: float, d1: np.ndarray, d2: np.ndarray) -> None:
    """First and second derivative of x^p (x = v[0]) into d1, d2 (``optimisation._cost_derivatives``)."""
    n, W = d1.shape
    for i in range(n):
        for w in range(W):
            xi = v[0, i, w]
            if p == 2.0:
                d1[i, w] = 2.0 * xi
                d2[i, w] = 2.0
            elif p == 3.0:
                d1[i, w] = 3.0 * xi * xi
                d2[i, w] = 6.0 * xi
            else:
                xp2 = _power(xi, p - 2.0)
                d1[i, w] = p * xi * xp2
                d2[i, w] = (p * (p - 1.0)) * xp2


@njit(cache=True, error_model="numpy")
def _residuals(Bk: np.ndarray, b: np.ndarray, v: np.ndarray, z: np.ndarray, lam: np.ndarray, d1: np.ndarray,
               inv2w: float, r_d: np.ndarray, r_p: np.ndarray, rd_max: np.ndarray, rp_max: np.ndarray,
               mu: np.ndarray, zmax: np.ndarray) -> None:
    """Dual and primal residuals into r_d, r_p; max |r_d|, max |r_p|, sum v z and max z per frame."""
    k, n, W = Bk.shape
    for i in range(n):
        for w in range(W):
            acc = Bk[0, i, w] * lam[0, w]
            for j in range(1, k):
                acc = acc + Bk[j, i, w] * lam[j, w]
            r_d[i, w] = d1[i, w] - acc - z[0, i, w] + z[1, i, w]
            rd_max[w] = _max(rd_max[w], abs(r_d[i, w])) if i else abs(r_d[i, w])
    for j in range(k):
        for w in range(W):
            r_p[j, w] = Bk[j, 0, w] * v[0, 0, w]
        for i in range(1, n):
            for w in range(W):
                r_p[j, w] = r_p[j, w] + Bk[j, i, w] * v[0, i, w]
        for w in range(W):
            r_p[j, w] = b[j, w] - r_p[j, w] - inv2w * lam[j, w]
            rp_max[w] = _max(rp_max[w], abs(r_p[j, w])) if j else abs(r_p[j, w])
    for w in range(W):
        mu[w] = v[0, 0, w] * z[0, 0, w]
        zmax[w] = z[0, 0, w]
    for s in range(2):
        for i in range(n):
            for w in range(W):
                if s or i:
                    mu[w] = mu[w] + v[s, i, w] * z[s, i, w]
                zmax[w] = _max(zmax[w], z[s, i, w])


@njit(cache=True, error_model="numpy")
def _factorise(Bk: np.ndarray, v: np.ndarray, z: np.ndarray, d2: np.ndarray, inv2w: float, zv: np.ndarray,
               Dinv: np.ndarray, BD: np.ndarray, S: np.ndarray, chol: np.ndarray) -> None:
    """zv, Dinv, BD and the Cholesky factors of the Schur complement (``optimisation._schur``,
    ``_cholesky_solver``) into chol: 1 / S for k = 1, else (i00, l10, l20, i11, l21, i22)."""
    k, n, W = Bk.shape
    for s in range(2):
        for i in range(n):
            for w in range(W):
                zv[s, i, w] = z[s, i, w] / v[s, i, w]
    for i in range(n):
        for w in range(W):
            Dinv[i, w] = 1.0 / (d2[i, w] + zv[0, i, w] + zv[1, i, w])
        for j in range(k):
            for w in range(W):
                BD[j, i, w] = Bk[j, i, w] * Dinv[i, w]
    for a in range(k):
        for c in range(a, k):
            for w in range(W):
                S[a, c, w] = BD[a, 0, w] * Bk[c, 0, w]
            for i in range(1, n):
                for w in range(W):
                    S[a, c, w] = S[a, c, w] + BD[a, i, w] * Bk[c, i, w]
            for w in range(W):
                S[c, a, w] = S[a, c, w]
    _cholesky(S, k, inv2w, chol)


@njit(cache=True, error_model="numpy")
def _cholesky(S: np.ndarray, k: int, inv2w: float, chol: np.ndarray) -> None:
    """The floor on the diagonal of each frame's k x k system S and its Cholesky factors into chol."""
    W = S.shape[2]
    for w in range(W):
        smax = abs(S[0, 0, w])
        for a in range(1, k):
            smax = _max(smax, abs(S[a, a, w]))
        floor = 1e-13 * smax + inv2w
        for a in range(k):
            S[a, a, w] = S[a, a, w] + floor
        if k == 1:
            chol[0, w] = 1.0 / S[0, 0, w]
            continue
        l00 = math.sqrt(S[0, 0, w])
        i00 = 1.0 / l00
        l10 = S[1, 0, w] * i00
        l20 = S[2, 0, w] * i00
        l11 = math.sqrt(_max(S[1, 1, w] - l10 * l10, 1e-300))
        i11 = 1.0 / l11
        l21 = (S[2, 1, w] - l20 * l10) * i11
        i22 = 1.0 / math.sqrt(_max(S[2, 2, w] - l20 * l20 - l21 * l21, 1e-300))
        chol[0, w], chol[1, w], chol[2, w], chol[3, w], chol[4, w], chol[5, w] = i00, l10, l20, i11, l21, i22


@njit(cache=True, error_model="numpy")
def _direction(v: np.ndarray, z: np.ndarray, zv: np.ndarray, r_d: np.ndarray, r_p: np.ndarray, Bk: np.ndarray,
               BD: np.ndarray, Dinv: np.ndarray, chol: np.ndarray, target: np.ndarray,
               dv: np.ndarray, dlam: np.ndarray, dz: np.ndarray, g: np.ndarray, rhs: np.ndarray) -> None:
    """(dv, dlam, dz) towards the complementarity ``target`` (``optimisation._Newton.direction``)."""
    k, n, W = Bk.shape
    for s in range(2):
        for i in range(n):
            for w in range(W):
                dz[s, i, w] = target[s, i, w] / v[s, i, w] - z[s, i, w]        # w, turned into dz below
    for i in range(n):
        for w in range(W):
            g[i, w] = dz[0, i, w] - dz[1, i, w] - r_d[i, w]
    for j in range(k):
        for w in range(W):
            rhs[j, w] = BD[j, 0, w] * g[0, w]
        for i in range(1, n):
            for w in range(W):
                rhs[j, w] = rhs[j, w] + BD[j, i, w] * g[i, w]
        for w in range(W):
            rhs[j, w] = r_p[j, w] - rhs[j, w]
    _solve(chol, rhs, dlam)
    for i in range(n):
        for w in range(W):
            acc = Bk[0, i, w] * dlam[0, w]
            for j in range(1, k):
                acc = acc + Bk[j, i, w] * dlam[j, w]
            dx = (g[i, w] + acc) * Dinv[i, w]
            dv[0, i, w] = dx
            dv[1, i, w] = -dx
            dz[0, i, w] = dz[0, i, w] - zv[0, i, w] * dx
            dz[1, i, w] = dz[1, i, w] - zv[1, i, w] * -dx


@njit(cache=True, error_model="numpy")
def _solve(chol: np.ndarray, rhs: np.ndarray, dlam: np.ndarray) -> None:
    """dlam = S^-1 rhs per frame by the factors of :func:`_cholesky` (forward and back substitution)."""
    k, W = rhs.shape
    for w in range(W):
        if k == 1:
            dlam[0, w] = rhs[0, w] * chol[0, w]
            continue
        i00, l10, l20, i11, l21, i22 = chol[0, w], chol[1, w], chol[2, w], chol[3, w], chol[4, w], chol[5, w]
        y0 = rhs[0, w] * i00
        y1 = (rhs[1, w] - l10 * y0) * i11
        z2 = (rhs[2, w] - l20 * y0 - l21 * y1) * i22 * i22
        z1 = (y1 - l21 * z2) * i11
        dlam[0, w] = (y0 - l10 * z1 - l20 * z2) * i00
        dlam[1, w] = z1
        dlam[2, w] = z2


@njit(cache=True, error_model="numpy")
def _max_step(v: np.ndarray, z: np.ndarray, dv: np.ndarray, dz: np.ndarray, frac: float, out: np.ndarray,
              a: np.ndarray, b: np.ndarray) -> None:
    """The largest step (at most 1) keeping v and z positive (``_Newton.max_step``), per frame into out."""
    n, W = v.shape[1], v.shape[2]
    for w in range(W):
        a[w] = dv[0, 0, w] / v[0, 0, w]
        b[w] = dz[0, 0, w] / z[0, 0, w]
    for s in range(2):
        for i in range(n):
            for w in range(W):
                a[w] = _min(a[w], dv[s, i, w] / v[s, i, w])
                b[w] = _min(b[w], dz[s, i, w] / z[s, i, w])
    for w in range(W):
        out[w] = _min(1.0, frac / _max(-_min(a[w], b[w]), 1e-300))


@njit(cache=True, error_model="numpy")
def _centring(v: np.ndarray, z: np.ndarray, dv: np.ndarray, dz: np.ndarray, alpha: np.ndarray, mu: np.ndarray,
              inv_two_n: float, sigma_min: float, out: np.ndarray) -> None:
    """Mehrotra's centring target sigma mu from the affine step (kept above sigma_min mu), per frame."""
    n, W = v.shape[1], v.shape[2]
    for w in range(W):
        out[w] = (v[0, 0, w] + alpha[w] * dv[0, 0, w]) * (z[0, 0, w] + alpha[w] * dz[0, 0, w])
    for s in range(2):
        for i in range(n):
            if s or i:
                for w in range(W):
                    out[w] = out[w] + (v[s, i, w] + alpha[w] * dv[s, i, w]) * (z[s, i, w] + alpha[w] * dz[s, i, w])
    for w in range(W):
        ratio = out[w] * inv_two_n / _max(mu[w], 1e-300)
        ratio = ratio if ratio != ratio else min(max(ratio, 0.0), 1.0)
        out[w] = _max(ratio * ratio * ratio, sigma_min) * mu[w]


@njit(cache=True, error_model="numpy")
def _load(Bf: np.ndarray, bf: np.ndarray, uf: np.ndarray, tol_p: np.ndarray, f0: int, start: float, Bk: np.ndarray,
          bk: np.ndarray, v: np.ndarray, z: np.ndarray, lam: np.ndarray, tp: np.ndarray, done: np.ndarray) -> None:
    """The block of frames from f0 (padded with copies of the last frame, marked done) and its start."""
    F, k, n = Bf.shape
    for w in range(Bk.shape[2]):
        f = min(f0 + w, F - 1)
        for j in range(k):
            bk[j, w] = bf[f, j]
            for i in range(n):
                Bk[j, i, w] = Bf[f, j, i]
        for i in range(n):
            v[0, i, w] = start * uf[f, i]
            v[1, i, w] = (1.0 - start) * uf[f, i]
        tp[w] = tol_p[f]
        done[w] = f0 + w >= F                  # padding: never reported
    z[:] = 1.0
    lam[:] = 0.0


@njit(cache=True, error_model="numpy")
def _store(f: int, w: int, v: np.ndarray, z: np.ndarray, lam: np.ndarray, v_out: np.ndarray, z_out: np.ndarray,
           lam_out: np.ndarray) -> None:
    v_out[f] = v[:, :, w]
    z_out[f] = z[:, :, w]
    lam_out[f] = lam[:, w]


@njit(cache=True, error_model="numpy")
def _update(v: np.ndarray, z: np.ndarray, lam: np.ndarray, dv: np.ndarray, dz: np.ndarray, dlam: np.ndarray,
            alpha: np.ndarray, done: np.ndarray) -> None:
    """One step of length alpha along (dv, dz, dlam) for the frames still iterating."""
    n, W = v.shape[1], v.shape[2]
    for s in range(2):
        for i in range(n):
            for w in range(W):
                if not done[w]:
                    v[s, i, w] = v[s, i, w] + alpha[w] * dv[s, i, w]
                    z[s, i, w] = z[s, i, w] + alpha[w] * dz[s, i, w]
    for j in range(lam.shape[0]):
        for w in range(W):
            if not done[w]:
                lam[j, w] = lam[j, w] + alpha[w] * dlam[j, w]


@njit(cache=True, error_model="numpy")
def interior_point_frames(Bf: np.ndarray, bf: np.ndarray, uf: np.ndarray, p: float, inv2w: float,
                          tol_p: np.ndarray, tol_d: float, tol_mu: float, max_iter: int, start: float,
                          sigma_min: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Interior point of every frame: Bf (F, k, n) with dead lines zeroed, bf (F, k), uf (F, n)
    (dead lines 1).  Returns v (F, 2, n), z (F, 2, n), lam (F, k), iterations (F,), converged (F,).

    Frames go in blocks of :data:`BLOCK` (the last block padded with copies of the last frame); a
    frame that has converged keeps its state while the others of its block go on."""
    F, k, n = Bf.shape
    W = BLOCK
    v_out = np.empty((F, 2, n))
    z_out = np.empty((F, 2, n))
    lam_out = np.empty((F, k))
    iters = np.zeros(F, dtype=np.int64)
    conv_out = np.zeros(F, dtype=np.bool_)
    inv_two_n = 0.5 / n
    # one C-contiguous array each (views of a stacked array would not be typed contiguous)
    v, z, zv, dv, dz, target = (np.empty((2, n, W)), np.empty((2, n, W)), np.empty((2, n, W)),
                                np.empty((2, n, W)), np.empty((2, n, W)), np.empty((2, n, W)))
    d1, d2, r_d, Dinv, g = np.empty((n, W)), np.empty((n, W)), np.empty((n, W)), np.empty((n, W)), np.empty((n, W))
    Bk, BD = np.empty((k, n, W)), np.empty((k, n, W))
    bk, lam, r_p, dlam, rhs = np.empty((k, W)), np.empty((k, W)), np.empty((k, W)), np.empty((k, W)), np.empty((k, W))
    S = np.empty((3, 3, W))
    chol = np.empty((6, W))
    rd_max, rp_max, mu, zmax, alpha, sigma_mu, tp, ta, tb = (np.empty(W), np.empty(W), np.empty(W), np.empty(W),
                                                            np.empty(W), np.empty(W), np.empty(W), np.empty(W),
                                                            np.empty(W))
    done = np.zeros(W, dtype=np.bool_)
    for f0 in range(0, F, W):
        _load(Bf, bf, uf, tol_p, f0, start, Bk, bk, v, z, lam, tp, done)
        steps = 0
        for _ in range(max_iter):
            _derivatives(v, p, d1, d2)
            _residuals(Bk, bk, v, z, lam, d1, inv2w, r_d, r_p, rd_max, rp_max, mu, zmax)
            for w in range(W):
                mu[w] = mu[w] * inv_two_n
                scale_d = 1.0 + zmax[w]
                if not done[w] and rd_max[w] <= tol_d * scale_d and mu[w] <= tol_mu * scale_d and rp_max[w] <= tp[w]:
                    done[w] = conv_out[f0 + w] = True
                    iters[f0 + w] = steps
                    _store(f0 + w, w, v, z, lam, v_out, z_out, lam_out)
            if done.all():
                break
            _factorise(Bk, v, z, d2, inv2w, zv, Dinv, BD, S, chol)
            target[:] = 0.0                                               # predictor (affine)
            _direction(v, z, zv, r_d, r_p, Bk, BD, Dinv, chol, target, dv, dlam, dz, g, rhs)
            _max_step(v, z, dv, dz, 1.0, alpha, ta, tb)
            _centring(v, z, dv, dz, alpha, mu, inv_two_n, sigma_min, sigma_mu)
            for s in range(2):
                for i in range(n):
                    for w in range(W):
                        target[s, i, w] = sigma_mu[w] - dv[s, i, w] * dz[s, i, w]
            _direction(v, z, zv, r_d, r_p, Bk, BD, Dinv, chol, target, dv, dlam, dz, g, rhs)   # corrector
            _max_step(v, z, dv, dz, 0.995, alpha, ta, tb)
            _update(v, z, lam, dv, dz, dlam, alpha, done)
            steps += 1
        for w in range(W):
            if not done[w]:                    # still iterating after max_iter steps
                iters[f0 + w] = steps
                _store(f0 + w, w, v, z, lam, v_out, z_out, lam_out)
    return v_out, z_out, lam_out, iters, conv_out
