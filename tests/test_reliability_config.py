"""Reliability of config reading (issue 17): hostile YAML, odd files and out-of-range parameters end
in one line naming the file and the field, exit 2, before anything is written."""

from __future__ import annotations

import os
import threading
import time

import pytest

from msk_pipeline.config.load import MAX_CONFIG_BYTES, MAX_YAML_NODES
from tests.reliability import assert_one_line_error, invoke, snapshot
from tests.test_cli import copy_subject, run_config, write_run

#: nine levels of nine-fold aliases under a known key: 9**9 values once expanded, ~400 bytes
BOMB = "name: x\nsubject: s.yaml\nmovement:\n  - &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
    f"  - &{k} [" + ", ".join([f"*{prev}"] * 9) + "]\n" for prev, k in zip("abcdefgh", "bcdefghi", strict=True))


def _refused(tmp_path, cfg, *words, args=("simulate",)):
    before = snapshot(tmp_path)
    line = assert_one_line_error(invoke(*args, cfg), *words)
    assert snapshot(tmp_path) == before          # nothing written anywhere, not even a run folder
    return line


# -- High 4: alias bomb ---------------------------------------------------------------------------
def test_an_alias_bomb_is_refused_quickly(tmp_path):
    assert len(BOMB) < 600
    cfg = write_run(tmp_path, text=BOMB)
    t0 = time.perf_counter()
    _refused(tmp_path, cfg, str(cfg), f"YAML holds more than {MAX_YAML_NODES} values once its aliases "
                                      "are expanded")
    assert time.perf_counter() - t0 < 5


def test_a_shared_structure_in_an_error_is_shown_briefly(tmp_path):
    """Below the node limit, but large when printed: the message stays one short line."""
    text = ("name: x\nsubject: s.yaml\nmovement: [&a [" + ", ".join(["xxxxxxxxxx"] * 50) + "], "
            + ", ".join(["*a"] * 50) + "]\n")
    cfg = write_run(tmp_path, text=text)
    line = _refused(tmp_path, cfg, "movement: expected a mapping of keys (got [[")
    assert len(line) < 400


# -- Medium 3: what the config argument is ----------------------------------------------------------
def test_dev_zero_is_refused(tmp_path):
    _refused(tmp_path, "/dev/zero", "/dev/zero: is not a regular file (a device, pipe or socket)")


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "run.yaml"
    os.mkfifo(fifo)
    done = []
    worker = threading.Thread(target=lambda: done.append(invoke("simulate", fifo)), daemon=True)
    worker.start()
    worker.join(20)
    if not done:        # unblock the reader before failing
        with open(fifo, "w") as fh:
            fh.write("x")
    assert done, "msk blocked reading a FIFO"
    assert_one_line_error(done[0], str(fifo), "is not a regular file")


