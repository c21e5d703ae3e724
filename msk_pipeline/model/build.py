"""Build the :class:`~msk_pipeline.core.model.ShoulderModel` of a run.

Geometry comes from the subject's tables (thesis Tables 8.2-8.4) or, for a
subject given as meshes, from the tables the ``attachments`` and ``tori``
stages made of it (a :class:`FrontEnd`, read by
:func:`msk_pipeline.io.front_end.read_front_end`).  A part's F_max (Table 8.6)
and PCSA (Table 8.1) are shared equally among its lines
(docs/interpretation.md).  No file access here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.config.load import Run
from msk_pipeline.config.subject import PartSpec, SegmentSpec, SubjectConfig
from msk_pipeline.core.model import A_REST, BoneEllipse, HillParameters, Segment, ShoulderModel
from msk_pipeline.errors import ArtefactError, ConfigError

MM = 1e-3


#: The tables of a mesh subject that the front-end stages write -> the stage that writes each.
FRONT_END_FILES = {"attachments.csv": "attachments", "tori.csv": "tori", "pcsa.csv": "attachments",
                   "bone_ellipse.csv": "tori", "frames.csv": "attachments"}


@dataclass(frozen=True)
class FrontEnd:
    """The tables of a mesh subject made by the ``attachments`` and ``tori`` stages."""

    attachments: pd.DataFrame
    tori: pd.DataFrame
    pcsa: pd.DataFrame
    bone_ellipse: pd.DataFrame
    frames: pd.DataFrame
    folder: str = ""          # where they were read from, for messages

    def file(self, name: str) -> str:
        return str(Path(self.folder) / name)


def segment_of(subject: SubjectConfig) -> tuple[Segment, pd.DataFrame]:
    """Upper-arm mass and inertia from the nested elliptic cylinders (Eqs. 5.33-5.36), and the layer table."""
    return _segment_cached(subject.segment)


@lru_cache(maxsize=1024)
def _segment_cached(s: SegmentSpec) -> tuple[Segment, pd.DataFrame]:
    from msk_pipeline.core.inertia import segment_from_layers

    segment, table = segment_from_layers(s.skin, s.soft_tissue, s.bone, s.canal)
    if s.mass_kg is not None:   # a measured mass overrides the cylinders, inertia scaled with it
        scale = s.mass_kg / segment.mass
        segment = Segment(mass=s.mass_kg, inertia_cog=segment.inertia_cog * scale)
    return segment, table


def _hill(subject: SubjectConfig, part_of_line: list[int], n_per_part: np.ndarray) -> HillParameters:
    parts = subject.parts
    idx = np.asarray(part_of_line)

    def col(get: Callable[[PartSpec], float | None]) -> np.ndarray:
        return np.array([get(parts[i]) for i in idx], dtype=float)

    return HillParameters(
        f_max=col(lambda p: p.f_max_n) / n_per_part[idx],
        c_fast=col(lambda p: p.hill.c_fast), l_fib=col(lambda p: p.hill.l_fib_m),
        c_mvl=col(lambda p: p.hill.c_mvl), c_pe=col(lambda p: p.hill.c_pe),
        c_sh=col(lambda p: p.hill.c_sh), l_ofib=col(lambda p: p.hill.l_ofib_m),
        l_opt=col(lambda p: p.hill.l_opt_m), pe_max=col(lambda p: p.hill.pe_max))


def model_from_tables(subject: SubjectConfig) -> ShoulderModel:
    """The model of a subject whose lines are given as tables."""
    offset = np.asarray(subject.origin_offset_mm) * MM
    ids, part_of_line, origin, insertion, torus, radius = [], [], [], [], [], []
    for p_i, part in enumerate(subject.parts):
        for line in part.lines or []:
            ids.append(line.id)
            part_of_line.append(p_i)
            origin.append(np.asarray(line.origin_mm) * MM + offset)
            insertion.append(np.asarray(line.insertion_mm) * MM)
            torus.append(np.asarray(line.torus_mm) * MM)
            radius.append(np.nan if line.torus_radius_mm is None else line.torus_radius_mm * MM)
    pcsa = [p.pcsa_cm2 for p in subject.parts]
    return _assemble(subject, ids, part_of_line, np.array(origin), np.array(insertion), np.array(torus),
                     np.array(radius), pcsa_cm2=pcsa,
                     gh_h=np.asarray(subject.frames.gh_center_humerus_mm) * MM,
                     top_h=None if subject.frames.humerus_top_mm is None
                     else np.asarray(subject.frames.humerus_top_mm) * MM)


def _assemble(subject: SubjectConfig, ids: list[str], part_of_line: list[int], origin_g: np.ndarray,
              insertion_h: np.ndarray, torus_h: np.ndarray, radius: np.ndarray, *, pcsa_cm2: list[float | None],
              gh_h: np.ndarray, top_h: np.ndarray | None) -> ShoulderModel:
    parts = subject.parts
    idx = np.asarray(part_of_line, dtype=int)
    n_per_part = np.bincount(idx, minlength=len(parts)).astype(float)
    for p_i, part in enumerate(parts):
        if n_per_part[p_i] == 0:
            raise ConfigError(f"part {part.id} has zero lines", field=f"muscles.parts.{part.id}")
        if pcsa_cm2[p_i] is None:
            raise ConfigError(f"part {part.id} has no PCSA (pcsa_cm2) and no pcsa.csv from meshes",
                              field=f"muscles.parts.{part.id}.pcsa_cm2")
    # Step II of Section 7.2: R = |z_torus - z_origin| in the humerus frame at rest
    origin_rest_h = origin_g @ A_REST + gh_h
    step2 = np.abs(torus_h[:, 2] - origin_rest_h[:, 2])
    radius = np.where(np.isnan(radius), step2, radius)
    if np.any(radius <= 0):
        bad = [ids[i] for i in np.flatnonzero(radius <= 0)]
        raise ConfigError(f"torus radius is zero for {bad}: the origin lies in the torus plane")
    be = subject.bone_ellipse
    if be.center_mm is not None:
        centre = np.asarray(be.center_mm) * MM
    elif top_h is not None:
        centre = top_h[:2]                  # Eq. 7.19: x, y of the humerus top point
    else:
        centre = gh_h[:2]
    ellipse = BoneEllipse(center=centre, a=be.a_mm * MM, b=be.b_mm * MM)
    segment, _ = segment_of(subject)
    pcsa_line = np.array([pcsa_cm2[i] for i in idx]) * 1e-4 / n_per_part[idx]
    return ShoulderModel(
        line_ids=tuple(ids), part_ids=tuple(p.id for p in parts), part_index=idx,
        origin_g=origin_g, insertion_h=insertion_h, torus_h=torus_h, torus_radius=radius, gh_h=gh_h,
        pcsa=pcsa_line, hill=_hill(subject, list(idx), n_per_part), segment=segment,
        bone_ellipse=ellipse)


def tables_subject(subject: SubjectConfig, front_end: FrontEnd | None = None) -> SubjectConfig:
    """The subject with its lines as tables.

    A subject given as tables is returned as it is; for a subject given as
    meshes the tables come from ``front_end`` (the thesis's Tables 8.1-8.4 of
    this subject), so that the simulation and the sensitivity analysis treat
    both alike.
    """
    if subject.has_tables:
        return subject
    if front_end is None:
        raise ArtefactError("a subject given as meshes needs the tables of `msk attachments` and `msk tori`",
                            field="meshes")
    att, tori, pcsa = front_end.attachments, front_end.tori, front_end.pcsa
    ell, frames = front_end.bone_ellipse, front_end.frames
    merged = att.merge(tori[["line_id", "x_mm", "y_mm", "z_mm", "radius_mm"]], on="line_id", how="left")
    if merged["radius_mm"].isna().any():
        raise ArtefactError("attachments.csv and tori.csv do not name the same lines; rerun `msk tori`",
                            file=front_end.file("tori.csv"))
    known = {p.id for p in subject.parts}
    unknown = sorted(set(merged["part"]) - known)
    if unknown:
        raise ArtefactError(f"parts {unknown} are not in the subject file", file=front_end.file("attachments.csv"))
    if "frame" in frames:
        frames = frames[frames["frame"] == "humerus"]
    point = dict(zip(frames["name"], frames[["x_mm", "y_mm", "z_mm"]].to_numpy(float).tolist(), strict=True))
    data = subject.model_dump()
    data["meshes"] = None
    data["origin_offset_mm"] = (0.0, 0.0, 0.0)
    data["frames"] = {"gh_center_humerus_mm": point["gh_center_humerus"], "humerus_top_mm": point.get("humerus_top")}
    row = ell.iloc[0]
    data["bone_ellipse"] = {"center_mm": (float(row["center_x_mm"]), float(row["center_y_mm"])),
                            "a_mm": float(row["a_mm"]), "b_mm": float(row["b_mm"])}
    pcsa_by_part = dict(zip(pcsa["part"], pcsa["pcsa_cm2"], strict=True))
    for muscle in data["muscles"]:
        for part in muscle["parts"]:
            rows = merged[merged["part"] == part["id"]]
            if rows.empty:
                raise ArtefactError(f"part {part['id']} has zero lines in attachments.csv",
                                    file=front_end.file("attachments.csv"))
            if part["pcsa_cm2"] is None:
                part["pcsa_cm2"] = float(pcsa_by_part[part["id"]])
            part["lines"] = [{"id": r.line_id,
                              "origin_mm": (r.origin_x_mm, r.origin_y_mm, r.origin_z_mm),
                              "insertion_mm": (r.insertion_x_mm, r.insertion_y_mm, r.insertion_z_mm),
                              "torus_mm": (r.x_mm, r.y_mm, r.z_mm), "torus_radius_mm": r.radius_mm}
                             for r in rows.itertuples()]
    return SubjectConfig.model_validate(data)


def build_model(run: Run, front_end: FrontEnd | None = None) -> ShoulderModel:
    """The model of a run: from its subject's tables, or from the mesh stages' tables."""
    return model_from_tables(tables_subject(run.subject, front_end))
