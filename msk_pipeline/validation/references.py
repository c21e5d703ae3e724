"""Reference corridors: one CSV schema for every published curve or number the model is checked against.

A *corridor* row says: for ``movement`` at ``angle_deg``, the ``quantity`` of
deltoid ``part`` (or of one line ``line_id``) lies between ``min`` and ``max``
with central value ``mean``, in ``units``, according to ``source``
(``citation``).  ``aggregate`` says which model curve is compared with it:

* ``each_line``: every line of the part separately (a fibre bundle against an element);
* ``part_sum``: the sum over the part's lines (a whole-part force);
* ``part_max``: the largest line of the part at each angle;
* ``part_mean``: the mean over the part's lines (Table 9.2 gives mean +/- SD over lines).

Point facts without an angle (Table 9.1 peak forces, Table 9.2 rest lengths)
use the same schema with ``angle_deg`` empty (or 0 for rest lengths).
``role`` is ``validation`` for independent references and ``reproduction``
for the thesis's own results (what this implementation should reproduce).
The schema is documented, with examples, in ``msk_pipeline/resources/reference/README.md``.

Loaders check every row and convert to canonical units (mm, N, deg, 1), so
the rest of the package never sees metres or radians from a reference file.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from msk_pipeline.errors import MskError
from msk_pipeline.resources import resource_path

#: Columns of a corridor CSV, in order.  ``line_id``, ``caveat``, ``role`` and ``aggregate`` may be left out.
CORRIDOR_COLUMNS = ("source", "citation", "movement", "angle_deg", "part", "line_id", "quantity", "aggregate",
                    "min", "max", "mean", "units", "sign_convention", "caveat", "role")
REQUIRED_COLUMNS = ("source", "citation", "movement", "angle_deg", "part", "quantity", "min", "max", "mean",
                    "units", "sign_convention")

#: quantity -> canonical unit
QUANTITIES = {
    "length": "mm",            # musculotendon path length
    "length_rel0": "1",        # length / the same line's length at 0 deg
    "moment_arm": "mm",        # + = elevates the arm in this movement
    "force": "N",              # total line (or part) tension
    "rest_length": "mm",       # path length at rest (0 deg)
    "peak_force": "N",         # largest force over the movement
    "peak_force_angle": "deg", # angle of that largest force
}
#: unit -> (canonical unit, factor to multiply by)
UNITS = {"mm": ("mm", 1.0), "cm": ("mm", 10.0), "m": ("mm", 1000.0), "N": ("N", 1.0), "kN": ("N", 1000.0),
         "deg": ("deg", 1.0), "rad": ("deg", 180.0 / math.pi), "1": ("1", 1.0), "-": ("1", 1.0)}
MOVEMENTS = ("abduction", "flexion")
AGGREGATES = ("each_line", "part_sum", "part_max", "part_mean")
ROLES = ("validation", "reproduction")

#: The vendored references, shipped with the package (``msk_pipeline/resources/reference/``).
DEFAULT_REFERENCE_DIR = resource_path("reference")

SIGN_ELEVATOR = "positive = the line shortens as the arm elevates (elevator); negative = depressor"

#: OpenSim models of the vendored opensim/ (PROVENANCE.md there): model -> short citation
OPENSIM_MODELS = {
    "MoBL_ARMS_41": "Saul KR et al. (2015) Comput Methods Biomech Biomed Engin 18(13):1445-58; "
                    "Holzbaur KRS, Murray WM, Delp SL (2005) Ann Biomed Eng 33:829-840",
    "Wu_shoulder_via_points": "Wu W, Lee PVS, Bryant AL, Galea M, Ackland DC (2016) J Biomech 49(15):3626-3634 "
                              "(biobuddy via-point variant)",
    "TSM_Seth2019_subject": "Seth A, Dong M, Matias R, Delp S (2019) Front Neurorobot 13:90; "
                            "Belli I et al. (2023) PLoS ONE 18(11):e0295003",
    "DAS4_v4": "Chadwick EK, Blana D, Kirsch RF, van den Bogert AJ (2014) IEEE Trans Biomed Eng 61(7):1947-1956",
}
OPENSIM_CAVEATS = {
    "MoBL_ARMS_41": "scapula fixed at the rhythm value for the arm at rest",
    "Wu_shoulder_via_points": "via-point variant of the model (no wrapping surfaces)",
    "TSM_Seth2019_subject": "subject-scaled model of the Seth 2019 data set",
    "DAS4_v4": "default girdle pose is not an arm-at-side pose (scapula 27 deg upwardly rotated); "
               "one wrap sphere: abrupt moment-arm sign changes",
}


def _err(message: str, file, field: str | None = None) -> MskError:
    return MskError(message, file=None if file is None else str(file), field=field)


#: The checks of each corridor row, in order: (field, is the row wrong, what the error says)
_ROW_CHECKS = (
    ("source", lambda r: not r.source, lambda r: "source is empty, expected a short id"),
    ("citation", lambda r: not r.citation, lambda r: "citation is empty, expected the published reference"),
    ("movement", lambda r: r.movement not in MOVEMENTS,
     lambda r: f"movement {r.movement!r}, expected one of {list(MOVEMENTS)}"),
    ("part", lambda r: not r.part and not r.line_id,
     lambda r: "part and line_id are both empty, expected a part (AC, CL, SC) or a line id"),
    ("quantity", lambda r: r.quantity not in QUANTITIES,
     lambda r: f"quantity {r.quantity!r}, expected one of {list(QUANTITIES)}"),
    ("aggregate", lambda r: r.aggregate not in AGGREGATES,
     lambda r: f"aggregate {r.aggregate!r}, expected one of {list(AGGREGATES)}"),
    ("role", lambda r: r.role not in ROLES, lambda r: f"role {r.role!r}, expected one of {list(ROLES)}"),
    ("units", lambda r: r.units not in UNITS, lambda r: f"units {r.units!r}, expected one of {list(UNITS)}"),
    ("units", lambda r: UNITS[r.units][0] != QUANTITIES[r.quantity],
     lambda r: f"units {r.units!r} do not fit quantity {r.quantity!r} (expected a unit of {QUANTITIES[r.quantity]})"),
    ("sign_convention", lambda r: not r.sign_convention,
     lambda r: "sign_convention is empty, expected e.g. 'n/a' or how + is defined"),
)


def _numbers(column: pd.Series, file, name: str) -> pd.Series:
    """A column as finite floats or NaN (empty cells); an error names the first cell that is neither."""
    values = pd.to_numeric(column, errors="coerce")
    bad = values.isna() & column.notna() & (column.astype(str).str.strip() != "")
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise _err(f"{column.iloc[i]!r} is not a number", file, f"row {i + 2}.{name}")
    if np.isinf(values).any():
        i = int(np.flatnonzero(np.isinf(values.to_numpy()))[0])
        raise _err("is infinite, expected a finite number or empty", file, f"row {i + 2}.{name}")
    return values.astype(float)


def validate_corridors(df: pd.DataFrame, *, file: str | Path | None = None) -> pd.DataFrame:
    """Check a corridor table and return it in canonical units with all columns.

    Raises :class:`~msk_pipeline.errors.MskError` naming the file, the row and
    column and what was expected.

    >>> row = dict(source="s", citation="c", movement="abduction", angle_deg=0, part="AC",
    ...            quantity="length", min=0.1, max=0.2, mean=0.15, units="m", sign_convention="n/a")
    >>> out = validate_corridors(pd.DataFrame([row]))
    >>> [str(v) for v in out.loc[0, ["min", "max", "units", "aggregate", "role"]]]
    ['100.0', '200.0', 'mm', 'each_line', 'validation']
    """
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise _err(f"missing column(s) {missing}; a corridor CSV needs {list(REQUIRED_COLUMNS)} "
                   "(see msk_pipeline/resources/reference/README.md)", file, "header")
    unknown = [c for c in df.columns if c not in CORRIDOR_COLUMNS]
    if unknown:
        raise _err(f"unknown column(s) {unknown}; expected only {list(CORRIDOR_COLUMNS)}", file, "header")
    out = df.copy()
    for col, default in (("line_id", ""), ("aggregate", "each_line"), ("caveat", ""), ("role", "validation")):
        if col not in out.columns:
            out[col] = default
    for col in ("source", "citation", "movement", "part", "line_id", "quantity", "aggregate", "units",
                "sign_convention", "caveat", "role"):
        out[col] = out[col].astype(object).where(out[col].notna(), "").astype(str).str.strip()
    for i, row in enumerate(out.itertuples(index=False)):
        for field, wrong, message in _ROW_CHECKS:
            if wrong(row):
                raise _err(message(row), file, f"row {i + 2}.{field}")          # +1 header, +1 one-based
    for col in ("angle_deg", "min", "max", "mean"):
        out[col] = _numbers(out[col], file, col)
    no_value = out[["min", "max", "mean"]].isna().all(axis=1)
    if no_value.any():
        i = int(np.flatnonzero(no_value.to_numpy())[0])
        raise _err("min, max and mean are all empty, expected at least one number", file, f"row {i + 2}.mean")
    bad = out["min"] > out["max"]
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise _err(f"min {out['min'].iloc[i]} is greater than max {out['max'].iloc[i]}", file, f"row {i + 2}.min")
    factor = out["units"].map(lambda u: UNITS[u][1])
    for col in ("min", "max", "mean"):
        out[col] = out[col] * factor
    out["units"] = out["units"].map(lambda u: UNITS[u][0])
    return out[list(CORRIDOR_COLUMNS)].reset_index(drop=True)


def read_corridor_csv(path: str | Path) -> pd.DataFrame:
    """Read and check one corridor CSV (see :func:`validate_corridors`)."""
    path = Path(path)
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False, na_values=[""])
    except FileNotFoundError:
        raise _err("file not found, expected a corridor CSV", path) from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise _err(f"does not parse as CSV ({exc.__class__.__name__}: {str(exc).splitlines()[0]})", path) from None
    if df.empty:
        raise _err("has no rows, expected at least one corridor row", path)
    return validate_corridors(df, file=path)


def read_corridor_folder(folder: str | Path) -> pd.DataFrame:
    """All ``*.csv`` corridor files of a folder (sorted by name), checked and concatenated."""
    folder = Path(folder)
    if not folder.is_dir():
        raise _err("is not a folder, expected a folder of corridor CSV files", folder)
    frames = [read_corridor_csv(p) for p in sorted(folder.glob("*.csv"))]
    if not frames:
        return validate_corridors(pd.DataFrame(columns=list(REQUIRED_COLUMNS)))
    return pd.concat(frames, ignore_index=True)


# --- published OpenSim models -----------------------------------------------------------------

def opensim_model_curves(folder: str | Path, models=tuple(OPENSIM_MODELS)) -> pd.DataFrame:
    """The per-element OpenSim curves (lengths and moment arms in mm, length_rel0) as one long table.

    Columns: ``model, movement, angle_deg, muscle, part, quantity, value``.  MoBL-ARMS DELT3
    lengths in flexion from 56 deg on are dropped (a wrapping artefact of that model with a
    fixed scapula, see opensim/PROVENANCE.md of the vendored references); NaN values are dropped.
    """
    folder = Path(folder)
    rows = []
    for model in models:
        path = folder / f"{model}.csv"
        if not path.exists():
            raise _err("file not found, expected a per-model OpenSim curve CSV", path)
        df = pd.read_csv(path)
        need = {"model", "movement", "angle_deg", "muscle", "part", "length_m", "moment_arm_m"}
        if not need <= set(df.columns):
            raise _err(f"missing columns {sorted(need - set(df.columns))}", path, "header")
        df = df.sort_values(["movement", "muscle", "angle_deg"], kind="stable")
        rest = df[df["angle_deg"] == 0].set_index(["movement", "muscle"])["length_m"]
        l0 = pd.Series(list(zip(df["movement"], df["muscle"], strict=True))).map(rest.to_dict()).to_numpy(float)
        artefact = ((df["model"] == "MoBL_ARMS_41") & (df["muscle"] == "DELT3") & (df["movement"] == "flexion")
                    & (df["angle_deg"] >= 56)).to_numpy()
        base = df[["model", "movement", "angle_deg", "muscle", "part"]].reset_index(drop=True)
        length = np.where(artefact, np.nan, df["length_m"].to_numpy(float))
        for quantity, value in (("length", length * 1000.0), ("length_rel0", length / l0),
                                ("moment_arm", df["moment_arm_m"].to_numpy(float) * 1000.0)):
            rows.append(base.assign(quantity=quantity, value=value))
    out = pd.concat(rows, ignore_index=True)
    return out[np.isfinite(out["value"])].reset_index(drop=True)


def _band(curves: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    g = curves.groupby(keys, sort=True)["value"]
    return g.agg(["min", "max", "mean"]).reset_index()


def opensim_corridors(folder: str | Path) -> pd.DataFrame:
    """Corridors from the published OpenSim models: one per model and one pooled over all four.

    The pooled corridor (source ``opensim_4models``) spans every element of every model
    (element-weighted mean, as ``corridors.csv`` of the source); the per-model ones
    (source ``opensim_<model>``) span the elements of that model's part.
    """
    curves = opensim_model_curves(folder)
    units = {"length": "mm", "length_rel0": "1", "moment_arm": "mm"}
    frames = []
    pooled = _band(curves, ["movement", "angle_deg", "part", "quantity"])
    pooled["source"] = "opensim_4models"
    pooled["citation"] = "; ".join(f"{k}: {v}" for k, v in OPENSIM_MODELS.items())
    pooled["caveat"] = ("pooled over the elements of four published models (element-weighted: DAS4 gives 15 "
                        "of 24); girdle fixed; lengths depend on the subject's size")
    frames.append(pooled)
    for model, citation in OPENSIM_MODELS.items():
        band = _band(curves[curves["model"] == model], ["movement", "angle_deg", "part", "quantity"])
        band["source"] = f"opensim_{model}"
        band["citation"] = citation
        band["caveat"] = OPENSIM_CAVEATS[model]
        frames.append(band)
    out = pd.concat(frames, ignore_index=True)
    out["line_id"] = ""
    out["aggregate"] = "each_line"
    out["units"] = out["quantity"].map(units)
    out["sign_convention"] = np.where(out["quantity"] == "moment_arm", SIGN_ELEVATOR, "n/a")
    out["role"] = "validation"
    return validate_corridors(out[list(CORRIDOR_COLUMNS)])


# --- Ackland 2010 (reverse arthroplasty) ---------------------------------------------------------

ACKLAND_CITATION = ("Ackland DC, Roshan-Zamir S, Richardson M, Pandy MG (2010) Moment arms of the shoulder "
                    "musculature after reverse total shoulder arthroplasty. J Bone Joint Surg Am 92(5):1221-1230")
_ACKLAND_MOVEMENT = {"abduction_coronal_plane": "abduction", "forward_flexion_sagittal_plane": "flexion"}
_ACKLAND_PART = {"anterior": "CL", "middle": "AC", "posterior": "SC"}


def ackland_corridors(tidy: pd.DataFrame, *, n_sd: float = 1.0) -> pd.DataFrame:
    """Ackland 2010 deltoid moment arms (mean +/- ``n_sd`` SD) as corridor rows.

    ``tidy`` has the columns of ``deltoid_literature_tidy.csv`` (``movement, angle_deg, part,
    quantity, value, units``; quantities ``moment_arm_mean`` and ``moment_arm_sd``).  The shoulders
    had a reverse total shoulder arthroplasty, so the rows carry a caveat: a loose band only.
    """
    ma = tidy[tidy["quantity"].isin(["moment_arm_mean", "moment_arm_sd"])
              & tidy["movement"].isin(list(_ACKLAND_MOVEMENT))]
    wide = ma.pivot_table(index=["movement", "angle_deg", "part"], columns="quantity", values="value",
                          aggfunc="first").reset_index()
    units = set(ma["units"])
    if units != {"mm"}:
        raise _err(f"moment-arm units {sorted(units)}, expected mm", None, "units")
    out = pd.DataFrame({
        "source": "ackland2010_rtsa", "citation": ACKLAND_CITATION,
        "movement": wide["movement"].map(_ACKLAND_MOVEMENT), "angle_deg": wide["angle_deg"].astype(float),
        "part": wide["part"].map(_ACKLAND_PART), "line_id": "", "quantity": "moment_arm",
        "aggregate": "each_line",
        "min": wide["moment_arm_mean"] - n_sd * wide["moment_arm_sd"],
        "max": wide["moment_arm_mean"] + n_sd * wide["moment_arm_sd"],
        "mean": wide["moment_arm_mean"], "units": "mm", "sign_convention": SIGN_ELEVATOR,
        "caveat": f"cadaver shoulders AFTER reverse total shoulder arthroplasty, not native anatomy: loose "
                  f"plausibility band (mean +/- {n_sd:g} SD)",
        "role": "validation"})
    out = out.sort_values(["movement", "part", "angle_deg"], kind="stable")
    return validate_corridors(out)


# --- everything together ---------------------------------------------------------------------

def builtin_references(reference_dir: str | Path = DEFAULT_REFERENCE_DIR) -> pd.DataFrame:
    """The vendored references: ``corridors/*.csv`` plus the OpenSim model corridors."""
    reference_dir = Path(reference_dir)
    frames = []
    if (reference_dir / "corridors").is_dir():
        frames.append(read_corridor_folder(reference_dir / "corridors"))
    if (reference_dir / "opensim").is_dir():
        frames.append(opensim_corridors(reference_dir / "opensim"))
    if not frames:
        raise _err("holds no corridors/ or opensim/ folder, expected the vendored references", reference_dir)
    return pd.concat(frames, ignore_index=True)


def load_references(*, reference_dir: str | Path | None = DEFAULT_REFERENCE_DIR,
                    user_dirs=()) -> pd.DataFrame:
    """Built-in references plus every corridor CSV dropped into ``user_dirs`` (missing folders skipped)."""
    frames = [] if reference_dir is None else [builtin_references(reference_dir)]
    for folder in user_dirs:
        if Path(folder).is_dir():
            frames.append(read_corridor_folder(folder))
    frames = [f for f in frames if not f.empty]     # an empty folder's frame has no numeric dtypes
    if not frames:
        return validate_corridors(pd.DataFrame(columns=list(REQUIRED_COLUMNS)))
    return pd.concat(frames, ignore_index=True)


#: The processed Seth 2019 EMG of the vendored references (``emg/``)
EMG_TABLE, EMG_ONSETS = "seth2019_emg_by_elevation.csv", "seth2019_emg_onsets.csv"


def emg_references(reference_dir: str | Path = DEFAULT_REFERENCE_DIR) -> list[pd.DataFrame | None]:
    """The EMG envelopes per elevation bin and the EMG onsets of ``reference_dir/emg`` (None: not there)."""
    folder = Path(reference_dir) / "emg"
    return [pd.read_csv(folder / name) if (folder / name).is_file() else None for name in (EMG_TABLE, EMG_ONSETS)]
