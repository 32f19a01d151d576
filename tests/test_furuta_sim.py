"""The Furuta pendulum's simulator (codegen/plant_kernels.py, c_runtime/plant_sim.hpp,
simulation/plant_sim.py) against the independent numpy reference tests/reference/furuta.py:
open loops and the closed loops of the generated pid (67) and model_based (22), whole trajectories
inside C (one call per batch), the reference's controllers written from the equations."""
import ctypes
import math

import numpy as np
import pytest

from reference import furuta as ref

T = 1e-3
THETA = None  # the config's theta, read from the kit's spec (the rig's: derive/plants/furuta/rig.py)


def _theta(kit_sim):
    import tomllib
    kit, _sim = kit_sim
    return tuple(tomllib.loads((kit / "config.toml").read_text())["plant"]["theta"])


def _reference_open_loop(x0, tau, substeps):
    p = ref.qube_servo2()
    x, xs = np.array(x0, dtype=float), []
    for u in tau:
        xs.append(x.copy())
        for _ in range(substeps):
            x = ref.rk4_step(x, u, p, T / substeps)
    return np.array(xs)


def test_open_loop_batch_matches_the_reference(furuta_build):
    """Two open loops in one C call (a chirp that swings the pendulum to 0.9 rad and the arm at 12
    rad/s, and a step from a tilted start) equal the reference's RK4 to rounding."""
    _kit, sim = furuta_build
    theta = _theta(furuta_build)
    n = 1500
    t = np.arange(n) * T
    taus = np.array([3.0 * np.sin(2 * np.pi * (0.5 + 2 * t) * t), np.where(t > 0.2, -2.0, 0.0)])
    x0s = [(0.3, 0.0, 0.0, 0.0), (2.5, 1.0, -1.0, 0.5)]
    out = sim.open_loop_many([sim.options(theta=theta, x0=x0, period=T, substeps=2) for x0 in x0s], taus)
    for i, x0 in enumerate(x0s):
        want = _reference_open_loop(x0, taus[i], 2)
        assert np.abs(out["q"][i] - want[:, :2]).max() < 1e-11
        assert np.abs(out["dq"][i] - want[:, 2:]).max() < 1e-10
        assert np.ptp(want[:, 0]) > 0.5  # the run moves: not a test of rest
    assert np.array_equal(out["qm"], out["q"])  # ideal measurement: the true angles


def test_encoders_quantise_per_channel(furuta_build):
    """With encoders, each channel reports floor(q counts / 2 pi + phase) 2 pi / counts with its
    own counts and phase (the options' per-channel fields from sim_abi)."""
    _kit, sim = furuta_build
    counts, phase = {"pendulum": 2048, "arm": 512}, (0.25, 0.5)
    opt = sim.options(theta=_theta(furuta_build), x0=(0.3, -0.2, 0.0, 0.0), period=T, counts=counts, phase=phase)
    out = sim.open_loop(opt, np.full(400, 1.5))
    for j, c in enumerate(("pendulum", "arm")):
        r = 2 * np.pi / counts[c]
        assert np.array_equal(out["qm"][:, j], r * np.floor(out["q"][:, j] / r + phase[j]))


def _pid(kp, kd, ki, saturation):
    z = [0.0]

    def control(x, qd, dqd, _ddqd):
        y, dy = qd - x[0], dqd - x[2]
        u = -kp * y - ki * z[0] - kd * dy
        z[0] += T * y
        return min(max(u, -saturation), saturation)
    return control


def _model_based(kp, kd, delta, alpha, theta_y, saturation):
    """(22) from the reference's own dynamics: q1'' = f0 + g0 v, y = qd - q1; v such that
    theta_y y'' = -kp y - kd y' - delta sgn(s), s = alpha y + y'."""
    p = ref.qube_servo2()

    def control(x, qd, dqd, ddqd):
        f0 = ref.deriv(x, 0.0, p)[2]
        g0 = ref.deriv(x, 1.0, p)[2] - f0
        y, dy = qd - x[0], dqd - x[2]
        s = alpha * y + dy
        wanted = (-kp * y - kd * dy - delta * math.copysign(1.0, s)) / theta_y
        u = (ddqd - f0 - wanted) / g0
        return min(max(u, -saturation), saturation)
    return control


