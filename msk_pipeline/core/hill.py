"""Three-element Hill muscle model (thesis Sections 6.2 and 8.4, Eqs. 6.6-6.13, 8.4, 8.7).

``F_Mus = F_CE + F_PE + F_DE`` with the contractile force
``F_CE = N_a F_L(L) F_v(v)`` (Eq. 6.7; ``F_L`` of Eq. 6.8 already contains
``F_max``), the passive spring ``F_PE`` (Eq. 6.12, zero for ``L <= L_ofib``)
and the linear dashpot ``F_DE = k_DE v`` (Eq. 6.13).  Velocities are in m/s,
positive when the line lengthens; ``v_n = v / v_max``.  All functions broadcast
over any leading shape, e.g. (frames, lines) against per-line (lines,)
parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msk_pipeline.core.model import HillParameters

#: a scalar or an array of them (the functions broadcast)
Num = np.ndarray | float

# --- derived parameters (Table 8.7) -------------------------------------------------------

def c_short(c_fast: Num) -> np.ndarray:
    """Hill shape parameter for shortening, Eq. 8.4: ``0.1 + 0.4 C_fast``.

    >>> round(float(c_short(0.467)), 4)
    0.2868
    """
    return 0.1 + 0.4 * np.asarray(c_fast, dtype=float)


def c_leng(c_mvl: Num, c_short_value: Num) -> np.ndarray:
    """Lengthening shape parameter, Eq. 6.10: ``(C_mvl - 1) / (1 + 1 / C_short)``.

    Chosen so that the slope of ``F_v`` is continuous at ``v_n = 0``.

    >>> round(float(c_leng(1.4, 0.2868)), 4)
    0.0892
    """
    cs = np.asarray(c_short_value, dtype=float)
    return (np.asarray(c_mvl, dtype=float) - 1.0) / (1.0 + 1.0 / cs)


def v_max(l_fib: Num, c_fast: Num) -> np.ndarray:
    """Maximal shortening velocity in m/s, Eq. 6.11: ``2 l_fib + 8 l_fib C_fast`` (l_fib in m).

    >>> round(float(v_max(0.108, 0.467)), 4)
    0.6195
    """
    l_fib = np.asarray(l_fib, dtype=float)
    return 2.0 * l_fib + 8.0 * l_fib * np.asarray(c_fast, dtype=float)


def k_de(f_max: Num, l_opt: Num) -> np.ndarray:
    """Dashpot coefficient in N s/m, Eq. 8.7 read as ``0.3 F_max 0.25 / (l_opt 2.25)``.

    ``F_max`` in N, ``l_opt`` in m (the reading of seed/README; it reproduces Table 8.7).

    >>> round(float(k_de(1142.6, 0.165)), 2)
    230.83
    """
    return 0.3 * np.asarray(f_max, dtype=float) * 0.25 / (np.asarray(l_opt, dtype=float) * 2.25)


@dataclass(frozen=True)
class DerivedHill:
    """Derived Hill parameters, per line (shape (n,)): Eqs. 8.4, 6.10, 6.11, 8.7."""

    c_short: np.ndarray   # -
    c_leng: np.ndarray    # -
    v_max: np.ndarray     # m/s
    k_de: np.ndarray      # N s/m (from the line's share of F_max)


def derive(hill: HillParameters) -> DerivedHill:
    """Derived parameters of every line from its :class:`HillParameters`."""
    cs = c_short(hill.c_fast)
    return DerivedHill(c_short=cs, c_leng=c_leng(hill.c_mvl, cs),
                       v_max=v_max(hill.l_fib, hill.c_fast), k_de=k_de(hill.f_max, hill.l_opt))


# --- characteristics ----------------------------------------------------------------------

def force_length(length_m: Num, f_max: Num, l_opt: Num, c_sh: Num) -> np.ndarray:
    """Active force-length characteristic in N, Eq. 6.8 (includes ``F_max``).

    ``F_max exp(-((L / L_opt - 1) / C_sh)^2)``.

    >>> float(force_length(0.165, 1000.0, 0.165, 0.4))
    1000.0
    """
    x = (np.asarray(length_m, dtype=float) / l_opt - 1.0) / c_sh
    return np.asarray(f_max, dtype=float) * np.exp(-x * x)


def force_velocity(velocity_m_s: Num, v_max_m_s: Num, c_short_value: Num,
                   c_leng_value: Num, c_mvl: Num) -> np.ndarray:
    """Force-velocity factor (dimensionless), Eq. 6.9, with ``v_n = v / v_max``.

    0 for ``v_n <= -1``; ``C_short (1 + v_n) / (C_short - v_n)`` for ``-1 < v_n <= 0``;
    ``(C_leng + C_mvl v_n) / (C_leng + v_n)`` for ``v_n > 0`` (lengthening).

    >>> [round(float(force_velocity(v, 1.0, 0.256, 0.0815, 1.4)), 4) for v in (-2.0, 0.0, 1e9)]
    [0.0, 1.0, 1.4]
    """
    vn = np.asarray(velocity_m_s, dtype=float) / v_max_m_s
    cs = np.broadcast_to(np.asarray(c_short_value, dtype=float), vn.shape)
    cl = np.broadcast_to(np.asarray(c_leng_value, dtype=float), vn.shape)
    cm = np.broadcast_to(np.asarray(c_mvl, dtype=float), vn.shape)
    out = np.zeros_like(vn)
    short = (vn > -1.0) & (vn <= 0.0)
    leng = vn > 0.0
    out[short] = cs[short] * (1.0 + vn[short]) / (cs[short] - vn[short])
    out[leng] = (cl[leng] + cm[leng] * vn[leng]) / (cl[leng] + vn[leng])
    return out


def passive_force(length_m: Num, f_max: Num, c_pe: Num, l_ofib: Num, pe_max: Num) -> np.ndarray:
    """Passive parallel-element force in N, Eq. 6.12; zero for ``L <= L_ofib`` (Section 8.4).

    ``F_max / (exp(C_PE) - 1) (exp(C_PE x / (L_ofib PE_max)) - 1)`` with ``x = L - L_ofib``;
    it equals ``F_max`` at ``x = L_ofib PE_max``.

    >>> float(passive_force(0.15, 500.0, 5.0, 0.2, 0.6))
    0.0
    """
    x = np.maximum(np.asarray(length_m, dtype=float) - l_ofib, 0.0)
    c_pe = np.asarray(c_pe, dtype=float)
    return np.asarray(f_max, dtype=float) / np.expm1(c_pe) * np.expm1(c_pe * x / (l_ofib * pe_max))


def damping_force(velocity_m_s: Num, k_de_n_s_m: Num) -> np.ndarray:
    """Damping force in N, Eq. 6.13: ``k_DE v`` (negative while the line shortens)."""
    return np.asarray(k_de_n_s_m, dtype=float) * np.asarray(velocity_m_s, dtype=float)


@dataclass(frozen=True)
class HillForces:
    """Hill forces per frame and line (shape (F, n)), SI units."""

    force_length_n: np.ndarray    # F_L (Eq. 6.8), N
    force_velocity: np.ndarray    # F_v (Eq. 6.9), -
    capacity_n: np.ndarray        # F_L F_v: the active force at N_a = 1, N
    passive_n: np.ndarray         # F_PE, N
    damping_n: np.ndarray         # F_DE, N


def hill_forces(lengths_m: Num, velocities_m_s: Num, hill: HillParameters) -> HillForces:
    """Active capacity, passive and damping forces of every line at lengths and velocities.

    ``lengths_m`` and ``velocities_m_s`` have shape (F, n) (or anything ending in n);
    the per-line parameters come from ``hill`` (``f_max`` is the line's share).

    >>> import numpy as np
    >>> one = lambda v: np.array([v])
    >>> h = HillParameters(f_max=one(100.0), c_fast=one(0.39), l_fib=one(0.1), c_mvl=one(1.4),
    ...     c_pe=one(5.0), c_sh=one(0.4), l_ofib=one(0.2), l_opt=one(0.2), pe_max=one(0.6))
    >>> out = hill_forces(np.array([[0.2]]), np.array([[0.0]]), h)
    >>> float(out.capacity_n[0, 0]), float(out.passive_n[0, 0]), float(out.damping_n[0, 0])
    (100.0, 0.0, 0.0)
    """
    L = np.asarray(lengths_m, dtype=float)
    v = np.asarray(velocities_m_s, dtype=float)
    d = derive(hill)
    f_l = force_length(L, hill.f_max, hill.l_opt, hill.c_sh)
    f_v = force_velocity(v, d.v_max, d.c_short, d.c_leng, hill.c_mvl)
    return HillForces(force_length_n=f_l, force_velocity=f_v, capacity_n=f_l * f_v,
                      passive_n=passive_force(L, hill.f_max, hill.c_pe, hill.l_ofib, hill.pe_max),
                      damping_n=damping_force(v, d.k_de))
