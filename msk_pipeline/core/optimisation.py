"""Static optimisation of the muscle forces, all frames at once (thesis Eqs. 6.5 and 8.1).

For every frame ``f`` the active (contractile) forces ``F_i >= 0`` of the
lines solve::

    minimise    sum_i (F_i / (PCSA_i sigma_0))^p  +  w sum_k (tau_k / 1 N m)^2
    subject to  sum_i F_i a_i + tau = M_req - sum_i F_known_i a_i
                0 <= F_i <= capacity_i

where ``a_i`` (N m per N) is the moment of a unit tension of line ``i`` about
the GH centre (``r_i x u_i``, global), ``F_known`` are forces along the lines
that are not optimised (the passive and damping Hill forces), ``tau`` are three
reserve torques about the joint and ``sigma_0 = 1 MPa`` scales the stresses so
that the cost is of order one and the reserve weight ``w`` (per (N m)^2) has a
meaning: a reserve torque is used only when its quadratic price undercuts the
marginal muscle cost, i.e. when the muscles are (almost) at capacity.  With
``enforce="movement_axis"`` only the component along a given axis is imposed
and the reserve torque lies along that axis.

Method (``p > 1``).  In scaled forces ``x_i = F_i / (PCSA_i sigma_0)`` with
``B_i = PCSA_i sigma_0 a_i`` the problem is separable and strictly convex.  It
is solved for all frames at once by a primal-dual interior-point method
(Mehrotra predictor-corrector) whose Newton systems reduce, by the Schur
complement of the diagonal cost Hessian, to one k x k system per frame
(k = 3, or 1 for ``movement_axis``), solved in closed form; the reserve is
eliminated through ``tau = lambda / (2 w)``.  Frames are solved simultaneously,
so there is no warm start from the previous frame.  For many lines
(``n > 50``) a cheaper phase runs first: a damped semismooth Newton ascent of
the concave dual, in which every force has the closed form
``x_i = clip((B_i . lambda / p)^(1 / (p - 1)), 0, u_i)``; the frames it does not
settle within ``newton_iter`` steps go to the interior-point method.
Finally every frame whose reserve is within ``reserve_tol_nm`` is polished by
the same Newton iteration with the moment equations as *hard* constraints (no
reserve), started from the interior-point multipliers: where the muscles can
carry the moment they then do so exactly (to ``tol_nm``), and only the
remaining frames report a reserve torque (``needs_reserve``).

``p = 1`` (linear cost, no unique force sharing) is solved per frame by
:func:`scipy.optimize.linprog` (HiGHS) with a *linear* reserve price of ``w``
per N m (an exact penalty; documented in docs/notes/dynamics.md).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, fields
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from msk_pipeline.errors import InputError

Arr = np.ndarray
Lines = list[np.ndarray]                  # k arrays, one per moment component
Solver = Callable[[Lines], Lines]

#: Stress scale of the cost (Pa): stresses enter the cost in MPa.
SIGMA_0_PA = 1.0e6

#: Interior-point start: x = START_FRACTION * capacity.
START_FRACTION = 0.2

#: Smallest centring parameter of the interior point.
SIGMA_MIN = 0.05

#: Relative Levenberg-Marquardt damping of the dual Newton steps.
DUAL_DAMPING = 1.0e-8

#: The interior point runs as the compiled kernel (:mod:`._ipm_numba`) whenever numba imports (extra
#: ``fast``); ``MSK_NUMBA=0`` forces the numpy code.  Both give the same bits (docs/interpretation.md,
#: "Compiled interior point by default"), so the artefacts do not depend on the extras installed.
NUMBA_ENV = "MSK_NUMBA"

#: Cost exponents whose derivatives ``p x^(p-1)``, ``p (p-1) x^(p-2)`` both backends compute with the same
#: correctly rounded operations (products, ``sqrt``): p = 2 and 3 by products, and p - 2 in numpy's exact
#: cases of ``x ** e`` (0.5, 2).  Any other exponent needs a general power, which numpy evaluates with its
#: own vectorised routine and the kernel with the C library's ``pow`` (they differ in the last bit), so it
#: is solved by the numpy code whatever is installed.
KERNEL_EXPONENTS = (2.0, 2.5, 3.0, 4.0)


@dataclass(frozen=True)
class OptimisationResult:
    """Solution of the static optimisation for F frames and n lines (SI units unless noted)."""

    active_n: np.ndarray            # (F, n) contractile forces F_CE, N
    reserve_nm: np.ndarray          # (F, 3) reserve torques about the GH centre (global), N m
    activation: np.ndarray          # (F, n) N_a = F_CE / capacity (0 where capacity is 0)
    residual_nm: np.ndarray         # (F, 3) M_req - muscles - known forces - reserve, N m
    needs_reserve: np.ndarray       # (F,) bool, |reserve| > reserve_tol_nm
    multipliers: np.ndarray         # (F, 3) moment multipliers, cost units per N m
    objective: np.ndarray           # (F,) sum_i (F_i / (PCSA_i 1 MPa))^p
    iterations: np.ndarray          # (F,) int, Newton + interior-point iterations (LP: 1)
    converged: np.ndarray           # (F,) bool
    kkt_primal_nm: np.ndarray       # (F,) max |enforced residual| (with the reserve), N m
    kkt_stationarity: np.ndarray    # (F,) max |dL/dx_i| / (1 + max_i |B_i . lambda|)
    kkt_complementarity: np.ndarray  # (F,) max(x z_lower, (u - x) z_upper) / (1 + max_i |B_i . lambda|)
    enforced: np.ndarray            # (F, k, 3) directions of the enforced moment components


def _validate(arms: ArrayLike, required: ArrayLike, capacity: ArrayLike, pcsa: ArrayLike, known: ArrayLike | None,
              cost_exponent: float, enforce: str, axis: ArrayLike | None,
              reserve_weight: float) -> tuple[Arr, Arr, Arr, Arr, Arr, float, Arr]:
    arms = np.asarray(arms, dtype=float)
    if arms.ndim != 3 or arms.shape[2] != 3:
        raise InputError(f"expected shape (F, n, 3), got {arms.shape}", field="moment_arms")
    F, n, _ = arms.shape
    required = np.asarray(required, dtype=float)
    capacity = np.asarray(capacity, dtype=float)
    pcsa = np.asarray(pcsa, dtype=float)
    known = np.zeros((F, n)) if known is None else np.asarray(known, dtype=float)
    for name, arr, shape in (("required_moment", required, (F, 3)), ("capacity", capacity, (F, n)),
                             ("pcsa", pcsa, (n,)), ("known_forces", known, (F, n))):
        if arr.shape != shape and not (name == "pcsa" and arr.shape == (F, n)):
            raise InputError(f"expected shape {shape}, got {arr.shape}", field=name)
    for name, arr in (("moment_arms", arms), ("required_moment", required), ("capacity", capacity),
                      ("pcsa", pcsa), ("known_forces", known)):
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0].tolist()
            raise InputError(f"non-finite value at index {bad}", field=name)
    if np.any(pcsa <= 0):
        raise InputError("every line needs a positive PCSA", field="pcsa")
    if np.any(capacity < 0):
        bad = np.argwhere(capacity < 0)[0].tolist()
        raise InputError(f"negative capacity at (frame, line) {bad}", field="capacity")
    p = float(cost_exponent)
    if not np.isfinite(p) or p < 1:
        raise InputError(f"expected a number >= 1, got {cost_exponent}", field="cost_exponent")
    if not (np.isfinite(reserve_weight) and reserve_weight > 0):
        raise InputError(f"expected a positive number, got {reserve_weight}", field="reserve_weight")
    if enforce == "all":
        dirs = np.broadcast_to(np.eye(3), (F, 3, 3))
    elif enforce == "movement_axis":
        if axis is None:
            raise InputError("enforce='movement_axis' needs an axis", field="axis")
        ax = np.asarray(axis, dtype=float)
        if ax.shape not in ((3,), (F, 3)):
            raise InputError(f"expected shape (3,) or ({F}, 3)", field="axis")
        ax = np.broadcast_to(ax, (F, 3))
        norm = np.linalg.norm(ax, axis=1)
        if not np.all(np.isfinite(norm)) or np.any(norm < 1e-12):
            raise InputError("the movement axis must be a finite non-zero vector", field="axis")
        dirs = (ax / norm[:, None])[:, None, :]
    else:
        raise InputError(f"expected 'all' or 'movement_axis', got {enforce!r}", field="enforce")
    return arms, required, capacity, pcsa, known, p, np.ascontiguousarray(dirs)


def _cost_derivatives(x: Arr, p: float) -> tuple[Arr, Arr]:
    """First and second derivative of x^p for x > 0."""
    if p == 1.0:
        return np.ones_like(x), np.zeros_like(x)
    if p == 2.0:
        return 2.0 * x, np.full_like(x, 2.0)
    if p == 3.0:
        return 3.0 * x * x, 6.0 * x
    xp2 = x ** (p - 2.0)
    return p * x * xp2, p * (p - 1.0) * xp2


def _cholesky_solver(S: list[list[Arr]]) -> Solver:
    """Solver for symmetric positive definite k x k systems (k = 1 or 3), one per frame.

    ``S`` is a nested list ``S[i][j]`` of (F,) arrays; returns ``solve(rhs)`` for a
    list of k (F,) arrays.  Explicit Cholesky factorisation with forward and back
    substitution: backward stable without pivoting, which matters when the reserve
    weight makes ``S`` ill-conditioned (an explicit inverse is not accurate enough).
    """
    if len(S) == 1:
        inv = 1.0 / S[0][0]
        return lambda rhs: [rhs[0] * inv]
    l00 = np.sqrt(S[0][0])
    i00 = 1.0 / l00
    l10, l20 = S[1][0] * i00, S[2][0] * i00
    l11 = np.sqrt(np.maximum(S[1][1] - l10 * l10, 1e-300))
    i11 = 1.0 / l11
    l21 = (S[2][1] - l20 * l10) * i11
    i22 = 1.0 / np.sqrt(np.maximum(S[2][2] - l20 * l20 - l21 * l21, 1e-300))

    def solve(rhs: Lines) -> Lines:
        y0 = rhs[0] * i00
        y1 = (rhs[1] - l10 * y0) * i11
        z2 = (rhs[2] - l20 * y0 - l21 * y1) * i22 * i22
        z1 = (y1 - l21 * z2) * i11
        z0 = (y0 - l10 * z1 - l20 * z2) * i00
        return [z0, z1, z2]

    return solve


def _schur(BD: Lines | Arr, Bk: Lines | Arr, diag_add: Arr | float) -> list[list[Arr]]:
    """``S[i][j] = sum_n BD[i] Bk[j]`` plus ``diag_add`` on the diagonal (lists of (F,) arrays)."""
    k = len(Bk)
    S: list[list[Arr]] = [[np.empty(0)] * k for _ in range(k)]
    for i in range(k):
        for j in range(i, k):
            S[i][j] = S[j][i] = (BD[i] * Bk[j]).sum(0)
    floor = 1e-13 * np.max(np.abs([S[i][i] for i in range(k)]), axis=0) + diag_add
    for i in range(k):
        S[i][i] = S[i][i] + floor
    return S


def _dot_lines(Bk: Lines | Arr, lam: Lines | Arr) -> Arr:
    """``sum_k Bk[k] lam[k]``: (n, F) from k arrays (n, F) and k arrays (F,) (or stacked), summed in k order."""
    out = Bk[0] * lam[0]
    for Bj, lj in zip(Bk[1:], lam[1:], strict=True):
        out = out + Bj * lj
    return out


def _dual_forces(s: Arr, u: Arr, u_cap: Arr, p: float) -> tuple[Arr, Arr]:
    """Closed-form scaled forces ``x(s) = clip((s/p)^(1/(p-1)), 0, u)`` and ``dx/ds``, (n, F)
    (``u_cap = u^(p-1)``, the ``q`` at which a line reaches its capacity)."""
    q = np.maximum(s, 0.0) / p
    at_cap = q >= u_cap
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        x = np.where(at_cap, u, q ** (1.0 / (p - 1.0)))
        dx = np.where(at_cap | (s <= 0.0), 0.0, x / ((p - 1.0) * s))
    return x, dx


def _lines_first(B: Arr, b: Arr, u: Arr) -> tuple[Lines, Lines, Arr]:
    """Lines-first layout: k arrays (n, F) of B, k arrays (F,) of b, and u as (n, F)."""
    k = B.shape[2]
    return ([np.ascontiguousarray(B[:, :, j].T) for j in range(k)],
            [np.ascontiguousarray(b[:, j]) for j in range(k)], np.ascontiguousarray(u.T))


def _dual_newton(B: Arr, b: Arr, u: Arr, p: float, inv2w: float, tol: float, max_iter: int,
                 lam0: Arr | None = None) -> tuple[Arr, Arr, Arr, Arr]:
    """Maximise the concave dual by a damped semismooth Newton method (p > 1), all frames at once.

    For multipliers ``lam`` the forces are ``x(B . lam)`` in closed form (bounds and
    complementarity hold exactly) and the dual gradient is the primal residual
    ``b - B^T x - inv2w lam``.  Fast when the active set settles quickly (feasible
    frames); frames that have not converged after ``max_iter`` steps are left to the
    interior-point method.  With ``inv2w = 0`` and a start ``lam0`` from the
    interior point it polishes feasible frames to the hard-constrained optimum (no
    reserve).
    """
    F, _, k = B.shape
    Bk, bk, ut = _lines_first(B, b, u)
    S0 = _schur([0.5 * Bj for Bj in Bk], Bk, inv2w + 1e-300)
    # Levenberg-Marquardt floor: keeps steps finite while too few lines are active
    damping = DUAL_DAMPING * sum(S0[i][i] for i in range(k)) / k
    lam = np.array(_cholesky_solver(S0)(bk)) if lam0 is None else np.array(lam0.T, dtype=float)
    u_cap = ut ** (p - 1.0)

    def evaluate(lam: Arr) -> tuple[Arr, Arr, Arr, Arr]:
        s = _dot_lines(Bk, lam)
        x, dx = _dual_forces(s, ut, u_cap, p)
        grad = np.array([bj - (Bj * x).sum(0) for bj, Bj in zip(bk, Bk, strict=True)]) - inv2w * lam
        val = sum(bj * lj for bj, lj in zip(bk, lam, strict=True)) - 0.5 * inv2w * (lam * lam).sum(0) \
            + (x ** p - s * x).sum(0)
        return val, grad, x, dx

    val, grad, x, dx = evaluate(lam)
    iters = np.zeros(F, dtype=int)
    conv = np.abs(grad).max(0) <= tol
    hard = np.zeros(F, dtype=bool)              # line search failed: left to the interior point
    for _ in range(max_iter):
        done = conv | hard
        if done.all():
            break
        H = _schur([Bj * dx for Bj in Bk], Bk, inv2w + damping)      # minus the dual Hessian
        step = np.array(_cholesky_solver(H)(list(grad)))
        slope = (grad * step).sum(0)
        t = np.ones(F)
        accepted = done.copy()
        for _ls in range(4):
            trial = lam + t * step
            v, g, xt, dxt = evaluate(trial)
            ok = ~accepted & ((v >= val + 1e-4 * t * slope - 1e-14 * (np.abs(val) + 1.0))
                              | (np.abs(g).max(0) <= tol))
            if ok.any():
                lam[:, ok] = trial[:, ok]
                val[ok], grad[:, ok], x[:, ok], dx[:, ok] = v[ok], g[:, ok], xt[:, ok], dxt[:, ok]
                accepted |= ok
            if accepted.all():
                break
            t = np.where(accepted, t, 0.5 * t)
        iters += ~done
        hard |= ~accepted
        conv = np.abs(grad).max(0) <= tol
    return x.T, lam.T.copy(), iters, conv


def _bound_multipliers(x: Arr, s: Arr, u: Arr, p: float) -> tuple[Arr, Arr]:
    """Multipliers of the bounds from the stationarity ``dcost/dx - s - z_l + z_u = 0``."""
    dcost, _ = _cost_derivatives(np.maximum(x, 1e-300), p)
    r = dcost - s
    return np.maximum(r, 0.0) * (x <= 1e-12 * np.maximum(u, 1.0)), \
        np.maximum(-r, 0.0) * (x >= u * (1 - 1e-12))


def _frames(a: Arr, keep: Arr) -> Arr:
    """The frames ``keep`` (last axis) of ``a``, C-contiguous: a masked view may be laid out
    otherwise, and numpy sums over the lines in memory order."""
    return np.ascontiguousarray(a[..., keep])


def backend() -> str:
    """The interior point's implementation: ``"numba"`` (the compiled kernel of :mod:`._ipm_numba`)
    when numba imports and ``MSK_NUMBA`` is not ``0``, else ``"numpy"``.  (The kernel solves the cost
    exponents of :data:`KERNEL_EXPONENTS`; the numpy code the others.)"""
    return "numpy" if _compiled_kernel() is None else "numba"


def warm_up() -> str:
    """Compile the interior point's kernel now (or load it from numba's cache) by two small solves
    (all components, movement axis), so that no later call pays it; returns :func:`backend`.
    ``make setup`` calls it once, so a fresh machine's first run does not compile."""
    arms = np.tile([[[0.0, 0.0, 0.02], [0.0, 0.01, 0.02]]], (2, 1, 1))
    for enforce in ("all", "movement_axis"):
        static_optimisation(arms, np.tile([0.1, 0.2, 1.0], (2, 1)), np.full((2, 2), 100.0),
                            np.array([1e-4, 2e-4]), enforce=enforce, axis=[0, 0, 1])
    return backend()


