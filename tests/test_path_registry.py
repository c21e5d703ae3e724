"""The path-model registry: every registered model conforms, a new model is one class plus one
``register`` call, and the core modules import without cycles."""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from msk_pipeline.config.load import load_run_config
from msk_pipeline.core.flags import DEGENERATE, PathFlag, flag_diagnostics
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.model import ShoulderModel
from msk_pipeline.core.moment_arms import geometric_moment_arm, perturbation_moment_arm
from msk_pipeline.core.paths import PATH_MODELS, PathResult, compute_paths, path_model_names, register, rest_lengths
from msk_pipeline.core.paths.base import attachments_h, humerus_result
from msk_pipeline.errors import ConfigError, InputError
from msk_pipeline.testing.models import two_line_model

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "msk_pipeline" / "core"
THESIS_SUBJECT = ROOT / "configs" / "subjects" / "thesis_deltoid.yaml"
#: models whose obstacles do not move with the pose: r x u is exactly -dL/dtheta (virtual work)
FIXED_OBSTACLES = ("straight", "via_point", "obstacle_set")


@pytest.fixture(scope="module", params=["abduction", "flexion"])
def movement(request):
    return movement_kinematics(request.param, start_deg=0, stop_deg=90, step_deg=1, duration_s=2.0,
                               profile="minimum_jerk", plane_deg=None, name=request.param)


@pytest.fixture(scope="module")
def model() -> ShoulderModel:
    return two_line_model(6, seed=4)


# --- conformance of every registered path model ---------------------------------------------------

@pytest.mark.parametrize("name", path_model_names())
def test_path_model_conforms(name, model, movement):
    impl = PATH_MODELS[name]
    assert impl.name == name
    r = compute_paths(model, movement.rotation, path_model=name, arc_points=6)
    f, n = movement.n_frames, model.n_lines
    assert isinstance(r, PathResult) and r.model == name
    assert r.lengths.shape == (f, n) and r.flags.shape == (f, n) and r.k_bulge.shape == (f, n)
    assert r.action_point.shape == (f, n, 3) and r.action_dir.shape == (f, n, 3)
    assert r.points.shape[:2] == (f, n) and r.points.shape[2] >= 2 and r.points.shape[3] == 3
    for values in (r.lengths, r.action_point, r.action_dir, r.points, r.k_bulge):
        assert np.all(np.isfinite(values))
    assert np.all(r.lengths > 0)
    assert np.allclose(np.linalg.norm(r.action_dir, axis=-1), 1.0)
    # the polyline runs from the origin to the insertion and is never shorter than the chord
    origin_h, insertion_h = attachments_h(model, movement.rotation)
    seg = np.linalg.norm(np.diff(r.points, axis=2), axis=-1).sum(axis=2)
    assert np.all(seg <= r.lengths + 1e-9)
    assert np.all(r.lengths >= np.linalg.norm(origin_h - insertion_h, axis=-1) - 1e-12)
    # continuity between 1-degree frames: the steps shrink with the angle step (a jump would not)
    coarse = np.abs(np.diff(r.lengths, axis=0)).max()
    fine = compute_paths(model, movement.at_angles(np.arange(0.0, 90.0 + 1e-9, 0.1)), path_model=name,
                         with_points=False).lengths
    assert coarse < 3e-3                      # < 3 mm per degree for lines of ~5 cm lever
    assert np.abs(np.diff(fine, axis=0)).max() < 0.2 * coarse, f"{name}: the length jumps"
    # without polylines the lengths and lines of action are the same numbers
    bare = compute_paths(model, movement.rotation, path_model=name, arc_points=6, with_points=False)
    assert np.array_equal(bare.lengths, r.lengths) and np.array_equal(bare.action_dir, r.action_dir)
    assert np.array_equal(bare.flags, r.flags)
    # rest lengths are those of the model at rest
    assert rest_lengths(model, name).shape == (n,)
    assert np.all(np.isfinite(rest_lengths(model, name)))


