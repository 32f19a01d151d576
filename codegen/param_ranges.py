"""The valid ranges of every controller parameter and the bounds between them, read by config
loading (codegen/config.py) and by the generated check_params; the per-field intervals are the one
parameter table's (codegen/param_table.py: PARAMETER_INTERVALS is its view).

Pure Python on purpose (no SymPy, no NumPy): the config loader and the binding import it.

- ``PARAMETER_INTERVALS``: one ``Interval`` per field of the generated parameter struct (an
  array field's interval holds for each entry), from codegen/param_table.py. Every bound is from physics (``why``) and is
  representable in f32; ``representable_f32`` refuses what an f32 build cannot hold.
- ``CONSTRAINTS``: bounds between fields (Nyquist, forward-Euler stability of each update at
  the configured period; the encoder counts against the counter width and the max speeds),
  written as restricted Python expressions that ``evaluate`` checks
  and ``to_c`` prints as C. ``name[0]`` is one entry of an array field; ``name[i]`` means "for
  every entry" (``Constraint.index_over`` names the array whose length ``i`` runs over).
  A constraint whose names are not all fields of a controller (``Constraint.names``) is
  checked by config loading only (for example those needing the plant's theta1, which only
  the model-based controller carries).
- ``CONFIG_INTERVALS`` / ``CONFIG_CONSTRAINTS``: the same for config keys that are not C fields
  (duration, plant parameters, encoder counts, NNC assumptions); CONFIG_INTERVALS is the view of
  the table's config-only rows.

Bounds on the tracking signals used by the stability constraints (NOTES.md, section 6):
  |y'| <= |a w| + max_pendulum_speed (the reference speed plus the fastest valid pendulum),
  |y| <= pi (the pendulum within half a turn of the reference; beyond that it is lost),
  so |s| = |alpha y + y'| <= S_MAX = alpha pi + |a w| + max_pendulum_speed.
"""
from __future__ import annotations

import ast
import functools
import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

from codegen.param_table import C_FIELD, CONFIG_ONLY, MAX_NEURONS, MAX_NEURONS_WHY, Interval, intervals

__all__ = ["Interval", "Constraint", "PARAMETER_INTERVALS", "CONSTRAINTS", "CONFIG_INTERVALS",
           "CONFIG_CONSTRAINTS", "MAX_NEURONS", "MAX_NEURONS_WHY", "FLT_MIN", "FLT_MAX",
           "representable_f32", "evaluate", "to_c", "names", "constraints_for", "ExpressionError"]

FLT_MIN = 1.1754943508222875e-38   # smallest normal f32
FLT_MAX = 3.4028234663852886e+38


def representable_f32(x: float) -> bool:
    """x survives the f32 build: zero, or a normal f32 magnitude (a subnormal or an overflow
    would print as 0.0f or inf and fail the f32 check_params)."""
    return x == 0.0 or FLT_MIN <= abs(x) <= FLT_MAX


@dataclass(frozen=True)
class Constraint:
    """A bound between fields: ``expr`` is true for a valid parameter set."""
    expr: str
    why: str

    @property
    def names(self) -> tuple[str, ...]:
        """The field names the expression reads, in order of first use."""
        return names(self.expr)

    @property
    def index_over(self) -> str | None:
        """The first array subscripted with ``i`` (the loop the C check runs), or None."""
        return _index_over(self.expr)


# ---------------------------------------------------------------------------------------------
# The intervals of the generated parameter struct's fields
# ---------------------------------------------------------------------------------------------

# One Interval per field of the generated parameter struct: a view of the one parameter table
# (codegen/param_table.py), whose theta bounds are the plant's (its plant.spec.json).
PARAMETER_INTERVALS: dict[str, Interval] = intervals(C_FIELD)

# s_max: the bound on |s| stated in the module docstring.
_S_MAX = "(alpha * 3.141592653589793 + abs(ref_amplitude * ref_frequency) + max_pendulum_speed)"

# The PID integrator z <- z + T y and the RAC update theta_hat <- theta_hat + T Gamma Phi^T s
# have no self-feedback (their rates do not read z or theta_hat), so forward Euler adds no
# per-step amplification of their own; they act through the closed loop. For the RAC that loop
# is a discrete oscillator s'' ~ -(Phi Gamma Phi^T / theta1) s, stable for T^2 Phi Gamma Phi^T <
# 4 theta1, with |Phi| bounded through the trajectory and max speeds: see ``RAC_CONSTRAINT``
# (checked by config loading: the RAC's C struct does not carry theta1). The PID integrator's
# effect is bounded by the Routh condition codegen/stability.py checks.
_PHI1 = "(abs(ref_amplitude) * ref_frequency * ref_frequency)"
RAC_CONSTRAINT = Constraint(
    f"period * period * (gamma[0] * {_PHI1} * {_PHI1} + gamma[1] * max_pendulum_speed * "
    "max_pendulum_speed + gamma[2] * max_wheel_speed * max_wheel_speed + gamma[3] * gravity * "
    "gravity) < 4 * theta[0]", (
        "(63) in forward Euler closes a loop s'' ~ -(Phi Gamma Phi^T / theta1) s with Phi = "
        "[qd'', q1', -q2', -g sin q1] of (59); the sampled oscillator needs T^2 Phi Gamma Phi^T "
        "< 4 theta1 with |qd''| <= |a| w^2, |q1'|, |q2'| at most the max speeds, |g sin q1| <= g"))

