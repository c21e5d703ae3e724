"""Compiled kernel of :func:`msk_pipeline.core.optimisation._interior_point` (numba, extra ``fast``).

The same primal-dual interior point, one frame at a time in a loop over frames, with every
sum taken in the numpy path's order (lines one by one, moment components one by one), so
that the arithmetic is the numpy path's operation for operation and the results are the same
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


@njit(cache=True, error_model="numpy")
def _derivatives(x: np.ndarray, p: float, d1: np.ndarray, d2: np.ndarray) -> None:
    """First and second derivative of x^p into d1, d2 (``optimisation._cost_derivatives``)."""
    for i in range(x.size):
        xi = x[i]
        if p == 2.0:
            d1[i] = 2.0 * xi
            d2[i] = 2.0
        elif p == 3.0:
            d1[i] = 3.0 * xi * xi
            d2[i] = 6.0 * xi
        else:
            xp2 = _power(xi, p - 2.0)
            d1[i] = p * xi * xp2
            d2[i] = (p * (p - 1.0)) * xp2


@njit(cache=True, error_model="numpy")
def _direction(v: np.ndarray, z: np.ndarray, zv: np.ndarray, r_d: np.ndarray, r_p: np.ndarray, Bk: np.ndarray,
               BD: np.ndarray, Dinv: np.ndarray, chol: np.ndarray, target: np.ndarray,
               dv: np.ndarray, dlam: np.ndarray, dz: np.ndarray, g: np.ndarray, rhs: np.ndarray) -> None:
    """(dv, dlam, dz) towards the complementarity ``target`` (``optimisation._Newton.direction``)."""
    k, n = Bk.shape
    for s in range(2):
        for i in range(n):
            dz[s, i] = target[s, i] / v[s, i] - z[s, i]        # w, turned into dz below
    for i in range(n):
        g[i] = dz[0, i] - dz[1, i] - r_d[i]
    for j in range(k):
        acc = BD[j, 0] * g[0]
        for i in range(1, n):
            acc = acc + BD[j, i] * g[i]
        rhs[j] = r_p[j] - acc
    if k == 1:
        dlam[0] = rhs[0] * chol[0]
    else:
        i00, l10, l20, i11, l21, i22 = chol[0], chol[1], chol[2], chol[3], chol[4], chol[5]
        y0 = rhs[0] * i00
        y1 = (rhs[1] - l10 * y0) * i11
        z2 = (rhs[2] - l20 * y0 - l21 * y1) * i22 * i22
        z1 = (y1 - l21 * z2) * i11
        dlam[0] = (y0 - l10 * z1 - l20 * z2) * i00
        dlam[1] = z1
        dlam[2] = z2
    for i in range(n):
        acc = Bk[0, i] * dlam[0]
        for j in range(1, k):
            acc = acc + Bk[j, i] * dlam[j]
        dx = (g[i] + acc) * Dinv[i]
        dv[0, i] = dx
        dv[1, i] = -dx
        for s in range(2):
            dz[s, i] = dz[s, i] - zv[s, i] * dv[s, i]


@njit(cache=True, error_model="numpy")
def _max_step(v: np.ndarray, z: np.ndarray, dv: np.ndarray, dz: np.ndarray, frac: float) -> float:
    """The largest step (at most 1) keeping v and z positive (``_Newton.max_step``)."""
    a = dv[0, 0] / v[0, 0]
    b = dz[0, 0] / z[0, 0]
    for s in range(2):
        for i in range(v.shape[1]):
            a = _min(a, dv[s, i] / v[s, i])
            b = _min(b, dz[s, i] / z[s, i])
    return _min(1.0, frac / _max(-_min(a, b), 1e-300))


@njit(cache=True, error_model="numpy")
def _residuals(Bk: np.ndarray, b: np.ndarray, v: np.ndarray, z: np.ndarray, lam: np.ndarray, d1: np.ndarray,
               inv2w: float, r_d: np.ndarray, r_p: np.ndarray) -> tuple[float, float, float, float]:
    """Dual and primal residuals into r_d, r_p; returns max |r_d|, max |r_p|, mu and max z."""
    k, n = Bk.shape
    x = v[0]
    rd_max = 0.0
    for i in range(n):
        acc = Bk[0, i] * lam[0]
        for j in range(1, k):
            acc = acc + Bk[j, i] * lam[j]
        r_d[i] = d1[i] - acc - z[0, i] + z[1, i]
        rd_max = _max(rd_max, abs(r_d[i])) if i else abs(r_d[i])
    rp_max = 0.0
    for j in range(k):
        acc = Bk[j, 0] * x[0]
        for i in range(1, n):
            acc = acc + Bk[j, i] * x[i]
        r_p[j] = b[j] - acc - inv2w * lam[j]
        rp_max = _max(rp_max, abs(r_p[j])) if j else abs(r_p[j])
    mu = v[0, 0] * z[0, 0]
    zmax = z[0, 0]
    for s in range(2):
        for i in range(n):
            if s or i:
                mu = mu + v[s, i] * z[s, i]
            zmax = _max(zmax, z[s, i])
    return rd_max, rp_max, mu, zmax


@njit(cache=True, error_model="numpy")
def _factorise(Bk: np.ndarray, v: np.ndarray, z: np.ndarray, d2: np.ndarray, inv2w: float, zv: np.ndarray,
               Dinv: np.ndarray, BD: np.ndarray, S: np.ndarray, chol: np.ndarray) -> None:
    """zv, Dinv, BD and the Cholesky factors of the Schur complement (``optimisation._schur``,
    ``_cholesky_solver``) into chol: 1 / S for k = 1, else (i00, l10, l20, i11, l21, i22)."""
    k, n = Bk.shape
    for s in range(2):
        for i in range(n):
            zv[s, i] = z[s, i] / v[s, i]
    for i in range(n):
        Dinv[i] = 1.0 / (d2[i] + zv[0, i] + zv[1, i])
        for j in range(k):
            BD[j, i] = Bk[j, i] * Dinv[i]
    for a in range(k):
        for b in range(a, k):
            acc = BD[a, 0] * Bk[b, 0]
            for i in range(1, n):
                acc = acc + BD[a, i] * Bk[b, i]
            S[a, b] = acc
            S[b, a] = acc
    smax = abs(S[0, 0])
    for a in range(1, k):
        smax = _max(smax, abs(S[a, a]))
    floor = 1e-13 * smax + inv2w
    for a in range(k):
        S[a, a] = S[a, a] + floor
    if k == 1:
        chol[0] = 1.0 / S[0, 0]
        return
    l00 = math.sqrt(S[0, 0])
    i00 = 1.0 / l00
    l10 = S[1, 0] * i00
    l20 = S[2, 0] * i00
    l11 = math.sqrt(_max(S[1, 1] - l10 * l10, 1e-300))
    i11 = 1.0 / l11
    l21 = (S[2, 1] - l20 * l10) * i11
    i22 = 1.0 / math.sqrt(_max(S[2, 2] - l20 * l20 - l21 * l21, 1e-300))
    chol[0], chol[1], chol[2], chol[3], chol[4], chol[5] = i00, l10, l20, i11, l21, i22


@njit(cache=True, error_model="numpy")
def _centring(v: np.ndarray, z: np.ndarray, dv: np.ndarray, dz: np.ndarray, alpha: float, mu: float,
              inv_two_n: float, sigma_min: float) -> float:
    """Mehrotra's centring target sigma mu from the affine step (kept above sigma_min mu)."""
    mu_aff = (v[0, 0] + alpha * dv[0, 0]) * (z[0, 0] + alpha * dz[0, 0])
    for s in range(2):
        for i in range(v.shape[1]):
            if s or i:
                mu_aff = mu_aff + (v[s, i] + alpha * dv[s, i]) * (z[s, i] + alpha * dz[s, i])
    ratio = mu_aff * inv_two_n / _max(mu, 1e-300)
    ratio = ratio if ratio != ratio else min(max(ratio, 0.0), 1.0)
    return _max(ratio * ratio * ratio, sigma_min) * mu


