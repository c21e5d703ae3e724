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

from msk_pipeline.core.paths import PATH_MODELS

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
    keys = ["movement", "quantity", "part", "line_id", "angle_deg"]
    return out.sort_values(keys, kind="stable").reset_index(drop=True)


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
    by_curve = {key: sel for key, sel in curves.groupby(["movement", "quantity"], sort=False)}
    aggregated: dict[tuple, pd.DataFrame] = {}        # (movement, quantity, aggregate) -> curves, once each
    for key, ref in references.groupby(group_keys, sort=True, dropna=False):
        source, role, movement, part, line_id, quantity, aggregate = key
        model_q = _SOURCE_QUANTITY.get(quantity, quantity)
        mov = movement
        if quantity == "rest_length" and movement not in movements and movements:
            mov = movements[0]      # rest is the same pose in every movement
        if (mov, model_q) not in by_curve:
            continue
        if (mov, model_q, aggregate) not in aggregated:
            aggregated[mov, model_q, aggregate] = aggregate_curves(by_curve[mov, model_q], aggregate)
        agg = aggregated[mov, model_q, aggregate]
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


# --- path models against one corridor (docs/interpretation.md, "Torus-plane crossings") -----------------

#: the corridor the path models are measured against: moment arms pooled over four OpenSim models
PATH_MODEL_CORRIDOR = "opensim_4models"
PATH_MODEL_METHOD = ("moment arm = -dL/dtheta by central differences of the model's path lengths at its frames "
                     "(numpy.gradient, second order), the same for every path model")


def moment_arms_from_lengths(lengths: pd.DataFrame) -> pd.DataFrame:
    """Moment-arm curves (quantity ``moment_arm``, mm, + elevates) from a long table of lengths (mm).

    ``-dL/dtheta`` with theta in rad, by central differences (second-order one-sided at the ends),
    per ``path_model`` (when present), movement and line.

    >>> L = pd.DataFrame({"movement": "abduction", "angle_deg": [0.0, 1.0, 2.0], "line_id": "A1", "part": "A",
    ...                   "quantity": "length", "value": 200.0 - 30.0 * np.radians([0.0, 1.0, 2.0])})
    >>> np.round(moment_arms_from_lengths(L)["value"].to_numpy(), 9).tolist()
    [30.0, 30.0, 30.0]
    """
    keys = [k for k in ("path_model", "movement", "line_id") if k in lengths.columns]
    out = []
    for _, g in lengths.groupby(keys, sort=True):
        g = g.sort_values("angle_deg")
        th = np.radians(g["angle_deg"].to_numpy(float))
        if len(th) < 2:
            continue
        arm = -np.gradient(g["value"].to_numpy(float), th, edge_order=2 if len(th) > 2 else 1)
        out.append(g.assign(quantity="moment_arm", value=arm))
    return pd.concat(out, ignore_index=True) if out else lengths.iloc[0:0].assign(quantity=[])


def _pooled(rows: list[dict], key: str) -> float:
    """Mean of ``key`` over rows weighted by their reference points (NaN when none has one)."""
    n = np.array([r["n_points"] for r in rows], float)
    f = np.array([r[key] for r in rows], float)
    ok = np.isfinite(f) & (n > 0)
    return float((n[ok] * f[ok]).sum() / n[ok].sum()) if ok.any() else float("nan")


