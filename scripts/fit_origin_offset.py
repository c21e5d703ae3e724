#!/usr/bin/env python
"""Fit the vertical offset of the thesis's Table 8.2 origins against Table 9.2.

Prints the fitted offset, the part means against Table 9.2, and the
agonist / antagonist role of every line in abduction and flexion (sign of the
mean moment arm) for the literal and the fitted reading.  ``--write`` puts the
fitted value into configs/subjects/thesis_deltoid.yaml.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from msk_pipeline.config import load_subject
from msk_pipeline.core.calibration import TABLE_9_2_MEAN_M, fit_origin_offset, with_origin_offset
from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.core.paths import compute_paths
from msk_pipeline.model.build import model_from_tables

ROOT = Path(__file__).resolve().parents[1]
#: Section 8.6: lines with elevating (agonist) moment arms
THESIS_AGONISTS = {"abduction": {"AC1", "AC2", "AC3", "AC4", "AC5", "AC6", "AC7", "CL2", "SC2"},
                   "flexion": {"CL1", "CL2", "CL3", "AC4", "AC6"}}


def roles(model, path_model="torus"):
    out = {}
    for mv in ("abduction", "flexion"):
        kin = movement_kinematics(mv)
        lengths = compute_paths(model, kin.rotation, path_model=path_model, bulging=False).lengths
        mean_arm = -(lengths[-1] - lengths[0]) / np.radians(90.0)
        out[mv] = {lid: float(a) for lid, a in zip(model.line_ids, mean_arm, strict=True)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--write", action="store_true", help="write the fitted offset into thesis_deltoid.yaml")
    args = ap.parse_args()
    literal = model_from_tables(load_subject(ROOT / "configs/subjects/thesis_deltoid_literal.yaml"))
    fit = fit_origin_offset(literal)
    print(f"fitted vertical offset of Table 8.2 origins: {fit.offset_m * 1e3:.2f} mm")
    for p, target in TABLE_9_2_MEAN_M.items():
        print(f"  {p}: mean rest length {fit.part_means_m[p] * 1e3:.1f} mm (Table 9.2: {target * 1e3:.2f}, "
              f"{100 * fit.residual_m[p] / target:+.1f} %)")
    for name, model in (("literal", literal), ("fitted", with_origin_offset(literal, fit.offset_m))):
        for path_model in ("torus", "via_point"):
            r = roles(model, path_model)
            agree = sum((r[mv][lid] > 0) == (lid in THESIS_AGONISTS[mv]) for mv in r for lid in r[mv])
            print(f"{name:8s} {path_model:9s}: {agree}/24 line roles agree with Section 8.6")
    if args.write:
        path = ROOT / "configs/subjects/thesis_deltoid.yaml"
        text = path.read_text()
        text = re.sub(r"origin_offset_mm: \[[^\]]*\]", f"origin_offset_mm: [0, {fit.offset_m * 1e3:.2f}, 0]", text)
        path.write_text(text)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