@pytest.mark.parametrize("controller", ["pid", "model_based"])
@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_closed_loop_matches_the_reference(furuta_build, controller, precision):
    """The generated controller's closed loop (ideal measurement, 3 s, one C call) against the
    reference plant under the reference's controller: the pendulum's angles agree to 1e-9 rad in
    double (1e-3 rad in float), and the loop tracks (its RMS error is the reference's)."""
    _kit, sim = furuta_build
    params = sim.default_params(controller, precision)
    n = 3000
    got = sim.run(controller, sim.options(theta=_theta(furuta_build), x0=(0.0, 0.0, 0.0, 0.0), period=T), n,
                  params, precision)
    gains = {k: float(getattr(params, k)) for k in ("kp", "kd", "saturation")}
    if controller == "pid":
        law = _pid(gains["kp"], gains["kd"], float(params.ki), gains["saturation"])
    else:
        law = _model_based(gains["kp"], gains["kd"], float(params.delta), float(params.alpha),
                           float(params.theta_y), gains["saturation"])
    _t, xs, us = ref.simulate(law, ref.qube_servo2(), (0.0, 0.0, 0.0, 0.0), float(params.ref_amplitude),
                              float(params.ref_frequency), T, n, substeps=1)
    tolerance = 1e-9 if precision == "f64" else 1e-3
    assert np.abs(got["q"][:, 0] - xs[:, 0]).max() < tolerance
    assert np.abs(got["tau"] - np.clip(us, -10, 10)).max() < (1e-6 if precision == "f64" else 5e-2)
    late = got["t"] > 1.0
    e_rms = math.sqrt(np.mean(got["y"][late] ** 2))
    assert e_rms < 0.5 * float(params.ref_amplitude)  # it tracks: well below the reference's amplitude


def test_run_many_is_one_call_with_its_summary(furuta_build):
    """run_many: three runs (theta x 0.9, 1, 1.1) in one C call; the summary's window RMS and
    maxima are the logs'."""
    _kit, sim = furuta_build
    theta = np.array(_theta(furuta_build))
    opts = [sim.options(theta=tuple(theta * s), x0=(0.0, 0.0, 0.0, 0.0), period=T,
                        counts={"pendulum": 2048, "arm": 2048}) for s in (0.9, 1.0, 1.1)]
    out = sim.run_many("model_based", opts, 2000, window=(1.0, math.inf))
    for i in range(3):
        y = out["y"][i][out["t"][i] >= 1.0]
        assert out["e1_rms"][i] == pytest.approx(math.sqrt(np.mean(y ** 2)), rel=1e-12)
        assert out["e1_max"][i] == np.abs(y).max()
        assert out["actuated_speed_peak"][i] == np.abs(out["dq"][i][:, 1]).max()
    assert out["finite"].all() and (out["faults"] == 0).all()


@pytest.mark.parametrize("change, message", [
    ({"theta": (0.02, 0.01, 0.2, 0.3, 0.08, -1.0)}, r"theta theta6 = -1.0: expected in \[0.0, 1000.0\]"),
    ({"coulomb": (0.0, -0.1)}, r"coulomb: expected a finite number >= 0"),
    ({"counts": {"pendulum": 2048}}, r"counts: expected one entry per channel \['pendulum', 'arm'\]"),
    ({"period": 0.0}, r"period: expected a positive finite number"),
    ({"x0": (0.0, 0.0, 0.0)}, r"x0: expected 4 number"),
])
def test_bad_options_are_named(furuta_build, change, message):
    _kit, sim = furuta_build
    options = {"theta": _theta(furuta_build), "x0": (0.0, 0.0, 0.0, 0.0), "period": T, **change}
    with pytest.raises(ValueError, match=message):
        sim.options(**options)