@njit(cache=True, error_model="numpy")
def interior_point_frames(Bf: np.ndarray, bf: np.ndarray, uf: np.ndarray, p: float, inv2w: float,
                          tol_p: np.ndarray, tol_d: float, tol_mu: float, max_iter: int, start: float,
                          sigma_min: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Interior point of every frame: Bf (F, k, n) with dead lines zeroed, bf (F, k), uf (F, n)
    (dead lines 1).  Returns v (F, 2, n), z (F, 2, n), lam (F, k), iterations (F,), converged (F,)."""
    F, k, n = Bf.shape
    v_out = np.empty((F, 2, n))
    z_out = np.empty((F, 2, n))
    lam_out = np.empty((F, k))
    iters = np.zeros(F, dtype=np.int64)
    conv_out = np.zeros(F, dtype=np.bool_)
    inv_two_n = 0.5 / n
    v, z, zv, dv, dz, target = np.empty((6, 2, n))
    d1, d2, r_d, Dinv, g = np.empty((5, n))
    BD = np.empty((k, n))
    lam, r_p, dlam, rhs = np.empty((4, k))
    S = np.empty((3, 3))
    chol = np.empty(6)
    for f in range(F):
        Bk = Bf[f]
        for i in range(n):
            v[0, i] = start * uf[f, i]
            v[1, i] = (1.0 - start) * uf[f, i]
        z[:] = 1.0
        lam[:] = 0.0
        steps = 0
        for _ in range(max_iter):
            _derivatives(v[0], p, d1, d2)
            rd_max, rp_max, mu, zmax = _residuals(Bk, bf[f], v, z, lam, d1, inv2w, r_d, r_p)
            mu = mu * inv_two_n
            scale_d = 1.0 + zmax
            if rd_max <= tol_d * scale_d and mu <= tol_mu * scale_d and rp_max <= tol_p[f]:
                conv_out[f] = True
                break
            _factorise(Bk, v, z, d2, inv2w, zv, Dinv, BD, S, chol)
            target[:] = 0.0                                               # predictor (affine)
            _direction(v, z, zv, r_d, r_p, Bk, BD, Dinv, chol, target, dv, dlam, dz, g, rhs)
            sigma_mu = _centring(v, z, dv, dz, _max_step(v, z, dv, dz, 1.0), mu, inv_two_n, sigma_min)
            for s in range(2):
                for i in range(n):
                    target[s, i] = sigma_mu - dv[s, i] * dz[s, i]
            _direction(v, z, zv, r_d, r_p, Bk, BD, Dinv, chol, target, dv, dlam, dz, g, rhs)   # corrector
            alpha = _max_step(v, z, dv, dz, 0.995)
            for s in range(2):
                for i in range(n):
                    v[s, i] = v[s, i] + alpha * dv[s, i]
                    z[s, i] = z[s, i] + alpha * dz[s, i]
            for j in range(k):
                lam[j] = lam[j] + alpha * dlam[j]
            steps += 1
        v_out[f] = v
        z_out[f] = z
        lam_out[f] = lam
        iters[f] = steps
    return v_out, z_out, lam_out, iters, conv_out
