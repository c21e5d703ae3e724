"""Obstacle-set paths (Garner and Pandy 2000): closed forms, brute force, virtual work, continuity."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.model import A_REST
from msk_pipeline.core.moment_arms import geometric_moment_arm, perturbation_moment_arm
from msk_pipeline.core.obstacle_set import SOFT_TISSUE_MARGIN_M, Obstacles, default_obstacles
from msk_pipeline.core.paths import compute_paths
from msk_pipeline.core.paths.obstacle_set import obstacle_set_paths
from msk_pipeline.core.wrap.cylinder import wrap_cylinder
from msk_pipeline.core.wrap.ellipsoid import wrap_ellipsoid
from msk_pipeline.core.wrap.sphere import wrap_sphere
from msk_pipeline.errors import MskError
from msk_pipeline.testing.geodesic import (
    cylinder_implicit,
    ellipsoid_implicit,
    ellipsoid_samples,
    graph_shortest_path,
    polyline_shortest_path,
)
from msk_pipeline.testing.models import two_line_model
from msk_pipeline.validation.tsm import read_tsm_geometry, tsm_deltoid_lengths

SHARED = Path(__file__).resolve().parents[2] / "shared"
TSM = SHARED / "reference" / "tsm_deltoid_geometry"
OSIM = SHARED / "reference" / "opensim"


def random_wraps(n, rng):
    """Attachments outside a unit obstacle on roughly opposite sides (most wraps active)."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = d * rng.uniform(1.3, 3.0, (n, 1))
    e = rng.normal(size=(n, 3))
    s = -d * rng.uniform(1.3, 3.0, (n, 1)) + 0.6 * e
    return p, s


def poly_excess(length, n, arc, r_min):
    """Upper bound of the excess of an outside polyline of n free points (1.5 x the estimate)."""
    h = length / (n + 1)
    return 1.5 * arc * (h / r_min) ** 2 / 12 + 1e-9


# --- sphere ------------------------------------------------------------------

def test_sphere_symmetric_closed_form():
    # P and S at distance d on either side: two tangents sqrt(d^2 - r^2) and an arc r (pi - 2 acos(r/d))
    for d, r in [(2.0, 1.0), (5.0, 1.0), (1.05, 1.0)]:
        w = wrap_sphere(np.array([0.0, d, 0.0]), np.array([1e-12, -d, 0.0]), r)
        expect = 2 * np.sqrt(d * d - r * r) + r * (np.pi - 2 * np.arccos(r / d))
        assert w.length == pytest.approx(expect, rel=1e-12)
        assert np.linalg.norm(w.q) == pytest.approx(r)
        # the straight part is tangent: perpendicular to the radius at Q
        assert abs(np.dot(w.dir_p, w.q)) < 1e-12


def test_sphere_inactive_when_chord_misses():
    p = np.array([2.0, 1.5, 0.0])
    s = np.array([-2.0, 1.5, 0.0])           # chord at distance 1.5 from the centre
    w = wrap_sphere(p, s, 1.0)
    assert not w.active and w.flags & PathFlag.LIFT_OFF
    assert w.length == pytest.approx(4.0)
    w_in = wrap_sphere(np.array([0.5, 0, 0]), s, 1.0)
    assert w_in.flags & PathFlag.INSIDE_OBSTACLE


def test_sphere_is_shortest_against_surface_graph():
    rng = np.random.default_rng(3)
    p, s = random_wraps(6, rng)
    w = wrap_sphere(p, s, 1.0)
    pts, nrm = ellipsoid_samples(np.ones(3), 20000)
    for i in np.flatnonzero(w.active)[:4]:
        lg = graph_shortest_path(pts, nrm, p[i], s[i], k=40)
        # no path in the graph is shorter (its chords lie under the surface by < 1e-3 here);
        # the graph's zig-zag over the shadow band makes it longer by up to ~1/3 of the arc
        assert -1e-3 < lg - w.length[i] < 0.4 * w.arc[i] + 1e-3


@pytest.mark.slow                            # the SLSQP polyline oracle: ~5-20 s
def test_sphere_against_constrained_polyline():
    p = np.array([0.3, 1.8, 0.2])
    s = np.array([0.2, -1.6, 0.9])
    w = wrap_sphere(p, s, 1.0)
    assert w.active
    length, _ = polyline_shortest_path(p, s, ellipsoid_implicit(np.ones(3)), n=30)
    # the polyline stays outside: never shorter, longer by about arc (h / r)^2 / 12
    assert -1e-9 < length - w.length < poly_excess(length, 30, w.arc, 1.0)


