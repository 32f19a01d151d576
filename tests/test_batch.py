"""simulation.batch.run_many: many runs on every core, the same numbers as one run at a time."""
import numpy as np
import pytest

from simulation import batch, binding, experiment, sim_options

PAPER = "configs/paper.toml"
N_STEPS = 6000  # 6 s: the metrics window (5-10 s) is not empty


@pytest.fixture(scope="module")
def lib(c_build):
    return binding.load("f64")


@pytest.fixture(scope="module")
def options():
    return binding.sim_options_from_config(PAPER)


def _one_by_one(lib, controller, params, options_list, n_steps=N_STEPS):
    rows = [batch.table_metrics(lib.run(controller, o, n_steps, p)) for p, o in zip(params, options_list)]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def _assert_rows_equal(got, want, what):
    assert list(got) == list(want), what
    for k in want:
        assert got[k].dtype == want[k].dtype, (what, k)
        assert np.array_equal(got[k], want[k], equal_nan=got[k].dtype.kind == "f"), (what, k)


@pytest.mark.parametrize("controller", binding.CONTROLLERS)
def test_run_many_equals_runs_one_at_a_time(lib, options, controller):
    kps = [6.0, 8.0, 10.0, 12.0, 14.0]
    params = [lib.params(controller, kp=kp) for kp in kps]
    opts = [{**options, "encoder_phase": batch.phases_from_seed(s)} for s in range(len(kps))]
    want = _one_by_one(lib, controller, params, opts)
    for workers in (1, 2, 3):
        got = batch.run_many(lib, controller, params, options, N_STEPS, seeds=range(len(kps)), workers=workers)
        _assert_rows_equal(got, want, workers)
    assert len(set(got["e1_rms"])) == len(kps)  # the runs differ: each got its own params


def test_run_many_rows_equal_single_runs_off_the_common_path(lib, options):
    """Ideal measurements, a run that leaves the doubles (a wheel speed whose acceleration
    overflows), a window that is empty (4 s) or cut short (t0 = 3 s), faults (a wheel faster than
    the encoder check allows), f32."""
    cases = [{**options, "ideal_measurement": True}, {**options, "x0": (np.pi, 0.0, 0.0, 1.7e308)},
             {**options, "t0": 3.0}, {**options, "x0": (np.pi, 0.0, 0.0, 3000.0)}]
    params = [lib.params("pid", kp=kp) for kp in (6.0, 8.0, 10.0, 12.0)]
    for n_steps in (N_STEPS, 4000, 0):
        want = _one_by_one(lib, "pid", params, cases, n_steps) if n_steps else None
        got = batch.run_many(lib, "pid", params, cases, n_steps, workers=2)
        if want is not None:
            _assert_rows_equal(got, want, n_steps)
    full = batch.run_many(lib, "pid", params, cases, N_STEPS, workers=1)
    assert not full["finite"][1] and full["finite"][0] and full["faults"][3] > 0 and full["faults"][0] == 0
    f32 = binding.load("f32")
    _assert_rows_equal(batch.run_many(f32, "rac", None, cases[:1] * 3, N_STEPS, workers=2),
                       _one_by_one(f32, "rac", [None] * 3, cases[:1] * 3), "f32")


def test_run_many_keeps_whole_logs(lib, options):
    cases = [options, {**options, "encoder_phase": (0.5, 0.5)}, {**options, "ideal_measurement": True}]
    out = batch.run_many(lib, "rac", None, cases, 100, reduce=None, workers=2)
    assert out["q"].shape == (3, 100, 2) and out["adaptive"].shape == (3, 100, 4)
    for i, o in enumerate(cases):
        one = lib.run("rac", o, 100)
        for k, v in one.items():
            assert np.array_equal(out[k][i], v), (i, k)
    pid = batch.run_many(lib, "pid", None, cases, 50, reduce=None, workers=1)
    assert np.array_equal(pid["adaptive"][2], lib.run("pid", cases[2], 50)["adaptive"])


