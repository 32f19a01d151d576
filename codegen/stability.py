"""The paper's stability conditions evaluated for a configuration.

The bounds are the ones derived in lyapunov.py (Sylvester's criterion on P and Q, completing
the square for (48)), lambdified; nothing is re-typed here. Each condition names the controllers whose proof needs it,
so the gate is per controller: `require_stable(config, controllers)` refuses only when a requested
controller is concerned, and `violations_by_controller` is the data the generated files' banners,
the manifest and the spec record when a violation was overridden (--allow-unstable).
"""
from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from derive import internal_dynamics, lyapunov, reference
from derive.symbols import eps_bar, g, kappa, kd, kp, mu, theta
from codegen.controllers import CONTROLLER_NAMES

from . import escape, resources

CONTROLLERS_WITH_LYAPUNOV = ("model_based", "rac", "nnc")


@dataclass(frozen=True)
class Condition:
    equation: str
    controllers: tuple[str, ...]
    statement: str
    quantity: str       # what is compared with the bound
    value: float
    bound: float
    inputs: str         # the numbers the bound was computed from
    sense: str = "<"    # value < bound, or value > bound
    relative: bool = True  # a relative margin means something (not for a zero tolerance)

    @property
    def margin(self) -> float:
        """Positive when the condition holds: how far the value is inside its bound."""
        return self.bound - self.value if self.sense == "<" else self.value - self.bound

    @property
    def relative_margin(self) -> float:
        return self.margin / abs(self.bound) if self.bound else float("-inf")

    @property
    def holds(self) -> bool:
        return self.margin > 0


class StabilityError(ValueError):
    """A configuration violates a stability condition that a requested controller needs.

    The message names, for each violated condition, the requested controllers it concerns, and
    suggests the subset of the requested controllers that can be generated."""

    def __init__(self, source, violated, controllers=CONTROLLER_NAMES):
        self.violated = tuple(violated)
        self.controllers = tuple(controllers)
        concerned = {n for c in self.violated for n in c.controllers if n in self.controllers}
        self.stable_subset = tuple(n for n in self.controllers if n not in concerned)
        lines = [f"{source}: the config breaks the paper's stability conditions:"]
        for c in self.violated:
            names = [n for n in c.controllers if n in self.controllers]
            lines.append(f"  {c.equation} ({', '.join(names)}): {c.statement}: {c.quantity} = "
                         f"{c.value:.6g} must be {c.sense} {c.bound:.6g} (margin {c.margin:+.4g}; {c.inputs})")
        if self.stable_subset:
            subset = ",".join(self.stable_subset)
            lines.append(f"  these conditions do not concern {', '.join(self.stable_subset)}: request only those with "
                         f"--controllers {subset} (make generate CONTROLLERS={subset})")
        else:
            lines.append("  every requested controller is concerned")
        lines.append("  or change the config, or pass --allow-unstable (make ALLOW_UNSTABLE=1; allow_unstable=True) "
                     "to generate anyway, marked as such")
        super().__init__("\n".join(lines))


@lru_cache(maxsize=None)
def _bound_functions():
    args = (kp, kd, theta[0])
    return {
        "P": sp.lambdify(args, lyapunov.eq46_alpha_bound(), "math"),
        "Q": sp.lambdify(args, lyapunov.q_alpha_bound(), "math"),
        "Q22": sp.lambdify(args, lyapunov.q22_alpha_bound(), "math"),
        "delta": sp.lambdify((eps_bar, kappa, mu), lyapunov.eq48_delta_bound(), "math"),
    }


IWP_MODEL = "iwp"


def _model(config):
    return getattr(config.plant, "model", IWP_MODEL)


def _plant_gate(model_name):
    """The stability entries of another plant model: its plant.spec.json's (derive/plants), plain JSON."""
    from derive import plants  # json only
    return plants.declaration(model_name)["stability"]


def gate(config):
    """{controller: (status, note)}: "derived" for the IWP's paper arguments; another plant model's
    entries say "derived", "partly derived" or "none derived" (derive/plants/<plant>/stability.py)."""
    if _model(config) == IWP_MODEL:
        return {n: ("none derived" if n not in CONTROLLERS_WITH_LYAPUNOV else "derived",
                    "the paper gives no stability argument for (67)" if n not in CONTROLLERS_WITH_LYAPUNOV
                    else "the paper's Lyapunov argument") for n in CONTROLLER_NAMES}
    return {e["controller"]: (e["status"], e["note"]) for e in _plant_gate(_model(config))}


