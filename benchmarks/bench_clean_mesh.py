"""Benchmark: clean a raw segmentation-like mesh of about 1,000,000 faces (targets <= 60 s, <= 2 GB).

Prints ``BENCH clean_mesh_1M_s=<s> s`` and ``BENCH clean_mesh_1M_peak_mb=<MB> MB``.  The work runs in
a fresh subprocess so that the peak resident memory (``resource.getrusage``) is that of the
cleaning alone (plus the input mesh it needs).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, sys.argv[1])
from msk_pipeline.mesh.synth import large_raw_mesh
from msk_pipeline.mesh.repair import clean_mesh
raw = large_raw_mesh(int(sys.argv[2]), seed=0)
start = time.perf_counter()
clean, log = clean_mesh(raw, target_edge_mm=2.0, name="large_humerus")
elapsed = time.perf_counter() - start
peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"s": elapsed, "peak_mb": peak_kb / 1024.0, "faces_in": int(len(raw.faces)),
                  "faces_out": int(len(clean.faces)), "hausdorff_mm": log["hausdorff_mm"],
                  "volume_change": log["volume_change"]}))
"""


def main() -> int:
    n_faces = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    out = subprocess.run([sys.executable, "-c", CHILD, str(ROOT), str(n_faces)], check=True,
                         capture_output=True, text=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    print(f"# input {res['faces_in']} faces -> {res['faces_out']} faces, Hausdorff "
          f"{res['hausdorff_mm']:.3f} mm, volume change {100 * res['volume_change']:+.3f} %")
    bench("clean_mesh_1M_s", res["s"], "s")
    bench("clean_mesh_1M_peak_mb", res["peak_mb"], "MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