CONSTRAINTS: tuple[Constraint, ...] = (
    Constraint("velocity_cutoff_hz * period < 0.5", (
        "Nyquist: the velocity low-pass cutoff must be below 1/(2 T)")),
    Constraint("velocity_cutoff_hz * period > 1e-6", (
        "the low-pass gain 1 - exp(-2 pi fc T) ~ 2 pi fc T must stay well above the f32 "
        "epsilon (1.2e-7), else the filtered velocity never moves")),
    Constraint("abs(ref_frequency) * period < 0.5", (
        "the reference (69) must be sampled at least 2 pi / 0.5 = 12.6 times per cycle")),
    Constraint("abs(ref_amplitude * ref_frequency) < max_pendulum_speed", (
        "the reference's peak speed |a w| must be a valid pendulum speed, else following it "
        "trips the encoder-jump fault")),
    Constraint("alpha * period < 1", (
        "the sliding surface s = alpha y + y' has the time constant 1/alpha; it must be longer "
        "than one sampling period to be reachable in discrete time")),
    Constraint("delta < saturation", (
        "the robust term delta sgn(s) alone must not saturate the output")),
    Constraint(f"period * kappa * n_gain[i] * {_S_MAX} < 1", (
        "(43) in forward Euler: W_hat_i <- (1 - T kappa n_i |s|) W_hat_i + T n_i s sigma_i; the "
        "factor must stay positive for |s| up to S_MAX, else W_hat flips sign every step and "
        "diverges (issue 12, C3)")),
    Constraint("kp * period * period < 4 * theta[0]", (
        "the sampled PD loop theta1 y'' = -kp y - kd y' (24) is stable only for kp T^2 < 4 theta1 "
        "(the discrete oscillator's stability limit)")),
    Constraint("kd * period < 2 * theta[0]", (
        "the sampled PD loop: kd T / theta1 < 2 keeps the per-step velocity damping below "
        "overshoot (the forward-Euler limit of y' <- (1 - T kd/theta1) y')")),
    Constraint("theta[0] > 0", "theta1 is an inertia (beta/phi2 of (14))"),
    Constraint("theta[3] > 0", "theta4 is the gravity torque coefficient (17)"),
    RAC_CONSTRAINT,
    # The measurement chain of _step_counts (issue 19): written as the C's own run-time tests
    # (count_scale = 2 pi / counts, a step of d counts is valid for |d| count_scale <= max speed x
    # dt + count_scale, ambiguous from half the counter on), so the check and the step round alike.
    Constraint("max_pendulum_speed * period > 6.283185307179586 / pendulum_counts_per_rev", (
        "one pendulum encoder count per period (2 pi / counts rad) must be a valid step, else "
        "every movement is an encoder-jump fault")),
    Constraint("max_wheel_speed * period > 6.283185307179586 / wheel_counts_per_rev", (
        "one wheel encoder count per period must be a valid step")),
    Constraint("max_pendulum_speed * period < (half_counter(counter_bits) - 1) * "
               "(6.283185307179586 / pendulum_counts_per_rev)", (
        "a valid pendulum step of one period (max speed x T and one count of quantisation) must stay "
        "below half the counter (2^(counter_bits - 1) counts), else a wrapped and an unwrapped reading "
        "cannot be told apart: tick_span would be 0 and every step a re-prime (it was FAULT_TICK: "
        "counter_bits 8 to 10 with the paper's defaults)")),
    Constraint("max_wheel_speed * period < (half_counter(counter_bits) - 1) * "
               "(6.283185307179586 / wheel_counts_per_rev)", (
        "a valid wheel step of one period must stay below half the counter, as for the pendulum")),
    # The projection boxes (beyond the paper; the fields exist only with projection = true).
    Constraint("theta_hat_min[i] < theta_hat_max[i]", (
        "each projection interval [theta_hat_min_i, theta_hat_max_i] must be non-empty")),
    Constraint("theta_hat_min[i] <= theta_hat0[i] <= theta_hat_max[i]", (
        "theta_hat(0) must lie in the projection box (the projection then keeps it there)")),
)

# ---------------------------------------------------------------------------------------------
# Config keys that are not C fields
# ---------------------------------------------------------------------------------------------

