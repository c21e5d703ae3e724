"""Attachment areas, k-means, pairing, PCSA, and the attachments/tori stages on a toy subject."""

from __future__ import annotations

import itertools
import textwrap

import numpy as np
import pandas as pd
import pytest
import trimesh

from msk_pipeline.errors import MskError
from msk_pipeline.mesh import attachments as att
from msk_pipeline.mesh.pcsa import part_pcsa

# -- distances and contact areas -------------------------------------------------------------

def test_surface_distance_matches_trimesh_proximity():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=10.0)
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(300, 3)) * 8
    d, cp = att.TriangleSoupDistance.of_mesh(mesh, max_edge_mm=2.0).query(pts)
    ref_cp, ref_d, _ = trimesh.proximity.closest_point(mesh, pts)
    assert np.allclose(d, ref_d, atol=1e-9)
    assert np.allclose(np.linalg.norm(cp - pts, axis=1), d)


def test_subdivision_keeps_the_surface():
    mesh = trimesh.creation.cylinder(radius=11.0, height=200.0, sections=24)   # slivers on the side
    sub = att.subdivide_triangles(mesh.triangles, 2.0)
    assert np.linalg.norm(sub - np.roll(sub, 1, axis=1), axis=2).max() <= 2.0 + 1e-9
    area = 0.5 * np.linalg.norm(np.cross(sub[:, 1] - sub[:, 0], sub[:, 2] - sub[:, 0]), axis=1)
    assert area.sum() == pytest.approx(mesh.area, rel=1e-12)
    # every piece vertex lies on the original surface: a cap, or between the facets and the circle
    v = sub.reshape(-1, 3)
    r = np.linalg.norm(v[:, :2], axis=1)
    on_cap = np.isclose(np.abs(v[:, 2]), 100.0) & (r <= 11.0 + 1e-9)
    on_side = (r >= 11.0 * np.cos(np.pi / 24) - 1e-9) & (r <= 11.0 + 1e-9)
    assert (on_cap | on_side).all()


def test_within_is_exact_at_the_tolerance():
    bone = att.TriangleSoupDistance.of_mesh(trimesh.creation.box((10, 10, 10)), max_edge_mm=3.0)
    x = np.linspace(5.0, 7.0, 201)
    pts = np.c_[x, np.zeros_like(x), np.zeros_like(x)]     # distance x - 5 from the face x = 5
    assert np.array_equal(bone.within(pts, 1.0), x - 5.0 <= 1.0)


def test_contact_area_of_two_boxes():
    """Muscle box 0.5 mm from a bone face: contact = facing side + 0.5 mm strips of the sides."""
    bone = trimesh.creation.box(bounds=[[0, 0, 0], [10, 10, 10]])
    muscle = trimesh.creation.box(bounds=[[10.5, 2, 2], [20, 8, 8]])
    nodes = att.contact_nodes(muscle, att.TriangleSoupDistance.of_mesh(bone), tolerance_mm=1.0,
                              spacing_mm=0.25)
    expected = 6 * 6 + 4 * 6 * 0.5
    assert nodes.area == pytest.approx(expected, rel=0.05)
    assert nodes.points[:, 0].max() <= 11.0 + 0.25


def test_nodes_of_a_sliver_stay_few_and_keep_the_area():
    sliver = np.array([[[0, 0, 0], [120, 0, 0], [0, 0.25, 0]]], dtype=float)
    n = att.triangle_nodes(sliver, spacing_mm=1.0)
    assert n.area == pytest.approx(15.0)
    assert 120 <= len(n) <= 500                  # about one per mm along it, not one per mm squared
    assert np.sum(n.areas[n.points[:, 0] < 60]) / 15.0 == \
        pytest.approx(0.75, abs=0.02)            # the wide half holds 3/4 of the area


# -- k-means ----------------------------------------------------------------------------------

def _blobs():
    rng = np.random.default_rng(0)
    return np.r_[rng.normal([0, 0, 0], 1, (200, 3)), rng.normal([20, 0, 0], 1, (200, 3)),
                 rng.normal([0, 25, 0], 1, (200, 3))]


def test_kmeans_is_deterministic_for_a_seed():
    pts = _blobs()
    a, _ = att.kmeans_centres(pts, 3, seed=7, n_init=4)
    b, _ = att.kmeans_centres(pts, 3, seed=7, n_init=4)
    assert np.array_equal(a, b)


