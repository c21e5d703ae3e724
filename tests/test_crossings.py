"""Torus-plane crossings (core/crossings.py) against their closed forms on the thesis subject."""

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.core.crossings import (
    COLUMNS,
    crossing_warnings,
    crossings_frame,
    plane_heights,
    torus_plane_crossings,
)
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.paths import compute_paths


def closed_form_deg(model, kind: str, plane_deg: float = 0.0) -> np.ndarray:
    """theta_c of every line for an origin O = (x, y, z) (global) and a torus plane through the GH centre.

    The humerus Z axis turns from -Y by theta about (sin g, 0, cos g); the height over the plane
    is then h = y cos(theta) - sin(theta) (x cos g - z sin g): abduction (g = 0) y cos - x sin,
    flexion (g = 90) y cos + z sin.  Its zero with y > 0 lies at atan2(y, x cos g - z sin g).
    """
    g = {"abduction": 0.0, "flexion": 90.0}.get(kind, plane_deg)
    x, y, z = model.origin_g.T
    g = np.radians(g)
    return np.degrees(np.arctan2(y, x * np.cos(g) - z * np.sin(g)))


def kinematics(kind, plane_deg=None, **kw):
    return movement_kinematics(kind, plane_deg=plane_deg, **{"stop_deg": 90.0, "step_deg": 1.0, **kw})


def test_the_closed_forms_apply(thesis_model):
    """The torus centres of the thesis subject lie in the plane through the GH centre, and the origins
    are above it at rest: the premises of the closed forms."""
    assert np.allclose(thesis_model.torus_h[:, 2], thesis_model.gh_h[2])
    assert (thesis_model.origin_g[:, 1] > 0).all()


@pytest.mark.parametrize("kind, plane_deg", [("abduction", None), ("flexion", None), ("elevation", 40.0),
                                             ("elevation", -30.0)])
def test_heights_follow_the_closed_form(thesis_model, kind, plane_deg):
    k = kinematics(kind, plane_deg)
    x, y, z = thesis_model.origin_g.T
    g = np.radians({"abduction": 0.0, "flexion": 90.0}.get(kind, plane_deg or 0.0))
    th = np.radians(k.angles_deg)[:, None]
    expected = y * np.cos(th) - np.sin(th) * (x * np.cos(g) - z * np.sin(g))
    assert np.allclose(plane_heights(thesis_model, k.rotation), expected, atol=1e-12)


@pytest.mark.parametrize("kind, plane_deg", [("abduction", None), ("flexion", None), ("elevation", 40.0),
                                             ("elevation", -30.0)])
def test_crossings_match_the_closed_form(thesis_model, kind, plane_deg):
    k = kinematics(kind, plane_deg)
    c = torus_plane_crossings(thesis_model, k)
    theta = closed_form_deg(thesis_model, kind, plane_deg or 0.0)
    inside = np.flatnonzero((theta >= 0) & (theta <= 90))
    assert inside.size >= 1                           # every one of these movements has crossings
    assert c.line_index.tolist() == inside.tolist()
    assert np.abs(c.angle_deg - theta[inside]).max() < 1e-6
    assert c.downward.all()                           # from above the plane (rest) to below it
    # the invariant: the height changes sign across each crossing
    h = plane_heights(thesis_model, k.at_angles(np.concatenate([c.angle_deg - 0.01, c.angle_deg + 0.01])))
    n = c.angle_deg.size
    before, after = h[np.arange(n), c.line_index], h[n + np.arange(n), c.line_index]
    assert (before > 0).all() and (after < 0).all()


def test_only_crossings_inside_the_range_are_found(thesis_model):
    theta = closed_form_deg(thesis_model, "abduction")
    k = kinematics("abduction", start_deg=78.0, stop_deg=120.0, step_deg=3.0)
    c = torus_plane_crossings(thesis_model, k)
    expected = np.flatnonzero((theta >= 78.0) & (theta <= 120.0))
    assert 0 < expected.size < np.count_nonzero(theta <= 120.0)   # the range leaves some out
    assert c.line_index.tolist() == expected.tolist()
    assert np.abs(c.angle_deg - theta[expected]).max() < 1e-6
    assert np.allclose(c.height_start_m, plane_heights(thesis_model, k.rotation[:1])[0])


def test_lowering_the_arm_crosses_upwards(thesis_model):
    k = kinematics("abduction", start_deg=60.0, stop_deg=90.0)
    down = torus_plane_crossings(thesis_model, k)
    # the same angles seen by a model whose origins are mirrored through the torus plane cross upwards
    mirrored = thesis_model.replace(origin_g=thesis_model.origin_g * np.array([-1.0, -1.0, 1.0]))
    up = torus_plane_crossings(mirrored, k)
    assert up.line_index.tolist() == down.line_index.tolist()
    assert np.allclose(up.angle_deg, down.angle_deg, atol=1e-6) and not up.downward.any()


@pytest.mark.parametrize("kind", ["abduction", "flexion"])
def test_via_point_moment_arm_is_zero_at_the_crossing_and_negative_after(thesis_model, kind):
    """The geometric property the crossing stands for (the via point is the torus centre, in the plane)."""
    k = kinematics(kind)
    c = torus_plane_crossings(thesis_model, k)
    h = 1e-3
    for offset, check in ((0.0, lambda m: np.abs(m) < 1e-6), (0.5, lambda m: m < -1e-4),
                          (-0.5, lambda m: m > 1e-4)):
        at = c.angle_deg + offset
        L = compute_paths(thesis_model, k.at_angles(np.concatenate([at - h, at + h])), path_model="via_point",
                          with_points=False).lengths
        n = at.size
        arm = -(L[n + np.arange(n), c.line_index] - L[np.arange(n), c.line_index]) / np.radians(2 * h)
        assert check(arm).all(), (offset, arm)


def test_table_rows_prime_movers_and_warning(thesis_model):
    k = kinematics("flexion")
    arm = np.linspace(-0.01, 0.02, thesis_model.n_lines)
    t = crossings_frame(thesis_model, k, arm)
    assert list(t.columns) == COLUMNS
    c = torus_plane_crossings(thesis_model, k)
    assert t["crossing_deg"].notna().sum() == c.angle_deg.size
    assert set(t["line_id"]) == set(thesis_model.line_ids)            # every line, crossed or not
    assert t.groupby("line_id").size().max() == 1
    assert (t.set_index("line_id")["prime_mover"] == pd.Series(arm > 0, index=thesis_model.line_ids)).all()
    assert np.allclose(t.set_index("line_id").loc[list(thesis_model.line_ids), "moment_arm_start_mm"], arm * 1e3)
    (line,) = crossing_warnings(t)
    names = [thesis_model.line_ids[j] for j in c.line_index]
    assert all(f"{n} at {a:.1f}" in line for n, a in zip(names, c.angle_deg, strict=True))
    assert f"{c.angle_deg.min():.1f}-{c.angle_deg.max():.1f} deg of flexion" in line
    assert crossing_warnings(crossings_frame(thesis_model, kinematics("flexion", stop_deg=40.0), arm)) == []