@cache
def _compiled_kernel() -> Callable[..., tuple[Arr, ...]] | None:
    if os.environ.get(NUMBA_ENV) == "0":
        return None
    try:
        from msk_pipeline.core._ipm_numba import interior_point_frames
    except ImportError:
        return None
    return interior_point_frames


def _interior_point(B: Arr, b: Arr, u: Arr, p: float, inv2w: float, tol: tuple[Arr | float, float, float],
                    max_iter: int) -> tuple[Arr, Arr, Arr, Arr, Arr, Arr]:
    """Primal-dual interior point of :func:`_interior_point_numpy`, by the compiled kernel when
    there is one and ``p`` is one of :data:`KERNEL_EXPONENTS` (same arithmetic in the same order,
    the same bits; see :mod:`._ipm_numba`)."""
    kernel = _compiled_kernel()
    if kernel is None or p not in KERNEL_EXPONENTS:
        return _interior_point_numpy(B, b, u, p, inv2w, tol, max_iter)
    F = B.shape[0]
    live = u > 0.0
    Bf = np.ascontiguousarray(np.where(live[:, None, :], B.transpose(0, 2, 1), 0.0))   # (F, k, n)
    tol_p = np.ascontiguousarray(np.broadcast_to(np.asarray(tol[0], dtype=float), (F,)))
    v, z, lam, iters, conv = kernel(Bf, np.ascontiguousarray(b, dtype=float), np.where(live, u, 1.0), float(p),
                                    float(inv2w), tol_p, float(tol[1]), float(tol[2]), int(max_iter),
                                    START_FRACTION, SIGMA_MIN)
    return (np.where(live, v[:, 0], 0.0), lam, np.where(live, z[:, 0], 0.0), np.where(live, z[:, 1], 0.0),
            iters.astype(int), conv)