def test_kmeans_area_weighting():
    pts = _blobs()
    w = np.random.default_rng(1).uniform(0.1, 3.0, len(pts))
    c, _ = att.kmeans_centres(pts, 1, weights=w)
    assert np.allclose(c[0], np.average(pts, axis=0, weights=w))          # k = 1: weighted mean
    # integer weights act like repeated nodes (an independent route to the same clustering)
    wi = np.random.default_rng(2).integers(1, 4, len(pts))
    cw, _ = att.kmeans_centres(pts, 3, weights=wi, seed=0)
    cr, _ = att.kmeans_centres(np.repeat(pts, wi, axis=0), 3, seed=0)
    def order(c):
        return c[np.lexsort(c.T[::-1])]

    assert np.allclose(order(cw), order(cr), atol=1e-6)


def test_kmeans_errors():
    with pytest.raises(MskError, match="2 node"):
        att.kmeans_centres(np.zeros((2, 3)), 3, what="AC origin")
    with pytest.raises(MskError, match="zero lines"):
        att.kmeans_centres(np.zeros((5, 3)), 0)


def test_attachment_points_lie_on_the_area():
    """Centroids of a curved patch fall inside the curve; projection puts them back on it."""
    cyl = trimesh.creation.cylinder(radius=20.0, height=30.0, sections=180)
    side = np.abs(cyl.face_normals[:, 2]) < 0.5
    cen = cyl.triangles_center
    patch = side & (cen[:, 0] > 5)                       # a 150-degree strip of the side
    nodes = att.surface_nodes(cyl, spacing_mm=1.0, faces=np.flatnonzero(patch))
    pts = att.attachment_points(nodes, 4, seed=0)
    r = np.linalg.norm(pts[:, :2], axis=1)
    assert np.allclose(r, 20.0 * np.cos(np.pi / 180), atol=0.01)   # on the faceted surface


# -- pairing ----------------------------------------------------------------------------------

def _fan(n, rng):
    """A fan: origins on a wide arc above, tori on an arc at z = 0, insertions on a short line below."""
    t = np.linspace(-1.0, 1.0, n)
    origins = np.c_[40 * np.sin(t), 40 * np.cos(t) - 30, np.full(n, 40.0)]
    tori = np.c_[30 * np.sin(t), 30 * np.cos(t) - 25, np.zeros(n)]
    insertions = np.c_[6 * t, 10 + 0 * t, -140 + 3 * t]
    return origins, tori, insertions, rng.permutation(n), rng.permutation(n)


@pytest.mark.parametrize("n", [2, 3, 7, 12])
def test_pairing_sends_neighbours_to_neighbours(n):
    rng = np.random.default_rng(n)
    o, t, i, pi, pt = _fan(n, rng)
    i_sh, t_sh = i[pi], t[pt]
    perm = att.pair_min_distance(o, i_sh)
    assert np.array_equal(pi[perm], np.arange(n))          # origin k got insertion k
    tperm = att.assign_tori(o, i_sh[perm], t_sh)
    assert np.array_equal(pt[tperm], np.arange(n))          # and torus k


def test_pairing_is_the_brute_force_optimum():
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(6, 3)) * 10, rng.normal(size=(6, 3)) * 10 + [0, 0, 50]
    perm = att.pair_min_distance(a, b)
    best = min(itertools.permutations(range(6)),
               key=lambda p: np.linalg.norm(a - b[list(p)], axis=1).sum())
    assert np.linalg.norm(a - b[perm], axis=1).sum() == pytest.approx(
        np.linalg.norm(a - b[list(best)], axis=1).sum())


def test_order_across_runs_anterior_to_posterior():
    pts = np.array([[0, 0, 30.0], [1, 0, -20.0], [0, 1, 5.0]])
    assert att.order_across(pts, prefer=[(0, 0, 1), (1, 0, 0)]).tolist() == [1, 2, 0]


# -- PCSA -------------------------------------------------------------------------------------

