"""What each generated controller is made of: parameters, adaptive states, kernels, step plan.

A kernel is one paper equation turned into one static C function (through CasADi, see
c_printer.py). Everything that differs between controllers is data here (which kernels the step
calls with which arguments, how the adaptive state starts, which notes the header carries), so
codegen/spec.py can write it into one JSON spec per controller and precision and the templates
render from that spec alone. Everything numeric comes from derive/: the expressions, and the
defaults from the config.
"""
from dataclasses import dataclass, field

import sympy as sp

from derive import control_laws as laws, friction, measurement, output_dynamics, reference
from derive.symbols import (alpha, ddqd, delta, dq1, dq2, dqd, dy, g, kappa, kd, ki, kp, q1, qd,
                            sliding_variable, t, theta, theta_hat, y, z)

from . import param_sources, param_table
from .spec_schema import PARAMS_ARGUMENT as PARAMS  # the kernel input that is the params struct

# The full state every kernel sees: x = [q1, q1', q2', qd, qd', qd''] (y = qd - q1 from it).
STATE = (q1, dq1, dq2, qd, dqd, ddqd)

# Dimensions every controller shares (each rendered as a <PREFIX>_<NAME> macro).
IWP_CHANNELS = ("pendulum", "wheel")  # codegen/config.py's IWP_CHANNELS (this module imports no config)


def common_dimensions(channels=IWP_CHANNELS):
    """The dimensions every controller of a plant with these encoder channels shares."""
    return (
        ("NUM_STATE", len(STATE), "x = [q1, q1', q2', qd, qd', qd'']"),
        ("NUM_REF", 3, "ref = [qd, qd', qd''] of (69)"),
        ("NUM_ENCODERS", len(channels),
         "encoder angles " + ", ".join(f"q{i + 1} ({c})" for i, c in enumerate(channels))),
    )


COMMON_DIMENSIONS = common_dimensions()

# The dimension macro of each array argument of a kernel (a size-1 argument is a scalar).
ARG_DIMENSIONS = {"x": "NUM_STATE", "ref": "NUM_REF", "a": "NUM_ADAPTIVE", "rate": "NUM_ADAPTIVE",
                  "increment": "NUM_ADAPTIVE", "sigma": "NUM_NEURONS", "z": "NUM_NEURONS"}

# A reading beyond this angle is no physical angle for an encoder the step can difference: in
# float its ulp (0.06 rad at 1e6) dwarfs one count. It is refused, never the estimator's reference.
MAX_ANGLE = 1.0e6

# Coarse sign classes of the fields (lower, lower inclusive, upper, upper inclusive); the valid
# intervals the C checks are codegen/param_table.PARAMETERS' (spec.py), from physics.
POSITIVE = (0.0, False, None, False)
NONNEGATIVE = (0.0, True, None, False)
ANY = (None, False, None, False)
FLAG = (0.0, True, 1.0, True)


@dataclass(frozen=True)
class Param:
    """One field of the generated parameter struct."""
    name: str
    doc: str
    unit: str | None          # None: the unit of its row in param_table.PARAMETERS (the one table)
    default: tuple            # flat tuple of numbers (len = count)
    dims: tuple = ()          # dimension names whose product is the count; () for a scalar
    symbols: tuple = ()       # the SymPy symbols it stands for, one per element
    interval: tuple = POSITIVE  # valid interval of every element (see POSITIVE ...)
    # where a config holds it ("gains.kp", "plant.theta[0:4]", "nnc.input_weights()"); None: the
    # row of its name in param_table.PARAMETERS, the one table of them (none: a code constant)
    config_key: str | None = None
    ctype: str = "real"       # "real" (the build's float or double) or "uint32_t"

    def __post_init__(self):
        if self.unit is None:
            row = param_table.PARAMETERS.get(self.name)
            if row is None or row.kind != param_table.C_FIELD or not row.interval.unit:
                raise ValueError(f"Param {self.name!r}: unit None but codegen/param_table.py gives it no unit")
            object.__setattr__(self, "unit", row.interval.unit)
        if self.config_key is None and self.name in param_sources.PARAMETER_SOURCES:
            object.__setattr__(self, "config_key", param_sources.PARAMETER_SOURCES[self.name].path)

    @property
    def count(self):
        return len(self.default)

    def c_names(self, struct=PARAMS):
        if not self.dims:
            return [f"{struct}->{self.name}"]
        return [f"{struct}->{self.name}[{i}]" for i in range(self.count)]

    def comment_names(self):
        """How comments spell each element: the field name (kp, theta[0])."""
        if not self.dims:
            return [self.name]
        return [f"{self.name}[{i}]" for i in range(self.count)]


@dataclass(frozen=True)
class Kernel:
    """One paper equation as a static C function: name, equations, inputs, outputs."""
    name: str
    equations: str                      # e.g. "(51)"
    doc: str
    inputs: tuple                       # ((C argument name, (sympy symbols...)), ...), PARAMS = params
    outputs: tuple                      # ((C argument name, (sympy exprs...)), ...)
    inline: bool = False                # `static inline` (the plant's header kernels)
    # `static IWP_INLINE` (always_inline under gcc): the step kernel and the references, one call in
    # each of the four step functions, which gcc -O2 would not inline; inlined, a step is one
    # function like hand-written C (no call, no results through pointers, one stack frame)
    force_inline: bool = False


