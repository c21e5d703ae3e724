"""Vendor the small reference tables into msk_pipeline/resources/reference/ from ../shared/reference/.

Run from the repository root::

    .venv/bin/python scripts/vendor_references.py [--shared ../shared] [--out msk_pipeline/resources/reference]

What it writes (all deterministic; rerunning gives the same bytes):

* ``opensim/``: exact copies of the OpenSim per-model curve CSVs, ``corridors.csv`` and
  ``muscle_parameters.csv``, with the source PROVENANCE.md and the sha256 of each copy;
* ``corridors/ackland2010_rtsa.csv``: Ackland 2010 moment arms in the corridor schema;
* ``emg/seth2019_emg_by_elevation.csv`` and ``emg/seth2019_emg_onsets.csv``: envelopes and
  onsets processed here from the RAW Seth 2019 channels with msk_pipeline.validation.emg
  (the raw EMG itself is not vendored); HT elevation from the TRC markers;
* ``corridors/seth2019_rmr_force.csv``: a part-force band from the RMR-solver activations of the
  same trials times the thoracoscapular model's F0 (a model estimate, flagged as such).

``corridors/thesis_tables.csv`` (Tables 9.1-9.2 and Section 8.6 numbers) is typed in by hand
and not touched here.
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from msk_pipeline.io.atomic import atomic_write_text, write_csv
from msk_pipeline.validation import emg as E
from msk_pipeline.validation.references import CORRIDOR_COLUMNS, ackland_corridors, validate_corridors

OPENSIM_FILES = ("MoBL_ARMS_41.csv", "Wu_shoulder_via_points.csv", "TSM_Seth2019_subject.csv", "DAS4_v4.csv",
                 "corridors.csv", "muscle_parameters.csv")
TRIALS = ("ABD01", "ABD02", "ABD03", "ABD21", "FLX01", "FLX02", "FLX03", "FLX21")
RMR_COLUMNS = {"CL": "rmr_act_DeltoideusClavicle_A", "AC": "rmr_act_DeltoideusScapula_M",
               "SC": "rmr_act_DeltoideusScapula_P"}
TSM_MUSCLE = {"CL": "DeltoideusClavicle_A", "AC": "DeltoideusScapula_M", "SC": "DeltoideusScapula_P"}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def vendor_opensim(src: Path, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in OPENSIM_FILES:
        shutil.copyfile(src / name, out / name)
        written.append(out / name)
    text = (src / "PROVENANCE.md").read_text()
    text += ("\n\n## Vendored into msk-pipeline\n\nCopied unchanged from `../shared/reference/opensim/` by "
             "`scripts/vendor_references.py`; `msk_pipeline.validation.references.opensim_corridors` turns them "
             "into corridor rows (mm) at load time.  sha256 of the copies:\n\n")
    text += "".join(f"- `{p.name}`: `{sha256(p)}`\n" for p in written)
    atomic_write_text(out / "PROVENANCE.md", text)
    return written + [out / "PROVENANCE.md"]


def vendor_ackland(src: Path, out: Path) -> Path:
    tidy = pd.read_csv(src / "deltoid_literature_tidy.csv")
    path = out / "ackland2010_rtsa.csv"
    write_csv(path, ackland_corridors(tidy), float_format="%.4f")
    return path


def process_seth(emg_dir: Path, mocap_dir: Path):
    """Per-frame envelopes and elevation of every trial, plus trial info."""
    derived = pd.read_csv(emg_dir / "seth2019_derived_100Hz.csv")
    info = derived.groupby("trial", sort=True)[["movement", "load_kg"]].first().reset_index()
    info["movement"] = info["movement"].replace({"forward_flexion": "flexion"})
    frames, extra = {}, {}
    for trial in TRIALS:
        raw = pd.read_csv(emg_dir / f"seth2019_emg_raw_{trial}.csv")
        t, markers = E.read_trc(mocap_dir / f"seth2019_{trial}.trc")
        frames[trial] = E.process_trial(raw, markers, t, emg_fs_hz=1000.0)
        d = derived[derived["trial"] == trial].set_index("time_s")
        act = {f"rmr_activation_{p}": np.interp(t, d.index.to_numpy(float), d[c].to_numpy(float))
               for p, c in RMR_COLUMNS.items()}
        extra[trial] = pd.DataFrame(act)
    return frames, extra, info


def emg_table(frames, extra, info) -> pd.DataFrame:
    table = E.emg_by_elevation(frames, trial_info=info, width_deg=5.0, extra=extra)
    # keep only the activation of the row's own part
    table["rmr_activation"] = [row[f"rmr_activation_{row['part']}"] for _, row in table.iterrows()]
    return table.drop(columns=[c for c in table.columns if c.startswith("rmr_activation_")])


def rmr_force_corridor(table: pd.DataFrame, tsm_params: pd.DataFrame) -> pd.DataFrame:
    f0 = tsm_params.set_index("muscle")["max_isometric_force"]
    sel = table[np.isclose(table["load_kg"], 0.0)].copy()
    sel["force"] = sel["rmr_activation"] * sel["part"].map(lambda p: float(f0[TSM_MUSCLE[p]]))
    g = sel.groupby(["movement", "ht_elevation_bin_deg", "part"], sort=True)["force"]
    band = g.agg(["min", "max", "mean"]).reset_index().rename(columns={"ht_elevation_bin_deg": "angle_deg"})
    band = band[band["angle_deg"] <= 150]
    out = pd.DataFrame({
        "source": "seth2019_rmr_tsm", "citation": E.SETH_2019_CITATION + "; RMR activations: Belli I et al. "
        "(2023) PLoS ONE 18(11):e0295003", "movement": band["movement"], "angle_deg": band["angle_deg"],
        "part": band["part"], "line_id": "", "quantity": "force", "aggregate": "part_sum",
        "min": band["min"], "max": band["max"], "mean": band["mean"], "units": "N", "sign_convention": "n/a",
        "caveat": "MODEL ESTIMATE: RMR-solver activation x F0 of the thoracoscapular model (no force-length "
                  "scaling), angle = humerothoracic elevation of 3 unloaded trials; 'flexion' trials are partly "
                  "scapular-plane elevation", "role": "validation"})
    return validate_corridors(out[list(CORRIDOR_COLUMNS)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", type=Path, default=REPO.parent / "shared")
    ap.add_argument("--out", type=Path, default=REPO / "msk_pipeline" / "resources" / "reference")
    args = ap.parse_args(argv)
    ref = args.shared / "reference"
    if not ref.is_dir():
        print(f"{ref}: not found, expected ../shared/reference beside the repository", file=sys.stderr)
        return 2
    out = args.out
    written = vendor_opensim(ref / "opensim", out / "opensim")
    (out / "corridors").mkdir(parents=True, exist_ok=True)
    written.append(vendor_ackland(ref / "literature_deltoid", out / "corridors"))
    frames, extra, info = process_seth(ref / "emg_deltoid_seth2019", ref / "mocap_upper_limb")
    table = emg_table(frames, extra, info)
    (out / "emg").mkdir(parents=True, exist_ok=True)
    write_csv(out / "emg" / "seth2019_emg_by_elevation.csv", table, float_format="%.5f")
    onsets = E.trial_onsets(frames).merge(info, on="trial")
    write_csv(out / "emg" / "seth2019_emg_onsets.csv", onsets, float_format="%.4f")
    tsm = pd.read_csv(ref / "tsm_deltoid_geometry" / "tsm_deltoid_muscle_params.csv")
    write_csv(out / "corridors" / "seth2019_rmr_force.csv", rmr_force_corridor(table, tsm), float_format="%.4f")
    written += [out / "emg" / "seth2019_emg_by_elevation.csv", out / "emg" / "seth2019_emg_onsets.csv",
                out / "corridors" / "seth2019_rmr_force.csv"]
    for p in written:
        print(f"{p.relative_to(out)}\t{p.stat().st_size}\t{sha256(p)[:16]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