def _interior_point_numpy(B: Arr, b: Arr, u: Arr, p: float, inv2w: float, tol: tuple[Arr | float, float, float],
                          max_iter: int) -> tuple[Arr, Arr, Arr, Arr, Arr, Arr]:
    """Primal-dual interior point (Mehrotra predictor-corrector), vectorised over frames.

    Solves ``min sum x^p + |lambda|^2 inv2w / 2`` with ``B^T x + inv2w lambda = b``,
    ``0 <= x <= u`` (the reserve ``tau = inv2w lambda`` is eliminated).  Each Newton
    step reduces to one k x k system per frame (Schur complement of the diagonal
    cost Hessian), solved by an explicit Cholesky factorisation.  The two bounds
    are handled as a stacked pair: ``v = (x, u - x)`` with multipliers
    ``z = (z_lower, z_upper)``; the slack ``u - x`` is its own variable so that
    forces at capacity do not suffer cancellation.  Lines with zero capacity are
    held at zero.  All frames step together; a frame that has converged leaves the
    working arrays (its result is final), so the frames still iterating cost alone.
    Arrays are laid out lines-first, (n, F), so that reductions over lines are fast.
    """
    F, n, k = B.shape
    # stacked lines-first layout: Bk (k, n, F), bk and lam (k, F); sums over k and n run in the
    # same order as over separate arrays, so the stacking changes no bit of the result
    Bk = np.ascontiguousarray(B.transpose(2, 1, 0))
    bk = np.ascontiguousarray(b.T)
    ut = np.ascontiguousarray(u.T)
    live = ut > 0.0
    Bk = np.where(live, Bk, 0.0)
    ut = np.where(live, ut, 1.0)                              # dummy box for dead lines
    v = np.stack([START_FRACTION * ut, (1.0 - START_FRACTION) * ut])   # (2, n, F): x, u - x
    z = np.ones((2, n, F))
    lam = np.zeros((k, F))
    tol_d, tol_mu = tol[1], tol[2]
    tol_p = np.broadcast_to(np.asarray(tol[0], dtype=float), (F,))
    inv_two_n = 0.5 / n
    # results by frame; the working arrays hold only the frames still iterating (``idx``)
    v_out, z_out, lam_out = v.copy(), z.copy(), np.zeros((k, F))
    iters = np.zeros(F, dtype=int)
    conv_out = np.zeros(F, dtype=bool)
    idx = np.arange(F)
    frozen = np.zeros(F, dtype=bool)          # converged, kept in the working arrays (takes zero steps)
    steps = 0
    for _ in range(max_iter):
        x = v[0]
        d1, d2 = _cost_derivatives(x, p)
        r_d = d1 - _dot_lines(Bk, lam) - z[0] + z[1]
        r_p = bk - (Bk * x).sum(1) - inv2w * lam
        mu = (v * z).sum((0, 1)) * inv_two_n
        scale_d = 1.0 + z.max((0, 1))
        conv = ((np.abs(r_d).max(0) <= tol_d * scale_d) & (mu <= tol_mu * scale_d)
                & (np.max(np.abs(r_p), axis=0) <= tol_p))
        new = conv & ~frozen
        if new.any():
            # a converged frame stops (its state is final); the others go on.  The working arrays
            # are compacted once enough frames have stopped, keeping at least two frames (a
            # reduction over the lines of a single frame would be summed in another order, and the
            # result of a frame must not depend on the frames beside it)
            done = idx[new]
            v_out[:, :, done], z_out[:, :, done], lam_out[:, done] = v[:, :, new], z[:, :, new], lam[:, new]
            conv_out[done] = True
            iters[done] = steps
            if conv.all():
                break
            keep = ~conv
            if keep.sum() >= 2 and 4 * conv.sum() >= conv.size:
                idx, tol_p, mu, conv = idx[keep], tol_p[keep], mu[keep], conv[keep]
                Bk, bk, ut, v, z, lam, d2, r_d, r_p = (_frames(a, keep) for a in (Bk, bk, ut, v, z, lam, d2, r_d, r_p))
            frozen = conv
        zv = z / v
        Dinv = 1.0 / (d2 + zv[0] + zv[1])
        BD = Bk * Dinv
        solve = _cholesky_solver(_schur(BD, Bk, inv2w))

        step = _Newton(v, z, zv, r_d, r_p, Bk, BD, Dinv, solve)
        dv, dlam, dz = step.direction(0.0)                            # predictor (affine)
        alpha = step.max_step(dv, dz, 1.0)
        mu_aff = ((v + alpha * dv) * (z + alpha * dz)).sum((0, 1)) * inv_two_n
        # Mehrotra's centring, kept above SIGMA_MIN: without the floor some infeasible frames cycle
        # (the cube as two products, as the compiled kernel does: ``** 3`` would go through numpy's pow)
        ratio = np.clip(mu_aff / np.maximum(mu, 1e-300), 0.0, 1.0)
        sigma_mu = np.maximum(ratio * ratio * ratio, SIGMA_MIN) * mu
        dv, dlam, dz = step.direction(sigma_mu - dv * dz)            # corrector
        alpha = np.where(frozen, 0.0, step.max_step(dv, dz, 0.995))
        v = v + alpha * dv
        z = z + alpha * dz
        lam = lam + alpha * dlam
        steps += 1
    left = ~frozen
    if left.any():                            # frames still iterating after max_iter steps
        v_out[:, :, idx[left]], z_out[:, :, idx[left]] = v[:, :, left], z[:, :, left]
        lam_out[:, idx[left]] = lam[:, left]
        iters[idx[left]] = steps
    x = np.where(live, v_out[0], 0.0).T
    return (x, lam_out.T.copy(), np.where(live, z_out[0], 0.0).T, np.where(live, z_out[1], 0.0).T,
            iters, conv_out)