def test_a_config_above_the_size_limit_is_refused_unread(tmp_path):
    cfg = tmp_path / "run.yaml"
    cfg.write_text("name: x\n" + "".join(f"k{i}: {i}\n" for i in range(MAX_CONFIG_BYTES // 8)))
    t0 = time.perf_counter()
    _refused(tmp_path, cfg, f"a config or subject file may have at most {MAX_CONFIG_BYTES} bytes")
    assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize("which", ["config", "subject", "output"])
def test_symlink_loops_are_refused(tmp_path, which):
    os.symlink("loop_b", tmp_path / "loop_a")
    os.symlink("loop_a", tmp_path / "loop_b")
    if which == "config":
        _refused(tmp_path, tmp_path / "loop_a", "loop_a", "is a loop of symbolic links")
    elif which == "subject":
        cfg = write_run(tmp_path, run_config(tmp_path, subject="loop_a"))
        _refused(tmp_path, cfg, str(cfg), "subject: subject 'loop_a' is a loop of symbolic links")
    else:
        cfg = write_run(tmp_path, run_config(tmp_path, output={"root": "loop_a/x"}))
        _refused(tmp_path, cfg, str(cfg), "output.root", "is a loop of symbolic links")


# -- YAML that would be read silently otherwise --------------------------------------------------
def test_merge_keys_are_refused_with_a_plain_message(tmp_path):
    text = "name: x\nsubject: s.yaml\nbase: &b {kind: abduction}\nmovement:\n  <<: *b\n"
    line = _refused(tmp_path, write_run(tmp_path, text=text), "line 5, column 3: YAML merge keys ('<<') are "
                                                               "not supported; write the keys out")
    assert "constructor" not in line


def test_sexagesimal_numbers_are_refused(tmp_path):
    cfg = run_config(tmp_path)
    text = write_run(tmp_path, cfg).read_text().replace("stop_deg: 90", "stop_deg: 1:30")
    _refused(tmp_path, write_run(tmp_path, text=text), "'1:30' is a YAML 1.1 sexagesimal number (read as "
                                                       "base 60); write a plain decimal number")


# -- Medium 5: too few frames for the moment-arm fit --------------------------------------------------
def test_fewer_frames_than_the_polynomial_needs_is_refused(tmp_path):
    cfg = write_run(tmp_path, movement={"kind": "abduction", "start_deg": 0, "stop_deg": 0.5, "step_deg": 1})
    _refused(tmp_path, cfg, str(cfg), "movement.step_deg: the movement has 1 frame(s) from start_deg to "
                                      "stop_deg; moment_arms.polynomial_order 4 needs at least 5")


def test_a_frame_count_beyond_the_memory_bound_is_refused(tmp_path):
    cfg = write_run(tmp_path, movement={"kind": "abduction", "start_deg": 0, "stop_deg": 100,
                                        "step_deg": 0.001})
    _refused(tmp_path, cfg, "movement.step_deg: 100001 frames x paths.arc_points 16 = 1600016 path points "
                            "per line, at most 160000")


# -- Medium 2 (config side) and Low: parameters far out of range ---------------------------------------
@pytest.mark.parametrize("section, words", [
    ({"dynamics": {"cost_exponent": 1e308}}, "dynamics.cost_exponent: must be at most 20 (got 1e+308): the "
                                             "cost (F/PCSA)^p overflows for larger exponents"),
    ({"movement": {"kind": "abduction", "duration_s": 1e308}},
     "movement.duration_s: Input should be less than or equal to 3600"),
])
def test_run_parameters_out_of_range_are_refused(tmp_path, section, words):
    _refused(tmp_path, write_run(tmp_path, run_config(tmp_path, **section)), words)


def _part(d):
    return d["muscles"][0]["parts"][0]


@pytest.mark.parametrize("change, words", [
    (lambda d: _part(d).update(f_max_n=1e308), "f_max_n: Input should be less than or equal to 50000"),
    (lambda d: _part(d).update(pcsa_cm2=1e308), "pcsa_cm2: Input should be less than or equal to 500"),
    (lambda d: d["segment"]["skin"].update(density_kg_m3=1e308),
     "segment.skin.density_kg_m3: not a plausible tissue density (expected 100-5000 kg/m3) (got 1e+308)"),
    (lambda d: [d["segment"][k].update(density_kg_m3=v) for k, v in
                (("skin", 0.94), ("soft_tissue", 1.0), ("bone", 1.9))],
     "density_kg_m3: not a plausible tissue density (expected 100-5000 kg/m3); was it given in g/cm3? "
     "Multiply by 1000 (got 0.94)"),
    (lambda d: d["segment"].update(mass_kg=3050),
     "segment: mass_kg is 3.05e+03 kg, expected 0.2-20 kg for an upper arm"),
])
def test_subject_parameters_out_of_range_are_refused(tmp_path, change, words):
    subject = copy_subject(tmp_path, mutate=change)
    cfg = write_run(tmp_path, run_config(tmp_path, subject=str(subject)))
    _refused(tmp_path, cfg, str(subject), words)


@pytest.mark.parametrize("change, words", [
    (lambda d: _part(d).update(f_max_n=1e-308), "f_max_n: not plausible for a muscle part (expected at least "
                                                "1 N)"),
    (lambda d: _part(d).update(pcsa_cm2=1e-308), "pcsa_cm2: not plausible for a muscle part (expected at "
                                                 "least 0.01 cm2)"),
])
def test_vanishing_muscle_parameters_are_refused(tmp_path, change, words):
    subject = copy_subject(tmp_path, mutate=change)
    _refused(tmp_path, write_run(tmp_path, run_config(tmp_path, subject=str(subject))), str(subject), words)


# -- Low: the Dask scheduler comes from the person running msk ----------------------------------------
def test_a_scheduler_in_a_config_is_refused(tmp_path):
    cfg = write_run(tmp_path, run_config(tmp_path, sensitivity={"execution": {"scheduler": "tcp://evil:8786"}}))
    _refused(tmp_path, cfg, "sensitivity.execution.scheduler: a Dask scheduler may not be named in a config",
             "MSK_DASK_SCHEDULER", args=("sensitivity",))


def test_the_scheduler_comes_from_the_environment(monkeypatch, tmp_path):
    import msk_pipeline.stages.sensitivity as stage
    from msk_pipeline.config.load import load_run_config

    seen = {}

    def fake_run_samples(*args, scheduler=None, **kw):
        seen["scheduler"] = scheduler
        raise KeyboardInterrupt        # stop here: only the address matters

    monkeypatch.setattr(stage, "run_samples", fake_run_samples)
    monkeypatch.setenv("MSK_DASK_SCHEDULER", "tcp://127.0.0.1:1")
    run = load_run_config(write_run(tmp_path))
    with pytest.raises(KeyboardInterrupt):
        stage.run_sensitivity(run, progress=False, plots=False)
    assert seen["scheduler"] == "tcp://127.0.0.1:1"
