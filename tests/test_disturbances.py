"""The simulator's measurement and timing disturbances (iwp_sim_options: encoder noise, computation
delay, sampling jitter, their seed; codegen/sim_abi.py): each one's effect is real and is what
iwp_runtime.h says, the draws are reproducible, 0 is today's loop to the bit, bad values are refused
by Python and C alike, and the sweep hands them to its runs with a per-run seed. One C call per batch."""
import ctypes

import numpy as np
import pytest

from codegen import sim_abi
from simulation import batch, binding, open_loop, sweep, sweep_spec, sweep_table

PAPER = "configs/paper.toml"


@pytest.fixture(scope="module")
def setup(c_build):
    lib = binding.load("f64")
    options = binding.sim_options_from_config(PAPER, ideal=False)
    return lib, options, binding.steps_from_config(PAPER)


def _metrics(setup, controller, changes):
    """table_metrics of one batch (one C call): run i with the options changed by changes[i]."""
    lib, options, n = setup
    return batch.run_many(lib, controller, None, [{**options, **c} for c in changes], n, workers=1)


def test_zero_disturbances_and_any_seed_are_todays_loop(setup):
    lib, options, n = setup
    today = lib.run("model_based", options, 2000)
    zero = lib.run("model_based", {**options, "pendulum_noise": 0.0, "wheel_noise": 0.0, "delay": 0.0,
                                   "jitter": 0.0, "seed": 2**64 - 1}, 2000)
    assert all(np.array_equal(today[k], zero[k]) for k in ("q", "dq", "tau", "y", "status"))


def test_encoder_noise_raises_e1_and_its_draws_follow_the_seed(setup):
    """Noise of 10 counts (std) on both encoders: e1 RMS up (measured 0.0044 -> 0.046 rad); the same
    seed gives the same rows, another seed others. (1 to 3 counts can lower it: a dither on the counts.)"""
    noisy = {"pendulum_noise": 10.0, "wheel_noise": 10.0}
    m = _metrics(setup, "model_based", [{}, {**noisy, "seed": 7}, {**noisy, "seed": 7}, {**noisy, "seed": 8}])
    e1 = m["e1_rms"]
    assert e1[1] > 5 * e1[0], e1
    assert e1[1] == e1[2] and e1[3] != e1[1]


def test_a_delay_of_one_period_is_tau_shifted_by_one_period(setup):
    """delay = 1: tau_k acts over period k + 1 (0 V over period 0): the open-loop replay of the
    logged tau shifted by one period gives the same trajectory, to the bit."""
    lib, options, n = setup
    run = lib.run("model_based", {**options, "delay": 1.0}, 3000)
    shifted = np.concatenate([[0.0], run["tau"][:-1]])
    replay = open_loop.replay(options["theta"], shifted, period=options["period"], x0=options["x0"],
                              gravity=options["gravity"], substeps=options["substeps"])
    assert np.array_equal(replay["q"], run["q"]) and np.array_equal(replay["dq"], run["dq"])
    today = lib.run("model_based", options, 3000)
    assert not np.array_equal(today["q"], run["q"])


def test_delay_and_jitter_move_the_loop_the_controller_keeps_its_tick(setup):
    """A half-period delay changes e1; a 0.45-period jitter raises it (measured 0.0044 -> 0.0057 rad:
    the controller differentiates with the nominal T), reproducibly; the log's t is the controller's
    tick t0 + k T whatever the sampling instant."""
    lib, options, n = setup
    m = _metrics(setup, "model_based", [{}, {"delay": 0.5}, {"jitter": 0.45, "seed": 1}, {"jitter": 0.45, "seed": 1}])
    e1 = m["e1_rms"]
    assert e1[1] != e1[0] and e1[2] > 1.15 * e1[0] and e1[2] == e1[3], e1
    run = lib.run("pid", {**options, "jitter": 0.45, "seed": 3}, 500)
    assert np.array_equal(run["t"], np.arange(500) * options["period"])