@dataclass(frozen=True)
class _Newton:
    """One iterate of :func:`_interior_point`: its Newton directions and step lengths."""

    v: np.ndarray
    z: np.ndarray
    zv: np.ndarray
    r_d: np.ndarray
    r_p: np.ndarray
    Bk: np.ndarray
    BD: np.ndarray
    Dinv: Arr
    solve: Solver

    def direction(self, target: Arr | float) -> tuple[Arr, Arr, Arr]:
        """(dv, dlam, dz) towards the complementarity ``target`` (0: the affine predictor)."""
        w = target / self.v - self.z                          # (2, n, F)
        g = w[0] - w[1] - self.r_d
        dlam = np.array(self.solve(list(self.r_p - (self.BD * g).sum(1))))
        dx = (g + _dot_lines(self.Bk, dlam)) * self.Dinv
        dv = np.stack([dx, -dx])
        return dv, dlam, w - self.zv * dv

    def max_step(self, dv: np.ndarray, dz: np.ndarray, frac: float) -> np.ndarray:
        """The largest step (per frame, at most 1) keeping v = (x, u - x) and z positive."""
        shrink = -np.minimum((dv / self.v).min((0, 1)), (dz / self.z).min((0, 1)))
        return np.minimum(1.0, frac / np.maximum(shrink, 1e-300))


