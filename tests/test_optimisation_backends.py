"""The interior point's two implementations (numpy and the compiled numba kernel, issue 16).

Each backend is checked on its own (the solution satisfies the KKT conditions frame by frame,
reserves where the muscles cannot carry the moment), and the two against each other byte for
byte: every array of ``simulate_model`` on the thesis movements and the bundled test model,
random problems (many lines, the movement axis, frames that need reserves, lines and frames
with no capacity, frames that stall and take the lighter-reserve path), per-frame exponents
(some of which the kernel does not take: solved by the numpy code in both) and a batched
sensitivity chunk.  The compiled kernel is the default wherever numba imports, so the artefacts
must not depend on whether it is installed (docs/interpretation.md, "Compiled interior point by
default").
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.config.load import load_run_config
from msk_pipeline.core import optimisation
from msk_pipeline.core.optimisation import static_optimisation
from msk_pipeline.model import build_model, simulate_model
from msk_pipeline.sensitivity.batch import simulate_forces_batch
from msk_pipeline.testing.models import two_line_model

ROOT = Path(__file__).resolve().parents[1]
NO_NUMBA = "the compiled interior point needs numba (extra 'fast')"


def _use(monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    if name == "numba":
        pytest.importorskip("numba", reason=NO_NUMBA)
    monkeypatch.setenv(optimisation.NUMBA_ENV, "1" if name == "numba" else "0")
    optimisation._compiled_kernel.cache_clear()
    assert optimisation.backend() == name


@pytest.fixture(params=["numpy", "numba"])
def backend(request, monkeypatch):
    _use(monkeypatch, request.param)
    yield request.param
    monkeypatch.undo()
    optimisation._compiled_kernel.cache_clear()


def _both(monkeypatch, solve):
    """``solve()`` with the numpy path and with the numba kernel."""
    out = []
    for name in ("numpy", "numba"):
        _use(monkeypatch, name)
        out.append(solve())
    monkeypatch.undo()
    optimisation._compiled_kernel.cache_clear()
    return out


def _arrays(obj, prefix: str = "") -> dict[str, bytes]:
    """Every array (and table) reachable through the dataclass fields of ``obj``, as bytes."""
    out: dict[str, bytes] = {}
    if isinstance(obj, np.ndarray):
        out[prefix] = obj.dtype.str.encode() + str(obj.shape).encode() + np.ascontiguousarray(obj).tobytes()
    elif isinstance(obj, pd.DataFrame):
        out[prefix] = obj.to_csv().encode()
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            out.update(_arrays(getattr(obj, f.name), f"{prefix}.{f.name}"))
    return out


def _assert_identical(a, b, label: str = "") -> None:
    x, y = _arrays(a), _arrays(b)
    assert x.keys() == y.keys() and len(x) > 5, label
    differ = sorted(k for k in x if x[k] != y[k])
    assert not differ, (label, differ)


def _random(F=40, n=12, seed=3, m_scale=4.0, dead=0.1):
    rng = np.random.default_rng(seed)
    arms = rng.normal(scale=0.02, size=(F, n, 3))
    required = rng.normal(size=(F, 3)) * np.geomspace(0.05, 1.0, F)[:, None] * m_scale   # feasible to not
    cap = rng.uniform(50.0, 400.0, size=(F, n))
    cap[rng.random((F, n)) < dead] = 0.0                      # some lines carry nothing
    return arms, required, cap, rng.uniform(1e-4, 4e-4, size=n)


@pytest.mark.parametrize("p", [2.0, 2.5, 3.0, 4.0])
def test_kkt_and_reserves_on_every_frame(backend, p):
    arms, required, cap, pcsa = _random(m_scale=20.0, seed=int(p * 10), dead=0.0)
    res = static_optimisation(arms, required, cap, pcsa, cost_exponent=p)
    assert res.converged.all()
    assert 0 < res.needs_reserve.sum() < len(res.needs_reserve)          # both kinds of frame
    assert np.all((res.active_n >= 0) & (res.active_n <= cap * (1 + 1e-12)))
    assert np.all(res.residual_nm <= 1e-8 * (1 + np.abs(required)))
    assert np.all(res.kkt_stationarity <= 1e-6) and np.all(res.kkt_complementarity <= 1e-6)
    assert np.all(res.reserve_nm[~res.needs_reserve] == 0.0)             # polished to hard constraints


def test_backends_give_identical_bytes_on_random_frames(monkeypatch):
    arms, required, cap, pcsa = _random(F=60, m_scale=30.0)
    cap[7] = 0.0                                                        # a frame with no line: all reserve
    p = np.repeat([2.0, 2.5, 3.0, 1.7, 4.0], 12)                         # one exponent per frame (1.7: numpy in both)
    for enforce, axis in (("all", None), ("movement_axis", [0.3, 0.1, 0.95])):
        a, b = _both(monkeypatch, lambda e=enforce, ax=axis: static_optimisation(
            arms, required, cap, pcsa, cost_exponent=p, enforce=e, axis=ax))
        assert a.needs_reserve.any() and (a.iterations > 0).all()
        _assert_identical(a, b, enforce)
    many = _random(F=30, n=80, m_scale=20.0)                 # n > 50: dual Newton first, the rest to the kernel
    a, b = _both(monkeypatch, lambda: static_optimisation(*many))
    _assert_identical(a, b, "80 lines")


def test_backends_give_identical_bytes_on_stalled_frames(monkeypatch):
    """Frames that do not converge within ``max_iter`` take the lighter-reserve path and the
    dual-Newton finish (``stuck`` in :func:`static_optimisation`); some stay unconverged."""
    arms, required, cap, pcsa = _random(F=50, m_scale=30.0, seed=5)
    a, b = _both(monkeypatch, lambda: static_optimisation(arms, required, cap, pcsa, max_iter=19))
    rescued = a.converged & (a.iterations > 19)                     # converged after the first interior point
    assert not a.converged.all() and rescued.any()
    _assert_identical(a, b, "stalled")


@pytest.mark.parametrize("config", ["thesis_abduction.yaml", "thesis_flexion.yaml", "thesis_abduction_axis.yaml"])
def test_backends_give_identical_simulations_of_the_thesis_movements(monkeypatch, config):
    run = load_run_config(ROOT / "configs" / config)
    for label, model in (("thesis", build_model(run)), ("two_line_model(12)", two_line_model(12, seed=1))):
        a, b = _both(monkeypatch, lambda m=model: simulate_model(run, m, with_points=False))
        _assert_identical(a, b, f"{config} {label}")


def test_backends_give_identical_batched_sensitivity_chunks(monkeypatch):
    run = load_run_config(ROOT / "configs" / "thesis_abduction.yaml")
    model = build_model(run)
    runs = [run.with_config(run.config.set_params(**{"movement.duration_s": d, "dynamics.cost_exponent": p}))
            for d, p in ((2.0, 3.0), (1.0, 2.2), (0.7, 4.0), (0.5, 3.0))]
    models = [model, model.replace(pcsa=model.pcsa * 0.5), model.replace(pcsa=model.pcsa * 1.3),
              model.replace(pcsa=model.pcsa * 0.3)]
    a, b = _both(monkeypatch, lambda: simulate_forces_batch(runs[0], models, runs))
    assert a.needs_reserve.any()
    _assert_identical(a, b, "batch")
    same = [run] * 3                                                # one exponent (3): the kernel's whole batch
    a, b = _both(monkeypatch, lambda: simulate_forces_batch(run, models[:3], same))
    _assert_identical(a, b, "batch p=3")
