"""Coulomb friction end to end (issue 21): the plant kernel, the simulator and the replay against the
reference equations written independently (tests/reference/plant.py), the RK4 sub-step rule, and
`iwp identify` on logs of the independent simulator (tests/reference/rig.py: RK4 with 10 sub-steps
per 1 ms ZOH period, 4000/2000-count encoders, the heavy-wheel plant) with Coulomb friction
(0.002, 0.1) and (0.01, 0.3) V, with and without 3e-3 rad of noise: accuracy, standard errors that
cover the real error, and the adequacy check that flags a fit without Coulomb terms."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app import cli
from codegen import config as config_module
from derive import friction
from simulation import binding, excite, identify, identify_results, open_loop, rig_log

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reference import plant as reference_plant  # noqa: E402
from reference import rig  # noqa: E402

HEAVY = "configs/heavy-wheel.toml"
COUNTS = (4000, 2000)
LEVELS = {"none": (0.0, 0.0), "small": (0.002, 0.1), "large": (0.01, 0.3)}
NOISE = 3e-3


def test_reference_width_is_derives():
    assert reference_plant.COULOMB_WIDTH == float(friction.COULOMB_WIDTH)


def test_plant_kernel_is_the_reference_equations(c_build):
    lib = binding.load("f64")
    theta = config_module.load_config(HEAVY).plant.theta
    phi = reference_plant.phi_from_theta(theta)
    rng = np.random.default_rng(21)
    for _ in range(200):
        speeds = rng.standard_normal(2) * rng.choice([0.003, 0.05, 3.0])
        x = (rng.uniform(0, 2 * math.pi), rng.uniform(-5, 5), *speeds)
        tau, c = rng.uniform(-5, 5), (rng.uniform(0, 0.05), rng.uniform(0, 0.5))
        got = lib.plant_derivative(theta, 9.81, x, tau, coulomb=c)
        want = reference_plant.deriv(x, tau, phi, 9.81, coulomb=c)
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12)
    # zero levels are the paper's plant
    assert np.array_equal(lib.plant_derivative(theta, 9.81, (3.0, 0.0, 0.2, -1.0), 1.0),
                          lib.plant_derivative(theta, 9.81, (3.0, 0.0, 0.2, -1.0), 1.0, coulomb=(0.0, 0.0)))


def test_replay_is_the_reference_simulator(c_build):
    theta = config_module.load_config(HEAVY).plant.theta
    tau = 1.5 * np.sin(np.arange(3000) * 2e-3 * 7.0)
    c = LEVELS["large"]
    got = open_loop.replay(theta, tau, period=1e-3, x0=rig.HANGING, coulomb=c)
    want = rig.simulate(theta, tau, coulomb=c)
    assert np.max(np.abs(got["q"] - want[:, :2])) < 1e-9
    assert np.max(np.abs(got["dq"] - want[:, 2:])) < 1e-7
    # the friction acts: without it the same input moves the wheel differently
    free = open_loop.replay(theta, tau, period=1e-3, x0=rig.HANGING)
    assert np.max(np.abs(free["dq"][:, 1] - got["dq"][:, 1])) > 0.5


def test_sub_step_rule_covers_the_friction_stiffness(c_build):
    """c2/(eps theta5) = 0.3/(0.01 * 0.00754) = 3980 1/s: one sub-step of 1 ms would amplify it."""
    lib = binding.load("f64")
    cfg = config_module.load_config("configs/paper.toml")
    options = {**binding.sim_options_from_config(cfg), "coulomb": (0.0, 0.3), "substeps": 1}
    params = lib.params_from_config("pid", cfg)
    with pytest.raises(ValueError, match=r"options\['coulomb'\].*substeps >= 2"):
        lib.run("pid", options, 10, params)
    run = lib.run("pid", {**options, "substeps": 2}, 2000, params)
    assert np.all(np.isfinite(run["q"]))
    with pytest.raises(ValueError, match=r"options\['coulomb'\]\[1\]: expected a finite number >= 0"):
        lib.run("pid", {**options, "coulomb": (0.0, -0.1)}, 10, params)


def test_config_coulomb(tmp_path):
    assert config_module.load_config("configs/paper.toml").plant.coulomb == (0.0, 0.0)
    text = Path(HEAVY).read_text().replace("gravity = 9.81", "gravity = 9.81\ncoulomb = [0.01, 0.3]", 1)
    (tmp_path / "c.toml").write_text(text)
    cfg = config_module.load_config(tmp_path / "c.toml")
    assert cfg.plant.coulomb == (0.01, 0.3)
    assert binding.sim_options_from_config(cfg)["coulomb"] == (0.01, 0.3)
    (tmp_path / "bad.toml").write_text(text.replace("[0.01, 0.3]", "[-0.01, 0.3]"))
    with pytest.raises(config_module.ConfigError, match=r"plant\.coulomb: expected .*non-negative Coulomb"):
        config_module.load_config(tmp_path / "bad.toml")


# --- identification on logs of the independent simulator -------------------------------------------

@pytest.fixture(scope="module")
def logs(c_build, repo, tmp_path_factory):
    """{(level, noisy): path} of 60 s logs of `iwp excite`'s multisine on the heavy-wheel plant."""
    folder = tmp_path_factory.mktemp("coulomb")
    assert cli.main(["excite", "--config", str(repo / HEAVY), "--out", str(folder / "exc")]) == 0
    t, tau = excite.read_plan(folder / "exc" / "excitation.csv")
    theta = config_module.load_config(repo / HEAVY).plant.theta
    out = {}
    for level, c in LEVELS.items():
        states = rig.simulate(theta, tau, coulomb=c)
        out[level, False] = rig.write_count_log(folder / f"{level}.csv", t, tau, states)
        if level != "none":
            out[level, True] = rig.write_noisy_log(folder / f"{level}_noisy.csv", t, tau, states, NOISE, seed=7)
    return out, theta


