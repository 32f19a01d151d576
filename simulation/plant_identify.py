"""`iwp excite` / `record` / `identify` for a model plant (the Furuta pendulum), on its simulator.

The same steps as the IWP's (simulation/excite.py, identify.py), generic in the PlantModel:

- excite: the multisine of simulation/excite.multisine (Schroeder phases, fades), scaled on the
  config's plant (the plant's simulator, open loop from the config's rest state) so that |tau| is
  at most 80 % of the saturation, the passive swing at most max_swing and the actuated speed at
  most half its measurement.max_<channel>_speed;
- record: the log a simulated rig records playing a plan (the config's encoders, their whole counts
  as angles in rad: rig_log's t, q1, q2, tau columns);
- identify: the plant's dynamics are linear in theta (M(q) q'' - rhs(q, q', 0) = Y(q, q', q'') theta
  = B u, the generated <prefix>plant_f64_regressor_rows; the IWP's are not, it identifies in phi).
  q', q'' by Savitzky-Golay differentiation of the encoder angles (scipy.signal), then Y and B u
  low-passed by the same zero-phase Butterworth (the filtered regression: what the filter does to
  one side it does to the other), each equation scaled by its residual's spread, and solved by least
  squares; standard errors from the residual variance (white-residual approximation, said so);
- validate: the identified plant replayed under the log's tau from the log's first state, its
  NRMSE against the logged passive angle.
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import excite, rig_log

SAVGOL_WINDOW = 0.021     # s: the differentiating window (21 samples at 1 ms); its cubic fit biases theta
                          # by ~ window^2 (0.7 % at 41 ms, < 0.2 % at 21 ms on the Furuta rig, 2048 counts)
SAVGOL_ORDER = 3
DEFAULT_CUTOFF = 8.0      # Hz, the regression's low-pass (above the band's 4 Hz)
EDGE = 0.5                # s dropped at both ends (the filters' transients)
PD = ctypes.POINTER(ctypes.c_double)


class IdentificationError(ValueError):
    """A log or plan that cannot identify the plant (too short, not excited, another plant)."""


def _rest(cfg):
    return (cfg.initial.q1, cfg.initial.q2, cfg.initial.dq1, cfg.initial.dq2)


def _speed_limit(cfg, sim):
    return float(getattr(cfg.measurement, f"max_{sim.shape.actuated_channel}_speed"))


def _counts(cfg, sim):
    return {c: int(getattr(cfg.measurement, f"{c}_counts_per_rev")) for c in sim.shape.channels}


@dataclass(frozen=True)
class Plan:
    t: np.ndarray
    tau: np.ndarray
    amplitude: float
    swing: float              # max |q1 - q1(0)| on the config's plant
    actuated_speed: float     # max |q2'| on it


def design(sim, cfg, *, duration=excite.DEFAULT_DURATION, band=excite.DEFAULT_BAND,
           max_swing=excite.DEFAULT_MAX_SWING) -> Plan:
    """The multisine for cfg, its amplitude scaled on cfg's plant (module docstring)."""
    period = cfg.timing.period
    t, u, _harmonics = excite.multisine(period, duration, band)
    limit_v = excite.SATURATION_SHARE * cfg.actuator.saturation
    limit_w = excite.WHEEL_SPEED_SHARE * _speed_limit(cfg, sim)
    opt = sim.options(theta=cfg.plant.theta, x0=_rest(cfg), period=period)

    def peaks(amplitude):
        out = sim.open_loop(opt, amplitude * u)
        return float(np.max(np.abs(out["q"][:, 0] - cfg.initial.q1))), float(np.max(np.abs(out["dq"][:, -1])))

    best = excite.fit_amplitude(peaks, limit_v, max_swing, limit_w)
    if best is None:
        raise IdentificationError(f"{cfg.source}: no amplitude keeps the swing within {max_swing:g} rad and the "
                                  f"actuated speed within {limit_w:g} rad/s")
    amplitude, swing, speed = best
    return Plan(t, amplitude * u, amplitude, swing, speed)


def write_plan(plan: Plan, out_dir):
    """excitation.csv (t, tau), as the IWP's `iwp excite` writes it (excite.read_plan reads it)."""
    path = Path(out_dir) / "excitation.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as f:
        f.write("t,tau\n")
        for ti, u in zip(plan.t, plan.tau):
            f.write(f"{ti:.6f},{float(u)!r}\n")
    return path


def record_simulated(sim, cfg, plan_path, out, *, phase=None, theta=None):
    """The log of a simulated rig playing the plan: the plant theta (default cfg's) from cfg's rest,
    cfg's encoders (their angles in rad), tau held over each period; the log's path."""
    t, tau = excite.read_plan(plan_path)
    period = float(np.median(np.diff(t)))
    opt = sim.options(theta=cfg.plant.theta if theta is None else theta, x0=_rest(cfg), period=period,
                      counts=_counts(cfg, sim), phase=phase)
    out_q = sim.open_loop(opt, tau)["qm"]
    return rig_log.write_log(out, t, tau, q=out_q)


@dataclass(frozen=True)
class Identification:
    theta: np.ndarray
    theta_se: np.ndarray
    condition_number: float
    samples: int
    names: tuple

    def relative_se(self):
        return self.theta_se / np.abs(self.theta)