def _plant_conditions(config):
    """The derived conditions of another plant model, evaluated at the config's gains and theta (theta_y
    from theta, codegen/controllers.output_inertia_value): value < bound for each `lhs < rhs`."""
    from derive import io_linearisation, plants
    from .controllers import output_inertia_value
    plant = plants.load(_model(config))
    theta_y = output_inertia_value(plant, config.plant.theta)
    gains = config.gains
    values = {io_linearisation.output_gain_symbol(): theta_y,
              **{p.symbol: v for p, v in zip(plant.theta, config.plant.theta)}}
    by_name = {"alpha": gains.alpha, "k_p": gains.kp, "k_d": gains.kd, "k_i": gains.ki, "delta": gains.delta}
    inputs = f"kp = {gains.kp:g}, kd = {gains.kd:g}, theta_y = {theta_y:g}"
    rows = []
    for entry in plant.stability:
        for c in entry.conditions:
            rel = c.expression
            subs = {**values, **{s: by_name[s.name] for s in rel.free_symbols if s.name in by_name}}
            lhs, rhs = float(rel.lhs.subs(subs)), float(rel.rhs.subs(subs))
            sense = "<" if isinstance(rel, (sp.StrictLessThan, sp.LessThan)) else ">"
            rows.append(Condition(c.source.split(" ")[0], (entry.controller,),
                                  f"{sp.sstr(rel.lhs)} {sense} {sp.sstr(rel.rhs)} ({c.source})",
                                  sp.sstr(rel.lhs), lhs, rhs, inputs, sense=sense))
    return rows


def conditions(config):
    """Every condition of sections 3-5 for `config`, in the order of the paper (another plant model:
    the conditions its stability entries derive)."""
    if _model(config) != IWP_MODEL:
        return _plant_conditions(config)
    f = _bound_functions()
    gains, nnc = config.gains, config.nnc
    theta1 = config.plant.theta[0]
    inputs = f"kp = {gains.kp:g}, kd = {gains.kd:g}, theta1 = {theta1:g}"
    lyap = CONTROLLERS_WITH_LYAPUNOV
    rows = [
        Condition("(46)", lyap, "U > 0: alpha < sqrt(kp/theta1)", "alpha", gains.alpha,
                  f["P"](gains.kp, gains.kd, theta1), inputs),
        Condition("(50)/(66)", lyap, "U' <= 0: alpha < kp kd/(kp theta1 + kd^2/4)", "alpha", gains.alpha,
                  f["Q"](gains.kp, gains.kd, theta1), inputs),
        Condition("(49)/(50)", lyap, "alpha < kd/theta1 (implied by the row above)", "alpha", gains.alpha,
                  f["Q22"](gains.kp, gains.kd, theta1), inputs),
        Condition("(48)", ("nnc",), "delta > eps_bar + kappa mu^2/4 (eps_bar, mu are assumed bounds)",
                  "delta", gains.delta, f["delta"](nnc.eps_bar, nnc.kappa, nnc.mu),
                  f"eps_bar = {nnc.eps_bar:g}, kappa = {nnc.kappa:g}, mu = {nnc.mu:g}", sense=">"),
        _trajectory_condition(config),
    ]
    return rows


# |mean sin(qd)| below this counts as zero: rounding of the mean over 4096 samples is ~1e-16.
MEAN_SIN_TOLERANCE = 1e-9


def _trajectory_condition(config):
    """(9): int_0^t sin(qd) bounded, else eta2 of (35), and with it the wheel speed, drifts."""
    traj = config.trajectory
    mean = reference.eq9_mean_of_sin_reference(traj.amplitude, traj.frequency, traj.offset)
    _, c4 = internal_dynamics.zero_dynamics_coefficients()
    values = dict(zip(theta, config.plant.theta))
    values[g] = config.plant.gravity
    drift = float((theta[0] * c4).subs(values)) * mean  # d eta2/dt on average, from (35)
    wheel = drift / config.plant.theta[4]               # eta2 = theta5 q2' on y' = 0
    return Condition("(9)", CONTROLLERS_WITH_LYAPUNOV,
                     "int sin(qd) bounded: the mean of sin(qd) over a period must be 0",
                     "abs(mean sin(qd))", abs(mean), MEAN_SIN_TOLERANCE,
                     f"a = {traj.amplitude:g}, b = {traj.offset:g}; else the wheel speed drifts by "
                     f"{wheel:.3g} rad/s^2 (35)", relative=False)


