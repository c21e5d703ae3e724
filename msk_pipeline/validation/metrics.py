"""How well the model's curves sit in reference corridors (thesis Section 9.3).

Per reference, movement, line (or part aggregate) and quantity:

* ``fraction_inside``: share of the reference angles (inside the model's angle range) at
  which the model lies within [min, max];
* ``rmse_to_mean``: root mean square distance to the corridor mean;
* ``max_excursion``: largest distance outside the corridor (0 when always inside);
* ``peak_angle_model_deg`` / ``peak_angle_ref_deg``: angle of the largest value (forces and
  moment arms);
* ``sign_agreement``: for moment arms, share of the angles where the corridor has one sign
  and the model has the same sign;
* ``verdict``: ``agrees`` / ``partly`` / ``disagrees`` (thresholds in :data:`VERDICT_RULES`).

Point facts (Table 9.1 peak forces and their angles, Table 9.2 rest lengths) are compared
as single numbers.  :func:`summarise` ranks what agrees and what does not.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: Thresholds of the verdicts (documented in docs/notes/validation.md).
VERDICT_RULES = {
    "corridor_agrees": 0.8,        # fraction inside (and sign agreement, for moment arms) at least this
    "corridor_partly": 0.4,
    "point_rel_agrees": 0.2,       # |model - ref| / |ref| when the reference has no band
    "point_rel_partly": 0.5,
    "angle_agrees_deg": 10.0,      # peak angles
    "angle_partly_deg": 25.0,
}
POINT_QUANTITIES = ("rest_length", "peak_force", "peak_force_angle")
METRIC_COLUMNS = ["source", "role", "movement", "part", "line_id", "quantity", "aggregate", "units", "n_points",
                  "fraction_inside", "rmse_to_mean", "max_excursion", "peak_angle_model_deg", "peak_angle_ref_deg",
                  "sign_agreement", "model_value", "ref_value", "ref_min", "ref_max", "verdict", "caveat"]


def model_curves(*, lengths: pd.DataFrame | None = None, moment_arms: pd.DataFrame | None = None,
                 simulation: pd.DataFrame | None = None, moment_arm_column: str = "moment_arm_mm") -> pd.DataFrame:
    """The run's curves as one long table: ``movement, angle_deg, line_id, part, quantity, value``.

    Quantities: ``length`` (mm), ``length_rel0`` (length / the line's length at the first
    angle of the movement, which is 0 deg for the thesis movements), ``moment_arm`` (mm, +
    elevates), ``force`` (N).
    """
    keys = ["movement", "angle_deg", "line_id", "part"]
    frames = []
    if lengths is not None and len(lengths):
        df = lengths.sort_values(["movement", "line_id", "angle_deg"], kind="stable")
        frames.append(df[keys].assign(quantity="length", value=df["length_mm"].to_numpy(float)))
        first = df.groupby(["movement", "line_id"])["length_mm"].transform("first")
        frames.append(df[keys].assign(quantity="length_rel0", value=(df["length_mm"] / first).to_numpy(float)))
    if moment_arms is not None and len(moment_arms):
        frames.append(moment_arms[keys].assign(quantity="moment_arm",
                                               value=moment_arms[moment_arm_column].to_numpy(float)))
    if simulation is not None and len(simulation):
        frames.append(simulation[keys].assign(quantity="force", value=simulation["force_n"].to_numpy(float)))
    if not frames:
        return pd.DataFrame(columns=keys + ["quantity", "value"])
    out = pd.concat(frames, ignore_index=True)
    out["angle_deg"] = out["angle_deg"].astype(float)
    return out.sort_values(["movement", "quantity", "part", "line_id", "angle_deg"], kind="stable").reset_index(drop=True)


def aggregate_curves(curves: pd.DataFrame, aggregate: str) -> pd.DataFrame:
    """Curves combined over the lines of each part (``line_id`` becomes ''), or unchanged (``each_line``).

    >>> c = pd.DataFrame({"movement": "abduction", "angle_deg": [0.0, 0.0], "line_id": ["A1", "A2"],
    ...                   "part": "A", "quantity": "force", "value": [1.0, 3.0]})
    >>> [aggregate_curves(c, a)["value"].tolist() for a in ("part_sum", "part_max", "part_mean")]
    [[4.0], [3.0], [2.0]]
    """
    if aggregate == "each_line":
        return curves
    how = {"part_sum": "sum", "part_max": "max", "part_mean": "mean"}[aggregate]
    out = curves.groupby(["movement", "quantity", "part", "angle_deg"], sort=True)["value"].agg(how).reset_index()
    out["line_id"] = ""
    return out[["movement", "angle_deg", "line_id", "part", "quantity", "value"]]


def corridor_metrics(angle_deg, value, ref_angle_deg, ref_min, ref_max, ref_mean, *, signed: bool = False) -> dict:
    """Metrics of one model curve against one corridor (angles in deg, values in one unit).

    The model is interpolated linearly at the reference angles that lie inside its range.

    >>> m = corridor_metrics([0, 90], [0.0, 9.0], [0, 45, 90], [-1, 4, 10], [1, 5, 11], [0, 4.5, 10.5])
    >>> round(m["fraction_inside"], 4), round(m["max_excursion"], 6), m["n_points"]
    (0.6667, 1.0, 3)
    """
    a, v = np.asarray(angle_deg, float), np.asarray(value, float)
    order = np.argsort(a)
    a, v = a[order], v[order]
    ra, lo, hi, mu = (np.asarray(x, float) for x in (ref_angle_deg, ref_min, ref_max, ref_mean))
    keep = (ra >= a.min() - 1e-9) & (ra <= a.max() + 1e-9) & np.isfinite(ra)
    ra, lo, hi, mu = ra[keep], lo[keep], hi[keep], mu[keep]
    nan = float("nan")
    out = {"n_points": int(len(ra)), "fraction_inside": nan, "rmse_to_mean": nan, "max_excursion": nan,
           "peak_angle_model_deg": nan, "peak_angle_ref_deg": nan, "sign_agreement": nan}
    if len(ra) == 0:
        return out
    m = np.interp(ra, a, v)
    has_band = np.isfinite(lo) & np.isfinite(hi)
    if has_band.any():
        below = np.where(has_band, np.maximum(lo - m, 0.0), 0.0)
        above = np.where(has_band, np.maximum(m - hi, 0.0), 0.0)
        outside = np.maximum(below, above)
        out["fraction_inside"] = float(np.mean(outside[has_band] <= 1e-12 * np.maximum(1.0, np.abs(m[has_band]))))
        out["max_excursion"] = float(outside[has_band].max())
    if np.isfinite(mu).any():
        ok = np.isfinite(mu)
        out["rmse_to_mean"] = float(np.sqrt(np.mean((m[ok] - mu[ok]) ** 2)))
        out["peak_angle_ref_deg"] = float(ra[ok][np.argmax(mu[ok])])
    in_range = (a >= ra.min() - 1e-9) & (a <= ra.max() + 1e-9)
    out["peak_angle_model_deg"] = float(a[in_range][np.argmax(v[in_range])]) if in_range.any() else nan
    if signed:
        sure = has_band & (np.sign(lo) == np.sign(hi)) & (lo != 0)
        if sure.any():
            out["sign_agreement"] = float(np.mean(np.sign(m[sure]) == np.sign(lo[sure])))
    return out


def _verdict(row: dict) -> str:
    r = VERDICT_RULES
    if row["quantity"] == "peak_force_angle":
        d = abs(row["model_value"] - row["ref_value"])
        if not np.isfinite(d):
            return "n/a"
        return "agrees" if d <= r["angle_agrees_deg"] else "partly" if d <= r["angle_partly_deg"] else "disagrees"
    if row["quantity"] in POINT_QUANTITIES:
        mv, lo, hi, ref = row["model_value"], row["ref_min"], row["ref_max"], row["ref_value"]
        if not np.isfinite(mv):
            return "n/a"
        if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
            if lo <= mv <= hi:
                return "agrees"
            width = hi - lo
            return "partly" if (lo - width <= mv <= hi + width) else "disagrees"
        rel = abs(mv - ref) / max(abs(ref), 1e-9)
        return "agrees" if rel <= r["point_rel_agrees"] else "partly" if rel <= r["point_rel_partly"] else "disagrees"
    f = row["fraction_inside"]
    if not np.isfinite(f):
        return "n/a"
    s = row["sign_agreement"]
    score = min(f, s) if np.isfinite(s) else f
    return "agrees" if score >= r["corridor_agrees"] else "partly" if score >= r["corridor_partly"] else "disagrees"


def _point_value(curve: pd.DataFrame, quantity: str) -> float:
    if curve.empty:
        return float("nan")
    if quantity == "rest_length":
        at0 = curve[np.isclose(curve["angle_deg"], 0.0)]
        return float(at0["value"].iloc[0]) if len(at0) else float("nan")
    i = int(np.argmax(curve["value"].to_numpy(float)))
    return float(curve["value"].iloc[i] if quantity == "peak_force" else curve["angle_deg"].iloc[i])


_SOURCE_QUANTITY = {"rest_length": "length", "peak_force": "force", "peak_force_angle": "force"}


def validate_curves(curves: pd.DataFrame, references: pd.DataFrame) -> pd.DataFrame:
    """One metrics row per reference group and model curve (see the module docstring)."""
    rows = []
    movements = sorted(curves["movement"].unique()) if len(curves) else []
    group_keys = ["source", "role", "movement", "part", "line_id", "quantity", "aggregate"]
    for key, ref in references.groupby(group_keys, sort=True, dropna=False):
        source, role, movement, part, line_id, quantity, aggregate = key
        model_q = _SOURCE_QUANTITY.get(quantity, quantity)
        mov = movement
        if quantity == "rest_length" and movement not in movements and movements:
            mov = movements[0]      # rest is the same pose in every movement
        sel = curves[(curves["movement"] == mov) & (curves["quantity"] == model_q)]
        if sel.empty:
            continue
        agg = aggregate_curves(sel, aggregate)
        agg = agg[agg["part"] == part] if part else agg
        if line_id:
            agg = agg[agg["line_id"] == line_id] if aggregate == "each_line" else agg.iloc[0:0]
        caveat = "; ".join(sorted({c for c in ref["caveat"] if c}))
        units = ref["units"].iloc[0]
        for lid, curve in agg.groupby("line_id", sort=True):
            curve = curve.sort_values("angle_deg")
            base = {"source": source, "role": role, "movement": movement, "part": part, "line_id": lid,
                    "quantity": quantity, "aggregate": aggregate, "units": units, "caveat": caveat}
            if quantity in POINT_QUANTITIES:
                r = ref.iloc[0]
                m = {"n_points": 1, "fraction_inside": np.nan, "rmse_to_mean": np.nan, "max_excursion": np.nan,
                     "peak_angle_model_deg": np.nan, "peak_angle_ref_deg": np.nan, "sign_agreement": np.nan,
                     "model_value": _point_value(curve, quantity), "ref_value": float(r["mean"]),
                     "ref_min": float(r["min"]), "ref_max": float(r["max"])}
                if np.isfinite(m["ref_min"]) and np.isfinite(m["ref_max"]) and np.isfinite(m["model_value"]):
                    m["fraction_inside"] = float(m["ref_min"] <= m["model_value"] <= m["ref_max"])
                    m["max_excursion"] = float(max(m["ref_min"] - m["model_value"], m["model_value"] - m["ref_max"],
                                                   0.0))
                if np.isfinite(m["ref_value"]) and np.isfinite(m["model_value"]):
                    m["rmse_to_mean"] = abs(m["model_value"] - m["ref_value"])
            else:
                ref_s = ref.sort_values("angle_deg")
                m = corridor_metrics(curve["angle_deg"], curve["value"], ref_s["angle_deg"], ref_s["min"],
                                     ref_s["max"], ref_s["mean"], signed=(quantity == "moment_arm"))
                m.update(model_value=np.nan, ref_value=np.nan, ref_min=np.nan, ref_max=np.nan)
                if m["n_points"] == 0:
                    continue
            row = {**base, **m}
            row["verdict"] = _verdict(row)
            rows.append(row)
    return pd.DataFrame(rows, columns=METRIC_COLUMNS)


def summarise(table: pd.DataFrame) -> pd.DataFrame:
    """Per source, quantity, movement and part: counts of verdicts and a score, best first.

    ``score`` = (agrees + 0.5 partly) / rated curves.

    >>> t = pd.DataFrame({"source": "s", "role": "validation", "quantity": "length", "movement": "abduction",
    ...                   "part": "A", "verdict": ["agrees", "partly", "disagrees", "agrees"],
    ...                   "fraction_inside": [1.0, 0.5, 0.0, 0.9], "caveat": ""})
    >>> [float(v) for v in summarise(t)[["n_curves", "agrees", "partly", "disagrees", "score"]].iloc[0]]
    [4.0, 2.0, 1.0, 1.0, 0.625]
    """
    if table.empty:
        return pd.DataFrame(columns=["source", "role", "quantity", "movement", "part", "n_curves", "agrees",
                                     "partly", "disagrees", "mean_fraction_inside", "score", "caveat"])
    rated = table[table["verdict"] != "n/a"]
    g = rated.groupby(["source", "role", "quantity", "movement", "part"], sort=True)
    out = g.agg(n_curves=("verdict", "size"), agrees=("verdict", lambda s: int((s == "agrees").sum())),
                partly=("verdict", lambda s: int((s == "partly").sum())),
                disagrees=("verdict", lambda s: int((s == "disagrees").sum())),
                mean_fraction_inside=("fraction_inside", "mean"),
                caveat=("caveat", lambda s: "; ".join(sorted({c for c in s if c})))).reset_index()
    out["score"] = (out["agrees"] + 0.5 * out["partly"]) / out["n_curves"]
    return out.sort_values(["score", "source", "quantity", "movement", "part"],
                           ascending=[False, True, True, True, True], kind="stable").reset_index(drop=True)
