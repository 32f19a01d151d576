"""`iwp sweep`: the sweep file, the design, the runs (locally and on a Dask LocalCluster), resume,
the table formats and the report."""
import math
import json

import numpy as np
import pytest

from app import cli
from simulation import (binding, experiment, sweep, sweep_boundary, sweep_design, sweep_report, sweep_spec,
                        sweep_stats, sweep_study, sweep_table)

ROBUSTNESS = "configs/sweeps/robustness.toml"


def write_sweep(tmp_path, repo, body, name="s.toml", base=None):
    base = base or (repo / "configs/paper.toml").as_posix()
    path = tmp_path / name
    path.write_text(f'[sweep]\nbase = "{base}"\n' + body)
    return path


SMALL = """runs = 6
seed = 3
chunk = 2
controllers = ["pid", "rac", "nnc"]

[inputs.plant]
theta = { uniform = [-0.2, 0.2], relative = true }
[inputs.encoder]
pendulum_phase = { uniform = [0.0, 1.0] }
[inputs.nnc]
v_seed = { integers = [0, 1000] }
"""


@pytest.fixture(scope="module")
def lib(c_build):
    return binding.load("f64")


@pytest.fixture
def small(tmp_path, repo):
    return sweep_spec.load_sweep(write_sweep(tmp_path, repo, SMALL))


def _equal_tables(a, b):
    assert list(a) == list(b)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


# --- The sweep file ------------------------------------------------------------------------------

def test_the_worked_study_loads(repo):
    study = sweep_spec.load_sweep(repo / ROBUSTNESS)
    assert study.settings.runs == 1000 and study.settings.controllers == ("pid", "model_based", "rac", "nnc")
    assert [i.key for i, _ in study.inputs][:5] == [f"plant.theta{k}" for k in range(1, 6)]
    assert study.base.plant.name == "paper-fit" and study.base.actuator.saturation == 10.0
    assert (study.base.measurement.pendulum_counts_per_rev, study.base.measurement.wheel_counts_per_rev) == (4000, 2000)
    assert sweep_spec.load_sweep(repo / ROBUSTNESS, runs=7).settings.runs == 7


def test_the_controllers_default_to_the_kits(tmp_path, repo):
    """No controllers in the file: every controller of the kit the sweep runs on (never a list
    typed in the sweep's code); a name the kit lacks is refused naming the kit's."""
    class Kit:
        controllers = ("pid", "extra")
    study = sweep_spec.load_sweep(write_sweep(tmp_path, repo, SMALL.replace('controllers = ["pid", "rac", "nnc"]\n', "")))
    assert study.settings.controllers is None
    assert study.for_library(Kit).settings.controllers == ("pid", "extra")
    with pytest.raises(sweep_spec.SweepError, match=r"kit's controllers \(pid, extra\), got 'rac', 'nnc'"):
        sweep_spec.load_sweep(write_sweep(tmp_path, repo, SMALL)).for_library(Kit)