# The config-only rows of the one parameter table (codegen/param_table.py): duration, plant
# parameters, encoder counts, NNC assumptions.
CONFIG_INTERVALS: dict[str, Interval] = intervals(CONFIG_ONLY)

CONFIG_CONSTRAINTS: tuple[Constraint, ...] = (
    Constraint("abs(dq1) <= max_pendulum_speed", "the initial pendulum speed must be valid"),
    Constraint("abs(dq2) <= max_wheel_speed", "the initial wheel speed must be valid"),
    # The projection keeps the Lyapunov argument only if the ideal weights lie in the box (the
    # RAC's theta in its box: codegen/config.py checks it, naming the component).
    Constraint("w_hat_bound >= mu", (
        "the projection of W_hat keeps the Lyapunov argument of (43) only if the ideal weights lie "
        "in the box: ||W|| <= mu (48) gives |W_i| <= mu <= w_hat_bound")),
)

def constraints_for(fields) -> tuple[Constraint, ...]:
    """The CONSTRAINTS a parameter struct with these field names can check itself (the others
    need a field it lacks, e.g. theta1 for the PID, and are checked by config loading)."""
    fields = set(fields)
    return tuple(c for c in CONSTRAINTS if set(c.names) <= fields)


# ---------------------------------------------------------------------------------------------
# The restricted expression language
# ---------------------------------------------------------------------------------------------


class ExpressionError(ValueError):
    """An expression outside the restricted language."""


_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_CMPOPS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">="}
_FUNCS = ("abs", "max", "min", "half_counter")


@functools.lru_cache(maxsize=None)  # evaluate() runs per draw of the soaks: parse each text once
def _parse(expr: str) -> ast.expr:
    try:
        tree = ast.parse(expr, mode="eval").body
    except SyntaxError as err:
        raise ExpressionError(f"{expr!r}: not a Python expression ({err.msg})") from None
    _check(tree, expr)
    return tree


@functools.lru_cache(maxsize=None)
def _index_over(expr: str) -> str | None:
    for node in ast.walk(_parse(expr)):
        if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Name):
            return node.value.id
    return None


def _check(node, expr):
    if isinstance(node, ast.Compare):
        if not all(type(op) in _CMPOPS for op in node.ops):
            raise ExpressionError(f"{expr!r}: only < <= > >= comparisons are allowed")
        for sub in (node.left, *node.comparators):
            _check(sub, expr)
    elif isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        _check(node.left, expr)
        _check(node.right, expr)
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        _check(node.operand, expr)
    elif isinstance(node, ast.Call):
        if not (isinstance(node.func, ast.Name) and node.func.id in _FUNCS) or node.keywords:
            raise ExpressionError(f"{expr!r}: only the functions {', '.join(_FUNCS)} are allowed")
        if node.func.id == "abs" and len(node.args) != 1 or not node.args:
            raise ExpressionError(f"{expr!r}: abs takes one argument, max and min at least one")
        if node.func.id == "half_counter" and (len(node.args) != 1 or not isinstance(node.args[0], ast.Name)):
            raise ExpressionError(f"{expr!r}: half_counter takes one field name (a counter width in bits)")
        for arg in node.args:
            _check(arg, expr)
    elif isinstance(node, ast.Name):
        if node.id in _FUNCS or node.id == "i":
            raise ExpressionError(f"{expr!r}: {node.id!r} is not a field name")
    elif isinstance(node, ast.Subscript):
        ok_index = (isinstance(node.slice, ast.Constant) and type(node.slice.value) is int
                    and node.slice.value >= 0) or (isinstance(node.slice, ast.Name)
                                                   and node.slice.id == "i")
        if not isinstance(node.value, ast.Name) or not ok_index:
            raise ExpressionError(f"{expr!r}: subscripts are field[integer] or field[i]")
    elif isinstance(node, ast.Constant) and type(node.value) in (int, float):
        pass
    else:
        raise ExpressionError(f"{expr!r}: {type(node).__name__} is not allowed "
                              "(only + - * / abs max min, names, numbers, comparisons)")


def names(expr: str) -> tuple[str, ...]:
    """The field names an expression reads, in order of first use."""
    out: list[str] = []

    def visit(node):
        if isinstance(node, ast.Subscript):
            name = node.value.id
        elif isinstance(node, ast.Name):
            name = node.id
        else:
            for child in ast.iter_child_nodes(node):
                if not (isinstance(node, ast.Call) and child is node.func):
                    visit(child)
            return
        if name not in out:
            out.append(name)

    visit(_parse(expr))
    return tuple(out)


