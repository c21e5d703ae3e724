"""Execution backends, the chunked store, failures and resume."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.config.sensitivity import SensitivityConfig
from msk_pipeline.errors import MskError
from msk_pipeline.sensitivity.execution import run_samples
from msk_pipeline.stages.sensitivity import STORE, run_sensitivity
from tests.test_sensitivity_toy import make_run, toy_failing, toy_simulate

SMALL = {"movements": ["abduction", "flexion"],
         "oat": {"draws": 3, "parameters": [
             {"name": "mass", "targets": ["subject.segment.mass_kg"]},
             {"name": "insertion_z", "targets": ["subject.muscles.*.parts.*.lines.*.insertion_mm.2"],
              "coupling": "independent"}]},
         "parameters": [
             {"name": "mass", "targets": ["subject.segment.mass_kg"], "low_pct": -5, "high_pct": 5},
             {"name": "cost_exponent", "targets": ["run.dynamics.cost_exponent"], "low": 2.0, "high": 4.0}],
         "sobol": {"n": 8, "second_order": True, "resamples": 10},
         "morris": {"trajectories": 3},
         "execution": {"chunk_size": 5}}

TABLES = ["sensitivity_oat.csv", "sensitivity_sobol.csv", "sensitivity_sobol_s2.csv", "sensitivity_morris.csv",
          "sensitivity_failures.csv"]


class Counter:
    """A picklable function that counts its calls in a file per process (for resume tests)."""

    def __init__(self, fail_at=None, crash_at=None):
        self.calls = []
        self.fail_at, self.crash_at = fail_at, crash_at

    def __call__(self, x):
        i = int(x[0])
        if i == self.crash_at:
            raise KeyboardInterrupt   # not an evaluation failure: stops the whole run
        self.calls.append(i)
        if i == self.fail_at:
            raise ValueError(f"bad sample {i}")
        return np.array([x[0] ** 2, x[1]])


def _X(n):
    return np.stack([np.arange(n, dtype=float), np.linspace(0, 1, n)], axis=1)


def _bytes(run):
    files = sorted(p for p in run.folder.iterdir() if p.suffix in (".csv", ".png"))
    assert {n for n in TABLES} <= {p.name for p in files}
    return {p.name: p.read_bytes() for p in files}


def _study(tmp_path, name, plots=False, **kw):
    run = make_run(tmp_path, name=name)
    run_sensitivity(run, evaluator=toy_simulate, config=SensitivityConfig.model_validate(SMALL),
                    progress=False, plots=plots, **kw)
    return _bytes(run)


def test_serial_and_two_local_processes_give_identical_bytes(tmp_path):
    serial = _study(tmp_path, "serial", jobs=1)
    two = _study(tmp_path, "two", jobs=2)
    assert serial == two
    oat = pd.read_csv(pd.io.common.BytesIO(serial["sensitivity_oat.csv"]))
    # independent coupling: one input, 3 draws of 12 independent changes
    assert set(oat["parameter"]) == {"mass", "insertion_z"} and len(oat) == 2 * 12 * 2


def test_dask_local_cluster_gives_identical_bytes(tmp_path):
    distributed = pytest.importorskip("distributed")
    serial = _study(tmp_path, "serial", jobs=1)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            via_client = _study(tmp_path, "dask_client", scheduler=client)
        via_address = _study(tmp_path, "dask_address", scheduler=cluster.scheduler_address)
    assert serial == via_client == via_address


def test_failed_evaluations_are_kept_with_their_values_and_others_survive(tmp_path):
    fn = Counter(fail_at=7)
    res = run_samples(fn, _X(12), output_shape=(2,), store=tmp_path / "s", jobs=1, chunk_size=4,
                      progress=False)
    assert res.n_failed == 1 and res.failures[0].index == 7
    assert res.failures[0].values.tolist() == _X(12)[7].tolist()
    assert "ValueError: bad sample 7" in res.failures[0].message
    ok = ~res.failed
    np.testing.assert_array_equal(res.y[ok, 0], _X(12)[ok, 0] ** 2)
    assert np.isnan(res.y[7]).all()
    # a rerun evaluates only the chunk with the failure again
    again = Counter()
    res2 = run_samples(again, _X(12), output_shape=(2,), store=tmp_path / "s", jobs=1, chunk_size=4,
                       progress=False)
    assert again.calls == [4, 5, 6, 7] and res2.n_failed == 0 and res2.n_resumed == 8


def test_an_interrupted_run_resumes_from_the_store(tmp_path):
    store = tmp_path / "s"
    with pytest.raises(KeyboardInterrupt):
        run_samples(Counter(crash_at=9), _X(20), output_shape=(2,), store=store, jobs=1, chunk_size=4,
                    progress=False)
    assert len(list(store.glob("chunk_*.npz"))) == 2          # samples 0-7 were written
    fn = Counter()
    res = run_samples(fn, _X(20), output_shape=(2,), store=store, jobs=1, chunk_size=4, progress=False)
    assert fn.calls == list(range(8, 20)) and res.n_resumed == 8
    np.testing.assert_array_equal(res.y[:, 0], np.arange(20.0) ** 2)
    # another key (or resume=False) starts again
    fn = Counter()
    run_samples(fn, _X(20), output_shape=(2,), store=store, key="other", jobs=1, chunk_size=4, progress=False)
    assert fn.calls == list(range(20))


def test_stage_with_failures_writes_what_it_can_and_raises(tmp_path):
    run = make_run(tmp_path, name="fail")
    # seed 6: the OAT mass draws are -0.26, +4.84 and +1.33 %; the toy fails above +2 %
    cfg = SensitivityConfig.model_validate({**SMALL, "movements": None, "seed": 6})
    with pytest.raises(MskError) as err:
        run_sensitivity(run, jobs=1, evaluator=toy_failing, config=cfg, progress=False, plots=False)
    msg = str(err.value)
    assert "sensitivity_failures.csv" in msg and "mass=" in msg and "\n" not in msg
    failures = pd.read_csv(run.folder / "sensitivity_failures.csv")
    assert len(failures) > 0 and failures["error"].str.contains("toy failure").all()
    # every failure has a mass above +2 %, and it is reported with its value
    masses = failures["values"].str.extract(r"mass=([-0-9.e]+)")[0].astype(float)
    assert (masses > 2.0).all()
    oat = pd.read_csv(run.folder / "sensitivity_oat.csv")     # the OAT study drops the failed draws
    mass_rows = oat[oat["parameter"] == "mass"]
    assert (mass_rows["n_failed"] == 1).all() and (mass_rows["n_draws"] == 2).all()
    assert (oat[oat["parameter"] == "insertion_z"]["n_failed"] == 0).all()
    assert any((run.folder / STORE).rglob("chunk_*.npz"))


def _pid(x):
    import os

    return np.array([float(os.getpid())])


def test_two_jobs_run_in_other_processes():
    import os

    res = run_samples(_pid, np.zeros((6, 1)), output_shape=(1,), jobs=2, chunk_size=1, progress=False)
    pids = set(res.y[:, 0].astype(int))
    assert os.getpid() not in pids and 1 <= len(pids) <= 2


def _zeros(x):
    return np.zeros((2, 2, 15))


def test_parent_memory_stays_flat_as_samples_grow(tmp_path):
    import tracemalloc

    peaks = {}
    for n in (2000, 20000):
        tracemalloc.start()
        res = run_samples(_zeros, np.zeros((n, 1)), output_shape=(2, 2, 15), store=tmp_path / f"s{n}",
                          jobs=1, chunk_size=500, progress=False)
        peaks[n] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert res.y.shape == (n, 2, 2, 15) and float(np.abs(res.y).max()) == 0.0
    # the outputs of 20000 samples take 9.6 MB; the parent's peak does not grow with them
    assert peaks[20000] < 3e6 and peaks[20000] < 3 * peaks[2000] + 1e6
