"""Perturbed models built as arrays: the draws of a study without re-validating configs.

The config route (:class:`~msk_pipeline.sensitivity.parameters.Perturbation`, then
:func:`~msk_pipeline.model.build.build_model`) validates a perturbed subject per draw and
builds its model from it.  :class:`ArrayPerturbation` maps every target it knows to the
:class:`~msk_pipeline.core.model.ShoulderModel` arrays it changes and computes them with the
arithmetic of the build (the same operations on the same values, so the models are equal bit
for bit: tests/test_sensitivity_arrays.py):

======================================================  ==========================================
target (``subject.``...)                                model arrays
======================================================  ==========================================
``muscles.*.parts.*.lines.*.{origin,insertion,torus}_mm.k``  ``origin_g``, ``insertion_h``, ``torus_h``
                                                        (and a Step-II ``torus_radius`` they move)
``muscles.*.parts.*.lines.*.torus_radius_mm``           ``torus_radius`` (derived: scales Step II)
``muscles.*.parts.*.{f_max_n,pcsa_cm2}``                ``hill.f_max``, ``pcsa`` (shared by lines)
``muscles.*.parts.*.hill.<name>``                       ``hill.<field>`` of the part's lines
``segment.mass_kg``, ``segment.<layer>.<a_m,b_m,l_m,density_kg_m3>``  ``segment`` (Eqs. 5.33-5.36)
======================================================  ==========================================

Any other target (run options, frames, the bone ellipse, the origin offset, integers) is left to
the config route: the draw's values of those variables make the run (validated, cached), and
the mapped variables are applied to its model.

The ranges are validated once, when the study is planned (:meth:`ArrayPerturbation.build`): the
config route must accept the sample box's corners where all variables are at their lowest or
highest drawn value, and each variable alone at the other end.  The config's checks on mapped
values are bounds on each value (``gt``/``ge``/``le``, plausibility floors), which hold for every
value between two ends that pass; the cross-value checks (nested layers, cylinder mass, coordinate
span, a positive Step-II radius) are repeated on the arrays of every draw, which then goes the
config route (and gets its error) when one fails.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from msk_pipeline.config.load import Run
from msk_pipeline.config.subject import MASS_RANGE_KG, MAX_COORD_MM, MIN_SPAN_MM
from msk_pipeline.core.inertia import LAYER_NAMES, layer_values, segment_of_totals
from msk_pipeline.core.model import A_REST, HillParameters, Segment, ShoulderModel
from msk_pipeline.errors import MskError

MM = 1e-3
COORDS = ("origin_mm", "insertion_mm", "torus_mm")
#: subject Hill keys -> HillParameters fields (model.build._hill)
HILL = {"c_fast": "c_fast", "l_fib_m": "l_fib", "c_mvl": "c_mvl", "c_pe": "c_pe", "c_sh": "c_sh",
        "l_ofib_m": "l_ofib", "l_opt_m": "l_opt", "pe_max": "pe_max"}
LAYER_KEYS = ("a_m", "b_m", "l_m", "density_kg_m3")


def _slot(t: Any, lines: dict, parts: dict) -> tuple | None:
    """Where target ``t`` lands in the model's arrays (None: not mapped)."""
    p = t.path
    if t.root != "subject" or t.integer:
        return None
    if p == ("segment", "mass_kg"):
        return ("mass",)
    if len(p) == 3 and p[0] == "segment" and p[1] in LAYER_NAMES and p[2] in LAYER_KEYS:
        return ("layer", LAYER_NAMES.index(p[1]), LAYER_KEYS.index(p[2]))
    if len(p) < 5 or p[0] != "muscles" or p[2] != "parts" or (p[1], p[3]) not in parts:
        return None
    part, rest = parts[(p[1], p[3])], p[4:]
    if rest in (("f_max_n",), ("pcsa_cm2",)):
        return (rest[0], part)
    if len(rest) == 2 and rest[0] == "hill" and rest[1] in HILL:
        return ("hill", HILL[rest[1]], part)
    if len(rest) >= 3 and rest[0] == "lines" and (p[1], p[3], rest[1]) in lines:
        line = lines[(p[1], p[3], rest[1])]
        if rest[2:] == ("torus_radius_mm",):
            return ("radius", line)
        if len(rest) == 4 and rest[2] in COORDS and rest[3] in (0, 1, 2):
            return ("coord", COORDS.index(rest[2]), line, rest[3])
    return None


