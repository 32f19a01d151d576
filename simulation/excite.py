"""An excitation to record: `iwp excite`.

A multisine voltage for a rig with the pendulum hanging down: every harmonic k/P of a period P
(default 10 s) in the band (default 0.1 to 4 Hz: the wheel's time constant phi2/phi5 and the
hanging mode sqrt(g theta4/theta1) of usual rigs lie inside), equal amplitudes, Schroeder
phases (-pi k (k - 1)/K, a low crest factor without a random draw), repeated over the duration
with a 1 s raised-cosine fade in and out, so the rig starts and ends at rest. Equal power over
a band that contains both time constants makes the columns of the regressor (q'', q', sin q1)
independent: every parameter of (1) is excited.

The amplitude is the largest that keeps |tau| within the saturation (at most 80 % of it) and,
on the config's plant (the best prior guess; the rig's own plant is not known yet), the swing
|q1 - pi| within the stated maximum and the wheel speed within half of
measurement.max_wheel_speed; it is found by simulating the plan with the project's simulator
(simulation.open_loop), the swing scaling almost linearly with the amplitude.

Outputs: excitation.csv (t, tau: the plan), iwp_excitation.{h,c} (the same voltages as a C99
float table and an accessor the firmware kit plays back at the period), excitation.md (what to
record, and the swing and wheel speed the plan gives on the config's plant).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import open_loop

DEFAULT_BAND = (0.1, 4.0)     # Hz
DEFAULT_PERIOD = 10.0         # s, of the multisine (frequency resolution 1/P)
DEFAULT_DURATION = 60.0       # s
DEFAULT_MAX_SWING = 0.5       # rad, |q1 - pi|
SATURATION_SHARE = 0.8
WHEEL_SPEED_SHARE = 0.5
FADE = 1.0                    # s


class ExcitationError(ValueError):
    pass


@dataclass(frozen=True)
class Excitation:
    t: np.ndarray
    tau: np.ndarray
    period: float
    band: tuple[float, float]
    harmonics: tuple[int, ...]
    multisine_period: float
    amplitude: float           # V, peak of tau
    max_swing: float           # stated limit, rad
    planned_swing: float       # max |q1 - pi| on the config's plant, rad
    planned_wheel_speed: float  # max |q2'| on the config's plant, rad/s
    plant_name: str
    saturation: float


def multisine(period, duration, band=DEFAULT_BAND, multisine_period=DEFAULT_PERIOD):
    """The unit-peak multisine sampled at t_k = k period, with the fades; (t, u, harmonics)."""
    lo, hi = band
    if not (0 < lo < hi):
        raise ExcitationError(f"band: expected 0 < low < high (Hz), got {band}")
    if hi >= 0.5 / period:
        raise ExcitationError(f"band: expected the high end below the Nyquist frequency {0.5 / period:g} Hz, got {hi:g}")
    harmonics = tuple(range(max(1, math.ceil(lo * multisine_period - 1e-9)), math.floor(hi * multisine_period + 1e-9) + 1))
    if len(harmonics) < 3:
        raise ExcitationError(f"band {band} Hz holds {len(harmonics)} harmonic(s) of 1/{multisine_period:g} s: "
                              "expected at least 3 (widen the band or lengthen the multisine period)")
    if duration < 2 * FADE + multisine_period:
        raise ExcitationError(f"duration: expected at least {2 * FADE + multisine_period:g} s, got {duration:g}")
    n = int(round(duration / period))
    t = period * np.arange(n)
    count = len(harmonics)
    u = np.zeros(n)
    for i, k in enumerate(harmonics, start=1):
        u += np.cos(2 * math.pi * k * t / multisine_period - math.pi * i * (i - 1) / count)
    fade = np.ones(n)
    m = int(round(FADE / period))
    ramp = 0.5 - 0.5 * np.cos(math.pi * np.arange(m) / m)
    fade[:m] = ramp
    fade[n - m:] = ramp[::-1]
    u *= fade
    u /= np.max(np.abs(u))
    return t, u, harmonics


def fit_amplitude(peaks, limit_v, max_swing, limit_speed):
    """The largest amplitude <= limit_v whose simulated peaks(amplitude) = (swing, speed) stay within
    max_swing and limit_speed: (amplitude, swing, speed), or None when no tried amplitude fits.
    Rescales by the worst of the two ratios until the plan is inside both limits and within 2 % of
    one of them (or at the voltage limit); only a simulated, feasible amplitude is kept."""
    amplitude, best = limit_v, None
    for _ in range(12):
        swing, speed = peaks(amplitude)
        factor = min(max_swing / swing if swing > 0 else math.inf, limit_speed / speed if speed > 0 else math.inf)
        if factor >= 1.0:
            best = (amplitude, swing, speed)
            if factor <= 1.02 or amplitude >= limit_v:
                break
            amplitude = min(limit_v, amplitude * factor)
        else:
            amplitude *= 0.995 * factor
    return best


def design(cfg, *, duration=DEFAULT_DURATION, band=DEFAULT_BAND, max_swing=DEFAULT_MAX_SWING,
           multisine_period=DEFAULT_PERIOD, kit=None) -> Excitation:
    """The multisine for cfg's period and saturation, scaled on cfg's plant (see the docstring);
    kit: the kit whose simulator scales it (default: binding.load's)."""
    if not max_swing > 0:
        raise ExcitationError(f"max swing: expected a positive angle (rad), got {max_swing!r}")
    period = cfg.timing.period
    t, u, harmonics = multisine(period, duration, band, multisine_period)
    limit_v = SATURATION_SHARE * cfg.actuator.saturation
    limit_w = WHEEL_SPEED_SHARE * cfg.measurement.max_wheel_speed
    def peaks(amplitude):
        sim = open_loop.replay(cfg.plant.theta, amplitude * u, period=period, x0=open_loop.hanging(),
                               gravity=cfg.plant.gravity, kit=kit)
        return float(np.max(np.abs(sim["q"][:, 0] - math.pi))), float(np.max(np.abs(sim["dq"][:, 1])))

    best = fit_amplitude(peaks, limit_v, max_swing, limit_w)
    if best is None:
        raise ExcitationError(f"{cfg.source}: no amplitude keeps the swing within {max_swing:g} rad and the wheel "
                              f"speed within {limit_w:g} rad/s on plant {cfg.plant.name}")
    amplitude, swing, wheel = best
    return Excitation(t, amplitude * u, period, tuple(band), harmonics, multisine_period, amplitude, max_swing,
                      swing, wheel, cfg.plant.name, cfg.actuator.saturation)


def _c_table(exc: Excitation, source):
    from codegen.emit import SPDX  # here: codegen.emit imports the printer's SymPy, a plan needs none
    n = exc.tau.size
    header = f"""/* {SPDX}
 * Excitation voltages written by `iwp excite` from {source}; play back one per period.
 * Multisine, harmonics {exc.harmonics[0]}..{exc.harmonics[-1]} of 1/{exc.multisine_period:g} s ({exc.band[0]:g} to {exc.band[1]:g} Hz),
 * peak {exc.amplitude:.4g} V, for a rig with the pendulum hanging down at rest at the start.
 */
#ifndef IWP_EXCITATION_H
#define IWP_EXCITATION_H

#define IWP_EXCITATION_SAMPLES {n}UL
#define IWP_EXCITATION_PERIOD_S {exc.period!r:s}f

/* tau (V) to hold over period k; 0 V past the end. */
float iwp_excitation_tau(unsigned long k);

#endif /* IWP_EXCITATION_H */
"""
    values = ",\n".join("  " + ", ".join(f"{float(np.float32(v)) + 0.0!r}f" for v in exc.tau[i:i + 8])
                        for i in range(0, n, 8))
    body = f"""/* {SPDX}
 * Written by `iwp excite` from {source}. */
#include "iwp_excitation.h"

static const float iwp_excitation_table[IWP_EXCITATION_SAMPLES] = {{
{values}
}};

float iwp_excitation_tau(unsigned long k)
{{
  return k < IWP_EXCITATION_SAMPLES ? iwp_excitation_table[k] : 0.0f;
}}
"""
    return header, body


def write(exc: Excitation, cfg, out_dir):
    """excitation.csv, iwp_excitation.h, iwp_excitation.c and excitation.md in out_dir."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    source = Path(str(cfg.source)).name
    csv_path = out / "excitation.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("t", "tau"))
        for t, v in zip(exc.t, exc.tau):
            w.writerow((f"{t:.6f}", repr(float(np.float32(v)) + 0.0)))  # no -0.0
    header, body = _c_table(exc, source)
    h_path, c_path = out / "iwp_excitation.h", out / "iwp_excitation.c"
    h_path.write_text(header)
    c_path.write_text(body)
    meas = cfg.measurement
    md = f"""# Excitation for identification (`iwp excite --config {source}`)

Play `excitation.csv` (or `iwp_excitation_tau(k)` of `iwp_excitation.c`) as the voltage, one
sample per period of {exc.period * 1e3:g} ms held over the period, open loop, with the pendulum
**hanging down at rest** at the start. Record every period: `t,pendulum_count,wheel_count,tau`
(raw encoder counts, {meas.pendulum_counts_per_rev} and {meas.wheel_counts_per_rev} per revolution; no filtering) or
`t,q1,q2,tau` (rad, q1 from the upward vertical, q2 the wheel relative to the pendulum), tau
being the voltage applied from that row's t on. Then run `iwp identify --log LOG --out plant.toml`.

| | |
|---|---|
| signal | multisine, harmonics {exc.harmonics[0]}..{exc.harmonics[-1]} of 1/{exc.multisine_period:g} s ({exc.band[0]:g} to {exc.band[1]:g} Hz), Schroeder phases, 1 s fades |
| duration | {exc.t.size * exc.period:g} s, {exc.t.size} samples (the C table: {4 * exc.t.size / 1024:.0f} KiB of float constants) |
| peak voltage | {exc.amplitude:.4g} V (saturation {exc.saturation:g} V; at most {SATURATION_SHARE:.0%} of it) |
| maximum swing (stated) | {exc.max_swing:g} rad = {math.degrees(exc.max_swing):.1f} deg of \\|q1 - pi\\| |
| swing on `{exc.plant_name}` | {exc.planned_swing:.3f} rad |
| peak wheel speed on `{exc.plant_name}` | {exc.planned_wheel_speed:.1f} rad/s (limit {WHEEL_SPEED_SHARE:.0%} of max_wheel_speed = {WHEEL_SPEED_SHARE * meas.max_wheel_speed:g} rad/s) |

The swing and the wheel speed are those of the config's plant, a prior guess: watch the first
seconds on the rig and stop if it swings further than the stated maximum.
"""
    md_path = out / "excitation.md"
    md_path.write_text(md)
    return [csv_path, h_path, c_path, md_path]


def read_plan(path):
    """(t, tau) of an excitation.csv (the columns t,tau); ExcitationError naming the file otherwise."""
    source = str(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as err:
        raise ExcitationError(f"{source}: expected a readable excitation CSV, got {err.strerror}") from None
    if not rows or [c.strip() for c in rows[0]] != ["t", "tau"]:
        raise ExcitationError(f"{source}: line 1: expected the header t,tau")
    try:
        data = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=float)
    except ValueError as err:
        raise ExcitationError(f"{source}: expected numbers in every row, got {err}") from None
    if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] != 2 or not np.all(np.isfinite(data)):
        raise ExcitationError(f"{source}: expected at least two rows of two finite numbers t,tau")
    return data[:, 0], data[:, 1]


def record_simulated(cfg, plan_path, out, *, phase=(0.0, 0.0), kit=None):
    """The log a simulated rig records playing the plan: cfg's plant (with its Coulomb friction)
    from hanging at rest, its encoders (raw counts, count 0 upright), the plan's tau held over each
    period."""
    from . import rig_log
    t, tau = read_plan(plan_path)
    period = float(np.median(np.diff(t)))
    meas = cfg.measurement
    counts = (meas.pendulum_counts_per_rev, meas.wheel_counts_per_rev)
    sim = open_loop.replay(cfg.plant.theta, tau, period=period, x0=open_loop.hanging(), gravity=cfg.plant.gravity,
                           counts=counts, phase=phase, coulomb=cfg.plant.coulomb, kit=kit)
    return rig_log.write_log(out, t, tau, count_values=rig_log.angles_to_counts(sim["qm"], counts))
