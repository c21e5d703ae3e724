"""Three-element Hill model (Eqs. 6.6-6.13, 8.4, 8.7) against Table 8.7 and analytic properties."""

import numpy as np
import pytest

from msk_pipeline.core import hill
from msk_pipeline.core.model import HillParameters

# Table 8.7 inputs per part: c_fast, l_fib (m), c_mvl, F_max (N), L_opt (m)
PARTS = {
    "acromial": dict(c_fast=0.467, l_fib=0.108, c_mvl=1.4, f_max=1142.6, l_opt=0.165),
    "clavicular": dict(c_fast=0.390, l_fib=0.098, c_mvl=1.4, f_max=1142.6, l_opt=0.194),
    "scapular": dict(c_fast=0.390, l_fib=0.137, c_mvl=1.4, f_max=259.9, l_opt=0.191),
}
# Table 8.7 derived rows (printed with three decimals)
DERIVED = {
    "acromial": dict(c_short=0.287, c_leng=0.089, v_max=0.619, k_de=230.980),
    "clavicular": dict(c_short=0.256, c_leng=0.082, v_max=0.504, k_de=196.860),
    "scapular": dict(c_short=0.256, c_leng=0.082, v_max=0.704, k_de=44.780),
}
HALF_LAST_DIGIT = 0.5e-3


def _derived(part):
    p = PARTS[part]
    cs = hill.c_short(p["c_fast"])
    return dict(c_short=cs, c_leng=hill.c_leng(p["c_mvl"], cs), v_max=hill.v_max(p["l_fib"], p["c_fast"]),
                k_de=hill.k_de(p["f_max"], p["l_opt"]))


@pytest.mark.parametrize("part, name", [
    (part, name) for part in PARTS for name in ("c_short", "c_leng", "v_max", "k_de")
    if (part, name) != ("scapular", "k_de")])      # thesis slip: test_scapular_k_de_...
def test_table_8_7_derived(part, name):
    got = float(_derived(part)[name])
    want = DERIVED[part][name]
    # 0.5 %, or the rounding of the printed value where that is coarser (C_leng = 0.0815 -> 0.082)
    assert abs(got - want) <= max(0.005 * want, HALF_LAST_DIGIT), (got, want)


def test_scapular_k_de_uses_clavicular_l_opt():
    """Table 8.7's scapular k_DE (44.78) is Eq. 8.7 with the clavicular L_opt (~0.1935 m)."""
    p = PARTS["scapular"]
    own = float(hill.k_de(p["f_max"], p["l_opt"]))
    assert abs(own / 44.78 - 1) > 0.01                       # 45.36: 1.3 % off with its own L_opt
    assert float(hill.k_de(p["f_max"], 0.1935)) == pytest.approx(44.78, rel=5e-4)
    # and the clavicular value itself is reproduced better by L_opt = 0.1935 than by 0.194
    cl = PARTS["clavicular"]
    assert abs(hill.k_de(cl["f_max"], 0.1935) / 196.86 - 1) < abs(hill.k_de(cl["f_max"], 0.194) / 196.86 - 1)


def test_force_velocity_slope_continuous_at_zero():
    """Eq. 6.10 makes the slope of F_v continuous at v_n = 0 (checked by one-sided differences)."""
    for part in PARTS:
        d = _derived(part)
        h = 1e-7
        def f(v, d=d, part=part):
            return hill.force_velocity(v, 1.0, d["c_short"], d["c_leng"], PARTS[part]["c_mvl"])

        left = (f(0.0) - f(-h)) / h
        right = (f(h) - f(0.0)) / h
        assert right == pytest.approx(left, rel=1e-5)
        assert float(f(0.0)) == 1.0


def test_force_velocity_limits_and_monotonicity():
    d = _derived("acromial")
    v = np.linspace(-1.5, 5.0, 2001) * float(d["v_max"])
    fv = hill.force_velocity(v, d["v_max"], d["c_short"], d["c_leng"], 1.4)
    assert np.all(fv[v <= -d["v_max"]] == 0.0)
    assert np.all(np.diff(fv) >= -1e-15)                     # non-decreasing in v
    assert np.all(fv <= 1.4)
    assert float(hill.force_velocity(1e9, 1.0, 0.3, 0.09, 1.4)) == pytest.approx(1.4, rel=1e-6)
    # continuity at v_n = -1
    assert float(hill.force_velocity(-1 + 1e-9, 1.0, 0.3, 0.09, 1.4)) == pytest.approx(0.0, abs=1e-7)


