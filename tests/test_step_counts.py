"""The counter and tick API (_step_counts, issue 9.1): modular count differences, missed ticks,
the q1 window, the NCO reference, the fault contract, and the evidence that a closed loop is the
same bit for bit wherever the counters and the tick start (c_runtime/host/counts_loop.c)."""
import ctypes
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.config import load_config
from codegen.controllers import CONTROLLER_NAMES
from simulation import binding

PRECISIONS = ("f32", "f64")
CASES = [(c, p) for c in CONTROLLER_NAMES for p in PRECISIONS]
INT32_MAX = 2**31 - 1


def _controller(precision, name="rac", **changes):
    lib = binding.load(precision)
    kind = lib.controller(name)._kind
    params = lib.default_params(name)
    for key, value in changes.items():
        setattr(params, key, value)
    return binding.Controller(kind, params)


def _state_bytes(ctl):
    return bytes(ctl.state)


def _but_counter(ctl):
    """The state's bytes with consecutive_faults blanked (a fault moves only it), and the counter."""
    raw = bytearray(bytes(ctl.state))
    field = type(ctl.state).consecutive_faults
    raw[field.offset:field.offset + field.size] = bytes(field.size)
    return bytes(raw), ctl.state.consecutive_faults


def test_the_first_reading_starts_the_trajectory_and_q1_sits_in_the_window_around_b(c_build):
    for precision in PRECISIONS:
        ctl = _controller(precision, pendulum_zero_count=-777)
        cpr = ctl.params.pendulum_counts_per_rev
        b = ctl.params.ref_offset
        # hanging (q1 = pi) five turns away from the zero count: still q1 = pi in [b - pi, b + pi)
        _, status, out = ctl.step_counts(-777 + 5 * cpr + cpr // 2, 12345, 99)
        assert status & binding.FAULT_MASK == 0
        assert b - math.pi <= out["x"][0] < b + math.pi
        assert out["x"][0] == pytest.approx(math.pi, abs=1e-6)
        assert out["x"][3] == pytest.approx(b, abs=1e-6)  # qd at phase 0: a sin(0) + b


def test_a_wrapping_counter_gives_the_speed_of_the_counts_it_moved(c_build):
    for bits, before, after in ((16, 65530, 5), (32, INT32_MAX - 5, INT32_MAX + 6)):
        ctl = _controller("f64", counter_bits=bits)
        ref = _controller("f64", counter_bits=bits)
        ctl.step_counts(2000, before, 0)
        ref.step_counts(2000, 100, 0)
        _, s1, out = ctl.step_counts(2000, after, 1)
        _, s2, expected = ref.step_counts(2000, 111, 1)
        assert s1 == s2 == 0 or (s1 & binding.FAULT_MASK) == 0
        assert out["x"][2] == expected["x"][2] > 0  # +11 counts either way


def test_a_missed_tick_is_a_longer_interval_not_a_speed(c_build):
    ctl = _controller("f64")
    p = ctl.params
    steps = int(1.5 * p.max_wheel_speed * p.period * p.wheel_counts_per_rev / (2 * math.pi))
    ctl.step_counts(2000, 0, 10)
    # one period could not move this far (a jump), two periods can: the speed is over 2 T
    _, status, out = ctl.step_counts(2000, steps, 12)
    assert status & binding.FAULT_MASK == 0
    gain = 1.0 - math.exp(-2.0 * math.pi * p.velocity_cutoff_hz * p.period)
    raw = steps * 2.0 * math.pi / p.wheel_counts_per_rev / (2 * p.period)
    assert out["x"][2] == pytest.approx(gain * raw, rel=1e-12)
    # the reference advanced by two ticks
    inc = ctl.state.ref_phase_increment
    assert ctl.state.ref_phase == (2 * inc) % 2**32
    jumped = _controller("f64")
    jumped.step_counts(2000, 0, 10)
    before, faults = _but_counter(jumped)
    _, status, out = jumped.step_counts(2000, steps, 11)
    assert status == binding.FAULT_ENCODER_JUMP and out["tau"] == 0.0
    assert _but_counter(jumped) == (before, faults + 1)


def test_a_tick_that_did_not_advance_is_refused_and_one_past_half_the_counter_reprimes(c_build):
    """Issue 19: a step over more ticks than the counters resolve (tick_span) re-primes instead of
    faulting (it used to latch FAULT_TICK until _reset)."""
    ctl = _controller("f32", counter_bits=16)
    p = ctl.params
    ctl.step_counts(2000, 0, 7)
    before, faults = _but_counter(ctl)
    _, status, out = ctl.step_counts(2000, 0, 7)
    assert status == binding.FAULT_TICK and out["tau"] == 0.0
    assert _but_counter(ctl) == (before, faults + 1)
    # a valid wheel step over this many periods could wrap half of a 16-bit counter
    ambiguous = math.ceil((2**15 - 1) * 2 * math.pi / p.wheel_counts_per_rev / (p.max_wheel_speed * p.period))
    assert ctl.state.tick_span == ambiguous - 1
    resolvable = _controller("f32", counter_bits=16)
    resolvable.step_counts(2000, 0, 7)
    _, status, _ = resolvable.step_counts(2000, 0, 7 + ambiguous - 1)
    assert status & (binding.FAULT_MASK | binding.STATUS_REPRIMED) == 0
    _, status, out = ctl.step_counts(2000, 0, 7 + ambiguous)
    assert status & binding.FAULT_MASK == 0 and status & binding.STATUS_REPRIMED
    assert ctl.state.tick_prev == 7 + ambiguous and list(ctl.estimator()[1]) == [0.0, 0.0]
    # the tick itself wraps: 2^32 - 1 -> 0 is one period
    ctl = _controller("f32")
    ctl.step_counts(2000, 0, 2**32 - 1)
    _, status, _ = ctl.step_counts(2000, 1, 0)
    assert status & binding.FAULT_MASK == 0 and ctl.state.tick_prev == 0


def test_a_fault_leaves_every_field_as_it_was_and_the_next_reading_spans_the_gap(c_build):
    """The fault contract for _step_counts: nothing moves but consecutive_faults."""
    for precision in PRECISIONS:
        ctl = _controller(precision, "nnc")
        for k in range(5):
            ctl.step_counts(2000 + k, 3 * k, k)
        before, faults = _but_counter(ctl)
        _, status, _ = ctl.step_counts(2000 + 400, 15, 5)  # 400 pendulum counts in one period
        assert status == binding.FAULT_ENCODER_JUMP
        assert _but_counter(ctl) == (before, faults + 1)
        _, status, _ = ctl.step_counts(2000 + 6, 18, 6)
        assert status & binding.FAULT_MASK == 0 and ctl.state.tick_prev == 6


def test_the_nco_reference_is_the_specs_increment_and_wraps_exactly(c_build):
    for precision in PRECISIONS:
        ctl = _controller(precision, "pid")
        spec = ctl._kind.spec
        nco = spec["reference_nco"]
        assert ctl.state.ref_phase_increment == nco["increment"]
        assert abs(nco["frequency_error"]) <= 2 * nco["quantisation_bound"] + 2e-7 * abs(nco["frequency"])
        # the realised omega the header states is the one the state keeps (rounded to its precision,
        # with T in it: in float T itself is 5e-8 off)
        period = next(p["default"][0] for p in spec["params"] if p["name"] == "period")
        omega = nco["realised_frequency"]
        assert omega == pytest.approx(2 * math.pi * nco["increment_signed"] / (2**32 * period), rel=1e-15)
        assert ctl.state.ref_frequency_nco == pytest.approx(omega, rel=2e-7 if precision == "f32" else 1e-15)
        a, b = ctl.params.ref_amplitude, ctl.params.ref_offset
        tol = 2e-6 if precision == "f32" else 1e-12
        start = 2**32 - 3
        ctl.step_counts(2000, 0, start)
        for k in range(1, 7):  # across the tick's wrap
            _, status, out = ctl.step_counts(2000, 0, (start + k) % 2**32)
            phi = 2 * math.pi * ((k * nco["increment"]) % 2**32) / 2**32
            assert out["x"][3] == pytest.approx(a * math.sin(phi) + b, abs=tol)
            # qd', qd'' with the realised omega: the derivatives of qd along the phase the NCO advances
            assert out["x"][4] == pytest.approx(a * omega * math.cos(phi), abs=omega * tol)
            assert out["x"][5] == pytest.approx(-a * omega**2 * math.sin(phi), abs=omega**2 * tol)


def test_the_specs_nco_mirror_is_the_cs_phase_step_for_any_omega_and_period(c_build):
    """The C multiplies the spec's factors (derive/reference.py nco_phase_step_factors) in its
    precision; the mirror folds the same list: equal steps over random omega and T, where in float
    the rounding of each product decides the last count."""
    from codegen import spec as spec_module
    rng = np.random.default_rng(7)
    for precision in PRECISIONS:
        ctl = _controller(precision, "pid")
        factors = ctl._kind.spec["reference_nco"]["factors"]
        real = ctl._kind.spec["real"]
        for _ in range(200):
            values = {"ref_frequency": float(rng.uniform(-60.0, 60.0)), "period": float(rng.uniform(2e-4, 5e-3))}
            params = ctl.params
            params.ref_frequency, params.period = values["ref_frequency"], values["period"]
            ctl.set_params(params)
            f = np.float32 if real == "float" else np.float64
            stored = {k: float(f(v)) for k, v in values.items()}  # what the params struct holds
            step = spec_module.nco_phase_step(factors, stored, real)
            assert ctl.state.ref_phase_increment == step % 2**32, (precision, values)


def test_qd_derivatives_follow_the_realised_omega_not_the_configured_one(c_build):
    """In double the configured omega would put qd' off by a (realised - configured) cos(phi),
    far above rounding: the step's qd' is the realised omega's."""
    ctl = _controller("f64", "pid")
    nco = ctl._kind.spec["reference_nco"]
    a = ctl.params.ref_amplitude
    ctl.step_counts(2000, 0, 0)
    _, _, out = ctl.step_counts(2000, 0, 1)  # phi = 2 pi n / 2^32, cos(phi) ~ 1
    phi = 2 * math.pi * nco["increment"] / 2**32
    assert abs(a * nco["frequency_error"] * math.cos(phi)) > 1e6 * 1e-15 * abs(a * nco["frequency"])
    assert out["x"][4] == pytest.approx(a * nco["realised_frequency"] * math.cos(phi), rel=1e-14)
    assert out["x"][4] != pytest.approx(a * nco["frequency"] * math.cos(phi), rel=1e-9)


def test_set_params_recomputes_the_nco_step_and_its_realised_omega(c_build):
    """The increment and the omega qd' and qd'' use are derived from the params, so a new omega
    by _set_params moves both (and the fault contract lists both as set_params moves)."""
    for precision in PRECISIONS:
        ctl = _controller(precision, "pid")
        assert {"ref_phase_increment", "ref_frequency_nco"} <= set(
            ctl._kind.spec["fault_contract"]["set_params_moves"])
        params = binding.load(precision).default_params("pid")
        params.ref_frequency = 3.0
        ctl.set_params(params)  # raises if refused
        n = ctl.state.ref_phase_increment
        n = n - 2**32 if n >= 2**31 else n
        # round(omega T 2^32 / (2 pi)), computed in the build's precision
        assert abs(n - 3.0 * ctl.params.period * 2**32 / (2 * math.pi)) <= 0.5 + 2e-7 * abs(n)
        realised = 2 * math.pi * n / (2**32 * ctl.params.period)
        assert ctl.state.ref_frequency_nco == pytest.approx(realised, rel=2e-7 if precision == "f32" else 1e-15)


def test_step_counts_before_init_and_bad_counter_parameters_are_refused(c_build):
    for precision in PRECISIONS:
        lib = binding.load(precision)
        kind = lib.controller("model_based")._kind
        state, out = kind.State(), kind.Output()
        status = kind.fn["step_counts"](ctypes.byref(state), 0, 0, 0, ctypes.byref(out))
        assert status == binding.FAULT_NOT_INITIALISED
        for field, value in (("counter_bits", 7), ("counter_bits", 33), ("pendulum_counts_per_rev", 0),
                             ("wheel_counts_per_rev", 2**24 + 1)):
            params = lib.default_params("model_based")
            setattr(params, field, value)
            assert kind.fn["check_params"](ctypes.byref(params)) == binding.FAULT_BAD_PARAMS, field
            assert any(field in problem for problem in binding.param_problems(kind, params)), field


# --- the closed loop from anywhere: bit-identical ------------------------------------------

def _plant_args(repo, config=None):
    cfg = load_config(config if config is not None else repo / "configs" / "paper.toml")
    i = cfg.initial
    return [repr(float(v)) for v in (*cfg.plant.theta, cfg.plant.gravity, i.q1, i.q2, i.dq1, i.dq2)]


def build_loop(repo, controller, precision, folder, opt="-O2", kit=None):
    """c_runtime/host/counts_loop.c against one generated controller of kit (generated/ by default):
    the executable."""
    kit = Path(kit) if kit is not None else repo / "generated"
    spec = binding.read_specs(kit, binding.read_manifest(kit), precision)[controller]
    exe = folder / f"counts_loop_{controller}_{precision}"
    subprocess.run(["gcc", "-std=c99", opt, "-ffp-contract=off", "-Wall", "-Wextra", "-Werror",
                    f"-I{kit}/{controller}", f"-I{kit}/plant", f"-I{repo}/c_runtime/target",
                    f"-DIWP_CONTROLLER={controller}", f"-DIWP_PRECISION_TAG={precision}",
                    f"-DIWP_FAULT_MASK={spec['fault_mask']}u", "-include", f"iwp_{controller}_{precision}.h",
                    str(repo / "c_runtime/host/counts_loop.c"), str(kit / f"{controller}/{spec['prefix']}.c"),
                    str(kit / "plant/iwp_plant_f64.c"), "-lm", "-o", str(exe)], check=True)
    return exe


def run_loop(exe, repo, steps, tick0, pendulum0, wheel0, bits, out="-", config=None, coulomb=(0.0, 0.0)):
    """counts_loop on the plant of config (configs/paper.toml by default) with the Coulomb levels
    coulomb (V, pendulum then wheel): its printed lines as a dict."""
    result = subprocess.run([str(exe), str(steps), str(tick0), str(pendulum0), str(wheel0), str(bits),
                             *_plant_args(repo, config), str(out), "counts", *map(repr, map(float, coulomb))],
                            capture_output=True, text=True, check=True)
    return dict(line.rsplit(" ", 1) for line in result.stdout.splitlines())


@pytest.mark.parametrize("controller,precision", CASES)
def test_the_closed_loop_is_bit_identical_wherever_the_tick_and_the_counters_start(repo, tmp_path, controller,
                                                                                   precision):
    """10 s of the paper's loop through _step_counts from tick 0 with the counters at 0, and from
    tick 2^32 - 5000 (it wraps after 5 s) with the counters just below INT32_MAX (32 bits) or
    2^16 (16 bits), wrapping during the run: every status and output byte is the same."""
    exe = build_loop(repo, controller, precision, tmp_path)
    cpr = load_config(repo / "configs" / "paper.toml").measurement.pendulum_counts_per_rev
    for bits, top in ((32, INT32_MAX), (16, 2**16 - 1)):
        base = tmp_path / f"base{bits}.bin"
        moved = tmp_path / f"moved{bits}.bin"
        first = run_loop(exe, repo, 10000, 0, 0, 0, bits, base)
        # hanging, the pendulum counter reads pendulum0 + cpr / 2: 20 counts below the top
        second = run_loop(exe, repo, 10000, 2**32 - 5000, top - cpr // 2 - 20, top - 100, bits, moved)
        assert first == second
        assert int(first["faults"]) == 0
        assert float(first["last_minute_rms"]) < 0.1  # tracking, not just identical
        assert base.read_bytes() == moved.read_bytes(), f"{controller} {precision} {bits}-bit counters"


# --- the portable math wired in (issue 9.2) --------------------------------------------------

def test_every_generated_object_is_free_of_libm_and_both_build_files_forbid_contraction(repo, c_build):
    for controller in CONTROLLER_NAMES:
        for precision in PRECISIONS:
            obj = c_build / "obj" / controller / f"iwp_{controller}_{precision}.o"
            undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout
            assert undefined.split() == [], (obj.name, undefined)
    numerics = (repo / "generated" / "iwp_numerics.mk").read_text()
    assert "-ffp-contract=off" in numerics.split("IWP_NUMERICS_CFLAGS :=")[1].split("\n")[0]
    assert "-ffp-contract=off" in (repo / "generated" / "CMakeLists.txt").read_text()


@pytest.mark.parametrize("flag", ["-ffast-math", "-ffinite-math-only"])
def test_the_headers_refuse_fast_math(repo, tmp_path, flag):
    source = tmp_path / "use.c"
    source.write_text('#include "iwp_nnc_f32.h"\n')
    result = subprocess.run(["gcc", "-std=c99", flag, f"-I{repo}/generated/nnc", "-c", str(source), "-o",
                             str(tmp_path / "use.o")], capture_output=True, text=True)
    assert result.returncode != 0 and "#error" in result.stderr and "iwp:" in result.stderr


def test_the_finite_check_survives_finite_math_only(repo, tmp_path):
    """With the guard taken out of a copy of the header, -ffinite-math-only -O2 still refuses a
    NaN sample: the check reads the bits."""
    header = (repo / "generated/rac/iwp_rac_f32.h").read_text()
    guarded = re.sub(r"#if defined\(__FINITE_MATH_ONLY__\).*?#endif\n", "", header, flags=re.S)
    (tmp_path / "iwp_rac_f32.h").write_text(guarded)
    (tmp_path / "iwp_rac_f32.c").write_text((repo / "generated/rac/iwp_rac_f32.c").read_text())
    (tmp_path / "main.c").write_text(
        '#include "iwp_rac_f32.h"\n#include <stdio.h>\n'
        "int main(void) {\n  iwp_rac_f32_params p; iwp_rac_f32_state s; iwp_rac_f32_output o;\n"
        "  volatile float zero = 0.0f; float nan = zero / zero;\n"
        "  iwp_rac_f32_default_params(&p); iwp_rac_f32_init(&s, &p);\n"
        '  printf("%u\\n", (unsigned)iwp_rac_f32_step(&s, nan, 0.0f, 0.0f, &o));\n  return 0;\n}\n')
    exe = tmp_path / "main"
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffinite-math-only", f"-I{tmp_path}", str(tmp_path / "main.c"),
                    str(tmp_path / "iwp_rac_f32.c"), "-o", str(exe)], check=True,
                   capture_output=True)
    assert int(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout) \
        == binding.FAULT_NONFINITE_INPUT


