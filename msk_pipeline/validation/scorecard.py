"""Scorecard of a run against the checkable statements of the thesis (Section 8.6, Table 9.1).

Pure functions over the run's tables (``lengths.csv``, ``moment_arms.csv``,
``simulation.csv``, ``crossings.csv``); no files are read here.  The statements
are typed in from Havelkova's thesis, Sections 8.6.1-8.6.2 and Table 9.1, with
the sentence each one is read from.

Scoring rules (msk_pipeline/resources/reproduction.md repeats them beside the results):

* **Roles** (24 = 12 lines x 2 movements, Section 8.6 "Muscle Moment Arms"):
  the sign of the model's moment arm is checked at every angle.  Hit when it
  agrees at every angle, or when every angle that disagrees lies past the
  line's torus-plane crossing angle theta_c (less ``tol_deg``); the rule says
  which (``how``).
* **Lengths** (24, "Actual Muscle Length"): shortened = the length at the last
  angle is below the length at the first.
* **Forces** (abduction 10, flexion 7, "Muscle Forces"): peak values within
  ``REL_TOL`` (20 %) of the thesis's, peak angles within ``ANGLE_TOL_DEG``
  (10 deg), "not active" = peak force below ``INACTIVE_N``; the tolerances
  are the project's reproduction verdict "agrees" (docs/notes/validation.md).
* **Table 9.1** (6: peak force and angle of each part in flexion, largest line
  force of the part).

The torus-plane crossing angle theta_c of a line: the first angle at which its
origin's height ``h`` over the torus plane (the horizontal plane of the
humerus through the gleno-humeral centre, Section 8.2.3) changes sign.  For
an origin (x, y, z) in the global frame (X lateral, Y superior, Z posterior)
``h = y cos(theta) - x sin(theta)`` in abduction (about +Z) and
``h = y cos(theta) + z sin(theta)`` in forward flexion (about +X).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

LINES = ("AC1", "AC2", "AC3", "AC4", "AC5", "AC6", "AC7", "CL1", "CL2", "CL3", "SC1", "SC2")
MOVEMENTS = ("abduction", "flexion")
REL_TOL = 0.20          # relative error of a peak value counted as agreeing
ANGLE_TOL_DEG = 10.0    # error of a peak angle counted as agreeing
INACTIVE_N = 0.01       # peak force below which a line is "not active" (as validation.emg)
CROSSING_TOL_DEG = 1.0  # a disagreeing angle counts as past theta_c from theta_c - this (the 1 deg grid)

#: Section 8.6: elevators (agonists, positive moment arm); every other line is stated a depressor.
ELEVATORS = {"abduction": ("AC1", "AC2", "AC3", "AC4", "AC5", "AC6", "AC7", "CL2", "SC2"),
             "flexion": ("CL1", "CL2", "CL3", "AC4", "AC6")}
ROLE_QUOTES = {
    "abduction": "8.6.1: \"the muscle lines of acromial part, the lines CL2 and also SC2 have the largest agonist "
                 "(elevator) moment arm. Conversely, the lines CL1, CL3 and SC1 are found to have antagonist "
                 "(depressor) moment arms.\"",
    "flexion": "8.6.2: \"The muscle lines of clavicular part and the lines AC4 and AC6 have the agonist moment arms, "
               "while the other lines have the antagonist moments arm.\""}
#: Section 8.6: lines stated to shorten; every other line is stated to lengthen.
SHORTENING = {"abduction": ("AC1", "AC2", "AC3", "AC4", "AC5", "AC6", "AC7", "CL2", "SC2"),
              "flexion": ("AC4", "AC6", "CL1", "CL2", "CL3")}
LENGTH_QUOTES = {
    "abduction": "8.6.1: \"Almost all muscle lines are shortened respecting the growth of the joint rotation angle "
                 "[...] the lines CL1, CL3 and also SC1 are elongated again\"",
    "flexion": "8.6.2: \"The muscle lines AC4, AC6 and the whole clavicular part are shortened during the flexion. "
               "[...] The other lines are elongated.\""}

AC_BUT_5 = ("AC1", "AC2", "AC3", "AC4", "AC6", "AC7")
CL = ("CL1", "CL2", "CL3")
SC = ("SC1", "SC2")

#: The force statements.  kind: most_active (lines beat every line outside ``rivals_excluded``), value (peak
#: force of the largest of ``lines``), angle (peak angle of each of ``lines``), inactive (every one of
#: ``lines``), comparable (peak of each of ``lines`` within a factor 2 of the largest of ``ref_lines``),
#: minor (peak of each of ``lines`` below ``MINOR_SHARE`` of the largest of ``ref_lines``).
FORCE_STATEMENTS: tuple[dict[str, Any], ...] = (
    {"id": "A1", "movement": "abduction", "kind": "most_active", "lines": AC_BUT_5, "rivals_excluded": (),
     "quote": "\"The results highlight the acromial part (except the line AC5) as the most active\"",
     "reading": "each of AC1-4, AC6, AC7 peaks above every other line"},
    {"id": "A2", "movement": "abduction", "kind": "value", "lines": AC_BUT_5, "thesis": 50.0,
     "quote": "\"the maximal force is almost 50 N\"", "reading": "largest peak of AC1-4, AC6, AC7 = 50 N ± 20 %"},
    {"id": "A3", "movement": "abduction", "kind": "value", "lines": ("AC5",), "thesis": 5.0,
     "quote": "\"The line AC5 generates the lower force [...] around 5 N in maximal\"",
     "reading": "peak of AC5 = 5 N ± 20 %"},
    {"id": "A4", "movement": "abduction", "kind": "value", "lines": SC, "thesis": 0.23,
     "quote": "\"The scapular part [...] Its maximal activity is about 0.23 N\"",
     "reading": "largest SC peak = 0.23 N ± 20 %"},
    {"id": "A5", "movement": "abduction", "kind": "value", "lines": CL, "thesis": 8.0,
     "quote": "\"The clavicular part of the muscle also shows quite low activity - about 8 N in maximal\"",
     "reading": "largest CL peak = 8 N ± 20 %"},
    {"id": "A6", "movement": "abduction", "kind": "inactive", "lines": ("CL1", "CL3"),
     "quote": "\"the muscle lines CL1 and CL3 are not even active at all\"",
     "reading": f"peak force of CL1 and of CL3 < {INACTIVE_N} N"},
    {"id": "A7", "movement": "abduction", "kind": "angle", "lines": AC_BUT_5, "thesis": 90.0,
     "quote": "\"The acromial muscle part (except the line AC5 again) reaches the maximal force values at the end of "
              "abduction, i.e. at 90°\"", "reading": "each of AC1-4, AC6, AC7 peaks at 90° ± 10°"},
    {"id": "A8", "movement": "abduction", "kind": "angle", "lines": CL, "thesis": 60.0, "part_peak": True,
     "quote": "\"the clavicular part shows the maximals at about 60°\"",
     "reading": "the largest CL line peaks at 60° ± 10°"},
    {"id": "A9", "movement": "abduction", "kind": "angle", "lines": SC, "thesis": 20.0, "part_peak": True,
     "quote": "\"the scapular at about 20°\"", "reading": "the largest SC line peaks at 20° ± 10°"},
    {"id": "A10", "movement": "abduction", "kind": "angle", "lines": ("AC5",), "thesis": 60.0,
     "quote": "\"and finally the muscle line AC5 at about 60°\"", "reading": "AC5 peaks at 60° ± 10°"},
    {"id": "F1", "movement": "flexion", "kind": "most_active", "lines": CL, "rivals_excluded": ("AC4", "AC6"),
     "any": True, "quote": "\"The results show that the clavicular muscle part is the most active.\"",
     "reading": "the largest CL peak is above every line but AC4 and AC6 (stated comparable, F4-F5)"},
    {"id": "F2", "movement": "flexion", "kind": "value", "lines": CL, "thesis": 45.0,
     "quote": "\"The maximal forces are reached at the end of flexion - almost 45 N", "reading":
     "largest CL peak = 45 N ± 20 %"},
    {"id": "F3", "movement": "flexion", "kind": "angle", "lines": CL, "thesis": 82.0, "part_peak": True,
     "quote": "at 82°.\"", "reading": "the largest CL line peaks at 82° ± 10°"},
    {"id": "F4", "movement": "flexion", "kind": "comparable", "lines": ("AC4",), "ref_lines": CL,
     "quote": "\"The comparable forces are also found in the lines AC4 and AC6\"",
     "reading": "peak of AC4 within a factor 2 of the largest CL peak"},
    {"id": "F5", "movement": "flexion", "kind": "comparable", "lines": ("AC6",), "ref_lines": CL,
     "quote": "(same sentence)", "reading": "peak of AC6 within a factor 2 of the largest CL peak"},
    {"id": "F6", "movement": "flexion", "kind": "minor", "lines": ("AC1", "AC2", "AC3", "AC5", "AC7"),
     "ref_lines": CL, "quote": "\"The other lines of acromial part [...] do not contribute to much.\"",
     "reading": "peak of each of AC1-3, AC5, AC7 below 20 % of the largest CL peak"},
    {"id": "F7", "movement": "flexion", "kind": "minor", "lines": SC, "ref_lines": CL,
     "quote": "\"and also the whole scapular part do not contribute to much\"",
     "reading": "peak of SC1 and SC2 below 20 % of the largest CL peak"},
)
MINOR_SHARE = 0.20
COMPARABLE_FACTOR = 2.0
#: Table 9.1, "present study": flexion, largest line force of each part [N] and its angle [deg].
TABLE_9_1 = {"AC": (43.90, 90.00), "CL": (36.60, 82.60), "SC": (9.80e-4, 1e-4)}


# --- torus-plane crossings -------------------------------------------------------------------------

def origin_height_mm(origin_mm, movement: str, angles_deg) -> np.ndarray:
    """Height (A, n) of origins (n, 3) [mm, global] over the torus plane at ``angles_deg`` (A,)."""
    o = np.atleast_2d(np.asarray(origin_mm, float))
    th = np.radians(np.asarray(angles_deg, float))[:, None]
    side = _side_coordinate(o, movement)
    return o[:, 1] * np.cos(th) + side * np.sin(th)


def _side_coordinate(o: np.ndarray, movement: str) -> np.ndarray:
    if movement == "abduction":
        return -o[:, 0]
    if movement == "flexion":
        return o[:, 2]
    raise ValueError(f"closed-form crossing defined for abduction and flexion, not {movement!r}")


def crossing_angles(origin_mm, movement: str, *, start_deg: float = 0.0, stop_deg: float = 90.0) -> np.ndarray:
    """First angle (n,) [deg] in (start, stop] where ``h`` changes sign (NaN: none), closed form.

    ``h = y cos t + s sin t`` (s = -x in abduction, z in flexion) is zero at
    ``tan t = -y / s``: every 180 deg from ``atan2(-y, s)``.

    >>> crossing_angles([[10.0, 10.0, 0.0]], "abduction").round(6).tolist()
    [45.0]
    >>> crossing_angles([[-10.0, 10.0, 0.0]], "abduction").tolist()   # a medial origin does not cross
    [nan]
    """
    o = np.atleast_2d(np.asarray(origin_mm, float))
    y, s = o[:, 1], _side_coordinate(o, movement)
    base = np.degrees(np.arctan2(-y, s)) % 180.0
    first = base + 180.0 * np.ceil((start_deg - base) / 180.0)
    first = np.where(first <= start_deg + 1e-12, first + 180.0, first)
    return np.where((first <= stop_deg) & (np.hypot(y, s) > 0), first, np.nan)


def crossings_from_origins(origins: pd.DataFrame, movement: str, *, start_deg: float = 0.0,
                           stop_deg: float = 90.0) -> pd.DataFrame:
    """Crossing table (columns of ``crossings.csv``) from origins ``line_id, part, origin_{x,y,z}_mm``."""
    o = origins[["origin_x_mm", "origin_y_mm", "origin_z_mm"]].to_numpy(float)
    return pd.DataFrame({"movement": movement, "line_id": origins["line_id"].to_numpy(),
                         "part": origins["part"].to_numpy(),
                         "crossing_deg": crossing_angles(o, movement, start_deg=start_deg, stop_deg=stop_deg),
                         "height_start_mm": origin_height_mm(o, movement, [start_deg])[0]})


def _crossing_of(crossings: pd.DataFrame | None, movement: str) -> dict[str, float]:
    if crossings is None or crossings.empty:
        return {}
    c = crossings[crossings["movement"] == movement]
    first = pd.to_numeric(c["crossing_deg"], errors="coerce").groupby(c["line_id"].astype(str)).min()
    return {k: float(v) for k, v in first.items()}   # the first crossing of each line (NaN: none)


# --- roles and lengths -------------------------------------------------------------------------------

def score_roles(moment_arms: pd.DataFrame, movement: str, *, crossings: pd.DataFrame | None = None,
                column: str = "moment_arm_fd_mm", use_crossing: bool = True,
                tol_deg: float = CROSSING_TOL_DEG, reference: pd.DataFrame | None = None,
                reference_name: str = "") -> pd.DataFrame:
    """One row per line: the stated role against the sign of ``column`` at every angle.

    Columns: movement, line_id, part, statement, stated_role, fraction_agree, n_angles,
    first_disagree_deg, last_disagree_deg, crossing_deg, hit, how, reason.  With ``reference``
    (the moment arms of another path model, e.g. the via point), the reason of a miss says at how
    many of the disagreeing angles that model has the stated sign.
    """
    ma = moment_arms[moment_arms["movement"] == movement]
    ref = None
    if reference is not None:
        ref = reference[reference["movement"] == movement].set_index(["line_id", "angle_deg"])[column]
    cross = _crossing_of(crossings, movement) if use_crossing else {}
    rows = []
    for lid in LINES:
        g = ma[ma["line_id"] == lid].sort_values("angle_deg")
        if g.empty:
            continue
        sign = 1.0 if lid in ELEVATORS[movement] else -1.0
        a = g["angle_deg"].to_numpy(float)
        bad = ~(g[column].to_numpy(float) * sign > 0)
        tc = cross.get(lid, np.nan)
        past = bool(bad.any() and np.isfinite(tc) and (a[bad] >= tc - tol_deg).all())
        if not bad.any():
            hit, how, reason = True, "agrees at every angle", ""
        elif past:
            hit, how, reason = True, f"disagrees only past θc = {tc:.1f}°", ""
        else:
            hit, how = False, "miss"
            first = a[bad].min()
            if np.isfinite(tc):
                reason = (f"wrong sign at {bad.sum()} angle(s) from {first:g}°, before θc = {tc:.1f}°"
                          if first < tc - tol_deg else f"wrong sign past θc = {tc:.1f}°")
            else:
                reason = f"wrong sign at {bad.sum()} angle(s) from {first:g}° (no torus-plane crossing)"
            if ref is not None:
                other = ref.reindex(list(zip([lid] * int(bad.sum()), a[bad], strict=True))).to_numpy(float)
                reason += (f"; {reference_name} has the stated sign at {int((other * sign > 0).sum())} of "
                           "these angles")
        rows.append({"movement": movement, "line_id": lid, "part": g["part"].iloc[0],
                     "statement": ROLE_QUOTES[movement], "stated_role": "elevator" if sign > 0 else "depressor",
                     "fraction_agree": float(1.0 - bad.mean()), "n_angles": len(a),
                     "first_disagree_deg": float(a[bad].min()) if bad.any() else np.nan,
                     "last_disagree_deg": float(a[bad].max()) if bad.any() else np.nan,
                     "crossing_deg": tc, "hit": hit, "how": how, "reason": reason})
    return pd.DataFrame(rows)


def score_lengths(lengths: pd.DataFrame, movement: str, *, crossings: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per line: stated shortening / lengthening against L(last angle) - L(first angle).

    Columns: movement, line_id, part, statement, stated, change_mm, extreme_deg, crossing_deg, hit, reason.
    ``extreme_deg`` is the angle of the shortest length (of the longest for a stated lengthening).
    """
    ln = lengths[lengths["movement"] == movement]
    cross = _crossing_of(crossings, movement)
    rows = []
    for lid in LINES:
        g = ln[ln["line_id"] == lid].sort_values("angle_deg")
        if g.empty:
            continue
        shortens = lid in SHORTENING[movement]
        L = g["length_mm"].to_numpy(float)
        a = g["angle_deg"].to_numpy(float)
        change = float(L[-1] - L[0])
        hit = change < 0 if shortens else change > 0
        extreme = float(a[np.argmin(L)] if shortens else a[np.argmax(L)])
        tc = cross.get(lid, np.nan)
        reason = ""
        if not hit:
            turn = (f"; it {'shortens' if shortens else 'lengthens'} up to {extreme:g}°"
                    if a[0] < extreme < a[-1] else "")
            reason = (f"net change {change:+.1f} mm{turn}"
                      + (f" (θc = {tc:.1f}°)" if np.isfinite(tc) else " (no torus-plane crossing)"))
        rows.append({"movement": movement, "line_id": lid, "part": g["part"].iloc[0],
                     "statement": LENGTH_QUOTES[movement], "stated": "shortens" if shortens else "lengthens",
                     "change_mm": change, "extreme_deg": extreme, "crossing_deg": tc, "hit": bool(hit),
                     "reason": reason})
    return pd.DataFrame(rows)


