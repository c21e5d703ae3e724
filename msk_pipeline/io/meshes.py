"""Reading and writing surface meshes (STL, OBJ, PLY), validated at the boundary.

The mesh front end (``clean-mesh``, ``attachments``, ``tori``) keeps meshes in
**millimetres** in their scan frame: segmentation exports and atlases
(3D Slicer, BodyParts3D) are in millimetres, and the cleaning tolerances
(edge length, Hausdorff distance) are stated in millimetres.  Conversion to the
SI units of the model core happens where the front end hands over its tables.

Every failure is a :class:`~msk_pipeline.errors.MeshError` naming the file:

>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "missing.stl"
>>> try:
...     load_mesh(p)
... except MeshError as e:
...     print(str(e).split(": ", 1)[1])
mesh: file not found

Cleaned meshes travel between stages as deterministic binary PLY bytes:

>>> import trimesh
>>> m = trimesh.creation.box((10.0, 20.0, 30.0))
>>> m2 = mesh_from_bytes(mesh_bytes(m), "ply")
>>> bool((m2.vertices == m.vertices).all()), round(float(m2.volume), 6)
(True, 6000.0)
>>> mesh_bytes(m) == mesh_bytes(m2)
True
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import trimesh

from msk_pipeline.errors import MeshError

#: Scale factors from a file's unit to millimetres.
UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}

#: File types read by :func:`load_mesh` (by suffix).
MESH_TYPES = ("stl", "obj", "ply")


def check_stl_size(path: Path, label: str) -> None:
    """Refuse a binary STL shorter than its header says (a truncated download or copy).

    A binary STL is an 80-byte header, a triangle count and 50 bytes per
    triangle; a binary file of another size (not text, not starting with
    ``solid``) is a cut binary STL.
    """
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(1024)
    n = int.from_bytes(head[80:84], "little") if len(head) >= 84 else -1
    text = not any(b < 9 or 13 < b < 32 for b in head)     # not binary: left to the STL reader
    if n >= 0 and size == 84 + 50 * n or text or head.lstrip().lower().startswith(b"solid"):
        return
    expected = f"the header announces {n} triangles ({84 + 50 * n} bytes)" if n >= 0 else \
        "a binary STL has at least 84 bytes"
    raise MeshError(f"is not a complete STL file: {expected}, the file has {size} bytes (truncated?)",
                    file=label, field="mesh")


def _raw_arrays(source, file_type: str, label: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces as stored, without any processing by trimesh."""
    try:
        loaded = trimesh.load(source, file_type=file_type, process=False, force=None)
    except ImportError:   # trimesh reaches for a text-encoding detector on bytes that are not UTF-8
        raise MeshError(f"cannot read {file_type.upper()} file (it is not UTF-8 text: a binary or damaged "
                        "file?)", file=label, field="mesh") from None
    except Exception as exc:  # trimesh raises many types for unreadable files
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise MeshError(f"cannot read {file_type.upper()} file ({reason[:200]})",
                        file=label, field="mesh") from None
    if isinstance(loaded, trimesh.Scene):
        geoms = [g for g in loaded.geometry.values() if isinstance(g, trimesh.Trimesh)]
        if not geoms:
            raise MeshError("file holds no triangle mesh (empty or only points/lines)",
                            file=label, field="mesh")
        # concatenate by hand so that no processing (and no silent fixing) happens
        offsets = np.cumsum([0] + [len(g.vertices) for g in geoms])
        vertices = np.concatenate([np.asarray(g.vertices, dtype=float) for g in geoms])
        faces = np.concatenate([np.asarray(g.faces, dtype=np.int64) + o for g, o in zip(geoms, offsets, strict=False)])
        return vertices, faces
    if isinstance(loaded, trimesh.PointCloud):
        raise MeshError("file holds only points, no faces; expected a triangle mesh",
                        file=label, field="mesh")
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"file holds a {type(loaded).__name__}, expected a triangle mesh",
                        file=label, field="mesh")
    return np.asarray(loaded.vertices, dtype=float), np.asarray(loaded.faces, dtype=np.int64)