@pytest.mark.parametrize("body, message", [
    ("runs = 0\n", r"sweep\.runs: .*greater than or equal to 1"),
    ("sampling = \"halton\"\n", r"sweep\.sampling: .*'sobol', 'random' or 'latin-hypercube'"),
    ("controllers = [\"pid\", \"pid\"]\n", "distinct names"),
    ("colour = 1\n", r"sweep\.colour: Extra inputs are not permitted"),
    ("[inputs.plant]\ntheta9 = { uniform = [0, 1] }\n", r"inputs\.plant\.theta9: unknown input; known: .*plant\.theta1"),
    ("[inputs.plant]\ntheta1 = { uniform = [0.1, 0.2], normal = [0, 1] }\n", "exactly one of uniform, normal"),
    ("[inputs.plant]\ntheta1 = { uniform = [0.3, 0.2] }\n", "needs low < high"),
    ("[inputs.plant]\ntheta1 = { normal = [0.3, 0.05] }\n",
     r"inputs\.plant\.theta1: every draw must satisfy 0 < plant\.theta1; a normal distribution is unbounded"),
    ("[inputs.plant]\ntheta1 = { uniform = [-1.5, 0.2], relative = true }\n", r"draws span \[-0.1885, 0.4524\]"),
    ("[inputs.encoder]\npendulum_phase = { uniform = [0.0, 1.5] }\n", r"0 <= encoder\.pendulum_phase < 1"),
    ("[inputs.encoder]\nwheel_phase = { uniform = [0.0, 0.5], relative = true }\n", "needs a nominal value"),
    ("[inputs.measurement]\nvelocity_cutoff_hz = { uniform = [10, 600] }\n", r"measurement\.velocity_cutoff_hz < 500"),
    ("[inputs.nnc]\nv_seed = { integers = [5, 1] }\n", "needs low <= high"),
    ("[inputs.plant]\ntheta = { uniform = [0, 0.1], relative = true }\ntheta2 = { value = 0.01 }\n",
     r"plant\.theta2 is given twice"),
    ("[verdict]\ntracked_e1_rms = 0.5\nlost_e1_rms = 0.1\n", "must be below lost_e1_rms"),
])
def test_bad_sweep_files_are_named_clearly(tmp_path, repo, body, message):
    path = write_sweep(tmp_path, repo, body)
    with pytest.raises(sweep_spec.SweepError, match=message) as info:
        sweep_spec.load_sweep(path)
    assert str(path) in str(info.value)


def test_not_a_sweep_file_missing_file_and_bad_base(tmp_path, repo):
    with pytest.raises(sweep_spec.SweepError, match="it looks like an experiment config"):
        sweep_spec.load_sweep(repo / "configs/paper.toml")
    with pytest.raises(sweep_spec.SweepError, match="no such sweep file"):
        sweep_spec.load_sweep(tmp_path / "missing.toml")
    bad = write_sweep(tmp_path, repo, "", base="nowhere.toml")
    with pytest.raises(sweep_spec.SweepError, match="sweep.base = 'nowhere.toml': the base config is not usable"):
        sweep_spec.load_sweep(bad)
    short = tmp_path / "short.toml"
    short.write_text((repo / "configs/paper.toml").read_text().replace("duration = 10.0", "duration = 4.0"))
    with pytest.raises(sweep_spec.SweepError, match="runs 4 s; the outcomes are taken over 5 <= t <= 10 s"):
        sweep_spec.load_sweep(write_sweep(tmp_path, repo, "", base=short.as_posix()))
    (tmp_path / "broken.toml").write_text("[sweep\n")
    with pytest.raises(sweep_spec.SweepError, match="not a valid TOML file"):
        sweep_spec.load_sweep(tmp_path / "broken.toml")


# --- The design ----------------------------------------------------------------------------------

def test_latin_hypercube_puts_one_draw_in_each_stratum(tmp_path, repo):
    body = "runs = 50\nseed = 9\nsampling = \"latin-hypercube\"\n" \
           "[inputs.plant]\ntheta = { uniform = [-0.2, 0.2], relative = true }\n" \
           "[inputs.encoder]\nwheel_phase = { uniform = [0.0, 1.0] }\n"
    study = sweep_spec.load_sweep(write_sweep(tmp_path, repo, body))
    samples = sweep_design.sample(study)
    strata = np.floor(samples["encoder_wheel_phase"] * 50)
    assert sorted(strata) == list(range(50))
    nominal = study.base.plant.theta[0]
    rel = samples["plant_theta1"] / nominal - 1
    assert sorted(np.floor((rel + 0.2) / 0.4 * 50)) == list(range(50))
    again = sweep_design.sample(sweep_spec.load_sweep(write_sweep(tmp_path, repo, body)))
    assert all(np.array_equal(samples[k], again[k]) for k in samples)
    other = sweep_design.sample(study.replace(seed=10))
    assert not np.array_equal(samples["plant_theta1"], other["plant_theta1"])
    random = sweep_design.sample(study.replace(sampling="random"))
    assert sorted(np.floor(random["encoder_wheel_phase"] * 50)) != list(range(50))