# --- forces ------------------------------------------------------------------------------------------

def peaks(simulation: pd.DataFrame, movement: str) -> pd.DataFrame:
    """Per line: peak_force_n, peak_angle_deg (first angle of the peak), peak_active_n, peak_passive_n."""
    sim = simulation[simulation["movement"] == movement]
    rows = []
    for lid, g in sim.groupby("line_id", sort=False):
        i = int(np.argmax(g["force_n"].to_numpy(float)))
        row = {"line_id": lid, "part": g["part"].iloc[0], "peak_force_n": float(g["force_n"].iloc[i]),
               "peak_angle_deg": float(g["angle_deg"].iloc[i])}
        for col in ("active_force_n", "passive_force_n"):
            if col in g:
                row[f"peak_{col.split('_')[0]}_n"] = float(g[col].max())
        rows.append(row)
    return pd.DataFrame(rows).set_index("line_id")


def _largest(p: pd.DataFrame, lines) -> str:
    sel = p.loc[[lid for lid in lines if lid in p.index], "peak_force_n"]
    return str(sel.idxmax())


def _angle_reason(lines, p: pd.DataFrame, target: float, cross: dict[str, float]) -> str:
    before = [f"{lid} {cross[lid]:.1f}°" for lid in lines if np.isfinite(cross.get(lid, np.nan))
              and cross[lid] < target]
    text = ", ".join(f"{lid} at {p.loc[lid, 'peak_angle_deg']:g}°" for lid in lines)
    if before:
        return (f"peaks {text}; θc before the thesis's {target:g}° ({', '.join(before)}): past θc the "
                "moment arm is negative (see the proof)")
    return f"peaks {text}"


