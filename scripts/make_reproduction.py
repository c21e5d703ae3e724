#!/usr/bin/env python
"""Write docs/reproduction.md from the run artefacts, beside the thesis's tables.

Reads data/processed/{abduction,flexion}[ _literal]/ (run `make run` or
`make reproduce` first).  Every number comes from an artefact; the thesis's
values are typed in from its tables and Section 8.6 with their numbers cited.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.io.manifest import RunFolder

ROOT = Path(__file__).resolve().parents[1]
PROCESSED = ROOT / "data" / "processed"

TABLE_8_5 = {  # kg m^2 (Table 8.5; its header says kg/m^2)
    "skin": (0.0084, 0.0094, 0.0028), "soft_tissue": (0.0156, 0.0169, 0.0025), "bone": (0.0014, 0.0014, 1.6e-5)}
TABLE_8_7 = {  # derived rows of Table 8.7, per part
    "C_short": {"AC": 0.287, "CL": 0.256, "SC": 0.256}, "C_leng": {"AC": 0.089, "CL": 0.082, "SC": 0.082},
    "v_max": {"AC": 0.619, "CL": 0.504, "SC": 0.704}, "k_DE": {"AC": 230.98, "CL": 196.86, "SC": 44.78}}
TABLE_9_1 = {"AC": (43.90, 90.0), "CL": (36.60, 82.6), "SC": (9.80e-4, 1e-4)}    # flexion, present study
TABLE_9_2 = {"AC": (197.6, 26.9), "CL": (211.15, 18.55), "SC": (221.2, 0.1)}
TABLE_9_3 = {  # mean %, SD % per line: mass, insertion position, ellipse dimensions, torus position; None = NS
    "AC1": (2.70, 0.09, 0.44, 0.04, 4.09, 0.88, 4.36, 0.60), "AC2": (3.80, 0.53, 1.85, 0.01, 3.85, 0.66, 4.28, 0.40),
    "AC3": (2.90, 0.14, 0.63, 0.01, 4.93, 0.86, 3.99, 0.31), "AC4": (3.80, 0.51, 1.91, 0.06, 3.89, 0.67, 4.39, 0.38),
    "AC5": (2.70, 0.16, 0.63, 0.18, 4.87, 0.86, 4.52, 0.64), "AC6": (4.80, 0.84, 2.79, 0.01, 3.55, 0.60, 4.29, 0.02),
    "AC7": (3.20, 0.32, 1.30, 0.04, 4.39, 0.74, 4.35, 0.48), "CL1": None,
    "CL2": (3.90, 0.61, 1.99, 0.07, 3.72, 0.67, 3.41, 0.19), "CL3": None, "SC1": None, "SC2": None}
OAT_PARAMETERS = ("mass", "insertion_z", "ellipse_ab", "torus_z")
AGONISTS = {"abduction": {"AC1", "AC2", "AC3", "AC4", "AC5", "AC6", "AC7", "CL2", "SC2"},
            "flexion": {"CL1", "CL2", "CL3", "AC4", "AC6"}}


def table(rows: list[list], header: list[str]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def load(run: str, name: str) -> pd.DataFrame | None:
    folder = RunFolder(PROCESSED / run)
    if not (folder.root / name).exists():
        return None
    return folder.read_csv(name)


def section_segment(lines: list[str], derived: pd.DataFrame) -> None:
    lines.append("## Upper-arm inertia (Table 8.5)\n")
    d = derived.set_index(["name", "part"])["value"]
    rows = []
    for layer, ref in TABLE_8_5.items():
        got = [d.get((f"{ax}_{layer}", "segment"), np.nan) for ax in ("i_xx", "i_yy", "i_zz")]
        rows.append([layer] + [f"{g:.4g} ({r:.2g}, {100 * (g - r) / r:+.1f} %)" for g, r in zip(got, ref)])
    tot = [d.get((f"{ax}_total", "segment"), np.nan) for ax in ("i_xx", "i_yy", "i_zz")]
    rows.append(["total"] + [f"{t:.4g}" for t in tot])
    lines.append(table(rows, ["layer", "I_xx kg m² (thesis)", "I_yy", "I_zz"]))
    mass = d.get(("mass", "segment"), np.nan)
    lines.append(f"\nUpper-arm mass from the cylinders: **{mass:.3f} kg** (the thesis prints no mass).\n")


def section_hill(lines: list[str], derived: pd.DataFrame) -> None:
    lines.append("## Derived Hill parameters (Table 8.7)\n")
    d = derived.set_index(["name", "part"])["value"]
    rows = []
    for name, ref in TABLE_8_7.items():
        for part, r in ref.items():
            g = d.get((name, part), np.nan)
            rows.append([name, part, f"{g:.4g}", f"{r:g}", f"{100 * (g - r) / r:+.2f} %"])
    lines.append(table(rows, ["parameter", "part", "computed", "Table 8.7", "difference"]))
    lines.append("\nThe scapular k_DE of Table 8.7 (44.78 N s/m) is Eq. 8.7 with the clavicular L_opt "
                 "(0.1935 m); with the scapular part's own L_opt (0.191 m) the equation gives the value above "
                 "(docs/interpretation.md).\n")


def section_lengths(lines: list[str]) -> None:
    lines.append("## Rest lengths (Table 9.2, Section 8.6.1)\n")
    rows = []
    for run, label in (("thesis_abduction", "default reading (offset fitted)"), ("thesis_abduction_literal", "literal Table 8.2")):
        df = load(run, "lengths.csv")
        if df is None:
            continue
        rest = df[df["angle_deg"] == df["angle_deg"].min()]
        for part, (mean, sd) in TABLE_9_2.items():
            sel = rest[rest["part"] == part]["length_mm"]
            rows.append([label, part, f"{sel.mean():.1f} ± {sel.std(ddof=0):.1f}", f"{mean} ± {sd}",
                         f"{100 * (sel.mean() - mean) / mean:+.1f} %"])
    lines.append(table(rows, ["reading", "part", "model (mm, mean ± SD)", "thesis", "difference"]))
    lines.append("")


def section_roles(lines: list[str]) -> None:
    lines.append("## Agonists and antagonists (Section 8.6, moment-arm signs)\n")
    lines.append("Mean of the thesis-method moment arm (4th-order polynomial) over the movement; "
                 "positive = elevates the arm. ✓ = same role as Section 8.6.\n")
    for run in ("thesis_abduction", "thesis_flexion", "thesis_abduction_literal", "thesis_flexion_literal"):
        ma = load(run, "moment_arms.csv")
        if ma is None:
            continue
        movement = run.split("_")[1]
        mean = ma.groupby("line_id", sort=False)["moment_arm_mm"].mean()
        agree = [(lid, v, (v > 0) == (lid in AGONISTS[movement])) for lid, v in mean.items()]
        lines.append(f"**{run}** ({sum(a for *_, a in agree)}/{len(agree)} agree): " +
                     ", ".join(f"{lid} {v:+.1f} mm {'✓' if ok else '✗'}" for lid, v, ok in agree) + "\n")


def section_forces(lines: list[str]) -> None:
    lines.append("## Muscle forces (Section 8.6, Table 9.1)\n")
    for run in ("thesis_abduction", "thesis_flexion", "thesis_abduction_axis", "thesis_flexion_axis"):
        sim = load(run, "simulation.csv")
        if sim is None:
            continue
        enforce = "only the moment about the movement axis" if run.endswith("_axis") else "all three moment components"
        lines.append(f"### {run} ({enforce} enforced)\n")
        rows = []
        for lid, g in sim.groupby("line_id", sort=False):
            i = g["force_n"].idxmax()
            rows.append([lid, g["part"].iloc[0], f"{g['force_n'].max():.2f}", f"{g.loc[i, 'angle_deg']:g}",
                         f"{g['active_force_n'].max():.2f}", f"{g['passive_force_n'].max():.2f}",
                         f"{g['activation'].max():.3f}"])
        lines.append(table(rows, ["line", "part", "peak force N", "at deg", "peak active N", "peak passive N",
                                  "peak activation"]))
        per_frame = sim.groupby(["angle_deg", "part"])["force_n"].sum().unstack()
        reserve = sim.groupby("angle_deg")["reserve_moment_nm"].first()
        lines.append("\nPart totals: " + ", ".join(
            f"{p} peak {per_frame[p].max():.1f} N at {per_frame[p].idxmax():g}°" for p in per_frame.columns))
        need = reserve[reserve > 1e-6]
        lines.append(f"\nReserve torques: {'none' if need.empty else f'{len(need)} frame(s), {need.index.min():g}-{need.index.max():g}°, peak {need.max():.3g} N m'}.\n")
        if run.startswith("thesis_flexion"):
            rows = []
            for part, (f_ref, a_ref) in TABLE_9_1.items():
                g = sim[sim["part"] == part]
                i = g["force_n"].idxmax()
                rows.append([part, f"{g['force_n'].max():.2f}", f"{g.loc[i, 'angle_deg']:g}", f_ref, a_ref])
            lines.append("Table 9.1 (flexion, largest line force of each part):\n")
            lines.append(table(rows, ["part", "model N", "at deg", "thesis N", "thesis deg"]))
            lines.append("")
    lines.append("Section 8.6 says, for abduction: acromial lines except AC5 peak near 50 N at 90°, AC5 "
                 "near 5 N around 60°, the scapular part below 1 N (0.23 N near 20°), the clavicular part "
                 "about 8 N near 60° with CL1 and CL3 inactive; for flexion: the clavicular part the most "
                 "active (about 45 N near 82°), AC4 and AC6 comparable.\n")
    lines.append("### Why the forces differ from the thesis's\n")
    lines.append(
        "- The line roles agree (above), but the force sharing does not. With all three moment components "
        "enforced (Eq. 8.1 as printed) the optimiser must also balance the moments about the antero-posterior "
        "and long axes, which the deltoid alone cannot do over most of flexion: it recruits lines for the "
        "off-axis components (CL1 and SC1 early in flexion) and still needs reserve torques. The thesis does "
        "not report reserves, so it probably balanced only part of the moment; the runs `*_axis` enforce the "
        "movement axis only.\n"
        "- The thesis gives no movement duration; the dynamic part of the required moment depends on it "
        "(2 s, minimum jerk here).\n"
        "- Passive forces: with Table 8.7's L_ofib (shorter than every rest length of this model) the passive "
        "element alone exceeds the thesis's forces by an order of magnitude, so the slack length is each "
        "line's rest length here (`dynamics.passive_slack`).\n"
        "- Capacity: the active force is bounded by F_max F_L F_v of the line's share (F_max / n_lines), "
        "not by the part's F_max as Eq. 8.1 prints.\n")


def section_sensitivity(lines: list[str]) -> None:
    oat = load("thesis_abduction", "sensitivity_oat.csv")
    if oat is None:
        return
    lines.append("## One-at-a-time sensitivity (Table 9.3)\n")
    lines.append("50 draws of ±0.1-5 % per input, percentage change of each line's peak force in abduction "
                 "(mean ± SD of |change|); the thesis's value in brackets, NS = not significant.\n")
    sel = oat[(oat["movement"] == "abduction") & (oat["summary"] == "peak") & (oat["force"] == "total")]
    rows = []
    for lid, g in sel.groupby("line_id", sort=False):
        g = g.set_index("parameter")
        ref = TABLE_9_3.get(lid)
        cells = [lid]
        for k, par in enumerate(OAT_PARAMETERS):
            r = g.loc[par]
            ours = f"{r['mean_pct']:.2f} ± {r['sd_pct']:.2f}" if r["significant"] else "NS"
            theirs = "NS" if ref is None else f"{ref[2 * k]:.2f} ± {ref[2 * k + 1]:.2f}"
            cells.append(f"{ours} ({theirs})")
        rows.append(cells)
    lines.append(table(rows, ["line", "mass", "insertion position", "ellipse dimensions", "torus position"]))
    lines.append("")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(ROOT / "docs" / "reproduction.md"))
    args = ap.parse_args()
    lines = ["# Reproduction of the thesis's results", "",
             "Generated by `scripts/make_reproduction.py` from the artefacts in `data/processed/`; "
             "do not edit by hand. Thesis values from its Tables 8.5, 8.7, 9.1, 9.2 and Section 8.6.", ""]
    derived = load("thesis_abduction", "derived_parameters.csv")
    if derived is not None:
        section_segment(lines, derived)
        section_hill(lines, derived)
    section_lengths(lines)
    section_roles(lines)
    section_forces(lines)
    section_sensitivity(lines)
    Path(args.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
