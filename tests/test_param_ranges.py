"""codegen/param_ranges.py: the one place the valid parameter ranges live."""
import math
import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from codegen import param_ranges as pr

ROOT = Path(__file__).resolve().parent.parent


def paper_values():
    """The paper's experiment as C field values (configs/paper.toml, plant paper-fit), plus a
    projection box."""
    return {"period": 0.001, "saturation": 10.0, "gravity": 9.81, "ref_amplitude": 0.25,
            "ref_frequency": 10.0, "ref_offset": math.pi, "velocity_cutoff_hz": 50.0,
            "max_pendulum_speed": 100.0, "max_wheel_speed": 2000.0, "kp": 10.0, "kd": 3.0,
            "ki": 10.0, "alpha": 2.0, "delta": 0.1, "gamma": [0.01, 1e-5, 1e-5, 1.0],
            "theta": [0.377, 0.005, 0.0119, 2.356], "theta_hat0": [0.0] * 4, "kappa": 0.1,
            "n_gain": [1.0] * 10, "v": [0.5] * 50, "max_angle": 1e6, "conditional_integration": 0,
            "pendulum_counts_per_rev": 4000, "wheel_counts_per_rev": 2000, "pendulum_zero_count": 0,
            "counter_bits": 32, "reprime_after_faults": 3,

            # the projection boxes' fields (beyond the paper: not in its experiment)
            "theta_hat_min": [-1.0] * 4, "theta_hat_max": [1.0] * 4, "w_hat_bound": 1.0,
            # the PID's wheel-speed regulation (beyond the paper; configs/rig.toml's gain)
            "wheel_regulation": 3e-5,
            # the model-based friction compensation's Coulomb levels (beyond the paper; test_coulomb's rig)
            "coulomb": [0.01, 0.3]}


def test_intervals_cover_exactly_the_generated_parameter_fields():
    """The C-field rows of the table are exactly the generated fields, and each field's unit (its C
    comment, the kit README) is its row's: no second place states it."""
    from codegen import config, controllers, param_table
    params = []
    for name in ("paper", "projection", "rig"):  # the projection boxes' fields, the wheel regulation's
        cfg = config.load_config(ROOT / "configs" / f"{name}.toml")
        params += [p for c in controllers.all_controllers(cfg) for p in c.params]
    paper = (ROOT / "configs" / "paper.toml").read_text()
    compensated = paper.replace('sign_argument = "s"', 'sign_argument = "s"\nfriction_compensation = true', 1)
    assert compensated != paper
    params += controllers.model_based(config.load_config_text(compensated)).params  # coulomb
    assert set(pr.PARAMETER_INTERVALS) == {p.name for p in params}
    for p in params:
        assert p.unit == param_table.PARAMETERS[p.name].interval.unit != "", p.name


def test_config_only_rows_are_no_c_field():
    """The config-only rows (coulomb's plant level is a C field; mu, dq1, dq2, duration... are not)
    each carry an interval, and none is a C field's name."""
    from codegen import param_table
    config_only = {n for n, r in param_table.PARAMETERS.items() if r.kind == param_table.CONFIG_ONLY}
    assert {"mu", "dq1", "dq2", "duration", "steps", "theta5"} <= config_only
    assert config_only.isdisjoint(pr.PARAMETER_INTERVALS) and set(pr.CONFIG_INTERVALS) == config_only
    assert "coulomb" in pr.PARAMETER_INTERVALS
    with pytest.raises(ValueError, match="kind 'c'"):
        param_table.Parameter("x", None, pr.Interval(0, 1), kind="c")


@pytest.mark.parametrize("table", [pr.PARAMETER_INTERVALS, pr.CONFIG_INTERVALS])
def test_every_bound_is_an_f32_and_every_interval_says_why(table):
    for name, iv in table.items():
        assert iv.low < iv.high, name
        assert pr.representable_f32(iv.low) and pr.representable_f32(iv.high), name
        assert len(iv.why) > 20, name


def test_representable_f32():
    assert pr.representable_f32(0.0) and pr.representable_f32(-1.0)
    assert pr.representable_f32(pr.FLT_MIN) and pr.representable_f32(-pr.FLT_MAX)
    for bad in (1e-50, 1e-40, 1e39, -1e39, math.inf, math.nan):
        assert not pr.representable_f32(bad), bad


def test_interval_contains_and_prints():
    iv = pr.Interval(0.0, 1.0, low_open=True, unit="s", why="test")
    assert not iv.contains(0.0) and iv.contains(1.0) and iv.contains(1e-300)
    assert not iv.contains(math.nan) and not iv.contains(math.inf)
    assert str(iv) == "(0, 1] s"
    assert str(pr.PARAMETER_INTERVALS["period"]) == "[1e-05, 1] s"


def test_constraints_read_only_known_names():
    known = set(pr.PARAMETER_INTERVALS)
    for c in pr.CONSTRAINTS:
        assert set(c.names) <= known, c.expr
        assert len(c.why) > 20, c.expr
    config_names = known | {"pendulum_counts_per_rev", "wheel_counts_per_rev", "dq1", "dq2", "mu", "theta"}
    for c in pr.CONFIG_CONSTRAINTS:
        assert set(c.names) <= config_names, c.expr


