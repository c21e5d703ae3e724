"""Torus paths stay continuous through the torus-plane crossing (docs/interpretation.md,
"Torus radius through the torus-plane crossing").

For every shipped subject (thesis tables in both readings of Table 8.2, the
bundled subject, BodyParts3D) and movement (abduction, flexion, extension, an
elevation plane), every frame and every line:

* the moment-arm step between 1-degree frames is no larger than that of the
  via-point model through the same torus centres plus 6 mm per degree, plus
  twice the smallest step *any* radius rule that keeps Step II at rest could
  reach (``2 k |h0| / dtheta^2``, proved in docs/interpretation.md; it matters
  only for lines that cross their plane within a few degrees of rest);
* at a 0.01-degree step through every crossing angle the second difference of
  the length stays within the same bound (no kink: a kink of the length is a
  jump of the moment arm, and shows as a second difference of
  ``jump * step`` instead of ``slope * step^2``);
* at the crossing the moment arm equals the via-point one within 0.5 mm.

The crossing angles are found here by bisection on the height of the origin
over its torus plane, independently of :mod:`msk_pipeline.core.crossings`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from msk_pipeline.core.flags import PathFlag
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.paths import compute_paths, rest_lengths
from tests.conftest import CONFIGS, ROOT, shared_or_skip

MOVEMENTS = {"abduction": ("abduction", None, 90.0), "flexion": ("flexion", None, 90.0),
             "extension": ("extension", None, 45.0), "elevation_45": ("elevation", 45.0, 90.0)}
STEP_BOUND_MM_PER_DEG = 6.0
FD_DEG = 0.05


def _kin(movement: str, step_deg: float = 1.0, start_deg: float = 0.0, stop_deg: float | None = None):
    kind, plane, stop = MOVEMENTS[movement]
    return movement_kinematics(kind, start_deg=start_deg, stop_deg=stop if stop_deg is None else stop_deg,
                               step_deg=step_deg, plane_deg=plane)


def _lengths(model, rotation, rule="smooth"):
    """Torus lengths and the via-point lengths through the same (bulged, corrected) centres."""
    res = compute_paths(model, rotation, path_model="torus", with_points=False, torus_radius=rule)
    origin_h = model.to_humerus(model.origin_g, rotation)
    via = (np.linalg.norm(origin_h - res.tori_h, axis=-1)
           + np.linalg.norm(res.tori_h - model.insertion_h, axis=-1))
    return res.lengths, via


def _moment_arms(model, kin, angles_deg, rule="smooth"):
    """Minus dL/dtheta (mm) of the torus and via-point paths by central differences."""
    up = _lengths(model, kin.at_angles(np.asarray(angles_deg) + FD_DEG), rule)
    down = _lengths(model, kin.at_angles(np.asarray(angles_deg) - FD_DEG), rule)
    return [-(u - d) / (2 * np.radians(FD_DEG)) * 1e3 for u, d in zip(up, down, strict=True)]


def _height(model, kin, angle_deg):
    return (model.to_humerus(model.origin_g, kin.at_angles(np.atleast_1d(angle_deg)))[..., 2]
            - model.torus_h[:, 2])


def _crossings(model, kin):
    """(line, angle_deg) of every sign change of the origin's height over its torus plane."""
    grid = np.arange(kin.angles_deg[0], kin.angles_deg[-1] + 1e-9, 0.5)
    h = _height(model, kin, grid)
    out = []
    for j in range(model.n_lines):
        for i in np.flatnonzero(np.sign(h[1:, j]) != np.sign(h[:-1, j])):
            lo, hi = grid[i], grid[i + 1]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if np.sign(_height(model, kin, mid)[0, j]) == np.sign(h[i, j]):
                    lo = mid
                else:
                    hi = mid
            out.append((j, 0.5 * (lo + hi)))
    return out


def _least_step(model, kin, j, theta_c):
    """Smallest moment-arm step (mm/deg) of any radius rule R(theta) with R = |h0| at rest (0 deg),
    R = 0 and R' = 0 at the crossing: 2 k |h0| / dtheta^2, k = dL/dR at R = 0 there."""
    rot = kin.at_angles(np.array([theta_c]))
    origin_h = model.to_humerus(model.origin_g, rot)
    from msk_pipeline.core.paths import _torus_lengths

    def length(r):
        return _torus_lengths(origin_h, model.insertion_h, model.torus_h, np.full((1, model.n_lines), r))[0, j]

    k = (length(1e-5) - length(0.0)) / 1e-5
    h0 = abs(model.origin_rest_h[j, 2] - model.torus_h[j, 2]) * 1e3
    dtheta = np.radians(abs(theta_c))
    return 2.0 * k * h0 / dtheta ** 2 / np.degrees(1.0)


