"""What each generated controller is made of: its parameters, adaptive states and kernels.

A kernel is one paper equation turned into one static C function (through CasADi, see
c_printer.py); the Jinja templates compose the kernels into the runtime (velocity estimator,
reference, saturation, fault handling, forward-Euler adaptation). Everything numeric comes from
derive/: the expressions, and the defaults from the config.
"""
from dataclasses import dataclass, field
import math

import sympy as sp

from derive import control_laws as laws, measurement, output_dynamics, reference
from derive.symbols import (alpha, ddqd, delta, dq1, dq2, dqd, dy, g, kappa, kd, ki, kp, q1, qd,
                            sliding_variable, t, theta, theta_hat, y, z)

CONTROLLER_NAMES = ("pid", "model_based", "rac", "nnc")

# Status bits every generated step returns (rendered into each header; the binding reads them here).
STATUS_BITS = (
    ("STATUS_OK", 0, "the output is the control law's value"),
    ("STATUS_SATURATED", 1, "the output was clamped to +-saturation"),
    ("FAULT_NONFINITE_INPUT", 2, "a NaN or Inf measurement, reference or state: 0 V"),
    ("FAULT_ENCODER_JUMP", 4, "an encoder step above max speed x T: 0 V"),
    ("FAULT_NONFINITE_OUTPUT", 8, "a non-finite law or adaptation rate: 0 V"),
    ("FAULT_BAD_PARAMS", 16, "init refused the parameters"),
    ("FAULT_NOT_INITIALISED", 32, "step before a successful init: 0 V"),
)
FAULT_MASK = sum(value for name, value, _ in STATUS_BITS if name.startswith("FAULT_"))

# The full state every kernel sees: x = [q1, q1', q2', qd, qd', qd''] (y = qd - q1 from it).
STATE = (q1, dq1, dq2, qd, dqd, ddqd)
STATE_DOC = ("q1 (rad)", "q1' (rad/s)", "q2' (rad/s)", "qd (rad)", "qd' (rad/s)", "qd'' (rad/s^2)")


@dataclass(frozen=True)
class Param:
    """One field of the generated parameter struct."""
    name: str
    doc: str
    default: tuple        # flat tuple of floats (len = size)
    size: int = 1         # 1: scalar; >1: array
    symbols: tuple = ()   # the SymPy symbols it stands for, one per element
    positive: bool = True  # check_params requires > 0 (else >= 0 or any finite)
    nonnegative: bool = False

    def c_names(self, struct="p"):
        if self.size == 1:
            return [f"{struct}->{self.name}"]
        return [f"{struct}->{self.name}[{i}]" for i in range(self.size)]


@dataclass(frozen=True)
class Kernel:
    """One paper equation as a static C function: name, equations, inputs, outputs."""
    name: str
    equations: str                      # e.g. "(51)"
    doc: str
    inputs: tuple                       # ((C argument name, (sympy symbols...)), ...), "p" = params
    outputs: tuple                      # ((C argument name, (sympy exprs...)), ...)


@dataclass(frozen=True)
class Controller:
    name: str
    title: str
    equations: str
    params: tuple
    adaptive_name: str | None
    adaptive_doc: str
    adaptive_initial: tuple
    kernels: tuple
    control_kernel: str
    rate_kernel: str | None
    notes: tuple = field(default_factory=tuple)

    @property
    def n_adaptive(self):
        return len(self.adaptive_initial)

    def param(self, name):
        return next(p for p in self.params if p.name == name)


def _measured(expr):
    """Express y, y' through the state: y = qd - q1 (19), y' = qd' - q1'."""
    return sp.sympify(expr).subs({y: output_dynamics.eq19_output(), dy: dqd - dq1})


# --- Parameters shared by every controller -------------------------------------------------

saturation_s = sp.Symbol("saturation", positive=True)


def common_params(cfg):
    traj, meas = cfg.trajectory, cfg.measurement
    return (
        Param("period", "sampling period T (s); the adaptation is forward Euler at T", (cfg.timing.period,),
              symbols=(measurement.period,)),
        Param("saturation", "output limit |tau| <= saturation (V)", (cfg.actuator.saturation,), symbols=(saturation_s,)),
        Param("gravity", "g (m/s^2)", (cfg.plant.gravity,), symbols=(g,)),
        Param("ref_amplitude", "a of (69) (rad)", (traj.amplitude,), symbols=(reference.amplitude,), positive=False),
        Param("ref_frequency", "omega of (69) (rad/s)", (traj.frequency,), symbols=(reference.frequency,), positive=False),
        Param("ref_offset", "b of (69) (rad)", (traj.offset,), symbols=(reference.offset,), positive=False),
        Param("velocity_cutoff_hz", "cutoff of the first-order velocity low-pass (Hz), below 1/(2T)",
              (meas.velocity_cutoff_hz,), symbols=(measurement.cutoff_hz,)),
        Param("max_pendulum_speed", "a pendulum encoder step above this speed x T is a fault (rad/s)",
              (meas.max_pendulum_speed,)),
        Param("max_wheel_speed", "a wheel encoder step above this speed x T is a fault (rad/s)",
              (meas.max_wheel_speed,)),
    )


