#!/usr/bin/env python
"""Write msk_pipeline/resources/reproduction.md from the run artefacts, beside the thesis's tables.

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
from msk_pipeline.validation import scorecard as S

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
        rows.append([layer] + [f"{g:.4g} ({r:.2g}, {100 * (g - r) / r:+.1f} %)" for g, r in zip(got, ref, strict=True)])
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
    for run, label in (("thesis_abduction", "default reading (offset fitted)"),
                       ("thesis_abduction_literal", "literal Table 8.2")):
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
        frames = (f"{len(need)} frame(s), {need.index.min():g}-{need.index.max():g}°, peak {need.max():.3g} N m"
                  if not need.empty else "none")
        lines.append(f"\nReserve torques: {frames}.\n")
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


# --- scorecard against the thesis (Section 8.6, Table 9.1) ---------------------------------------

PATH_MODELS = ("torus", "via_point", "straight", "obstacle_set")
#: path models whose lines pass through a torus centre: the torus-plane crossing is a feature of their geometry
TORUS_PLANE_MODELS = ("torus", "via_point")


def thesis_run(movement: str, reading: str = ""):
    from msk_pipeline.config.load import load_run_config
    return load_run_config(ROOT / "configs" / f"thesis_{movement}{reading}.yaml")


def origins_of(model) -> pd.DataFrame:
    o = pd.DataFrame(model.origin_g * 1000.0, columns=["origin_x_mm", "origin_y_mm", "origin_z_mm"])
    return o.assign(line_id=list(model.line_ids), part=list(model.line_parts))


def crossings_of(run, model, movement: str) -> tuple[pd.DataFrame, str]:
    """The run's crossings.csv when present, else the closed form from the model's global origins."""
    c = load(run.config.name, "crossings.csv")
    if c is not None:
        return c, "crossings.csv"
    m = run.config.movement
    return S.crossings_from_origins(origins_of(model), movement, start_deg=m.start_deg, stop_deg=m.stop_deg), \
        "closed form"


def path_model_tables(run, model, path_model: str) -> dict[str, pd.DataFrame] | None:
    """lengths, moment_arms, simulation of one path model: the run's artefacts for its own model, else
    computed in memory through the library (simulate_model, moment_arm_table) with ``paths.model`` set."""
    from msk_pipeline.model.moment_arms import moment_arm_table
    from msk_pipeline.model.simulation import simulate_model
    from msk_pipeline.model.tables import simulation_tables

    if path_model == run.config.paths.model:
        t = {k: load(run.config.name, f"{k}.csv") for k in ("lengths", "moment_arms", "simulation")}
        return None if any(v is None for v in t.values()) else t
    cfg = run.config.model_copy(update={"paths": run.config.paths.model_copy(update={"model": path_model})})
    other = run.with_config(cfg)
    tables = simulation_tables(simulate_model(other, model, with_points=False))
    return {"lengths": tables["lengths.csv"], "simulation": tables["simulation.csv"],
            "moment_arms": moment_arm_table(other, model)}


def mark(hit: bool) -> str:
    return "✓" if hit else "✗"


def section_scorecard(lines: list[str]) -> None:
    from msk_pipeline.model.build import build_model

    runs, models, crossings, source = {}, {}, {}, {}
    for mov in S.MOVEMENTS:
        if load(f"thesis_{mov}", "simulation.csv") is None:
            return
        runs[mov] = thesis_run(mov)
        models[mov] = build_model(runs[mov])
        crossings[mov], source[mov] = crossings_of(runs[mov], models[mov], mov)
    tables = {}
    for pm in PATH_MODELS:
        t = {mov: path_model_tables(runs[mov], models[mov], pm) for mov in S.MOVEMENTS}
        if all(v is not None for v in t.values()):
            tables[pm] = t
    # a role the torus model misses is set beside the via point (the same path without the wrap), and back
    cards = {}
    for pm, t in tables.items():
        ref = "via_point" if pm != "via_point" else "torus"
        cards[pm] = S.scorecard(t, crossings=crossings, use_crossing=pm in TORUS_PLANE_MODELS,
                                reference={m: tables[ref][m]["moment_arms"] for m in S.MOVEMENTS} if ref in tables
                                else None, reference_name=ref)
    own = runs["abduction"].config.paths.model
    lines.append("## Scorecard against the thesis (Section 8.6, Table 9.1)\n")
    lines.append(
        "Every checkable statement of Section 8.6 and Table 9.1, scored on the runs `thesis_abduction` and "
        f"`thesis_flexion` (path model `{own}`: their artefacts) and on the other path models of the same "
        "subject and movements, computed in memory through the library (`stages.simulate.simulate_model`, "
        "`stages.moment_arms.moment_arm_table` with `paths.model` set). Statements and rules: "
        "`msk_pipeline/validation/scorecard.py`. **The numbers depend on the mechanics of `core/` when the "
        "runs were made** (torus-radius rule, line moments, forces); regenerate with `make run`.\n")
    lines.append(
        "Rules. *Roles* (24 = 12 lines × 2 movements): the sign of the moment arm `moment_arm_fd_mm` (−dL/dθ of "
        "the path by central differences at each angle; the 4th-order polynomial of Section 8.5 would spread the "
        "sign change at θc over neighbouring angles) at **every** angle, against the role Section 8.6 states. "
        "Hit = it agrees at every angle (“all”), or every angle that disagrees lies past the line's torus-plane "
        f"crossing θc (from θc − {S.CROSSING_TOL_DEG:g}°, the angle grid; “past θc”); the crossing excuses only "
        "the path models whose lines pass through the torus centre (torus, via point). *Lengths* (24): "
        "shortened = length at 90° below the length at 0°. *Forces*: a peak value agrees within "
        f"{S.REL_TOL:.0%}, a peak angle within {S.ANGLE_TOL_DEG:g}°, “not active” = peak force below "
        f"{S.INACTIVE_N} N (the project's reproduction tolerances, docs/notes/validation.md); force = "
        "`force_n`, the line's total force (what Figs. 8.11 and 8.15 plot). θc: "
        + ", ".join(f"{m} from {source[m]}" for m in S.MOVEMENTS) + ".\n")
    lines.append("### Totals per path model\n")
    # the other shipped readings of the thesis subject, from their own artefacts (run's path model only)
    variants = {}
    for suffix, label in (("_axis", "movement axis enforced"), ("_literal", "literal Table 8.2")):
        t = {mov: {k: load(f"thesis_{mov}{suffix}", f"{k}.csv") for k in ("lengths", "moment_arms", "simulation")}
             for mov in S.MOVEMENTS}
        c = {mov: load(f"thesis_{mov}{suffix}", "crossings.csv") for mov in S.MOVEMENTS}
        if all(v is not None for tm in t.values() for v in tm.values()):
            variants[f"{own} ({label}: runs thesis_*{suffix})"] = S.scorecard(t, crossings=c)
    rows = []
    for pm, card in {**cards, **variants}.items():
        t = card["totals"].iloc[0]
        rows.append([pm, f"{int(t['abduction_of_10'])}/10", f"{int(t['flexion_of_7'])}/7",
                     f"{int(t['roles_of_24'])}/24", f"{t['mean_fraction_roles']:.3f}",
                     f"{int(t['lengths_of_24'])}/24", f"{int(t['table_9_1_of_6'])}/6"])
    lines.append(table(rows, ["path model", "abduction forces (A1-A10)", "flexion forces (F1-F7)",
                              "roles (all angles or past θc)", "mean share of angles with the stated sign",
                              "lengths", "Table 9.1"]))
    lines.append("")
    # force statements
    lines.append("### Force statements (the 10 of abduction, the 7 of flexion) and Table 9.1\n")
    lines.append(f"Model values and reasons for `{own}`; the other path models' hits on the right.\n")
    ref = cards[own]["forces"]
    others = [pm for pm in cards if pm != own]
    rows = []
    for k, r in ref.iterrows():
        rows.append([r["id"], r["quote"], r["reading"], r["model"], r["thesis"] or "—",
                     mark(r["hit"]) + (f" {r['reason']}" if r["reason"] else "")]
                    + [mark(cards[pm]["forces"].loc[k, "hit"]) for pm in others])
    lines.append(table(rows, ["id", "thesis", "reading", f"model ({own})", "thesis value", "hit / reason",
                              *others]))
    lines.append("\nF1 leaves AC4 and AC6 out of the rivals of the clavicular part because F4-F5 state them "
                 "comparable; Table 9.1's CL 36.60 N is itself 19 % below Section 8.6.2's “almost 45 N” (F2).\n")
    # roles
    lines.append("### Roles at every angle (Section 8.6, “Muscle Moment Arms”)\n")
    for mov in S.MOVEMENTS:
        lines.append(f"{S.ROLE_QUOTES[mov]}\n")
    ref = cards[own]["roles"]
    rows = []
    for k, r in ref.iterrows():
        tc = f"{r['crossing_deg']:.1f}" if np.isfinite(r["crossing_deg"]) else "—"
        verdict = (mark(r["hit"]) + (" all" if r["how"].startswith("agrees") else " past θc" if r["hit"] else "")
                   + (f" {r['reason']}" if r["reason"] else ""))
        rows.append([r["movement"], r["line_id"], r["stated_role"], f"{r['fraction_agree']:.2f}", tc, verdict]
                    + [f"{cards[pm]['roles'].loc[k, 'fraction_agree']:.2f} {mark(cards[pm]['roles'].loc[k, 'hit'])}"
                       for pm in others])
    lines.append(table(rows, ["movement", "line", "stated", f"share of angles ({own})", "θc deg",
                              "hit / reason", *[f"{pm} share, hit" for pm in others]]))
    lines.append("")
    # lengths
    lines.append("### Shortening and lengthening (Section 8.6, “Actual Muscle Length”)\n")
    for mov in S.MOVEMENTS:
        lines.append(f"{S.LENGTH_QUOTES[mov]}\n")
    ref = cards[own]["lengths"]
    rows = []
    for k, r in ref.iterrows():
        rows.append([r["movement"], r["line_id"], r["stated"], f"{r['change_mm']:+.1f}",
                     mark(r["hit"]) + (f" {r['reason']}" if r["reason"] else "")]
                    + [f"{cards[pm]['lengths'].loc[k, 'change_mm']:+.1f} {mark(cards[pm]['lengths'].loc[k, 'hit'])}"
                       for pm in others])
    lines.append(table(rows, ["movement", "line", "stated", f"L(90°) − L(0°) mm ({own})", "hit / reason",
                              *[f"{pm} mm, hit" for pm in others]]))
    lines.append("")
    section_proof(lines, models)


def section_proof(lines: list[str], models: dict) -> None:
    """Why the peaks at 90 deg (abduction) and 82 deg (flexion) are out of reach, with theta_c per line."""
    lines.append("### Why the thesis's late force peaks are out of reach: the geometric zero at θc\n")
    lines.append(
        "Claim. For the via-point path (origin O → torus centre C → insertion I, C and I fixed to the humerus) "
        "the moment arm about the movement axis n is exactly zero at the angle θc where O crosses the torus "
        "plane Π, and has the opposite sign after it; for every origin lateral of the GH centre (abduction) or "
        "anterior of it (flexion), θc < 90° whatever the origin's vertical offset.\n\n"
        "Proof. Put the GH centre at 0. The segment C→I is fixed to the humerus and exerts no moment on it; "
        "with unit tension the segment O→C pulls C towards O, so the moment arm is "
        "m = (C × u)·n with u = (O − C)/|O − C|, i.e. m = det[n, C, O] / |O − C| (the same as −dL/dθ, "
        "since dC/dθ = n × C). Π is the plane of the humerus through the GH centre perpendicular to its long "
        "axis (Section 8.2.3); C lies in Π (bulging and the bone correction move C within Π); the movement axis "
        "passes through the GH centre perpendicular to the long axis (abduction about Z, flexion about X), so n "
        "lies in Π as well. Write O = O_Π + h ν with ν the proximal normal of Π and h the origin's height over Π: "
        "det[n, C, O_Π] = 0 (three vectors of a plane), so **m = h · det[n, C, ν] / |O − C|**. At θc, h = 0 and "
        "m = 0 exactly. det[n, C, ν] depends only on C in the humerus frame: it is c_x (the torus centre's "
        "lateral coordinate) in abduction and −c_y (its anterior coordinate) in flexion, so it keeps its sign "
        "through the movement, and m changes sign with h. With the Step II radius (R = the origin's height, "
        "Section 7.2) the torus shrinks to C at θc, so the torus path is the via-point path there. "
        "The height is h = y cos θ − x sin θ in abduction and h = y cos θ + z sin θ in flexion (O = (x, y, z), "
        "X lateral, Y superior, Z posterior). For x > 0 (lateral) and y > 0, h = 0 at θc = atan(y/x) < 90° for "
        "every y, and h(90°) = −x < 0; for z < 0 (anterior), θc = atan(y/|z|) < 90° and h(90°) = z < 0. "
        "(If y ≤ 0 the origin starts below Π and the line never elevates.) So at 90° of abduction every "
        "lateral line with a lateral torus centre, and at 90° of flexion every anterior line with an anterior "
        "torus centre, is a depressor, and past θc a line can add to the elevating moment only by not "
        "pulling. The thesis's acromial peaks “at 90°” of abduction (A7) and clavicular peak "
        "“at 82°” of flexion (F3, Table 9.1 CL) ask the lines to lift the arm exactly where they cannot: "
        f"θc of AC1-4, AC6, AC7 in abduction is {_theta_range(models['abduction'], 'abduction', S.AC_BUT_5)}, "
        f"θc of CL1-3 in flexion {_theta_range(models['flexion'], 'flexion', S.CL)} (default reading). "
        "Raising the origins (the offset of docs/interpretation.md) moves θc later but never to 90°; "
        "reaching 82° in flexion needs y ≥ |z| tan 82° = 7.1 |z|. No tuning of Tables 8.2-8.4 escapes this "
        "short of putting an origin medial (abduction) or posterior (flexion) of the GH centre, or its torus "
        "centre on the other side of the movement axis. Checked numerically by "
        "`tests/test_scorecard.py::test_via_point_moment_arm_is_zero_at_the_closed_form_crossing` "
        "(|m| < 1e-6 m at θc, m < 0 three degrees later, m = h det[n, C, ν]/|O − C| at every angle). ∎\n")
    readings = {"default (offset fitted)": models}
    from msk_pipeline.errors import MskError
    from msk_pipeline.model.build import build_model
    try:
        readings["literal Table 8.2"] = {m: build_model(thesis_run(m, "_literal")) for m in S.MOVEMENTS}
    except MskError as exc:                                      # the literal configs are optional
        lines.append(f"(literal reading not computed: {exc})\n")
    rows = []
    base = models["abduction"]
    for j, lid in enumerate(base.line_ids):
        c = (base.torus_h[j] - base.gh_h) * 1000.0
        row = [lid]
        for ms in readings.values():
            o = ms["abduction"].origin_g[j] * 1000.0
            abd = S.crossing_angles(o[None], "abduction")[0]
            flx = S.crossing_angles(o[None], "flexion")[0]
            row += [f"({o[0]:.1f}, {o[1]:.1f}, {o[2]:.1f})", "—" if np.isnan(abd) else f"{abd:.1f}",
                    "—" if np.isnan(flx) else f"{flx:.1f}"]
        o = base.origin_g[j] * 1000.0
        need = f"{abs(o[2]) * np.tan(np.radians(82.0)):.0f}" if o[2] < 0 else "—"
        row += [f"{c[0]:+.1f}", f"{-c[1]:+.1f}"]
        for mov, det in (("abduction", c[0]), ("flexion", -c[1])):   # sign of m at rest = sign(h0 det)
            elevates = o[1] * det > 0
            row.append(("elevator" if elevates else "depressor") + " "
                       + mark(elevates == (lid in S.ELEVATORS[mov])))
        row.append(need)
        rows.append(row)
    header = ["line"]
    for name in readings:
        header += [f"origin mm, {name}", "θc abduction deg", "θc flexion deg"]
    header += ["torus c_x mm (lateral)", "torus −c_y mm (anterior)", "via-point role at 0°, abduction (vs 8.6)",
               "via-point role at 0°, flexion (vs 8.6)", "y needed for θc = 82° in flexion, mm"]
    lines.append("θc of each line from the tables (Table 8.2 origins, global frame, closed form; “—”: no "
                 "crossing in 0-90°), the torus-centre coordinates (Table 8.4, relative to the GH centre) that "
                 "fix the sign of det[n, C, ν], and the role they give the via-point line at rest, sign(h(0) · "
                 "det[n, C, ν]) for the default reading, against Section 8.6: a ✗ there is a role the data "
                 "contradict from the first angle, whatever the wrap:\n")
    lines.append(table(rows, header))
    lines.append("")


def _theta_range(model, movement: str, lines) -> str:
    idx = [model.line_ids.index(lid) for lid in lines]
    tc = S.crossing_angles(model.origin_g[idx] * 1000.0, movement)
    return f"{np.nanmin(tc):.1f}-{np.nanmax(tc):.1f}°" + ("" if np.isfinite(tc).all() else " (some lines do not cross)")


def section_emg_skill(lines: list[str]) -> None:
    """EMG skill scores, Pearson r and part order per path model, from the thesis runs' validation.csv."""
    frames = [v for v in (load(f"thesis_{m}", "validation.csv") for m in S.MOVEMENTS) if v is not None]
    if not frames:
        return
    v = pd.concat(frames, ignore_index=True)
    v = v[v["source"] == "seth2019_emg"]
    if "path_model" not in v or not v["quantity"].eq("emg_skill_vs_sin").any():
        return
    v = v.assign(path_model=v["path_model"].fillna(""), part=v["part"].fillna(""))
    val = v.set_index(["movement", "part", "path_model", "quantity"])["model_value"]
    models = [pm for pm in PATH_MODELS if (v["path_model"] == pm).any()]
    lines.append("## EMG: skill against model-free baselines (Section 9.5)\n")
    lines.append(
        "Normalised part force (sum of the part's lines / its maximum over 0-90°) against the normalised "
        "Seth 2019 envelopes (3 unloaded trials; middle, anterior, posterior deltoid for AC, CL, SC), per path "
        "model (the run's own from simulation.csv, the others from the forces `validate` computes in memory). "
        "r = Pearson r; SS = MSE skill score 1 − MSE(model)/MSE(baseline) against a sin θ ramp (SS_sin) and "
        "against the movement-axis component of the required moment (SS_M); SS > 0 beats the baseline "
        "(docs/interpretation.md, “EMG skill”). The baselines' own r is what a curve with no muscle model in it "
        "scores. A part force that is mostly passive (a stretched line, third column) can follow the EMG's rise "
        "without any activation. Rows of validation.csv (`emg_skill_vs_sin`, `emg_skill_vs_moment`, "
        "`emg_pearson_r_force`, "
        "`emg_order_agreement`, `emg_order_kendall_tau`; column `path_model`).\n")
    passive = {}
    for mov in S.MOVEMENTS:
        sim = load(f"thesis_{mov}", "simulation.csv")
        if sim is not None and "passive_force_n" in sim:
            tot = sim.groupby(["part", "angle_deg"])[["force_n", "passive_force_n"]].sum()
            for part, g in tot.groupby(level="part"):
                i = g["force_n"].idxmax()
                passive[(mov, part)] = g.loc[i, "passive_force_n"] / g.loc[i, "force_n"] if g.loc[i, "force_n"] > 0 \
                    else np.nan
    rows = []
    for mov in S.MOVEMENTS:
        for part in E_PARTS:
            row = [mov, part, f"{passive.get((mov, part), np.nan):.2f}",
                   f"{val.get((mov, part, '', 'emg_pearson_r_sin'), np.nan):.2f}",
                   f"{val.get((mov, part, '', 'emg_pearson_r_moment'), np.nan):.2f}"]
            for pm in models:
                row.append(" / ".join(f"{val.get((mov, part, pm, q), np.nan):+.2f}" for q in
                                      ("emg_pearson_r_force", "emg_skill_vs_sin", "emg_skill_vs_moment")))
            rows.append(row)
    own = v.loc[v["quantity"] == "emg_pearson_r_activation", "path_model"]     # rows of the runs' own model
    passive_head = f"passive share of the {own.iloc[0] if len(own) else ''} part force at its peak"
    lines.append(table(rows, ["movement", "part", passive_head,
                              "r of sin θ", "r of the moment",
                              *[f"{pm}: r / SS_sin / SS_M" for pm in models]]))
    onset = v[v["quantity"] == "emg_skill_vs_sin"].set_index(["movement", "part", "path_model"])
    rows = []
    for mov in S.MOVEMENTS:
        for part in E_PARTS:
            emg_on = onset["peak_angle_ref_deg"].get((mov, part, models[0]), np.nan) if models else np.nan
            rows.append([mov, part, f"{emg_on:g}"] + [f"{onset['peak_angle_model_deg'].get((mov, part, pm), np.nan):g}"
                                                      for pm in models])
    lines.append("\nOnset angles (first 5° bin at or above 0.2 of the curve's maximum), deg:\n")
    lines.append(table(rows, ["movement", "part", "EMG", *models]))
    lines.append("\nOrder of the three parts per 5° bin against the EMG's (share of bins with the same strict "
                 "order / mean Kendall τ):\n")
    rows = [[mov] + [f"{val.get((mov, '', pm, 'emg_order_agreement'), np.nan):.2f} / "
                     f"{val.get((mov, '', pm, 'emg_order_kendall_tau'), np.nan):+.2f}" for pm in models]
            for mov in S.MOVEMENTS]
    lines.append(table(rows, ["movement", *models]))
    lines.append("")


E_PARTS = ("AC", "CL", "SC")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(ROOT / "msk_pipeline" / "resources" / "reproduction.md"))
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
    section_scorecard(lines)
    section_emg_skill(lines)
    section_sensitivity(lines)
    Path(args.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