@dataclass(frozen=True)
class Call:
    """One kernel call of the step plan: kernel(args...) -> results (the kernel's outputs in
    order: y, dy, s and tau land in the step's output and its tau, arrays in locals)."""
    kernel: str
    args: tuple
    results: tuple


@dataclass(frozen=True)
class Map:
    """One element-wise function of the step plan: result[i] = function(arg[i]) over a local array
    of dimension dim, written as a loop of the portable math (codegen/portable_math.py), inlined,
    so the loop has no call and vectorises (the NNC's L activations)."""
    function: str
    arg: str
    result: str
    dim: str


@dataclass(frozen=True)
class Bound:
    """One end of a projection interval: params.<param>[i] (indexed) or params.<param>, negated
    when negate (the lower end of a symmetric box)."""
    param: str
    indexed: bool = True
    negate: bool = False


@dataclass(frozen=True)
class Projection:
    """Beyond the paper, generated only with <section>.projection = true: after every update each
    estimate is clipped to [lower, upper] and the step reports STATUS_PROJECTED."""
    config_key: str                     # the config flag that switches it on, e.g. "rac.projection"
    lower: Bound
    upper: Bound
    doc: str                            # why this projection keeps the Lyapunov argument


# Why clipping each component keeps the paper's Lyapunov argument (the header says it).
_PROJECTION_WHY = (
    "With the diagonal gain {gain}, clipping each component to its interval is the projection onto "
    "the box in the {gain}^-1-weighted norm of the Lyapunov function, the discrete form of the "
    "standard projection operator: it removes only the part of an update that leaves the box, so for "
    "{ideal} inside the box the estimate's distance to {ideal} in that norm never grows by it and the "
    "Lyapunov argument of {eq} still holds ({check}). Off by default: the law is then the paper's.")


@dataclass(frozen=True)
class Adaptive:
    """The adaptive state: what it estimates, how it starts, how its update is summed."""
    name: str
    doc: str
    dim: str                            # the dimension macro of its size
    initial_param: str | None = None    # a parameter array it starts from, else 0
    compensation_note: str = ""         # why the float build sums it compensated
    hold_param: str | None = None       # a flag parameter enabling conditional integration
    projection: Projection | None = None  # clip the estimates to a box (beyond the paper)


@dataclass(frozen=True)
class Controller:
    name: str
    title: str
    equations: str
    params: tuple
    kernels: tuple
    law: tuple                          # Calls (and Maps) evaluating the step: y, y', s, tau, the increment
    adaptive: Adaptive | None = None
    dimensions: tuple = ()              # (name, value, doc) beyond COMMON_DIMENSIONS
    locals: tuple = ()                  # (name, dimension) arrays the plan passes between calls
    code_keys: tuple = ()               # (config key, value, "layout" or "kernels"): config values the code depends on
    notes: tuple = field(default_factory=tuple)
    channels: tuple = IWP_CHANNELS      # the plant's encoder channels, in order (the measurement chain's loop)
    plant: str = "iwp"                  # the plant model (derive/plants) the law was derived for
    c_prefix: str = "iwp_"              # its C prefix (the PlantModel's): every symbol, file and macro

    @property
    def n_adaptive(self):
        return self.dimension("NUM_ADAPTIVE")

    @property
    def common_dimensions(self):
        return common_dimensions(self.channels)

    def dimension(self, name):
        return dict((n, v) for n, v, _ in (*self.common_dimensions, *self.dimensions)).get(name, 0)

    def param(self, name):
        return next(p for p in self.params if p.name == name)

    def portable_functions(self, real):
        """The portable-math functions the step plan's Maps use in a build of C type `real`:
        float only. In double the portable tanh cost more on x86-64 than libm's when tried (SSE2
        has no 64-bit integer compare, so its select does not vectorise; tests/bench counts the
        step), so double keeps libm."""
        if real != "float":
            return ()
        return tuple(dict.fromkeys(m.function for m in self.law if isinstance(m, Map)))


def _measured(expr):
    """Express y, y' through the state: y = qd - q1 (19), y' = qd' - q1'."""
    return sp.sympify(expr).subs({y: output_dynamics.eq19_output(), dy: dqd - dq1})


def _scalar(name, doc, unit, value, symbol=None, interval=POSITIVE, config_key=None):
    return Param(name, doc, unit, (value,), symbols=(symbol,) if symbol is not None else (), interval=interval,
                 config_key=config_key if name not in param_sources.PARAMETER_SOURCES else None)


# --- Parameters shared by every controller -------------------------------------------------

saturation_s = sp.Symbol("saturation", positive=True)
lowpass_a = sp.Symbol("gain", real=True)