def _regressor(sim, x, ddq, gravity):
    fn = getattr(sim._dll, f"{sim.shape.c_prefix}plant_f64_regressor_rows", None)
    if fn is None:
        raise IdentificationError(f"{sim.plant['name']}: its dynamics are not linear in theta (no regressor): "
                                  "identify it in its own parameters")
    fn.restype = ctypes.c_long
    fn.argtypes = [ctypes.c_long, *[ctypes.c_double] * len(sim.shape.constants), PD, PD, PD, PD]
    nq, nth = sim.dims["NQ"], sim.dims["NTHETA"]
    n = x.shape[0]
    x, ddq = np.ascontiguousarray(x), np.ascontiguousarray(ddq)
    Y, B = np.zeros((n, nq, nth)), np.zeros(nq)
    fn(n, *[gravity] * len(sim.shape.constants), x.ctypes.data_as(PD), ddq.ctypes.data_as(PD), Y.ctypes.data_as(PD),
       B.ctypes.data_as(PD))
    return Y, B


def regression(sim, log, *, gravity=9.81, cutoff=DEFAULT_CUTOFF):
    """(A, b): the filtered rows of Y theta = B u of one log (every coordinate's equation)."""
    from scipy import signal
    period = float(np.median(np.diff(log.t)))
    window = int(round(SAVGOL_WINDOW / period)) | 1
    edge = int(round(EDGE / period))
    if log.t.size < 2 * edge + 10 * window:
        raise IdentificationError(f"{log.source}: {log.t.size} samples: expected at least {2 * edge + 10 * window}")
    q = np.unwrap(log.q, axis=0)
    dq = signal.savgol_filter(q, window, SAVGOL_ORDER, deriv=1, delta=period, axis=0)
    ddq = signal.savgol_filter(q, window, SAVGOL_ORDER, deriv=2, delta=period, axis=0)
    qs = signal.savgol_filter(q, window, SAVGOL_ORDER, axis=0)
    Y, B = _regressor(sim, np.hstack([qs, dq]), ddq, gravity)
    # the ZOH input is held over [t_k, t_k + T): the torque about t_k is the mean of the held values
    # either side of it (u_{k-1} + u_k) / 2, else the regression would see u half a period early
    u = np.concatenate([log.tau[:1], 0.5 * (log.tau[1:] + log.tau[:-1])])
    # the angles' side went through the Savitzky-Golay smoother (q'' most): the input goes through it too
    u = signal.savgol_filter(u, window, SAVGOL_ORDER)
    sos = signal.butter(4, cutoff, fs=1.0 / period, output="sos")
    Yf = signal.sosfiltfilt(sos, Y, axis=0)[edge:-edge]
    uf = signal.sosfiltfilt(sos, u)[edge:-edge]
    nq = Y.shape[1]
    A = Yf.transpose(1, 0, 2).reshape(nq * Yf.shape[0], -1)
    b = np.concatenate([B[i] * uf for i in range(nq)])
    equation = np.repeat(np.arange(nq), Yf.shape[0])
    return A, b, equation


def identify(sim, logs, *, gravity=9.81, cutoff=DEFAULT_CUTOFF, max_relative_error=0.2):
    """theta of the plant from logs (rig_log.RigLog), least squares on the filtered regression."""
    parts = [regression(sim, log, gravity=gravity, cutoff=cutoff) for log in logs]
    A = np.vstack([p[0] for p in parts])
    b = np.concatenate([p[1] for p in parts])
    eq = np.concatenate([p[2] for p in parts])
    theta, *_ = np.linalg.lstsq(A, b, rcond=None)
    weights = np.ones_like(b)
    for i in np.unique(eq):  # each equation by its residual's spread (a passive row has B u = 0)
        spread = float(np.std((A @ theta - b)[eq == i]))
        weights[eq == i] = 1.0 / spread if spread > 0 else 1.0
    Aw, bw = A * weights[:, None], b * weights
    theta, *_ = np.linalg.lstsq(Aw, bw, rcond=None)
    residual = Aw @ theta - bw
    dof = max(Aw.shape[0] - Aw.shape[1], 1)
    cov = float(residual @ residual) / dof * np.linalg.inv(Aw.T @ Aw)
    se = np.sqrt(np.diag(cov))
    names = tuple(t["symbol"]["name"] for t in sim.plant["theta"])
    result = Identification(theta, se, float(np.linalg.cond(Aw)), int(Aw.shape[0]), names)
    worst = int(np.argmax(result.relative_se()))
    if not result.relative_se()[worst] <= max_relative_error:
        raise IdentificationError(f"{names[worst]} = {theta[worst]:.4g} +- {se[worst]:.2g}: its relative error "
                                  f"{result.relative_se()[worst]:.0%} is above {max_relative_error:.0%}: the log "
                                  "does not excite it (a longer or larger excitation)")
    return result


def validate(sim, result, log):
    """NRMSE of the passive angle of the identified plant replayed under the log's tau."""
    period = float(np.median(np.diff(log.t)))
    q = np.unwrap(log.q, axis=0)
    opt = sim.options(theta=tuple(result.theta), x0=(q[0, 0], q[0, 1], 0.0, 0.0), period=period)
    replay = sim.open_loop(opt, log.tau)["q"]
    err = replay[:, 0] - q[:, 0]
    return float(np.sqrt(np.mean(err ** 2)) / np.std(q[:, 0]))


def report(result, nrmse, truth=None):
    rows = ["| theta | estimate | std. error | relative |" + (" true |" if truth is not None else ""),
            "|---|---|---|---|" + ("---|" if truth is not None else "")]
    for i, name in enumerate(result.names):
        rows.append(f"| {name} | {result.theta[i]:.6g} | {result.theta_se[i]:.2g} | {result.relative_se()[i]:.2%} |"
                    + (f" {truth[i]:.6g} |" if truth is not None else ""))
    return "\n".join(rows) + f"\n\nCondition number {result.condition_number:.4g}, {result.samples} filtered " \
        f"equations; replay NRMSE of the passive angle {', '.join(f'{v:.4f}' for v in nrmse)}.\n"