@pytest.mark.parametrize("change,message", [
    ({"delay": 1.5}, r"options\['delay'\]: expected a fraction of a period in \[0, 1\]"),
    ({"jitter": 0.5}, r"options\['jitter'\]: expected a fraction of a period in \[0, 0.5\)"),
    ({"delay": 0.6, "jitter": 0.25}, r"options\['delay'\], options\['jitter'\]: expected delay \+ 2 jitter <= 1"),
    ({"wheel_noise": -0.1}, r"options\['wheel_noise'\]: expected a finite number >= 0"),
    ({"seed": -1}, r"options\['seed'\]: expected an integer in \[0, 2\*\*64\)"),
    ({"seed": 2**64}, r"options\['seed'\]"),
    ({"seed": 1.0}, r"options\['seed'\]"),
])
def test_bad_disturbances_are_refused_by_name(setup, change, message):
    _, options, _ = setup
    with pytest.raises(ValueError, match=message):
        binding.make_sim_options({**options, **change})
    with pytest.raises(ValueError, match=message):  # a batch's column checks say the same
        binding.sim_options_array([options, {**options, **change}], 2)


def test_c_refuses_delay_plus_twice_jitter_above_one(setup):
    """The pair's rule is in IWP_SIM_OPTIONS_VALID too (the per-value rules: test_runtime's table test)."""
    lib, options, _ = setup
    opt = binding.make_sim_options(options)
    opt.delay, opt.jitter = 0.6, 0.25
    kind = lib.kind("pid")
    code = kind.run(ctypes.byref(opt), ctypes.byref(lib.default_params("pid")), 3, ctypes.byref(binding.SimLog()))
    assert code == binding.RUN_BAD_OPTIONS
    assert any("delay + 2.0" in c for c in sim_abi.options_conditions())


def test_sweep_inputs_reach_the_runs_with_a_seed_of_the_run_alone(c_build, repo, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(f'[sweep]\nbase = "{(repo / PAPER).as_posix()}"\nruns = 4\nseed = 3\nchunk = 2\n'
                    'controllers = ["pid"]\n\n[inputs.encoder]\npendulum_noise = { uniform = [0.0, 2.0] }\n'
                    '[inputs.timing]\ndelay = { uniform = [0.0, 0.5] }\njitter = { uniform = [0.0, 0.25] }\n')
    study = sweep_spec.load_sweep(path)
    lib = binding.load("f64")
    whole = sweep.jobs(study, lib, range(4))
    parts = sweep.jobs(study, lib, range(0, 2)) + sweep.jobs(study, lib, range(2, 4))
    assert [j["options"] for j in whole] == [j["options"] for j in parts]  # any chunking, any worker
    seeds = {j["run"]: j["options"]["seed"] for j in whole}
    assert len(set(seeds.values())) == 4 and all(seeds[j["run"]] == j["options"]["seed"] for j in whole)
    assert all(0 <= j["options"]["delay"] <= 0.5 and 0 <= j["options"]["jitter"] <= 0.25 for j in whole)
    assert len({j["options"]["pendulum_noise"] for j in whole}) == 4
    one, two = (sweep.run_sweep(study, tmp_path / f"w{w}", workers=w, progress=False, lib=lib, fmt="csv")
                for w in (1, 2))
    kinds = sweep_table.schema(study)
    rows = [sweep_table.read_table(p, kinds) for p in (one, two)]
    assert all(np.array_equal(rows[0][c], rows[1][c]) for c, _ in kinds)  # the same rows, to the bit
    assert len(set(rows[0]["e1_rms"])) == 4
    bad = tmp_path / "bad.toml"
    bad.write_text(path.read_text().replace("[0.0, 0.5]", "[0.0, 0.8]"))
    with pytest.raises(sweep_spec.SweepError, match=r"inputs\.timing: every draw must satisfy delay \+ 2 jitter <= 1"):
        sweep_spec.load_sweep(bad)