def validate_arrays(vertices: np.ndarray, faces: np.ndarray, *, label: str) -> None:
    """Raise :class:`MeshError` unless ``vertices`` (n, 3) and ``faces`` (m, 3) form a mesh.

    >>> validate_arrays(np.zeros((3, 3)), np.array([[0, 1, 3]]), label="a.ply")
    Traceback (most recent call last):
    ...
    msk_pipeline.errors.MeshError: a.ply: mesh: face 0 indexes vertex 3, but the mesh has 3 vertices (0..2)
    """
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if vertices.size == 0:
        raise MeshError("mesh is empty (no vertices)", file=label, field="mesh")
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise MeshError(f"vertices have shape {vertices.shape}, expected (n, 3)", file=label, field="mesh")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise MeshError(f"{int(bad.sum())} vertices are NaN or infinite (first: vertex "
                        f"{int(np.flatnonzero(bad)[0])}); expected finite coordinates",
                        file=label, field="mesh")
    if faces.size == 0:
        raise MeshError("mesh has no faces (a point cloud?); expected a triangle surface",
                        file=label, field="mesh")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError(f"faces have shape {faces.shape}, expected (m, 3) triangles", file=label, field="mesh")
    out = (faces < 0) | (faces >= len(vertices))
    if out.any():
        row = int(np.flatnonzero(out.any(axis=1))[0])
        idx = int(faces[row][out[row]][0])
        raise MeshError(f"face {row} indexes vertex {idx}, but the mesh has {len(vertices)} vertices "
                        f"(0..{len(vertices) - 1})", file=label, field="mesh")


def _weld(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """Merge vertices with identical positions (ignoring normals, UVs) and build the mesh."""
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    return mesh


def load_mesh(path: str | Path, *, unit: str = "mm", name: str | None = None,
              weld: bool = True) -> trimesh.Trimesh:
    """Read a surface mesh (STL, OBJ or PLY) and return it in millimetres.

    Parameters
    ----------
    path : the mesh file; its type is taken from the suffix.
    unit : unit of the coordinates in the file: ``"mm"``, ``"cm"`` or ``"m"``.
    name : a name for messages (default: the file name); stored in ``mesh.metadata["name"]``.
    weld : merge vertices with identical positions.  OBJ files repeat a vertex
        wherever its normal differs and STL files repeat it for every face;
        without welding such meshes look open and fragmented.

    Nothing else is changed: degenerate faces, holes and specks are left for
    :func:`msk_pipeline.mesh.repair.clean_mesh`.
    """
    path = Path(path)
    label = str(path)
    if unit not in UNIT_TO_MM:
        raise MeshError(f"unit {unit!r} is not one of {sorted(UNIT_TO_MM)}", file=label, field="unit")
    if not path.exists():
        raise MeshError("file not found", file=label, field="mesh")
    if not path.is_file():
        raise MeshError("is not a file, expected a mesh file", file=label, field="mesh")
    file_type = path.suffix.lower().lstrip(".")
    if file_type not in MESH_TYPES:
        raise MeshError(f"file type {file_type!r} is not supported; expected one of {list(MESH_TYPES)}",
                        file=label, field="mesh")
    if path.stat().st_size == 0:
        raise MeshError("file is empty (0 bytes)", file=label, field="mesh")
    if file_type == "stl":
        check_stl_size(path, label)
    vertices, faces = _raw_arrays(str(path), file_type, label)
    validate_arrays(vertices, faces, label=label)
    vertices = vertices * UNIT_TO_MM[unit]
    mesh = _weld(vertices, faces) if weld else trimesh.Trimesh(vertices, faces, process=False)
    mesh.metadata["name"] = name or path.stem
    mesh.metadata["file"] = label
    return mesh


def mesh_bytes(mesh: trimesh.Trimesh) -> bytes:
    """Deterministic binary little-endian PLY bytes (float64 vertices, int32 triangles).

    Same vertices and faces give the same bytes; no comments or timestamps.
    """
    vertices = np.ascontiguousarray(np.asarray(mesh.vertices, dtype="<f8"))
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(vertices) and (faces.size and faces.max() >= 2**31):
        raise MeshError("mesh has too many vertices for a PLY int index", field="mesh")
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"element vertex {len(vertices)}\n"
              "property double x\nproperty double y\nproperty double z\n"
              f"element face {len(faces)}\n"
              "property list uchar int vertex_indices\nend_header\n").encode("ascii")
    rows = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    rows["n"] = 3
    rows["i"] = faces
    return header + vertices.tobytes() + rows.tobytes()


def mesh_from_bytes(data: bytes, file_type: str = "ply", *, label: str = "<bytes>") -> trimesh.Trimesh:
    """A mesh from bytes (as read through ``RunFolder.read_bytes``), validated, not processed."""
    if not data:
        raise MeshError("mesh data is empty", file=label, field="mesh")
    vertices, faces = _raw_arrays(io.BytesIO(data), file_type.lower().lstrip("."), label)
    validate_arrays(vertices, faces, label=label)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
