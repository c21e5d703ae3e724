"""Reference corridors: the vendored tables, the schema checks and the OpenSim conversion."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.errors import MskError
from msk_pipeline.validation import references as R

REF = R.DEFAULT_REFERENCE_DIR
SHARED = Path(__file__).resolve().parents[2] / "shared" / "reference"


def _row(**kw):
    row = dict(source="s", citation="c", movement="abduction", angle_deg=0, part="AC", quantity="length",
               min=100, max=200, mean=150, units="mm", sign_convention="n/a")
    row.update(kw)
    return row


def test_thesis_tables_hold_table_9_1_and_9_2():
    t = R.read_corridor_csv(REF / "corridors" / "thesis_tables.csv")
    helm = t[(t["source"] == "thesis_t9_1_helm") & (t["quantity"] == "peak_force")].set_index("part")["mean"]
    assert helm.to_dict() == {"AC": 39.58, "CL": 12.08, "SC": 57.08}
    rest = t[(t["quantity"] == "rest_length")]
    # every mean +/- SD row is symmetric about its mean (typed-in bands are consistent)
    assert np.allclose(rest["max"] - rest["mean"], rest["mean"] - rest["min"], atol=1.5e-3)
    present = rest[rest["role"] == "reproduction"].set_index("part")["mean"]
    assert present.to_dict() == {"AC": 197.6, "CL": 211.15, "SC": 221.2}
    holz = rest[rest["source"] == "thesis_t9_2_holzbaur"]
    assert set(holz["part"]) == {"CL", "SC"} and holz["caveat"].str.contains("garbled").any()


def test_units_are_converted_to_canonical():
    out = R.validate_corridors(pd.DataFrame([_row(min=0.1, max=0.2, mean=0.15, units="m"),
                                             _row(quantity="peak_force_angle", min=None, max=None,
                                                  mean=np.pi / 2, units="rad", angle_deg=None)]))
    assert out["units"].tolist() == ["mm", "deg"]
    assert np.allclose(out["mean"], [150.0, 90.0])


@pytest.mark.parametrize("change, field", [
    (dict(movement="circumduction"), "row 2.movement"),
    (dict(min=300), "row 2.min"),
    (dict(units="N"), "row 2.units"),
    (dict(quantity="volume"), "row 2.quantity"),
    (dict(mean="abc"), "row 2.mean"),
    (dict(citation=""), "row 2.citation"),
])
def test_bad_rows_give_one_line_errors(tmp_path, change, field):
    path = tmp_path / "mine.csv"
    pd.DataFrame([_row(**change)]).to_csv(path, index=False)
    with pytest.raises(MskError) as err:
        R.read_corridor_csv(path)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg and field in msg


def test_missing_column_is_named(tmp_path):
    path = tmp_path / "x.csv"
    pd.DataFrame([_row()]).drop(columns=["units"]).to_csv(path, index=False)
    with pytest.raises(MskError, match="units"):
        R.read_corridor_csv(path)


def test_user_folder_is_picked_up(tmp_path):
    pd.DataFrame([_row(source="my_lab", part="CL")]).to_csv(tmp_path / "lab.csv", index=False)
    refs = R.load_references(user_dirs=[tmp_path, tmp_path / "absent"])
    assert "my_lab" in set(refs["source"]) and "opensim_4models" in set(refs["source"])


def test_pooled_opensim_corridor_matches_the_providers_corridors():
    """Our pooling of the per-model files against corridors.csv computed independently by the provider."""
    ours = R.opensim_corridors(REF / "opensim")
    ours = ours[ours["source"] == "opensim_4models"]
    theirs = pd.read_csv(REF / "opensim" / "corridors.csv")
    theirs["quantity"] = theirs["quantity"].map({"length_m": "length", "moment_arm_m": "moment_arm",
                                                 "length_rel0": "length_rel0"})
    scale = np.where(theirs["quantity"] == "length_rel0", 1.0, 1000.0)
    for col in ("min", "max", "mean"):
        theirs[col] = theirs[col] * scale
    m = ours.merge(theirs, on=["movement", "angle_deg", "part", "quantity"], suffixes=("", "_t"))
    # the only difference: we drop the MoBL DELT3 flexion lengths from 56 deg (wrapping artefact)
    artefact = (m["movement"] == "flexion") & (m["part"] == "SC") & (m["angle_deg"] >= 56) & \
        m["quantity"].isin(["length", "length_rel0"])
    clean = m[~artefact]
    assert len(clean) > 1400
    for col in ("min", "max", "mean"):
        assert np.allclose(clean[col], clean[f"{col}_t"], rtol=1e-6, atol=1e-6)
    assert (m.loc[artefact, "mean"] != m.loc[artefact, "mean_t"]).any()


def test_opensim_sign_convention_middle_deltoid_abducts():
    c = R.opensim_corridors(REF / "opensim")
    ac = c[(c["source"] == "opensim_MoBL_ARMS_41") & (c["quantity"] == "moment_arm") & (c["part"] == "AC")
           & (c["movement"] == "abduction")]
    assert (ac["mean"] > 0).all()      # Holzbaur: DELT2 is an abductor over 0-90 deg


def test_ackland_vendored_matches_conversion_of_the_source():
    ours = R.read_corridor_csv(REF / "corridors" / "ackland2010_rtsa.csv")
    assert (ours["max"] - ours["min"] > 0).all()
    post_flex = ours[(ours["part"] == "SC") & (ours["movement"] == "flexion")]
    assert (post_flex["mean"] < 0).all()          # posterior deltoid is an extensor in flexion
    src = SHARED / "literature_deltoid" / "deltoid_literature_tidy.csv"
    if not src.exists():
        pytest.skip("../shared/reference is absent: cannot check the vendored copy against its source")
    again = R.ackland_corridors(pd.read_csv(src))
    assert np.allclose(again["mean"].to_numpy(), ours["mean"].to_numpy(), atol=1e-4)
    assert np.allclose(again["min"].to_numpy(), ours["min"].to_numpy(), atol=1e-4)