def test_distributions_stay_in_their_ranges(tmp_path, repo):
    body = """runs = 400
[inputs.model]
theta3 = { normal = [0.0, 0.1], clip = [-0.15, 0.3], relative = true }
[inputs.nnc]
v_seed = { integers = [10, 13] }
[inputs.encoder]
pendulum_counts = { uniform = [1000, 8000] }
[inputs.actuator]
saturation = { value = 8.0 }
"""
    study = sweep_spec.load_sweep(write_sweep(tmp_path, repo, body))
    s = sweep_design.sample(study)
    th3 = study.base.plant.theta[2]
    assert np.all(s["model_theta3"] >= th3 * 0.85 - 1e-15) and np.all(s["model_theta3"] <= th3 * 1.3 + 1e-15)
    assert abs(np.median(s["model_theta3"]) / th3 - 1) < 0.02
    assert set(s["nnc_v_seed"]) == {10, 11, 12, 13} and s["nnc_v_seed"].dtype == np.int64
    assert s["encoder_pendulum_counts"].dtype == np.int64 and 1000 <= s["encoder_pendulum_counts"].min()
    assert np.all(s["actuator_saturation"] == 8.0)


def test_jobs_give_the_controller_its_model_and_the_plant_its_theta(tmp_path, repo, lib):
    """The plant's theta goes to the simulation options, the model's to the model-based controller's
    params; RAC theta_hat(0), the NNC's V, saturation, cutoff and the trajectory to their fields."""
    body = """runs = 3
controllers = ["model_based", "rac", "nnc"]
[inputs.plant]
theta1 = { value = 0.5 }
[inputs.model]
theta4 = { value = 2.0 }
[inputs.rac]
theta_hat0 = { value = 0.25 }
[inputs.nnc]
v_seed = { integers = [77, 77] }
[inputs.actuator]
saturation = { value = 7.5 }
[inputs.measurement]
velocity_cutoff_hz = { value = 30.0 }
[inputs.trajectory]
amplitude = { value = 0.2 }
frequency = { value = 8.0 }
[inputs.encoder]
wheel_counts = { value = 1024 }
"""
    study = sweep_spec.load_sweep(write_sweep(tmp_path, repo, body))
    jobs = sweep.jobs(study, lib, range(3))
    assert len(jobs) == 9
    by = {j["controller"]: j for j in jobs[:3]}
    theta = study.base.plant.theta
    for j in jobs:
        assert j["options"]["theta"] == (0.5, *theta[1:]) and j["options"]["wheel_counts"] == 1024.0
        f = j["fields"]
        assert (f["saturation"], f["velocity_cutoff_hz"], f["ref_amplitude"], f["ref_frequency"]) == (7.5, 30.0, 0.2, 8.0)
    assert list(by["model_based"]["fields"]["theta"]) == [*theta[:3], 2.0]   # the model, not the plant
    assert list(by["rac"]["fields"]["theta_hat0"]) == [0.25] * 4
    v77 = experiment.flatten_v(experiment.input_weights(study.base, 77 - study.base.nnc.seed + 1))
    assert list(by["nnc"]["fields"]["v"]) == list(v77)
    assert list(v77) != list(lib.default_params("nnc").v)


def test_every_input_lands_in_an_option_or_a_params_field(lib):
    for item in sweep_spec.INPUTS.values():
        assert (item.option is None) != (item.field is None), item.key
        if item.option is not None:
            assert item.option in binding.OPTION_KEYS, item.key
            continue
        for c in [item.controller] if item.controller else binding.CONTROLLERS:
            sizes = {p["name"]: p["count"] for p in lib.kind(c).spec["params"]}
            assert item.field in sizes, (item.key, c)
            assert (item.index is None) == (sizes[item.field] == 1 or item.key == "nnc.v_seed"), item.key


# --- Runs ----------------------------------------------------------------------------------------