_FITS = {}


def _fit(logs, level, noisy, coulomb=True):
    """(log, identification) of one log, fitted once per module (the tests read the same fit)."""
    paths, _ = logs
    key = (str(paths[level, noisy]), coulomb)
    if key not in _FITS:
        log = rig_log.read_log(paths[level, noisy], counts=COUNTS)
        _FITS[key] = log, identify.identify([log], max_relative_error=math.inf, coulomb=coulomb)
    return _FITS[key]


@pytest.mark.parametrize("level", ["small", "large"])
def test_identify_with_coulomb_on_noise_free_logs(logs, level):
    _, result = _fit(logs, level, False)
    truth, c = logs[1], LEVELS[level]
    err = [a / b - 1 for a, b in zip(result.theta, truth)]
    assert all(abs(err[i]) <= 0.02 for i in (0, 3, 4)), err
    assert all(abs(err[i]) <= 0.05 for i in (1, 2)), err
    assert abs(result.coulomb[1] / c[1] - 1) <= 0.10
    if level == "large":
        assert abs(result.coulomb[0] / c[0] - 1) <= 0.25


@pytest.mark.parametrize("level", ["small", "large"])
def test_identify_with_coulomb_on_noisy_logs(logs, level):
    """With 3e-3 rad of noise theta2 (the pendulum's viscous friction, 0.005) is the weak one: the
    Coulomb level c1 of the same joint shares its column's shape; its standard error (16-19 %) is
    above the default --max-relative-error, so identify refuses it unless told otherwise."""
    _, result = _fit(logs, level, True)
    truth, c = logs[1], LEVELS[level]
    err = [a / b - 1 for a, b in zip(result.theta, truth)]
    assert all(abs(err[i]) <= 0.02 for i in (0, 3, 4)), err
    assert abs(err[2]) <= 0.05, err
    assert abs(err[1]) <= 2 * result.relative_se()[1], err
    assert abs(result.coulomb[1] / c[1] - 1) <= 0.10
    if level == "large":
        assert abs(result.coulomb[0] / c[0] - 1) <= 0.25
    paths, _ = logs
    with pytest.raises(identify.NotExcitedError, match=r"phi4 \(pendulum friction"):
        identify.identify([rig_log.read_log(paths[level, True], counts=COUNTS)])


@pytest.mark.parametrize("case", [("none", False), ("small", False), ("small", True), ("large", False),
                                  ("large", True)])
def test_standard_errors_cover_the_real_error(logs, case):
    """Within the model class every |error| is within 2 standard errors (the Newey-West errors alone
    missed theta1, theta4, theta5 by up to 12 of them on the large level)."""
    _, result = _fit(logs, *case)
    truth, c = logs[1], LEVELS[case[0]]
    for value, se, true in zip(result.theta + result.coulomb, result.theta_se + result.coulomb_se, truth + c):
        assert abs(value - true) <= 2 * se, (value, true, se)


@pytest.mark.parametrize("case", [("none", False), ("small", False), ("small", True), ("large", False),
                                  ("large", True)])
def test_adequacy_check_flags_the_paper_class_on_a_coulomb_rig(logs, case):
    log, with_coulomb = _fit(logs, *case)
    _, without = _fit(logs, *case, coulomb=False)
    verdicts = [identify_results.check_adequacy(r, [log], [identify_results.validate(r, log)]) for r in (with_coulomb, without)]
    assert verdicts[0].adequate, verdicts[0].summary()
    assert verdicts[1].adequate == (case[0] == "none"), verdicts[1].summary()
    if case[0] != "none":  # both tests fire, each on its own
        assert verdicts[1].replay_fails and verdicts[1].whiteness_fails


def test_cli_warns_and_strict_refuses(logs, tmp_path, capsys):
    paths, _ = logs
    args = ["identify", "--log", str(paths["large", False]), "--config", HEAVY, "--no-coulomb",
            "--max-relative-error", "1"]
    assert cli.main([*args, "--out", str(tmp_path / "a" / "plant.toml")]) == 0
    captured = capsys.readouterr()
    assert "warning: model adequacy: the model does NOT explain the log" in captured.err
    assert "drop --no-coulomb" in captured.err
    assert "stability: the config's gains meet every condition" in captured.out
    assert "WARNING: model adequacy" in (tmp_path / "a" / "plant.md").read_text()
    assert cli.main([*args, "--strict", "--out", str(tmp_path / "b" / "plant.toml")]) == 5
    assert "--strict: refused (exit 5)" in capsys.readouterr().err