def violated(config):
    return [c for c in conditions(config) if not c.holds]


def violations_by_controller(config, controllers=CONTROLLER_NAMES):
    """{controller: the violated conditions its proof needs} for each name in controllers (empty
    tuples when it is safe): what a generation with --allow-unstable records per file."""
    bad = violated(config)
    return {name: tuple(c for c in bad if name in c.controllers) for name in controllers}


def violation_note(conditions_):
    """One line for the manifest: 'generated despite violated conditions: (50)/(66) ... ; ...'."""
    if not conditions_:
        return ""
    return "generated despite violated conditions: " + "; ".join(
        f"{c.equation} {c.statement} ({c.quantity} = {c.value:.6g}, bound {c.bound:.6g})" for c in conditions_)


def violation_banner(conditions_):
    """The same as lines for a generated file's banner (each under 100 columns for the paper's rows)."""
    if not conditions_:
        return ()
    head = "WARNING: generated despite violated conditions: " + ", ".join(c.equation for c in conditions_)
    return (head, *(f"  {c.equation} {c.statement}: {c.quantity} = {c.value:.6g}, bound {c.bound:.6g}"
                     for c in conditions_))


def unstable_lines(config, controllers=CONTROLLER_NAMES):
    """What a run with --allow-unstable says (stderr, the kit README, results.md): one line per
    violated condition that concerns one of `controllers`, naming them; empty when none is."""
    return [f"{c.equation} {c.statement}: {c.quantity} = {c.value:.6g}, bound {c.bound:.6g} "
            f"({', '.join(n for n in c.controllers if n in controllers)}: no stability guarantee)"
            for c in violated(config) if any(n in c.controllers for n in controllers)]


def require_stable(config, allow_unstable=False, controllers=CONTROLLER_NAMES):
    """Raise StabilityError naming each violated condition that concerns one of `controllers`,
    unless allow_unstable; return every condition."""
    from .controllers import controller_names
    names = controller_names(_model(config))
    unknown = [n for n in controllers if n not in names]
    if unknown or not controllers:
        raise ValueError(f"controllers: expected some of {', '.join(names)} (plant model {_model(config)!r}), "
                         f"got {list(controllers)!r}")
    bad = [c for c in violated(config) if any(n in c.controllers for n in controllers)]
    if bad and not allow_unstable:
        raise StabilityError(config.source, bad, controllers)
    return conditions(config)


def display_path(path):
    """The config's path as generated files record it (no absolute path): see resources.display_path."""
    return resources.display_path(path)


def table_markdown(config):
    """The condition table as Markdown (equation, bound, value, margin, holds)."""
    lines = [
        f"Stability conditions for {escape.md_code(display_path(config.source))} (plant "
        f"{escape.md_code(config.plant.name)}, theta1 = {config.plant.theta[0]:g}). Plant: "
        f"{escape.md_text(config.plant.provenance)}",
        "",
        "| equation | controllers | condition | value | bound | margin | holds |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in conditions(config):
        margin = f"{c.relative_margin:+.1%}" if c.relative else f"{c.margin:+.3g}"
        lines.append(f"| {c.equation} | {', '.join(c.controllers)} | {c.statement} | {c.quantity} = {c.value:.6g} | "
                     f"{c.sense} {c.bound:.6g} | {margin} | {'yes' if c.holds else '**NO**'} |")
    if _model(config) != IWP_MODEL:
        lines += ["", "The gate per controller (derive/plants/" + _model(config) + "/stability.py):", "",
                  "| controller | gate | note |", "|---|---|---|"]
        lines += [f"| {name} | {status} | {escape.md_text(note)} |" for name, (status, note) in gate(config).items()]
    if config.model_based.sign_argument != "s":
        lines += ["", "Note: model_based.sign_argument = \"y\": the Lyapunov argument behind (46)-(50) covers "
                      "the robust term only on s = alpha y + y'; with sgn(y) it is not covered."]
    return "\n".join(lines) + "\n"
