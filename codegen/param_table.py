"""The one parameter table: every field of the generated parameter structs (kind C_FIELD) and
every config-only key config loading checks (kind CONFIG_ONLY: duration, theta5, mass, mu, dq1,
...), each with where a config holds it (its config key), its unit, its valid interval and why
(the physics).

Read by config loading (codegen/value_rules.py: each key's interval and unit; codegen/config.py:
the values and keys it checks, through param_ranges' PARAMETER_INTERVALS and CONFIG_INTERVALS and
param_sources' PARAMETER_SOURCES, views of this table), by the controllers
(codegen/controllers.py: Param.unit, printed in the C comments, and Param.config_key), by the
spec (codegen/spec.py: each field's interval and why, which the generated check_params tests) and
by the binding (simulation/params.py reads a config at the spec's config_key).

The plant's own parameters (theta) are the PlantModel's: their intervals, units, config keys and
reasons come from the plant's plant.spec.json (derive/plants/<plant>.plant.spec.json, written by
`python -m derive.plants <plant>`, kept equal to the derivation by tests/test_plant_model.py), read
here as JSON so that a run needs no SymPy. A second plant (derive/plants/furuta) adds its file and
names it in PLANT.

Pure Python (dataclasses and json only): the config loader and the binding import it.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

PI = 3.141592653589793
PLANTS_DIR = Path(__file__).resolve().parents[1] / "derive" / "plants"
PLANT = "iwp"  # the plant the controllers are generated for (the paper's inertia wheel pendulum)


@dataclass(frozen=True)
class Interval:
    """low..high with open or closed ends, in ``unit``; ``why`` gives the physics."""
    low: float
    high: float
    low_open: bool = False
    high_open: bool = False
    unit: str = ""
    why: str = ""

    def contains(self, x: float) -> bool:
        if isinstance(x, float) and not math.isfinite(x):  # an int is finite (and may be huge)
            return False
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return above and below

    def __str__(self) -> str:
        text = (f"{'(' if self.low_open else '['}{_g(self.low)}, {_g(self.high)}"
                f"{')' if self.high_open else ']'}")
        return f"{text} {self.unit}".rstrip()


def _g(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class FieldSource:
    """Where a loaded config holds one C parameter field (or config-only constraint name)."""
    path: str                # the attribute path of a Config: "gains.kp", "plant.theta[0:4]" (a slice),
    #                          "nnc.n_diag" (a property), "nnc.input_weights()" (drawn: no config value)
    key: str | None = None   # the key a user writes in the file, named in messages (default: path)
    # False: config validation checks the field with messages of its own (the RAC's box, per entry
    # in the file's [low, high] pairs), so the field-wise constraints leave it out
    in_constraints: bool = True

    @property
    def shown(self):
        return self.key or self.path


C_FIELD = "c field"          # a field of the generated parameter structs (checked by every build)
CONFIG_ONLY = "config only"  # a config key (or a class of them: mass, length) with no C field


@dataclass(frozen=True)
class Parameter:
    """One row: a C parameter field, or a config-only name (a key config loading checks, or one
    the constraints read)."""
    name: str
    source: FieldSource | None   # None: a code constant (max_angle), or a config-only rule for several
    #                              keys (mass: plant.physical.m1 and m2), named by config_fields' types
    interval: Interval           # the valid interval, in its unit (the unit the C comments print)
    kind: str = C_FIELD          # C_FIELD or CONFIG_ONLY

    def __post_init__(self):
        if self.kind not in (C_FIELD, CONFIG_ONLY):
            raise ValueError(f"Parameter {self.name!r}: kind {self.kind!r}, expected {C_FIELD!r} or {CONFIG_ONLY!r}")


class PlantSpecError(RuntimeError):
    """The plant's plant.spec.json is missing or not what the table reads."""


def plant_spec_path(plant=PLANT):
    """derive/plants/<plant>.plant.spec.json, or <plant>/plant.spec.json for a plant package."""
    flat, package = PLANTS_DIR / f"{plant}.plant.spec.json", PLANTS_DIR / plant / "plant.spec.json"
    return package if package.is_file() and not flat.is_file() else flat