def test_the_generic_kernel_reproduces_the_iwp_coefficient_form(c_build, tmp_path):
    """codegen/plant_kernels.py on the IWP's PlantModel (M constant, solved by LDL^T in the kernel)
    gives the x' of generated/plant/'s coefficient form (codegen/plant.py) to rounding, Coulomb
    levels included: the generic path is the IWP's model, not another one."""
    import subprocess
    from codegen import plant_kernels, spec_schema
    from derive import plants
    files = plant_kernels.plant_files_for(plants.load("iwp"), spec_schema.ConfigRef("x", "0" * 64, "x"))
    for path, text in files:
        (tmp_path / path.split("/")[-1]).write_text(text)
    library = tmp_path / "libgeneric.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Werror", "-ffp-contract=off",
                    str(tmp_path / "iwp_plant_f64.c"), "-o", str(library), "-lm"],
                   check=True)
    PD = ctypes.POINTER(ctypes.c_double)
    generic = ctypes.CDLL(str(library), mode=ctypes.RTLD_LOCAL).iwp_plant_f64_derivative
    shipped = ctypes.CDLL(str(c_build / "libiwp_f64.so"), mode=ctypes.RTLD_LOCAL).iwp_plant_f64_derivative
    rng = np.random.default_rng(25)
    for fn in (generic, shipped):
        fn.restype, fn.argtypes = None, [PD, ctypes.c_double, PD, PD, ctypes.c_double, PD]
    worst = 0.0
    for _ in range(50):
        theta = np.array([0.377, 0.0126, 0.0018, 0.84, 0.0105]) * rng.uniform(0.8, 1.2, 5)
        x, coulomb, tau = rng.uniform(-3, 3, 4), rng.uniform(0, 0.05, 2), rng.uniform(-10, 10)
        out = [np.zeros(4), np.zeros(4)]
        for fn, xd in zip((generic, shipped), out):
            fn(theta.ctypes.data_as(PD), 9.81, coulomb.ctypes.data_as(PD), x.ctypes.data_as(PD), tau,
               xd.ctypes.data_as(PD))
        worst = max(worst, float(np.max(np.abs(out[0] - out[1]) / (1 + np.abs(out[1])))))
    assert worst < 1e-12


def test_the_furuta_sweep_runs_on_its_simulator(furuta_build, tmp_path):
    """configs/sweeps/furuta-robustness.toml whole (8 samples x pid, model_based: 16 closed loops of
    10 s, one C call per controller) on the plant's simulator: the inputs are the Furuta's (theta1..6,
    the arm's encoder), every row is finite and fault-free, and the model-based law tracks better
    than the PID on every sample, as on the nominal plant (results/furuta/e1.md)."""
    import pyarrow.dataset as pds
    from simulation import plant_sweep, sweep, sweep_spec
    kit, sim = furuta_build
    study = sweep_spec.load_sweep("configs/sweeps/furuta-robustness.toml")
    assert [i.key for i, _ in study.inputs] == [*(f"plant.theta{i}" for i in range(1, 7)),
                                                 "encoder.pendulum_phase", "encoder.arm_phase"]
    lib = plant_sweep.SweepLibrary(kit, sim=sim)
    table = pds.dataset(str(sweep.run_sweep(study, tmp_path / "out", lib=lib, progress=False))).to_table().to_pandas()
    assert len(table) == 16 and table["finite"].all() and (table["faults"] == 0).all()
    e1 = table.pivot(index="run", columns="controller", values="e1_rms")
    assert (e1["model_based"] < e1["pid"]).all()
    with pytest.raises(ValueError, match="M\\(q\\) is not positive definite"):
        lib.check_options({**lib.base_options(study.base), "theta": (0.0266, 0.01, 0.242, 0.31, 0.0814, 0.05)})