def test_force_length_shape():
    f_max, l_opt, c_sh = 163.2, 0.165, 0.4
    assert float(hill.force_length(l_opt, f_max, l_opt, c_sh)) == pytest.approx(f_max)
    for L in (l_opt * (1 - c_sh), l_opt * (1 + c_sh)):
        assert float(hill.force_length(L, f_max, l_opt, c_sh)) == pytest.approx(f_max / np.e)
    L = np.linspace(0.05, 0.3, 501)
    fl = hill.force_length(L, f_max, l_opt, c_sh)
    assert L[np.argmax(fl)] == pytest.approx(l_opt, abs=L[1] - L[0])


def test_passive_force():
    f_max, c_pe, l_ofib, pe_max = 1142.6, 5.0, 0.151, 0.6
    at_pe_max = hill.passive_force(l_ofib * (1 + pe_max), f_max, c_pe, l_ofib, pe_max)
    assert float(at_pe_max) == pytest.approx(f_max)           # PE_max: elongation at F_max
    L = np.linspace(0.1, 0.25, 301)
    fp = hill.passive_force(L, f_max, c_pe, l_ofib, pe_max)
    assert np.all(fp[L <= l_ofib] == 0.0)
    assert np.all(fp[L > l_ofib] > 0.0) and np.all(np.diff(fp) >= 0)
    # continuous at L_ofib
    assert float(hill.passive_force(l_ofib + 1e-9, f_max, c_pe, l_ofib, pe_max)) < 1e-4


def _params(n):
    rng = np.random.default_rng(3)
    return HillParameters(f_max=rng.uniform(30, 200, n), c_fast=rng.uniform(0.3, 0.5, n),
                          l_fib=rng.uniform(0.09, 0.14, n), c_mvl=np.full(n, 1.4), c_pe=np.full(n, 5.0),
                          c_sh=np.full(n, 0.4), l_ofib=rng.uniform(0.15, 0.18, n),
                          l_opt=rng.uniform(0.16, 0.2, n), pe_max=np.full(n, 0.6))


def test_hill_forces_vectorised_matches_scalar_calls():
    n, F = 5, 7
    hp = _params(n)
    rng = np.random.default_rng(4)
    L = rng.uniform(0.12, 0.26, (F, n))
    v = rng.uniform(-0.8, 0.8, (F, n))
    out = hill.hill_forces(L, v, hp)
    d = hill.derive(hp)
    for f in range(F):
        for i in range(n):
            cap = float(hill.force_length(L[f, i], hp.f_max[i], hp.l_opt[i], hp.c_sh[i])
                        * hill.force_velocity(v[f, i], d.v_max[i], d.c_short[i], d.c_leng[i], hp.c_mvl[i]))
            assert out.capacity_n[f, i] == pytest.approx(cap, rel=1e-12, abs=1e-12)
            assert out.damping_n[f, i] == pytest.approx(d.k_de[i] * v[f, i])
            pe = float(hill.passive_force(L[f, i], hp.f_max[i], hp.c_pe[i], hp.l_ofib[i], hp.pe_max[i]))
            assert out.passive_n[f, i] == pytest.approx(pe, rel=1e-12, abs=1e-12)
    assert np.all(out.capacity_n >= 0) and np.all(out.capacity_n <= 1.4 * hp.f_max + 1e-9)


def test_k_de_shares_add_up():
    """k_DE is linear in F_max, so equal line shares of a part sum to the part's value."""
    part = PARTS["acromial"]
    shares = hill.k_de(np.full(7, part["f_max"] / 7), part["l_opt"])
    assert float(np.sum(shares)) == pytest.approx(float(hill.k_de(part["f_max"], part["l_opt"])))