# --- cylinder ----------------------------------------------------------------

def test_cylinder_in_cross_section_equals_circle():
    p = np.array([0.0, 2.0, 0.3])
    s = np.array([1e-12, -2.0, 0.3])
    w = wrap_cylinder(p, s, 1.0)
    assert w.length == pytest.approx(2 * np.sqrt(3) + np.pi / 3, rel=1e-12)


@pytest.mark.slow                            # the SLSQP polyline oracle: ~5-20 s
def test_cylinder_helix_is_unrolled_straight_line():
    # an independent brute force: a free polyline kept outside the cylinder
    p = np.array([0.4, 1.9, -0.8])
    s = np.array([0.1, -1.7, 1.1])
    w = wrap_cylinder(p, s, 1.0)
    assert w.active
    length, _ = polyline_shortest_path(p, s, cylinder_implicit(1.0), n=30)
    assert -1e-9 < length - w.length < poly_excess(length, 30, w.arc, 1.0)
    # the helix has constant pitch: equal z steps between equal angle steps
    dz = np.diff(w.arc_points[:, 2])
    assert np.allclose(dz, dz[0])


def test_cylinder_fixed_sense_wrong_side_is_straight():
    p = np.array([-2.0, 0.5, 0.0])
    s = np.array([2.0, 0.5, 0.0])
    auto = wrap_cylinder(p, s, 1.0, 0)
    same = wrap_cylinder(p, s, 1.0, -1)      # P -> S over +Y is clockwise about +Z
    other = wrap_cylinder(p, s, 1.0, 1)
    assert auto.active and same.active
    assert same.length == pytest.approx(auto.length)
    assert not other.active and other.flags & PathFlag.WRONG_SIDE
    assert other.length == pytest.approx(4.0)


# --- ellipsoid ---------------------------------------------------------------

def test_ellipsoid_with_equal_axes_is_the_sphere():
    rng = np.random.default_rng(7)
    p, s = random_wraps(50, rng)
    ws = wrap_sphere(p, s, 1.0)
    we = wrap_ellipsoid(p, s, np.ones(3), nodes=25)
    assert np.array_equal(ws.active, we.active)
    assert not np.any(we.flags & PathFlag.NOT_CONVERGED)
    ang = ws.arc                              # unit radius: arc length = angle
    bound = ang * (ang / 24) ** 2 / 24 * 1.05 + 1e-12   # chord error of 24 equal segments
    err = ws.length - we.length
    assert np.all(err >= -1e-12)              # chords never longer than the arc
    assert np.all(err <= bound)


@pytest.mark.slow                            # the SLSQP polyline oracle: ~5-20 s
def test_ellipsoid_against_constrained_polyline_and_tangency():
    a = np.array([1.0, 1.6, 0.7])
    p = np.array([0.3, 2.6, 0.2])
    s = np.array([0.2, -2.4, 0.5])
    w = wrap_ellipsoid(p, s, a, nodes=33)
    assert w.active and not w.flags & PathFlag.NOT_CONVERGED
    g, dg = ellipsoid_implicit(a)
    assert abs(g(w.q)) < 1e-12 and abs(g(w.t)) < 1e-12
    n = dg(w.q)
    assert abs(np.dot(n / np.linalg.norm(n), w.dir_p)) < 1e-9      # tangent at Q
    length, _ = polyline_shortest_path(p, s, (g, dg), n=30)
    # ours (chords of 32 segments) is short by < arc (h/r)^2/24, the polyline long by < arc (h/r)^2/12
    r_min = 0.7 ** 2 / 1.6                                    # smallest radius of curvature
    h = w.arc / 32
    assert -w.arc * (h / r_min) ** 2 / 24 < length - w.length < poly_excess(length, 30, w.arc, r_min)


# --- model paths ---------------------------------------------------------------

def test_default_obstacle_is_head_plus_margin(thesis_model):
    model = thesis_model
    obs = default_obstacles(model)
    head = 0.5 * (model.bone_ellipse.a + model.bone_ellipse.b)
    assert obs.radius[0] == pytest.approx(head + SOFT_TISSUE_MARGIN_M)
    assert np.allclose(obs.centre_h[0], model.gh_h)
    r = obstacle_set_paths(model, A_REST[None])
    assert not np.any(r.flags & PathFlag.INSIDE_OBSTACLE)     # every attachment outside the sphere
    via = compute_paths(model, A_REST[None], path_model="obstacle_set", arc_points=8)
    assert np.array_equal(via.lengths, r.lengths)


