"""Ellipsoid wrap (discrete geodesic, coarse-to-fine Newton): analytic principal ellipses,
convergence in the number of nodes, the single-level multi-start it replaces, a movement."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ellipeinc

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.moment_arms import geometric_moment_arm
from msk_pipeline.core.obstacle_set import Obstacles, default_obstacles
from msk_pipeline.core.paths.obstacle_set import obstacle_set_paths
from msk_pipeline.core.wrap import ellipsoid as ell_mod
from msk_pipeline.core.wrap.ellipsoid import wrap_ellipsoid
from tests.test_obstacle_set import check_virtual_work


def ellipse_arc(t1, t2, a, b):
    """Arc length of ``(a cos t, b sin t)`` from t1 to t2 > t1 (an incomplete elliptic integral)."""
    if a <= b:       # ds = b sqrt(1 - m sin^2 t)
        m = 1.0 - (a / b) ** 2
        return b * (ellipeinc(t2, m) - ellipeinc(t1, m))
    m = 1.0 - (b / a) ** 2   # ds = a sqrt(1 - m cos^2 t) = a sqrt(1 - m sin^2 (t - pi/2))
    return a * (ellipeinc(t2 - np.pi / 2, m) - ellipeinc(t1 - np.pi / 2, m))


def ellipse_wrap(p, s, a, b):
    """Shortest path from p to s (2-D) around the ellipse ``x^2/a^2 + y^2/b^2 = 1``, by hand.

    The tangent points seen from ``e`` have ``cos(t - alpha) = 1/rho`` (the polar line,
    ``alpha``, ``rho``: polar angle and radius of ``(e_x / a, e_y / b)``); of the two ways round
    the shorter.  Returns length, arc length, tangent point on the ``p`` side.
    """
    def point(t):
        return np.array([a * np.cos(t), b * np.sin(t)])

    def tangent(t):
        return np.array([-a * np.sin(t), b * np.cos(t)])

    def tangent_params(e):
        alpha = np.arctan2(e[1] / b, e[0] / a)
        d = np.arccos(1.0 / np.hypot(e[0] / a, e[1] / b))
        return alpha - d, alpha + d

    best = None
    for sense in (1.0, -1.0):       # +1: t increasing from Q to T
        tq = [t for t in tangent_params(p) if sense * np.dot(point(t) - p, tangent(t)) > 0][0]
        tt = [t for t in tangent_params(s) if sense * np.dot(s - point(t), tangent(t)) > 0][0]
        span = (sense * (tt - tq)) % (2 * np.pi)
        lo, hi = (tq, tq + span) if sense > 0 else (tq - span, tq)
        arc = ellipse_arc(lo, hi, a, b)
        total = np.linalg.norm(point(tq) - p) + arc + np.linalg.norm(s - point(tt))
        if best is None or total < best[0]:
            best = (total, arc, point(tq))
    return best


# (semi-axes, plane axes (i, j), P and S in that plane): each path lies in a principal plane
# (a symmetry plane, so the geodesic stays in it) and the third semi-axis is the one it does not
# go round: the in-plane path is the shortest.
PRINCIPAL = [
    pytest.param((1.0, 0.75, 1.5), (0, 1), (-0.4, 1.9), (0.3, -1.7), id="triaxial-equator"),
    pytest.param((1.2, 1.2, 0.7), (0, 2), (1.9, 0.5), (-1.7, 0.3), id="oblate-meridian-over-pole"),
    pytest.param((0.8, 0.8, 1.4), (0, 2), (1.2, 1.2), (-1.1, 1.1), id="prolate-meridian-over-tip"),
]


@pytest.mark.parametrize(("semi", "plane", "p2", "s2"), PRINCIPAL)
def test_principal_ellipse_is_the_elliptic_integral(semi, plane, p2, s2):
    semi = np.asarray(semi)
    i, j = plane
    a, b = semi[i], semi[j]
    length, arc, q2 = ellipse_wrap(np.asarray(p2), np.asarray(s2), a, b)
    p, s = np.zeros(3), np.zeros(3)
    p[[i, j]], s[[i, j]] = p2, s2
    kappa = max(a / b**2, b / a**2)                     # largest curvature of the ellipse
    errs = []
    for nodes in (25, 49):
        w = wrap_ellipsoid(p, s, semi, nodes=nodes)
        assert w.active and not w.flags & PathFlag.NOT_CONVERGED
        # chords of the ellipse: never longer, short by < arc (h kappa)^2 / 24
        err = length - float(w.length)
        h = arc / (nodes - 1)
        assert -1e-12 < err < 1.05 * arc * (h * kappa) ** 2 / 24 + 1e-12
        q = np.delete(w.q, [i, j])
        assert abs(q[0]) < 1e-12                            # stays in the plane
        assert np.linalg.norm(w.q[[i, j]] - q2) < 2 * h * h * kappa
        errs.append(err)
    assert 3.0 < errs[0] / errs[1] < 5.0                   # second order: half the spacing, a quarter


def random_wraps(n, rng, scale=1.0):
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = d * rng.uniform(1.3, 2.5, (n, 1))
    s = -d * rng.uniform(1.3, 2.5, (n, 1)) + 0.6 * rng.normal(size=(n, 3))
    return p * scale, s * scale


def test_more_nodes_converge_to_the_same_geodesic():
    # an independent discretisation: 97 nodes (four times finer) as the reference
    rng = np.random.default_rng(11)
    semi = np.array([1.0, 0.8, 1.2])
    p, s = random_wraps(40, rng)
    w = wrap_ellipsoid(p, s, semi, nodes=25)
    ref = wrap_ellipsoid(p, s, semi, nodes=97)
    assert np.array_equal(w.active, ref.active) and w.active.sum() > 30
    ok = w.active                                       # nearly opposite ones (ambiguous) included
    assert not np.any((w.flags | ref.flags) & PathFlag.NOT_CONVERGED)
    kappa = semi.max() / semi.min() ** 2                    # largest normal curvature
    h = ref.arc / 24
    err = ref.length - w.length
    assert np.all(err[ok] > -1e-12)
    assert np.all(err[ok] < 1.05 * ref.arc[ok] * (h[ok] * kappa) ** 2 / 24 + 1e-12)
    # the tangent point and the direction of the straight part (virtual work) agree to O(h^2)
    assert np.all(np.linalg.norm(w.q - ref.q, axis=-1)[ok] < 2 * (h[ok] ** 2) * kappa)
    assert np.all(np.linalg.norm(w.dir_p - ref.dir_p, axis=-1)[ok] < 2 * (h[ok] * kappa) ** 2)


def single_level(p, s, semi, nodes):
    """The previous solver: every start (main and extra) solved at ``nodes`` nodes directly."""
    a = np.broadcast_to(semi, p.shape)
    sph = ell_mod.wrap_sphere(p / a, s / a, 1.0, arc_points=2)
    idx = np.flatnonzero(sph.active & (sph.arc >= 1e-3))
    p, s, a = p[idx], s[idx], a[idx]
    pu, su = p / a, s / a
    cosang = (pu * su).sum(-1) / (np.linalg.norm(pu, axis=-1) * np.linalg.norm(su, axis=-1))
    near = np.flatnonzero(cosang < np.cos(np.radians(150.0)))
    owner, x0 = ell_mod._starts(pu, su, a, near, nodes)
    x, conv = ell_mod._ellipsoid_newton(p[owner], s[owner], a[owner], x0, tol=1e-11, max_iter=150)
    f = np.where(conv, ell_mod._ellipsoid_objective(x, p[owner], s[owner], nodes - 1), np.inf)
    return idx, f[ell_mod._first_best(owner, f, len(p))], near.size


@pytest.mark.parametrize("semi", [(1.0, 0.8, 1.2), (1.0, 1.0, 0.6), (0.7, 1.0, 1.0)])
def test_coarse_to_fine_finds_the_single_level_solution(semi):
    # the coarse level only changes the way to the nodes-node solution, not the solution
    rng = np.random.default_rng(5)
    semi = np.asarray(semi)
    p, s = random_wraps(60, rng)
    w = wrap_ellipsoid(p, s, semi, nodes=25)
    idx, f_ref, n_near = single_level(p, s, semi, 25)
    assert n_near > 5                                   # the extra starts are exercised
    assert np.all(np.isfinite(f_ref))
    assert np.max(np.abs(w.length[idx] - f_ref)) < 1e-12


def bench_ellipsoid(model):
    """The ellipsoid of benchmarks/bench_obstacle_set.py: all lines, centred 10 mm off the GH centre."""
    return Obstacles.build([{"kind": "ellipsoid", "centre_h": model.gh_h + [0.01, 0.0, 0.0],
                             "semi_axes": [0.04, 0.036, 0.044], "axes_h": np.eye(3)}],
                           np.zeros(model.n_lines, dtype=int))


def steady_contact(flags):
    """Windows of four frames i .. i+3 that all wrap or all do not (F-3,)."""
    lift = (flags & PathFlag.LIFT_OFF).astype(bool)
    return (lift[:-3] == lift[1:-2]) & (lift[1:-2] == lift[2:-1]) & (lift[2:-1] == lift[3:])


def test_benchmark_movement_length_and_derivative_continuous(thesis_model):
    model = thesis_model
    step = 0.1
    kin = movement_kinematics("abduction", step_deg=step)
    r = obstacle_set_paths(model, kin.rotation, obstacles=bench_ellipsoid(model))
    # line 5's origin enters this ellipsoid from 20.1 deg (flagged, straight): a configuration
    # error, not a test of continuity; the other lines, every frame (ambiguous ones included)
    inside = (r.flags & PathFlag.INSIDE_OBSTACLE).astype(bool).any(axis=0)
    assert inside.sum() <= 1
    lines = np.flatnonzero(~inside)
    flags, lengths = r.flags[:, lines], r.lengths[:, lines]
    assert not np.any(flags & PathFlag.NOT_CONVERGED)
    assert (~(flags & PathFlag.LIFT_OFF).astype(bool)).mean() > 0.3
    assert (flags & PathFlag.AMBIGUOUS).astype(bool).any()
    # the length is 1-Lipschitz in the origin, which moves |O| d_theta
    bound = np.linalg.norm(model.origin_g[lines], axis=1) * np.radians(step) * (1 + 1e-9) + 1e-12
    assert np.all(np.abs(np.diff(lengths, axis=0)) <= bound)
    # its derivative, the moment arm (virtual work, from the path): no kinks, i.e. its second
    # differences stay below three times the largest over the default sphere (closed form,
    # 39 mm at the GH centre; this ellipsoid 36-44 mm, 10 mm off): 3.4 um at 0.1 deg steps,
    # where a switch to another geodesic or a stalled Newton would leave tens of um
    arm = geometric_moment_arm(r.arms, kin.axis)[:, lines]
    sph = obstacle_set_paths(model, kin.rotation, obstacles=default_obstacles(model))
    arm_s = geometric_moment_arm(sph.arms, kin.axis)
    ok, ok_s = steady_contact(flags), steady_contact(sph.flags)
    assert ok.mean() > 0.95
    lim = 3.0 * np.abs(np.diff(arm_s, 2, axis=0))[:-1][ok_s].max()
    assert np.all(np.abs(np.diff(arm, 2, axis=0))[:-1][ok] <= lim)
    assert np.all(np.abs(np.diff(arm, 2, axis=0))[1:][ok] <= lim)


def test_benchmark_movement_virtual_work_every_frame(thesis_model):
    # to the discretisation (the polar-plane multiplier, docstring of wrap_ellipsoid)
    check_virtual_work(thesis_model, movement_kinematics("abduction", step_deg=1.0), bench_ellipsoid(thesis_model),
                       1e-2, tol=2e-5)
