"""A user's own OpenSim results (``.sto``/``.mot``) as one more reference corridor for ``validate``.

A small mapping file (YAML, ``*.opensim.yaml`` in a references folder) says what an
OpenSim result file holds and how its columns map to the deltoid's parts::

    source: my_mobl_run                       # short id, shown in the report
    citation: "Saul et al. 2015, MoBL-ARMS 4.1, my own OpenSim 4.6 run"
    movement: abduction                       # abduction | flexion
    quantity: moment_arm                      # length | length_rel0 | moment_arm | force
    file: MuscleAnalysis_MomentArm_elv_angle.sto   # relative to the mapping file
    units: m                                  # of the values in the file (m, mm, cm, N, ...)
    sign: 1                                   # multiply by this (+1: + elevates the arm)
    angle: {file: motion.mot, column: elv_angle}   # angle of each row: a coordinate, by time
    columns: {DELT1: CL, DELT2: AC, DELT3: SC}     # OpenSim column -> part
    caveat: ""                                # optional

``angle.file`` may be left out when the angle column is in the result file
itself; the angle is read in degrees when that file says ``inDegrees=yes`` and
converted from radians otherwise.  Rows become corridors of the schema of
:mod:`msk_pipeline.validation.references`: per angle and part, the band
``min``-``max`` over the columns mapped to that part (``aggregate: each_line``),
``mean`` their mean; ``length_rel0`` divides each column by its value at the
angle nearest 0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from msk_pipeline.errors import MskError
from msk_pipeline.io.sto import read_sto
from msk_pipeline.validation.references import (
    CORRIDOR_COLUMNS,
    MOVEMENTS,
    QUANTITIES,
    SIGN_ELEVATOR,
    UNITS,
    validate_corridors,
)

MAPPING_GLOB = "*.opensim.yaml"
_KEYS = {"source", "citation", "movement", "quantity", "file", "units", "sign", "angle", "columns", "caveat"}


def _need(cfg: dict, key: str, path: Path):
    if key not in cfg or cfg[key] in (None, ""):
        raise MskError(f"missing key {key!r} (see msk_pipeline/validation/opensim_results.py)", file=str(path),
                       field=key)
    return cfg[key]


def read_mapping(path: str | Path) -> dict:
    """Read and check one mapping file."""
    path = Path(path)
    try:
        cfg = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MskError("file not found, expected an OpenSim results mapping (YAML)", file=str(path)) from None
    except yaml.YAMLError as exc:
        raise MskError(f"does not parse as YAML ({exc.__class__.__name__})", file=str(path)) from None
    if not isinstance(cfg, dict):
        raise MskError("expected a mapping of keys", file=str(path))
    unknown = sorted(set(cfg) - _KEYS)
    if unknown:
        raise MskError(f"unknown key(s) {unknown}; expected only {sorted(_KEYS)}", file=str(path), field=unknown[0])
    for key in ("source", "citation", "movement", "quantity", "file", "units", "angle", "columns"):
        _need(cfg, key, path)
    if cfg["movement"] not in MOVEMENTS:
        raise MskError(f"movement {cfg['movement']!r}, expected one of {list(MOVEMENTS)}", file=str(path),
                       field="movement")
    if cfg["quantity"] not in QUANTITIES or cfg["quantity"] in ("rest_length", "peak_force", "peak_force_angle"):
        raise MskError(f"quantity {cfg['quantity']!r}, expected length, length_rel0, moment_arm or force",
                       file=str(path), field="quantity")
    if cfg["units"] not in UNITS:
        raise MskError(f"units {cfg['units']!r}, expected one of {list(UNITS)}", file=str(path), field="units")
    if not isinstance(cfg["columns"], dict) or not cfg["columns"]:
        raise MskError("expected a mapping of OpenSim column -> part", file=str(path), field="columns")
    if not isinstance(cfg["angle"], dict) or "column" not in cfg["angle"]:
        raise MskError("expected {column: <coordinate>, file: <.mot> (optional)}", file=str(path), field="angle")
    sign = cfg.get("sign", 1)
    if sign not in (1, -1):
        raise MskError(f"sign {sign!r}, expected 1 or -1", file=str(path), field="sign")
    return cfg


def sto_corridors(mapping_path: str | Path) -> pd.DataFrame:
    """Corridor rows (schema of :mod:`.references`, canonical units) from one mapping file."""
    mapping_path = Path(mapping_path)
    cfg = read_mapping(mapping_path)
    base = mapping_path.parent
    result = read_sto(base / cfg["file"])
    angle_cfg = cfg["angle"]
    angle_table = read_sto(base / angle_cfg["file"]) if angle_cfg.get("file") else result
    col = angle_cfg["column"]
    if col not in angle_table.data.columns:
        raise MskError(f"no column {col!r} in {angle_cfg.get('file') or cfg['file']}", file=str(mapping_path),
                       field="angle.column")
    a_time = angle_table.data["time"].to_numpy(float)
    a_val = angle_table.data[col].to_numpy(float)
    if not angle_table.in_degrees:
        a_val = np.degrees(a_val)
    t = result.data["time"].to_numpy(float)
    if t.min() < a_time.min() - 1e-9 or t.max() > a_time.max() + 1e-9:
        raise MskError("the result's times fall outside the angle file's times", file=str(mapping_path),
                       field="angle.file")
    angle = np.round(np.interp(t, a_time, a_val), 6)
    missing = [c for c in cfg["columns"] if c not in result.data.columns]
    if missing:
        raise MskError(f"column(s) {missing} are not in {cfg['file']}", file=str(mapping_path), field="columns")
    factor = float(cfg.get("sign", 1))
    rows = []
    for column, part in cfg["columns"].items():
        v = result.data[column].to_numpy(float) * factor
        if cfg["quantity"] == "length_rel0":
            v = v / v[int(np.argmin(np.abs(angle)))]
        rows.append(pd.DataFrame({"angle_deg": angle, "part": str(part), "value": v}))
    long = pd.concat(rows, ignore_index=True)
    band = long.groupby(["angle_deg", "part"], sort=True)["value"].agg(["min", "max", "mean"]).reset_index()
    units = "1" if cfg["quantity"] == "length_rel0" else cfg["units"]
    out = band.assign(source=str(cfg["source"]), citation=str(cfg["citation"]), movement=cfg["movement"],
                      line_id="", quantity=cfg["quantity"], aggregate="each_line", units=units,
                      sign_convention=SIGN_ELEVATOR if cfg["quantity"] == "moment_arm" else "n/a",
                      caveat=str(cfg.get("caveat") or "a user's own OpenSim run"), role="validation")
    return validate_corridors(out[list(CORRIDOR_COLUMNS)], file=mapping_path)


def opensim_result_references(folders) -> pd.DataFrame:
    """Corridors of every ``*.opensim.yaml`` in ``folders`` (missing folders skipped); empty if none."""
    frames = [sto_corridors(p) for folder in folders if Path(folder).is_dir()
              for p in sorted(Path(folder).glob(MAPPING_GLOB))]
    if not frames:
        return pd.DataFrame(columns=list(CORRIDOR_COLUMNS))
    return pd.concat(frames, ignore_index=True)