def _two(a: Arr) -> Arr:
    """``a`` with its single row repeated (a subset of frames solved alone is solved as two).

    numpy sums the lines of a lone frame pairwise but those of two or more frames one by
    one; solving at least two keeps a frame's result independent of the frames solved with it.
    """
    return np.concatenate([a, a]) if len(a) == 1 else a


def _first(m: int, out: tuple[Arr, ...]) -> tuple[Arr, ...]:
    return tuple(o[:m] for o in out)


def _linprog_frames(B: Arr, b: Arr, u: Arr, w: float) -> tuple[Arr, Arr, Arr, Arr, Arr, Arr, Arr]:
    """p = 1: one HiGHS LP per frame; the reserve is split tau = t+ - t- with price w per N m."""
    from scipy.optimize import linprog

    F, n, k = B.shape
    x = np.zeros((F, n))
    lam = np.zeros((F, k))
    tau = np.zeros((F, k))
    zl = np.zeros((F, n))
    zu = np.zeros((F, n))
    conv = np.zeros(F, dtype=bool)
    c = np.concatenate([np.ones(n), np.full(2 * k, w)])
    for f in range(F):
        A_eq = np.hstack([B[f].T, np.eye(k), -np.eye(k)])
        bounds = [(0.0, ui) for ui in u[f]] + [(0.0, None)] * (2 * k)
        res = linprog(c, A_eq=A_eq, b_eq=b[f], bounds=bounds, method="highs")
        if res.status == 0:
            x[f] = np.clip(res.x[:n], 0.0, u[f])
            tau[f] = res.x[n:n + k] - res.x[n + k:]
            lam[f] = res.eqlin.marginals
            zl[f] = res.lower.marginals[:n]
            zu[f] = -res.upper.marginals[:n]
            conv[f] = True
    return x, lam, tau, zl, zu, np.ones(F, dtype=int), conv