def common_params(cfg):
    traj, meas = cfg.trajectory, cfg.measurement
    channels = getattr(cfg, "channels", IWP_CHANNELS)
    first = channels[0]
    return (
        _scalar("period", "sampling period T; the adaptation is forward Euler at T", None, cfg.timing.period,
                measurement.period),
        _scalar("saturation", "output limit |tau| <= saturation", None, cfg.actuator.saturation, saturation_s),
        _scalar("gravity", "g", None, cfg.plant.gravity, g),
        _scalar("ref_amplitude", "a of (69)", None, traj.amplitude, reference.amplitude, ANY),
        _scalar("ref_frequency", "omega of (69)", None, traj.frequency, reference.frequency, ANY),
        _scalar("ref_offset", "b of (69)", None, traj.offset, reference.offset, ANY),
        _scalar("velocity_cutoff_hz", "cutoff of the first-order velocity low-pass, below 1/(2T)", None,
                meas.velocity_cutoff_hz, measurement.cutoff_hz),
        *(_scalar(f"max_{c}_speed", f"a {c} encoder step above this speed x T is a fault", _unit(f"max_{c}_speed", "rad/s"),
                  getattr(meas, f"max_{c}_speed"), config_key=f"measurement.max_{c}_speed") for c in channels),
        _scalar("max_angle", "an encoder reading beyond +-max_angle is refused (FAULT_ANGLE_RANGE)", None,
                MAX_ANGLE),
        *(_counts(f"{c}_counts_per_rev", f"{c} encoder counts per revolution (_step_counts)",
                  _unit(f"{c}_counts_per_rev", "counts"), getattr(meas, f"{c}_counts_per_rev"),
                  config_key=f"measurement.{c}_counts_per_rev") for c in channels),
        _counts(f"{first}_zero_count", f"the {first} counter's reading at q1 = 0, "
                f"{'upright' if channels == IWP_CHANNELS else 'hanging'} (_step_counts)",
                _unit(f"{first}_zero_count", "counts"), getattr(meas, f"{first}_zero_count"), "int32_t",
                config_key=f"measurement.{first}_zero_count"),
        _counts("counter_bits", "width of both hardware counters: they wrap at 2^counter_bits (_step_counts)",
                None, meas.counter_bits),
        _counts("reprime_after_faults", "K: after K consecutive faulted steps the next reading that can be valid "
                "re-primes the measurement chain (STATUS_REPRIMED) instead of passing a wider jump check",
                None, meas.reprime_after_faults),
    )


def _unit(name, fallback):
    """None (the one parameter table's unit) for a field the table has, else the channel field's own."""
    return None if name in param_table.PARAMETERS else fallback


def _counts(name, doc, unit, value, ctype="uint32_t", config_key=None):
    return Param(name, doc, unit, (int(value),), interval=ANY, ctype=ctype,
                 config_key=config_key if name not in param_sources.PARAMETER_SOURCES else None)


def common_kernels():
    """Reference (69), tracking signals (19)/(20)/s, velocity estimator and its gain."""
    s_expr = _measured(sliding_variable())
    return (
        Kernel("reference_eq69", "(69)", "qd, qd', qd'' of the desired trajectory at time t",
               (("t", (t,)), (PARAMS, (reference.amplitude, reference.frequency, reference.offset))),
               (("ref", tuple(reference.eq69_reference())),), force_inline=True),
        Kernel("reference_phase_eq69", "(69)",
               "qd, qd', qd'' from sin and cos of the tick NCO's phase phi, with omega the NCO's realised "
               "frequency",
               (("sin_phase", (reference.phase_sin,)), ("cos_phase", (reference.phase_cos,)),
                ("omega", (reference.frequency,)), (PARAMS, (reference.amplitude, reference.offset))),
               (("ref", tuple(reference.eq69_reference_of_phase_sincos())),), force_inline=True),
        Kernel("nco_frequency", "(69)", "the omega the tick NCO realises with its phase step n per period T",
               (("phase_step", (reference.phase_step,)), (PARAMS, (measurement.period,))),
               (("omega", (reference.nco_realised_frequency(),)),)),
        # s is written out in the laws that use it ((39), (43), (51), (59)): no equation of its own,
        # so the kernel names only (19), (20) and the PID's step does not claim the NNC's (39)
        Kernel("tracking_eq19", "(19), (20)", "y = qd - q1, y' = qd' - q1', s = alpha y + y'",
               (("x", STATE), (PARAMS, (alpha,))),
               (("y", (_measured(y),)), ("dy", (_measured(dy),)), ("s", (s_expr,)))),
        Kernel("lowpass_gain", "NOTES.md measurement chain",
               "a = 1 - exp(-2 pi fc T): first-order low-pass, zero-order-hold discretisation",
               ((PARAMS, (measurement.cutoff_hz, measurement.period)),),
               (("gain", (measurement.low_pass_gain(),)),)),
        Kernel("velocity_estimate", "NOTES.md measurement chain",
               "backward difference over dt, then v = v_prev + gain (raw - v_prev)",
               (("q", (measurement.position,)), ("q_prev", (measurement.previous_position,)),
                ("v_prev", (measurement.previous_velocity,)), ("dt", (measurement.period,)),
                ("gain", (lowpass_a,))),
               (("v", (measurement.filtered_velocity(lowpass_a),)),)),
    )