def common_kernels():
    """Reference (69), tracking signals (19)/(20)/s, velocity estimator and its gain."""
    s_expr = _measured(sliding_variable())
    return (
        Kernel("reference_eq69", "(69)", "qd, qd', qd'' of the desired trajectory at time t",
               (("t", (t,)), ("p", (reference.amplitude, reference.frequency, reference.offset))),
               (("ref", tuple(reference.eq69_reference())),)),
        Kernel("tracking_eq19", "(19), (20), (39)", "y = qd - q1, y' = qd' - q1', s = alpha y + y'",
               (("x", STATE), ("p", (alpha,))),
               (("e", (_measured(y), _measured(dy), s_expr)),)),
        Kernel("lowpass_gain", "NOTES.md measurement chain",
               "a = 1 - exp(-2 pi fc T): first-order low-pass, zero-order-hold discretisation",
               (("p", (measurement.cutoff_hz, measurement.period)),),
               (("a", (measurement.low_pass_gain(),)),)),
        Kernel("velocity_estimate", "NOTES.md measurement chain",
               "backward difference over dt, then v = v_prev + a (raw - v_prev)",
               (("q", (measurement.position, measurement.previous_position, measurement.previous_velocity)),
                ("c", (measurement.period, sp.Symbol("a_lpf")))),
               (("v", (measurement.filtered_velocity(sp.Symbol("a_lpf")),)),)),
    )


def _pd_params(cfg, with_robust=True):
    gains = cfg.gains
    params = [Param("kp", "kp (V/rad)", (gains.kp,), symbols=(kp,)),
              Param("kd", "kd (V s/rad)", (gains.kd,), symbols=(kd,))]
    if with_robust:
        params += [Param("alpha", "alpha of s = alpha y + y' (1/s)", (gains.alpha,), symbols=(alpha,)),
                   Param("delta", "delta of the robust term delta sgn(s) (V)", (gains.delta,), symbols=(delta,))]
    return params


def pid(cfg):
    gains = cfg.gains
    params = (*common_params(cfg), *_pd_params(cfg, with_robust=False),
              Param("ki", "ki (V/(rad s))", (gains.ki,), symbols=(ki,), positive=False, nonnegative=True),
              Param("alpha", "alpha, only for the logged s = alpha y + y'", (gains.alpha,), symbols=(alpha,)))
    return Controller(
        "pid", "linear PID baseline", "(67)", params, "integral", "z = int_0^t y (rad s)", (0.0,),
        kernels=(*common_kernels(),
                 Kernel("control_eq67", "(67)", "tau = -kp y - ki int(y) - kd y'",
                        (("x", STATE), ("a", (z,)), ("p", (kp, ki, kd))), (("tau", (_measured(laws.eq67_pid_control()),)),)),
                 Kernel("rate_integral", "(67)", "z' = y", (("x", STATE),),
                        (("rate", (_measured(laws.pid_integrator()),)),))),
        control_kernel="control_eq67", rate_kernel="rate_integral",
        notes=("Anti-windup: the integral is frozen while the output is saturated and integrating would drive "
               "it further into saturation (conditional integration).",))


def model_based(cfg):
    arg = cfg.model_based.sign_argument
    th = cfg.plant.theta
    params = (*common_params(cfg), *_pd_params(cfg),
              Param("theta", "theta1..theta4 of (14)-(17), the plant's true parameters", tuple(th[:4]), 4,
                    symbols=tuple(theta[:4]), positive=False, nonnegative=True))
    return Controller(
        "model_based", "model-based input-output linearising controller", "(22)", params, None, "", (),
        kernels=(*common_kernels(),
                 Kernel("control_eq22", "(22)",
                        f"tau = -kp y - kd y' - delta sgn({arg}) - theta1 qd'' - theta2 q1' + theta3 q2' + theta4 g sin q1",
                        (("x", STATE), ("p", (kp, kd, alpha, delta, *theta[:4], g))),
                        (("tau", (_measured(laws.eq22_model_based_control(arg)),)),))),
        control_kernel="control_eq22", rate_kernel=None,
        notes=(f"The argument of sgn() in (22) is {arg!r} (configs: model_based.sign_argument).",))


