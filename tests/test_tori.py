"""Sections in the torus plane: polygons, node grids, torus centres, the bone ellipse."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh
from shapely.geometry import Point, Polygon, box

from msk_pipeline.errors import MskError
from msk_pipeline.mesh import sections as sec


def _to_humerus_x_is_distal(shift):
    """A scan -> humerus transform mapping scan +X to humerus +Z (distal), scan Y -> X, Z -> Y."""
    T = np.eye(4)
    T[:3, :3] = [[0, 1, 0], [0, 0, 1], [1, 0, 0]]
    T[:3, 3] = shift
    return T


def test_section_of_a_cylinder_in_the_humerus_frame():
    cyl = trimesh.creation.cylinder(radius=12.0, height=100.0, sections=128)
    cyl.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], [1, 0, 0]))   # axis along scan X
    cyl.apply_translation([0.0, 5.0, -7.0])
    T = _to_humerus_x_is_distal([0.0, 0.0, -20.0])
    poly = sec.section_polygon(cyl, to_humerus=T, z_mm=-10.0)        # scan x = 10
    assert poly.area == pytest.approx(0.5 * 128 * 144 * np.sin(2 * np.pi / 128), rel=1e-6)  # the 128-gon
    c = poly.centroid
    assert (c.x, c.y) == pytest.approx((5.0, -7.0), abs=1e-6)          # humerus x, y = scan y, z


def test_plane_missing_a_part_names_the_heights():
    part = trimesh.creation.box(bounds=[[-5, -5, 10], [5, 5, 50]])
    with pytest.raises(MskError) as err:
        sec.part_section(part, to_humerus=np.eye(4), z_mm=0.0, gh_z_mm=0.0, name="meshes.parts.AC")
    msg = str(err.value)
    assert "meshes.parts.AC" in msg and "height 0.0 mm" in msg
    assert "-50.0 to -10.0 mm" in msg              # humerus z is distal: 10..50 below the GH centre
    assert "\n" not in msg


def test_ellipse_from_section_moments():
    t = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    ellipse = Polygon(np.c_[3.0 + 24.0 * np.cos(t), -2.0 + 22.0 * np.sin(t)])
    e = sec.section_ellipse(ellipse)
    assert e.a == pytest.approx(24.0, rel=1e-4) and e.b == pytest.approx(22.0, rel=1e-4)
    assert e.center == pytest.approx([3.0, -2.0], abs=1e-9)
    # a ring: holes subtract; second moment of an annulus about its centre = (R^2 + r^2) / 4 per axis
    ring = Point(0, 0).buffer(20.0, 256).difference(Point(0, 0).buffer(10.0, 256))
    area, c, vx, vy = sec.polygon_moments(ring)
    assert area == pytest.approx(np.pi * 300, rel=1e-3)
    assert vx == pytest.approx((400 + 100) / 4, rel=1e-3) and vy == pytest.approx(vx, rel=1e-9)


def test_grid_nodes_density():
    disk = Point(0.3, -0.2).buffer(30.0, 256)
    nodes = sec.grid_nodes(disk, spacing_mm=1.0)
    assert len(nodes) == pytest.approx(disk.area, rel=0.01)
    assert shapely.contains_xy(disk, nodes[:, 0], nodes[:, 1]).all()
    assert np.allclose(nodes, np.round(nodes))                     # on the 1 mm lattice


def test_torus_centres_stay_in_a_crescent_and_repeat():
    outer = Point(0, 0).buffer(40.0, 256)
    crescent = outer.difference(Point(0, 0).buffer(30.0, 256)).intersection(box(0, -50, 50, 50))
    a = sec.torus_centres(crescent, 2, seed=4, n_init=5)
    b = sec.torus_centres(crescent, 2, seed=4, n_init=5)
    assert np.array_equal(a, b)
    # raw k-means centroids of a half ring fall into its hole; they are moved onto the section
    assert all(crescent.distance(Point(*p)) < 1e-6 for p in a)
    assert np.all(np.linalg.norm(a, axis=1) >= 30.0 - 1e-6)


def test_too_small_section_for_the_lines():
    with pytest.raises(MskError, match="node"):
        sec.torus_centres(box(0.1, 0.1, 0.6, 0.6), 2, spacing_mm=1.0, what="section of AC")


def test_bone_section_picks_the_piece_at_the_centre():
    two = box(-5, -5, 5, 5).union(box(20, -20, 60, 20))
    assert sec.bone_section(two, near_xy=(0, 0)).area == pytest.approx(100.0)
    assert sec.bone_section(two).area == pytest.approx(1600.0)


def test_step_two_radius():
    assert sec.torus_radii([-135.51, -135.51], [-175.0, -100.0]).tolist() == pytest.approx([39.49, 35.51])
