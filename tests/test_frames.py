"""Frames from meshes: sphere fit, humerus axis, orthonormal right-handed frames, transforms."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from msk_pipeline.config.mesh import FrameOverrides
from msk_pipeline.core.model import A_REST
from msk_pipeline.errors import MskError
from msk_pipeline.mesh.frames import (
    ShoulderFrames,
    apply,
    build_frames,
    fit_humeral_head,
    fit_sphere,
    humerus_long_axis,
    orthonormal_axes,
    surface_samples,
)


def test_sphere_fit_noisy_cap_recovers_centre_and_radius():
    rng = np.random.default_rng(1)
    centre, radius = np.array([12.0, -40.0, 1300.0]), 24.0
    # a 70-degree cap only, as on a humeral head, with 0.2 mm noise
    u = rng.normal(size=(3000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    u = u[u[:, 2] > np.cos(np.radians(70))]
    pts = centre + u * radius + rng.normal(scale=0.2, size=u.shape)
    fit = fit_sphere(pts)
    assert np.linalg.norm(fit.center - centre) < 0.05
    assert abs(fit.radius - radius) < 0.05
    assert 0.15 < fit.rms < 0.25          # the noise level comes back as the residual


def test_sphere_fit_needs_four_points():
    with pytest.raises(MskError, match="at least 4 points"):
        fit_sphere(np.zeros((3, 3)))


def _toy_humerus(head_r=24.0, shaft_r=11.0, length=306.0):
    """Head sphere at the origin, shaft along -Z, a tubercle bump: humerus axis = -Z.

    Toy scan frame: lateral +X, superior +Z, so posterior (= lateral x superior) is -Y.
    """
    head = trimesh.creation.icosphere(subdivisions=4, radius=head_r)
    shaft = trimesh.creation.cylinder(radius=shaft_r, height=length - head_r,
                                      sections=48)
    shaft.apply_translation([0, 0, -(length - head_r) / 2])
    tubercle = trimesh.creation.icosphere(subdivisions=3, radius=9.0)
    tubercle.apply_translation([head_r - 2.0, 0, -8.0])
    return trimesh.boolean.union([head, shaft, tubercle])


@pytest.fixture(scope="module")
def toy_bones():
    humerus = _toy_humerus()
    scapula = trimesh.creation.box((10, 60, 90))
    scapula.apply_translation([-60, -25, -20])       # medial (-X), posterior (-Y)
    clavicle = trimesh.creation.capsule(height=120, radius=6)
    # runs laterally and backwards, like a clavicle
    clavicle.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], [1, -0.3, 0]))
    clavicle.apply_translation([-60, 30, 35])        # medial, anterior (+Y), superior
    return humerus, scapula, clavicle


def test_head_fit_ignores_tubercle_and_shaft(toy_bones):
    humerus = toy_bones[0]
    pts = surface_samples(humerus)
    axis, _ = humerus_long_axis(pts, proximal_hint=[0, 0, 100])
    assert np.degrees(np.arccos(axis @ [0, 0, -1])) < 0.5
    fit = fit_humeral_head(pts, axis=axis)
    assert np.linalg.norm(fit.center) < 0.3
    assert abs(fit.radius - 24.0) < 0.3


def test_frames_in_a_rotated_scan(toy_bones):
    """A scan frame rotated and shifted: the frames follow the bones, not the scan axes."""
    rot = Rotation.from_euler("xyz", [20, -10, 35], degrees=True).as_matrix()
    shift = np.array([-180.0, -70.0, 1310.0])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rot, shift
    bones = [b.copy().apply_transform(T) for b in toy_bones]
    lateral_scan = rot @ [1.0, 0.0, 0.0]
    fr = build_frames(*bones, overrides=FrameOverrides(lateral=tuple(lateral_scan)))
    assert np.linalg.norm(fr.gh_scan - shift) < 0.3                # head centre
    assert np.degrees(np.arccos(fr.rotation[1] @ (rot @ [0, 0, 1]))) < 0.5   # superior = -axis
    R = fr.rotation
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)                 # right-handed for a right shoulder
    assert np.allclose(np.cross(R[0], R[1]), R[2])                 # posterior = lateral x superior
    assert np.allclose(apply(fr.scan_to_global, fr.gh_scan), 0, atol=1e-9)
    assert np.allclose(apply(fr.scan_to_humerus, fr.cog_scan), 0, atol=1e-9)
    # COG on the axis halfway along the humerus: 306 / 2 - 24 = 129 mm below the head centre
    assert fr.gh_humerus_mm == pytest.approx([0, 0, -129.0], abs=0.5)
    assert fr.humerus_length_mm == pytest.approx(306.0, abs=0.5)
    assert fr.humerus_top_humerus_mm[2] == pytest.approx(-129.0 - 24.0, abs=0.5)
    # the humerus frame at rest is the global frame relabelled: p_h = A_REST^T p_g + gh_h
    p = np.random.default_rng(0).normal(size=(5, 3)) * 50 + shift
    assert np.allclose(fr.to_humerus(p), fr.to_global(p) @ A_REST + fr.gh_humerus_mm, atol=1e-9)


def test_frames_json_round_trip(toy_bones):
    fr = build_frames(*toy_bones, overrides=FrameOverrides(lateral=(1, 0, 0)))
    back = ShoulderFrames.from_dict(fr.to_dict())
    assert np.allclose(back.scan_to_humerus, fr.scan_to_humerus, atol=1e-8)
    assert np.allclose(back.gh_humerus_mm, fr.gh_humerus_mm, atol=1e-8)


def test_left_shoulder_is_the_mirror_image(toy_bones):
    """Mirroring the scan and declaring the side left gives the same model-frame geometry.

    (Up to surface sampling: mirroring reverses the face winding, so the samples differ.)
    """
    right = build_frames(*toy_bones, overrides=FrameOverrides(lateral=(1, 0, 0)))
    M = np.diag([-1.0, 1.0, 1.0, 1.0])
    mirrored = [b.copy().apply_transform(M) for b in toy_bones]
    left = build_frames(*mirrored, overrides=FrameOverrides(lateral=(-1, 0, 0)), side="left")
    assert np.linalg.det(left.rotation) == pytest.approx(-1.0)
    assert np.allclose(left.gh_humerus_mm, right.gh_humerus_mm, atol=0.5)
    p = np.array([[30.0, 5.0, -40.0], [-10.0, 20.0, 15.0]])
    assert np.allclose(left.to_global(p * [-1, 1, 1]), right.to_global(p), atol=0.5)


def test_default_lateral_from_anatomy_is_lateral(toy_bones):
    """Scapula centroid -> GH points anterior, the clavicle posterior: the bisector is lateral (+X)."""
    fr = build_frames(*toy_bones)
    assert fr.sources["lateral"].startswith("bisector")
    assert np.degrees(np.arccos(fr.rotation[0] @ [1, 0, 0])) < 15


def test_orthonormal_axes_rules():
    # posterior only: lateral follows as superior x posterior (right shoulder)
    R = orthonormal_axes(superior=[0, 0, 1], posterior=[0, 1, 0])
    assert np.allclose(R[0], [-1, 0, 0])
    # all three given and consistent (LPS scan, right shoulder)
    R = orthonormal_axes(superior=[0, 0, 1], lateral=[-1, 0, 0], posterior=[0, 1, 0])
    assert np.linalg.det(R) == pytest.approx(1.0)
    with pytest.raises(MskError, match="posterior"):
        orthonormal_axes(superior=[0, 0, 1], lateral=[-1, 0, 0], posterior=[0, -1, 0])
    with pytest.raises(MskError, match="lateral"):
        orthonormal_axes(superior=[0, 0, 1], lateral=[0.1, 0, 1])
    with pytest.raises(MskError, match="lateral"):                 # 20 deg off perpendicular
        orthonormal_axes(superior=[0, 0, 1], lateral=[1, 0, np.tan(np.radians(20))])


def test_overrides_win(toy_bones):
    ov = FrameOverrides(gh_center_mm=(1.0, 2.0, 3.0), humerus_cog_mm=(0.0, 0.0, -120.0),
                        superior=(0, 0, 1), lateral=(1, 0, 0))
    fr = build_frames(*toy_bones, overrides=ov)
    assert np.allclose(fr.gh_scan, [1, 2, 3]) and np.allclose(fr.cog_scan, [0, 0, -120])
    assert fr.sources["gh_center"] == "override"
    assert np.allclose(fr.rotation, [[1, 0, 0], [0, 0, 1], [0, -1, 0]])   # posterior = -Y
    bone = build_frames(*toy_bones, overrides=FrameOverrides(lateral=(1, 0, 0), cog_method="bone_centroid"))
    assert np.allclose(bone.cog_scan, toy_bones[0].center_mass)


def test_zero_direction_refused():
    with pytest.raises(ValueError, match="non-zero"):
        FrameOverrides(lateral=(0, 0, 0))
