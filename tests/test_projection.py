"""The projection of the adaptive estimates (issue 12, C3; beyond the paper, off by default).

configs/projection.toml turns it on with an aggressive Gamma (RAC) and N (NNC); the library built
from it (conftest.projection_build) must keep every estimate in its box, report STATUS_PROJECTED
exactly on the steps where the clip acts, and track. Off (every other config) the generated C is
the paper's law: no projection field, no status bit, no clip (and tests/test_golden.py holds the
C byte for byte). The status bit, the box fields and their intervals are read from the specs.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from codegen import config as config_module, param_ranges
from simulation import binding

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference as R  # noqa: E402

ADAPTIVE = ("rac", "nnc")
PRECISIONS = ("f32", "f64")


def bit(spec, name):
    return next(b["value"] for b in spec["status_bits"] if b["name"] == name)


def box(lib, controller, params):
    """(lower ends, upper ends) of the projection box, from the spec's projection entry."""
    projection = lib.spec(controller)["adaptive"]["projection"]
    n = lib.num_adaptive(controller)

    def end(b):
        value = np.asarray(getattr(params, b["param"])[:] if b["indexed"] else [getattr(params, b["param"])] * n)
        return -value if b["negate"] else value
    return end(projection["lower"]), end(projection["upper"])


@pytest.fixture(scope="module")
def runs(projection_build):
    _, cfg, libs = projection_build
    out = {}
    for precision in PRECISIONS:
        for controller in ADAPTIVE:
            lib = libs[precision]
            params = lib.params_from_config(controller, cfg)
            log = lib.run(controller, binding.sim_options_from_config(cfg, ideal=True),
                          binding.steps_from_config(cfg), params=params)
            out[precision, controller] = (lib, params, log)
    return out


# --- off: the paper's law ------------------------------------------------------------------------

@pytest.mark.parametrize("controller", ADAPTIVE)
def test_off_by_default_the_generated_code_has_no_projection(repo, controller):
    for precision in PRECISIONS:
        stem = repo / "generated" / controller / f"iwp_{controller}_{precision}"
        spec = json.loads(stem.with_suffix(".spec.json").read_text())
        assert spec["adaptive"]["projection"] is None
        assert "STATUS_PROJECTED" not in [b["name"] for b in spec["status_bits"]]
        assert {"key": f"{controller}.projection", "value": False, "fixes": "layout"} in spec["code_keys"]
        for suffix in (".c", ".h"):
            text = (repo / "generated" / controller / (stem.name + suffix)).read_text()
            assert "PROJECTED" not in text and "Projection" not in text and "w_hat_bound" not in text


def test_the_same_config_with_projection_off_renders_the_paper_law(repo):
    """Switching the projection off in configs/projection.toml renders exactly the C of that config
    without the box: no field, no clip (the C of the shipped configs is test_golden's)."""
    import dataclasses
    from codegen import c_printer, controllers, generate
    on = config_module.load_config(repo / "configs" / "projection.toml")
    off = dataclasses.replace(on, rac=dataclasses.replace(on.rac, projection=False, theta_hat_box=None),
                              nnc=dataclasses.replace(on.nnc, projection=False, w_hat_bound=None))
    f64 = next(p for p in c_printer.PRECISIONS if p.name == "f64")
    for build in (controllers.rac, controllers.nnc):
        c_on = next(v for k, v in generate.controller_files(on, build(on), f64) if k.endswith(".c"))
        c_off = next(v for k, v in generate.controller_files(off, build(off), f64) if k.endswith(".c"))
        assert "STATUS_PROJECTED" in c_on and "PROJECTED" not in c_off and "Projection" not in c_off


# --- on: the estimates stay in the box, the bit says when the clip acts, the loop tracks ---------

