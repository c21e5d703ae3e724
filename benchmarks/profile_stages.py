"""Where the time of clean-mesh and validate goes: cProfile of both stages on a fresh run (``make profile``).

For each run config (default: the bundled ``configs/abduction.yaml`` and, when ../shared is there,
``configs/bodyparts3d_abduction.yaml``) the configs are copied into a temporary folder mirroring
the repository (the bundled raw meshes linked in, ../shared mesh paths made absolute) and the
stages of ``msk run`` are run in this process in their order (clean-mesh without its worker
processes); clean-mesh and validate run under cProfile.  Prints each stage's wall time and, per
profiled stage, the top lines by cumulative and by own time; keeps the ``.prof`` files in ``--out``
(default ``reports/profile``) for snakeviz or pstats.  Not a benchmark: the profiler slows the
Python-heavy parts.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import tempfile
import time
from pathlib import Path

sys.path[:0] = [str(Path(__file__).resolve().parent), str(Path(__file__).resolve().parents[1])]

from _common import ROOT, SHARED, copy_configs

PROFILED = ("clean-mesh", "validate")


def _mirror(base: Path) -> None:
    """configs/ (mesh paths into ../shared made absolute) and data/raw (linked) under ``base``."""
    copy_configs(base / "configs")
    (base / "data").mkdir()
    (base / "data" / "raw").symlink_to(ROOT / "data" / "raw", target_is_directory=True)


def _top(profile: cProfile.Profile, sort: str, n: int) -> str:
    out = io.StringIO()
    stats = pstats.Stats(profile, stream=out).strip_dirs().sort_stats(sort)
    stats.print_stats(n)
    text = out.getvalue()
    return text[text.index("   ncalls"):] if "   ncalls" in text else text


def profile_run(config: Path, out_dir: Path, top: int) -> None:
    from msk_pipeline.config.load import load_run_config
    from msk_pipeline.mesh import jobs
    from msk_pipeline.pipeline import STAGES, has_meshes, run_stage

    jobs.MAX_WORKERS = 1          # clean the meshes in this process, where the profiler sees the work
    run = load_run_config(config)
    print(f"## {config.name} (subject {run.subject.name})", flush=True)
    for stage in STAGES:
        if not stage.in_run or stage.name == "sensitivity" or (stage.needs_meshes and not has_meshes(run)):
            continue
        profile = cProfile.Profile() if stage.name in PROFILED else None
        t0 = time.perf_counter()
        if profile is not None:
            profile.enable()
        run_stage(run, stage)
        if profile is not None:
            profile.disable()
        print(f"# {stage.name}: {time.perf_counter() - t0:.2f} s" + (" (under cProfile)" if profile else ""),
              flush=True)
        if profile is not None:
            profile.dump_stats(out_dir / f"{run.config.name}_{stage.name}.prof")
            for sort in ("cumulative", "tottime"):
                print(f"### {stage.name}, top {top} by {sort}\n{_top(profile, sort, top)}", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="*", help="run configs under configs/ (names)")
    parser.add_argument("--top", type=int, default=25)
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "profile")
    args = parser.parse_args()
    names = args.configs or ["abduction.yaml", *(["bodyparts3d_abduction.yaml"] if SHARED.is_dir() else [])]
    if not SHARED.is_dir() and not args.configs:
        print(f"# {SHARED} absent: BodyParts3D not profiled")
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        _mirror(base)
        for name in names:
            profile_run(base / "configs" / Path(name).name, args.out, args.top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