def test_identified_plant_file_carries_coulomb_and_loads(logs, tmp_path, capsys):
    paths, _ = logs
    out = tmp_path / "plant.toml"
    assert cli.main(["identify", "--log", str(paths["large", False]), "--config", HEAVY, "--strict",
                     "--out", str(out)]) == 0
    text = out.read_text()
    assert "\ncoulomb = [" in text
    plant = config_module.Plant.from_set("identified", plants_file=out)
    assert abs(plant.coulomb[1] / 0.3 - 1) <= 0.10
    assert "WARNING" not in (tmp_path / "plant.md").read_text()


def test_sweep_input_sets_the_plants_coulomb_levels(c_build, repo, tmp_path):
    """[inputs.plant] coulomb1, coulomb2: drawn per run and handed to the run's options."""
    from simulation import sweep, sweep_spec
    path = tmp_path / "s.toml"
    path.write_text(f'[sweep]\nbase = "{(repo / "configs/paper.toml").as_posix()}"\nruns = 4\nseed = 3\nchunk = 2\n'
                    'controllers = ["pid"]\n\n[inputs.plant]\ncoulomb1 = { uniform = [0.0, 0.01] }\n'
                    'coulomb2 = { uniform = [0.0, 0.1] }\n')
    study = sweep_spec.load_sweep(path)
    lib = binding.load("f64")
    runs = sweep.jobs(study, lib, range(4))
    drawn = [job["options"]["coulomb"] for job in runs]
    assert all(0.0 <= a <= 0.01 and 0.0 <= b <= 0.1 for a, b in drawn) and len(set(drawn)) == 4
    assert study.nominal(sweep_spec.INPUTS["plant.coulomb2"]) == 0.0
    job = runs[0]
    out = lib.run("pid", job["options"], 100, lib.params_from_config("pid", study.base))
    assert np.all(np.isfinite(out["q"]))


def test_friction_compensation_recovers_the_true_plant_tracking(logs, repo, tmp_path, capsys):
    """Item 5: the model-based controller generated from the identified plant (theta and the Coulomb
    levels, model_based.friction_compensation = true), run on the true Coulomb plant (0.01, 0.3),
    tracks within 20 % of the same compensated law with the true parameters, and no worse than 1.2
    times the paper's law with the true theta (the friction left uncompensated)."""
    paths, truth = logs
    entry = tmp_path / "plant.toml"
    assert cli.main(["identify", "--log", str(paths["large", False]), "--config", HEAVY, "--out", str(entry)]) == 0
    text = (repo / HEAVY).read_text().replace('set = "heavy-wheel"', 'set = "identified"\nplants_file = "plant.toml"')
    text = text.replace('sign_argument = "s"', 'sign_argument = "s"\nfriction_compensation = true', 1)
    text = text.replace("[rac]\n", "[rac]\nfriction_compensation = true\n", 1)
    (tmp_path / "rig.toml").write_text(text)
    kit = tmp_path / "kit"
    assert cli.main(["generate", "--config", str(tmp_path / "rig.toml"), "--out", str(kit), "--quiet"]) == 0
    build = subprocess.run(["make", "-s", "-j2", "-C", str(kit), "sim"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr[-2000:]
    capsys.readouterr()
    rig_cfg = config_module.load_config(tmp_path / "rig.toml")
    assert rig_cfg.plant.coulomb[1] > 0.25
    compensated = binding.load("f32", kit=kit)
    paper = binding.load("f32")
    c = LEVELS["large"]
    options = {**binding.sim_options_from_config(rig_cfg), "theta": truth, "coulomb": c, "substeps": 10}

    def e1_rms(lib, controller="model_based", **fields):
        run = lib.run(controller, options, rig_cfg.timing.steps, lib.params_from_config(controller, rig_cfg, **fields))
        window = (run["t"] >= 5.0) & (run["t"] <= 10.0)
        return float(np.sqrt(np.mean(run["y"][window] ** 2)))
    identified = e1_rms(compensated)
    with_truth = e1_rms(compensated, theta=np.array(truth[:4]), coulomb=np.array(c))
    uncompensated_truth = e1_rms(paper, theta=np.array(truth[:4]))
    assert abs(identified / with_truth - 1) <= 0.20, (identified, with_truth)
    assert identified <= 1.2 * uncompensated_truth, (identified, uncompensated_truth)
    # the RAC with the same feed-forward: its estimates adapt to the rest of the plant
    rac = e1_rms(compensated, "rac"), e1_rms(paper, "rac")
    print(f"e1 RMS model_based: identified + compensation {identified:.5g}, true + compensation {with_truth:.5g}, "
          f"true theta uncompensated {uncompensated_truth:.5g}; rac compensated {rac[0]:.5g}, paper's rac {rac[1]:.5g}")
    assert rac[0] <= rac[1], rac