def _bundled_model(thesis_model):
    """The bundled subject's lines as its generator made them (ground_truth.json)."""
    path = ROOT / "data" / "raw" / "synthetic_shoulder" / "ground_truth.json"
    if not path.exists():
        import subprocess
        import sys
        import tempfile
        out = tempfile.mkdtemp()
        subprocess.run([sys.executable, str(ROOT / "scripts" / "make_synthetic_subject.py"), "--out", out],
                       check=True, capture_output=True)
        path = Path(out) / "ground_truth.json"
    truth = json.loads(path.read_text())
    lines = [truth["lines"][lid] for lid in thesis_model.line_ids]
    origin = np.array([ln["origin_global_mm"] for ln in lines]) * 1e-3
    torus = np.array([ln["torus_humerus_mm"] for ln in lines]) * 1e-3
    insertion = np.array([ln["insertion_humerus_mm"] for ln in lines]) * 1e-3
    model = thesis_model.replace(origin_g=origin, insertion_h=insertion, torus_h=torus,
                                 gh_h=np.asarray(truth["gh_center_humerus_mm"]) * 1e-3)
    return model.replace(torus_radius=np.abs(model.origin_rest_h[:, 2] - torus[:, 2]))


@pytest.fixture(scope="module")
def bp3d_model(tmp_path_factory):
    shared_or_skip("data", "real", "bodyparts3d", "right_humerus.ply")
    from msk_pipeline.config import load_run_config
    from msk_pipeline.io.manifest import RunFolder
    from msk_pipeline.io.meshes import load_mesh, mesh_bytes
    from msk_pipeline.mesh.jobs import mesh_name
    from msk_pipeline.model.build import build_model
    from msk_pipeline.stages.attachments import run_attachments
    from msk_pipeline.stages.inputs import read_front_end
    from msk_pipeline.stages.tori import run_tori

    run = load_run_config(CONFIGS / "bodyparts3d_abduction.yaml")
    run = run.with_config(run.config.set_params(**{"output.root": str(tmp_path_factory.mktemp("bp3d"))}))
    mc = run.subject.meshes
    folder = RunFolder(run.folder)
    for name, rel in {"humerus": mc.humerus, "scapula": mc.scapula, "clavicle": mc.clavicle,
                      **{k: v.mesh for k, v in mc.parts.items()}}.items():
        folder.write_bytes(mesh_name(name), mesh_bytes(load_mesh(run.subject_file(rel))), stage="clean-mesh")
    run_attachments(run)
    run_tori(run)
    return build_model(run, read_front_end(run.folder))


@pytest.fixture(params=["thesis", "literal", "bundled", "bodyparts3d"])
def subject_model(request, thesis_model, literal_model):
    if request.param == "thesis":
        return thesis_model
    if request.param == "literal":
        return literal_model
    if request.param == "bundled":
        return _bundled_model(thesis_model)
    return request.getfixturevalue("bp3d_model")


def _allowed(model, kin, via_step):
    """Per line: the via-point step + 6 mm/deg + twice the least step of any rule (crossing lines)."""
    allowed = via_step + STEP_BOUND_MM_PER_DEG
    for j, theta_c in _crossings(model, kin):
        allowed[j] += 2.0 * _least_step(model, kin, j, theta_c)
    return allowed


@pytest.mark.parametrize("movement", sorted(MOVEMENTS))
def test_moment_arm_steps_bounded_at_every_frame(subject_model, movement):
    kin = _kin(movement)
    torus, via = _moment_arms(subject_model, kin, kin.angles_deg)
    step_t = np.abs(np.diff(torus, axis=0)).max(axis=0)
    step_v = np.abs(np.diff(via, axis=0)).max(axis=0)
    allowed = _allowed(subject_model, kin, step_v)
    bad = {subject_model.line_ids[j]: (round(step_t[j], 2), round(allowed[j], 2))
           for j in np.flatnonzero(step_t > allowed)}
    assert not bad, bad