def path_model_corridor_shares(curves: pd.DataFrame, references: pd.DataFrame,
                               crossings: pd.DataFrame | None = None, *,
                               source: str = PATH_MODEL_CORRIDOR) -> pd.DataFrame:
    """Each path model's moment arms against one reference corridor: rows of validation.csv.

    ``curves``: long moment-arm table with a ``path_model`` column (:func:`moment_arms_from_lengths`).
    Rows (role ``path_model``, with a ``path_model`` column): per line the corridor metrics of
    :func:`validate_curves` (quantity ``moment_arm``); per movement and part, and over all parts
    (part ''), the **corridor share** (``moment_arm_corridor_share``: the share of all (line,
    reference angle) points inside the corridor, in ``fraction_inside`` and ``model_value``).
    With ``crossings`` (the table of crossings.csv) the same for the prime movers that cross their
    torus plane, over the reference angles from each line's first crossing on
    (``moment_arm_past_crossing`` per line, ``moment_arm_corridor_share_past_crossing`` pooled).
    """
    refs = references[(references["source"] == source) & (references["quantity"] == "moment_arm")]
    first = {}
    if crossings is not None and len(crossings):
        from msk_pipeline.core.crossings import crossed
        c = crossed(crossings, prime_movers_only=True)
        first = c.groupby(["movement", "line_id"])["crossing_deg"].min().astype(float).to_dict()
    rows = []
    for pm, cur in curves.groupby("path_model", sort=True):
        per_line = validate_curves(cur.drop(columns="path_model"), refs).to_dict("records")
        past = []
        for r in per_line:
            theta_c = first.get((r["movement"], r["line_id"]))
            if theta_c is None:
                continue
            line = cur[(cur["movement"] == r["movement"]) & (cur["line_id"] == r["line_id"])].sort_values("angle_deg")
            ref = refs[(refs["movement"] == r["movement"]) & (refs["part"] == r["part"])
                       & (refs["angle_deg"] >= theta_c)].sort_values("angle_deg")
            m = corridor_metrics(line["angle_deg"], line["value"], ref["angle_deg"], ref["min"], ref["max"],
                                 ref["mean"], signed=True)
            if m["n_points"]:
                past.append({**r, **m, "quantity": "moment_arm_past_crossing", "crossing_deg": theta_c})
        for group, quantity in ((per_line, "moment_arm_corridor_share"),
                                (past, "moment_arm_corridor_share_past_crossing")):
            pooled = []
            for mov in sorted({r["movement"] for r in group}):
                in_mov = [r for r in group if r["movement"] == mov]
                for part in [""] + sorted({r["part"] for r in in_mov}):
                    these = [r for r in in_mov if part in ("", r["part"])]
                    share = _pooled(these, "fraction_inside")
                    pooled.append({"source": source, "movement": mov, "part": part, "line_id": "",
                                   "quantity": quantity, "aggregate": "each_line", "units": "-",
                                   "n_points": int(sum(r["n_points"] for r in these)), "fraction_inside": share,
                                   "model_value": share, "sign_agreement": _pooled(these, "sign_agreement")})
            group.extend(pooled)
        for r in per_line + past:
            r.update(role="path_model", path_model=pm, caveat=PATH_MODEL_METHOD)
            if r["quantity"].startswith("moment_arm_corridor_share"):
                r["caveat"] += ("; share of (line, reference angle) points inside the corridor; sign_agreement "
                                "= the lines' sign agreements weighted by their reference points")
            elif r["quantity"] == "moment_arm_past_crossing":
                r["caveat"] += (f"; reference angles from the line's torus-plane crossing at "
                                f"{r.pop('crossing_deg'):.2f} deg on")
            r["verdict"] = _verdict({**{k: np.nan for k in METRIC_COLUMNS}, **r, "quantity": "moment_arm"})
            rows.append(r)
    return pd.DataFrame(rows, columns=METRIC_COLUMNS + ["path_model"])


def path_model_arms(lengths: pd.DataFrame, others: pd.DataFrame | None, own: str) -> pd.DataFrame:
    """Moment arms of every path model (``path_model`` column, the run's own ``own`` first), all by
    :data:`PATH_MODEL_METHOD` from their lengths."""
    keys = ["movement", "angle_deg", "line_id", "part"]
    frames = [lengths[keys].assign(path_model=own, quantity="length", value=lengths["length_mm"].to_numpy(float))]
    if others is not None and len(others):
        frames.append(others[others["quantity"] == "length"])
    arms = moment_arms_from_lengths(pd.concat(frames, ignore_index=True))
    order = {pm: k for k, pm in enumerate([own, *PATH_MODELS])}
    return arms.sort_values("path_model", key=lambda c: c.map(order), kind="stable").reset_index(drop=True)
