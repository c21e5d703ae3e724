"""The moment of a line's tension about the joint centre, and forces that only pull.

The default line moment (``dynamics.line_moments: line_of_action``) is ``r x u``
at the point where the band leaves the humerus-fixed part of its path.  For
fixed obstacles it equals the virtual-work moment ``-dL/dphi``; for the torus
path, whose radius and centres change with the pose, it equals the
finite-difference moment of the path with radius and centres frozen at that
pose (the virtual-work option adds dR/dphi and dC/dphi to it).
"""

from __future__ import annotations

import numpy as np
import pytest

from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.moment_arms import virtual_work_moments
from msk_pipeline.core.paths import _torus_lengths, compute_paths, pose_radius
from tests.conftest import CONFIGS


@pytest.fixture(scope="module", params=["abduction", "flexion"])
def kin(request):
    return movement_kinematics(request.param, start_deg=0, stop_deg=90, step_deg=3)


@pytest.mark.parametrize("path_model", ["straight", "via_point"])
def test_all_definitions_agree_for_fixed_paths(thesis_model, kin, path_model):
    res = compute_paths(thesis_model, kin.rotation, path_model=path_model, with_points=False)
    vw = virtual_work_moments(lambda rot: compute_paths(thesis_model, rot, path_model=path_model,
                                                        with_points=False).lengths, kin.rotation)
    assert np.abs(res.arms - vw).max() < 1e-9


def test_default_moment_is_the_frozen_torus_moment(thesis_model, kin):
    model = thesis_model
    res = compute_paths(model, kin.rotation, path_model="torus", with_points=False)
    origin_h = model.to_humerus(model.origin_g, kin.rotation)
    radius = pose_radius(model, origin_h)
    centres = res.tori_h

    def frozen(rot):       # the same pose's radius and centres, whatever the perturbed orientation
        n_rep = rot.shape[0] // kin.n_frames
        return _torus_lengths(model.to_humerus(model.origin_g, rot), model.insertion_h,
                              np.tile(centres, (n_rep, 1, 1)), np.tile(radius, (n_rep, 1)))

    vw = virtual_work_moments(frozen, kin.rotation)
    assert np.abs(res.arms - vw).max() < 1e-8
    # ... and the virtual work of the moving torus differs (it counts dR/dphi): the option is not a no-op
    moving = virtual_work_moments(lambda rot: compute_paths(model, rot, path_model="torus",
                                                            with_points=False).lengths, kin.rotation)
    assert np.abs(res.arms - moving).max() > 1e-3


def _simulate(config: str, **params):
    from msk_pipeline import simulate
    from msk_pipeline.config import load_run_config

    run = load_run_config(CONFIGS / config)
    if params:
        run = run.with_config(run.config.set_params(**params))
    return simulate(run)


@pytest.mark.parametrize("config", ["thesis_abduction.yaml", "thesis_flexion.yaml", "flexion.yaml"])
def test_lines_only_pull(config):
    """Even in a fast movement, where damping of a shortening line is large, no total force is negative."""
    if config == "flexion.yaml":
        config = "thesis_flexion_axis.yaml"
    fast = _simulate(config, **{"movement.duration_s": 0.3})
    f = fast.forces
    assert (f.damping_force_n < 0).any()                 # damping acts against shortening ...
    assert (f.total_force_n >= 0).all()                  # ... but never makes a line push
    assert np.all(f.damping_force_n >= -f.passive_force_n - 1e-12)


def test_moment_balance_per_frame():
    """required = muscles + reserve + residual, per axis and frame (moments.csv's columns add up)."""
    from msk_pipeline.model.tables import moments_table

    res = _simulate("thesis_flexion_axis.yaml")
    m = moments_table(res)
    for ax in ("x", "y", "z", "axis"):
        total = m[f"muscle_{ax}_nm"] + m[f"reserve_{ax}_nm"] + m[f"residual_{ax}_nm"]
        assert np.allclose(total, m[f"required_{ax}_nm"], atol=1e-9)
    # only the movement axis is enforced: the residual about it vanishes, off the axis it does not
    assert np.abs(m["residual_axis_nm"]).max() < 1e-6
    assert m["residual_share"].max() > 0.01
    assert ((m["reserve_share"] >= 0) & np.isfinite(m["reserve_share"])).all()


def test_joint_reaction_from_the_centre_of_gravity_trajectory():
    """Newton's equation with the COG acceleration from second differences of its trajectory."""
    res = _simulate("thesis_abduction_axis.yaml", **{"movement.step_deg": 0.25})
    kin, model, f = res.kinematics, res.model, res.forces
    cog = -np.einsum("fij,j->fi", kin.rotation, model.gh_h)            # COG position, GH centre at 0
    t = kin.time_s
    acc = np.gradient(np.gradient(cog, t, axis=0), t, axis=0)
    pull = np.einsum("fn,fni->fi", f.total_force_n, res.paths.action_dir)
    weight = model.segment.mass * np.array([0.0, -9.81, 0.0])
    independent = model.segment.mass * acc - weight - pull
    inner = slice(4, -4)                                               # one-sided differences at the ends
    assert np.abs(independent[inner] - f.joint_reaction_n[inner]).max() < 0.05
    assert np.abs(f.joint_reaction_n).max() > 10.0                   # not a trivial zero