def step_kernel(name, doc, *parts):
    """One kernel for everything a step evaluates from x: the tracking signals y, y', s of
    tracking_eq19, the law's tau and, for an adaptive controller, the increment T rate over one
    period (forward Euler). One CasADi function, so its cse shares the terms the law and the rate
    have in common (sin q1 in (51) and (63), s everywhere) and the step evaluates each once; the
    parts stay the single definitions of their equations. Inputs are the union of the parts'
    (by argument, in order), outputs theirs in order, a "rate" output becoming "increment"."""
    tracking = next(k for k in common_kernels() if k.name == "tracking_eq19")
    parts = (tracking, *parts)
    inputs = {}
    for part in parts:
        for arg, symbols in part.inputs:
            known = inputs.setdefault(arg, [])
            known += [s for s in symbols if s not in known]
    outputs = []
    for part in parts:
        for arg, exprs in part.outputs:
            if arg == "rate":
                inputs[PARAMS] += [measurement.period] if measurement.period not in inputs[PARAMS] else []
                arg, exprs = "increment", tuple(measurement.period * e for e in exprs)
            outputs.append((arg, tuple(exprs)))
    equations = ", ".join(dict.fromkeys(e.strip() for part in parts for e in part.equations.split(",")))
    return Kernel(name, equations, doc, tuple((a, tuple(v)) for a, v in inputs.items()), tuple(outputs),
                  force_inline=True)


def _kernel_args(kernel):
    """The step's C names for a kernel's inputs: the estimate for the adaptive state a."""
    return tuple("estimate" if arg == "a" else arg for arg, _ in kernel.inputs)


def call(kernel):
    """The step plan's call of a kernel: its inputs from the step's names, its outputs in order."""
    return Call(kernel.name, _kernel_args(kernel), tuple(arg for arg, _ in kernel.outputs))


def _pd_params(cfg, with_robust=True):
    gains = cfg.gains
    params = [_scalar("kp", "kp", None, gains.kp, kp),
              _scalar("kd", "kd", None, gains.kd, kd)]
    if with_robust:
        params += [_scalar("alpha", "alpha of s = alpha y + y'", None, gains.alpha, alpha),
                   _scalar("delta", "delta of the robust term delta sgn(s)", None, gains.delta, delta)]
    return params


def shared_kernels():
    """The common kernels a step calls on its own (tracking_eq19 is inside each step kernel)."""
    return tuple(k for k in common_kernels() if k.name != "tracking_eq19")


REGULATION_NOTE = ("Wheel-speed regulation (beyond the paper, gains.wheel_regulation = k_w): the integral of "
                   "(67) integrates y + k_w q2' (derive.control_laws.pid_integrator_wheel_regulated), so a "
                   "spinning wheel tilts the pendulum's mean angle and its gravity torque decelerates the wheel: "
                   "the averaged wheel speed decays at {rate:.3g} 1/s on this plant and reference "
                   "(derive.internal_dynamics.wheel_regulation_rate) instead of drifting.")


def wheel_regulation_rate(cfg, gain):
    """lambda of derive.internal_dynamics.wheel_regulation_rate for this config's plant and reference."""
    from derive import internal_dynamics
    th = cfg.plant.theta
    values = {theta[0]: th[0], theta[3]: th[3], theta[4]: th[4], g: cfg.plant.gravity,
              reference.amplitude: cfg.trajectory.amplitude, reference.offset: cfg.trajectory.offset,
              laws.wheel_regulation_gain: gain}
    return float(internal_dynamics.wheel_regulation_rate().subs(values).evalf())


def pid(cfg):
    gains = cfg.gains
    regulate = gains.wheel_regulation != 0.0  # beyond the paper: only generated with a nonzero gain
    integrand, rate_inputs, rate_text = laws.pid_integrator(), (("x", STATE),), "z' = y"
    if regulate:
        integrand = laws.pid_integrator_wheel_regulated()
        rate_inputs = (("x", STATE), (PARAMS, (laws.wheel_regulation_gain,)))
        rate_text = "z' = y + k_w q2' (the wheel-speed regulation, beyond the paper)"
    step = step_kernel(
        "control_eq67", f"tau = -kp y - ki z - kd y' and {rate_text}, with y, y', s",
        Kernel("control_eq67", "(67)", "tau = -kp y - ki z - kd y'",
               (("x", STATE), ("a", (z,)), (PARAMS, (kp, ki, kd))),
               (("tau", (_measured(laws.eq67_pid_control()),)),)),
        Kernel("rate_integral", "(67)", rate_text, rate_inputs,
               (("rate", (_measured(integrand),)),)))
    params = (*common_params(cfg), *_pd_params(cfg, with_robust=False),
              _scalar("ki", "ki", None, gains.ki, ki, NONNEGATIVE),
              _scalar("alpha", "alpha, only for the logged s = alpha y + y'", None, gains.alpha, alpha),
              Param("conditional_integration", "1: freeze z while saturated and integrating would drive it "
                    "further into saturation (beyond the paper); 0: (67) exactly", None,
                    (1 if cfg.gains.conditional_integration else 0,), interval=FLAG, ctype="uint32_t"))
    notes = ("Anti-windup (beyond the paper, off unless conditional_integration = 1): z is frozen while "
             "the output is saturated and integrating would drive it further into saturation.",)
    if regulate:
        rate = wheel_regulation_rate(cfg, gains.wheel_regulation)
        if not rate > 0.0:
            raise ValueError(f"gains.wheel_regulation: expected a k_w whose averaged wheel-speed rate "
                             f"(derive.internal_dynamics.wheel_regulation_rate) is positive, got "
                             f"{gains.wheel_regulation:g} giving {rate:.3g} 1/s (k_w > 0 about the hanging "
                             f"position, k_w < 0 upright): the wheel's drift would grow, not decay")
        params += (_scalar("wheel_regulation", "k_w of the wheel-speed regulation z' = y + k_w q2' (beyond "
                           "the paper)", None, gains.wheel_regulation, laws.wheel_regulation_gain, ANY),)
        notes += (REGULATION_NOTE.format(rate=rate),)
    return Controller(
        "pid", "linear PID baseline", "(67)", params,
        kernels=(*shared_kernels(), step),
        law=(call(step),),
        adaptive=Adaptive("integral", "z = int_0^t y (rad s), the integral of (67)", "NUM_ADAPTIVE",
                          compensation_note="an increment T y far below one ulp of z would be lost",
                          hold_param="conditional_integration"),
        dimensions=(("NUM_ADAPTIVE", 1, "z, the integral of (67)"),),
        code_keys=(("gains.wheel_regulation", gains.wheel_regulation, "layout"),) if regulate else (),
        notes=notes)


