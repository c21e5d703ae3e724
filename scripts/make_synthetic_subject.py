"""Write the synthetic right shoulder (raw segmentation meshes + ground truth) to data/raw/synthetic_shoulder/.

Usage: python scripts/make_synthetic_subject.py [--out DIR] [--seed N] [--subject configs/subjects/thesis_deltoid.yaml]

The geometry follows the thesis subject (default reading of
configs/subjects/thesis_deltoid.yaml); see msk_pipeline/mesh/synth.py.
Same seed, same bytes.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from msk_pipeline.config import load_subject
    from msk_pipeline.errors import MskError
    from msk_pipeline.mesh.synth import write_synthetic_subject

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "data" / "raw" / "synthetic_shoulder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--subject", type=Path, default=ROOT / "configs" / "subjects" / "thesis_deltoid.yaml")
    parser.add_argument("--raw-edge-mm", type=float, default=1.0, help="edge length of the raw meshes")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        files = write_synthetic_subject(args.out, load_subject(args.subject), seed=args.seed,
                                        raw_edge_mm=args.raw_edge_mm)
    except MskError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for f in files:
        print(f"wrote {f}")
    print(f"synthetic subject written in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
