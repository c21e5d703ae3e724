"""Loading meshes: every bad-file case is a one-line MeshError naming the file; welding; PLY round trip."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from msk_pipeline.errors import MeshError
from msk_pipeline.io.meshes import load_mesh, mesh_bytes, mesh_from_bytes

PLY_HEAD = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n")

BAD = {
    "missing.stl": None,
    "empty.stl": b"",
    "junk.ply": b"this is not a mesh at all",
    "junk.obj": b"hello\nworld\n",
    "points.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\n",
    "nan.obj": b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n",
    "inf.ply": (PLY_HEAD + "0 0 0\n1 0 inf\n0 1 0\n3 0 1 2\n").encode(),
    "outside.ply": (PLY_HEAD + "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").encode(),
    "outside.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
    "mesh.vtk": b"# vtk DataFile Version 3.0\n",
}
EXPECT = {"missing.stl": "not found", "empty.stl": "empty", "junk.ply": "cannot read",
          "junk.obj": "no triangle mesh", "points.obj": "no faces", "nan.obj": "NaN or infinite",
          "inf.ply": "NaN or infinite", "outside.ply": "indexes vertex 7",
          "outside.obj": "out of bounds", "mesh.vtk": "not supported"}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_file_is_one_line_mesh_error_naming_the_file(tmp_path, name):
    path = tmp_path / name
    if BAD[name] is not None:
        path.write_bytes(BAD[name])
    with pytest.raises(MeshError) as info:
        load_mesh(path)
    text = str(info.value)
    assert "\n" not in text
    assert str(path) in text
    assert EXPECT[name] in text


def test_directory_and_unit_errors(tmp_path):
    (tmp_path / "d.stl").mkdir()
    with pytest.raises(MeshError, match="is not a file"):
        load_mesh(tmp_path / "d.stl")
    p = tmp_path / "box.ply"
    p.write_bytes(mesh_bytes(trimesh.creation.box((1.0, 1.0, 1.0))))
    with pytest.raises(MeshError, match="unit"):
        load_mesh(p, unit="inch")


def test_obj_split_by_normals_is_welded_and_units_convert(tmp_path):
    box = trimesh.creation.box((0.01, 0.02, 0.03))        # metres
    # one normal per face, as segmentation exports write them: corners then differ by normal
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in box.vertices]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in box.face_normals]
    lines += [f"f {a + 1}//{k + 1} {b + 1}//{k + 1} {c + 1}//{k + 1}" for k, (a, b, c) in enumerate(box.faces)]
    text = "\n".join(lines) + "\n"
    p = tmp_path / "box.obj"
    p.write_text(text)
    raw = trimesh.load(p, process=False)
    assert len(raw.vertices) > 8                             # the loader split the corners by normal
    mesh = load_mesh(p, unit="m")
    assert len(mesh.vertices) == 8 and mesh.is_watertight
    assert mesh.volume == pytest.approx(10 * 20 * 30, rel=1e-6)   # mm^3
    assert mesh.metadata["name"] == "box"


def test_stl_is_welded(tmp_path):
    sphere = trimesh.creation.icosphere(2, radius=5.0)
    p = tmp_path / "s.stl"
    p.write_bytes(trimesh.exchange.stl.export_stl(sphere))
    mesh = load_mesh(p)
    assert len(mesh.vertices) == len(sphere.vertices)
    assert mesh.is_watertight


def test_ply_bytes_round_trip_is_exact_and_deterministic():
    rng = np.random.default_rng(3)
    mesh = trimesh.creation.icosphere(2, radius=7.0)
    mesh.vertices = mesh.vertices + rng.normal(0, 1e-3, mesh.vertices.shape)
    data = mesh_bytes(mesh)
    back = mesh_from_bytes(data, "ply")
    assert np.array_equal(back.vertices, mesh.vertices)      # float64, no rounding
    assert np.array_equal(back.faces, mesh.faces)
    assert mesh_bytes(back) == data
    with pytest.raises(MeshError, match="empty"):
        mesh_from_bytes(b"", "ply")