COMPENSATION_TEXT = " + c2 tanh(q2'/eps) - c1 tanh(q1'/eps)"
COMPENSATION_NOTE = ("Friction compensation (beyond the paper, {key}): tau of {law} + c2 tanh(q2'/eps) - c1 "
                     "tanh(q1'/eps) on the velocity estimates (derive.control_laws.coulomb_compensation).")


def _coulomb_param(cfg):
    """The Coulomb levels a compensated law feeds forward: the config's plant's (e.g. identified)."""
    return Param("coulomb", "Coulomb levels c1, c2 fed forward (beyond the paper; derive/friction.py)", None,
                 tuple(float(v) for v in cfg.plant.coulomb), ("NUM_COULOMB",), symbols=tuple(friction.coulomb),
                 interval=NONNEGATIVE, config_key="plant.coulomb")


def model_based(cfg):
    arg = cfg.model_based.sign_argument
    th = cfg.plant.theta
    params = (*common_params(cfg), *_pd_params(cfg),
              Param("theta", "theta1..theta4 of (14)-(17), the plant's true parameters", None,
                    tuple(float(v) for v in th[:4]), ("NUM_THETA",), symbols=tuple(theta[:4]),
                    interval=NONNEGATIVE))
    compensate = cfg.model_based.friction_compensation
    law, text, extra = laws.eq22_model_based_control(arg), "", ()
    dims = (("NUM_ADAPTIVE", 0, "no adaptive state"), ("NUM_THETA", 4, "theta1..theta4 of (14)-(17)"))
    notes = (f"The argument of sgn() in (22) is {arg!r} (configs: model_based.sign_argument).",)
    if compensate:  # beyond the paper: only generated with model_based.friction_compensation = true
        params += (_coulomb_param(cfg),)
        law, text, extra = laws.eq22_model_based_control_compensated(arg), COMPENSATION_TEXT, tuple(friction.coulomb)
        dims += (("NUM_COULOMB", 2, "Coulomb levels, pendulum then wheel"),)
        notes += (COMPENSATION_NOTE.format(key="model_based.friction_compensation", law="(22)"),)
    step = step_kernel(
        "control_eq22", "tau of (22) with y, y', s",
        Kernel("control_eq22", "(22)",
               f"tau = -kp y - kd y' - delta sgn({arg}) - theta1 qd'' - theta2 q1' + theta3 q2' "
               "+ theta4 g sin q1" + text,
               (("x", STATE), (PARAMS, (kp, kd, alpha, delta, *theta[:4], g, *extra))),
               (("tau", (_measured(law),)),)))
    return Controller(
        "model_based", "model-based input-output linearising controller", "(22)", params,
        kernels=(*shared_kernels(), step),
        law=(call(step),),
        dimensions=dims,
        code_keys=(("model_based.sign_argument", arg, "kernels"),
                   *((("model_based.friction_compensation", True, "layout"),) if compensate else ())),
        notes=notes)


