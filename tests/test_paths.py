"""Path models on the thesis subject: continuity, virtual work, moment-arm methods."""

import numpy as np
import pytest

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.moment_arms import geometric_moment_arm, perturbation_moment_arm, polynomial_moment_arm
from msk_pipeline.core.paths import compute_paths


@pytest.mark.parametrize("path_model", ["straight", "via_point", "torus"])
@pytest.mark.parametrize("kind", ["abduction", "flexion"])
def test_lengths_are_continuous_at_tenth_degree_steps(thesis_model, path_model, kind):
    k = movement_kinematics(kind, stop_deg=90, step_deg=0.1)
    r = compute_paths(thesis_model, k.rotation, path_model=path_model, bulging=True)
    assert np.all(np.isfinite(r.lengths))
    step = np.radians(0.1)
    # a rotation by d_theta moves a humerus-fixed point by at most rho d_theta; bulging adds
    # the motion of the tori, which follows the (continuous) lengths: allow twice the bound
    rho = np.linalg.norm(r.points - 0.0, axis=-1).max()
    jumps = np.abs(np.diff(r.lengths, axis=0))
    assert jumps.max() <= 2 * rho * step
    # no hidden discontinuity: refining the largest step by 10 shrinks it about 10-fold
    f, j = np.unravel_index(jumps.argmax(), jumps.shape)
    fine = np.linspace(k.angles_deg[f], k.angles_deg[f + 1], 11)
    rf = compute_paths(thesis_model, k.at_angles(fine), path_model=path_model, bulging=True)
    assert np.abs(np.diff(rf.lengths[:, j])).max() <= 0.2 * jumps[f, j] + 1e-9


@pytest.mark.parametrize("path_model", ["straight", "via_point", "torus"])
@pytest.mark.parametrize("kind", ["abduction", "flexion"])
def test_virtual_work_without_bulging(thesis_model, path_model, kind):
    """With fixed obstacles (no bulging, rest radius) -dL/dtheta equals the line-of-action moment."""
    k = movement_kinematics(kind, stop_deg=90, step_deg=1)
    opts = dict(path_model=path_model, bulging=False, torus_radius="rest")
    r = compute_paths(thesis_model, k.rotation, **opts)
    fd = perturbation_moment_arm(lambda rot: compute_paths(thesis_model, rot, **opts).lengths, k, step_deg=1e-4)
    geom = geometric_moment_arm(r.arms, k.axis)
    regular = (r.flags & PathFlag.INSIDE_SPHERE) == 0
    # the shortest-path branch switches where an attachment crosses the torus plane (a kink)
    up = compute_paths(thesis_model, k.at_angles(k.angles_deg + 0.5), **opts)
    down = compute_paths(thesis_model, k.at_angles(k.angles_deg - 0.5), **opts)
    smooth = regular & ((up.flags | down.flags) & PathFlag.INSIDE_SPHERE == 0)
    kink = np.abs(geometric_moment_arm(up.arms, k.axis) + geometric_moment_arm(down.arms, k.axis) - 2 * geom)
    smooth &= kink < 1e-3
    assert smooth.mean() > 0.5
    assert np.abs(fd - geom)[smooth].max() < 1e-6


@pytest.mark.parametrize("kind", ["abduction", "flexion"])
def test_polynomial_moment_arm_agrees_to_fit_accuracy(thesis_model, kind):
    k = movement_kinematics(kind, stop_deg=90, step_deg=1)
    r = compute_paths(thesis_model, k.rotation, path_model="straight")
    poly = polynomial_moment_arm(k.angles_deg, r.lengths, order=4)
    geom = geometric_moment_arm(r.arms, k.axis)
    th = np.radians(k.angles_deg)
    # what a 4th-order fit of L can represent: a cubic in theta for the moment arm
    cubic = np.stack([np.polyval(np.polyfit(th, geom[:, j], 3), th) for j in range(geom.shape[1])], axis=1)
    limit = np.sqrt(np.mean((geom - cubic) ** 2, axis=0))
    err = np.sqrt(np.mean((poly - geom) ** 2, axis=0))
    assert np.all(err <= 3 * limit + 2e-4)


def test_anatomical_frame_facts(thesis_model):
    m = thesis_model
    parts = np.array(m.line_parts)
    o, t, ins = m.origin_g, m.torus_h, m.insertion_h
    assert np.all(o[parts == "CL", 2] < 0) and np.all(t[parts == "CL", 1] < 0)     # clavicular anterior
    assert np.all(o[parts == "SC", 2] > 0) and np.all(t[parts == "SC", 1] > 0)     # scapular posterior
    assert o[parts == "AC", 0].mean() > max(o[parts == "CL", 0].mean(), o[parts == "SC", 0].mean())
    assert np.all(o[:, 1] > 0)                                                       # origins above the joint
    assert np.all(ins[:, 0] > 0)                                                      # lateral humerus
    below_gh = ins[:, 2] - m.gh_h[2]                                                 # distal distance
    assert np.all((below_gh > 0.3 * 0.306) & (below_gh < 0.6 * 0.306))             # deltoid tuberosity
    # tori outside the humeral-head ellipse
    e = m.bone_ellipse
    level = ((t[:, 0] - e.center[0]) / e.a) ** 2 + ((t[:, 1] - e.center[1]) / e.b) ** 2
    assert np.all(level > 1)


def test_rest_lengths_against_table_9_2(thesis_model):
    from msk_pipeline.core.calibration import TABLE_9_2_MEAN_M, part_means
    from msk_pipeline.core.paths import rest_lengths

    means = part_means(thesis_model, rest_lengths(thesis_model))
    for part, target in TABLE_9_2_MEAN_M.items():
        assert means[part] == pytest.approx(target, rel=0.10)


