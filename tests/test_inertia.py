"""Upper-arm inertia from nested elliptic cylinders (Eqs. 5.33-5.36) against Table 8.5 and
against an independent numerical integration."""

import numpy as np
import pytest

from msk_pipeline.core.inertia import segment_from_layers, solid_elliptic_cylinder
from msk_pipeline.errors import MskError

# Table 8.5 (thesis), a, b, l in m, rho in kg/m^3; inertia columns in kg m^2
SKIN = (0.0717, 0.0446, 0.3060, 940)
SOFT = (0.0611, 0.0349, 0.3060, 1000)
BONE = (0.0136, 0.0098, 0.3060, 1900)
CANAL = (0.0075, 0.0059, 0.2909, None)
TABLE_8_5 = {  # layer: (Ixx, Iyy, Izz, decimals printed)
    "skin": (0.0084, 0.0094, 0.0028),
    "soft_tissue": (0.0156, 0.0169, 0.0025),
    "bone": (0.0014, 0.0014, 1.6e-5),
}
HALF_LAST_DIGIT = 0.5e-4   # the table prints four decimals


@pytest.fixture(scope="module")
def thesis_segment():
    return segment_from_layers(SKIN, SOFT, BONE, CANAL)


@pytest.mark.parametrize("layer", ["skin", "soft_tissue", "bone"])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_table_8_5_per_layer(thesis_segment, layer, axis):
    _, table = thesis_segment
    row = table.set_index("layer").loc[layer]
    got = row[["ixx_kg_m2", "iyy_kg_m2", "izz_kg_m2"][axis]]
    want = TABLE_8_5[layer][axis]
    if layer == "bone" and axis == 2:
        # Izz(bone) printed 1.6e-5; Eq. 5.35 gives 1.54e-5 (a thesis slip, docs/notes/dynamics.md);
        # it is 0.3 % of the segment's Izz.
        assert got == pytest.approx(want, rel=0.05)
        return
    # 1 %, or the rounding of the printed value (four decimals) where that is coarser
    assert abs(got - want) <= max(0.01 * want, HALF_LAST_DIGIT)


def test_table_8_5_totals_to_one_percent(thesis_segment):
    seg, table = thesis_segment
    for axis, col in enumerate(["ixx_kg_m2", "iyy_kg_m2", "izz_kg_m2"]):
        want = sum(v[axis] for v in TABLE_8_5.values())
        assert table.set_index("layer").loc["total", col] == pytest.approx(want, rel=0.01)
        assert seg.inertia_cog[axis, axis] == pytest.approx(want, rel=0.01)
    assert np.count_nonzero(seg.inertia_cog - np.diag(np.diag(seg.inertia_cog))) == 0
    # mass = sum of rho pi a b l of the shells (Section 8.2.4); about 3.2 % of the 95 kg subject
    assert 2.5 < seg.mass < 3.5


def test_against_numerical_integration(thesis_segment):
    """Midpoint-rule integration of the density over the cross-section, exact along z."""
    seg, _ = thesis_segment
    n = 1201
    a, b = SKIN[0], SKIN[1]
    hx, hy = 2 * a / n, 2 * b / n
    x = -a + hx * (np.arange(n) + 0.5)
    y = -b + hy * (np.arange(n) + 0.5)
    X, Y = np.meshgrid(x, y, indexing="ij")
    mass = ixx = iyy = izz = 0.0
    # each cylinder adds its density and the next inner one removes it (canal: empty)
    rho = [SKIN[3], SOFT[3] - SKIN[3], BONE[3] - SOFT[3], -BONE[3]]
    for (ca, cb, cl, _), r in zip((SKIN, SOFT, BONE, CANAL), rho, strict=True):
        inside = (X / ca) ** 2 + (Y / cb) ** 2 <= 1.0
        dA = hx * hy * inside
        # integrals over z in [-l/2, l/2] of 1 and z^2: l and l^3 / 12
        mass += r * np.sum(dA) * cl
        ixx += r * np.sum(dA * (Y**2 * cl + cl**3 / 12))
        iyy += r * np.sum(dA * (X**2 * cl + cl**3 / 12))
        izz += r * np.sum(dA * (X**2 + Y**2)) * cl
    assert seg.mass == pytest.approx(mass, rel=2e-3)
    np.testing.assert_allclose(np.diag(seg.inertia_cog), [ixx, iyy, izz], rtol=3e-3)


def test_circular_cylinder_limit():
    r, length, rho = 0.04, 0.3, 1100.0
    m, (ixx, iyy, izz) = solid_elliptic_cylinder(r, r, length, rho)
    assert m == pytest.approx(rho * np.pi * r**2 * length)
    assert izz == pytest.approx(0.5 * m * r**2)            # textbook solid cylinder
    assert ixx == pytest.approx(iyy) == pytest.approx(m * (3 * r**2 + length**2) / 12)
    # a thin tube (skin only, inner radius -> outer) tends to m r^2 about its axis
    seg, _ = segment_from_layers((r, r, length, rho), (0.999 * r, 0.999 * r, length, 1e-9),
                                 (0.01, 0.01, length, 1e-9), (0.005, 0.005, length, None))
    assert seg.inertia_cog[2, 2] == pytest.approx(seg.mass * r**2, rel=2e-3)


def test_layer_objects_with_attributes():
    class Spec:
        def __init__(self, a, b, length, d):
            self.a_m, self.b_m, self.l_m, self.density_kg_m3 = a, b, length, d
    seg1, _ = segment_from_layers(*(Spec(*v) for v in (SKIN, SOFT, BONE, CANAL)))
    seg2, _ = segment_from_layers(SKIN, SOFT, BONE, CANAL)
    assert seg1.mass == seg2.mass
    np.testing.assert_array_equal(seg1.inertia_cog, seg2.inertia_cog)


@pytest.mark.parametrize("layers, field", [
    ((SKIN, (0.08, 0.03, 0.306, 1000), BONE, CANAL), "segment.soft_tissue"),
    ((SKIN, SOFT, BONE, (0.0075, 0.0059, 0.4, None)), "segment.canal"),
    ((SKIN, SOFT, (0.0136, 0.0098, 0.306, None), CANAL), "segment.bone"),
    ((SKIN, SOFT, (0.0136, -0.0098, 0.306, 1900), CANAL), "segment.bone"),
])
def test_bad_layers_raise(layers, field):
    with pytest.raises(MskError) as err:
        segment_from_layers(*layers)
    assert field in str(err.value) and "\n" not in str(err.value)