def rac(cfg):
    regressor = output_dynamics.eq59_regressor()
    gamma_symbols = tuple(laws.rac_adaptation_gains().diagonal())
    gamma = tuple(float(v) for v in cfg.rac.gamma)
    estimates = tuple(float(v) for v in cfg.rac.theta_hat0)
    params = (*common_params(cfg), *_pd_params(cfg),
              Param("gamma", "diagonal of Gamma in (63)", None, gamma, ("NUM_ADAPTIVE",), symbols=gamma_symbols),
              Param("theta_hat0", "theta_hat(0)", None, estimates, ("NUM_ADAPTIVE",), interval=ANY))
    projection = None
    if cfg.rac.projection:
        params += (Param("theta_hat_min", "lower ends of the projection box of theta_hat (beyond the paper)",
                         None, cfg.rac.theta_hat_min, ("NUM_ADAPTIVE",), interval=ANY),
                   Param("theta_hat_max", "upper ends of the projection box of theta_hat (beyond the paper)",
                         None, cfg.rac.theta_hat_max, ("NUM_ADAPTIVE",), interval=ANY))
        projection = Projection(
            "rac.projection", Bound("theta_hat_min"), Bound("theta_hat_max"),
            "each theta_hat_i is clipped to [theta_hat_min[i], theta_hat_max[i]] after the update (63). "
            + _PROJECTION_WHY.format(gain="Gamma", ideal="the plant's theta", eq="(63)",
                                     check="config loading checks theta in the box"))
    rate = laws.eq63_rac_adaptation(regressor)
    compensate = cfg.rac.friction_compensation
    law, text, extra, dims = laws.eq51_rac_control(), "", (), (("NUM_ADAPTIVE", 4, "theta_hat1..theta_hat4 (60)"),)
    if compensate:  # beyond the paper: only generated with rac.friction_compensation = true
        params += (_coulomb_param(cfg),)
        law, text, extra = laws.eq51_rac_control_compensated(), COMPENSATION_TEXT, tuple(friction.coulomb)
        dims += (("NUM_COULOMB", 2, "Coulomb levels, pendulum then wheel"),)
    step = step_kernel(
        "control_eq51", "tau of (51) and the increment T theta_hat' of (63) with y, y', s",
        Kernel("control_eq51", "(51)",
               "tau = -kp y - kd y' - delta sgn(s) - Phi theta_hat, Phi of (59)" + text,
               (("x", STATE), ("a", tuple(theta_hat)), (PARAMS, (kp, kd, alpha, delta, g, *extra))),
               (("tau", (_measured(law),)),)),
        Kernel("rate_eq63", "(63), (59)", "theta_hat' = + Gamma Phi^T s (sign as corrected in NOTES.md)",
               (("x", STATE), (PARAMS, (alpha, g, *gamma_symbols))),
               (("rate", tuple(_measured(e) for e in rate)),)))
    return Controller(
        "rac", "adaptive regressor-based controller", "(51), (59), (63)", params,
        kernels=(*shared_kernels(), step),
        law=(call(step),),
        adaptive=Adaptive("theta_hat", "theta_hat1..theta_hat4, the estimates of theta1..theta4 (60)",
                          "NUM_ADAPTIVE", initial_param="theta_hat0",
                          compensation_note=f"the increments T Gamma Phi^T s (Gamma down to {min(gamma):g}) can lie "
                          "far below one ulp of theta_hat and would otherwise be rounded away",
                          projection=projection),
        dimensions=dims,
        code_keys=(("rac.projection", cfg.rac.projection, "layout"),
                   *((("rac.friction_compensation", True, "layout"),) if compensate else ())),
        notes=(COMPENSATION_NOTE.format(key="rac.friction_compensation", law="(51)"),) if compensate else ())


def flatten_input_weights(v):
    """V (5 x L) -> the params.v array: row-major, row 0 = thresholds v0i."""
    rows, cols = len(v), len(v[0])
    return tuple(float(v[j][i]) for j in range(rows) for i in range(cols))


def _eq43_evaluation_order(rates, n_gains, sigmas, w_hats):
    """derive's (43), W_hat_i' = s n_i sigma_i - kappa |s| n_i W_hat_i, evaluated as n_i (sigma_i s
    - W_hat_i (kappa |s|)): kappa |s| once for all neurons and |s| of the s the law computes (SymPy
    writes it |-s| otherwise, which CasADi evaluates again), 5 operations a neuron with T instead of
    7. The same equation (checked by expansion), its own roundings: bit-identical on every target."""
    s = _measured(sliding_variable())
    kappa_abs_s = sp.Mul(kappa, sp.Abs(s, evaluate=False), evaluate=False)
    ordered = []
    for rate, n_i, sigma_i, w_i in zip(rates, n_gains, sigmas, w_hats):
        term = sp.Add(sp.Mul(sigma_i, s, evaluate=False),
                      sp.Mul(sp.S.NegativeOne, sp.Mul(w_i, kappa_abs_s, evaluate=False), evaluate=False),
                      evaluate=False)
        form = sp.Mul(n_i, term, evaluate=False)
        if sp.expand(form.doit() - rate) != 0:
            raise ValueError(f"nnc: the evaluation order of (43) differs from derive's: {form} vs {rate}")
        ordered.append(form)
    return tuple(ordered)