def elevators_at(moment_arms: pd.DataFrame | None, movement: str, angle_deg: float,
                 column: str = "moment_arm_fd_mm") -> list[str]:
    """The lines with a positive moment arm (they elevate) at ``angle_deg``."""
    if moment_arms is None:
        return []
    ma = moment_arms[(moment_arms["movement"] == movement) & np.isclose(moment_arms["angle_deg"], angle_deg)]
    return [str(x) for x in ma.loc[ma[column] > 0, "line_id"]]


def _sharing(moment_arms: pd.DataFrame | None, movement: str, angle_deg: float, column: str) -> str:
    """'; at A deg k line(s) elevate (...)' for a reason, or '' without moment arms."""
    if moment_arms is None:
        return ""
    up = elevators_at(moment_arms, movement, angle_deg, column)
    return f"; at {angle_deg:g}° {len(up)} line(s) elevate ({', '.join(up) or 'none'})"


def score_forces(simulation: pd.DataFrame, movement: str, *, crossings: pd.DataFrame | None = None,
                 moment_arms: pd.DataFrame | None = None, column: str = "moment_arm_fd_mm") -> pd.DataFrame:
    """One row per force statement of ``movement``: id, quote, reading, model, thesis, hit, reason.

    With ``moment_arms``, the reason of a missed peak value names the lines that elevate at the
    angle of the model's peak (the lines that share the elevating moment there).
    """
    p = peaks(simulation, movement)
    cross = _crossing_of(crossings, movement)
    rows = []
    for s in FORCE_STATEMENTS:
        if s["movement"] != movement:
            continue
        lines = [lid for lid in s["lines"] if lid in p.index]
        kind, reason, thesis = s["kind"], "", ""
        if kind == "most_active":
            rivals = p.drop(index=list(s["lines"]) + list(s["rivals_excluded"]), errors="ignore")
            top_rival = str(rivals["peak_force_n"].idxmax())
            mine = p.loc[lines, "peak_force_n"]
            best = mine.max() if s.get("any") else mine.min()
            hit = bool(best > rivals.loc[top_rival, "peak_force_n"])
            which = mine.idxmax() if s.get("any") else mine.idxmin()
            model = (f"{'largest' if s.get('any') else 'smallest'} of them {which} {best:.2f} N; "
                     f"largest other {top_rival} {rivals.loc[top_rival, 'peak_force_n']:.2f} N")
            if not hit:
                reason = f"{top_rival} peaks higher ({rivals.loc[top_rival, 'peak_force_n']:.2f} N at " \
                         f"{rivals.loc[top_rival, 'peak_angle_deg']:g}°)"
        elif kind == "value":
            lid = _largest(p, lines)
            v = p.loc[lid, "peak_force_n"]
            thesis = f"{s['thesis']:g} N"
            hit = bool(abs(v - s["thesis"]) <= REL_TOL * s["thesis"])
            model = f"{lid} {v:.2f} N at {p.loc[lid, 'peak_angle_deg']:g}°"
            if not hit:
                reason = (f"{v / s['thesis']:.2f} times the thesis's value"
                          + _sharing(moment_arms, movement, p.loc[lid, "peak_angle_deg"], column))
        elif kind == "angle":
            chosen = [_largest(p, lines)] if s.get("part_peak") else lines
            errs = [abs(p.loc[lid, "peak_angle_deg"] - s["thesis"]) for lid in chosen]
            thesis = f"{s['thesis']:g}°"
            hit = bool(max(errs) <= ANGLE_TOL_DEG)
            model = ", ".join(f"{lid} {p.loc[lid, 'peak_angle_deg']:g}°" for lid in chosen)
            if not hit:
                reason = _angle_reason([lid for lid, e in zip(chosen, errs, strict=True) if e > ANGLE_TOL_DEG], p,
                                       s["thesis"], cross)
        elif kind == "inactive":
            v = p.loc[lines, "peak_force_n"]
            thesis = "0 N"
            hit = bool((v < INACTIVE_N).all())
            model = ", ".join(f"{lid} {x:.3g} N" for lid, x in v.items())
            if not hit:
                parts = []
                for lid in v.index[v >= INACTIVE_N]:
                    act = p.loc[lid].get("peak_active_n", np.nan)
                    pas = p.loc[lid].get("peak_passive_n", np.nan)
                    parts.append(f"{lid} active {act:.3g} N, passive {pas:.3g} N")
                reason = "; ".join(parts)
        elif kind in ("comparable", "minor"):
            ref = _largest(p, s["ref_lines"])
            r = p.loc[ref, "peak_force_n"]
            ratios = p.loc[lines, "peak_force_n"] / r if r > 0 else p.loc[lines, "peak_force_n"] * np.inf
            if kind == "comparable":
                hit = bool(((ratios >= 1 / COMPARABLE_FACTOR) & (ratios <= COMPARABLE_FACTOR)).all())
                thesis = f"comparable to CL (factor ≤ {COMPARABLE_FACTOR:g})"
            else:
                hit = bool((ratios < MINOR_SHARE).all())
                thesis = f"< {MINOR_SHARE:.0%} of CL"
            model = ", ".join(f"{lid} {p.loc[lid, 'peak_force_n']:.2f} N ({x:.2f} of {ref})"
                              for lid, x in ratios.items())
            if not hit:
                reason = f"ratio to {ref} ({r:.2f} N at {p.loc[ref, 'peak_angle_deg']:g}°) out of range"
        else:
            raise ValueError(f"unknown statement kind {kind!r}")
        rows.append({"id": s["id"], "movement": movement, "quote": s["quote"], "reading": s["reading"],
                     "model": model, "thesis": thesis, "hit": hit, "reason": reason})
    return pd.DataFrame(rows)


