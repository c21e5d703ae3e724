"""Global sensitivity analysis with SALib: Sobol indices (Saltelli sampling) and Morris screening.

The problem is a box of ``D`` variables (``names``, ``bounds``); the model
outputs are a matrix ``Y`` (n_samples, n_outputs) whose columns are analysed
one by one.  Sobol: first-order ``S1`` and total ``ST`` indices with bootstrap
confidence intervals (Saltelli 2002; Sobol' 2007 total-effect estimator as
implemented in SALib); Morris: ``mu``, ``mu_star`` (mean |elementary effect|,
with its bootstrap interval) and ``sigma`` (Campolongo et al. 2007).

Seeds are passed on explicitly; SALib's Sobol analysis treats a zero seed as
"no seed", so :func:`salib_seed` never returns 0.

>>> problem = salib_problem(["a", "b"], [(0.0, 1.0), (0.0, 1.0)])
>>> X = sobol_design(problem, n=64, second_order=False, seed=1)
>>> X.shape
(256, 2)
>>> t = sobol_table(problem, X, (X[:, 0] + 0.01 * X[:, 1])[:, None], output_names=["y"],
...                 second_order=False, seed=1)
>>> t.set_index("parameter")["ST"].round(1).to_dict()
{'a': 1.0, 'b': 0.0}
"""

from __future__ import annotations

import warnings
import zlib
from collections.abc import Sequence

import numpy as np
import pandas as pd


def salib_problem(names: Sequence[str], bounds: Sequence[tuple[float, float]]) -> dict:
    return {"num_vars": len(names), "names": list(names), "bounds": [list(map(float, b)) for b in bounds]}


def salib_seed(seed: int, label: str) -> int:
    """A non-zero 31-bit seed derived from the study seed and a label."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(zlib.crc32(label.encode("utf-8")),))
    return int(ss.generate_state(1, dtype=np.uint32)[0] % (2**31 - 2)) + 1


def sobol_design(problem: dict, *, n: int, second_order: bool = True, seed: int = 1) -> np.ndarray:
    """Saltelli sample matrix: ``n (2D + 2)`` rows with ``second_order``, else ``n (D + 2)``."""
    from SALib.sample import sobol as sobol_sample

    return sobol_sample.sample(problem, n, calc_second_order=second_order, scramble=True, seed=seed)


def morris_design(problem: dict, *, trajectories: int, levels: int = 4, seed: int = 1) -> np.ndarray:
    """Morris trajectories: ``trajectories (D + 1)`` rows."""
    from SALib.sample import morris as morris_sample

    return morris_sample.sample(problem, trajectories, num_levels=levels, seed=seed)


def _constant(y: np.ndarray) -> bool:
    return bool(np.ptp(y) <= 1e-12 * max(1.0, float(np.abs(y).max())))


def sobol_table(problem: dict, X: np.ndarray, Y: np.ndarray, *, output_names: Sequence[str],
                second_order: bool = True, resamples: int = 100, conf_level: float = 0.95,
                seed: int = 1) -> pd.DataFrame:
    """S1, ST and their half-width confidence intervals per output and variable.

    An output that does not vary over the sample (an inactive line) has no indices
    (NaN) and ``varies`` false.  Columns: ``output_id, parameter, S1, S1_conf, ST,
    ST_conf, varies``.  See :func:`sobol_tables` for the second-order indices.
    """
    return sobol_tables(problem, X, Y, output_names=output_names, second_order=second_order,
                        resamples=resamples, conf_level=conf_level, seed=seed)[0]


def sobol_tables(problem: dict, X: np.ndarray, Y: np.ndarray, *, output_names: Sequence[str],
                 second_order: bool = True, resamples: int = 100, conf_level: float = 0.95,
                 seed: int = 1) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """(first-order and total table, second-order table or ``None``); see :func:`sobol_table`.

    The second-order table has ``output_id, parameter, parameter_2, S2, S2_conf`` per pair.
    """
    from SALib.analyze import sobol

    Y = np.asarray(Y, dtype=float)
    names = list(problem["names"])
    first, second = [], []
    for j, name in enumerate(output_names):
        y = Y[:, j]
        if not np.all(np.isfinite(y)):
            raise ValueError(f"output {name} has failed (non-finite) evaluations")
        varies = not _constant(y)
        s: dict = {}
        if varies:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                s = sobol.analyze(problem, y, calc_second_order=second_order, num_resamples=resamples,
                                  conf_level=conf_level, seed=seed, print_to_console=False)
        for i, pname in enumerate(names):
            rec = {"output_id": name, "parameter": pname}
            for k in ("S1", "S1_conf", "ST", "ST_conf"):
                rec[k] = float(s[k][i]) if varies else np.nan
            rec["varies"] = varies
            first.append(rec)
        if second_order:
            for a in range(len(names)):
                for b in range(a + 1, len(names)):
                    second.append({"output_id": name, "parameter": names[a], "parameter_2": names[b],
                                   "S2": float(s["S2"][a, b]) if varies else np.nan,
                                   "S2_conf": float(s["S2_conf"][a, b]) if varies else np.nan})
    return pd.DataFrame.from_records(first), (pd.DataFrame.from_records(second) if second_order else None)


def morris_table(problem: dict, X: np.ndarray, Y: np.ndarray, *, output_names: Sequence[str], levels: int = 4,
                 resamples: int = 100, conf_level: float = 0.95, seed: int = 1) -> pd.DataFrame:
    """Morris ``mu, mu_star, mu_star_conf, sigma`` per output and variable (units of the output).

    Columns: ``output_id, parameter, mu, mu_star, mu_star_conf, sigma, varies``.
    """
    from SALib.analyze import morris

    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    records = []
    for j, name in enumerate(output_names):
        y = Y[:, j]
        if not np.all(np.isfinite(y)):
            raise ValueError(f"output {name} has failed (non-finite) evaluations")
        varies = not _constant(y)
        if varies:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                s = morris.analyze(problem, X, y, num_resamples=resamples, conf_level=conf_level,
                                   num_levels=levels, seed=seed, print_to_console=False)
        for i, pname in enumerate(problem["names"]):
            rec = {"output_id": name, "parameter": pname}
            for k in ("mu", "mu_star", "mu_star_conf", "sigma"):
                rec[k] = float(s[k][i]) if varies else 0.0
            rec["varies"] = varies
            records.append(rec)
    return pd.DataFrame.from_records(records)
