"""export-osim without OpenSim: .sto/.mot layout, the polynomial term order and fit, the joint
coordinates, the model XML, determinism, errors, and OpenSim results as validation corridors."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from msk_pipeline.cli import cli
from msk_pipeline.errors import MskError
from msk_pipeline.export.coordinates import COORDINATES, axis_jacobian, coordinates_of, humerus_rotation, joint_rotation
from msk_pipeline.export.polyfit import exponents, fit_lengths, term_gradients, terms
from msk_pipeline.io.sto import format_sto, read_sto

ROOT = Path(__file__).resolve().parents[1]
SUBJECT = ROOT / "configs" / "subjects" / "thesis_deltoid.yaml"


def write_run(tmp_path: Path, name: str = "t", model: str = "straight", step_deg: float = 5.0, **dynamics) -> Path:
    cfg = {"name": name, "subject": str(SUBJECT),
           "movement": {"kind": "abduction", "start_deg": 0, "stop_deg": 90, "step_deg": step_deg,
                        "duration_s": 2.0},
           "paths": {"model": model, "bulging": model == "torus", "bone_correction": model == "torus"},
           "dynamics": {"enforce": "all", **dynamics},
           "output": {"root": str(tmp_path / "processed"), "reports": str(tmp_path / "reports")}}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False), encoding="utf-8")
    return path


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=True)


# -- .sto / .mot ---------------------------------------------------------------------------------

def test_sto_has_opensim_header_and_round_trips(tmp_path):
    text = format_sto("forces", [0.0, 0.1, 0.25], {"AC1": [1.0, 2.5, -3.0], "AC2": [0.0, 1e-7, 4.0]},
                      in_degrees=True)
    lines = text.splitlines()
    end = lines.index("endheader")
    assert {"version=1", "nRows=3", "nColumns=3", "inDegrees=yes"} <= set(lines[:end])
    assert lines[end + 1].split("\t") == ["time", "AC1", "AC2"]
    path = tmp_path / "f.sto"
    path.write_text(text)
    table = read_sto(path)
    assert table.in_degrees
    assert table.data["time"].tolist() == [0.0, 0.1, 0.25]
    assert np.allclose(table.data["AC2"], [0.0, 1e-7, 4.0])


def test_read_sto_refuses_a_file_without_endheader(tmp_path):
    path = tmp_path / "bad.sto"
    path.write_text("x\nversion=1\ntime\tA\n0\t1\n")
    with pytest.raises(MskError) as err:
        read_sto(path)
    assert "bad.sto" in str(err.value) and "endheader" in str(err.value)


# -- polynomials ---------------------------------------------------------------------------------

def test_term_order_and_count():
    for order in range(0, 7):
        assert len(exponents(3, order)) == math.comb(order + 3, 3)
    # OpenSim's order for dimension 3, order 2: 1, z, z^2, y, yz, y^2, x, xz, xy, x^2
    x = np.array([2.0, 3.0, 5.0])
    assert terms(x, exponents(3, 2)).tolist() == [1, 5, 25, 3, 15, 9, 2, 10, 6, 4]


def test_fit_recovers_a_polynomial_and_its_gradient():
    rng = np.random.default_rng(3)
    exps = exponents(3, 4)
    coef = rng.normal(size=(2, len(exps)))
    x = rng.uniform(-1, 1, size=(300, 3))
    L = terms(x, exps) @ coef.T
    G = np.einsum("sdt,nt->snd", term_gradients(x, exps), coef)
    fit = fit_lengths(x, L, G, 4)
    assert np.allclose(fit.coefficients, coef, atol=1e-8)
    assert fit.max_length_m.max() < 1e-9 and fit.max_gradient_m.max() < 1e-8
    # a numerical gradient of the fitted value equals its analytic gradient
    h = 1e-6
    num = (fit.value(x[:5] + [h, 0, 0]) - fit.value(x[:5] - [h, 0, 0])) / (2 * h)
    assert np.allclose(num, fit.gradient(x[:5])[..., 0], atol=1e-6)


# -- coordinates ---------------------------------------------------------------------------------

def test_coordinates_round_trip_and_jacobian():
    rng = np.random.default_rng(0)
    q = rng.uniform([-1.0, -1.0, -1.5], [2.0, 1.0, 1.5], size=(50, 3))
    assert np.allclose(coordinates_of(humerus_rotation(q)), q, atol=1e-10)
    # omega = J qdot: compare with the rotation's numerical derivative
    h = 1e-6
    for k in range(3):
        dR = (joint_rotation(q + h * np.eye(3)[k]) - joint_rotation(q - h * np.eye(3)[k])) / (2 * h)
        W = dR @ np.swapaxes(joint_rotation(q), 1, 2)
        omega = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
        assert np.allclose(omega, axis_jacobian(q)[..., k], atol=1e-6)


def test_abduction_and_flexion_are_single_coordinates():
    from msk_pipeline.core.kinematics import movement_kinematics

    for kind, k in (("abduction", 0), ("flexion", 2)):
        kin = movement_kinematics(kind, stop_deg=90, step_deg=10)
        q = coordinates_of(kin.rotation)
        assert np.allclose(np.degrees(q[:, k]), kin.angles_deg, atol=1e-9)
        assert np.allclose(np.delete(q, k, axis=1), 0.0, atol=1e-12)


# -- the stage -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def straight_export(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("osim")
    cfg = write_run(tmp)
    assert invoke("-q", "simulate", cfg).exit_code == 0
    result = invoke("-q", "export-osim", cfg)
    assert result.exit_code == 0, result.output
    return tmp, cfg


def test_export_writes_model_movement_and_results(straight_export, thesis_model):
    tmp, cfg = straight_export
    out = tmp / "exports" / "t"
    names = sorted(p.name for p in out.iterdir())
    for f in ("t.osim", "t.mot", "t_reserves.xml", "t_StaticOptimization_force.sto",
              "t_StaticOptimization_activation.sto", "t_MuscleAnalysis_Length.sto",
              "t_JointReaction_ReactionLoads.sto", "t_reserve_moments.sto", "t_residual_moments.sto",
              *(f"t_MuscleAnalysis_MomentArm_{c}.sto" for c in COORDINATES)):
        assert f in names
    root = ET.parse(out / "t.osim").getroot()
    assert root.tag == "OpenSimDocument" and root.get("Version") == "40600"
    muscles = root.findall(".//ForceSet/objects/DeGrooteFregly2016Muscle")
    assert [m.get("name") for m in muscles] == list(thesis_model.line_ids)
    humerus = root.find(".//BodySet/objects/Body[@name='humerus']")
    assert float(humerus.find("mass").text) == pytest.approx(thesis_model.segment.mass, rel=1e-12)
    assert float(muscles[0].find("max_isometric_force").text) == pytest.approx(thesis_model.hill.f_max[0])
    coords = [c.get("name") for c in root.findall(".//CustomJoint/coordinates/Coordinate")]
    assert coords == list(COORDINATES)
    # .mot: degrees, time column, abduction is the first coordinate
    mot = read_sto(out / "t.mot")
    assert mot.in_degrees and list(mot.data.columns) == ["time", *COORDINATES]
    assert mot.data["gh_abduction"].iloc[-1] == pytest.approx(90.0)
    # the record in the run folder
    table = (tmp / "processed" / "t" / "osim_export.csv").read_text()
    assert "t.osim" in table


def test_export_is_byte_identical_when_repeated(straight_export):
    tmp, cfg = straight_export
    out = tmp / "exports" / "t"
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert invoke("-q", "export-osim", cfg).exit_code == 0
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert before == after


def test_exported_straight_lengths_are_the_projects(straight_export):
    tmp, _ = straight_export
    out = tmp / "exports" / "t"
    sim = np.load(tmp / "processed" / "t" / "simulation.npz")
    sto = read_sto(out / "t_MuscleAnalysis_Length.sto").data
    assert np.allclose(sto.drop(columns="time").to_numpy(), sim["lengths_m"], rtol=1e-9, atol=0)
    assert np.allclose(sto["time"], sim["time_s"], atol=1e-9)


def test_export_before_simulate_is_a_one_line_error(tmp_path):
    cfg = write_run(tmp_path, name="nosim")
    result = invoke("export-osim", cfg)
    assert result.exit_code == 2
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1 and "simulation.npz" in errors[0] and "msk simulate" in errors[0]


def test_export_is_not_part_of_msk_run():
    from msk_pipeline.pipeline import STAGE_BY_NAME

    assert STAGE_BY_NAME["export-osim"].in_run is False
    assert STAGE_BY_NAME["simulate"].in_run is True


# -- OpenSim results as corridors ----------------------------------------------------------------

def _user_run(tmp_path: Path) -> Path:
    t = np.linspace(0.0, 1.0, 11)
    angle = np.linspace(0.0, 90.0, 11)
    (tmp_path / "motion.mot").write_text(format_sto("motion", t, {"elv_angle": angle}, in_degrees=True))
    (tmp_path / "ma.sto").write_text(format_sto("MomentArm", t, {"DELT1": 0.01 + 0 * t, "DELT2": 0.02 + 0.01 * t,
                                                                 "DELT3": -0.005 + 0 * t}))
    mapping = {"source": "my_run", "citation": "me, OpenSim 4.6", "movement": "abduction",
               "quantity": "moment_arm", "file": "ma.sto", "units": "m", "sign": 1,
               "angle": {"file": "motion.mot", "column": "elv_angle"},
               "columns": {"DELT1": "CL", "DELT2": "AC", "DELT3": "SC"}}
    path = tmp_path / "mine.opensim.yaml"
    path.write_text(yaml.safe_dump(mapping, sort_keys=False))
    return path


def test_opensim_results_become_corridors(tmp_path):
    from msk_pipeline.validation.opensim_results import opensim_result_references, sto_corridors
    from msk_pipeline.validation.references import CORRIDOR_COLUMNS

    rows = sto_corridors(_user_run(tmp_path))
    assert list(rows.columns) == list(CORRIDOR_COLUMNS)
    assert set(rows["part"]) == {"AC", "CL", "SC"} and (rows["units"] == "mm").all()
    ac = rows[rows["part"] == "AC"].sort_values("angle_deg")
    assert ac["angle_deg"].tolist() == pytest.approx(np.linspace(0, 90, 11).tolist())
    assert ac["mean"].iloc[-1] == pytest.approx(30.0)          # 0.03 m at t = 1 s
    both = opensim_result_references([tmp_path, tmp_path / "absent"])
    assert len(both) == len(rows)


def test_opensim_mapping_errors_name_the_file_and_field(tmp_path):
    from msk_pipeline.validation.opensim_results import sto_corridors

    path = _user_run(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["columns"]["DELT9"] = "AC"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(MskError) as err:
        sto_corridors(path)
    assert "mine.opensim.yaml" in str(err.value) and "DELT9" in str(err.value)
    data["columns"].pop("DELT9")
    data["quantity"] = "stiffness"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(MskError) as err:
        sto_corridors(path)
    assert "quantity" in str(err.value)


@pytest.mark.slow
def test_validate_reads_an_opensim_run_beside_the_config(tmp_path):
    """A mapping file in references/ beside the config makes a user's OpenSim run one more
    corridor of `msk validate` (validation.csv names its source)."""
    import pandas as pd

    cfg = write_run(tmp_path, name="v", model="torus", step_deg=10.0)
    refs = tmp_path / "references"
    refs.mkdir()
    _user_run(refs)
    assert invoke("-q", "simulate", cfg).exit_code == 0
    assert invoke("-q", "moment-arms", cfg).exit_code == 0
    result = invoke("-q", "validate", cfg)
    assert result.exit_code == 0, result.output
    table = pd.read_csv(tmp_path / "processed" / "v" / "validation.csv")
    mine = table[table["source"] == "my_run"]
    assert not mine.empty and set(mine["quantity"]) == {"moment_arm"}