def test_pcsa_of_an_analytic_cylinder():
    """A cylinder between two bones: PCSA = V / L = pi r^2 (and 3 lines for 3.14 cm2)."""
    r, h = 10.0, 120.0
    muscle = trimesh.creation.cylinder(radius=r, height=h, sections=256)
    top = trimesh.creation.box(bounds=[[-30, -30, h / 2 + 0.2], [30, 30, h / 2 + 10]])
    bottom = trimesh.creation.box(bounds=[[-30, -30, -h / 2 - 10], [30, 30, -h / 2 - 0.2]])
    o = att.contact_nodes(muscle, att.TriangleSoupDistance.of_mesh(top), tolerance_mm=0.5)
    i = att.contact_nodes(muscle, att.TriangleSoupDistance.of_mesh(bottom), tolerance_mm=0.5)
    length = np.linalg.norm(o.centroid - i.centroid)
    res = part_pcsa("X", volume_mm3=muscle.volume, length_mm=length)
    assert res.pcsa_cm2 == pytest.approx(np.pi * r * r / 100, rel=0.01)
    assert res.n_lines == 3
    assert part_pcsa("X", volume_mm3=muscle.volume, length_mm=length, n_lines=5).n_lines == 5
    assert part_pcsa("X", volume_mm3=muscle.volume, length_mm=length, pcsa_for_lines_cm2=6.78).n_lines == 7


def test_pcsa_errors():
    with pytest.raises(MskError, match="volume"):
        part_pcsa("AC", volume_mm3=-5.0, length_mm=10.0)
    with pytest.raises(MskError, match="length"):
        part_pcsa("AC", volume_mm3=5.0, length_mm=0.0)


# -- the stages on a toy subject ---------------------------------------------------------------

def _toy_meshes():
    """Scan frame = lateral +X, superior +Z (posterior -Y); GH centre at the origin."""
    head = trimesh.creation.icosphere(subdivisions=4, radius=24.0)
    shaft = trimesh.creation.cylinder(radius=11.0, height=282.0, sections=48)
    shaft.apply_translation([0, 0, -141.0])
    tuberosity = trimesh.creation.box(bounds=[[8, -6, -140], [30, 6, -130.5]])   # a shelf
    humerus = trimesh.boolean.union([head, shaft, tuberosity])
    scapula = trimesh.creation.box(bounds=[[-60, -20, 40.5], [40, 20, 50]])      # an acromion roof
    clavicle = trimesh.creation.box(bounds=[[-100, 20, 30], [-40, 40, 45]])
    upper = trimesh.creation.box(bounds=[[27, -15, 20], [37, 15, 40]])
    lower = trimesh.creation.box(bounds=[[16, -15, -130], [26, 15, -110]])
    muscle = trimesh.convex.convex_hull(np.r_[upper.vertices, lower.vertices])
    return {"humerus": humerus, "scapula": scapula, "clavicle": clavicle, "AC": muscle}


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    from msk_pipeline.config import load_run_config
    from msk_pipeline.io.manifest import RunFolder
    from msk_pipeline.io.meshes import mesh_bytes

    root = tmp_path_factory.mktemp("toy")
    meshes = _toy_meshes()
    for name, m in meshes.items():
        m.export(root / f"{name}.ply")
    (root / "subject.yaml").write_text(textwrap.dedent("""\
        name: toy
        frames: {gh_center_humerus_mm: [0, 0, -135.51]}
        bone_ellipse: {a_mm: 24, b_mm: 22}
        segment:
          skin: {a_m: 0.0717, b_m: 0.0446, l_m: 0.306, density_kg_m3: 940}
          soft_tissue: {a_m: 0.0611, b_m: 0.0349, l_m: 0.306, density_kg_m3: 1000}
          bone: {a_m: 0.0136, b_m: 0.0098, l_m: 0.306, density_kg_m3: 1900}
          canal: {a_m: 0.0075, b_m: 0.0059, l_m: 0.2909}
        muscles:
          - name: deltoid
            parts:
              - id: AC
                name: acromial
                f_max_n: 1142.6
                hill: {c_fast: 0.467, l_fib_m: 0.108, c_mvl: 1.4, c_pe: 5.0, c_sh: 0.4, l_ofib_m: 0.151,
                       l_opt_m: 0.165, pe_max: 0.6}
        meshes:
          humerus: humerus.ply
          scapula: scapula.ply
          clavicle: clavicle.ply
          frames: {superior: [0, 0, 1], lateral: [1, 0, 0]}
          parts:
            AC:
              mesh: AC.ply
              origin: {bone: scapula, contact_tolerance_mm: 1.0}
              insertion:
                bone: humerus
                contact_tolerance_mm: 1.0
                region: {max_mm: [null, null, -100]}
        """))
    runs = []
    for k in range(2):
        (root / f"run{k}.yaml").write_text(
            f"name: toy{k}\nsubject: subject.yaml\nmovement: {{kind: abduction}}\n"
            f"output: {{root: out}}\nseed: 3\n")
        run = load_run_config(root / f"run{k}.yaml")
        folder = RunFolder(run.folder)
        for name, m in meshes.items():
            folder.write_bytes(f"meshes/{name}.ply", mesh_bytes(m), stage="clean-mesh")
        from msk_pipeline.stages.attachments import run_attachments
        from msk_pipeline.stages.tori import run_tori
        written = run_attachments(run) + run_tori(run)
        runs.append((run, written))
    return runs, meshes