def test_the_papers_parameters_satisfy_every_constraint():
    values = paper_values()
    for c in pr.CONSTRAINTS:
        assert pr.evaluate(c.expr, values), c.expr
    for name, iv in pr.PARAMETER_INTERVALS.items():
        v = values[name]
        assert all(iv.contains(x) for x in (v if isinstance(v, list) else [v])), name


@pytest.mark.parametrize("field, value", [("kappa", 1e5), ("n_gain", [1e6] * 10)])
def test_issue_12_c3_divergent_nnc_adaptation_violates_the_euler_bound(field, value):
    values = dict(paper_values(), **{field: value})
    sigma = next(c for c in pr.CONSTRAINTS if c.index_over == "n_gain")
    assert not pr.evaluate(sigma.expr, values)


def test_nyquist_constraint_follows_the_period():
    values = dict(paper_values(), velocity_cutoff_hz=499.0)
    assert pr.evaluate("velocity_cutoff_hz * period < 0.5", values)
    values["period"] = 0.01
    assert not pr.evaluate("velocity_cutoff_hz * period < 0.5", values)


def test_evaluate_arrays_and_chains():
    values = {"a": 1.0, "b": [1.0, 2.0, 3.0], "c": -2.0}
    assert pr.evaluate("b[i] > 0", values)
    assert not pr.evaluate("b[i] > 1", values)  # must hold for every entry
    assert pr.evaluate("b[2] - b[0] >= 2", values)
    assert pr.evaluate("0 < a < b[1] <= max(b[0], b[1], a)", values)
    assert not pr.evaluate("0 < c < a", values)
    assert pr.evaluate("abs(c) / 2 <= min(a, 5)", values)
    assert pr.evaluate("-c > a", values)
    assert not pr.evaluate("a < nan_value", {"a": 1.0, "nan_value": math.nan})


@pytest.mark.parametrize("expr", [
    "a ** 2 < 1", "a < 1 and a > 0", "__import__('os').system('true') < 1", "a.real < 1",
    "exp(a) < 1", "a == 1", "a % 2 < 1", "a", "b[a] < 1", "lambda: 1", "a <", "'x' < a",
    "max() < 1", "abs(a, a) < 1", "i < 1",
])
def test_the_expression_language_refuses_everything_else(expr):
    with pytest.raises(pr.ExpressionError):
        pr.evaluate(expr, {"a": 0.5, "b": [1.0]})


def test_constraints_for_each_controller():
    from codegen import config, controllers
    cfg = config.load_config(ROOT / "configs" / "paper.toml")
    by_name = {c.name: pr.constraints_for(p.name for p in c.params)
               for c in controllers.all_controllers(cfg)}
    exprs = {name: {c.expr for c in cs} for name, cs in by_name.items()}
    assert "kp * period * period < 4 * theta[0]" in exprs["model_based"]  # it carries theta
    assert "kp * period * period < 4 * theta[0]" not in exprs["pid"] | exprs["rac"] | exprs["nnc"]
    assert any(c.index_over == "n_gain" for c in by_name["nnc"])
    assert pr.RAC_CONSTRAINT not in by_name["rac"]  # needs theta1: config loading checks it
    for cs in by_name.values():
        assert "velocity_cutoff_hz * period < 0.5" in {c.expr for c in cs}


def test_names_and_index_over():
    c = pr.Constraint("period * kappa * n_gain[i] * abs(alpha - theta[0]) < 1", "why")
    assert c.names == ("period", "kappa", "n_gain", "alpha", "theta")
    assert c.index_over == "n_gain"
    assert pr.Constraint("theta[0] > 0", "why").index_over is None


