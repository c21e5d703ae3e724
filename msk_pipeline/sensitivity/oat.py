"""The thesis's one-at-a-time (OAT) study (Section 9.4, Table 9.3).

Each input is changed on its own by ``draws`` random percentages whose
magnitude is uniform in ``[min_pct, max_pct]`` and whose sign is + or - with
probability 1/2 (thesis: "50 different random values in range of +-0.1-5 %").
The draws of an input come from its own seeded stream
(``SeedSequence(seed, spawn_key=(crc32(name),))``), so adding or reordering
inputs does not change the draws of the others, and both movements use the
same draws.  The output is the percentage change of each line's force summary
(peak, or mean over frames), summarised over the draws by the mean and SD of
its magnitude (Table 9.3 lists only positive means) and of its signed value.

>>> X, rows = oat_design([("mass", 1), ("insertion_z", 1)], draws=3, min_pct=0.1, max_pct=5, seed=0)
>>> X.shape, rows.tolist()
((7, 2), [-1, 0, 0, 0, 1, 1, 1])
>>> bool(np.all(X[0] == 0)) and bool(np.all(X[1:4, 1] == 0)) and bool(np.all(X[4:, 0] == 0))
True
>>> bool(np.all((np.abs(X[1:4, 0]) >= 0.1) & (np.abs(X[1:4, 0]) <= 5)))
True
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np
import pandas as pd


def draw_changes(name: str, *, draws: int, n_targets: int = 1, min_pct: float = 0.1, max_pct: float = 5.0,
                 sign: str = "random", seed: int = 0) -> np.ndarray:
    """Relative changes in % (draws, n_targets) of one input: |change| ~ U[min, max], sign +-1."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(zlib.crc32(name.encode("utf-8")),))
    rng = np.random.default_rng(ss)
    mag = rng.uniform(min_pct, max_pct, size=(draws, n_targets))
    sgn = rng.choice(np.array([-1.0, 1.0]), size=(draws, n_targets))
    if sign == "positive":
        sgn = np.ones_like(sgn)
    elif sign == "negative":
        sgn = -np.ones_like(sgn)
    return mag * sgn


def oat_design(inputs: Sequence[tuple[str, int]], *, draws: int, min_pct: float, max_pct: float,
               sign: str = "random", seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Sample matrix of an OAT study and the input of each row (-1 = the baseline row 0).

    ``inputs`` are (name, number of variables): 1 for an input whose targets move by one
    common change, the number of targets for ``coupling: independent``.  Columns follow
    the inputs' variables in order; a row changes only the variables of its input.
    """
    n_vars = sum(k for _, k in inputs)
    rows = [np.zeros((1, n_vars))]
    which = [-1]
    col = 0
    for i, (name, k) in enumerate(inputs):
        block = np.zeros((draws, n_vars))
        block[:, col:col + k] = draw_changes(name, draws=draws, n_targets=k, min_pct=min_pct,
                                             max_pct=max_pct, sign=sign, seed=seed)
        rows.append(block)
        which += [i] * draws
        col += k
    return np.concatenate(rows), np.asarray(which, dtype=int)


def percent_change(y: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """``100 (y - y0) / y0`` with NaN where the baseline is zero."""
    y0 = np.asarray(y0, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(y0 != 0, 100.0 * (np.asarray(y, dtype=float) - y0) / np.where(y0 != 0, y0, 1.0), np.nan)


def oat_table(y: np.ndarray, rows: np.ndarray, *, input_names: Sequence[str], output_names: Sequence[str],
              output_kinds: Sequence[str], ns_threshold_pct: float = 0.01, min_force_n: float = 0.5) -> pd.DataFrame:
    """Summary of an OAT study: one row per output and input.

    ``y`` (n_samples, n_outputs) holds one force summary per output (NaN = failed
    evaluation), ``rows`` the input of each sample (-1 for the baseline).  Columns:
    ``output_id, output_kind, parameter, base_n, mean_pct, sd_pct`` (mean and SD of
    |change|), ``mean_signed_pct, sd_signed_pct, max_abs_pct, n_draws, n_failed,
    significant``.  NS (``significant`` false): a baseline below ``min_force_n``
    (an inactive line, whose percentage change says nothing) or a mean |change|
    below ``ns_threshold_pct`` (thesis: "changes in thousandth of percent").
    SDs are sample SDs (ddof = 1).

    >>> y = np.array([[10.0], [11.0], [9.0], [10.0], [10.0]])
    >>> t = oat_table(y, np.array([-1, 0, 0, 1, 1]), input_names=["a", "b"], output_names=["L1"],
    ...               output_kinds=["line"])
    >>> t[["parameter", "mean_pct", "mean_signed_pct", "significant"]].values.tolist()
    [['a', 10.0, 0.0, True], ['b', 0.0, 0.0, False]]
    """
    y = np.asarray(y, dtype=float)
    base = y[rows == -1]
    if base.shape[0] != 1 or not np.all(np.isfinite(base)):
        raise ValueError("the OAT study needs exactly one successful baseline evaluation (row -1)")
    y0 = base[0]
    records = []
    for j, (name, kind) in enumerate(zip(output_names, output_kinds, strict=True)):
        for i, pname in enumerate(input_names):
            yi = y[rows == i, j]
            ok = np.isfinite(yi)
            pct = percent_change(yi[ok], y0[j])
            n_ok = int(ok.sum())
            active = bool(y0[j] >= min_force_n)
            if n_ok and np.all(np.isfinite(pct)):
                mag = np.abs(pct)
                stats = (mag.mean(), _sd(mag), pct.mean(), _sd(pct), mag.max())
            else:
                stats = (np.nan,) * 5
            significant = bool(active and np.isfinite(stats[0]) and stats[0] >= ns_threshold_pct)
            records.append({"output_id": name, "output_kind": kind, "parameter": pname, "base_n": y0[j],
                            "mean_pct": stats[0], "sd_pct": stats[1], "mean_signed_pct": stats[2],
                            "sd_signed_pct": stats[3], "max_abs_pct": stats[4], "n_draws": n_ok,
                            "n_failed": int((~ok).sum()), "significant": significant})
    return pd.DataFrame.from_records(records)


def _sd(v: np.ndarray) -> float:
    return float(np.std(v, ddof=1)) if v.size > 1 else 0.0