def test_run_many_calls_any_other_reduce_per_run(lib, options):
    cases = [{**options, "encoder_phase": (p, 0.0)} for p in (0.0, 0.25, 0.5, 0.75, 0.9)]
    out = batch.run_many(lib, "model_based", None, cases, 200, workers=2,
                         reduce=lambda log: {"last_tau": log["tau"][-1], "tau": log["tau"]})
    for i, o in enumerate(cases):
        one = lib.run("model_based", o, 200)
        assert out["last_tau"][i] == one["tau"][-1] and np.array_equal(out["tau"][i], one["tau"])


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
    with pytest.raises(ValueError, match="n_steps: expected an integer >= 0"):
        batch.run_many(lib, "pid", None, options, -1, seeds=[1])


@pytest.mark.parametrize("change, words", [
    ({"theta": (0.377, 0.005, 0.0119, 2.356)}, r"run 2: run: options\['theta'\]: expected 5 finite numbers"),
    ({"theta": (0.001, 0.005, 0.0119, 2.356, 0.00754)}, r"run 2: run: options\['theta'\], options\['gravity'\]: .*theta1 > theta5"),
    ({"gravity": float("nan")}, r"run 2: run: options\['gravity'\]: expected a finite number"),
    ({"gravity": "9.81"}, r"run 2: run: options\['gravity'\]: expected a finite number, got '9.81'"),
    ({"substeps": 0}, r"run 2: run: options\['substeps'\]: expected an integer >= 1"),
    ({"substeps": True}, r"run 2: run: options\['substeps'\]"),
    ({"wheel_counts": 0.5}, r"run 2: run: options\['wheel_counts'\]: expected a finite number >= 1"),
    ({"encoder_phase": (0.0, 1.0)}, r"run 2: run: options\['encoder_phase'\]\[1\]: expected a number in \[0, 1\)"),
    ({"ideal_measurement": 2}, r"run 2: run: options\['ideal_measurement'\]: expected a bool"),
    ({"speed": 1.0}, r"run 2: run: unknown option\(s\) 'speed'"),
    ({"period": 0.002}, r"run 2: run: params.period = 0.001 s but options\['period'\] = 0.002 s"),
])
def test_batch_errors_name_the_run_and_the_option(lib, options, change, words):
    """The batch is checked once, column by column; a bad run is named with lib.run's message for it."""
    cases = [options, {**options, "encoder_phase": (0.5, 0.5)}, {**options, **change}, options]
    with pytest.raises(ValueError, match="^run_many: " + words):
        batch.run_many(lib, "pid", None, cases, 10, workers=2)
    with pytest.raises(ValueError) as single:
        lib.run("pid", cases[2], 10)
    with pytest.raises(ValueError) as many:
        batch.run_many(lib, "pid", None, cases, 10, workers=1)
    assert str(many.value) == f"run_many: run 2: {single.value}"


def test_batch_errors_name_the_run_and_the_parameter(lib, options):
    params = [lib.default_params("rac"), lib.params("rac", kp=-1.0), lib.params("rac", gamma=float("nan"))]
    with pytest.raises(ValueError, match=r"^run_many: run 1: run: iwp_rac_f64 params rejected: kp = -1 must be > 0"):
        batch.run_many(lib, "rac", params, options, 10)
    with pytest.raises(ValueError, match=r"^run_many: run 0: run: the params are iwp_rac_f32_params, of precision f32"):
        batch.run_many(lib, "rac", [binding.load("f32").default_params("rac")], options, 10)
    with pytest.raises(TypeError, match=r"^run 1: params: expected iwp_rac_f64_params"):
        batch.run_many(lib, "rac", [params[0], lib.default_params("pid")], options, 10)
    with pytest.raises(ValueError, match=r"^run_many: run: iwp_rac_f64 params rejected: kp = -1"):
        batch.run_many(lib, "rac", params[1], options, 10, seeds=[0, 1])  # one params for every run
    with pytest.raises(ValueError, match=r"^run_many: run 1: run: params.period = 0.002 s"):
        batch.run_many(lib, "rac", [params[0], lib.params("rac", period=0.002)], options, 10)


def test_one_options_dict_is_checked_once(lib, options):
    with pytest.raises(ValueError, match=r"^run_many: run: options\['period'\]: expected a positive"):
        batch.run_many(lib, "pid", None, {**options, "period": 0.0}, 10, seeds=range(3))


def test_table_metrics_are_the_experiments(lib, options):
    log = lib.run("rac", options, N_STEPS)
    m = experiment.metrics(log)
    m.pop("adaptive_peak")
    assert batch.table_metrics(log) == m


