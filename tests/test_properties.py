"""Property-based tests (hypothesis) of the wrapping geometry.

``msk_pipeline.core.wrap.torus.wrap_side`` and ``msk_pipeline.core.paths.compute_paths``
get random attachments, torus centres and radii, with weight on the
near-degenerate ones: attachments on the torus axis, on the wrapping sphere,
in the torus plane, at the torus centre, very far away, and radii from 1 um
to 1 km.  Invariants checked (each follows from geometry, not from the code):

* every output is finite (never a NaN);
* the path from P to the torus centre C is at least |P - C| long and at most
  |P - O_s| + pi R (a tangent no longer than the distance to the sphere
  centre, plus at most half a great circle);
* where regular, the segment P -> Q is tangent to the circle at Q (Q on the
  circle, (Q - O_s) . (P - Q) = 0) and the returned direction is (P - Q)/|P - Q|;
* the flags say what the input is: PathFlag.INSIDE_SPHERE iff |P - O_s| < R, PathFlag.ON_AXIS
  iff P is on the torus axis;
* symmetries: mirror in the torus plane, rotation about the torus axis and
  uniform scaling leave the length unchanged (scaled);
* the arc agrees with the restored Eq. 7.9 and its polyline starts at Q and ends at C;
* whole paths: length >= |origin - C| + |C - insertion| >= |origin - insertion|
  with the torus centre actually used, polylines from origin to insertion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from msk_pipeline.core.flags import PathFlag  # noqa: E402
from msk_pipeline.core.wrap.torus import arc_length_law_of_cosines, wrap_side  # noqa: E402

SETTINGS = settings(max_examples=300, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

unit_floats = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, allow_infinity=False)
radii = st.floats(min_value=-6.0, max_value=3.0).map(lambda e: 10.0 ** e)        # 1 um .. 1 km
azimuths = st.floats(min_value=-math.pi, max_value=math.pi)


def _point(d: float, z: float, az: float) -> np.ndarray:
    return np.array([d * math.cos(az), d * math.sin(az), z])


@st.composite
def attachments(draw):
    """(P in the torus frame, R, kind) with weight on the degenerate kinds."""
    R = draw(radii)
    az = draw(azimuths)
    kind = draw(st.sampled_from(["general", "far", "on_axis", "near_axis", "on_sphere", "near_sphere",
                                 "in_plane", "at_centre", "plane_inside"]))
    if kind == "general":
        d = R * draw(st.floats(min_value=0.0, max_value=5.0))
        z = R * draw(st.floats(min_value=-5.0, max_value=5.0))
    elif kind == "far":
        d = R * draw(st.floats(min_value=10.0, max_value=1e6))
        z = R * draw(st.floats(min_value=-1e6, max_value=1e6))
    elif kind == "on_axis":
        d = 0.0
        z = R * draw(st.floats(min_value=-5.0, max_value=5.0))
    elif kind == "near_axis":
        d = R * draw(st.sampled_from([1e-15, 1e-13, 1e-11, 1e-9, 1e-6]))
        z = R * draw(st.floats(min_value=-5.0, max_value=5.0))
    elif kind in ("on_sphere", "near_sphere"):
        # |P - O_s| = R (1 + eps): a point of the wrapping sphere's great circle in P's plane
        eps = 0.0 if kind == "on_sphere" else draw(st.sampled_from([-1e-9, -1e-12, 1e-12, 1e-9, 1e-6]))
        phi = draw(st.floats(min_value=-math.pi, max_value=math.pi))
        rho = R * (1.0 + eps)
        d = R - rho * math.cos(phi)          # circle coordinate px = R - d = rho cos(phi)
        z = rho * math.sin(phi)
        if d < 0:                            # the far side of the axis: same point, other azimuth
            d, az = -d, az + math.pi
    elif kind == "in_plane":
        d = R * draw(st.floats(min_value=0.0, max_value=50.0))
        z = 0.0
    elif kind == "plane_inside":
        d = R * draw(st.floats(min_value=1e-6, max_value=2.0))
        z = R * draw(st.sampled_from([0.0, 1e-12, -1e-12]))
    else:   # at_centre: the attachment is the torus centre itself
        d, z = 0.0, 0.0
    return _point(d, z, az), R, kind


def _geometry(p, R):
    """Independent reference quantities: horizontal distance, distance to the sphere centre."""
    d = math.hypot(p[0], p[1])
    u = p[:2] / d if d > 0 else np.array([1.0, 0.0])
    o_s = np.array([R * u[0], R * u[1], 0.0])
    return d, o_s, float(np.linalg.norm(p - o_s))


def _all_finite(side) -> bool:
    return all(np.isfinite(np.asarray(getattr(side, name), dtype=float)).all()
               for name in ("straight", "arc", "tangent_point", "direction", "arc_start", "arc_sweep",
                            "sphere_center", "e1"))


@SETTINGS
@given(attachments())
def test_wrap_outputs_are_finite_and_bounded(case):
    p, R, _ = case
    side = wrap_side(p, np.array(R))
    assert _all_finite(side), "wrap_side returned a NaN or infinity"
    d, o_s, dist_sphere = _geometry(p, R)
    length = float(side.length)
    scale = max(np.linalg.norm(p), R)
    # never shorter than the straight distance to the torus centre C (the torus-frame origin)
    assert length >= np.linalg.norm(p) - 1e-9 * scale
    if not side.flags & PathFlag.ON_AXIS:
        # a tangent no longer than |P - O_s|, then at most half a great circle
        assert length <= dist_sphere + math.pi * R + 1e-9 * scale
    assert float(side.straight) >= 0.0 and float(side.arc) >= 0.0
    assert abs(float(side.arc_sweep)) <= math.pi * (1 + 1e-12)
    assert abs(np.linalg.norm(side.direction) - 1.0) < 1e-9


@SETTINGS
@given(attachments())
def test_flags_name_the_degenerate_cases(case):
    p, R, kind = case
    side = wrap_side(p, np.array(R))
    d, o_s, dist_sphere = _geometry(p, R)
    flags = int(side.flags)
    if kind in ("on_axis", "at_centre"):
        assert flags & PathFlag.ON_AXIS
    if d > 1e-9 * R:
        assert not flags & PathFlag.ON_AXIS
    if not flags & PathFlag.ON_AXIS:
        if dist_sphere < R * (1 - 1e-9):
            assert flags & PathFlag.INSIDE_SPHERE, "attachment inside the sphere but not flagged"
        if dist_sphere > R * (1 + 1e-9):
            assert not flags & PathFlag.INSIDE_SPHERE, "attachment outside the sphere but flagged inside"
    if kind == "at_centre":
        assert float(side.length) == 0.0


@SETTINGS
@given(attachments())
def test_tangency_where_regular(case):
    p, R, _ = case
    side = wrap_side(p, np.array(R))
    assume(int(side.flags) == 0)
    d, o_s, dist_sphere = _geometry(p, R)
    assume(dist_sphere > R * (1 + 1e-6))
    q = side.tangent_point
    np.testing.assert_allclose(side.sphere_center, o_s, atol=1e-12 * max(R, d))
    # Q on the circle of radius R about O_s, in the vertical plane through P and the axis
    assert abs(np.linalg.norm(q - o_s) - R) <= 1e-9 * dist_sphere
    assert abs(q[0] * p[1] - q[1] * p[0]) <= 1e-9 * dist_sphere * max(d, R)
    seg = p - q
    s = np.linalg.norm(seg)
    assert abs(s - float(side.straight)) <= 1e-9 * dist_sphere
    # tangent: the radius at Q is perpendicular to the segment P -> Q
    assert abs(np.dot(q - o_s, seg)) <= 1e-7 * R * max(s, R)
    if s > 1e-6 * R:
        np.testing.assert_allclose(side.direction, seg / s, atol=1e-6)
    # the arc: restored Eq. 7.9 from the chord Q -> C, and its polyline runs from Q to C
    np.testing.assert_allclose(float(arc_length_law_of_cosines(q, np.zeros(3), R)), float(side.arc),
                               rtol=1e-6, atol=1e-7 * R)
    pts = side.arc_points(9)
    np.testing.assert_allclose(pts[0], q, atol=1e-9 * dist_sphere)
    np.testing.assert_allclose(pts[-1], np.zeros(3), atol=1e-9 * dist_sphere)
    assert np.allclose(np.linalg.norm(pts - o_s, axis=-1), R, rtol=1e-9)


@SETTINGS
@given(attachments(), azimuths, st.floats(min_value=-3.0, max_value=3.0).map(lambda e: 10.0 ** e))
def test_length_is_symmetric_and_scales(case, turn, k):
    p, R, _ = case
    base = float(wrap_side(p, np.array(R)).length)
    mirrored = float(wrap_side(p * [1.0, 1.0, -1.0], np.array(R)).length)
    c, s = math.cos(turn), math.sin(turn)
    turned = float(wrap_side(np.array([c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]]), np.array(R)).length)
    scaled = float(wrap_side(p * k, np.array(R * k)).length)
    scale = max(np.linalg.norm(p), R)
    assert abs(mirrored - base) <= 1e-9 * scale
    assert abs(turned - base) <= 1e-9 * scale
    assert abs(scaled - k * base) <= 1e-9 * k * scale


@SETTINGS
@given(st.floats(min_value=-math.pi, max_value=math.pi), radii, st.sampled_from([1e-12, 1e-9, 1e-7]))
def test_length_is_continuous_across_the_sphere(phi, R, eps):
    """Just inside and just outside the wrapping sphere the lengths agree (flag changes only)."""
    lengths = []
    for rho in (R * (1 - eps), R * (1 + eps)):
        d = R - rho * math.cos(phi)
        z = rho * math.sin(phi)
        p = np.array([abs(d), 0.0, z]) if d >= 0 else np.array([d, 0.0, z])
        lengths.append(float(wrap_side(p, np.array(R)).length))
    assert abs(lengths[0] - lengths[1]) <= 1e-4 * R + 10 * eps * R


@SETTINGS
@given(st.lists(attachments(), min_size=1, max_size=6))
def test_vectorised_call_equals_one_by_one(cases):
    p = np.stack([c[0] for c in cases])
    R = np.array([c[1] for c in cases])
    both = wrap_side(p, R)
    one = np.array([float(wrap_side(pi, np.array(ri)).length) for pi, ri in zip(p, R, strict=True)])
    np.testing.assert_array_equal(both.length, one)
    np.testing.assert_array_equal(both.flags,
                                  [int(wrap_side(pi, np.array(ri)).flags) for pi, ri in zip(p, R, strict=True)])


# -- whole paths -------------------------------------------------------------------------------
vec_mm = st.tuples(*[st.floats(min_value=-80.0, max_value=80.0)] * 3)


@st.composite
def path_models(draw):
    """A random one- to three-line model; near-degenerate radii and positions included."""
    from msk_pipeline.testing.models import two_line_model

    n = draw(st.integers(min_value=1, max_value=3))
    base = two_line_model(n_lines=n, seed=draw(st.integers(min_value=0, max_value=5)))
    origin = np.array([draw(vec_mm) for _ in range(n)]) * 1e-3
    insertion = np.array([draw(vec_mm) for _ in range(n)]) * 1e-3
    torus_xy = np.array([draw(st.tuples(*[st.floats(min_value=-60.0, max_value=60.0)] * 2)) for _ in range(n)])
    torus = np.column_stack([torus_xy * 1e-3, np.full(n, base.gh_h[2])])
    special = draw(st.sampled_from(["none", "origin_in_plane", "insertion_on_axis", "tiny_radius",
                                    "huge_radius", "origin_at_gh"]))
    if special == "origin_in_plane":
        origin[:, 1] = draw(st.sampled_from([0.0, 1e-9, -1e-9]))      # the torus plane is global y = 0
    if special == "origin_at_gh":
        origin[:] = 0.0          # the origin at the GH centre: at the torus height in every pose
    radius = np.maximum(np.abs(origin[:, 1]), 1e-4)
    if special == "insertion_on_axis":
        insertion[:, :2] = torus[:, :2]
    if special == "tiny_radius":
        radius = np.full(n, 1e-7)
    if special == "huge_radius":
        radius = np.full(n, 10.0)
    return base.replace(origin_g=origin, insertion_h=insertion, torus_h=torus, torus_radius=radius)


rotations = st.tuples(st.floats(-math.pi, math.pi), st.floats(0.0, math.pi), st.floats(-math.pi, math.pi))


def _euler_zxz(a, b, c):
    def rz(t):
        return np.array([[math.cos(t), -math.sin(t), 0.0], [math.sin(t), math.cos(t), 0.0], [0.0, 0.0, 1.0]])

    def rx(t):
        return np.array([[1.0, 0.0, 0.0], [0.0, math.cos(t), -math.sin(t)], [0.0, math.sin(t), math.cos(t)]])

    return rz(a) @ rx(b) @ rz(c)


@settings(max_examples=120, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(path_models(), st.lists(rotations, min_size=1, max_size=3), st.booleans(), st.booleans(),
       st.sampled_from(["smooth", "current", "rest"]))
def test_paths_are_finite_and_never_shorter_than_the_via_point_bound(model, eulers, bulging, bone, radius):
    from msk_pipeline.core.model import A_REST
    from msk_pipeline.core.paths import compute_paths

    rot = np.stack([_euler_zxz(*e) @ A_REST for e in eulers])
    res = compute_paths(model, rot, path_model="torus", bulging=bulging, bone_correction_on=bone, arc_points=5,
                        torus_radius=radius)
    for name in ("lengths", "action_point", "action_dir", "points", "tori_h", "k_bulge"):
        assert np.isfinite(getattr(res, name)).all(), f"{name} has NaN or inf"
    origin_h = model.to_humerus(model.origin_g, rot)                    # (F, n, 3)
    c = res.tori_h
    via = np.linalg.norm(origin_h - c, axis=-1) + np.linalg.norm(c - model.insertion_h, axis=-1)
    straight = np.linalg.norm(origin_h - model.insertion_h, axis=-1)
    tol = 1e-9
    assert (res.lengths >= via - tol).all()
    assert (via >= straight - tol).all()
    assert np.allclose(np.linalg.norm(res.action_dir, axis=-1), 1.0)
    # polylines run from the origin (global frame) to the insertion
    np.testing.assert_allclose(res.points[:, :, 0], np.broadcast_to(model.origin_g, res.points[:, :, 0].shape),
                               atol=1e-12)
    ins_g = np.einsum("fij,nj->fni", rot, model.insertion_h - model.gh_h)
    np.testing.assert_allclose(res.points[:, :, -1], ins_g, atol=1e-12)
    # a polyline is never longer than the path it samples (chords are shorter than arcs)
    poly = np.linalg.norm(np.diff(res.points, axis=2), axis=-1).sum(axis=-1)
    assert (poly <= res.lengths + 1e-9).all()


@st.composite
def inside_attachments(draw):
    R = draw(radii)
    phi = draw(st.floats(min_value=-math.pi, max_value=math.pi))
    rho = R * draw(st.floats(min_value=1e-6, max_value=1.0 - 1e-6))
    az = draw(azimuths)
    return _point(R - rho * math.cos(phi), rho * math.sin(phi), az), R, "inside"


@SETTINGS
@given(inside_attachments())
def test_inside_the_sphere_the_band_runs_on_a_circle_through_the_attachment(case):
    """Degenerate case (flagged): no straight part; the arc starts at P itself and ends at C."""
    p, R, _ = case
    side = wrap_side(p, np.array(R))
    assert int(side.flags) == PathFlag.INSIDE_SPHERE
    assert float(side.straight) == 0.0
    scale = max(np.linalg.norm(p), R)
    pts = side.arc_points(7)
    np.testing.assert_allclose(pts[0], p, atol=1e-9 * scale)
    np.testing.assert_allclose(pts[-1], np.zeros(3), atol=1e-9 * scale)
    # the shrunk circle lies in P's vertical plane, centred on the ray from C towards P
    centre = side.sphere_center
    assert abs(centre[2]) <= 1e-12 * scale
    assert abs(centre[0] * p[1] - centre[1] * p[0]) <= 1e-9 * scale * scale
    assert float(side.length) <= math.pi * np.linalg.norm(centre) + 1e-9 * scale