@functools.lru_cache(maxsize=None)
def plant_theta(plant=PLANT):
    """The plant's theta rows of its plant.spec.json: ({"name", "unit", "interval", "config_key",
    "why"}, ...) in order."""
    path = plant_spec_path(plant)
    try:
        spec = json.loads(path.read_text())
        return tuple({"name": row["symbol"]["name"], "unit": row["unit"], "interval": tuple(row["interval"]),
                      "config_key": row["config_key"], "why": row["why"]} for row in spec["theta"])
    except FileNotFoundError:
        raise PlantSpecError(f"{path} not found: write it with python -m derive.plants {plant} > {path}") from None
    except (ValueError, KeyError, TypeError) as error:
        raise PlantSpecError(f"{path}: expected a plant.spec.json with theta rows (symbol.name, unit, interval, "
                             f"config_key, why), got an error reading it: {error!r}") from None


def plant_interval(entries, *, low_open=False, unit=None, why=None, plant=PLANT):
    """One Interval over the plant's theta entries `entries` (their bounds must agree: an array field's
    interval holds for each entry); unit and why default to the single entry's."""
    rows = [plant_theta(plant)[i] for i in entries]
    bounds = {row["interval"] for row in rows}
    if len(bounds) != 1:
        raise PlantSpecError(f"{plant_spec_path(plant)}: {', '.join(r['name'] for r in rows)} share one C field, "
                             f"so one interval; the plant gives {sorted(bounds)}")
    (low, high), = bounds
    return Interval(float(low), float(high), low_open=low_open, unit=rows[0]["unit"] if unit is None else unit,
                    why=rows[0]["why"] if why is None else why)


MAX_NEURONS = 100
MAX_NEURONS_WHY = (
    "every neuron is unrolled into the generated C (V has 5 L entries, (40) and (43) one tanh and "
    "one update each) and built symbolically, so generation and the C grow linearly with L "
    "(measured: generate takes 2.7 s CPU at L = 100 against 1.4 s at L = 10 with a warm derivation "
    "cache); the paper uses L = 10, 100 keeps V and N under 2.5 kB in f32, and a bound stops a typo "
    "(L = 10**12 grew past 645 MB before it was refused)")

_TURN = 2 * PI

# Encoder counts per revolution: a C field of every controller and the config's check.
COUNTS_PER_REV = Interval(1, 2**24, unit="counts", why=(
    "encoder counts per revolution; 2^24 is beyond any optical encoder"))

_PLANT_SCALE = "1e3 is thousands of times any lab inertia wheel pendulum's value"
_INITIAL_SPEED = Interval(-1e4, 1e4, unit="rad/s", why="as max_pendulum_speed, max_wheel_speed")

PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    Parameter("period", FieldSource("timing.period"),
              Interval(1e-5, 1.0, unit="s", why=(
        "ZOH sampling period: 10 us is beyond any encoder/DAQ loop rate of a lab rig; above 1 s "
        "the pendulum (hanging natural frequency ~8 rad/s, about 1.3 Hz) is not sampled at all"))),
    Parameter("saturation", FieldSource("actuator.saturation"),
              Interval(1e-3, 1e3, unit="V", why=(
        "servo-amplifier command limit: below 1 mV is below any DAC's resolution, above 1 kV no "
        "DAQ analog output exists"))),
    Parameter("gravity", FieldSource("plant.gravity"),
              Interval(0.1, 300.0, unit="m/s^2", why=(
        "from a small moon (Pluto 0.62) to beyond the Sun's surface (274)"))),
    Parameter("ref_amplitude", FieldSource("trajectory.amplitude"),
              Interval(-_TURN, _TURN, unit="rad", why=(
        "a of (69): a swing beyond one turn either way is not a pendulum trajectory"))),
    Parameter("ref_frequency", FieldSource("trajectory.frequency"),
              Interval(-1e3, 1e3, unit="rad/s", why=(
        "omega of (69): a negative frequency is a phase flip; 1000 rad/s is far beyond the "
        "bandwidth of any inertia wheel pendulum (the sampling bound is a constraint)"))),
    Parameter("ref_offset", FieldSource("trajectory.offset"),
              Interval(-_TURN, _TURN, unit="rad", why=(
        "b of (69): any angle is equivalent to one within a turn (pi hangs, 0 is upright)"))),
    Parameter("velocity_cutoff_hz", FieldSource("measurement.velocity_cutoff_hz"),
              Interval(0.1, 5e4, unit="Hz", why=(
        "below 0.1 Hz the velocity estimate lags by more than a second, longer than a swing "
        "of the pendulum; 50 kHz is Nyquist at the shortest period (the Nyquist bound for the "
        "configured period is a constraint)"))),
    Parameter("max_pendulum_speed", FieldSource("measurement.max_pendulum_speed"),
              Interval(1.0, 1e4, unit="rad/s", why=(
        "a pendulum falling from upright reaches ~10 rad/s; below 1 rad/s normal swings fault, "
        "1e4 rad/s (95 000 rpm) is beyond any rig"))),
    Parameter("max_wheel_speed", FieldSource("measurement.max_wheel_speed"),
              Interval(1.0, 1e4, unit="rad/s", why=(
        "the wheel motor at 10 V reaches ~840 rad/s; 1e4 rad/s (95 000 rpm) is beyond any motor"))),
    Parameter("max_angle", None,
              Interval(10.0, 1e7, unit="rad", why=(
        "an encoder reading beyond +-max_angle is refused, never the estimator's reference: in f32 "
        "the ulp at 1e6 rad is 0.06 rad (40 pendulum counts), so no velocity can be differenced "
        "there; the default 1e6 rad is 160 000 turns. At least 10 rad: _step_counts commits q1 in "
        "[b - pi, b + pi) (|b| <= 2 pi) and q2 in [0, 2 pi), all within 3 pi = 9.42 rad, and they "
        "must be readings _step accepts (a smaller bound let the counts make an angle _step "
        "refuses the estimator's reference: found by fuzzing)"))),
    Parameter("pendulum_counts_per_rev", FieldSource("measurement.pendulum_counts_per_rev"),
              COUNTS_PER_REV),
    Parameter("wheel_counts_per_rev", FieldSource("measurement.wheel_counts_per_rev"),
              COUNTS_PER_REV),
    Parameter("pendulum_zero_count", FieldSource("measurement.pendulum_zero_count"),
              Interval(-2**31, 2**31 - 1, unit="counts", why=(
        "the pendulum counter's reading with the pendulum upright (q1 = 0); any int32 (the counter "
        "is read modulo 2^counter_bits)"))),
    Parameter("counter_bits", FieldSource("measurement.counter_bits"),
              Interval(8, 32, unit="bits", why=(
        "the width of the hardware counters, which wrap at 2^counter_bits (16 and 32 are usual); "
        "8 bits still hold one period's step at any valid speed for a coarse encoder"))),
    Parameter("reprime_after_faults", FieldSource("measurement.reprime_after_faults"),
              Interval(1, 1000, unit="periods", why=(
        "K of the plausibility policy: after K consecutive faulted steps the next reading that can "
        "be valid re-primes the measurement chain (velocity estimates 0, STATUS_REPRIMED) instead "
        "of being checked against a window widened by every unanswered period; at least 1 (one "
        "faulted reading is a glitch the next good one answers), at most 1000 periods (1 s at the "
        "paper's 1 ms: a difference quotient over longer than a pendulum swing carries no speed)"))),
    Parameter("conditional_integration", FieldSource("gains.conditional_integration"),
              Interval(0, 1, unit="flag", why=(
        "0: the PID integrates as (67) exactly; 1: conditional-integration anti-windup, beyond "
        "the paper"))),
    Parameter("wheel_regulation", FieldSource("gains.wheel_regulation"),
              Interval(-0.01, 0.01, unit="rad/(rad/s)", why=(
        "k_w of the PID's wheel-speed regulation z' = y + k_w q2' (beyond the paper; 0: (67) "
        "exactly); its sign must make derive.internal_dynamics.wheel_regulation_rate positive "
        "(k_w > 0 about the hanging position); 0.01 rad per rad/s already tilts the pendulum by a "
        "radian at 100 rad/s of wheel"))),
    Parameter("kp", FieldSource("gains.kp"),
              Interval(0.0, 1e5, low_open=True, unit="V/rad", why=(
        "must be positive for (24); 1e5 V/rad saturates 10 V at 0.1 mrad, below one encoder "
        "count (1.6 mrad at 4000 counts/rev): a larger gain only amplifies quantisation"))),
    Parameter("kd", FieldSource("gains.kd"),
              Interval(0.0, 1e4, low_open=True, unit="V s/rad", why=(
        "must be positive for (24); 1e4 V s/rad saturates 10 V at 1 mrad/s; the sampling bound "
        "is a constraint"))),
    Parameter("ki", FieldSource("gains.ki"),
              Interval(0.0, 1e5, unit="V/(rad s)", why=(
        "zero disables the integral of (67); 1e5 as kp"))),
    Parameter("alpha", FieldSource("gains.alpha"),
              Interval(0.0, 1e4, low_open=True, unit="1/s", why=(
        "s = alpha y + y' needs alpha > 0; the sampling bound is a constraint"))),
    Parameter("delta", FieldSource("gains.delta"),
              Interval(0.0, 1e3, low_open=True, unit="V", why=(
        "the robust term delta sgn(s) must be positive (48); it cannot exceed the largest "
        "saturation"))),
    Parameter("gamma", FieldSource("rac.gamma"),
              Interval(0.0, 1e4, low_open=True, unit="(63)", why=(
        "Gamma of (63) must be positive definite; the forward-Euler bound is a constraint"))),
    Parameter("theta", FieldSource("plant.theta[0:4]", "plant theta"),
              plant_interval(range(4), unit="volt-based units of (14)-(17)", why=(
        "theta1 (inertia), theta4 (gravity torque) positive, theta2, theta3 (frictions) "
        "non-negative; 1e3 is 2600 times the paper-fit plant's theta1 and 400 times its theta4"))),
    Parameter("theta_hat0", FieldSource("rac.theta_hat0"),
              Interval(-1e3, 1e3, unit="as theta", why=(
        "an initial estimate of theta within the range theta may have, of either sign"))),
    Parameter("kappa", FieldSource("nnc.kappa"),
              Interval(0.0, 1e3, low_open=True, unit="1", why=(
        "sigma-modification of (43) needs kappa > 0; the forward-Euler bound is a constraint"))),
    Parameter("n_gain", FieldSource("nnc.n_diag", "nnc.n_gain"),
              Interval(0.0, 1e4, low_open=True, unit="1/V", why=(
        "N of (43) must be positive definite; the forward-Euler bound is a constraint"))),
    Parameter("theta_hat_min", FieldSource("rac.theta_hat_min", "rac.theta_hat_box", in_constraints=False),
              Interval(-1e3, 1e3, unit="as theta", why=(
        "the lower ends of the projection box of theta_hat (rac.theta_hat_box, only with "
        "rac.projection = true): within the range theta_hat0 may have"))),
    Parameter("theta_hat_max", FieldSource("rac.theta_hat_max", "rac.theta_hat_box", in_constraints=False),
              Interval(-1e3, 1e3, unit="as theta", why=(
        "the upper ends of the projection box of theta_hat (rac.theta_hat_box), as theta_hat_min"))),
    Parameter("w_hat_bound", FieldSource("nnc.w_hat_bound"),
              Interval(1e-6, 1e3, unit="V", why=(
        "the projection box |W_hat_i| <= w_hat_bound (only with nnc.projection = true): from 1e-6 "
        "(an f32 far above its smallest normal) to 1e3, beyond which sigma-modification alone "
        "keeps |W_hat| (below ~1/kappa)"))),
    Parameter("v", FieldSource("nnc.input_weights()", "nnc.v_bound"),
              Interval(-100.0, 100.0, unit="1", why=(
        "V of (40): tanh saturates at |V^T x_bar| ~ 20, so weights beyond 100 on a one-radian "
        "input already make a sign function"))),
    Parameter("coulomb", FieldSource("plant.coulomb"),
              Interval(0.0, 1e3, unit="V", why=(
        "a Coulomb friction level c of c tanh(q'/eps) (derive/friction.py) in the units of tau, "
        "non-negative, up to the largest saturation"))),
    # Config-only rows: keys config loading checks (config_fields' types name them by these rows),
    # and the names the config constraints (param_ranges.CONFIG_CONSTRAINTS) read.
    *(Parameter(name, source, interval, CONFIG_ONLY) for name, source, interval in (
        ("mu", FieldSource("nnc.mu"), Interval(0.0, 1e3, low_open=True, unit="V", why=(
            "assumed bound of the ideal weights |W| in (48), in the units of W_hat"))),
        ("dq1", FieldSource("initial.dq1"), _INITIAL_SPEED),
        ("dq2", FieldSource("initial.dq2"), _INITIAL_SPEED),
        ("initial_speed", None, _INITIAL_SPEED),
        ("duration", None, Interval(0.0, 3600.0, low_open=True, unit="s", why=(
            "one experiment run; the simulator logs every step, and an hour is 3.6e6 steps at 1 ms"))),
        ("steps", None, Interval(1, 1e7, unit="steps", why=(
            "duration / period: the simulator keeps about ten doubles per step, 1e7 steps ~ 1 GB"))),
        ("theta5", None, plant_interval((4,), low_open=True)),  # the plant's theta5 (plant.spec.json), positive
        ("phi", None, Interval(0.0, 1e3, unit="volt-based", why=(
            "phi1..phi3 positive, phi4, phi5 (frictions) non-negative; " + _PLANT_SCALE))),
        ("mass", None, Interval(0.0, 1e3, low_open=True, unit="kg", why="a pendulum or wheel mass, up to a tonne")),
        ("length", None, Interval(0.0, 100.0, low_open=True, unit="m", why="a pendulum length, up to 100 m")),
        ("inertia", None, Interval(0.0, 1e4, low_open=True, unit="kg m^2",
                                   why="a moment of inertia, up to a tonne at 3 m")),
        ("friction", None, Interval(0.0, 1e3, unit="N m s/rad", why="viscous friction, non-negative")),
        ("initial_angle", None, Interval(-1e4, 1e4, unit="rad", why="any angle within ~1600 turns")),
        ("v_bound", None, Interval(1e-3, 100.0, unit="1", why=(
            "V is drawn in [-v_bound, v_bound], within v's interval; below 1e-3 tanh is linear over "
            "any swing and the network learns nothing"))),
        ("eps_bar", None, Interval(0.0, 1e3, unit="V", why="bound of the approximation error of (40), (48)")),
        ("neurons", None, Interval(1, MAX_NEURONS, unit="neurons", why=MAX_NEURONS_WHY)),
        ("seed", None, Interval(0, 2**63, why="the seed of numpy's default_rng that draws V (any 64-bit value)")),
        ("counts_per_rev", None, COUNTS_PER_REV),
    )),
)}


def intervals(kind):
    """name -> Interval of the rows of one kind (C_FIELD: param_ranges.PARAMETER_INTERVALS)."""
    return {name: row.interval for name, row in PARAMETERS.items() if row.kind == kind}


def row(name):
    """The row of a name, with a clear error for a name the table lacks."""
    try:
        return PARAMETERS[name]
    except KeyError:
        raise KeyError(f"{name!r} is in no row of codegen/param_table.PARAMETERS (the one parameter table)") from None