def test_batch_options_are_make_sim_options_run_by_run(options):
    """The column checks give every run the bytes make_sim_options gives it, for the values a
    caller may mix: ints, numpy scalars, 0/1 for the flag, counts left out or NaN when ideal."""
    cases = [options, {**options, "gravity": 10, "x0": np.array([3.0, 0.0, 0.1, -0.1]), "t0": np.float32(0.5)},
             {**options, "ideal_measurement": 1.0, "pendulum_counts": float("nan"), "substeps": np.int64(3)},
             {k: v for k, v in options.items() if k not in ("pendulum_counts", "wheel_counts", "encoder_phase")}
             | {"ideal_measurement": True}, {**options, "encoder_phase": [0.999, 0.0], "wheel_counts": 1}]
    got = binding.sim_options_array(cases, len(cases))
    assert sim_options._options_fast(cases) is not None  # the column checks, not the per-run fallback
    for i, o in enumerate(cases):
        assert got[i].tobytes() == bytes(binding.make_sim_options(o)), i
    phases = np.array([[0.1, 0.2]] * len(cases))
    assert np.array_equal(binding.sim_options_array(options, len(cases), phases)["encoder_phase"], phases)


@pytest.mark.parametrize("key", list(sim_options._REAL_OPTIONS))
def test_both_paths_refuse_what_each_options_rule_refuses(options, key):
    """Every rule of sim_options._REAL_OPTIONS, broken in one run with encoders: make_sim_options names
    the option and the column checks leave the batch to it (no second copy of a rule to drift)."""
    length, rule = sim_options._REAL_OPTIONS[key]
    bad = {"finite": float("nan"), "positive": -1.0, "nonnegative": -0.1, "count": 0.5, "phase": 1.0,
           "delay": 1.5, "jitter": 0.5}[rule]
    value = tuple([bad] + [0.0] * (length - 1)) if length else bad
    case = {**options, "ideal_measurement": False, key: value}
    with pytest.raises(ValueError, match=rf"options\['{key}'\]"):
        binding.make_sim_options(case)
    assert sim_options._options_fast([options, case]) is None
    with pytest.raises(ValueError, match=rf"^run 1: run: options\['{key}'\]"):
        binding.sim_options_array([options, case], 2)


def test_run_batch_c_contract(lib, options):
    """iwp_P_run_batch_C: a run's code is what iwp_P_run_C returns for it (bad options -1, params
    refused by init -2, else n_steps); bad batch arguments run nothing."""
    import ctypes
    kind = lib.kind("pid")
    opts = binding.sim_options_array([options, {**options, "x0": (0.1, 0.0, 0.0, 0.0)}, options], 3)
    opts["substeps"][1] = 0  # past the Python checks: the C's own
    params = (kind.Params * 3)(lib.default_params("pid"), lib.default_params("pid"), lib.default_params("pid"))
    params[2].kp = -1.0
    codes = lib.run_batch("pid", opts, params, 1, 0, 3, 20)
    assert codes.tolist() == [20, binding.RUN_BAD_OPTIONS, binding.RUN_BAD_PARAMS]
    out = np.zeros(3, dtype=batch.LONG)
    ptr = out.ctypes.data_as(ctypes.POINTER(ctypes.c_long))
    o = opts.ctypes.data_as(ctypes.POINTER(binding.SimOptions))
    for stride, n_runs, n_steps, code_ptr in ((2, 3, 20, ptr), (1, -1, 20, ptr), (1, 3, -1, ptr), (1, 3, 20, None)):
        assert kind.run_batch(o, ctypes.pointer(params[0]), stride, n_runs, n_steps, None, None, code_ptr) == \
            binding.RUN_BAD_OPTIONS
    assert not out.any()


def test_batch_phases_are_checked(options):
    with pytest.raises(ValueError, match=r"^run 1: run: encoder phases: expected two numbers in \[0, 1\), got \[0.5, 1.0\]"):
        binding.sim_options_array(options, 2, [[0.0, 0.0], [0.5, 1.0]])
    with pytest.raises(ValueError, match=r"^run 0: .*got \[nan, 0.0\]"):
        binding.sim_options_array({**options, "ideal_measurement": True}, 1, [[float("nan"), 0.0]])
    with pytest.raises(ValueError, match=r"^encoder phases: expected shape \(2, 2\)"):
        binding.sim_options_array(options, 2, [[0.0, 0.0]])
