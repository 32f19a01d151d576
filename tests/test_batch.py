"""simulation.batch.run_many: many runs on every core, the same numbers as one run at a time."""
import numpy as np
import pytest

from simulation import batch, binding, experiment

PAPER = "configs/paper.toml"
N_STEPS = 6000  # 6 s: the metrics window (5-10 s) is not empty


@pytest.fixture(scope="module")
def lib(c_build):
    return binding.load("f64")


@pytest.fixture(scope="module")
def options():
    return binding.sim_options_from_config(PAPER)


def _one_by_one(lib, controller, params, options_list):
    rows = [batch.table_metrics(lib.run(controller, o, N_STEPS, p)) for p, o in zip(params, options_list)]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


@pytest.mark.parametrize("controller", ["pid", "nnc"])
def test_run_many_equals_runs_one_at_a_time(lib, options, controller):
    kps = [6.0, 8.0, 10.0, 12.0, 14.0]
    params = [lib.params(controller, kp=kp) for kp in kps]
    opts = [{**options, "encoder_phase": batch.phases_from_seed(s)} for s in range(len(kps))]
    want = _one_by_one(lib, controller, params, opts)
    for workers in (1, 2, 3):
        got = batch.run_many(lib, controller, params, options, N_STEPS, seeds=range(len(kps)), workers=workers)
        assert set(got) == set(want)
        for k in want:
            assert np.array_equal(got[k], want[k]), (workers, k)
    assert len(set(got["e1_rms"])) == len(kps)  # the runs differ: each got its own params


def test_run_many_keeps_whole_logs(lib, options):
    out = batch.run_many(lib, "rac", None, [options, {**options, "encoder_phase": (0.5, 0.5)}], 100,
                         reduce=None, workers=2)
    assert out["q"].shape == (2, 100, 2) and out["adaptive"].shape == (2, 100, 4)
    assert np.array_equal(out["tau"][0], lib.run("rac", options, 100)["tau"])


def test_run_many_progress_counts_every_run(lib, options):
    seen = []
    batch.run_many(lib, "pid", None, options, 50, seeds=range(7), workers=2, progress=seen.append)
    assert sum(seen) == 7


def test_phases_from_seed_are_in_range_and_reproducible():
    a = batch.phases_from_seed(3)
    assert a == batch.phases_from_seed(3) != batch.phases_from_seed(4)
    assert all(0.0 <= x < 1.0 for x in a)


def test_run_many_errors_name_the_problem(lib, options):
    with pytest.raises(ValueError, match="one entry per run"):
        batch.run_many(lib, "pid", None, options, 10)
    with pytest.raises(ValueError, match="different lengths"):
        batch.run_many(lib, "pid", [None, None], options, 10, seeds=[1, 2, 3])
    with pytest.raises(ValueError, match="workers"):
        batch.run_many(lib, "pid", None, options, 10, seeds=[1], workers=0)
    bad = [options, {**options, "period": -1.0}, options]
    with pytest.raises(ValueError, match=r"run 1: run: options\['period'\]"):
        batch.run_many(lib, "pid", None, bad, 10, workers=2)


def test_table_metrics_are_the_experiments(lib, options):
    log = lib.run("rac", options, N_STEPS)
    m = experiment.metrics(log)
    m.pop("adaptive_peak")
    assert batch.table_metrics(log) == m
