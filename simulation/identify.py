"""From a rig's log to its plant parameters: `iwp identify`'s estimator (the filter, the regression,
its errors and refusals; what is done with the result, replay and outputs, is
simulation/identify_results.py's). A little over 500 lines: the filter and the regression share the
constants below and are one estimator; split, each half would import the other's.

The estimator. (1) is linear in phi (Table 1): Y(q, q', q'') phi = u = [0, tau], with Y from
derive.identification (derived from the model, not retyped). Only q is measured, so both sides
pass through the same state-variable filter F(s) = lambda^3/(s + lambda)^3: the columns need
F{q''} = s^2 F q, F{q'} = s F q and F{h(q)}, all states of F, so no angle is differentiated
numerically. F is discretised exactly: with a first-order hold on the sampled angles (and on
h(q)) and a zero-order hold on tau, which is what the rig applies. The third order matters: with
lambda^2/(s + lambda)^2, s^2 F q = lambda^2 (q - F q) - 2 lambda s F q passes the interpolation
error of the samples through lambda^2, and that leaks into the small friction terms (theta2
3 % off at lambda = 40 rad/s on an ideal log, measured; with the third order 0.001 %). The
filter starts at rest at each segment's first sample, and that segment's first 16/lambda s
(the filter's transient) are left out of the fit.

Both rows are stacked, each with a constant nuisance column (with_offsets: an encoder zero
error and an amplifier offset are constants near hanging; left out, they leak into the friction
terms), and solved by least squares, weighted by the inverse of each row's residual RMS (two
passes). Row 1 has no input, so the scale of phi is fixed by row 2, the one holding tau. The
standard errors are the heteroskedasticity- and autocorrelation-consistent (Newey-West) ones,
because the filtered residuals are correlated over ~1/lambda. theta and its standard errors come
from phi through (14)-(18) and their Jacobian, lambdified from derive.parameters.

Coulomb friction (beyond the paper, on by default; coulomb=False: the paper's class). The
Coulomb levels c1, c2 of derive/friction.py enter (1) linearly, through the columns Yc(q') of
derive.identification.coulomb_regressor: nonlinear in q', so evaluated on a zero-phase speed
estimate (velocity_estimate: a least-squares line over +-VELOCITY_WINDOW) and filtered like the
angle-only part. Their estimates get standard errors like phi's; a level further below 0 than
twice its error is not a physical plant. The standard errors add, in quadrature, the shifts of
two refits (_with_systematic: the filter bandwidth and the speed window), the systematic part
the Newey-West term cannot see. Whether the model class explains the log at all is
simulation/adequacy.py's check (identify_results.check_adequacy), run by write_outputs.

Refusals (NotExcitedError, the reason and the parameters named). The pendulum does not swing or
the wheel does not turn (the parameters whose regressor columns then vanish are found by
derive.identification.unexcited_parameters); the column-scaled regression is singular
(cond > MAX_CONDITION: its weakest direction names the parameters); a parameter's relative
standard error exceeds max_relative_error (default 10 %); the estimate is not a physical plant.

Noise and missing samples. Angle noise passes through F; its bias is of the order of the noise
power over the signal power in the filtered columns (white noise of 1e-3 rad on both angles,
4x a count of the pendulum encoder, is tested to stay within the tolerances). A missing sample
(a gap in t, or a row with an empty field: simulation.rig_log) splits the log: each segment is
filtered on its own, nothing is interpolated. Jitter is reported, not corrected.

Validation (simulation/identify_results.py, with the outputs: the plants.toml entry, the figure,
the report). The identified plant is replayed with the logged tau (held through gaps) from the
logged initial state (angles of the first sample, speeds from the slope over the first 10 ms)
through the project's simulator with the log's encoder resolution (simulation.open_loop, encoder
phase 0), and the normalised RMS error (RMS of the error over the standard deviation of the
measured signal) of q1 and of the wheel speed (s F q2 of the logged and of the simulated encoder
angles) is reported. numpy only, so a run needs neither scipy nor statsmodels: the 15-line matrix
exponential replaces scipy's expm and the Newey-West sum statsmodels' HAC covariance;
tests/test_identify.py holds both to those libraries (within 1e-12 and 1e-10).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp

from derive import friction, identification, model, parameters
from derive.symbols import g, phi as PHI, q1, q2, tau as TAU

from . import adequacy

DEFAULT_BANDWIDTH = 20.0      # rad/s, lambda of F(s): above the rig's modes, below the count noise
SETTLE_LAMBDA_TIMES = 16.0    # transient left out per segment: 16/lambda s ((1 + 16 + 128) e^-16 ~ 2e-5)
MAX_CONDITION = 100.0         # of the column-scaled regression (the multisine of iwp excite: 12 to 19)
DEFAULT_MAX_RELATIVE_ERROR = 0.10
MIN_PENDULUM_SWING = 0.05     # rad peak to peak (32 counts of a 4000-count encoder)
MIN_WHEEL_TURN = 1.0          # rad peak to peak
NEWEY_WEST_LAMBDA_TIMES = 6.0  # lags of the HAC covariance: 6/lambda s
INITIAL_SLOPE_TIME = 0.1      # s: initial speeds of the replay (a parabola through the first 0.1 s)
VELOCITY_WINDOW = 0.01        # s: half-width of the local line that estimates q' for the Coulomb columns
SYSTEMATIC_BANDWIDTH_RATIO = 0.6  # the refits whose shifts enter the standard errors (_with_systematic)
SYSTEMATIC_WINDOW_RATIO = 2.0

PHI_MEANING = ("total inertia", "wheel inertia", "gravity moment m1 lc1 + m2 l1", "pendulum friction",
               "wheel friction")
COULOMB_NAMES = tuple(f"c{i + 1} ({f.joint} Coulomb friction, V)" for i, f in enumerate(friction.FRICTION_TERMS))


class NotExcitedError(ValueError):
    """The logs do not determine every parameter; the message says which and why."""


# --- the filter ------------------------------------------------------------------------------

def _expm(a):
    """exp(a) of a small matrix: scaling and squaring of a 20-term Taylor series."""
    norm = np.linalg.norm(a, 1)
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = a / 2.0 ** squarings
    out, term = np.eye(a.shape[0]), np.eye(a.shape[0])
    for k in range(1, 21):
        term = term @ scaled / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


@dataclass(frozen=True)
class StateVariableFilter:
    """F(s) = lambda^n/(s + lambda)^n with states x = [F u, s F u, ..., s^(n-1) F u], discretised
    exactly for a held input. n = 3 (the default) gives F u, s F u and s^2 F u as states: with
    n = 2, s^2 F u = lambda^2 (u - F u) - 2 lambda s F u feeds the interpolation error of the
    sampled u through lambda^2, a relative error lambda^2 T^2/12 of the q'' columns that leaks
    into the small friction terms (3 % on theta2 at lambda = 40 rad/s, measured)."""
    bandwidth: float
    period: float
    order: int = 3

    def _continuous(self):
        lam, n = self.bandwidth, self.order
        a = np.zeros((n, n))
        a[:-1, 1:] = np.eye(n - 1)
        a[-1] = [-math.comb(n, k) * lam ** (n - k) for k in range(n)]  # (s + lam)^n, companion form
        b = np.zeros(n)
        b[-1] = lam ** n
        return a, b

    @property
    @lru_cache(maxsize=None)
    def matrices(self):
        """Phi, Gamma0, Gamma1: x[k+1] = Phi x[k] + Gamma0 u[k] + Gamma1 (u[k+1] - u[k])."""
        a, b = self._continuous()
        n = self.order
        m = np.zeros((n + 2, n + 2))
        m[:n, :n], m[:n, n], m[n, n + 1] = a, b, 1.0
        e = _expm(m * self.period)
        return e[:n, :n], e[:n, n], e[:n, n + 1] / self.period

    def powers(self, count):
        """Phi^m for m = 0 .. count-1, (count, n, n), in closed form: A = -lambda I + N with N
        nilpotent, so Phi^m = exp(A m T) = e^(-lambda m T) sum_j N^j (m T)^j / j!."""
        a, _ = self._continuous()
        n = self.order
        nil = a + self.bandwidth * np.eye(n)
        t = self.period * np.arange(count)
        out = np.zeros((count, n, n))
        term = np.eye(n)
        for j in range(n):
            out += (t ** j / math.factorial(j))[:, None, None] * term
            term = term @ nil
        return out * np.exp(-self.bandwidth * t)[:, None, None]

    def _drive(self, u, hold):
        phi_d, gamma0, gamma1 = self.matrices
        du = np.zeros_like(u)
        if hold == "first":
            du[:-1] = u[1:] - u[:-1]
        elif hold != "zero":
            raise ValueError(f"hold: expected 'first' or 'zero', got {hold!r}")
        return np.einsum("i,nm->nim", gamma0, u) + np.einsum("i,nm->nim", gamma1, du)

    def run(self, u, hold):
        """Filter the columns of u (n, m) from rest at u[0]; hold 'first' (angles: linear between
        samples) or 'zero' (tau: held over the period). Returns (F u, s F u, s^2 F u), each (n, m).

        x[k] = rest(u[0]) + sum_{j<k} Phi^(k-1-j) drive(u - u[0])[j], a convolution done by FFT
        (the recurrence, step by step, is `run_recurrence`; the tests compare the two)."""
        u = np.asarray(u, dtype=float)
        count = u.shape[0]
        drive = self._drive(u - u[0], hold)                        # (n, order, m)
        kernel = self.powers(count)                                 # (n, order, order)
        size = 1 << int(math.ceil(math.log2(2 * count)))
        k_hat = np.fft.rfft(kernel, size, axis=0)                   # (f, i, l)
        d_hat = np.fft.rfft(drive, size, axis=0)                    # (f, l, m)
        conv = np.fft.irfft(np.einsum("fil,flm->fim", k_hat, d_hat), size, axis=0)[:count]
        x = np.zeros_like(conv)
        x[1:] = conv[:-1]                                           # x[k] sums drives j < k
        x[:, 0] += u[0]
        return x[:, 0], x[:, 1], x[:, 2]

    def run_recurrence(self, u, hold):
        """As run, by the recurrence x[k+1] = Phi x[k] + drive[k] (slow: one step per sample)."""
        u = np.asarray(u, dtype=float)
        phi_d = self.matrices[0]
        drive = self._drive(u, hold)
        x = np.zeros((u.shape[0], self.order, u.shape[1]))
        x[0, 0] = u[0]
        for k in range(u.shape[0] - 1):
            x[k + 1] = phi_d @ x[k] + drive[k]
        return x[:, 0], x[:, 1], x[:, 2]


# --- the regression --------------------------------------------------------------------------

@lru_cache(maxsize=None)
def _numeric_parts():
    """The regressor split (derive.identification) as numbers and functions of (q1, q2, g), and
    the Coulomb columns Yc as functions of the joint speeds (dq1, dq2)."""
    a2, a1, y0 = identification.regressor_parts()
    rows, cols = y0.shape
    a2n = np.array([[[float(v) for v in a2[r][c]] for c in range(cols)] for r in range(rows)])
    a1n = np.array([[[float(v) for v in a1[r][c]] for c in range(cols)] for r in range(rows)])
    angle_terms = [(r, c, sp.lambdify((q1, q2, g), y0[r, c], "numpy"))
                   for r in range(rows) for c in range(cols) if y0[r, c] != 0]
    u = model.input_vector()
    inputs = [(r, sp.lambdify(TAU, u[r], "numpy")) for r in range(u.shape[0]) if u[r] != 0]
    yc = identification.coulomb_regressor()
    speeds = tuple(f.speed for f in friction.FRICTION_TERMS)
    coulomb_terms = [(r, c, sp.lambdify(speeds, yc[r, c], "numpy"))
                     for r in range(yc.shape[0]) for c in range(yc.shape[1]) if yc[r, c] != 0]
    return a2n, a1n, angle_terms, inputs, coulomb_terms


def velocity_estimate(q, period, window=VELOCITY_WINDOW):
    """q' (n, m) of sampled angles q (n, m): the slope of the least-squares line through the samples
    within +-window of each one (m_w = round(window/period) on each side; zero phase, so the
    estimate crosses zero where the speed does, not a filter's lag later; its noise is that of the
    angles over T sqrt(sum k^2)); near the ends, the line through the samples that exist."""
    q = np.asarray(q, dtype=float)
    n = q.shape[0]
    half = max(1, int(round(window / period)))
    if n < 2 * half + 1:
        half = max(1, (n - 1) // 2)
    k = np.arange(-half, half + 1, dtype=float)
    weights = k / (period * np.sum(k * k))
    out = np.empty_like(q)
    for j in range(q.shape[1]):
        out[:, j] = np.convolve(q[:, j], weights[::-1], mode="same")
    for i in list(range(min(half, n))) + list(range(max(n - half, half), n)):
        lo, hi = max(0, i - half), min(n, i + half + 1)
        t = period * np.arange(lo - i, hi - i)
        tc = t - t.mean()
        out[i] = tc @ (q[lo:hi] - q[lo:hi].mean(axis=0)) / (tc @ tc)
    return out


@dataclass
class Regression:
    x: np.ndarray        # (n, rows, 5 or 7) filtered regressor: phi1..phi5 [, c1, c2]
    y: np.ndarray        # (n, rows) filtered input
    q_range: np.ndarray  # (2,) peak-to-peak of q1, q2 over the logs (the largest segment range)
    samples: int
    skipped_segments: int
    coulomb: bool = False  # whether x holds the Coulomb columns


def filtered_regression(logs, bandwidth=DEFAULT_BANDWIDTH, gravity=9.81, coulomb=True,
                        velocity_window=VELOCITY_WINDOW) -> Regression:
    """Rows F{Y} and F{u} of every segment of every log, the filter transients left out; coulomb:
    with the columns F{Yc(q')} of the Coulomb levels, on the estimated speeds (velocity_estimate)."""
    a2, a1, angle_terms, inputs, coulomb_terms = _numeric_parts()
    rows, cols = a2.shape[:2]
    n_coulomb = len(friction.coulomb) if coulomb else 0
    xs, ys, ranges, skipped = [], [], np.zeros(2), 0
    for log in logs:
        svf = StateVariableFilter(bandwidth, log.period)
        settle = int(math.ceil(SETTLE_LAMBDA_TIMES / bandwidth / log.period))
        for start, stop in log.segments:
            if stop - start <= settle + 10:
                skipped += 1
                continue
            q = log.q[start:stop]
            ranges = np.maximum(ranges, np.ptp(q, axis=0))
            h = np.stack([f(q[:, 0], q[:, 1], gravity) * np.ones(len(q)) for _, _, f in angle_terms], axis=1) \
                if angle_terms else np.zeros((len(q), 0))
            fq0, fq1, fq2 = svf.run(q, "first")
            fh = svf.run(h, "first")[0] if angle_terms else h
            u = np.stack([f(log.tau[start:stop]) * np.ones(len(q)) for _, f in inputs], axis=1)
            fu = svf.run(u, "zero")[0]
            x = np.zeros((len(q), rows, cols + n_coulomb))
            x[:, :, :cols] = np.einsum("rci,ni->nrc", a2, fq2) + np.einsum("rci,ni->nrc", a1, fq1)
            for j, (r, c, _) in enumerate(angle_terms):
                x[:, r, c] += fh[:, j]
            if n_coulomb:
                v = velocity_estimate(q, log.period, velocity_window)
                hc = np.stack([f(v[:, 0], v[:, 1]) * np.ones(len(q)) for _, _, f in coulomb_terms], axis=1)
                fhc = svf.run(hc, "first")[0]
                for j, (r, c, _) in enumerate(coulomb_terms):
                    x[:, r, cols + c] += fhc[:, j]
            y = np.zeros((len(q), rows))
            for j, (r, _) in enumerate(inputs):
                y[:, r] = fu[:, j]
            xs.append(x[settle:])
            ys.append(y[settle:])
    if not xs:
        raise NotExcitedError("no segment of the logs is longer than the filter's transient "
                              f"({SETTLE_LAMBDA_TIMES / bandwidth:.3g} s)")
    x, y = np.concatenate(xs), np.concatenate(ys)
    return Regression(x, y, ranges, int(x.shape[0]), skipped, bool(n_coulomb))


def with_offsets(x):
    """The regressor with one constant column per row: nuisance offsets, a constant torque in
    row 1 (what a pendulum encoder zero error delta makes of phi3 g sin q1 near hanging: about
    phi3 g delta; the floor of the encoder gives delta ~ half a count) and a voltage offset of
    the amplifier in row 2. Without them such a constant leaks into the small friction terms."""
    n, rows, cols = x.shape
    out = np.zeros((n, rows, cols + rows))
    out[:, :, :cols] = x
    for r in range(rows):
        out[:, r, cols + r] = 1.0
    return out


def _solve(x, y, weights):
    """Weighted least squares through the normal equations (the scaled regression is well
    conditioned, or refused, so squaring its condition number costs nothing that matters)."""
    w2 = weights ** 2
    normal = np.einsum("nrc,nrd,r->cd", x, x, w2)
    return np.linalg.solve(normal, np.einsum("nrc,nr,r->c", x, y, w2))


def _hac_covariance(x, residual, weights, lags):
    """Newey-West covariance of the weighted least-squares estimate: scores summed per time,
    Omega = sum_{t,s} k(t - s) score_t score_s^T with the Bartlett kernel k(l) = 1 - |l|/(lags + 1),
    i.e. S^T (k * S), the convolution column by column."""
    w2 = weights ** 2
    hessian = np.einsum("nrc,nrd,r->cd", x, x, w2)
    scores = np.einsum("nrc,nr,r->nc", x, residual, w2)
    kernel = 1.0 - np.abs(np.arange(-lags, lags + 1)) / (lags + 1.0)
    smoothed = np.stack([np.convolve(scores[:, c], kernel, mode="same") for c in range(scores.shape[1])], axis=1)
    omega = scores.T @ smoothed
    omega = 0.5 * (omega + omega.T)
    inv = np.linalg.inv(hessian)
    return inv @ omega @ inv


@lru_cache(maxsize=None)
def _theta_jacobian():
    expr = parameters.eq14_18_theta_of_phi()
    return sp.lambdify([PHI], expr.jacobian(sp.Matrix(PHI)), "numpy")


@dataclass(frozen=True)
class Identification:
    phi: tuple[float, ...]
    phi_se: tuple[float, ...]
    theta: tuple[float, ...]
    theta_se: tuple[float, ...]
    condition_number: float
    samples: int
    residual_rms: tuple[float, float]
    bandwidth: float
    sources: tuple[str, ...]
    timings: tuple[str, ...]
    offsets: tuple[float, float] = (0.0, 0.0)     # constant terms of rows 1 and 2 (V), see with_offsets
    offsets_se: tuple[float, float] = (0.0, 0.0)
    coulomb_fitted: bool = False                  # False: the paper's class (viscous friction only)
    coulomb: tuple[float, float] = (0.0, 0.0)     # V, pendulum then wheel (derive/friction.py)
    coulomb_se: tuple[float, float] = (0.0, 0.0)
    se_parts: dict = dataclasses.field(default_factory=dict, compare=False)  # see _with_systematic
    long_correlation: float = 0.0   # of the equation error beyond the filter's memory (simulation.adequacy)

    def relative_se(self, which="theta"):
        values, se = {"theta": (self.theta, self.theta_se), "phi": (self.phi, self.phi_se),
                      "coulomb": (self.coulomb, self.coulomb_se)}[which]
        return tuple(s / abs(v) if v else math.inf for v, s in zip(values, se))


def _column_names(n_phi, n_coulomb):
    return ([f"phi{i + 1} ({PHI_MEANING[i]}; enters {_phi_to_theta_names()[i]})" for i in range(n_phi)]
            + list(COULOMB_NAMES[:n_coulomb]))


def _names(indices, n_coulomb=0):
    names = _column_names(5, n_coulomb)
    return ", ".join(names[i] for i in indices if i < len(names))


@lru_cache(maxsize=None)
def _phi_to_theta_names():
    """Which theta each phi enters, from the structure of (14)-(18)."""
    expr = parameters.eq14_18_theta_of_phi()
    return {i: ", ".join(f"theta{j + 1}" for j in range(5) if expr[j].has(PHI[i])) for i in range(5)}


def check_motion(regression, logs):
    """Refuse logs in which the pendulum or the wheel does not move, naming what is lost."""
    names = ", ".join(log.source for log in logs)
    problems = []
    swing, turn = regression.q_range
    if swing < MIN_PENDULUM_SWING:
        lost = identification.unexcited_parameters("pendulum")
        problems.append(f"the pendulum does not swing: q1 spans {swing:.3g} rad peak to peak (at least "
                        f"{MIN_PENDULUM_SWING:g} rad needed), so {_names(lost)} are not excited")
    if turn < MIN_WHEEL_TURN:
        lost = identification.unexcited_parameters("wheel")
        problems.append(f"no wheel motion: q2 spans {turn:.3g} rad peak to peak (at least {MIN_WHEEL_TURN:g} "
                        f"rad needed), so {_names(lost)} are not excited")
    if problems:
        raise NotExcitedError(f"{names}: refused, the log does not excite every parameter:\n  "
                              + "\n  ".join(problems))


def _weighted_fit(x, y):
    """Weighted least squares, the rows weighted by the inverse of their residual RMS (two passes)."""
    weights = np.ones(x.shape[1])
    for _ in range(2):
        estimate = _solve(x, y, weights)
        residual = y - np.einsum("nrc,c->nr", x, estimate)
        rms = np.sqrt(np.mean(residual ** 2, axis=0))
        weights = 1.0 / np.maximum(rms, 1e-300)
    estimate = _solve(x, y, weights)
    return estimate, y - np.einsum("nrc,c->nr", x, estimate), weights


def identify(logs, *, bandwidth=DEFAULT_BANDWIDTH, gravity=9.81,
             max_relative_error=DEFAULT_MAX_RELATIVE_ERROR, coulomb=True) -> Identification:
    """phi and theta with standard errors from one or more logs of the same rig; coulomb (the
    default): with the Coulomb levels c1, c2 of derive/friction.py as regressors, False: the
    paper's class (viscous friction only)."""
    logs = list(logs)
    periods = {round(log.period, 12) for log in logs}
    regression = filtered_regression(logs, bandwidth, gravity, coulomb)
    check_motion(regression, logs)
    x, y = with_offsets(regression.x), regression.y
    n_phi = 5
    n_coulomb = regression.x.shape[2] - n_phi
    n_model = n_phi + n_coulomb
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise NotExcitedError(f"{', '.join(log.source for log in logs)}: refused: the filtered regression is not "
                              "finite (angles or voltages too large for the filter)")
    try:
        estimate, residual, weights = _weighted_fit(x, y)
    except np.linalg.LinAlgError:
        raise NotExcitedError(f"{', '.join(log.source for log in logs)}: refused: the regression is singular "
                              "(the log does not separate the parameters)") from None
    # Conditioning of the unweighted rows (in V): row 1 alone is singular along phi by (1) itself,
    # so the weighted rows would report row 1's accuracy rather than what the log excites.
    gram = np.einsum("nrc,nrd->cd", x, x)
    scale = np.sqrt(np.diag(gram))
    names = ", ".join(log.source for log in logs)
    if np.any(scale == 0):
        zero = [i for i in range(len(scale)) if scale[i] == 0]
        raise NotExcitedError(f"{names}: refused: the regressor columns of "
                              f"{_names([i for i in zero if i < n_model], n_coulomb)} are zero in the log")
    eigenvalues, vectors = np.linalg.eigh(gram / np.outer(scale, scale))  # ascending
    condition = float(math.sqrt(eigenvalues[-1] / eigenvalues[0])) if eigenvalues[0] > 0 else math.inf
    if condition > MAX_CONDITION:
        weakest = vectors[:, 0]
        weak = [i for i in np.argsort(-np.abs(weakest)) if abs(weakest[i]) > 0.3]
        offsets = [i for i in weak if i >= n_model]
        text = _names([i for i in weak if i < n_model], n_coulomb)
        if offsets:
            text += (" and the constant offsets" if text else "the constant offsets")
        raise NotExcitedError(f"{names}: refused: the regression is singular (condition number {condition:.3g} "
                              f"> {MAX_CONDITION:g}): the log does not separate {text}"
                              + ("; a Coulomb level needs its joint to reverse (or fit the paper's class "
                                 "only: --no-coulomb)" if any(n_phi <= i < n_model for i in weak) else ""))
    lags = int(math.ceil(NEWEY_WEST_LAMBDA_TIMES / bandwidth / min(periods)))
    cov = _hac_covariance(x, residual, weights, lags)
    se_parts = {"newey_west": np.sqrt(np.maximum(np.diag(cov), 0.0))}
    cov = _with_systematic(cov, estimate, logs, bandwidth, gravity, coulomb, se_parts)
    theta_part = _theta_of(estimate[:n_phi], cov[:n_phi, :n_phi])
    estimate_all, se_all = estimate, np.sqrt(np.maximum(np.diag(cov), 0.0))
    phi_est, phi_se = estimate_all[:n_phi], se_all[:n_phi]
    c_est = tuple(map(float, estimate_all[n_phi:n_model])) if n_coulomb else (0.0, 0.0)
    c_se = tuple(map(float, se_all[n_phi:n_model])) if n_coulomb else (0.0, 0.0)
    result = Identification(tuple(map(float, phi_est)), tuple(map(float, phi_se)), theta_part[0], theta_part[1],
                            condition, regression.samples,
                            tuple(map(float, np.sqrt(np.mean(residual ** 2, axis=0)))), float(bandwidth),
                            tuple(log.source for log in logs), tuple(log.timing.summary() for log in logs),
                            tuple(map(float, estimate_all[n_model:])), tuple(map(float, se_all[n_model:])),
                            bool(n_coulomb), c_est, c_se,
                            {k: tuple(map(float, v)) for k, v in se_parts.items()},
                            adequacy.long_correlation(residual, int(math.ceil(
                                adequacy.WHITENESS_LAG_LAMBDA_TIMES / bandwidth / min(periods)))))
    poor = [i for i, r in enumerate(result.relative_se("phi")) if not r <= max_relative_error]
    if poor:
        def detail(i):
            text = f"phi{i + 1} = {result.phi[i]:.4g} +- {result.phi_se[i]:.2g} ({result.relative_se('phi')[i]:.1%})"
            if abs(result.phi[i]) < 2 * result.phi_se[i]:
                text += (" is consistent with 0: if this term is truly negligible on the rig, accept it with a larger "
                         "--max-relative-error")
            return text
        raise NotExcitedError(f"{names}: refused: {_names(poor)} not determined to {max_relative_error:.0%} "
                              f"(relative standard error): {'; '.join(detail(i) for i in poor)}; record a longer or "
                              "richer excitation (iwp excite)")
    bad = [f"phi{i + 1} ({PHI_MEANING[i]}) = {v:.4g} {'<= 0' if i < 3 else '< 0'}"
           for i, v in enumerate(result.phi) if not (v > 0 if i < 3 else v >= 0)]
    if not result.phi[0] > result.phi[1]:
        bad.append(f"phi1 = {result.phi[0]:.4g} <= phi2 = {result.phi[1]:.4g}")
    bad += [f"{COULOMB_NAMES[i]} = {c:.4g} < 0 by more than twice its standard error {s:.2g}"
            for i, (c, s) in enumerate(zip(result.coulomb, result.coulomb_se)) if c < -2 * s]
    if bad:
        raise NotExcitedError(f"{names}: refused: the estimate is not a physical plant: {'; '.join(bad)}")
    return result


def _theta_of(phi_estimate, cov_phi):
    """theta of (14)-(18) and its standard errors through the Jacobian of the map."""
    jac = np.asarray(_theta_jacobian()(tuple(phi_estimate)), dtype=float)
    theta_se = np.sqrt(np.maximum(np.diag(jac @ cov_phi @ jac.T), 0.0))
    return tuple(parameters.theta_from_phi(phi_estimate)), tuple(map(float, theta_se))


def plant_coulomb(result: Identification):
    """The Coulomb levels for the plant file: an estimate below zero (within twice its standard
    error: identify refuses one further below) is 0, the level no friction has."""
    return tuple(max(0.0, c) for c in result.coulomb)


def _with_systematic(cov, estimate, logs, bandwidth, gravity, coulomb, parts):
    """The covariance with the systematic errors the Newey-West term cannot see added (diagonal):
    what the estimate moves by when the choices the method makes without the data telling it are
    changed, a measured proxy of the bias they cause. The filter bandwidth (lambda -> 0.6 lambda:
    the noise's errors-in-variables bias and the interpolation error depend on it) and, with the
    Coulomb columns, the window of the speed estimate (VELOCITY_WINDOW -> twice it: the smooth
    sign is evaluated on an estimate of q', wrong where the joint creeps or the noise flips its
    sign). On logs of a Coulomb plant the Newey-West errors alone miss the real error of theta1,
    theta4, theta5 by 10x (the wheel's creeping phases; measured, docs/identification.md)."""
    def refit(**change):
        regression = filtered_regression(logs, change.get("bandwidth", bandwidth), gravity, coulomb,
                                         velocity_window=change.get("window", VELOCITY_WINDOW))
        return _weighted_fit(with_offsets(regression.x), regression.y)[0]
    shifts = {"bandwidth": refit(bandwidth=SYSTEMATIC_BANDWIDTH_RATIO * bandwidth) - estimate}
    if coulomb:
        shifts["velocity_window"] = refit(window=SYSTEMATIC_WINDOW_RATIO * VELOCITY_WINDOW) - estimate
    for name, shift in shifts.items():
        parts[name] = np.abs(shift)
    systematic = sum(shift ** 2 for shift in shifts.values())
    return cov + np.diag(systematic)