def static_optimisation(arms: ArrayLike, required_moment: ArrayLike, capacity: ArrayLike, pcsa: ArrayLike, *,
                        known_forces: ArrayLike | None = None, cost_exponent: float | ArrayLike = 3.0,
                        enforce: str = "all",
                        axis: ArrayLike | None = None, reserve_weight: float = 1.0e6,
                        reserve_tol_nm: float = 1.0e-3, tol_nm: float = 1.0e-10, newton_iter: int | None = None,
                        max_iter: int = 100, polish_iter: int = 10) -> OptimisationResult:
    """Active forces of all lines for all frames by the static optimisation of Eq. 8.1.

    Parameters
    ----------
    arms : (F, n, 3) moment about the GH centre per newton of line tension (r x u, global), m.
    required_moment : (F, 3) moment the muscles must produce (from ``dynamics.required_moment``), N m.
    capacity : (F, n) upper bound of the active force, ``F_max F_L F_v``, N.
    pcsa : (n,) physiological cross-sectional area of each line, m^2 (or (F, n): one per frame,
        for a batch of models solved as one set of frames).
    known_forces : (F, n) forces along the lines that are not optimised (passive + damping), N.
    cost_exponent : p >= 1 of ``sum (F / PCSA)^p`` (3 in the thesis).
    enforce : ``"all"`` three moment components, or ``"movement_axis"`` only along ``axis``.
    axis : (3,) or (F, 3) movement axis (global) for ``enforce="movement_axis"``.
    reserve_weight : w of the reserve penalty ``w sum (tau / 1 N m)^2`` (p = 1: price per N m);
        the cost is in MPa^p, so w = 1e6 makes 1 mN m of reserve cost as much as 1 MPa of stress.
    reserve_tol_nm : frames whose reserve is below this are re-solved with hard moment
        equations (no reserve); a frame needs a reserve when ``|tau| > reserve_tol_nm`` after that.
    tol_nm : a frame has converged when the enforced residual is below ``tol_nm (1 + |b|)`` N m.
    newton_iter : steps of the dual Newton phase (default: 8 when n > 50, else 0).
    max_iter : interior-point iterations; a frame that has not converged is flagged.
    polish_iter : steps of each finishing Newton phase (stalled frames; hard-constraint polish).

    A single line that must hold 1 N m with a 0.02 m arm carries 50 N:

    >>> import numpy as np
    >>> arms = np.array([[[0.0, 0.0, 0.02]]])
    >>> res = static_optimisation(arms, np.array([[0.0, 0.0, 1.0]]), np.array([[100.0]]),
    ...                           np.array([1e-4]), enforce="movement_axis", axis=[0, 0, 1])
    >>> round(float(res.active_n[0, 0]), 6), bool(res.needs_reserve[0])
    (50.0, False)

    ``cost_exponent`` may also be an (F,) array, one per frame (a batch of runs whose cost
    exponents differ): the frames of each value are solved together, as they would be alone
    (a frame's result does not depend on the frames solved beside it), so every frame equals its
    own scalar-exponent solution bit for bit.
    """
    p_frames = np.asarray(cost_exponent, dtype=float)
    if p_frames.ndim == 1:
        return _per_exponent(p_frames, arms, required_moment, capacity, pcsa, known_forces=known_forces,
                             enforce=enforce, axis=axis, reserve_weight=reserve_weight, reserve_tol_nm=reserve_tol_nm,
                             tol_nm=tol_nm, newton_iter=newton_iter, max_iter=max_iter, polish_iter=polish_iter)
    arms, M, cap, pcsa, known, p, dirs = _validate(
        arms, required_moment, capacity, pcsa, known_forces, float(p_frames), enforce, axis,
        reserve_weight)
    F, n, _ = arms.shape
    scale = pcsa * SIGMA_0_PA                                  # N per unit of x
    rhs3 = M - np.sum(arms * known[..., None], axis=1)         # (F, 3)
    B = np.matmul(arms, dirs.transpose(0, 2, 1)) * scale[..., None]   # (F, n, k)
    b = np.sum(rhs3[:, None, :] * dirs, axis=2)
    u = cap / scale
    w = float(reserve_weight)
    inv2w = 0.5 / w
    if p == 1.0:
        x, lam, tau_k, zl, zu, iters, conv = _linprog_frames(B, b, u, w)
    else:
        tol_p = tol_nm * (1.0 + np.max(np.abs(b), axis=1, initial=0.0))
        if newton_iter is None:
            newton_iter = 8 if n > 50 else 0
        x = np.zeros((F, n))
        lam = np.zeros((F, B.shape[2]))
        iters = np.zeros(F, dtype=int)
        conv = np.zeros(F, dtype=bool)
        polished = np.zeros(F, dtype=bool)       # finished by Newton (closed-form forces)
        ipm_done = np.zeros(F, dtype=bool)       # finished by the interior point
        zl_ipm = np.zeros((F, n))
        zu_ipm = np.zeros((F, n))
        if newton_iter > 0:
            x, lam, iters, conv = _dual_newton(B, b, u, p, inv2w, tol_p, int(newton_iter))
            polished[:] = conv
        rest = np.flatnonzero(~conv)
        if rest.size:
            pr = _two(rest)
            xr, lr, zlr, zur, itr, cr = _first(rest.size, _interior_point(
                B[pr], b[pr], u[pr], p, inv2w, (tol_p[pr], 1e-10, 1e-13), int(max_iter)))
            x[rest], lam[rest], conv[rest] = xr, lr, cr
            zl_ipm[rest], zu_ipm[rest], ipm_done[rest] = zlr, zur, True
            iters[rest] += itr
        stuck = np.flatnonzero(~conv)
        if stuck.size:
            # rare frames whose interior point stalls (huge reserve multipliers): solve with a
            # 100 times lighter reserve weight, scale the multipliers up and finish by Newton
            ps = _two(stuck)
            _, lr, _, _, itr, cr = _first(stuck.size, _interior_point(
                B[ps], b[ps], u[ps], p, 100 * inv2w, (tol_p[ps], 1e-10, 1e-13), int(max_iter)))
            sel = stuck[cr]
            iters[stuck] += itr
            if sel.size:
                pl = _two(sel)
                xp, lp, itp, cp = _first(sel.size, _dual_newton(
                    B[pl], b[pl], u[pl], p, inv2w, tol_p[pl], int(polish_iter), lam0=100.0 * _two(lr[cr])))
                ok = sel[cp]
                x[ok], lam[ok], conv[ok], polished[ok] = xp[cp], lp[cp], True, True
                iters[sel] += itp
        x = np.clip(x, 0.0, u)
        tau_k = lam * inv2w
        # polish: where the reserve is within tolerance, solve with the moment equations as hard
        # constraints (no reserve at all) by Newton steps from the multipliers found above
        small = np.flatnonzero(conv & (np.linalg.norm(np.einsum("fk,fki->fi", tau_k, dirs), axis=1)
                                       <= reserve_tol_nm))
        if small.size:
            pm = _two(small)
            xp, lp, itp, cp = _first(small.size, _dual_newton(B[pm], b[pm], u[pm], p, 0.0, tol_p[pm],
                                                              int(polish_iter), lam0=lam[pm]))
            ok = small[cp]
            x[ok], lam[ok], tau_k[ok] = xp[cp], lp[cp], 0.0
            iters[small] += itp
            polished[ok] = True
    s = np.sum(B * lam[:, None, :], axis=2)
    if p != 1.0:
        # bound multipliers: the interior point's own, or from stationarity where Newton finished
        zl, zu = _bound_multipliers(x, s, u, p)
        ipm = np.flatnonzero(~polished & ipm_done)
        zl[ipm], zu[ipm] = zl_ipm[ipm], zu_ipm[ipm]
    primal = b - np.sum(B * x[..., None], axis=1) - tau_k
    active = x * scale
    reserve = np.einsum("fk,fki->fi", tau_k, dirs)
    residual = rhs3 - np.sum(arms * active[..., None], axis=1) - reserve
    activation = np.where(cap > 0, active / np.where(cap > 0, cap, 1.0), 0.0)
    # KKT of the scaled problem: r_i = dcost/dx_i - B_i . lambda; bound multipliers z >= 0
    dcost, _ = _cost_derivatives(np.maximum(x, 1e-300), p)
    r = dcost - s
    norm = 1.0 + np.max(np.abs(s), axis=1, initial=0.0)[:, None]
    proj = (r - zl + zu) / norm
    compl = np.maximum(x * zl, (u - x) * zu) / norm
    return OptimisationResult(
        active_n=active, reserve_nm=reserve, activation=activation, residual_nm=residual,
        needs_reserve=np.linalg.norm(reserve, axis=1) > reserve_tol_nm,
        multipliers=np.einsum("fk,fki->fi", lam, dirs),
        objective=np.sum(x ** p, axis=1), iterations=iters, converged=conv,
        kkt_primal_nm=np.max(np.abs(primal), axis=1, initial=0.0),
        kkt_stationarity=np.max(np.abs(proj), axis=1, initial=0.0),
        kkt_complementarity=np.max(compl, axis=1, initial=0.0), enforced=dirs.copy())