@pytest.mark.parametrize("name", path_model_names())
def test_moment_arm_is_minus_dl_dtheta(name, model, movement):
    r = compute_paths(model, movement.rotation, path_model=name, with_points=False)

    def lengths(rot):
        return compute_paths(model, rot, path_model=name, with_points=False).lengths

    fd = perturbation_moment_arm(lengths, movement, step_deg=1e-3)
    assert np.all(np.isfinite(fd))
    if name in FIXED_OBSTACLES:
        geo = geometric_moment_arm(r.arms, movement.axis)
        lifted = (r.flags & PathFlag.LIFT_OFF) != 0
        grazing = np.zeros_like(lifted)
        grazing[1:] |= lifted[1:] != lifted[:-1]          # where a line touches or leaves its obstacle
        grazing[:-1] |= lifted[1:] != lifted[:-1]
        ok = ~grazing & ((r.flags & PathFlag.AMBIGUOUS) == 0)
        assert ok.mean() > 0.9
        err = np.abs(geo - fd)[ok]
        assert err.max() < 1e-8, f"{name}: r x u differs from -dL/dtheta by {err.max():.2e} m"
    else:
        # obstacles that move with the pose (the torus radius follows it): -dL/dtheta stays continuous,
        # so its steps shrink with the angle step (a jump would not)
        fine = np.arange(0.0, 90.0 + 1e-9, 0.1)
        h = 1e-3
        fd_fine = -(lengths(movement.at_angles(fine + h)) - lengths(movement.at_angles(fine - h))) / (2 * np.radians(h))
        coarse_step, fine_step = np.abs(np.diff(fd, axis=0)).max(), np.abs(np.diff(fd_fine, axis=0)).max()
        assert np.all(np.isfinite(fd_fine))
        assert fine_step < 0.25 * coarse_step and fine_step < 1.5e-3, f"{name}: moment arm jumps"


@pytest.mark.parametrize("name", path_model_names())
def test_flags_reach_the_diagnostics(name, model, movement):
    r = compute_paths(model, movement.rotation, path_model=name, with_points=False)
    diag = flag_diagnostics(r.flags, movement.angles_deg, model.line_ids, movement.movement)
    expected = {(m.kind, model.line_ids[j]) for m in PathFlag if m & DEGENERATE
                for j in np.flatnonzero(((r.flags & m) != 0).any(axis=0))}
    assert {(i["kind"], i["line_id"]) for i in diag.items} == expected
    assert len(diag.items) == len(expected)
    known = {int(m) for m in PathFlag}
    assert np.all((r.flags & ~np.int64(sum(known))) == 0), "a bit that PathFlag does not name"


def test_obstacle_set_flags_are_set_where_lines_lift_off(model, movement):
    # the conformance above is not vacuous: this model has wrapped and lifted-off frames
    r = compute_paths(model, movement.rotation, path_model="obstacle_set", with_points=False)
    lifted = (r.flags & PathFlag.LIFT_OFF) != 0
    assert lifted.any() and (~lifted).any()


# --- a new path model: one class and one register call --------------------------------------------

@dataclass(frozen=True)
class ChordOptions:
    slack_m: float = 0.0        # added to every length


class ChordPaths:
    """A toy path model: the straight line plus a constant slack, the force along the chord."""

    name = "toy_chord"
    options = ChordOptions

    def compute(self, model, rotation, *, with_points, arc_points, options):
        origin_h, insertion_h = attachments_h(model, rotation)
        chord = origin_h - insertion_h
        length = np.linalg.norm(chord, axis=-1)
        return humerus_result(self.name, model, rotation, lengths=length + options.slack_m, point_h=insertion_h,
                              dir_h=chord / length[..., None],
                              points_h=np.stack([origin_h, insertion_h], axis=2) if with_points else None,
                              tori_h=np.full(length.shape + (3,), np.nan))


@pytest.fixture
def toy_registered():
    register(ChordPaths())
    yield
    PATH_MODELS.pop(ChordPaths.name)