def test_small_sweep_end_to_end(small, tmp_path, lib):
    path = sweep_study.run(small, tmp_path / "out", progress=False, lib=lib)
    assert path.name == "runs"
    assert sorted(p.name for p in path.iterdir()) == [f"part-{a:010d}-{a + 2:010d}.parquet" for a in (0, 2, 4)]
    table = sweep_table.read_table(path, sweep_table.schema(small))
    assert len(table["run"]) == 6 * 3
    assert list(table["run"][:4]) == [0, 0, 0, 1] and list(table["controller"][:3]) == ["pid", "rac", "nnc"]
    # a row is the run of lib.run with the row's inputs, reduced by experiment.metrics
    jobs = sweep.jobs(small, lib, range(4, 5))
    nnc = next(j for j in jobs if j["controller"] == "nnc")
    log = lib.run("nnc", nnc["options"], small.base.timing.steps, lib.params("nnc", **nnc["fields"]))
    row = np.flatnonzero((table["run"] == 4) & (table["controller"] == "nnc"))[0]
    m = experiment.metrics(log)
    for k in ("e1_rms", "e1_max", "tau_rms", "saturated_fraction", "wheel_speed_peak", "faults", "finite"):
        assert table[k][row] == m[k], k
    assert table["nnc_v_seed"][row] == sweep_design.sample(small)["nnc_v_seed"][4]
    for k in range(len(table["run"])):
        out = {name: table[name][k] for name in sweep_spec.OUTCOMES}
        assert table["verdict"][k] == sweep.verdict(out, small.verdict)
    assert set(table["verdict"]) <= set(sweep_spec.VERDICTS)
    md = (tmp_path / "out" / "sweep.md").read_text()
    for text in ("## Verdicts", "## Paired comparisons (the same plants)", "## Outcomes: median [5 %, 95 %]",
                 "## Which input matters", "First-order Sobol index", "## Failure boundaries", "PID (67)",
                 "plant_theta1", "NOT measured", "sweep_lost_map.png", "sweep_margins.png", "Wilson 95 %"):
        assert text in md
    boundaries = json.loads((tmp_path / "out" / "boundaries.json").read_text())
    assert set(boundaries["margins"]) == {"pid", "rac", "nnc"}
    for name in (*sweep_report.FIGURES, sweep_report.BOUNDARY_FIGURE):
        assert (tmp_path / "out" / name).read_bytes()[:4] == b"\x89PNG"


def test_verdicts_follow_the_thresholds(small):
    v = small.verdict
    assert v.wheel_speed_limit is None
    fast = dict(e1_rms=0.01, e1_max=0.02, faults=0, finite=True, wheel_speed_peak=900.0)
    assert sweep.verdict(fast, v) == "tracked"
    limited = v.model_copy(update={"wheel_speed_limit": 500.0})
    assert sweep.verdict(fast, limited) == "lost" and sweep.over_speed(fast, limited)
    assert sweep.verdict({**fast, "wheel_speed_peak": 500.0}, limited) == "tracked"
    assert sweep.verdict({**fast, "wheel_speed_peak": math.nan}, limited) == "lost"
    good = dict(e1_rms=0.01, e1_max=0.02, faults=0, finite=True, wheel_speed_peak=100.0)
    assert sweep.verdict(good, v) == "tracked"
    assert sweep.verdict({**good, "e1_rms": 0.05}, v) == "degraded"
    assert sweep.verdict({**good, "e1_rms": 0.2}, v) == "lost"
    assert sweep.verdict({**good, "e1_max": 2.0}, v) == "lost"
    assert sweep.verdict({**good, "faults": 1}, v) == "lost"
    assert sweep.verdict({**good, "finite": False}, v) == "lost"
    assert sweep.verdict({**good, "e1_rms": math.nan}, v) == "lost"


def test_csv_and_parquet_hold_the_same_rows(small, tmp_path, lib):
    a = sweep.run_sweep(small, tmp_path / "p", progress=False, lib=lib, fmt="parquet")
    b = sweep.run_sweep(small, tmp_path / "c", progress=False, lib=lib, fmt="csv")
    kinds = sweep_table.schema(small)
    _equal_tables(sweep_table.read_table(a, kinds), sweep_table.read_table(b, kinds))
    with pytest.raises(sweep_spec.SweepError, match="format"):
        sweep.run_sweep(small, tmp_path / "x", progress=False, lib=lib, fmt="xlsx")


