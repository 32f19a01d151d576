"""The rules a number of a config obeys (a Spec: what it must be, its interval and unit from
the row of its key in the one parameter table, codegen/param_table.py), the plant's rules (theta,
gravity) and the one-line wording of a value in a message: pure Python, so the binding checks a simulation run's plant by the config's rules
without pydantic (simulation/validate.py). codegen/config_fields.py builds the pydantic field
types on these.
"""
import math
from dataclasses import dataclass

from codegen import param_table
from codegen.param_ranges import FLT_MAX, FLT_MIN, representable_f32
from codegen.param_table import Interval


def describe(value) -> str:
    """How a found value is shown in a message."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        n = len(value)
        shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
        return f"a list of {n} item{'s' if n != 1 else ''} {shown}"
    if isinstance(value, int) and abs(value) >= 10**16:
        return f"an integer of {len(str(abs(value)))} digits ({str(value)[:8]}...)"
    if isinstance(value, (int, float)):
        return repr(value)
    return f"a {type(value).__name__} {value!r}"


def fmt(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def interval_of(key: str) -> Interval:
    return param_table.row(key).interval


@dataclass(frozen=True)
class Spec:
    """What one number must be: ``what`` ("a positive gain") within the interval of ``key``
    (a row of param_table; a C field's value must also be an f32), optionally strictly positive or an integer."""
    what: str
    key: str
    positive: bool = False
    integer: bool = False

    @property
    def interval(self) -> Interval:
        iv = interval_of(self.key)
        if self.positive and iv.low <= 0:
            iv = Interval(0.0, iv.high, True, iv.high_open, iv.unit, iv.why)
        return iv

    @property
    def f32(self) -> bool:
        return param_table.row(self.key).kind == param_table.C_FIELD

    @property
    def expected(self) -> str:
        iv = self.interval
        if self.integer:
            return f"{self.what} in {'(' if iv.low_open else '['}{iv.low:.0f}, {iv.high:.0f}]"
        return f"{self.what} in {iv}"

    def problem(self, raw) -> str | None:
        """None if raw is valid, else what was expected (completes "expected ...")."""
        if self.integer:
            ok = isinstance(raw, int) and not isinstance(raw, bool) and self.interval.contains(raw)
            return None if ok else self.expected
        if not is_number(raw):
            return self.expected
        try:
            x = float(raw)
        except OverflowError:  # an integer beyond any double, e.g. 10**400
            return f"{self.expected} (a finite number)"
        if not math.isfinite(x):
            return f"{self.expected} (a finite number)"
        if not self.interval.contains(x):
            return self.expected
        if self.f32 and not representable_f32(x):
            return (f"{self.expected} and representable in f32 (0 or a magnitude within "
                    f"[{FLT_MIN:g}, {FLT_MAX:g}]; the f32 build would print "
                    f"{'0.0f' if abs(x) < FLT_MIN else 'inf'})")
        return None

    def convert(self, raw):
        return int(raw) if self.integer else float(raw)


def vector_problem(specs, label, expected_list, whole, raw):
    """None if raw is a list of len(specs) valid numbers that pass whole(values), else (expected,
    found) for the first problem (the count of further bad entries in found)."""
    if not isinstance(raw, (list, tuple)) or len(raw) != len(specs):
        return expected_list, describe(list(raw) if isinstance(raw, tuple) else raw)
    bad = [(i, problem) for i, (item, spec) in enumerate(zip(raw, specs))
           if (problem := spec.problem(item)) is not None]
    if bad:
        i, problem = bad[0]
        more = f" ({len(bad) - 1} more bad entr{'y' if len(bad) == 2 else 'ies'})" if len(bad) > 1 else ""
        return f"{label(i)} to be {problem}", f"{label(i)} = {describe(raw[i])}{more}"
    return whole(tuple(spec.convert(x) for x, spec in zip(raw, specs))) if whole else None


# --- the plant ---------------------------------------------------------------------------------

GRAVITY = Spec("a positive number", "gravity")
THETA_SPECS = (
    Spec("a positive number", "theta", positive=True),
    Spec("a non-negative number (pendulum friction)", "theta"),
    Spec("a non-negative number (wheel friction)", "theta"),
    Spec("a positive number", "theta", positive=True),
    Spec("a positive number", "theta5"),
)


def theta_label(i):
    return f"theta{i + 1}"


def theta_problem(theta) -> tuple[str, str] | None:
    if theta[0] <= theta[4]:
        return ("theta1 > theta5 (theta1 <= theta5 is impossible: phi2/phi1 = theta5/theta1 must "
                "be < 1)", f"theta1 = {fmt(theta[0])}, theta5 = {fmt(theta[4])}")
    return None


def plant_problem(theta, gravity):
    """The first problem of a plant given as theta and gravity, as "<key>: expected ..., got
    ...", or None (the checks of config.Plant.from_theta)."""
    found = vector_problem(THETA_SPECS, theta_label, f"a list of {len(THETA_SPECS)} numbers", theta_problem,
                           list(theta) if isinstance(theta, tuple) else theta)
    if found is not None:
        return f"theta: expected {found[0]}, got {found[1]}"
    problem = GRAVITY.problem(gravity)
    return None if problem is None else f"gravity: expected {problem}, got {describe(gravity)}"