def score_table_9_1(simulation: pd.DataFrame, *, crossings: pd.DataFrame | None = None,
                    moment_arms: pd.DataFrame | None = None, column: str = "moment_arm_fd_mm") -> pd.DataFrame:
    """Table 9.1 (flexion): per part, the largest line peak force and its angle against the thesis's.

    A thesis force below ``INACTIVE_N`` (SC: 9.8e-4 N) is matched by any peak below it.
    """
    p = peaks(simulation, "flexion")
    cross = _crossing_of(crossings, "flexion")
    rows = []
    for part, (f_ref, a_ref) in TABLE_9_1.items():
        lid = _largest(p, [x for x in p.index if p.loc[x, "part"] == part])
        v, a = p.loc[lid, "peak_force_n"], p.loc[lid, "peak_angle_deg"]
        hit_f = bool(v < INACTIVE_N) if f_ref < INACTIVE_N else bool(abs(v - f_ref) <= REL_TOL * f_ref)
        hit_a = bool(abs(a - a_ref) <= ANGLE_TOL_DEG)
        rows.append({"id": f"T9.1 {part} force", "movement": "flexion", "quote": "Table 9.1, present study",
                     "reading": f"largest {part} line peak = {f_ref:g} N" + (" (< 0.01 N)" if f_ref < INACTIVE_N
                                                                               else " ± 20 %"),
                     "model": f"{lid} {v:.3g} N", "thesis": f"{f_ref:g} N", "hit": hit_f,
                     "reason": "" if hit_f else f"{v / f_ref:.3g} times the thesis's value"
                     + _sharing(moment_arms, "flexion", a, column)})
        rows.append({"id": f"T9.1 {part} angle", "movement": "flexion", "quote": "Table 9.1, present study",
                     "reading": f"it peaks at {a_ref:g}° ± 10°", "model": f"{lid} {a:g}°", "thesis": f"{a_ref:g}°",
                     "hit": hit_a, "reason": "" if hit_a else _angle_reason([lid], p, a_ref, cross)})
    return pd.DataFrame(rows)