def test_bad_obstacles_raise_one_line_errors():
    with pytest.raises(MskError, match="radius"):
        Obstacles.sphere(centre_h=[0, 0, 0], radius=-1.0, n_lines=2)
    with pytest.raises(MskError, match="unknown obstacle kind"):
        Obstacles.build([{"kind": "torus", "centre_h": [0, 0, 0]}], [0])
    with pytest.raises(MskError, match="lines"):
        obstacle_set_paths(two_line_model(3), A_REST[None],
                           obstacles=Obstacles.sphere(centre_h=[0, 0, -0.135], radius=0.02, n_lines=2))


def mixed_obstacles(model):
    """Sphere, cylinder across the head (antero-posterior) and a tilted ellipsoid over the head."""
    gh = model.gh_h
    shapes = [
        {"kind": "sphere", "centre_h": gh, "radius": 0.035},
        {"kind": "cylinder", "centre_h": gh, "axis_h": [0.0, 1.0, 0.0], "radius": 0.02},
        {"kind": "ellipsoid", "centre_h": gh + [0.003, 0, 0.004], "semi_axes": [0.04, 0.033, 0.045],
         "axes_h": np.linalg.qr(np.array([[1.0, 0.2, 0.1], [0.0, 1.0, 0.3], [0.1, 0.0, 1.0]]))[0]},
    ]
    n = model.n_lines
    which = np.where(np.arange(n) % 3 == 1, 1, 0)
    which[[2, 5]] = 2                         # two lines on the ellipsoid (the slow one)
    return Obstacles.build(shapes, which)


def cylinder_obstacles(model):
    """Sphere for some lines, a cylinder across the head (antero-posterior) for the others."""
    shapes = [{"kind": "sphere", "centre_h": model.gh_h, "radius": 0.035},
              {"kind": "cylinder", "centre_h": model.gh_h, "axis_h": [0.0, 1.0, 0.0], "radius": 0.012}]
    # lines whose origin comes near the axis in either movement keep the sphere (an attachment
    # inside an obstacle is a configuration error, flagged, not a test of continuity)
    rot = np.concatenate([movement_kinematics(k, step_deg=1.0).rotation for k in ("abduction", "flexion")])
    rel = model.to_humerus(model.origin_g, rot) - model.gh_h
    dist_axis = np.hypot(rel[..., 0], rel[..., 2]).min(axis=0)
    which = ((np.arange(model.n_lines) % 2 == 1) & (dist_axis > 0.02)).astype(int)
    assert which.sum() >= 3
    return Obstacles.build(shapes, which)


def check_continuity(model, movement, obs, nodes=25):
    kin = movement_kinematics(movement, step_deg=0.1)
    r = obstacle_set_paths(model, kin.rotation, obstacles=obs, nodes=nodes)
    # the length is 1-Lipschitz in the origin, which moves |O| d_theta (GH at the global origin)
    bound = np.linalg.norm(model.origin_g, axis=1) * np.radians(0.1) * (1 + 1e-9) + 1e-12
    amb = (r.flags & PathFlag.AMBIGUOUS).astype(bool)
    clear = ~(amb[1:] | amb[:-1])             # competing geodesics (ellipsoid): known limitation
    assert clear.mean() > 0.5
    assert np.all((np.abs(np.diff(r.lengths, axis=0)) <= bound)[clear])
    assert not np.any(r.flags & (PathFlag.NOT_CONVERGED | PathFlag.INSIDE_OBSTACLE))
    assert (~(r.flags & PathFlag.LIFT_OFF).astype(bool)).any()   # some lines do wrap


@pytest.mark.parametrize("movement", ["abduction", "flexion"])
def test_length_continuous_at_tenth_degree_steps(movement, thesis_model):
    model = thesis_model
    check_continuity(model, movement, default_obstacles(model))
    check_continuity(model, movement, cylinder_obstacles(model))


@pytest.mark.slow
@pytest.mark.parametrize("movement", ["abduction", "flexion"])
def test_ellipsoid_length_continuous_at_tenth_degree_steps(movement, thesis_model):
    # two lines pass over the pole of an ellipsoid centred near the GH centre: nearly opposite
    # attachments, where several geodesics compete (multi-start keeps the shortest).  13 nodes
    # instead of 25 (about 3 s instead of about 50 s for flexion): the continuity at 0.1 deg steps
    # is a property of the multi-start rule, not of the discretisation
    check_continuity(thesis_model, movement, mixed_obstacles(thesis_model), nodes=13)