@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("controller", ADAPTIVE)
def test_the_estimates_stay_in_the_box(runs, controller, precision):
    lib, params, log = runs[precision, controller]
    lower, upper = box(lib, controller, params)
    a = log["adaptive"]
    assert (a >= lower).all() and (a <= upper).all()
    assert not (log["status"] & binding.FAULT_MASK).any()


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("controller", ADAPTIVE)
def test_the_bit_is_reported_exactly_on_the_steps_the_clip_acts(runs, controller, precision):
    """A clipped step leaves an estimate exactly on a face of the box; an update inside it (or one
    landing on a face from inside, which never happens in these runs) does not."""
    lib, params, log = runs[precision, controller]
    lower, upper = box(lib, controller, params)
    a_next = log["adaptive"][1:]
    on_face = ((a_next == lower) | (a_next == upper)).any(axis=1)
    projected = (log["status"][:-1] & bit(lib.spec(controller), "STATUS_PROJECTED")) != 0
    assert projected.sum() > 50          # the aggressive gains push the estimates out, often
    assert np.array_equal(projected, on_face)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_bit_on_single_steps(projection_build, precision):
    """batch_step_full from an estimate on the upper face: an outward rate is clipped (bit), an
    inward one is not; an estimate inside stays unclipped."""
    _, cfg, libs = projection_build
    lib = libs[precision]
    params = lib.params_from_config("rac", cfg)
    lower, upper = box(lib, "rac", params)
    projected = bit(lib.spec("rac"), "STATUS_PROJECTED")
    # Phi = [qd'', q1', -q2', -g sin q1] and rate_4 = gamma4 Phi_4 s: q1 = pi/2 gives Phi_4 = -g,
    # so s < 0 drives theta_hat4 up (outward at the upper face) and s > 0 down (inward).
    x_out = [np.pi / 2, 0.0, 0.0, np.pi / 2 - 0.01, 0.0, 0.0]   # y = -0.01, s < 0
    x_in = [np.pi / 2, 0.0, 0.0, np.pi / 2 + 0.01, 0.0, 0.0]
    at_face = np.array([0.3, 0.004, 0.01, upper[3]])
    inside = np.array([0.3, 0.004, 0.01, 2.0])
    out = lib.batch_step_full("rac", np.array([x_out, x_in, x_out]), np.array([at_face, at_face, inside]),
                              params=params)
    assert [bool(s & projected) for s in out["status"]] == [True, False, False]
    assert out["A_next"][0, 3] == upper[3] and out["A_next"][1, 3] < upper[3] and out["A_next"][2, 3] > 2.0


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("controller", ADAPTIVE)
def test_the_projected_loop_tracks(runs, controller, precision):
    """rms(y) over 5..10 s, Table 2's measure; the RAC's aggressive Gamma without the projection (the
    numpy reference, which has no such library) loses the trajectory."""
    _, _, log = runs[precision, controller]
    window = (log["t"] >= 5.0 - 1e-9) & (log["t"] <= 10.0 + 1e-9)
    rms = float(np.sqrt(np.mean(log["y"][window] ** 2)))
    # measured (f64 and f32, ideal measurements): rac 2.6e-5 rad, nnc 0.0173 rad
    assert rms < {"rac": 1e-4, "nnc": 0.03}[controller]


def test_without_the_projection_the_aggressive_gamma_loses_the_trajectory(projection_build):
    _, cfg, _ = projection_build
    rp = dict(R.load(cfg), theta_hat_box=None)
    log = R.simulate("rac", rp, rp["n_steps"], ideal=True)
    assert R.rms(log) > 0.01            # measured 0.051 rad (against 2.6e-5 projected)
    assert log["adaptive"][:, 3].min() < -10   # theta_hat4 = theta4 estimate far below 0


# --- the box's fields: declared in the spec, checked by init -------------------------------------

@pytest.mark.parametrize("controller, fields", [("rac", ("theta_hat_min", "theta_hat_max")),
                                                ("nnc", ("w_hat_bound",))])