def test_codegen_math_libm_calls_the_c_library(repo, tmp_path):
    from codegen import backend, generate
    from codegen.config import load_config_text
    from codegen.controllers import pid
    text = (repo / "configs" / "paper.toml").read_text() + '\n[codegen]\nmath = "libm"\n'
    cfg = load_config_text(text, "libm.toml", base_dir=repo / "configs")
    files = dict(generate.controller_files(cfg, pid(cfg), backend.FLOAT))
    source, header = files["pid/iwp_pid_f32.c"], files["pid/iwp_pid_f32.h"]
    assert "#include <math.h>" in source and "sinf(" in source and "iwp_pid_f32_sin(" not in source
    assert "iwp_pid_f32_finite(" in source  # the bit-based check stays
    (tmp_path / "iwp_pid_f32.c").write_text(source)
    (tmp_path / "iwp_pid_f32.h").write_text(header)
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion",
                    "-Wdouble-promotion", "-Werror", "-c", str(tmp_path / "iwp_pid_f32.c"), "-o",
                    str(tmp_path / "pid.o")], check=True)
    undefined = subprocess.run(["nm", "-u", str(tmp_path / "pid.o")], capture_output=True, text=True).stdout.split()
    assert {"expf"} <= set(undefined) and ({"sinf", "sincosf"} & set(undefined))
    assert not {"sin", "exp", "fabs", "cos"} & set(undefined)  # float-pure