@pytest.mark.parametrize("movement", sorted(MOVEMENTS))
def test_no_kink_through_each_crossing(subject_model, movement):
    kin = _kin(movement)
    crossings = _crossings(subject_model, kin)
    _, via = _moment_arms(subject_model, kin, kin.angles_deg)
    allowed = _allowed(subject_model, kin, np.abs(np.diff(via, axis=0)).max(axis=0))
    for j, theta_c in crossings:
        lo = max(theta_c - 0.5, kin.angles_deg[0])
        fine = _kin(movement, step_deg=0.01, start_deg=lo, stop_deg=min(theta_c + 0.5, kin.angles_deg[-1]))
        L = _lengths(subject_model, fine.rotation)[0][:, j] * 1e3
        curvature = np.abs(np.diff(L, 2)) / 0.01 ** 2          # mm / deg^2 = moment-arm step per degree
        assert curvature.max() <= allowed[j], (subject_model.line_ids[j], theta_c, curvature.max())


@pytest.mark.parametrize("movement", sorted(MOVEMENTS))
def test_moment_arm_at_crossing_is_the_via_point_one(subject_model, movement):
    kin = _kin(movement)
    for j, theta_c in _crossings(subject_model, kin):
        torus, via = _moment_arms(subject_model, kin, np.array([theta_c]))
        assert abs(torus[0, j] - via[0, j]) <= 0.5, (subject_model.line_ids[j], theta_c)


def test_today_rule_fails_the_same_checks(thesis_model):
    """The checks above can fail: Step II at every pose (R = |h|) jumps at the crossing."""
    kin = _kin("abduction")
    torus, via = _moment_arms(thesis_model, kin, kin.angles_deg, rule="current")
    step_t = np.abs(np.diff(torus, axis=0)).max(axis=0)
    step_v = np.abs(np.diff(via, axis=0)).max(axis=0)
    assert (step_t > _allowed(thesis_model, kin, step_v)).any()


@pytest.mark.parametrize("movement", sorted(MOVEMENTS))
def test_no_origin_inside_its_sphere(thesis_model, movement):
    """The smooth rule never puts an origin inside its wrapping sphere; the rest radius does."""
    kin = _kin(movement)
    smooth = compute_paths(thesis_model, kin.rotation, path_model="torus", with_points=False)
    assert not (smooth.flags & PathFlag.INSIDE_SPHERE).any()


def test_rest_radius_puts_origins_inside(thesis_model):
    rest = compute_paths(thesis_model, _kin("abduction").rotation, path_model="torus", with_points=False,
                         torus_radius="rest")
    assert (rest.flags & PathFlag.INSIDE_SPHERE).any()


def test_rest_lengths_are_those_of_step_two(thesis_model):
    """At rest the smooth rule is Step II: same rest lengths as R = |h| (Table 9.2 reading)."""
    from msk_pipeline.core.model import A_REST

    for rule in ("smooth", "current"):
        at_rest = compute_paths(thesis_model, A_REST[None], path_model="torus", bulging=False,
                                with_points=False, torus_radius=rule).lengths[0]
        assert np.allclose(at_rest, rest_lengths(thesis_model), atol=1e-12)


@pytest.mark.parametrize("movement", sorted(MOVEMENTS))
def test_line_of_action_moment_arm_continuous_through_each_crossing(subject_model, movement):
    """The moment arm the dynamics uses (r x u about the movement axis) has no jump at the crossing:
    at a 0.01-degree step its slope stays within its own largest slope between 1-degree frames
    plus 6 mm per degree (a jump of J mm would show as a slope of 100 J mm per degree)."""
    kin = _kin(movement)

    def geom(k):
        return compute_paths(subject_model, k.rotation, path_model="torus", with_points=False).arms @ k.axis * 1e3

    coarse = np.abs(np.diff(geom(kin), axis=0)).max(axis=0)
    for j, theta_c in _crossings(subject_model, kin):
        fine = _kin(movement, step_deg=0.01, start_deg=max(theta_c - 0.5, kin.angles_deg[0]),
                    stop_deg=min(theta_c + 0.5, kin.angles_deg[-1]))
        slope = np.abs(np.diff(geom(fine)[:, j])) / 0.01
        assert slope.max() <= coarse[j] + STEP_BOUND_MM_PER_DEG, (subject_model.line_ids[j], theta_c, slope.max())
