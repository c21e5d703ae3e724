"""The ``sensitivity:`` section of a run config (thesis Section 9.4, Table 9.3).

Every input of a study is a set of *targets*: dotted paths into the run config
(``run.<path>``) or the subject file (``subject.<path>``).  ``*`` matches every
key or list element at that level, and a list element may also be named by its
``id`` (or ``name``), e.g. ``subject.muscles.*.parts.AC.pcsa_cm2``.  A target
that the subject leaves empty and the model derives (``segment.mass_kg``, the
``torus_radius_mm`` of a line) is perturbed about its derived value.

The defaults give the thesis study: the one-at-a-time (OAT) study of Table 9.3
(upper-arm mass, insertion z, the a and b of the upper-arm cylinders, torus z;
50 draws of +-0.1-5 %) for abduction and flexion, plus a global study (Sobol
indices with Saltelli sampling and Morris screening) over those four inputs
and F_max, L_opt, the acromial PCSA share, the torus radii, the cost exponent
and the movement duration.

>>> cfg = SensitivityConfig()
>>> [p.name for p in cfg.oat.parameters]
['mass', 'insertion_z', 'ellipse_ab', 'torus_z']
>>> cfg.oat.draws, cfg.oat.min_pct, cfg.oat.max_pct, cfg.summary
(50, 0.1, 5.0, 'peak')
>>> len(cfg.parameters), cfg.sobol.n
(10, 256)
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from msk_pipeline.config.base import Model

Movement = Literal["abduction", "flexion", "extension"]
DEFAULT_MOVEMENTS: tuple[Movement, ...] = ("abduction", "flexion")
_NAME = r"^[A-Za-z0-9_.-]+$"
_TARGET = r"^(run|subject)\.[^\s]+$"

_LINES = "subject.muscles.*.parts.*.lines.*"


class OatParameter(Model):
    """One input of the OAT study: its targets move by the drawn percentage."""

    name: str = Field(pattern=_NAME)
    targets: list[str] = Field(min_length=1, description="dotted paths, run.<path> or subject.<path>")
    coupling: Literal["common", "independent"] = Field(
        default="common",
        description="common: one drawn change for every target of a draw; independent: one per target")

    @field_validator("targets")
    @classmethod
    def _targets(cls, v):
        return _check_targets(v)


class GlobalParameter(Model):
    """One variable of the global study (Sobol, Morris): all its targets move together.

    Give either a relative range (``low_pct``/``high_pct``: every target is
    ``baseline * (1 + x / 100)``) or an absolute one (``low``/``high``: every
    target is set to ``x``).
    """

    name: str = Field(pattern=_NAME)
    targets: list[str] = Field(min_length=1)
    low_pct: float | None = Field(default=None, gt=-100, description="relative change [%]")
    high_pct: float | None = Field(default=None, description="relative change [%]")
    low: float | None = Field(default=None, description="absolute value, in the target's unit")
    high: float | None = None

    @field_validator("targets")
    @classmethod
    def _targets(cls, v):
        return _check_targets(v)

    @model_validator(mode="after")
    def _range(self):
        rel = (self.low_pct, self.high_pct)
        ab = (self.low, self.high)
        if any(x is not None for x in rel) == any(x is not None for x in ab):
            raise ValueError(f"parameter {self.name}: give low_pct/high_pct or low/high (exactly one pair)")
        lo, hi = rel if rel[0] is not None or rel[1] is not None else ab
        if lo is None or hi is None:
            raise ValueError(f"parameter {self.name}: both ends of the range are needed")
        if not hi > lo:
            raise ValueError(f"parameter {self.name}: high ({hi}) must be greater than low ({lo})")
        return self

    @property
    def mode(self) -> str:
        return "relative_pct" if self.low_pct is not None else "absolute"

    @property
    def bounds(self) -> tuple[float, float]:
        lo, hi = (self.low_pct, self.high_pct) if self.mode == "relative_pct" else (self.low, self.high)
        if lo is None or hi is None:                  # refused by the validator
            raise ValueError(f"parameter {self.name}: both ends of the range are needed")
        return (float(lo), float(hi))


def _check_targets(v: list[str]) -> list[str]:
    import re

    for t in v:
        if not re.match(_TARGET, t) or ".." in t or t.endswith("."):
            raise ValueError(f"target {t!r} must be a dotted path starting with 'run.' or 'subject.'")
    return v


def _thesis_oat() -> list[OatParameter]:
    return [
        OatParameter(name="mass", targets=["subject.segment.mass_kg"]),
        OatParameter(name="insertion_z", targets=[f"{_LINES}.insertion_mm.2"]),
        OatParameter(name="ellipse_ab", targets=["subject.segment.*.a_m", "subject.segment.*.b_m"]),
        OatParameter(name="torus_z", targets=[f"{_LINES}.torus_mm.2"]),
    ]


def _default_global() -> list[GlobalParameter]:
    return [
        GlobalParameter(name="mass", targets=["subject.segment.mass_kg"], low_pct=-5, high_pct=5),
        GlobalParameter(name="insertion_z", targets=[f"{_LINES}.insertion_mm.2"], low_pct=-5, high_pct=5),
        GlobalParameter(name="ellipse_ab", targets=["subject.segment.*.a_m", "subject.segment.*.b_m"],
                        low_pct=-5, high_pct=5),
        GlobalParameter(name="torus_z", targets=[f"{_LINES}.torus_mm.2"], low_pct=-5, high_pct=5),
        GlobalParameter(name="f_max", targets=["subject.muscles.*.parts.*.f_max_n"], low_pct=-20, high_pct=20),
        GlobalParameter(name="l_opt", targets=["subject.muscles.*.parts.*.hill.l_opt_m"],
                        low_pct=-10, high_pct=10),
        GlobalParameter(name="pcsa_share_AC", targets=["subject.muscles.*.parts.AC.pcsa_cm2"],
                        low_pct=-20, high_pct=20),
        GlobalParameter(name="torus_radius", targets=[f"{_LINES}.torus_radius_mm"], low_pct=-10, high_pct=10),
        GlobalParameter(name="cost_exponent", targets=["run.dynamics.cost_exponent"], low=2.0, high=4.0),
        GlobalParameter(name="duration", targets=["run.movement.duration_s"], low_pct=-50, high_pct=50),
    ]


class OatConfig(Model):
    """The thesis's one-at-a-time study (Section 9.4, Table 9.3)."""

    enabled: bool = True
    draws: int = Field(default=50, ge=1, le=100000, description="random values per input")
    min_pct: float = Field(default=0.1, ge=0, description="smallest |change| of an input [%]")
    max_pct: float = Field(default=5.0, gt=0, lt=100, description="largest |change| of an input [%]")
    sign: Literal["random", "positive", "negative"] = Field(
        default="random", description="sign of the change: random (+ or - with probability 1/2) or fixed")
    ns_threshold_pct: float = Field(
        default=0.01, ge=0, description="mean |change| of the output below this is NS [%]")
    min_force_n: float = Field(
        default=0.5, ge=0, description="a line whose baseline summary force is below this is NS [N]")
    parameters: list[OatParameter] = Field(default_factory=_thesis_oat, min_length=1)

    @model_validator(mode="after")
    def _check(self):
        if self.max_pct < self.min_pct:
            raise ValueError(f"max_pct ({self.max_pct}) must not be below min_pct ({self.min_pct})")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError("OAT parameter names must be unique")
        return self