def test_subject_offset_is_the_fit(literal_model):
    """The default reading's offset is what scripts/fit_origin_offset.py computes."""
    from msk_pipeline.config import load_subject
    from msk_pipeline.core.calibration import fit_origin_offset
    from tests.conftest import CONFIGS

    fit = fit_origin_offset(literal_model)
    typed = load_subject(CONFIGS / "subjects" / "thesis_deltoid.yaml").origin_offset_mm[1]
    assert typed == pytest.approx(fit.offset_m * 1e3, abs=0.01)


def test_bulging_moves_tori_outwards_when_the_line_shortens(thesis_model):
    k = movement_kinematics("abduction", stop_deg=90, step_deg=5)
    r = compute_paths(thesis_model, k.rotation, path_model="torus", bulging=True, bone_correction_on=False)
    from msk_pipeline.core.bulging import part_midpoints
    mids = part_midpoints(thesis_model.torus_h, thesis_model.part_index, 3)[thesis_model.part_index]
    d0 = np.linalg.norm((thesis_model.torus_h - mids)[:, :2], axis=1)
    d = np.linalg.norm((r.tori_h - mids)[..., :2], axis=-1)
    assert np.allclose(d / d0, r.k_bulge)          # Eqs. 7.15-7.17: radial scaling by K
    assert np.allclose(r.tori_h[..., 2], thesis_model.torus_h[:, 2])


@pytest.mark.parametrize("path_model", ["straight", "via_point", "torus"])
def test_virtual_work_moments_project_to_the_perturbation_moment_arm(thesis_model, path_model):
    """The 3-D moments used by the dynamics agree with -dL/dtheta about any movement axis."""
    from msk_pipeline.core.moment_arms import virtual_work_moments

    for kind in ("abduction", "flexion", "extension"):
        k = movement_kinematics(kind, stop_deg=60, step_deg=3)
        fn = lambda rot: compute_paths(thesis_model, rot, path_model=path_model, with_points=False).lengths  # noqa: E731
        moments = virtual_work_moments(fn, k.rotation)
        fd = perturbation_moment_arm(fn, k, step_deg=1e-4)
        assert np.abs(moments @ k.axis - fd).max() < 1e-6


def test_current_radius_keeps_attachments_outside_their_sphere(thesis_model):
    """Step II at every pose: the origin never falls inside its wrapping sphere."""
    for kind in ("abduction", "flexion", "extension"):
        k = movement_kinematics(kind, stop_deg=90 if kind != "extension" else 45, step_deg=1)
        r = compute_paths(thesis_model, k.rotation, torus_radius="current")
        assert not (r.flags & PathFlag.INSIDE_SPHERE).any()
        rest = compute_paths(thesis_model, k.rotation, torus_radius="rest")
        assert (rest.flags & PathFlag.INSIDE_SPHERE).any()       # the rest radius does dive inside


# The speed of the torus paths rests on reorganisations that must not change a bit: one product
# per frame for both halves of the lines of action, the lengths of bulging from |height| (the mirror
# image in the torus plane), and the component-first arithmetic of the paths without polylines.

def _rotations(n_frames, seed):
    from scipy.spatial.transform import Rotation
    return Rotation.random(n_frames, random_state=seed).as_matrix()


@pytest.mark.parametrize("n", [1, 2, 12, 41])
def test_both_halves_of_the_lines_of_action_in_one_product_equal_one_product_each(n):
    from msk_pipeline.core.paths.base import lines_to_global
    rng = np.random.default_rng(10 + n)
    for n_frames, seed in ((1, 4), (91, 5), (250, 6)):
        rot = _rotations(n_frames, seed)
        arms, dirs = rng.normal(scale=0.05, size=(2, n_frames, n, 3))
        lines = np.concatenate([arms, dirs], axis=1).transpose(2, 0, 1).copy()
        got_arms, got_dirs = lines_to_global(rot, lines)
        rot_t = np.swapaxes(rot, 1, 2)
        assert np.array_equal(got_arms, arms @ rot_t)
        assert np.array_equal(got_dirs, dirs @ rot_t)


def test_wrap_lengths_of_the_mirror_image_are_the_same_bits():
    from msk_pipeline.core.wrap.torus import _arc
    rng = np.random.default_rng(7)
    d = np.abs(rng.normal(scale=0.05, size=20000))
    py = rng.normal(scale=0.05, size=20000)
    R = rng.uniform(0.0, 0.06, 20000)
    py[:100] = 0.0
    py[100:200] = -0.0
    d[200:300] = R[200:300]                       # on the circle's plane trace
    d[300:400] = 0.0                              # on the axis
    a, m = _arc(d, py, R), _arc(d, np.abs(py), R)
    assert np.count_nonzero(a.inside) > 1000      # the degenerate branch is exercised
    assert np.array_equal(a.straight, m.straight)
    assert np.array_equal(a.arc, m.arc)
    assert np.array_equal(a.inside, m.inside) and np.array_equal(a.on_axis, m.on_axis)


@pytest.mark.parametrize("bulging", [True, False])
def test_torus_lines_of_action_are_the_same_with_and_without_polylines(thesis_model, bulging):
    rot = movement_kinematics("flexion", stop_deg=150, step_deg=1).rotation
    with_points = compute_paths(thesis_model, rot, bulging=bulging)
    without = compute_paths(thesis_model, rot, bulging=bulging, with_points=False)
    for field in ("lengths", "action_point", "action_dir", "tori_h", "k_bulge", "flags"):
        assert np.array_equal(getattr(with_points, field), getattr(without, field)), field
    assert without.points.shape == (len(rot), thesis_model.n_lines, 0, 3)
