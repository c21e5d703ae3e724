#!/usr/bin/env python
"""Recovered geometry of the bundled subject against the values its generator was built around.

Reads data/processed/<run>/ (attachments.csv, tori.csv, frames.json) and
data/raw/synthetic_shoulder/ground_truth.json; prints the distances in the scan frame.
The recovered lines are numbered anterior to posterior, the thesis's are not, so
each part's recovered points are matched to the generator's by a minimum-distance
assignment (scipy linear_sum_assignment) before measuring.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from msk_pipeline.io.manifest import RunFolder

ROOT = Path(__file__).resolve().parents[1]


def _to_scan(T_scan_to_frame, pts):
    inv = np.linalg.inv(np.asarray(T_scan_to_frame))
    return pts @ inv[:3, :3].T + inv[:3, 3]


def compare(run_folder: Path, truth: Path) -> dict:
    folder = RunFolder(run_folder)
    gt = json.loads(truth.read_text())
    frames = json.loads(folder.read_bytes("frames.json"))
    att = folder.read_csv("attachments.csv").set_index("line_id")
    tori = folder.read_csv("tori.csv").set_index("line_id")
    out = {"gh_centre_mm": float(np.linalg.norm(np.subtract(frames["gh_center_scan_mm"], gt["gh_center_scan_mm"])))}
    for name, cols, key, T in (("origin", ["origin_x_mm", "origin_y_mm", "origin_z_mm"], "origin_scan_mm",
                                frames["scan_to_global"]),
                               ("insertion", ["insertion_x_mm", "insertion_y_mm", "insertion_z_mm"],
                                "insertion_scan_mm", frames["scan_to_humerus"])):
        out[name] = _matched(att.index, att["part"], _to_scan(T, att[cols].to_numpy(float)), gt, key)
    out["torus"] = _matched(tori.index, tori["part"], _to_scan(frames["scan_to_humerus"],
                            tori[["x_mm", "y_mm", "z_mm"]].to_numpy(float)), gt, "torus_scan_mm")
    return out


def _matched(ids, parts, rec, gt, key) -> dict:
    """Distance of each recovered point to its assigned generator point of the same part."""
    out = {}
    parts = np.asarray(parts)
    for part in sorted(set(parts)):
        sel = np.flatnonzero(parts == part)
        ref = np.array([v[key] for v in gt["lines"].values() if v["part"] == part])
        cost = np.linalg.norm(rec[sel, None] - ref[None], axis=-1)
        r, c = linear_sum_assignment(cost)
        out.update({ids[sel[i]]: round(float(cost[i, j]), 2) for i, j in zip(r, c, strict=True)})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--run", default="abduction")
    args = ap.parse_args()
    res = compare(ROOT / "data" / "processed" / args.run,
                  ROOT / "data" / "raw" / "synthetic_shoulder" / "ground_truth.json")
    print(f"GH centre: {res['gh_centre_mm']:.2f} mm from the generator's")
    for key in ("origin", "insertion", "torus"):
        d = np.array(list(res[key].values()))
        print(f"{key}: median {np.median(d):.1f} mm, max {d.max():.1f} mm ({max(res[key], key=res[key].get)})")


if __name__ == "__main__":
    main()