def test_the_box_fields_carry_the_param_ranges_intervals(projection_build, controller, fields):
    _, _, libs = projection_build
    spec = libs["f64"].spec(controller)
    params = {p["name"]: p for p in spec["params"]}
    for name in fields:
        iv = param_ranges.PARAMETER_INTERVALS[name]
        assert params[name]["interval"]["lower"] == iv.low and params[name]["interval"]["upper"] == iv.high
    assert spec["adaptive"]["projection"]["status_bit"] == "STATUS_PROJECTED"


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("controller, overrides, problem", [
    ("rac", {"theta_hat_min": [0.2, 0.0, 0.005, 2.8]}, r"theta_hat_min\[i\] < theta_hat_max\[i\]"),
    ("rac", {"theta_hat_max": [0.25, 0.01, 0.02, 2.8]}, r"theta_hat0\[i\] <= theta_hat_max\[i\]"),
    ("rac", {"theta_hat_min": [-2e3, 0.0, 0.005, 1.9]}, r"theta_hat_min\[0\] = -2000 must be"),
    ("nnc", {"w_hat_bound": 0.0}, r"w_hat_bound = 0 must be"),
    ("nnc", {"w_hat_bound": 1e4}, r"w_hat_bound = 10000 must be"),
])
def test_init_refuses_a_bad_box(projection_build, precision, controller, overrides, problem):
    _, cfg, libs = projection_build
    lib = libs[precision]
    params = lib.params_from_config(controller, cfg, **overrides)
    assert lib.check_params(controller, params) == bit(lib.spec(controller), "FAULT_BAD_PARAMS")
    with pytest.raises(ValueError, match=problem):
        lib.controller(controller, params)


def test_a_library_without_projection_refuses_a_config_with_it(repo, c_build):
    lib = binding.load("f64")
    with pytest.raises(ValueError, match=r"another layout.*rac.projection = True there, False in the library"):
        lib.params_from_config("rac", repo / "configs" / "projection.toml")


# --- the config side: the box must keep the Lyapunov argument ------------------------------------

def _edited(repo, tmp_path, old, new):
    text = (repo / "configs" / "projection.toml").read_text()
    assert old in text
    path = tmp_path / "configs" / "x.toml"
    path.parent.mkdir()
    (tmp_path / "configs" / "plants.toml").write_text((repo / "configs" / "plants.toml").read_text())
    path.write_text(text.replace(old, new))
    return path


def test_a_box_without_the_plants_theta_is_refused(repo, tmp_path):
    path = _edited(repo, tmp_path, "[1.9, 2.8]]", "[1.9, 2.3]]")   # theta4 = 2.356
    with pytest.raises(config_module.ConfigError, match=r"rac.theta_hat_box: expected the plant's theta4 inside "
                                                        r"its rac.theta_hat_box \[1.9, 2.3\] .*, got the plant's "
                                                        r"theta4 = 2.356"):
        config_module.load_config(path)


def test_a_w_hat_bound_below_mu_is_refused(repo, tmp_path):
    path = _edited(repo, tmp_path, "w_hat_bound = 3.0", "w_hat_bound = 0.5")
    with pytest.raises(config_module.ConfigError, match=r"nnc.w_hat_bound: expected w_hat_bound >= mu"):
        config_module.load_config(path)


def measure():  # pragma: no cover - run by hand: python tests/test_projection.py
    """Print what README's projection section quotes: per controller and precision the steps the
    clip acted on, rms(y) over 5..10 s, the estimates' range; the same without the projection."""
    import tempfile
    from conftest import REPO, build_projection_library
    with tempfile.TemporaryDirectory() as tmp:
        cfg, libs = build_projection_library(REPO, Path(tmp) / "kit")
        for precision in PRECISIONS:
            for controller in ADAPTIVE:
                lib = libs[precision]
                log = lib.run(controller, binding.sim_options_from_config(cfg, ideal=True),
                              binding.steps_from_config(cfg), params=lib.params_from_config(controller, cfg))
                projected = (log["status"] & bit(lib.spec(controller), "STATUS_PROJECTED")) != 0
                window = (log["t"] >= 5.0 - 1e-9) & (log["t"] <= 10.0 + 1e-9)
                print(f"{controller} {precision}: projected on {projected.sum()} of {len(projected)} steps, "
                      f"rms(y) 5..10 s = {np.sqrt(np.mean(log['y'][window] ** 2)):.3g} rad, estimates in "
                      f"[{log['adaptive'].min():.4g}, {log['adaptive'].max():.4g}]")
        rp = dict(R.load(cfg), theta_hat_box=None, w_hat_bound=None)
        for controller in ADAPTIVE:
            log = R.simulate(controller, rp, rp["n_steps"], ideal=True)
            print(f"{controller} without the projection (numpy reference): rms(y) 5..10 s = {R.rms(log):.3g} rad, "
                  f"estimates in [{log['adaptive'].min():.4g}, {log['adaptive'].max():.4g}]")


if __name__ == "__main__":
    measure()
