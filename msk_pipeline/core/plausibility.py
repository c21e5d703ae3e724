"""Plausibility of the muscle forces along a movement: jumps between frames, and their causes.

A line force may jump between two frames for two known reasons (docs/interpretation.md,
"Force jumps"):

* ``prime_mover_crossing``: a prime mover crosses its torus plane within two frames of the
  jump; its moment arm about the movement axis passes through the geometric zero there, and
  the force sharing shifts to the other lines;
* ``saturated``: the reserve torques are active at one of the two frames (the lines that
  help are at their capacity), or some line is at its capacity; the optimum of
  Eq. 8.1 is then bang-bang (a helping line sits at its capacity, a line whose moment arm
  has just changed sign drops to zero).

Any other jump is ``unexplained``.  Pure functions of arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

#: A force changing by more than this between two frames is a jump [N per degree].
JUMP_N_PER_DEG = 30.0
#: A jump within this many frames of a prime mover's crossing is put down to the crossing: the
#: moment arm passes its geometric zero with a slope of up to 20 mm/deg there (docs/interpretation.md).
CROSSING_FRAMES = 2


def force_jumps(angles_deg: np.ndarray, forces_n: np.ndarray, line_ids: Sequence[str], *, needs_reserve: np.ndarray,
                crossings: dict[str, list[float]], prime_movers: set[str], at_capacity: np.ndarray | None = None,
                threshold_n_per_deg: float = JUMP_N_PER_DEG) -> list[dict]:
    """Every jump of a line force above ``threshold_n_per_deg`` with its cause.

    ``angles_deg`` (F,), ``forces_n`` (F, n), ``needs_reserve`` (F,) bool; ``crossings``
    maps a line to its torus-plane crossing angles; ``at_capacity`` (F, n) bool marks the lines
    whose contractile force is at its upper bound.  Returns dicts with ``line_id``,
    ``from_angle_deg``, ``to_angle_deg``, ``jump_n_per_deg``, ``cause`` and ``detail``.

    >>> import numpy as np
    >>> a = np.array([0.0, 1.0, 2.0]); f = np.array([[0.0], [1.0], [80.0]])
    >>> [j["cause"] for j in force_jumps(a, f, ["L1"], needs_reserve=np.zeros(3, bool),
    ...                                   crossings={"L1": [1.5]}, prime_movers={"L1"})]
    ['prime_mover_crossing']
    """
    angles = np.asarray(angles_deg, dtype=float)
    forces = np.asarray(forces_n, dtype=float)
    if angles.size < 2:
        return []
    step = np.abs(np.diff(angles))
    rate = np.abs(np.diff(forces, axis=0)) / np.where(step > 0, step, 1.0)[:, None]
    reserve = np.asarray(needs_reserve, dtype=bool)
    full = np.zeros(forces.shape, dtype=bool) if at_capacity is None else np.asarray(at_capacity, dtype=bool)
    movers = [(lid, a) for lid in sorted(prime_movers) for a in crossings.get(lid, [])]
    out = []
    for i, j in zip(*np.nonzero(rate > threshold_n_per_deg), strict=True):
        lo, hi = sorted((angles[i], angles[i + 1]))
        reach = CROSSING_FRAMES * step[i]
        near = [f"{lid} at {a:.1f} deg" for lid, a in movers if lo - reach <= a <= hi + reach]
        if near:
            cause, detail = "prime_mover_crossing", "crossing of " + ", ".join(near)
        elif reserve[i] or reserve[i + 1]:
            cause, detail = "saturated", "reserve torques active: the helping lines are at capacity"
        elif full[i].any() or full[i + 1].any():
            at = sorted({str(line_ids[int(k)]) for k in np.flatnonzero(full[i] | full[i + 1])})
            cause, detail = "saturated", "at capacity: " + ", ".join(at)
        else:
            cause, detail = "unexplained", ""
        out.append({"line_id": str(line_ids[j]), "from_angle_deg": float(angles[i]),
                    "to_angle_deg": float(angles[i + 1]), "jump_n_per_deg": float(rate[i, j]),
                    "cause": cause, "detail": detail})
    return out


def plausibility_warnings(table: pd.DataFrame) -> list[str]:
    """One line per kind (and cause) of the rows of plausibility.csv, naming lines and angles."""
    lines = []
    table = table.assign(cause=table["cause"].astype(object).where(table["cause"].notna(), "").astype(str))
    for (kind, cause), rows in table.groupby(["kind", "cause"], sort=True):
        if kind == "force_jump":
            where = ", ".join(f"{r.line_id} {r.first_angle_deg:g}-{r.last_angle_deg:g}" for r in rows.itertuples())
            why = {"prime_mover_crossing": "next to a prime mover's torus-plane crossing",
                   "saturated": "where lines are at their capacity (static optimisation is bang-bang there)"}.get(
                       cause, "with no known cause")
            lines.append(f"{len(rows)} force jump(s) above {JUMP_N_PER_DEG:g} N/deg {why}: {where} deg")
        else:
            lines.extend(str(m) for m in rows["message"])
    return lines