def test_excite_record_identify_the_furuta_plant(furuta_build, tmp_path):
    """iwp excite / record / identify's steps for the Furuta (simulation/plant_identify.py): a 15 s
    multisine scaled on the plant (swing <= 0.5 rad, |tau| <= 8 V), recorded through 2048-count
    encoders with unlucky phases, identifies theta1..6 within 1 % of the simulated plant's (measured
    0.5 % worst), and the identified plant replays the log's pendulum within 5 % NRMSE."""
    from codegen import config as config_module
    from simulation import plant_identify, rig_log
    _kit, sim = furuta_build
    cfg = config_module.load_config("configs/furuta.toml")
    plan = plant_identify.design(sim, cfg, duration=15.0)
    assert plan.swing <= 0.5 and np.abs(plan.tau).max() <= 8.0 + 1e-12
    log_path = plant_identify.record_simulated(sim, cfg, plant_identify.write_plan(plan, tmp_path), tmp_path / "log.csv",
                                               phase=(0.3, 0.7))
    log = rig_log.read_log(log_path)
    result = plant_identify.identify(sim, [log], gravity=cfg.plant.gravity)
    assert np.abs(result.theta / np.array(cfg.plant.theta) - 1).max() < 0.01
    assert plant_identify.validate(sim, result, log) < 0.05


def test_a_plant_run_loads_neither_sympy_nor_casadi(furuta_build):
    """The plant's simulator, its sweep library and identification import neither SymPy nor CasADi
    (a fresh process; the kit is built, so no generation)."""
    import subprocess
    import sys
    kit, sim = furuta_build
    script = (f"import sys\nfrom simulation import plant_sim, plant_sweep, plant_identify\n"
              f"sim = plant_sim.load({str(sim.path)!r}, {str(kit / 'plant.spec.json')!r}, "
              f"{[str(p) for p in sorted(kit.glob('*/*.spec.json'))]!r})\n"
              "opt = sim.options(theta=(0.0266, 0.01, 0.242, 0.31, 0.0814, 0.0263), x0=(0, 0, 0, 0), period=1e-3)\n"
              "assert sim.run('model_based', opt, 100)['t'].size == 100\n"
              "print('LOADED', sorted(m for m in sys.modules if m.split('.')[0] in ('sympy', 'casadi')))\n")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "LOADED []" in result.stdout


def test_identify_a_furuta_log_refuses_the_iwps_pendulum_zero(furuta_build, tmp_path, capsys):
    """iwp identify --config furuta: --pendulum-zero (the IWP's upright/hanging) is refused with the
    reason (the Furuta's count 0 is its own q1 = 0), before any fit."""
    from app import cli
    kit, _sim = furuta_build
    log = tmp_path / "log.csv"
    log.write_text("t,q1,q2,tau\n" + "".join(f"{k * 1e-3:.6f},0.0,0.0,0.0\n" for k in range(200)))
    code = cli.main(["identify", "--config", "configs/furuta.toml", "--kit", str(kit), "--log", str(log),
                     "--pendulum-zero", "hanging", "--out", str(tmp_path / "id")])
    assert code == cli.EXIT_BAD_LOG
    assert "--pendulum-zero hanging: the IWP's option" in capsys.readouterr().err


def test_plant_simulator_inputs_are_named(furuta_build):
    """open_loop_many and run_many name what is wrong with their arrays and controllers."""
    _kit, sim = furuta_build
    opt = sim.options(theta=_theta(furuta_build), x0=(0.0, 0.0, 0.0, 0.0), period=T)
    with pytest.raises(ValueError, match=r"tau: expected \(2, n_steps\) inputs"):
        sim.open_loop_many([opt, opt], np.zeros((3, 10)))
    with pytest.raises(ValueError, match="tau: expected finite inputs"):
        sim.open_loop(opt, [0.0, math.nan])
    with pytest.raises(ValueError, match=r"no closed loop for 'rac' in f64"):
        sim.run("rac", opt, 10)
    with pytest.raises(ValueError, match=r"params: expected 2 \(one per run\), got 1"):
        sim.run_many("pid", [opt, opt], 10, [sim.default_params("pid")])