def test_toy_stages_write_the_schemas(toy_run):
    (run, written), _ = toy_run[0][0], toy_run[1]
    names = sorted(p.name for p in written)
    assert names == ["attachments.csv", "bone_ellipse.csv", "frames.csv", "frames.json", "pcsa.csv", "tori.csv"]
    f = run.folder
    assert list(pd.read_csv(f / "attachments.csv").columns) == [
        "line_id", "part", "origin_x_mm", "origin_y_mm", "origin_z_mm",
        "insertion_x_mm", "insertion_y_mm", "insertion_z_mm"]
    assert list(pd.read_csv(f / "pcsa.csv").columns) == ["part", "volume_cm3", "length_mm", "pcsa_cm2", "n_lines"]
    assert list(pd.read_csv(f / "tori.csv").columns) == ["line_id", "part", "x_mm", "y_mm", "z_mm", "radius_mm"]
    assert list(pd.read_csv(f / "bone_ellipse.csv").columns) == ["center_x_mm", "center_y_mm", "a_mm", "b_mm"]


def test_toy_stages_are_byte_identical(toy_run):
    (run0, w0), (run1, w1) = toy_run[0]
    for a, b in zip(w0, w1, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_toy_geometry_lands_where_it_was_built(toy_run):
    run, _ = toy_run[0][0]
    f = run.folder
    lines = pd.read_csv(f / "attachments.csv")
    pcsa = pd.read_csv(f / "pcsa.csv")
    tori = pd.read_csv(f / "tori.csv")
    frames = pd.read_csv(f / "frames.csv").set_index(["name", "frame"])
    gh = frames.loc[("gh_center_humerus", "humerus"), ["x_mm", "y_mm", "z_mm"]].to_numpy(float)
    # the head centre is the scan origin; the COG 129 mm below it (306 / 2 - 24)
    assert np.allclose(frames.loc[("gh_center_scan", "scan"), ["x_mm", "y_mm", "z_mm"]].to_numpy(float), 0, atol=0.2)
    assert gh[2] == pytest.approx(-129.0, abs=0.5)
    # section 10 x 30 mm of the muscle: PCSA near 3 cm2 -> 3 lines
    assert pcsa.loc[0, "n_lines"] == len(lines) == 3
    assert 2.5 < pcsa.loc[0, "pcsa_cm2"] < 3.5
    # origins on the muscle's top face, 40 mm above the GH centre, under the acromion roof
    assert np.allclose(lines["origin_y_mm"], 40.0, atol=0.6)
    assert lines["origin_x_mm"].between(27, 37).all()
    # insertions on the muscle's bottom face resting on the shelf at z = -130
    ins_scan_z = -lines["insertion_z_mm"] + gh[2]            # humerus z is distal
    assert lines["insertion_x_mm"].between(16, 26).all()
    assert lines["insertion_y_mm"].between(-6.1, 6.1).all()  # within the shelf's extent
    assert np.allclose(ins_scan_z, -130.0, atol=0.6)
    # lines numbered anterior -> posterior (global Z), torus k under origin k
    assert lines["origin_z_mm"].is_monotonic_increasing
    assert tori["y_mm"].is_monotonic_increasing                # humerus Y = global Z
    assert np.allclose(tori["z_mm"], gh[2], atol=1e-6)
    assert np.allclose(tori["radius_mm"], lines["origin_y_mm"], atol=1e-6)  # Step II: height of origin
    # torus centres inside the muscle section, lateral of the head
    assert tori["x_mm"].between(25.4, 35.6).all()


# -- round trip on the synthetic shoulder of msk_pipeline.mesh.synth ---------------------------

@pytest.fixture(scope="module")
def synthetic_round_trip(tmp_path_factory):
    """The generator's clean solids (before segmentation defects) through the two stages.

    Cleaning is not part of this round trip (test_clean_mesh.py covers it): the
    solids are meshed at 2 mm, as clean-mesh would, and written as its output.
    """
    synth = pytest.importorskip("msk_pipeline.mesh.synth")
    import yaml

    from msk_pipeline.config import load_run_config, load_subject
    from msk_pipeline.io.manifest import RunFolder
    from msk_pipeline.io.meshes import mesh_bytes
    from msk_pipeline.stages.attachments import run_attachments
    from msk_pipeline.stages.tori import run_tori
    from tests.conftest import CONFIGS

    thesis = CONFIGS / "subjects" / "thesis_deltoid.yaml"
    lines = synth.lines_from_subject(load_subject(thesis))
    solids = synth.bone_solids(lines)
    solids.update(synth.muscle_solids(lines)[0])
    matrix = synth.scan_transform()
    root = tmp_path_factory.mktemp("synthetic")
    meshes = {}
    for name, key in [("humerus", "humerus"), ("scapula", "scapula"), ("clavicle", "clavicle"),
                      ("AC", "part_AC"), ("CL", "part_CL"), ("SC", "part_SC")]:
        v, f = synth.to_arrays(solids[key], edge_mm=2.0)
        meshes[name] = trimesh.Trimesh(v @ matrix[:3, :3].T + matrix[:3, 3], f, process=False)
        meshes[name].export(root / f"{name}.ply")
    subject = yaml.safe_load(thesis.read_text())
    for muscle in subject["muscles"]:
        for part in muscle["parts"]:
            part.pop("lines")
            part.pop("pcsa_cm2")
    below_neck = {"frame": "humerus", "min_mm": [None, None, -100]}   # not the head (z_h ~ -130)
    subject["meshes"] = {
        "humerus": "humerus.ply", "scapula": "scapula.ply", "clavicle": "clavicle.ply",
        "parts": {
            "AC": {"mesh": "AC.ply", "insertion": {"bone": "humerus", "region": below_neck},
                   "origin": {"bone": "scapula", "region": {"frame": "global", "min_mm": [-10, None, None]}}},
            "CL": {"mesh": "CL.ply", "insertion": {"bone": "humerus", "region": below_neck},
                   "origin": {"bone": "clavicle"}},
            "SC": {"mesh": "SC.ply", "insertion": {"bone": "humerus", "region": below_neck},
                   "origin": {"bone": "scapula", "region": {"frame": "global", "max_mm": [-15, None, None]}}},
        }}
    (root / "subject.yaml").write_text(yaml.safe_dump(subject))
    (root / "run.yaml").write_text("name: syn\nsubject: subject.yaml\nmovement: {kind: abduction}\n"
                                   "output: {root: out}\n")
    run = load_run_config(root / "run.yaml")
    folder = RunFolder(run.folder)
    for name, m in meshes.items():
        folder.write_bytes(f"meshes/{name}.ply", mesh_bytes(m), stage="clean-mesh")
    run_attachments(run)
    run_tori(run)
    return lines, matrix, {n: pd.read_csv(run.folder / n) for n in ("attachments.csv", "tori.csv", "pcsa.csv",
                                                                      "frames.csv")}


def test_round_trip_frames(synthetic_round_trip):
    lines, matrix, t = synthetic_round_trip
    fr = t["frames.csv"].set_index(["name", "frame"])
    gh_scan = fr.loc[("gh_center_scan", "scan"), ["x_mm", "y_mm", "z_mm"]].to_numpy(float)
    assert np.linalg.norm(gh_scan - matrix[:3, 3]) < 0.5           # the head sphere was built there


def test_round_trip_lines_per_part_follow_table_8_1(synthetic_round_trip):
    _, _, t = synthetic_round_trip
    pcsa = t["pcsa.csv"].set_index("part")
    assert pcsa["n_lines"].to_dict() == {"AC": 7, "CL": 3, "SC": 2}
    # built with volume = PCSA x mean line length; the mid-line is within 10 % of that length
    assert pcsa["pcsa_cm2"].to_numpy() == pytest.approx([6.78, 2.72, 1.85], rel=0.12)


def test_round_trip_points_land_near_the_built_ones(synthetic_round_trip):
    """Recovered points, matched one-to-one to the generator's lines, within stated distances (mm).

    Frame-free comparison: origins relative to the GH centre in the global frame,
    insertions and torus centres relative to the GH centre in the humerus frame
    (the generator puts the COG 135.51 mm below the GH centre, the front end at half
    the humerus length).  k-means centroids of contact areas are not the cap centres
    the generator used, so the bounds are a few mm to two cm.
    """
    from scipy.optimize import linear_sum_assignment
    from scipy.spatial.distance import cdist

    lines, _, t = synthetic_round_trip
    att_, tori = t["attachments.csv"], t["tori.csv"]
    fr = t["frames.csv"].set_index(["name", "frame"])
    gh = fr.loc[("gh_center_humerus", "humerus"), ["x_mm", "y_mm", "z_mm"]].to_numpy(float)
    parts = np.array(lines.parts)
    bounds = {"origin": 12.0, "insertion": 20.0, "torus": 20.0}
    for part in ("AC", "CL", "SC"):
        k = parts == part
        built = {"origin": lines.origin_g[k], "insertion": lines.insertion_h[k] - lines.gh_h,
                 "torus": lines.torus_h[k] - lines.gh_h}
        a = att_[att_["part"] == part]
        found = {"origin": a[["origin_x_mm", "origin_y_mm", "origin_z_mm"]].to_numpy(float),
                 "insertion": a[["insertion_x_mm", "insertion_y_mm", "insertion_z_mm"]].to_numpy(float) - gh,
                 "torus": tori.loc[tori["part"] == part, ["x_mm", "y_mm", "z_mm"]].to_numpy(float) - gh}
        for what, bound in bounds.items():
            d = cdist(found[what], built[what])
            r, c = linear_sum_assignment(d)
            assert d[r, c].max() < bound, (part, what, d[r, c].round(1))


def test_toy_stage_inputs_are_listed_for_freshness(toy_run):
    from msk_pipeline.io.manifest import RunFolder
    from msk_pipeline.stages import attachments as st_att
    from msk_pipeline.stages import tori as st_tori

    (run, _), _ = toy_run[0][0], toy_run[1]
    folder = RunFolder(run.folder)
    for stage, outputs in ((st_att, ["attachments.csv", "pcsa.csv", "frames.csv", "frames.json"]),
                           (st_tori, ["tori.csv", "bone_ellipse.csv"])):
        inputs = {n: folder.hash_of(n) for n in stage.input_names(run)}
        for name in outputs:      # every output records exactly the artefacts its stage read
            entry = folder.entry(name)
            assert entry["inputs"] == dict(sorted(inputs.items())), name
            assert entry["config_sha256"] == stage.stage_config_hash(run)


def test_empty_attachment_area_is_a_one_line_error_and_writes_nothing(toy_run):
    from msk_pipeline.io.manifest import RunFolder
    from msk_pipeline.io.meshes import mesh_bytes
    from msk_pipeline.stages.attachments import run_attachments

    (run, _), meshes = toy_run[0][0], toy_run[1]
    subject = run.subject.set_params(**{"meshes.parts.AC.insertion.region.max_mm": [None, None, -500.0]})
    bad = run.with_config(run.config.set_params(name="toy_bad"), subject=subject)
    folder = RunFolder(bad.folder)
    for name, m in meshes.items():
        folder.write_bytes(f"meshes/{name}.ply", mesh_bytes(m), stage="clean-mesh")
    with pytest.raises(MskError) as err:
        run_attachments(bad)
    assert "meshes.parts.AC.insertion" in str(err.value) and "empty" in str(err.value)
    assert "\n" not in str(err.value)
    assert not (bad.folder / "attachments.csv").exists() and not (bad.folder / "frames.json").exists()
