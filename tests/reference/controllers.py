"""The four control laws of the paper and their discrete adaptation, per the runtime contract.

Controller input x = (q1m, v1, v2, qd, qd', qd'') (measured pendulum angle, measured pendulum
and wheel velocities, reference and its two derivatives at t_k); y = qd - q1m, y' = qd' - v1,
s = alpha y + y', sgn(0) = 0.

    PID (67)           tau = -kp y - ki z - kd y'
    model-based (22)   tau = -kp y - kd y' - delta sgn(s) - theta1 qd'' - theta2 q1' + theta3 q2'
                             + theta4 g sin q1        (true theta; sgn(y) if sign_argument = "y")
    RAC (51)           tau = -kp y - kd y' - delta sgn(s) - Phi theta_hat,
                       Phi = [qd'', q1', -q2', -g sin q1]
    NNC (39)-(40)      xbar = [1, q1, q1', q2', qd''], sigma = tanh(V^T xbar), V (5, L),
                       tau = -W_hat . sigma - kp y - kd y' - delta sgn(s)

Adaptation, forward Euler at T with step k's values (NOTES' corrected signs):
    RAC  theta_hat_{k+1} = theta_hat_k + T Gamma Phi^T s
    NNC  W_{k+1} = W_k + T (s N sigma - kappa |s| N W_k)
    PID  z_{k+1} = z_k + T y_k, as (67); with params["conditional_integration"] (beyond the
         paper, off by default) frozen when (tau_unsat > sat and y_k < 0) or
         (tau_unsat < -sat and y_k > 0)  (conditional-integration anti-windup)

Projection (beyond the paper, off by default; the config's rac.projection / nnc.projection): after
the update each estimate is clipped to its box, [theta_hat_box[i][0], theta_hat_box[i][1]] (RAC) or
[-w_hat_bound, w_hat_bound] (NNC); ``project`` says on which steps it acted.

Each law is written ONCE, on "columns": the six inputs and the adaptive-state entries are either
plain floats (the simulator's loop, with the ``SCALAR`` ops: math's libm, like the C) or 1-D
numpy arrays (``one_step``, the vectorised batch API, with the ``NUMPY`` ops).
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

CONTROLLERS = ("pid", "model_based", "rac", "nnc")


def _sgn(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


SCALAR = SimpleNamespace(sin=math.sin, tanh=math.tanh, sign=_sgn, abs=abs,
                         where=lambda c, a, b: a if c else b)
NUMPY = SimpleNamespace(sin=np.sin, tanh=np.tanh, sign=np.sign, abs=np.abs, where=np.where)


def nn_weights(params: dict) -> np.ndarray:
    """V (5, L): row 0 the thresholds v0i, rows 1..4 the weights of q1, q1', q2', qd''.

    ``params["V"]`` if given, else numpy.random.default_rng(seed).uniform(-v_bound, v_bound, (5, L)).
    """
    if params.get("V") is not None:
        V = np.asarray(params["V"], dtype=float)
    else:
        rng = np.random.default_rng(params["seed"])
        V = rng.uniform(-params["v_bound"], params["v_bound"], size=(5, params["neurons"]))
    if V.shape != (5, params["neurons"]):
        raise ValueError(f"V must be (5, {params['neurons']}), got {V.shape}")
    return V


def _check(controller: str):
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; one of {CONTROLLERS}")


def adaptive_size(controller: str, params: dict) -> int:
    _check(controller)
    return {"pid": 1, "model_based": 0, "rac": 4, "nnc": int(params["neurons"])}[controller]


def initial_adaptive(controller: str, params: dict) -> tuple:
    """z(0) = 0; none; theta_hat(0) from the config; W(0) = 0."""
    _check(controller)
    if controller == "pid":
        return (0.0,)
    if controller == "model_based":
        return ()
    if controller == "rac":
        th = tuple(float(v) for v in params["theta_hat0"])
        if len(th) != 4:
            raise ValueError("theta_hat0 needs 4 entries")
        return th
    return (0.0,) * int(params["neurons"])


def prepare(controller: str, params: dict) -> SimpleNamespace:
    """The plain-float constants a law needs (Python floats: fast in the scalar loop)."""
    _check(controller)
    p = SimpleNamespace(
        kp=float(params["kp"]), kd=float(params["kd"]), ki=float(params["ki"]),
        alpha=float(params["alpha"]), delta=float(params["delta"]), g=float(params["g"]),
        T=float(params["T"]), saturation=float(params["saturation"]),
        conditional_integration=bool(params.get("conditional_integration", False)),
    )
    p.box = None  # (lower ends, upper ends) of the projection box, or None: the paper's law
    if controller == "model_based":
        p.theta = tuple(float(v) for v in params["theta"][:4])
        arg = params.get("sign_argument", "s")
        if arg not in ("s", "y"):
            raise ValueError(f"model_based sign_argument must be 's' or 'y', got {arg!r}")
        p.sign_on_s = arg == "s"
    elif controller == "rac":
        p.gamma = tuple(float(v) for v in params["gamma"])
        if len(p.gamma) != 4:
            raise ValueError("gamma needs 4 entries")
        if params.get("theta_hat_box") is not None:
            box = tuple((float(lo), float(hi)) for lo, hi in params["theta_hat_box"])
            p.box = (tuple(lo for lo, _ in box), tuple(hi for _, hi in box))
    elif controller == "nnc":
        V = nn_weights(params)
        p.L = V.shape[1]
        p.V = tuple(tuple(float(v) for v in row) for row in V)      # p.V[j][i] = V[j, i]
        ng = params["n_gain"]
        ng = (float(ng),) * p.L if np.ndim(ng) == 0 else tuple(float(v) for v in ng)
        if len(ng) != p.L:
            raise ValueError(f"n_gain needs {p.L} entries")
        p.n_gain = ng
        p.kappa = float(params["kappa"])
        if params.get("w_hat_bound") is not None:
            b = float(params["w_hat_bound"])
            p.box = ((-b,) * p.L, (b,) * p.L)
    return p


def project(a_next, p, ops=SCALAR):
    """(a_next clipped to p.box, whether a component was clipped); unchanged without a box."""
    if p.box is None:
        return a_next, ops.where(True, False, False)
    lows, highs = p.box
    out, acted = [], False
    for v, lo, hi in zip(a_next, lows, highs):
        outside = (v > hi) | (v < lo)
        out.append(ops.where(v > hi, hi, ops.where(v < lo, lo, v)))
        acted = acted | outside
    return tuple(out), acted


# ----------------------------------------------------------------------------------------------
# The laws: step(x, a, p, ops) -> (tau_unsat, a_next); x the 6 input columns, a a tuple of columns.

def step_pid(x, a, p, ops=SCALAR):
    q1, v1, _v2, qd, dqd, _ddqd = x
    (z,) = a
    y = qd - q1
    dy = dqd - v1
    tau = -p.kp * y - p.ki * z - p.kd * dy
    sat = p.saturation
    freeze = p.conditional_integration & (((tau > sat) & (y < 0.0)) | ((tau < -sat) & (y > 0.0)))
    z_next = ops.where(freeze, z, z + p.T * y)
    return tau, (z_next,)


def step_model_based(x, a, p, ops=SCALAR):
    q1, v1, v2, qd, dqd, ddqd = x
    th1, th2, th3, th4 = p.theta
    y = qd - q1
    dy = dqd - v1
    s = p.alpha * y + dy
    sg = ops.sign(s if p.sign_on_s else y)
    tau = (-p.kp * y - p.kd * dy - p.delta * sg
           - th1 * ddqd - th2 * v1 + th3 * v2 + th4 * p.g * ops.sin(q1))
    return tau, ()


def step_rac(x, a, p, ops=SCALAR):
    q1, v1, v2, qd, dqd, ddqd = x
    y = qd - q1
    dy = dqd - v1
    s = p.alpha * y + dy
    reg = (ddqd, v1, -v2, -p.g * ops.sin(q1))             # Phi, the regressor of (38)/(59)
    f_hat = reg[0] * a[0] + reg[1] * a[1] + reg[2] * a[2] + reg[3] * a[3]
    tau = -p.kp * y - p.kd * dy - p.delta * ops.sign(s) - f_hat
    T = p.T
    a_next = tuple(a[i] + T * p.gamma[i] * reg[i] * s for i in range(4))
    return tau, a_next


def step_nnc(x, a, p, ops=SCALAR):
    q1, v1, v2, qd, dqd, ddqd = x
    y = qd - q1
    dy = dqd - v1
    s = p.alpha * y + dy
    V0, V1, V2, V3, V4 = p.V
    tanh = ops.tanh
    sigma = [tanh(V0[i] + V1[i] * q1 + V2[i] * v1 + V3[i] * v2 + V4[i] * ddqd) for i in range(p.L)]
    f_hat = a[0] * sigma[0]
    for i in range(1, p.L):
        f_hat = f_hat + a[i] * sigma[i]
    tau = -f_hat - p.kp * y - p.kd * dy - p.delta * ops.sign(s)
    T, kappa, abs_s, ng = p.T, p.kappa, ops.abs(s), p.n_gain
    a_next = tuple(a[i] + T * (s * ng[i] * sigma[i] - kappa * abs_s * ng[i] * a[i]) for i in range(p.L))
    return tau, a_next


STEPS = {"pid": step_pid, "model_based": step_model_based, "rac": step_rac, "nnc": step_nnc}


def one_step(controller: str, params: dict, X, A=None, *, prepared: SimpleNamespace | None = None,
             with_projected: bool = False):
    """Vectorised batch step: X (n, 6) inputs [q1m, v1, v2, qd, qd', qd''], A (n, NA) adaptive
    states (NA = 1, 0, 4, L for pid, model_based, rac, nnc; None allowed when NA = 0).

    Returns (tau_unsat (n,), A_next (n, NA)), and with_projected (n,) bool, the rows where the
    projection clipped A_next. The PID's anti-windup decision uses tau_unsat and
    params["saturation"]; tau is not clipped here.
    """
    p = prepared if prepared is not None else prepare(controller, params)
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != 6:
        raise ValueError(f"X must be (n, 6), got {X.shape}")
    n = X.shape[0]
    na = adaptive_size(controller, params)
    A = np.zeros((n, 0)) if A is None else np.asarray(A, dtype=float)
    if A.shape != (n, na):
        raise ValueError(f"A must be ({n}, {na}) for {controller}, got {A.shape}")
    x_cols = tuple(X[:, j] for j in range(6))
    a_cols = tuple(A[:, j] for j in range(na))
    tau, a_next = STEPS[controller](x_cols, a_cols, p, NUMPY)
    a_next, projected = project(a_next, p, NUMPY)
    tau = np.broadcast_to(np.asarray(tau, dtype=float), (n,)).copy()
    A_next = np.column_stack(a_next) if na else np.zeros((n, 0))
    if with_projected:
        return tau, A_next, np.broadcast_to(np.asarray(projected, dtype=bool), (n,)).copy()
    return tau, A_next