# --- the whole scorecard --------------------------------------------------------------------------

def scorecard(tables: dict[str, dict[str, pd.DataFrame]], *, crossings: dict[str, pd.DataFrame] | None = None,
              use_crossing: bool = True, column: str = "moment_arm_fd_mm",
              reference: dict[str, pd.DataFrame] | None = None, reference_name: str = "") -> dict[str, pd.DataFrame]:
    """Score both movements.

    ``tables[movement]`` holds ``lengths``, ``moment_arms``, ``simulation`` (artefact layouts);
    ``crossings[movement]`` the crossing table; ``reference[movement]`` the moment arms of another
    path model named in the reasons of the role misses (:func:`score_roles`).  Returns ``roles``,
    ``lengths``, ``forces`` (the Section 8.6 force statements and Table 9.1) and ``totals`` (one row:
    abduction_of_10, flexion_of_7, roles_of_24, lengths_of_24, table_9_1_of_6, mean_fraction_roles).
    """
    crossings = crossings or {}
    roles, lengths, forces = [], [], []
    for mov in MOVEMENTS:
        t = tables.get(mov)
        if t is None:
            continue
        c = crossings.get(mov)
        roles.append(score_roles(t["moment_arms"], mov, crossings=c, column=column, use_crossing=use_crossing,
                                 reference=(reference or {}).get(mov), reference_name=reference_name))
        lengths.append(score_lengths(t["lengths"], mov, crossings=c))
        forces.append(score_forces(t["simulation"], mov, crossings=c, moment_arms=t["moment_arms"], column=column))
        if mov == "flexion":
            forces.append(score_table_9_1(t["simulation"], crossings=c, moment_arms=t["moment_arms"], column=column))
    roles_df = pd.concat(roles, ignore_index=True) if roles else pd.DataFrame(columns=["hit"])
    lengths_df = pd.concat(lengths, ignore_index=True) if lengths else pd.DataFrame(columns=["hit"])
    forces_df = pd.concat(forces, ignore_index=True) if forces else pd.DataFrame(columns=["id", "hit"])
    ids = forces_df["id"].astype(str)
    totals = pd.DataFrame([{
        "abduction_of_10": int(forces_df.loc[ids.str.fullmatch(r"A\d+"), "hit"].sum()),
        "flexion_of_7": int(forces_df.loc[ids.str.fullmatch(r"F\d+"), "hit"].sum()),
        "roles_of_24": int(roles_df["hit"].sum()), "lengths_of_24": int(lengths_df["hit"].sum()),
        "table_9_1_of_6": int(forces_df.loc[ids.str.startswith("T9.1"), "hit"].sum()),
        "mean_fraction_roles": float(roles_df["fraction_agree"].mean()) if "fraction_agree" in roles_df else np.nan}])
    return {"roles": roles_df, "lengths": lengths_df, "forces": forces_df, "totals": totals}