@dataclass(frozen=True)
class ArrayPerturbation:
    """The mapped variables of a perturbation, applied to model arrays (see the module)."""

    perturbation: Any                      # parameters.Perturbation (the config route of every variable)
    rest: Any                              # parameters.Perturbation of the variables not mapped
    unmapped: tuple[int, ...]
    slots: tuple[tuple[int, Any, tuple], ...]   # (variable, target, slot) of every mapped target

    @staticmethod
    def build(perturbation: Any, low: np.ndarray, high: np.ndarray) -> ArrayPerturbation | None:
        """The array route of ``perturbation`` for samples within [low, high] (None: config route only).

        None when the subject has no tables, no variable maps, or the config route refuses a corner
        of the range (every draw of the study is then validated on its own, as before).
        """
        from msk_pipeline.model.build import build_model
        from msk_pipeline.sensitivity.parameters import Perturbation

        base: Run = perturbation.base
        if not base.subject.has_tables:
            return None
        lines: dict[tuple[int, int, int], int] = {}
        parts: dict[tuple[int, int], int] = {}
        for m_i, muscle in enumerate(base.subject.muscles):
            for p_i, part in enumerate(muscle.parts):
                parts[(m_i, p_i)] = len(parts)
                for l_i, _ in enumerate(part.lines or []):
                    lines[(m_i, p_i, l_i)] = len(lines)
        slots: list[tuple[int, Any, tuple]] = []
        mapped = []
        for v, var in enumerate(perturbation.variables):
            found = [(t, _slot(t, lines, parts)) for t in var.targets]
            if all(s is not None for _, s in found):
                mapped.append(v)
                slots += [(v, t, s) for t, s in found if s is not None]
        if not mapped:
            return None
        low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        corners = [low, high]
        for v in mapped:
            for a, b in ((low, high), (high, low)):
                c = a.copy()
                c[v] = b[v]
                corners.append(c)
        try:
            for c in corners:
                todo = perturbation.assignments(c)
                build_model(perturbation._from_dumps(todo) if todo else base)
        except Exception:   # noqa: BLE001 - a range the config refuses somewhere: validate every draw
            return None
        unmapped = tuple(v for v in range(len(perturbation.variables)) if v not in mapped)
        rest = Perturbation(base, tuple(perturbation.variables[v] for v in unmapped))
        return ArrayPerturbation(perturbation, rest, unmapped, tuple(slots))

    def run_of(self, x: np.ndarray) -> Run:
        """The run of sample ``x``'s unmapped variables (config route; the base run when all are mapped)."""
        return self.rest(np.asarray(x, dtype=float)[list(self.unmapped)])

    def models(self, run: Run, model: ShoulderModel, X: np.ndarray) -> list[ShoulderModel | Exception]:
        """The models of rows ``X`` whose other variables made the subject of ``run`` (model ``model``).

        Entry ``b`` equals ``build_model(perturbation(X[b]))`` (or is the error a check raised).
        """
        subject = run.subject
        X = np.asarray(X, dtype=float)
        B = len(X)
        plist = subject.parts
        flat = [ln for p in plist for ln in p.lines or []]
        coords = np.array([[ln.origin_mm, ln.insertion_mm, ln.torus_mm] for ln in flat], dtype=float)  # (n, 3, 3)
        coords = np.broadcast_to(coords, (B, *coords.shape)).copy()
        radius_mm = np.array([np.nan if ln.torus_radius_mm is None else ln.torus_radius_mm for ln in flat])
        radius_mm = np.broadcast_to(radius_mm, (B, len(flat))).copy()
        part_vals = {"f_max_n": [p.f_max_n for p in plist], "pcsa_cm2": [p.pcsa_cm2 for p in plist],
                     **{f: [getattr(p.hill, k) for p in plist] for k, f in HILL.items()}}
        per_part = {k: np.broadcast_to(np.array(v, dtype=float), (B, len(plist))).copy() for k, v in part_vals.items()}
        seg = subject.segment
        layers = [getattr(seg, n) for n in LAYER_NAMES]
        layer_vals = np.array([[getattr(la, k) if getattr(la, k) is not None else np.nan for k in LAYER_KEYS]
                               for la in layers])
        layer_vals = np.broadcast_to(layer_vals, (B, *layer_vals.shape)).copy()
        mass = np.full(B, np.nan if seg.mass_kg is None else seg.mass_kg)
        base_cylinders = segment_of_totals(layer_values(*layers)[1])
        later: list[tuple[np.ndarray, tuple, np.ndarray]] = []      # derived targets: (rows, slot, pct)
        layers_moved = False
        for v, t, slot in self.slots:
            var = self.perturbation.variables[v]
            x = X[:, v]
            if var.mode == "absolute":
                val = x.copy()
            else:
                val = t.baseline * (1.0 + x / 100.0)
                if t.derived:
                    later.append((x != 0.0, slot, x))
                    continue
            kind = slot[0]
            if kind == "coord":
                coords[:, slot[2], slot[1], slot[3]] = val
            elif kind == "radius":
                radius_mm[:, slot[1]] = val
            elif kind in ("f_max_n", "pcsa_cm2"):
                per_part[kind][:, slot[1]] = val
            elif kind == "hill":
                per_part[slot[1]][:, slot[2]] = val
            elif kind == "layer":
                layer_vals[:, slot[1], slot[2]] = val
                layers_moved = True
            else:
                mass[:] = val
        # the build's arithmetic (model.build.model_from_tables / _assemble / _hill)
        offset = np.asarray(subject.origin_offset_mm) * MM
        origin_g = coords[:, :, 0] * MM + offset
        insertion_h, torus_h = coords[:, :, 1] * MM, coords[:, :, 2] * MM
        step2 = np.abs(torus_h[..., 2] - (origin_g @ A_REST + model.gh_h)[..., 2])
        radius = np.where(np.isnan(radius_mm), step2, radius_mm * MM)
        for rows, slot, pct in later:
            if slot[0] == "radius":      # derived_values: R [mm] * (1 + pct / 100), then back to m
                j = slot[1]
                radius[rows, j] = (step2[rows, j] * 1e3) * (1.0 + pct[rows] / 100.0) * MM
        idx = np.asarray(model.part_index)
        n_per_part = np.bincount(idx, minlength=len(plist)).astype(float)
        out: list[ShoulderModel | Exception] = []
        cylinders: dict[bytes, Segment] = {}          # by the layer values (rows of a design repeat them)
        for b in range(B):
            try:
                out.append(self._one(model, b, origin_g, insertion_h, torus_h, radius, coords, per_part, idx,
                                     n_per_part, layer_vals if layers_moved else None, mass, later,
                                     base_cylinders, cylinders))
            except Exception as exc:   # noqa: BLE001 - the row goes the config route, which names the error
                out.append(exc)
        return out

    @staticmethod
    def _one(model: ShoulderModel, b: int, origin_g, insertion_h, torus_h, radius, coords, per_part, idx,
             n_per_part, layer_vals, mass, later, base_cylinders: Segment,
             cache: dict[bytes, Segment]) -> ShoulderModel:
        span = np.abs(coords[b]).max()
        if not (MIN_SPAN_MM <= span <= MAX_COORD_MM) or np.any(radius[b] <= 0) or not np.all(np.isfinite(radius[b])):
            raise MskError("perturbed geometry out of the subject's checks")
        if layer_vals is None:
            cylinders = base_cylinders
        else:
            key = layer_vals[b].tobytes()
            if key not in cache:
                rows = [tuple(None if np.isnan(v) else float(v) for v in row) for row in layer_vals[b]]
                cache[key] = segment_of_totals(layer_values(*rows)[1])
            cylinders = cache[key]
        m = mass[b]
        for rows_, slot, pct in later:
            if slot[0] == "mass" and rows_[b]:     # derived_values: the cylinders' mass, scaled
                m = float(cylinders.mass) * (1.0 + pct[b] / 100.0)
        lo, hi = MASS_RANGE_KG
        if not lo <= cylinders.mass <= hi or not (np.isnan(m) or lo <= m <= hi):
            raise MskError("perturbed segment mass out of the subject's range")
        if np.isnan(m):
            segment = cylinders
        else:                               # model.build._segment_cached: a given mass scales the inertia
            segment = Segment(mass=float(m), inertia_cog=cylinders.inertia_cog * (float(m) / cylinders.mass))
        f_max = per_part["f_max_n"][b, idx] / n_per_part[idx]
        pcsa = per_part["pcsa_cm2"][b, idx] * 1e-4 / n_per_part[idx]
        hill = HillParameters(f_max=f_max, **{f: per_part[f][b, idx] for f in HILL.values()})
        return model.replace(origin_g=origin_g[b], insertion_h=insertion_h[b], torus_h=torus_h[b],
                             torus_radius=radius[b], pcsa=pcsa, hill=hill, segment=segment)