class SobolConfig(Model):
    """Sobol indices (first order and total) from Saltelli sampling (SALib)."""

    enabled: bool = True
    n: int = Field(default=256, ge=2, le=1 << 20,
                   description="base sample size N (a power of 2); N (2D + 2) evaluations with "
                               "second_order, N (D + 2) without")
    second_order: bool = True
    resamples: int = Field(default=100, ge=10, description="bootstrap resamples for the intervals")
    conf_level: float = Field(default=0.95, gt=0, lt=1)

    @field_validator("n")
    @classmethod
    def _power_of_two(cls, v):
        if v & (v - 1):
            raise ValueError("must be a power of 2 for Saltelli sampling")
        return v


class MorrisConfig(Model):
    """Morris elementary-effects screening (SALib)."""

    enabled: bool = True
    trajectories: int = Field(default=20, ge=2, description="r: r (D + 1) evaluations")
    levels: int = Field(default=4, ge=2, description="grid levels p (even)")
    resamples: int = Field(default=100, ge=10)
    conf_level: float = Field(default=0.95, gt=0, lt=1)

    @field_validator("levels")
    @classmethod
    def _even(cls, v):
        if v % 2:
            raise ValueError("must be even")
        return v


#: Environment variable naming the Dask scheduler of ``msk sensitivity`` (like ``--scheduler``).
SCHEDULER_ENV = "MSK_DASK_SCHEDULER"


class ExecutionConfig(Model):
    """Where and how the evaluations run; never changes the results."""

    jobs: int | None = Field(default=None, description="local worker processes; null or -1: all cores, "
                                                       "1: serial in this process")
    scheduler: str | None = Field(default=None, description="refused: a config may not name a Dask scheduler "
                                  "(use `msk sensitivity --scheduler` or MSK_DASK_SCHEDULER)")
    chunk_size: int = Field(default=16, ge=1, le=100000,
                            description="evaluations per task and per file of the on-disk store")
    progress: bool = Field(default=True, description="tqdm progress bar on stderr")

    @field_validator("scheduler")
    @classmethod
    def _no_scheduler(cls, v):
        # the scheduler is sent pickled callables and its answers are unpickled: whoever controls
        # it runs code here, so the address must come from the person running msk, not from a file
        if v is not None:
            raise ValueError("a Dask scheduler may not be named in a config (a config from an untrusted "
                             "source could run code through it); pass `msk sensitivity --scheduler ADDRESS` "
                             f"or set {SCHEDULER_ENV}")
        return v

    @field_validator("jobs")
    @classmethod
    def _jobs(cls, v):
        if v is not None and (v == 0 or v < -1):
            raise ValueError("must be a positive number of workers, -1 or null")
        return v


class SensitivityConfig(Model):
    """``sensitivity:`` of a run config: the studies of ``msk sensitivity``."""

    movements: list[Movement] | None = Field(
        default_factory=lambda: list(DEFAULT_MOVEMENTS),
        description="movements studied (movement.kind replaced); null: the run's own movement")
    summary: Literal["peak", "mean"] = Field(
        default="peak", description="a line's force over the movement: its peak or its mean over frames")
    force: Literal["total", "active"] = Field(
        default="total", description="total line force (active + passive + damping, Eq. 8.2) or active only")
    seed: int | None = Field(default=None, ge=0, description="seed of all draws; null: the run's seed")
    oat: OatConfig = OatConfig()
    parameters: list[GlobalParameter] = Field(default_factory=_default_global, min_length=1,
                                              description="variables of the global (Sobol, Morris) study")
    sobol: SobolConfig = SobolConfig()
    morris: MorrisConfig = MorrisConfig()
    execution: ExecutionConfig = ExecutionConfig()

    @model_validator(mode="after")
    def _unique(self):
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError("global parameter names must be unique")
        if self.movements is not None:
            if not self.movements:
                raise ValueError("movements is empty; list at least one or use null for the run's own")
            if len(set(self.movements)) != len(self.movements):
                raise ValueError("movements must not repeat")
        return self
