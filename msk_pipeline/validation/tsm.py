"""The thoracoscapular model's deltoid (Seth et al. 2019), a second comparison of the path lengths.

The geometry comes from the two reference tables of
``reference/tsm_deltoid_geometry`` (CC BY 4.0; :func:`read_tsm_geometry` reads
them, :func:`tsm_geometry_from_tables` builds the geometry from the tables);
the via -> insertion part wraps over the ``deltsca`` ellipsoid with the
ellipsoid wrap of the obstacle-set model (:func:`msk_pipeline.core.wrap.ellipsoid.wrap_ellipsoid`).
See docs/notes/obstacle_set.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.core.kinematics import axis_angle_matrix
from msk_pipeline.core.wrap.ellipsoid import wrap_ellipsoid
from msk_pipeline.errors import MskError


def _axis_rotation(axis, angle) -> np.ndarray:
    """Rotations (F, 3, 3) about a fixed axis (normalised here) by angles (F,)."""
    k = np.asarray(axis, dtype=float)
    return axis_angle_matrix(k / np.linalg.norm(k), np.asarray(angle, dtype=float))


def _xyz_body_rotation(angles) -> np.ndarray:
    """OpenSim ``xyz_body_rotation``: R = Rx(a) Ry(b) Rz(c) (body-fixed X, then Y, then Z)."""
    a, b, c = (float(x) for x in angles)
    x, y, z = np.eye(3)
    return axis_angle_matrix(x, a) @ axis_angle_matrix(y, b) @ axis_angle_matrix(z, c)


@dataclass(frozen=True)
class TsmDeltoid:
    """Deltoid geometry of the thoracoscapular model in the scapula frame (m).

    ``origin`` and ``via`` are fixed to the girdle (``origin_body`` says on which
    bone the origin sits: for a clavicle origin the origin-via segment is
    constant but unknown here, the clavicle-scapula pose needing the
    scapulothoracic joint's ellipsoid); ``insertion_hum`` is in the humerus
    frame, whose origin is the GH centre ``gh``.  The wrap over the ``deltsca``
    ellipsoid (``ell_centre``, ``ell_axes`` columns, ``ell_semi``) applies to the
    via -> insertion segment.
    """

    names: tuple[str, ...]
    parts: tuple[str, ...]
    origin_body: tuple[str, ...]
    origin: np.ndarray          # (3, 3)
    via: np.ndarray             # (3, 3)
    insertion_hum: np.ndarray   # (3, 3)
    gh: np.ndarray              # (3,)
    gh_axes: tuple              # three unit axes of the GH SpatialTransform
    ell_centre: np.ndarray      # (3,)
    ell_axes: np.ndarray        # (3, 3)
    ell_semi: np.ndarray        # (3,)


def tsm_geometry_from_tables(path_points, frames_and_wrap) -> TsmDeltoid:
    """Build :class:`TsmDeltoid` from the two reference tables (pandas DataFrames) of
    ``reference/tsm_deltoid_geometry`` (``tsm_deltoid_path_points.csv``,
    ``tsm_frames_and_wrap.csv``); the caller reads the files."""
    pp = path_points
    part_code = {"anterior (clavicular)": "CL", "middle (acromial)": "AC", "posterior (scapular spine)": "SC"}
    names = tuple(dict.fromkeys(pp["muscle"]))
    xyz = ["x_m", "y_m", "z_m"]
    get = lambda mus, role: pp[(pp["muscle"] == mus) & (pp["role"] == role)].iloc[0]  # noqa: E731
    origin = np.array([get(mu, "origin")[xyz].to_numpy(float) for mu in names])
    via = np.array([get(mu, "via")[xyz].to_numpy(float) for mu in names])
    ins = np.array([get(mu, "insertion")[xyz].to_numpy(float) for mu in names])
    for mu in names:
        if get(mu, "via")["body"] != "scapula" or get(mu, "insertion")["body"] != "humerus":
            raise MskError(f"{mu}: expected the via point on the scapula and the insertion on the humerus",
                           file="tsm_deltoid_path_points.csv", field="body")
    fw = frames_and_wrap.set_index("item")
    vec = lambda s: np.array([float(v) for v in str(s).split()])  # noqa: E731
    ell = fw.loc["wrap_ellipsoid deltsca"]
    gh = vec(fw.loc["joint GlenoHumeral (CustomJoint) frame scapula_offset", "translation_m"])
    gh_rot = vec(fw.loc["joint GlenoHumeral (CustomJoint) frame scapula_offset", "xyz_body_rotation_rad"])
    if np.any(gh_rot != 0):
        raise MskError("expected an unrotated GH frame in the scapula", file="tsm_frames_and_wrap.csv",
                       field="xyz_body_rotation_rad")
    axes = []
    for i in (1, 2, 3):
        txt = fw.loc[f"joint GlenoHumeral SpatialTransform rotation{i}", "xyz_body_rotation_rad"]
        ax = [t for t in str(txt).split(";") if t.strip().startswith("axis=")][0]
        axes.append(np.array([float(v) for v in ax.split("=")[1].split()]))
    return TsmDeltoid(
        names=names, parts=tuple(part_code.get(get(mu, "origin")["part"], "?") for mu in names),
        origin_body=tuple(get(mu, "origin")["body"] for mu in names), origin=origin, via=via,
        insertion_hum=ins, gh=gh, gh_axes=tuple(axes), ell_centre=vec(ell["translation_m"]),
        ell_axes=_xyz_body_rotation(vec(ell["xyz_body_rotation_rad"])), ell_semi=vec(ell["dimensions_m"]))


def tsm_humerus_rotation(geom: TsmDeltoid, coords_rad: np.ndarray) -> np.ndarray:
    """Humerus orientation in the scapula frame (F, 3, 3) for GH coordinates (F, 3):
    plane_elv, shoulder_elv, axial_rot, each about its axis in the frame left by the previous."""
    q = np.asarray(coords_rad, dtype=float)
    r = _axis_rotation(geom.gh_axes[0], q[:, 0])
    r = r @ _axis_rotation(geom.gh_axes[1], q[:, 1])
    return r @ _axis_rotation(geom.gh_axes[2], q[:, 2])


def tsm_deltoid_lengths(geom: TsmDeltoid, coords_rad: np.ndarray, *, nodes: int = 25):
    """Deltoid path lengths of the thoracoscapular model with the ellipsoid wrap of the obstacle-set model.

    ``coords_rad`` (F, 3) are the GH coordinates of each pose (e.g. from
    ``reference/opensim/kinematics.csv``).  Returns ``(total (F, 3), wrapped (F, 3), wrap)``:
    ``wrapped`` is the via -> insertion part over the ``deltsca`` ellipsoid,
    ``total`` adds the constant origin -> via segment for origins on the scapula
    (nan for the clavicle origin, whose segment needs the clavicle pose).
    """
    rot = tsm_humerus_rotation(geom, coords_rad)
    ins = geom.gh + np.einsum("fij,nj->fni", rot, geom.insertion_hum)      # (F, 3, 3) scapula frame
    via = np.broadcast_to(geom.via, ins.shape)
    to_l = lambda v: (v - geom.ell_centre) @ geom.ell_axes  # noqa: E731
    w = wrap_ellipsoid(to_l(via), to_l(ins), geom.ell_semi, nodes=nodes)
    fixed = np.where(np.array(geom.origin_body) == "scapula",
                     np.linalg.norm(geom.origin - geom.via, axis=-1), np.nan)
    return w.length + fixed, w.length, w


def read_tsm_geometry(folder: str | Path) -> TsmDeltoid:
    """:class:`TsmDeltoid` from the folder ``reference/tsm_deltoid_geometry`` (its two CSV tables)."""
    folder = Path(folder)
    return tsm_geometry_from_tables(pd.read_csv(folder / "tsm_deltoid_path_points.csv"),
                                    pd.read_csv(folder / "tsm_frames_and_wrap.csv"))