def rac(cfg):
    regressor = output_dynamics.eq59_regressor()
    gamma_symbols = tuple(laws.rac_adaptation_gains().diagonal())
    params = (*common_params(cfg), *_pd_params(cfg),
              Param("gamma", "diagonal of Gamma in (63)", tuple(cfg.rac.gamma), 4, symbols=gamma_symbols),
              Param("theta_hat0", "theta_hat(0)", tuple(cfg.rac.theta_hat0), 4, positive=False))
    rate = laws.eq63_rac_adaptation(regressor)
    return Controller(
        "rac", "adaptive regressor-based controller", "(51), (59), (63)", params, "theta_hat",
        "theta_hat1..theta_hat4, the estimates of theta1..theta4 (60)", tuple(cfg.rac.theta_hat0),
        kernels=(*common_kernels(),
                 Kernel("control_eq51", "(51)",
                        "tau = -kp y - kd y' - delta sgn(s) - Phi theta_hat, Phi of (59)",
                        (("x", STATE), ("a", tuple(theta_hat)), ("p", (kp, kd, alpha, delta, g))),
                        (("tau", (_measured(laws.eq51_rac_control()),)),)),
                 Kernel("rate_eq63", "(63), (59)", "theta_hat' = + Gamma Phi^T s (sign as corrected in NOTES.md)",
                        (("x", STATE), ("p", (alpha, g, *gamma_symbols))),
                        (("rate", tuple(_measured(e) for e in rate)),))),
        control_kernel="control_eq51", rate_kernel="rate_eq63")


def flatten_input_weights(v):
    """V (5 x L) -> the params.v array: row-major, row 0 = thresholds v0i."""
    rows, cols = len(v), len(v[0])
    return tuple(float(v[j][i]) for j in range(rows) for i in range(cols))


def nnc(cfg):
    n = cfg.nnc.neurons
    v_matrix = laws.nn_input_weights(n)
    w_hat = laws.nn_output_weights(n)
    n_gains = tuple(laws.nn_adaptation_gains(n).diagonal())
    sigma_symbols = sp.symbols(f"sigma1:{n + 1}", real=True)
    activation = laws.nn_activation(n)
    to_sigma = {activation[i]: sigma_symbols[i] for i in range(n)}
    v_default = cfg.nnc.input_weights()  # (5, L), row 0 = thresholds
    v_flat = flatten_input_weights(v_default)
    params = (*common_params(cfg), *_pd_params(cfg),
              Param("kappa", "kappa of (43)", (cfg.nnc.kappa,), symbols=(kappa,)),
              Param("n_gain", "diagonal of N in (43)", tuple(cfg.nnc.n_diag), n, symbols=n_gains),
              Param("v", f"V in R^(5 x L), row-major, row 0 = thresholds v0i (seed {cfg.nnc.seed}, "
                         f"uniform in [-{cfg.nnc.v_bound:g}, {cfg.nnc.v_bound:g}])", v_flat, 5 * n,
                    symbols=tuple(v_matrix[j, i] for j in range(5) for i in range(n)), positive=False))
    control = laws.eq39_nnc_control(n).xreplace(to_sigma)
    rate = laws.eq43_nnc_adaptation(n).xreplace(to_sigma)
    return Controller(
        "nnc", "adaptive neural-network controller", "(39), (40), (43)", params, "w_hat",
        f"W_hat, the L = {n} output weights of (40)", (0.0,) * n,
        kernels=(*common_kernels(),
                 Kernel("activation_eq40", "(40)", "sigma = tanh(V^T x_bar), x_bar = [1, q1, q1', q2', qd'']",
                        (("x", STATE), ("p", tuple(v_matrix[j, i] for j in range(5) for i in range(n)))),
                        (("sigma", tuple(activation)),)),
                 Kernel("control_eq39", "(39), (40)", "tau = -W_hat^T sigma - kp y - kd y' - delta sgn(s)",
                        (("x", STATE), ("sigma", sigma_symbols), ("a", tuple(w_hat)), ("p", (kp, kd, alpha, delta))),
                        (("tau", (_measured(control),)),)),
                 Kernel("rate_eq43", "(43)", "W_hat' = s N sigma - kappa |s| N W_hat",
                        (("x", STATE), ("sigma", sigma_symbols), ("a", tuple(w_hat)), ("p", (alpha, kappa, *n_gains))),
                        (("rate", tuple(_measured(e) for e in rate)),))),
        control_kernel="control_eq39", rate_kernel="rate_eq43")


def all_controllers(cfg):
    return (pid(cfg), model_based(cfg), rac(cfg), nnc(cfg))