def test_an_interrupted_sweep_resumes(small, tmp_path, lib, monkeypatch):
    whole = sweep.run_sweep(small, tmp_path / "whole", progress=False, lib=lib)
    calls = []
    real = sweep.run_chunk

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(sweep, "run_chunk", interrupted)
    out = tmp_path / "resumed"
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(small, out, progress=False, lib=lib)
    assert [p.name for p in (out / "runs").iterdir()] == ["part-0000000000-0000000002.parquet"]
    assert json.loads((out / "sweep.json").read_text())["complete"] is False
    ran = []
    monkeypatch.setattr(sweep, "run_chunk", lambda *a, **k: ran.append(1) or real(*a, **k))
    path = sweep.run_sweep(small, out, progress=False, lib=lib)
    assert len(ran) == 2                                     # chunks 1 and 2 only
    kinds = sweep_table.schema(small)
    _equal_tables(sweep_table.read_table(path, kinds), sweep_table.read_table(whole, kinds))
    assert len(list((out / "runs").iterdir())) == 3          # the dataset is the parts: no merge
    assert json.loads((out / "sweep.json").read_text())["complete"] is True
    assert sweep.run_sweep(small, out, progress=False, lib=lib) == path
    assert len(ran) == 2                                     # finished: nothing runs again


def test_a_folder_of_another_sweep_is_refused(small, tmp_path, lib):
    sweep.run_sweep(small, tmp_path / "o", progress=False, lib=lib)
    with pytest.raises(sweep_spec.SweepError, match=r"holds another sweep \(seed: 3 there, 4 now"):
        sweep.run_sweep(small.replace(seed=4), tmp_path / "o", progress=False, lib=lib)
    manifest = json.loads((tmp_path / "o" / "sweep.json").read_text())
    assert manifest["runs"] == 6 and manifest["library_sources_sha256"] == lib.sources_hash


def test_a_local_cluster_gives_the_same_rows(small, tmp_path, lib):
    distributed = pytest.importorskip("distributed")
    local = sweep.run_sweep(small, tmp_path / "local", progress=False, lib=lib)
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=2,
                                  dashboard_address=None) as cluster:
        remote = sweep.run_sweep(small, tmp_path / "cluster", scheduler=cluster.scheduler_address,
                                 progress=False, lib=lib)
    kinds = sweep_table.schema(small)
    _equal_tables(sweep_table.read_table(remote, kinds), sweep_table.read_table(local, kinds))


