"""Can the identified model explain the log? The model-adequacy check of `iwp identify`.

Standard errors describe the scatter of an estimate within its model class; when the class is
wrong (a fit without Coulomb terms on a rig with Coulomb friction) the estimate is biased by many
standard errors and nothing in the fit itself says so. Two residual tests do:

* Replay against the noise floor. The identified plant, replayed under the logged tau through the
  log's encoders (identify_results.validate), can only be as close to the log as the measurement noise
  allows: the floor of the q1 NRMSE is the noise of the angle over the spread of q1, that of the
  wheel speed the same noise through the speed filter s F(s) over the spread of the speed. The
  noise is measured from the log itself (third differences: a smooth signal's vanish at 1 ms,
  white noise's have 20 times its variance), never below a count's quantisation (count/sqrt(12)).
  A replay NRMSE more than REPLAY_FLOOR_RATIO times its floor is a model that misses something (a
  model inside the class replays 60 s logs within 2-23 times the floor, its parameter errors of
  0.1-1 % accumulating over the free run; a fit without Coulomb terms on a Coulomb rig 150-1300
  times it: measured on the logs of tests/test_coulomb.py).
* Whiteness of the equation error. Inside the class, the filtered residual is measurement noise
  through the filter, correlated only over the filter's memory (a few 1/lambda); a missing term
  leaves the excitation's structure in it, correlated over seconds. The largest normalised
  autocorrelation of either row beyond WHITENESS_LAG_LAMBDA_TIMES/lambda (up to 4 times that)
  above MAX_LONG_CORRELATION fails the test (inside the class 0.04-0.10, outside 0.20-0.28 on the
  same logs).

The model is inadequate when both tests fail. Either alone fires on fits that are right: a
Coulomb fit on a 1450 s log of a Coulomb plant replays within 27 times its floor but its equation
error keeps a long correlation of 0.24 (the smooth sign evaluated on an estimated speed misses the
creeping phases of the wheel, a structure that repeats with the excitation). The thresholds sit
between what the two kinds of fit give on logs of an independent simulator (tests/test_coulomb.py,
docs/identification.md): they separate those logs, they are not a statistical test with a stated
false-alarm rate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

REPLAY_FLOOR_RATIO = 50.0
WHITENESS_LAG_LAMBDA_TIMES = 6.0
MAX_LONG_CORRELATION = 0.15
NOISE_SEED = 21   # the white noise a floor is measured with (a fixed draw: the verdict is reproducible)


def noise_level(q, counts=None):
    """The white-noise level (rad) of each column of sampled angles q (n, m): std of the third
    differences over sqrt(20), at least a count's quantisation error when counts are given."""
    q = np.asarray(q, dtype=float)
    third = np.diff(q, n=3, axis=0)
    sigma = np.std(third, axis=0) / math.sqrt(20.0)
    if counts is not None:
        sigma = np.maximum(sigma, 2 * math.pi / np.asarray(counts, dtype=float) / math.sqrt(12.0))
    return sigma


def long_correlation(residual, lag, span=4):
    """max over the rows and lags lag..span*lag of |autocorrelation| of the residual (n, rows)."""
    worst = 0.0
    for r in range(residual.shape[1]):
        e = residual[:, r] - residual[:, r].mean()
        n = e.size
        if n <= span * lag + 1 or not np.any(e):
            continue
        size = 1 << int(math.ceil(math.log2(2 * n)))
        spectrum = np.fft.rfft(e, size)
        acf = np.fft.irfft(spectrum * np.conj(spectrum), size)[:span * lag + 1]
        acf = acf / acf[0]
        worst = max(worst, float(np.max(np.abs(acf[lag:]))))
    return worst


@dataclass(frozen=True)
class ReplayFloor:
    source: str
    noise: tuple[float, float]       # rad, per angle
    q1: float                        # NRMSE floor of q1
    wheel_speed: float               # NRMSE floor of the wheel speed
    ratio_q1: float                  # replay NRMSE over its floor
    ratio_wheel_speed: float


def replay_floor(validation, log, speed_filter):
    """The NRMSE floors of one replay (identify_results.Validation) and how far above them it is;
    speed_filter: the filter whose run(u, "first")[1] made the replay's wheel speeds."""
    sigma = noise_level(log.q, log.counts)
    floor_q1 = float(sigma[0] / np.std(validation.q1_measured)) if np.std(validation.q1_measured) > 0 else math.inf
    noise = np.random.default_rng(NOISE_SEED).standard_normal((log.q.shape[0], 1)) * sigma[1]
    speed_noise = speed_filter.run(noise, "first")[1][:, 0]
    spread = np.std(validation.wheel_speed_measured)
    floor_w = float(np.sqrt(np.mean(speed_noise ** 2)) / spread) if spread > 0 else math.inf
    return ReplayFloor(validation.source, (float(sigma[0]), float(sigma[1])), floor_q1, floor_w,
                       validation.nrmse_q1 / floor_q1, validation.nrmse_wheel_speed / floor_w)


@dataclass(frozen=True)
class Adequacy:
    floors: tuple[ReplayFloor, ...]
    long_correlation: float          # of the equation error (Identification.long_correlation)
    replay_fails: bool
    whiteness_fails: bool

    @property
    def adequate(self) -> bool:
        return not (self.replay_fails and self.whiteness_fails)

    def summary(self) -> str:
        worst = max(self.floors, key=lambda f: max(f.ratio_q1, f.ratio_wheel_speed))
        verdict = "the model explains the log" if self.adequate else "the model does NOT explain the log"
        return (f"model adequacy: {verdict}: replay NRMSE {max(worst.ratio_q1, worst.ratio_wheel_speed):.3g} times "
                f"its noise floor (q1 {worst.ratio_q1:.3g}x, wheel speed {worst.ratio_wheel_speed:.3g}x; limit "
                f"{REPLAY_FLOOR_RATIO:g}x), equation-error autocorrelation beyond the filter's memory "
                f"{self.long_correlation:.3g} (limit {MAX_LONG_CORRELATION:g})")

    def advice(self, coulomb_fitted) -> str:
        more = ("" if coulomb_fitted else "; this fit has no Coulomb terms: fit them (drop --no-coulomb)")
        return ("the parameters and their standard errors describe the best plant of the model class, not the "
                f"rig: look for a missing term (friction, backlash, an amplifier's dynamics){more}")


def check(result, logs, validations, speed_filters) -> Adequacy:
    """The verdict on an identification (identify.Identification) from its replays of the logs;
    speed_filters: per log, the filter of its replay's wheel speeds (identify_results.check_adequacy)."""
    floors = tuple(replay_floor(v, log, f) for v, log, f in zip(validations, logs, speed_filters))
    replay_fails = any(max(f.ratio_q1, f.ratio_wheel_speed) > REPLAY_FLOOR_RATIO for f in floors)
    return Adequacy(floors, result.long_correlation, replay_fails, result.long_correlation > MAX_LONG_CORRELATION)
