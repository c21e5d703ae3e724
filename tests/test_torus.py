"""The torus-obstacle wrapping of one side (Steps I-V) against geometry and brute force."""

import networkx as nx
import numpy as np
import pytest

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.wrap.torus import arc_length_law_of_cosines, wrap_side

R = 0.04


def _outside_points(n, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.15, 0.15, (4 * n, 3))
    side = wrap_side(pts, np.full(len(pts), R))
    keep = (side.flags == 0)
    return pts[keep][:n]


def test_tangent_point_is_on_the_circle_and_tangent():
    p = _outside_points(300)
    s = wrap_side(p, np.full(len(p), R))
    rel = s.tangent_point - s.sphere_center
    assert np.allclose(np.linalg.norm(rel, axis=1), R, atol=1e-12)
    # tangency: the radius at Q is perpendicular to the straight segment Q -> P
    assert np.allclose(np.einsum("ij,ij->i", rel, p - s.tangent_point), 0.0, atol=1e-12)
    # Q lies in the plane of P, its projection and the torus centre (Step I)
    normal = np.cross(s.e1, [0.0, 0.0, 1.0])
    assert np.allclose(np.einsum("ij,ij->i", s.tangent_point, normal), 0.0, atol=1e-12)
    assert np.allclose(np.einsum("ij,ij->i", p, normal), 0.0, atol=1e-12)
    # the sphere passes through the torus centre (major radius = minor radius)
    assert np.allclose(np.linalg.norm(s.sphere_center, axis=1), R)
    assert np.allclose(s.straight, np.linalg.norm(p - s.tangent_point, axis=1))


def test_arc_length_matches_polyline_and_restored_eq_7_9():
    p = _outside_points(50, seed=1)
    s = wrap_side(p, np.full(len(p), R))
    pts = s.arc_points(4001)
    poly = np.linalg.norm(np.diff(pts, axis=1), axis=-1).sum(axis=1)
    assert np.allclose(poly, s.arc, rtol=1e-6)
    assert np.allclose(pts[:, -1], 0.0, atol=1e-12)          # the arc ends at the torus centre
    assert np.allclose(arc_length_law_of_cosines(s.tangent_point, np.zeros(3), R), s.arc, atol=1e-12)


def _brute_force_2d(p2, radius, n_poly=720):
    """Shortest path P -> C=(R,0) around the disc (centre 0) on a circumscribed polygon graph."""
    k = np.arange(n_poly)
    ang = 2 * np.pi * k / n_poly
    rc = radius / np.cos(np.pi / n_poly)
    verts = np.stack([rc * np.cos(ang), rc * np.sin(ang)], axis=1)
    verts[0] = [radius, 0.0]         # C itself (on the circle, inside the polygon edge's reach)
    g = nx.Graph()
    for i in range(n_poly):
        j = (i + 1) % n_poly
        g.add_edge(i, j, weight=float(np.linalg.norm(verts[i] - verts[j])))
    # visibility from P: the segment P -> v must not enter the open disc
    d = verts - p2
    t = np.clip(-(p2 @ d.T) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    closest = p2 + t[:, None] * d
    visible = np.linalg.norm(closest, axis=1) >= radius * (1 - 1e-9)
    for i in np.flatnonzero(visible):
        g.add_edge("P", int(i), weight=float(np.linalg.norm(d[i])))
    return nx.shortest_path_length(g, "P", 0, weight="weight")


@pytest.mark.parametrize("above", [True, False])
def test_closed_form_equals_brute_force_shortest_path_on_both_sides(above):
    rng = np.random.default_rng(3 if above else 4)
    for _ in range(8):
        d = rng.uniform(0.0, 0.12)
        z = rng.uniform(0.01, 0.15) * (1 if above else -1)
        p = np.array([d, 0.0, z])
        s = wrap_side(p, np.array(R))
        if s.flags:
            continue
        p2 = np.array([R - d, z])             # circle coordinates (Step II)
        brute = _brute_force_2d(p2, R)
        assert s.length == pytest.approx(brute, rel=2e-4)
        assert s.length <= brute + 1e-9      # the polygon path is never shorter


def test_branch_is_continuous_across_the_torus_plane():
    z = np.linspace(-0.02, 0.02, 4001)
    p = np.stack([np.full_like(z, 0.09), np.full_like(z, 0.01), z], axis=1)
    s = wrap_side(p, np.full(len(z), R))
    jumps = np.abs(np.diff(s.length))
    assert jumps.max() < 2 * np.abs(np.diff(z)).max()   # |dL/dz| <= 1 for a shortest path
    # the sense of wrapping flips with the side of the plane, as in Eq. 7.7's case split
    up, down = np.sign(s.arc_sweep[z > 1e-6]), np.sign(s.arc_sweep[z < -1e-6])
    assert len(set(up)) == 1 and len(set(down)) == 1 and up[0] == -down[0]


def test_length_gradient_is_the_unit_direction_towards_the_attachment():
    p = _outside_points(40, seed=5)
    s = wrap_side(p, np.full(len(p), R))
    h = 1e-7
    grad = np.stack([(wrap_side(p + h * e, np.full(len(p), R)).length
                      - wrap_side(p - h * e, np.full(len(p), R)).length) / (2 * h) for e in np.eye(3)], axis=1)
    assert np.allclose(grad, s.direction, atol=1e-6)


def test_attachment_inside_the_sphere_is_flagged_and_continuous():
    # move P radially through the sphere surface: the length is continuous there
    z = 0.03
    d = np.linspace(0.0, 0.12, 4001)           # enters and leaves the sphere
    p = np.stack([d, np.zeros_like(d), np.full_like(d, z)], axis=1)
    s = wrap_side(p, np.full(len(d), R))
    assert (s.flags & PathFlag.INSIDE_SPHERE).any() and not (s.flags & PathFlag.INSIDE_SPHERE).all()
    assert np.all(np.isfinite(s.length))
    assert np.abs(np.diff(s.length)).max() < 2 * (d[1] - d[0])