def nnc(cfg):
    n = cfg.nnc.neurons
    v_matrix = laws.nn_input_weights(n)
    w_hat = laws.nn_output_weights(n)
    n_gains = tuple(laws.nn_adaptation_gains(n).diagonal())
    sigma_symbols = sp.symbols(f"sigma1:{n + 1}", real=True)
    activation = laws.nn_activation(n)
    to_sigma = {activation[i]: sigma_symbols[i] for i in range(n)}
    v_flat = flatten_input_weights(cfg.nnc.input_weights())  # (5, L), row 0 = thresholds
    v_symbols = tuple(v_matrix[j, i] for j in range(5) for i in range(n))
    params = (*common_params(cfg), *_pd_params(cfg),
              _scalar("kappa", "kappa of (43)", None, cfg.nnc.kappa, kappa),
              Param("n_gain", "diagonal of N in (43)", None, tuple(float(v) for v in cfg.nnc.n_diag),
                    ("NUM_NEURONS",), symbols=n_gains),
              Param("v", f"V in R^(5 x L), row-major, row 0 = thresholds v0i (seed {cfg.nnc.seed}, "
                         f"uniform in [-{cfg.nnc.v_bound:g}, {cfg.nnc.v_bound:g}])", None, v_flat,
                    ("NUM_NN_INPUTS", "NUM_NEURONS"), symbols=v_symbols, interval=ANY))
    projection = None
    if cfg.nnc.projection:
        params += (_scalar("w_hat_bound", "projection box |W_hat_i| <= w_hat_bound (beyond the paper)", None,
                           cfg.nnc.w_hat_bound),)
        projection = Projection(
            "nnc.projection", Bound("w_hat_bound", indexed=False, negate=True), Bound("w_hat_bound", indexed=False),
            "each W_hat_i is clipped to [-w_hat_bound, w_hat_bound] after the update (43): a box, not the ball "
            "||W_hat|| <= w_hat_bound, because with a diagonal N that is not a multiple of the identity the "
            "N^-1-weighted projection onto a ball is no radial scaling (and has no closed form), while onto a "
            "box it is exactly the per-component clip. "
            + _PROJECTION_WHY.format(gain="N", ideal="the ideal weights W", eq="(43)",
                                     check="||W|| <= mu of (48) gives |W_i| <= mu, and config loading checks "
                                     "mu <= w_hat_bound"))
    control = laws.eq39_nnc_control(n).xreplace(to_sigma)
    rate = laws.eq43_nnc_adaptation(n).xreplace(to_sigma)
    # sigma = tanh(z), z = V^T x_bar: the kernel computes z (the arguments of derive's tanh), a
    # loop of the portable tanh the activations (no libm call in the loop, so it vectorises)
    if not all(e.func == sp.tanh for e in activation):
        raise ValueError("nnc: derive's activation is no longer tanh; update the step plan's Map")
    hidden = tuple(e.args[0] for e in activation)
    activation_kernel = Kernel("activation_eq40", "(40)",
                               "z = V^T x_bar, x_bar = [1, q1, q1', q2', qd'']; then sigma = tanh(z) in a loop",
                               (("x", STATE), (PARAMS, v_symbols)), (("z", hidden),), force_inline=True)
    step = step_kernel(
        "control_eq39", "tau of (39) and the increment T W_hat' of (43) with y, y', s",
        Kernel("control_eq39", "(39), (40)", "tau = -W_hat^T sigma - kp y - kd y' - delta sgn(s)",
               (("x", STATE), ("sigma", sigma_symbols), ("a", tuple(w_hat)), (PARAMS, (kp, kd, alpha, delta))),
               (("tau", (_measured(control),)),)),
        Kernel("rate_eq43", "(43)", "W_hat' = s N sigma - kappa |s| N W_hat",
               (("x", STATE), ("sigma", sigma_symbols), ("a", tuple(w_hat)), (PARAMS, (alpha, kappa, *n_gains))),
               (("rate", _eq43_evaluation_order(tuple(_measured(e) for e in rate), n_gains, sigma_symbols,
                                                tuple(w_hat))),)))
    return Controller(
        "nnc", "adaptive neural-network controller", "(39), (40), (43)", params,
        kernels=(*shared_kernels(), activation_kernel, step),
        law=(call(activation_kernel), Map("tanh", "z", "sigma", "NUM_NEURONS"), call(step)),
        adaptive=Adaptive("w_hat", f"W_hat, the L = {n} output weights of (40)", "NUM_ADAPTIVE",
                          compensation_note="an increment T N (s sigma - kappa |s| W_hat) far below one ulp of "
                          "W_hat would be lost", projection=projection),
        dimensions=(("NUM_ADAPTIVE", n, "W_hat, the output weights of (40)"),
                    ("NUM_NEURONS", n, "L, the neurons of (40)"),
                    ("NUM_NN_INPUTS", 5, "x_bar = [1, q1, q1', q2', qd''] of (40)")),
        locals=(("z", "NUM_NEURONS"), ("sigma", "NUM_NEURONS")),
        code_keys=(("nnc.neurons", n, "layout"), ("nnc.projection", cfg.nnc.projection, "layout")))


BUILDERS = (pid, model_based, rac, nnc)
CONTROLLER_NAMES = tuple(build.__name__ for build in BUILDERS)  # the one list of controllers


# --- Another plant model (derive/plants): the laws whose derivation carries over ---------------

def _plant_model(cfg):
    from derive import plants  # SymPy: only generating for another plant model imports its derivation
    return plants.load(cfg.plant.model)


def _measured_for(plant, expr):
    """y, y' through the state for the plant's output y = h(q1, qd) (affine, io_linearisation)."""
    out = plant.output.expression
    qd_, dqd_, _ = plant.output.reference_symbols
    passive = plant.coordinates[0]
    rate = out.diff(passive.q) * passive.dq + out.diff(qd_) * dqd_
    return sp.sympify(expr).subs({y: out, dy: rate})


def _with_plant(controller, cfg):
    """A controller generated for another plant model: its channels and plant named."""
    import dataclasses
    return dataclasses.replace(controller, channels=tuple(cfg.channels), plant=cfg.plant.model,
                               c_prefix=_c_prefix(cfg))