def check_virtual_work(model, kin, obs, step, tol=1e-6):
    def lengths(rot):
        return obstacle_set_paths(model, rot, obstacles=obs).lengths

    fd = perturbation_moment_arm(lengths, kin, step_deg=step)
    r = obstacle_set_paths(model, kin.rotation, obstacles=obs)
    geo = geometric_moment_arm(r.arms, kin.axis)
    # where the contact changes within +-step the path is not smooth; skip those frames
    up = obstacle_set_paths(model, kin.at_angles(kin.angles_deg + step), obstacles=obs).flags
    down = obstacle_set_paths(model, kin.at_angles(kin.angles_deg - step), obstacles=obs).flags
    smooth = ((up & PathFlag.LIFT_OFF) == (down & PathFlag.LIFT_OFF)) & ~((up | down) & PathFlag.AMBIGUOUS).astype(bool)
    assert smooth.mean() > 0.8
    assert np.max(np.abs(fd - geo)[smooth]) < tol


@pytest.mark.parametrize("movement", ["abduction", "flexion"])
def test_virtual_work_moment_arm_equals_length_derivative(movement, thesis_model):
    model = thesis_model
    kin = movement_kinematics(movement, step_deg=2.0)
    check_virtual_work(model, kin, default_obstacles(model), 2e-4)
    check_virtual_work(model, kin, cylinder_obstacles(model), 2e-4)


@pytest.mark.slow
@pytest.mark.parametrize("movement", ["abduction", "flexion"])
def test_virtual_work_on_the_ellipsoid(movement, thesis_model):
    model = thesis_model
    kin = movement_kinematics(movement, step_deg=10.0)
    # a larger step: Newton's tolerance leaves ~1e-11 m of noise in the length.  The discrete
    # geodesic holds its end nodes on the polar planes of the attachments, which move with them,
    # so the identity holds to the discretisation (multiplier of that constraint ~ (arc/K)^2)
    check_virtual_work(model, kin, mixed_obstacles(model), 1e-2, tol=2e-5)


@pytest.mark.slow
def test_deterministic(thesis_model):
    model = thesis_model
    kin = movement_kinematics("flexion", step_deg=5)
    a = obstacle_set_paths(model, kin.rotation, obstacles=mixed_obstacles(model))
    b = obstacle_set_paths(model, kin.rotation, obstacles=mixed_obstacles(model))
    assert a.lengths.tobytes() == b.lengths.tobytes() and a.points.tobytes() == b.points.tobytes()


# --- thoracoscapular model (OpenSim) -------------------------------------------

needs_shared = pytest.mark.skipif(not (TSM.is_dir() and OSIM.is_dir()),
                                  reason="../shared/reference (TSM geometry, OpenSim curves) is absent")


@needs_shared
@pytest.mark.shared
@pytest.mark.parametrize("movement", ["abduction", "flexion"])
def test_tsm_lengths_match_opensim(movement):
    geom = read_tsm_geometry(TSM)
    kin = pd.read_csv(OSIM / "kinematics.csv")
    kin = kin[(kin["model"] == "TSM_Seth2019_subject") & (kin["movement"] == movement)]
    q = kin.pivot(index="angle_deg", columns="coordinate", values="value_deg")
    coords = np.radians(q[["plane_elv", "shoulder_elv", "axial_rot"]].to_numpy())
    total, wrapped, w = tsm_deltoid_lengths(geom, coords)
    ref = pd.read_csv(OSIM / "TSM_Seth2019_subject.csv")
    ref = ref[ref["movement"] == movement].pivot(index="angle_deg", columns="muscle", values="length_m")
    ref = ref[list(geom.names)].to_numpy()
    assert not np.any(w.flags & PathFlag.NOT_CONVERGED)
    assert w.active.any()
    rel = (wrapped - wrapped[0]) - (ref - ref[0])        # the clavicle origin-via segment is constant
    scap = np.array(geom.origin_body) == "scapula"
    for j in range(3):
        if movement == "flexion" and geom.parts[j] == "SC":
            # from ~60 deg OpenSim's WrapEllipsoid is up to 1.5 mm shorter than the shortest path
            # outside the ellipsoid (see docs/notes/obstacle_set.md); before that they agree
            assert np.max(np.abs(rel[:60, j])) < 5e-5
            assert np.all(rel[:, j] > -5e-5)
            continue
        assert np.max(np.abs(rel[:, j])) < 5e-5
        if scap[j]:
            assert np.max(np.abs(total[:, j] - ref[:, j])) < 5e-5