def _run_yaml(tmp_path, model_name: str, **paths) -> Path:
    cfg = {"name": "toy", "subject": str(THESIS_SUBJECT),
           "movement": {"kind": "abduction", "start_deg": 0, "stop_deg": 90, "step_deg": 1},
           "paths": {"model": model_name, **paths},
           "output": {"root": str(tmp_path / "out"), "reports": str(tmp_path / "reports")}}
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_new_path_model_is_one_class_and_one_register_call(toy_registered, model, movement, tmp_path):
    assert "toy_chord" in path_model_names()
    straight = compute_paths(model, movement.rotation, path_model="straight")
    toy = compute_paths(model, movement.rotation, path_model="toy_chord", slack_m=0.01,
                        bulging=True, obstacles=None)      # other models' options are ignored
    assert np.allclose(toy.lengths, straight.lengths + 0.01, rtol=0, atol=1e-15)
    assert np.allclose(toy.arms, straight.arms, rtol=0, atol=1e-15)
    assert toy.points.shape == straight.points.shape
    assert np.allclose(rest_lengths(model, "toy_chord"), rest_lengths(model, "straight"))
    # the run config accepts it, as a registered name
    run = load_run_config(_run_yaml(tmp_path, "toy_chord"))
    assert run.config.paths.model == "toy_chord"
    # a misspelt name is refused with the suggestion from the registry
    with pytest.raises(ConfigError, match=r"paths\.model: .*did you mean 'toy_chord'"):
        load_run_config(_run_yaml(tmp_path, "toy_chrod"))
    # an option no model knows is refused
    with pytest.raises(InputError, match="slak_m"):
        compute_paths(model, movement.rotation, path_model="toy_chord", slak_m=0.01)


def test_unregistered_path_model_is_refused(tmp_path, model, movement):
    assert "toy_chord" not in PATH_MODELS
    with pytest.raises(ConfigError, match=r"paths\.model: Input should be 'torus', 'via_point', 'straight' or "
                                          r"'obstacle_set'"):
        load_run_config(_run_yaml(tmp_path, "toy_chord"))
    with pytest.raises(InputError, match="unknown path model 'toy_chord'"):
        compute_paths(model, movement.rotation, path_model="toy_chord")


def test_register_refuses_duplicates_and_options_without_defaults():
    with pytest.raises(InputError, match="already registered"):
        register(PATH_MODELS["torus"])

    @dataclass(frozen=True)
    class Needs:
        value: float

    class Bad:
        name = "bad_options"
        options = Needs

        def compute(self, *a, **k):  # pragma: no cover - never registered
            raise AssertionError

    with pytest.raises(InputError, match="default"):
        register(Bad())
    assert "bad_options" not in PATH_MODELS


# --- no import cycles in the core -----------------------------------------------------------------

def _core_modules() -> list[str]:
    mods = []
    for path in sorted(CORE.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods.append(".".join(parts))
    return mods


def _imports(module: str) -> set[str]:
    """Every msk_pipeline.core module that ``module`` imports, at module level or inside functions."""
    path = ROOT / Path(*module.split("."))
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    tree = ast.parse(path.read_text())
    core = set(_core_modules())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        out |= {n for n in names if n in core and n != module}
    # a package's own submodules are not a cycle through the package (Python imports the parent first)
    return {m for m in out if not module.startswith(m + ".")}


def test_core_import_graph_has_no_cycle():
    graph = {m: _imports(m) for m in _core_modules()}
    state: dict[str, int] = {}

    def visit(m, stack):
        state[m] = 1
        for dep in sorted(graph[m]):
            if state.get(dep) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(dep):] + [dep]))
            if dep not in state:
                visit(dep, stack + [dep])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])
    assert "msk_pipeline.core.paths" in graph and graph["msk_pipeline.core.obstacle_set"]


def test_every_core_module_imports_alone():
    procs = {m: subprocess.Popen([sys.executable, "-c", f"import {m}"], cwd=ROOT, stderr=subprocess.PIPE)
             for m in _core_modules()}
    failed = {m: p.communicate()[1].decode()[-300:] for m, p in procs.items() if p.wait() != 0}
    assert not failed, failed