def _value(node, values, i):
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        v = values[node.id]
        if isinstance(v, (list, tuple)):
            raise ExpressionError(f"{node.id} is an array: write {node.id}[0] or {node.id}[i]")
        return float(v)
    if isinstance(node, ast.Subscript):
        index = node.slice.value if isinstance(node.slice, ast.Constant) else i
        return float(values[node.value.id][index])
    if isinstance(node, ast.UnaryOp):
        return -_value(node.operand, values, i)
    if isinstance(node, ast.BinOp):
        a, b = _value(node.left, values, i), _value(node.right, values, i)
        op = type(node.op)
        if op is ast.Add:
            return a + b
        if op is ast.Sub:
            return a - b
        if op is ast.Mult:
            return a * b
        return a / b if b != 0 else math.copysign(math.inf, a) * math.copysign(1.0, b)
    if isinstance(node, ast.Call):
        args = [_value(a, values, i) for a in node.args]
        return {"abs": lambda: abs(args[0]), "max": lambda: max(args), "min": lambda: min(args),
                "half_counter": lambda: 2.0 ** (args[0] - 1.0)}[node.func.id]()
    raise ExpressionError(f"cannot evaluate {ast.dump(node)}")


def _holds(node, values, i) -> bool:
    if not isinstance(node, ast.Compare):
        raise ExpressionError("a constraint must be a comparison")
    left = _value(node.left, values, i)
    for op, comp in zip(node.ops, node.comparators):
        right = _value(comp, values, i)
        ok = {ast.Lt: left < right, ast.LtE: left <= right, ast.Gt: left > right,
              ast.GtE: left >= right}[type(op)]
        if not ok:  # also False when a side is NaN
            return False
        left = right
    return True


def evaluate(expr: str, values: Mapping[str, float | Sequence[float]]) -> bool:
    """Whether ``expr`` holds for ``values`` (name -> number, or sequence for array fields);
    ``name[i]`` must hold for every entry of the array it subscripts."""
    tree = _parse(expr)
    over = _index_over(expr)
    if over is None:
        return _holds(tree, values, None)
    return all(_holds(tree, values, i) for i in range(len(values[over])))


def to_c(expr: str, struct_var: str = "p", literal: Callable[[float], str] = repr, *,
         suffix: str = "", index: str = "i", math: Callable[[str], str] | None = None,
         real: str = "double", integers: Sequence[str] = (), half_counter: str | None = None) -> str:
    """The expression as C: fields as ``struct_var->name`` (``struct_var->name[k]``), numbers
    through ``literal``, abs/max/min as fabs/fmax/fmin + ``suffix`` ("f" for float builds) or
    as ``math("fabs")`` ... when given (a build's own names), a chained comparison as a
    conjunction. ``name[i]`` prints with the loop variable ``index``. The fields named in
    ``integers`` are cast to ``real`` where they are operands (an implicit conversion warns under
    -Wconversion); ``half_counter(bits)``, 2^(bits - 1), is a call of the C function named
    ``half_counter`` when given (the generated file defines one: MISRA 10.8 forbids casting the
    shift itself), else the cast of an unsigned shift of a field in [1, 32] (check_params tests
    the field's interval first and && stops there)."""
    tree = _parse(expr)

    def c(node) -> str:
        if isinstance(node, ast.Constant):
            return literal(float(node.value))
        if isinstance(node, ast.Name):
            if node.id in integers:
                return f"(({real}){struct_var}->{node.id})"
            return f"{struct_var}->{node.id}"
        if isinstance(node, ast.Subscript):
            k = node.slice.value if isinstance(node.slice, ast.Constant) else index
            return f"{struct_var}->{node.value.id}[{k}]"
        if isinstance(node, ast.UnaryOp):
            return f"(-{c(node.operand)})"
        if isinstance(node, ast.BinOp):
            return f"({c(node.left)} {_BINOPS[type(node.op)]} {c(node.right)})"
        if isinstance(node, ast.Call) and node.func.id == "half_counter":
            if half_counter is not None:
                return f"{half_counter}({struct_var}->{node.args[0].id})"
            return f"(({real})(0x80000000u >> (32u - {struct_var}->{node.args[0].id})))"
        if isinstance(node, ast.Call):
            base = {"abs": "fabs", "max": "fmax", "min": "fmin"}[node.func.id]
            fn = math(base) if math is not None else base + suffix
            args = [c(a) for a in node.args]
            out = args[0]
            for a in args[1:]:  # fmax/fmin take two arguments: fold
                out = f"{fn}({out}, {a})"
            return f"{fn}({out})" if node.func.id == "abs" else out
        if isinstance(node, ast.Compare):
            sides = [c(node.left), *(c(x) for x in node.comparators)]
            parts = [f"({sides[k]} {_CMPOPS[type(op)]} {sides[k + 1]})"
                     for k, op in enumerate(node.ops)]
            return " && ".join(parts) if len(parts) > 1 else parts[0]
        raise ExpressionError(f"cannot print {ast.dump(node)}")

    return c(tree)