def test_an_unreachable_scheduler_is_a_clear_error(small, tmp_path, lib, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(sweep_spec.SweepError, match="cannot reach the Dask scheduler 'tcp://127.0.0.1:9'"):
        sweep.run_sweep(small.replace(chunk=6), tmp_path / "o", scheduler="tcp://127.0.0.1:9", progress=False,
                        lib=lib)


def test_the_command(small, tmp_path, repo, capsys):
    out = tmp_path / "cmd"
    code = cli.main(["sweep", "--config", str(small.source), "--runs", "3", "--out", str(out), "--no-progress",
                     "--format", "csv"])
    assert code == 0
    printed = capsys.readouterr().out
    assert f"wrote {out / 'runs'}" in printed
    assert sum(line.startswith(("pid ", "rac ", "nnc ")) and "tracked" in line for line in printed.splitlines()) == 3
    table = sweep_table.read_table(out / "runs", sweep_table.schema(small))
    assert len(table["run"]) == 9 and "--runs 3" in (out / "sweep.md").read_text()
    assert cli.main(["sweep", "--config", str(repo / "configs/paper.toml"), "--out", str(out)]) == cli.EXIT_BAD_CONFIG
    assert "iwp: bad sweep:" in capsys.readouterr().err


# --- The report ----------------------------------------------------------------------------------

def test_rank_correlation():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    assert sweep_report.spearman(x, x ** 3) == pytest.approx(1.0)
    assert sweep_report.spearman(x, -np.exp(x)) == pytest.approx(-1.0)
    assert list(sweep_report.ranks([3.0, 1.0, 3.0, 2.0])) == [3.5, 1.0, 3.5, 2.0]
    assert math.isnan(sweep_report.spearman(x, np.ones(5)))


def test_the_report_finds_the_input_that_loses_runs(small):
    """A made-up table where runs are lost exactly when plant_theta3 is large: the report says so."""
    rng = np.random.default_rng(0)
    n = 40
    table = {"run": np.arange(n), "controller": np.array(["pid"] * n, dtype=object)}
    for item, _ in small.inputs:
        table[item.column] = rng.uniform(size=n)
    table["plant_theta3"] = np.linspace(0, 1, n)
    table["e1_rms"] = 0.01 + 0.2 * table["plant_theta3"] ** 2
    table["e1_max"], table["tau_rms"] = 2 * table["e1_rms"], np.ones(n)
    table["saturated_fraction"], table["wheel_speed_peak"] = np.zeros(n), np.full(n, 50.0)
    table["faults"], table["finite"] = np.zeros(n, dtype=int), np.ones(n, dtype=bool)
    table["verdict"] = np.array([sweep.verdict({k: table[k][i] for k in sweep_spec.OUTCOMES}, small.verdict)
                                 for i in range(n)], dtype=object)
    info = sweep_report.summary(small.replace(controllers=("pid",)), table)["pid"]
    assert info["influence"][0] == ("plant_theta3", pytest.approx(1.0))
    assert info["lost_influence"][0][0] == "plant_theta3"
    assert info["shares"]["lost"] == pytest.approx(np.mean(table["e1_rms"] > 0.1))
    assert info["quantiles"]["e1_rms"][1] == pytest.approx(np.median(table["e1_rms"]))


def test_rows_from_another_build_are_refused(small, tmp_path, lib, monkeypatch):
    """A worker (here: a patched chunk) whose library has another sources hash stops the sweep."""
    real = sweep.run_chunk
    monkeypatch.setattr(sweep, "run_chunk", lambda *a, **k: (real(*a, **k)[0], "f" * 64))
    with pytest.raises(sweep_spec.SweepError, match=r"a worker \(local .*\) ran a library built from other sources"):
        sweep.run_sweep(small, tmp_path / "o", progress=False, lib=lib)
    assert not list((tmp_path / "o" / "runs").iterdir())


def test_a_float_sweep_runs_the_float_library(tmp_path, repo):
    study = sweep_spec.load_sweep(write_sweep(tmp_path, repo, SMALL.replace("runs = 6", "runs = 2\nprecision = \"f32\"")))
    lib32 = binding.load("f32")
    path = sweep.run_sweep(study, tmp_path / "f32", progress=False, lib=lib32)
    table = sweep_table.read_table(path, sweep_table.schema(study))
    assert len(table["run"]) == 6 and np.all(table["finite"])
    with pytest.raises(sweep_spec.SweepError, match="asks for f32 controllers, the library is f64"):
        sweep.run_sweep(study, tmp_path / "x", progress=False, lib=binding.load("f64"))


def test_without_pyarrow_the_table_is_csv(small, tmp_path, lib, monkeypatch):
    real = sweep_table.importlib.util.find_spec
    monkeypatch.setattr(sweep_table.importlib.util, "find_spec", lambda name: None if name == "pyarrow" else real(name))
    assert sweep_table.default_format() == "csv"
    path = sweep.run_sweep(small.replace(runs=2), tmp_path / "o", progress=False, lib=lib)
    assert [p.suffix for p in path.iterdir()] == [".csv"]


# --- Extending ------------------------------------------------------------------------------------

@pytest.mark.parametrize("sampling", ["sobol", "random"])
def test_sample_i_does_not_depend_on_the_total_nor_on_the_range(small, sampling):
    study = small.replace(sampling=sampling, runs=40)
    whole = sweep_design.sample(study)
    for start, stop in ((0, 7), (7, 8), (13, 40)):
        part = sweep_design.sample(study, start, stop)
        assert all(np.array_equal(part[k], whole[k][start:stop]) for k in whole)
    first = sweep_design.sample(study.replace(runs=7))
    assert all(np.array_equal(first[k], whole[k][:7]) for k in whole)
    assert not np.array_equal(whole["plant_theta1"], sweep_design.sample(study.replace(seed=4))["plant_theta1"])


def test_a_larger_runs_keeps_the_first_runs_and_adds_the_rest(small, tmp_path, lib, monkeypatch):
    out = tmp_path / "o"
    first = sweep.run_sweep(small.replace(runs=4, chunk=3), out, progress=False, lib=lib)
    kept = {p.name: p.stat().st_ino for _, _, p in sweep_table.parts(first)}
    assert sorted(kept) == [sweep_table.part_name(0, 3, "parquet"), sweep_table.part_name(3, 4, "parquet")]
    ran, real = [], sweep.run_range
    monkeypatch.setattr(sweep, "run_range",
                        lambda study, a, b, *r, **k: ran.append((a, b)) or real(study, a, b, *r, **k))
    path = sweep.run_sweep(small.replace(runs=9, chunk=3), out, progress=False, lib=lib)
    assert ran == [(4, 6), (6, 9)]                                        # only the new samples ran
    assert {p.name: p.stat().st_ino for _, _, p in sweep_table.parts(path) if p.name in kept} == kept
    fresh = sweep.run_sweep(small.replace(runs=9, chunk=3), tmp_path / "fresh", progress=False, lib=lib)
    kinds = sweep_table.schema(small)
    _equal_tables(sweep_table.read_table(path, kinds), sweep_table.read_table(fresh, kinds))
    assert json.loads((out / "sweep.json").read_text())["runs"] == 9
    with pytest.raises(sweep_spec.SweepError, match="holds 9 runs of this sweep, --runs asks for 5: a sweep only grow"):
        sweep.run_sweep(small.replace(runs=5, chunk=3), out, progress=False, lib=lib)
    lhs = small.replace(sampling="latin-hypercube", runs=4)
    sweep.run_sweep(lhs, tmp_path / "lhs", progress=False, lib=lib)
    with pytest.raises(sweep_spec.SweepError, match="sampling 'latin-hypercube' draws every sample from the total"):
        sweep.run_sweep(lhs.replace(runs=6), tmp_path / "lhs", progress=False, lib=lib)


def test_the_dataset_reads_in_pandas_pyarrow_and_dask_without_a_merge(small, tmp_path, lib):
    path = sweep.run_sweep(small, tmp_path / "o", progress=False, lib=lib)
    ours = sweep_table.read_table(path, sweep_table.schema(small))
    pd = pytest.importorskip("pandas")
    frame = pd.read_parquet(path)
    assert list(frame.columns) == list(ours) and np.array_equal(frame["e1_rms"].to_numpy(), ours["e1_rms"])
    import pyarrow.dataset as ds
    assert ds.dataset(path).to_table().num_rows == len(ours["run"])
    dd = pytest.importorskip("dask.dataframe")
    assert np.array_equal(dd.read_parquet(str(path)).compute()["run"].to_numpy(), ours["run"])


def test_task_keys_name_the_content(small, tmp_path, lib, repo):
    """Every input of a part changes the key's digest; the total number of runs of an extendable
    design does not (sample i is the same)."""
    digest = sweep.task_digest(small, lib.sources_hash, "parquet", tmp_path)
    other_base = sweep_spec.load_sweep(write_sweep(tmp_path, repo, SMALL.replace("seed = 3", "seed = 3\n"),
                                                   name="t.toml"))
    assert sweep.task_digest(other_base, lib.sources_hash, "parquet", tmp_path) == digest   # same content
    for changed in (small.replace(seed=4), small.replace(precision="f32"), small.replace(sampling="random")):
        assert sweep.task_digest(changed, lib.sources_hash, "parquet", tmp_path) != digest
    assert sweep.task_digest(small, "0" * 64, "parquet", tmp_path) != digest
    assert sweep.task_digest(small, lib.sources_hash, "csv", tmp_path) != digest
    assert sweep.task_digest(small, lib.sources_hash, "parquet", tmp_path / "x") != digest
    assert sweep.task_digest(small.replace(runs=60), lib.sources_hash, "parquet", tmp_path) == digest
    bigger_kp = (repo / "configs/paper.toml").read_text().replace("kp = 10.0", "kp = 12.0", 1)
    (tmp_path / "base2.toml").write_text(bigger_kp)
    base2 = (tmp_path / "base2.toml").as_posix()
    moved = sweep_spec.load_sweep(write_sweep(tmp_path, repo, SMALL, name="u.toml", base=base2))
    assert sweep.task_digest(moved, lib.sources_hash, "parquet", tmp_path) != digest


# --- The statistics and the boundaries -----------------------------------------------------------

def test_wilson_intervals():
    """The issue's figures at N = 1000: PID 192 lost -> [16.9, 21.8] %, NNC 30 -> [2.1, 4.3] %, 0 of
    1000 -> below 0.4 %; and the interval always holds the share."""
    lo, hi = sweep_stats.wilson(192, 1000)
    assert (round(100 * lo, 1), round(100 * hi, 1)) == (16.9, 21.8)
    lo, hi = sweep_stats.wilson(30, 1000)
    assert (round(100 * lo, 1), round(100 * hi, 1)) == (2.1, 4.3)
    lo, hi = sweep_stats.wilson(0, 1000)
    assert lo == 0.0 and 0.0035 < hi < 0.004
    assert sweep_stats.wilson(5, 5)[1] == 1.0 and all(math.isnan(x) for x in sweep_stats.wilson(0, 0))
    for k in range(0, 21):
        lo, hi = sweep_stats.wilson(k, 20)
        assert lo <= k / 20 <= hi


def test_paired_comparison():
    rng = np.random.default_rng(1)
    b = np.exp(rng.normal(size=400))
    a = b / 2 * np.exp(rng.normal(scale=0.1, size=400))
    p = sweep_stats.paired(a, b)
    assert p["n"] == 400 and p["wins"] == 400 and p["win_ci"][0] > 0.99
    lo, hi = p["log_ratio_ci"]
    assert lo < math.log(2) < hi and hi - lo < 0.05
    assert sweep_stats.paired(a, b) == p                                   # a fixed seed: the same report
    q = sweep_stats.paired(b, b * np.exp(rng.normal(scale=0.1, size=400)))
    assert 0.4 < q["win_share"] < 0.6 and q["log_ratio_ci"][0] < 0 < q["log_ratio_ci"][1]
    assert sweep_stats.paired([1.0, float("nan")], [2.0, 3.0])["n"] == 1


def test_first_order_indices_find_the_input_that_matters():
    pytest.importorskip("SALib")
    rng = np.random.default_rng(2)
    x = rng.uniform(size=(2048, 3))
    y = np.sin(6 * x[:, 1]) + 0.05 * rng.normal(size=2048)
    s1 = sweep_stats.first_order(["a", "b", "c"], x, y)
    assert s1["b"][0] > 0.9 and s1["a"][0] < 0.05 and s1["c"][0] < 0.05
    assert sweep_stats.first_order(["a"], x[:10, :1], y[:10]) is None


def test_the_lost_map_never_plots_an_input_against_itself():
    ranking = [("plant_theta4", 0.5), ("|plant_theta4 - nominal|", 0.45), ("plant_theta1", 0.2)]
    assert sweep_report.map_axes(ranking) == ("plant_theta4", "plant_theta1")
    assert sweep_report.map_axes(ranking[:2]) is None
    assert sweep_report.map_axes([("|a - nominal|", 0.5), ("a", 0.4), ("b", 0.1)]) == ("|a - nominal|", "b")


def test_a_margin_is_where_the_run_is_lost(small, lib):
    """The PID's margin on theta1 upward: lost there, not lost one resolution step before it."""
    study = small.replace(controllers=("pid",))
    found = sweep_boundary.margins(study, lib, workers=2)
    up = found["pid"]["plant_theta1"][1]
    assert up["kind"] == "lost" and 0 < up["deviation"] < 1.0
    nominal = study.base.plant.theta[0]

    def lost(deviation):
        values = sweep_boundary._nominal_values(study, 1)
        values["plant_theta1"][0] = nominal * (1 + deviation)
        return sweep_boundary._lost(study, lib, values, ["pid"], 1)[0]

    assert lost(up["deviation"]) is True and lost(up["deviation"] - sweep_boundary.RESOLUTION) is False
    assert found["pid"]["plant_theta1"][0]["kind"] == "domain"             # theta1 -> theta5: refused, not lost
