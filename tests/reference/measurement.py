"""The rig's non-ideal measurement chain (NOTES.md "The experiment"), per the runtime contract.

Encoder: res = 2 pi / counts; reported = res * floor(q / res + phase), phase in counts, [0, 1).
Velocity estimator (per axis): at the first step (k = 0) v = 0 and the reading is stored;
afterwards raw = (qm_k - qm_{k-1}) / T and v_k = v_{k-1} + a (raw - v_{k-1}),
a = 1 - exp(-2 pi fc T).
"""
from __future__ import annotations

import math


def quantize(q: float, counts: int, phase: float = 0.0) -> float:
    res = 2.0 * math.pi / counts
    return res * math.floor(q / res + phase)


class Encoder:
    """An incremental encoder of `counts` counts per revolution with a sub-count phase offset."""

    __slots__ = ("res", "phase")

    def __init__(self, counts: int, phase: float = 0.0):
        if not 0.0 <= phase < 1.0:
            raise ValueError(f"encoder phase must be in [0, 1) counts, got {phase}")
        self.res = 2.0 * math.pi / counts
        self.phase = float(phase)

    def read(self, q: float) -> float:
        res = self.res
        return res * math.floor(q / res + self.phase)


def filter_coefficient(cutoff_hz: float, T: float) -> float:
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * T)


class VelocityEstimator:
    """Backward difference of the quantised angle, then a first-order low-pass."""

    __slots__ = ("T", "a", "prev", "v", "started")

    def __init__(self, cutoff_hz: float, T: float):
        self.T = float(T)
        self.a = filter_coefficient(cutoff_hz, T)
        self.prev = 0.0
        self.v = 0.0
        self.started = False

    def update(self, qm: float) -> float:
        if not self.started:
            self.started = True
            self.prev = qm
            self.v = 0.0
            return 0.0
        raw = (qm - self.prev) / self.T
        self.prev = qm
        self.v = self.v + self.a * (raw - self.v)
        return self.v
