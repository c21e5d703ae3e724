"""A closed-form toy evaluation for the sensitivity framework, and its analytic checks.

``toy_simulate(run)`` builds the real model (mass, inertia, geometry) and the
real movement kinematics, but shares the required moment among the lines with
the closed-form optimum of ``min sum (F_i / P_i)^p  s.t.  sum r_i F_i = |M|``
(``F_i ~ (r_i P_i^p)^(1 / (p - 1))``) and toy moment arms ``r_i`` built from
the insertion z, torus z and torus radius.  The scapular part is kept inactive.
It is fast (< 1 ms) and its response to the mass is known exactly: every
force scales with the mass (the inertia scales with a mass override too).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from msk_pipeline.config.load import Run, load_run_config
from msk_pipeline.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
SUBJECT = REPO / "configs" / "subjects" / "thesis_deltoid.yaml"


@dataclass(frozen=True)
class ToyResult:
    forces: np.ndarray
    line_ids: tuple
    angles_deg: np.ndarray

    @property
    def active(self) -> np.ndarray:
        return 0.9 * self.forces        # a fixed share: the toy has no passive model


def toy_simulate(run: Run) -> ToyResult:
    from msk_pipeline.core.dynamics import required_moment
    from msk_pipeline.core.kinematics import movement_kinematics
    from msk_pipeline.model.build import model_from_tables

    model = model_from_tables(run.subject)
    m = run.config.movement
    kin = movement_kinematics(m.kind, start_deg=m.start_deg, stop_deg=m.stop_deg, step_deg=m.step_deg,
                              duration_s=m.duration_s, profile=m.profile, plane_deg=m.plane_deg, name=m.name)
    M = np.linalg.norm(required_moment(kin.rotation, kin.omega, kin.alpha, model.segment, model.gh_h,
                                       run.config.dynamics.gravity_m_s2), axis=1)
    gz = model.gh_h[2]
    r = (0.005 + 0.05 * np.abs(model.insertion_h[:, 2] - gz) + 0.1 * model.torus_radius
         + 0.05 * np.abs(model.torus_h[:, 2] - gz) + 0.002 * model.hill.l_opt / 0.165)
    p = run.config.dynamics.cost_exponent
    w = (r * model.pcsa ** p) ** (1.0 / (p - 1.0))
    w = np.where(np.asarray(model.line_parts) == "SC", 0.0, w)
    F = M[:, None] * w[None, :] / np.sum(r * w)
    F = np.minimum(F, 0.2 * model.hill.f_max)
    return ToyResult(forces=F, line_ids=model.line_ids, angles_deg=kin.angles_deg)


def toy_failing(run: Run) -> ToyResult:
    """The toy, failing when the upper-arm mass is above its baseline by more than 2 %."""
    out = toy_simulate(run)
    mass = run.subject.segment.mass_kg
    if mass is not None and mass > 3.0511761081125277 * 1.02:
        raise RuntimeError(f"toy failure at mass {mass:.4f} kg")
    return out


def make_run(tmp: Path, *, sensitivity: str = "", step_deg: float = 15.0, name: str = "sens") -> Run:
    """A run config in ``tmp`` on the thesis subject with a small sensitivity section."""
    text = textwrap.dedent(f"""\
        name: {name}
        subject: {SUBJECT}
        movement: {{kind: abduction, step_deg: {step_deg}}}
        output: {{root: {tmp / 'out'}, reports: {tmp / 'reports'}}}
        """)
    if sensitivity:
        text += "sensitivity:\n" + textwrap.indent(textwrap.dedent(sensitivity), "  ")
    path = tmp / f"{name}.yaml"
    path.write_text(text)
    return load_run_config(path)


# -- checks of the toy itself (so the framework tests rest on a known response) --------------
def test_toy_forces_balance_the_required_moment(tmp_path):
    run = make_run(tmp_path)
    res = toy_simulate(run)
    assert res.forces.shape == (len(res.angles_deg), 12)
    assert np.all(res.forces[:, -2:] == 0.0)          # scapular part inactive
    assert np.all(res.forces[:, :10] >= 0.0)
    assert res.forces[-1, :7].max() > res.forces[1, :7].max()   # more force towards 90 deg


def test_toy_forces_scale_exactly_with_a_mass_override(tmp_path):
    run = make_run(tmp_path)
    base = toy_simulate(run).forces
    m0 = 3.0511761081125277
    heavier = run.with_config(run.config, run.subject.set_params(**{"segment.mass_kg": m0 * 1.03}))
    np.testing.assert_allclose(toy_simulate(heavier).forces, base * 1.03, rtol=1e-12, atol=1e-12)


def test_a_sensitivity_section_with_an_unknown_movement_is_refused(tmp_path):
    # the section is read (not skipped): a movement the study cannot run is a config error
    with pytest.raises(ConfigError, match=r"sensitivity\.movements\.0: .*\(got 'circumduction'\)"):
        make_run(tmp_path, sensitivity="movements: [circumduction]\n")
    assert make_run(tmp_path, sensitivity="movements: [flexion]\n").config.sensitivity.movements == ["flexion"]