def test_to_c_prints_fields_literals_and_functions():
    text = pr.to_c("abs(kp) * period < max(1, kd, theta[3])", "prm", lambda x: f"{x!r}f", suffix="f")
    assert text == "((fabsf(prm->kp) * prm->period) < fmaxf(fmaxf(1.0f, prm->kd), prm->theta[3]))"
    assert pr.to_c("0 < a <= 1", "p") == "(0.0 < p->a) && (p->a <= 1.0)"
    assert pr.to_c("n_gain[i] > 0", "p", index="k") == "(p->n_gain[k] > 0.0)"
    # integer fields are cast where they are operands; half_counter is the C's shift
    assert pr.to_c("x < half_counter(bits) / n", "p", real="float", integers=("bits", "n")) == \
        "(p->x < (((float)(0x80000000u >> (32u - p->bits))) / ((float)p->n)))"
    assert pr.evaluate("x < half_counter(bits)", {"x": 32767.0, "bits": 16})
    assert not pr.evaluate("x < half_counter(bits)", {"x": 32768.0, "bits": 16})
    with pytest.raises(pr.ExpressionError, match="half_counter takes one field name"):
        pr.evaluate("half_counter(2 * bits) > 0", {"bits": 8})


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_to_c_agrees_with_evaluate_when_compiled(tmp_path):
    """Every constraint printed as C and compiled gives evaluate's answer on random values
    (around the paper's, scaled over decades so both outcomes occur)."""
    sizes = {"gamma": 4, "theta": 4, "theta_hat0": 4, "n_gain": 3, "v": 15, "theta_hat_min": 4, "theta_hat_max": 4,
             "coulomb": 2}
    fields = sorted(pr.PARAMETER_INTERVALS)
    rng = random.Random(12)
    base = paper_values()
    base["n_gain"], base["v"] = [1.0] * 3, [0.5] * 15
    cases = []
    # the integer fields as the C structs hold them; counter_bits within its interval (check_params
    # tests it before the constraints that shift by it)
    integers = {"counter_bits": (8, 32), "pendulum_counts_per_rev": (1, 2**24), "wheel_counts_per_rev": (1, 2**24),
                "pendulum_zero_count": (-2**31, 2**31 - 1), "conditional_integration": (0, 1),
                "reprime_after_faults": (1, 1000)}
    for _ in range(200):
        vals = {}
        for f in fields:
            scale = 10 ** rng.uniform(-3, 3)
            b = base[f]
            vals[f] = [x * scale * rng.uniform(0.5, 2) for x in b] if isinstance(b, list) else b * scale
            if f in integers:
                vals[f] = min(max(int(vals[f]), integers[f][0]), integers[f][1])
        vals["counter_bits"] = rng.randint(8, 32)
        cases.append(vals)
    decl = "\n".join(f"  double {f}[{sizes[f]}];" if f in sizes else
                     f"  {'long long' if f in integers else 'double'} {f};" for f in fields)
    checks = []
    for c in pr.CONSTRAINTS:
        body = pr.to_c(c.expr, "p", lambda x: repr(float(x)), integers=tuple(integers))
        if c.index_over:
            n = sizes[c.index_over]
            checks.append(f"{{ int ok = 1; for (int i = 0; i < {n}; ++i) ok = ok && ({body}); "
                          f"printf(\"%d\", ok); }}")
        else:
            checks.append(f"printf(\"%d\", ({body}) ? 1 : 0);")
    inits = []
    for vals in cases:
        inits.append("{" + ", ".join(
            ("{" + ", ".join(repr(x) for x in vals[f]) + "}") if f in sizes else repr(vals[f])
            for f in fields) + "}")
    src = f"""#include <math.h>
#include <stdio.h>
struct params {{
{decl}
}};
static const struct params cases[] = {{ {", ".join(inits)} }};
int main(void) {{
  for (unsigned k = 0; k < sizeof cases / sizeof cases[0]; ++k) {{
    const struct params *p = &cases[k];
    {" ".join(checks)}
    printf("\\n");
  }}
  return 0;
}}
"""
    (tmp_path / "c.c").write_text(src)
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-o", str(tmp_path / "c"),
                    str(tmp_path / "c.c"), "-lm"], check=True)
    lines = subprocess.run([str(tmp_path / "c")], check=True, capture_output=True,
                           text=True).stdout.split()
    expected = ["".join("1" if pr.evaluate(c.expr, vals) else "0" for c in pr.CONSTRAINTS)
                for vals in cases]
    assert lines == expected
    outcomes = {ch for line in expected for ch in line}
    assert outcomes == {"0", "1"}


def test_param_ranges_imports_no_sympy_or_numpy():
    code = ("import sys, codegen.param_ranges; "
            "bad = [m for m in ('sympy', 'numpy', 'casadi') if m in sys.modules]; "
            "print(', '.join(bad)); sys.exit(1 if bad else 0)")
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_plants_theta_comes_from_its_plant_spec(tmp_path, monkeypatch):
    """theta's bounds are the plant's plant.spec.json rows; a missing or broken file, or theta
    entries of one C field with different bounds, are refused naming the file."""
    import json
    from codegen import param_table
    rows = param_table.plant_theta("iwp")
    assert [r["name"] for r in rows] == [f"theta{i}" for i in range(1, 6)]
    assert pr.CONFIG_INTERVALS["theta5"].unit == rows[4]["unit"] and pr.CONFIG_INTERVALS["theta5"].low_open

    spec = json.loads(param_table.plant_spec_path("iwp").read_text())
    spec["theta"][1]["interval"] = [0.0, 5.0]
    (tmp_path / "odd.plant.spec.json").write_text(json.dumps(spec))
    (tmp_path / "broken.plant.spec.json").write_text('{"theta": [{"unit": "V"}]}')
    monkeypatch.setattr(param_table, "PLANTS_DIR", tmp_path)
    with pytest.raises(param_table.PlantSpecError, match=r"theta1, theta2, theta3, theta4 share one C field"):
        param_table.plant_interval(range(4), plant="odd")
    with pytest.raises(param_table.PlantSpecError, match=r"broken\.plant\.spec\.json: expected a plant\.spec\.json"):
        param_table.plant_theta("broken")
    with pytest.raises(param_table.PlantSpecError, match=r"missing\.plant\.spec\.json not found: .*derive\.plants missing"):
        param_table.plant_theta("missing")