def _c_prefix(cfg):
    return cfg.c_prefix


def plant_pid(cfg):
    """(67) for another plant model: the law is model-free (its x, y, y' are the plant's, as the IWP's).
    The wheel-speed regulation is not: its rate is derived from the IWP's zero dynamics."""
    if cfg.gains.wheel_regulation != 0.0:
        raise ValueError(f"gains.wheel_regulation: expected 0 for the {cfg.plant.model} plant model (the "
                         f"regulation's effect is derived for the IWP's zero dynamics only), got "
                         f"{cfg.gains.wheel_regulation:g}")
    return _with_plant(pid(cfg), cfg)


def output_inertia_value(plant, theta_values):
    """theta_y = 1/b at the passive coordinate's zero (hanging or upright as the plant defines it): the
    constant of (24) for a plant whose decoupling term b(q) is not constant (derive/io_linearisation)."""
    from derive import io_linearisation
    b = io_linearisation.decoupling_term(plant)
    at = {plant.coordinates[0].q: 0, **{p.symbol: v for p, v in zip(plant.theta, theta_values)}}
    return float(1 / b.subs(at))


def plant_model_based(cfg):
    """(22) for another plant model, by derive/io_linearisation's generic code: u = (v/theta_y - a)/b with
    y'' = a(x) + b(q) u, so that theta_y y'' = -kp y - kd y' - delta sgn(.) exactly (the IWP's (24))."""
    from derive import io_linearisation
    plant = _plant_model(cfg)
    arg = cfg.model_based.sign_argument
    if cfg.model_based.friction_compensation:
        raise ValueError(f"model_based.friction_compensation: not derived for the {plant.name} "
                         "(the compensation is the IWP's, derive/control_laws.py)")
    theta_y = io_linearisation.output_gain_symbol()
    symbols = tuple(p.symbol for p in plant.theta)
    law = _measured_for(plant, io_linearisation.model_based_law(plant, theta_y, arg, expand=False))
    extra = sorted(law.free_symbols - set(STATE) - {kp, kd, alpha, delta, theta_y, *symbols, g}, key=str)
    if extra:
        raise ValueError(f"(22) for the {plant.name} depends on {extra}, beyond x = {list(STATE)} and the params")
    n = len(symbols)
    th = tuple(float(v) for v in cfg.plant.theta)
    params = (*common_params(cfg), *_pd_params(cfg),
              Param("theta", f"theta1..theta{n} of the {plant.name} (derive/plants/{cfg.plant.model})",
                    "grouped", th, ("NUM_THETA",), symbols=symbols, interval=NONNEGATIVE, config_key="plant.theta"),
              Param("theta_y", "theta_y of (24): the output's inertia 1/b at q1 = 0, the constant the "
                    "linearised output y'' = v / theta_y has (from theta)", "V s^2/rad",
                    (output_inertia_value(plant, th),), symbols=(theta_y,)))
    singular = sorted(float(a) for a in io_linearisation.singular_angles(plant))
    step = step_kernel(
        "control_eq22", "tau of (22) with y, y', s",
        Kernel("control_eq22", "(22)",
               f"tau = (v / theta_y - a(x)) / b(q), v = -kp y - kd y' - delta sgn({arg}), "
               f"y'' = a(x) + b(q) tau of the {plant.name}",
               (("x", STATE), (PARAMS, (kp, kd, alpha, delta, *symbols, theta_y, g))),
               (("tau", (law,)),)))
    return Controller(
        "model_based", "model-based input-output linearising controller", "(22)", params,
        kernels=(*shared_kernels(), step),
        law=(call(step),),
        dimensions=(("NUM_ADAPTIVE", 0, "no adaptive state"), ("NUM_THETA", n, f"theta1..theta{n}")),
        code_keys=(("model_based.sign_argument", arg, "kernels"),),
        notes=(f"The argument of sgn() in (22) is {arg!r} (configs: model_based.sign_argument).",
               f"(22) for the {plant.name} divides by b(q), which vanishes at q1 in "
               f"{[round(a, 6) for a in singular]} rad: near there the law's voltage grows without bound "
               "and is clamped to +-saturation (a non-finite value at the singularity itself is "
               "FAULT_NONFINITE_OUTPUT, 0 V)."),
        channels=tuple(cfg.channels), plant=cfg.plant.model, c_prefix=_c_prefix(cfg))


# Per plant model, the controllers whose derivation carries over: another plant gets (67) and (22) from
# the generic code; where the RAC's and the NNC's Lyapunov steps fail for it is its stability gate's
# note (derive/plants/<plant>/stability.py, its plant.spec.json).
PLANT_BUILDERS = {"iwp": BUILDERS}
GENERIC_BUILDERS = (plant_pid, plant_model_based)


def builders(plant_model):
    return PLANT_BUILDERS.get(plant_model, GENERIC_BUILDERS)


def controller_names(plant_model="iwp"):
    """The controllers generated for a plant model, in order."""
    return tuple(_name(build) for build in builders(plant_model))


def _name(build):
    return build.__name__.removeprefix("plant_")


def all_controllers(cfg):
    return tuple(build(cfg) for build in builders(getattr(cfg.plant, "model", "iwp")))