def _per_exponent(p: np.ndarray, arms: ArrayLike, required: ArrayLike, capacity: ArrayLike, pcsa: ArrayLike, *,
                  known_forces: ArrayLike | None, axis: ArrayLike | None, **options: Any) -> OptimisationResult:
    """:func:`static_optimisation` with one cost exponent per frame: each value's frames solved apart."""
    arms = np.asarray(arms, dtype=float)
    F = arms.shape[0]
    if p.shape != (F,):
        raise InputError(f"expected a number or shape ({F},), got {p.shape}", field="cost_exponent")
    values = np.unique(p)
    if values.size == 1:
        return static_optimisation(arms, required, capacity, pcsa, known_forces=known_forces, axis=axis,
                                   cost_exponent=float(values[0]), **options)
    required, capacity, pcsa = (np.asarray(a, dtype=float) for a in (required, capacity, pcsa))
    per_frame = {"known": None if known_forces is None else np.asarray(known_forces, dtype=float),
                 "axis": None if axis is None or np.ndim(axis) == 1 else np.asarray(axis, dtype=float),
                 "pcsa": pcsa if pcsa.ndim == 2 else None}
    out: dict[str, np.ndarray] = {}
    for value in values:
        sel = np.flatnonzero(p == value)
        res = static_optimisation(
            arms[sel], required[sel], capacity[sel], pcsa if per_frame["pcsa"] is None else pcsa[sel],
            known_forces=None if per_frame["known"] is None else per_frame["known"][sel],
            axis=axis if per_frame["axis"] is None else per_frame["axis"][sel], cost_exponent=float(value), **options)
        for f in fields(OptimisationResult):
            got = getattr(res, f.name)
            if f.name not in out:
                out[f.name] = np.empty((F, *got.shape[1:]), dtype=got.dtype)
            out[f.name][sel] = got
    return OptimisationResult(**out)
