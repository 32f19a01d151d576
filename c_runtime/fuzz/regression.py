"""The regression corpus: every reproducer of issue 12 as a readable list of operations, encoded
into the fuzz target's input bytes for one build (encode). Raw inputs the fuzzer found live beside
it in corpus/<prefix>/ and are replayed as they are.

Operations (the byte format of fuzz_controller.c):
    ("step", q1, q2, t)                 one step from the encoder angles and the time
    ("step_reference", q1, q2, (qd, qd', qd''))
    ("step_counts", pendulum, wheel, tick)  raw counter readings (int32) and the period tick (uint32)
    ("edit", field, element, value)     change one parameter after init (no re-init); element "*":
                                        every element of the field
    ("edit_init", field, element, value)  change it and init again
    ("init",) / ("defaults",)           init with the current / the default params
    ("set_params",)                     _set_params with the current params (estimates kept)
    ("track", n) / ("hold", n)          n periods (1..256), the pendulum on the reference / held
A value is a number (encoded as raw bits of the build's precision) or one of VALUE_CLASSES.
"""
import math
import struct
from dataclasses import dataclass

OPS = {"step": 0, "step_reference": 1, "step_full": 2, "edit": 3, "init": 4, "defaults": 5, "track": 6,
       "edit_init": 7, "set_params": 4 | 8, "step_counts": 0 | 8}  # bit 3: _set_params, _step_counts
COUNT_RAW, TICK_RAW = 3, 2  # the harness's classes of a raw int32 count and a raw uint32 tick
VALUE_CLASSES = {"nan": 0, "inf": 1, "-inf": 2, "max": 3, "-max": 4, "tiny": 5, "-tiny": 5 | 16, "-0": 7,
                 "huge": 8, "-huge": 8 | 16}
RAW = 9


@dataclass(frozen=True)
class Case:
    name: str
    issue: str          # the item of issue 12 it reproduces
    ops: tuple
    controllers: tuple | None = None  # the controllers it applies to; None: every one of the kit
    xfail: str = ""     # reason, when the current controllers are known to violate the contract
    xfail_in: tuple = ()  # the builds (prefixes) the xfail is for; () = every build
    needs: tuple = ()   # params fields the build must have (the projection's box: a kit with one)

    def applies(self, contract):
        names = {f.name for f in contract.params}
        return ((self.controllers is None or contract.controller in self.controllers)
                and all(n in names for n in self.needs))

    def expected_failure(self, prefix):
        return self.xfail if self.xfail and (not self.xfail_in or prefix in self.xfail_in) else ""


def _value(v, precision):
    if isinstance(v, str):
        return bytes([VALUE_CLASSES[v]])
    return bytes([RAW]) + struct.pack("<f" if precision == "f32" else "<d", float(v))


def encode(case, contract):
    """The input bytes of case for one build (its parameter layout from the contract)."""
    out = bytearray()
    for op in case.ops:
        name, args = op[0], op[1:]
        if name in ("track", "hold"):
            n = args[0]
            if not 1 <= n <= 256:
                raise ValueError(f"{case.name}: {name} {n}: expected 1..256 periods")
            out += bytes([OPS["track"] | (8 if name == "hold" else 0), n - 1])
            continue
        out.append(OPS[name])
        if name == "step":
            for v in args:
                out += _value(v, contract.precision)
        elif name == "step_counts":
            pendulum, wheel, tick = args
            for v in (pendulum, wheel):
                if not -2 ** 31 <= v < 2 ** 31:
                    raise ValueError(f"{case.name}: step_counts: count {v} is no int32")
                out += bytes([COUNT_RAW]) + struct.pack("<i", v)
            out += bytes([TICK_RAW]) + struct.pack("<I", tick % 2 ** 32)
        elif name == "step_reference":
            q1, q2, ref = args
            for v in (q1, q2, *ref):
                out += _value(v, contract.precision)
        elif name in ("edit", "edit_init"):
            field, element, v = args
            index, size = contract.param_index(field)
            if element == "*" and name == "edit_init":
                raise ValueError(f"{case.name}: edit_init of every element: use edit, then init")
            elements = range(size) if element == "*" else (element,)
            for k, e in enumerate(elements):
                if not 0 <= e < size:
                    raise ValueError(f"{case.name}: {field}[{e}]: the field has {size} elements")
                if k:
                    out.append(OPS["edit"])
                out += bytes([index, e]) + _value(v, contract.precision)
        elif args:
            raise ValueError(f"{case.name}: {name} takes no arguments")
    return bytes(out)


def _steps(q1, n, t0=0.001, period=0.001):
    """n steps at q1 (rad), the wheel at 0, t = t0, t0 + T, ..."""
    return tuple(("step", q1, 0.0, t0 + k * period) for k in range(n))


PI = math.pi
HELD = (("hold", 256),) * 8  # 2048 periods with the pendulum hanging while qd swings
CASES = [
    Case("c1_max_first_reading", "C1", (("step", "max", 0.0, 0.001), *_steps(PI, 200, t0=0.002))),
    # found by the fuzzer: the wheel angle is not in the law, so the step reports OK (or SATURATED)
    # and the largest float becomes the wheel's reference: every later reading is an encoder jump
    Case("c1_max_first_wheel_reading", "C1", (("step", PI, "max", 0.001), *_steps(PI, 50, t0=0.002))),
    Case("c1_max_reference", "C1", (("step", PI, 0.0, 0.001), ("step_reference", 3.1417, 0.0, ("max", 0.0, 0.0)),
                                    *_steps(PI, 50, t0=0.003))),
    # absurd values the controllers used to accept (on the float RAC, ref_amplitude = 1e30 also
    # primed the estimator on a faulted step, C1): init refuses them now, and the contract holds
    *[Case(f"c2_{field}_{tag}", "C2", (("edit_init", field, 0, value), *HELD), needs=(field,))
      for field, value, tag in (("gravity", 1e30, "1e30"), ("ref_amplitude", 1e30, "1e30"),
                                ("ref_frequency", 1e30, "1e30"), ("period", 1e-9, "1e-9"),
                                ("max_pendulum_speed", 1e-9, "1e-9"), ("max_wheel_speed", 1e-9, "1e-9"),
                                ("velocity_cutoff_hz", 1e-30, "1e-30"), ("saturation", 1.4e-45, "1.4e-45"))],
    Case("c3_nnc_kappa_1e5", "C3", (("edit_init", "kappa", 0, 1e5), *HELD), controllers=("nnc",)),
    Case("c3_nnc_n_gain_1e6", "C3", (("edit", "n_gain", "*", 1e6), ("init",), *HELD),
         controllers=("nnc",)),
    Case("c4_saturation_nan_after_init", "C4",
         (("step", PI, 0.0, 0.001), ("edit", "saturation", 0, "nan"),
          ("step_reference", PI, 0.0, (PI + 5.0, 0.0, 0.0)), ("track", 50))),
    Case("c4_saturation_negative_after_init", "C4",
         (("step", PI, 0.0, 0.001), ("edit", "saturation", 0, -1.0),
          ("step_reference", PI, 0.0, (PI + 5.0, 0.0, 0.0)), ("track", 50))),
    # _step_counts: a tick that did not advance (FAULT_TICK), one that went back (2^32 - 1 periods
    # on, beyond tick_span: a re-prime since issue 19, not a fault), a counter that jumped to the
    # int32 extremes (two encoder jumps): 3 faults that move nothing but consecutive_faults between
    # good readings; then, after init, the counters wrap through 2^31 (40 counts, a valid step) and
    # go on: 6 good readings (tests/test_fuzz.py counts them).
    Case("counts_tick_and_jump_faults", "C1",
         (("step_counts", 0, 0, 1), ("step_counts", 10, 0, 1), ("step_counts", 10, 0, 0),
          ("step_counts", 2 ** 31 - 1, 0, 2), ("step_counts", -2 ** 31, 5, 2), ("step_counts", 10, 5, 2),
          ("init",), ("step_counts", 2 ** 31 - 20, 0, 100), ("step_counts", -2 ** 31 + 20, 0, 101),
          ("step_counts", -2 ** 31 + 40, 3, 102))),
    # Found by fuzzing _step_counts: init accepted max_angle = 4 rad (its interval began at 1), and a
    # wheel count of 1900 of 2000 (q2 = 5.97 rad, _step_counts keeps q2 in [0, 2 pi)) became the
    # estimator's reference, a reading _step refuses; max_angle's interval starts at 10 rad now.
    Case("counts_angle_beyond_max_angle", "C1",
         (("edit_init", "max_angle", 0, 4.0), ("step_counts", 0, 1900, 1), ("step_counts", 0, 1900, 2))),
    # The projection (a kit generated with one, configs/projection.toml; C3's bound on a run-away
    # adaptation): the pendulum held while qd swings drives the estimates onto their box, then
    # _set_params narrows the box (the estimates kept) and the next committed steps must clip them
    # into the new one.
    Case("projection_rac_box_narrowed", "C3",
         (*HELD[:4], ("edit", "theta_hat_min", 0, 0.25), ("edit", "theta_hat_max", 3, 2.1), ("set_params",),
          *HELD[:4]), controllers=("rac",), needs=("theta_hat_min", "theta_hat_max")),
    Case("projection_nnc_box_narrowed", "C3",
         (*HELD[:4], ("edit", "w_hat_bound", 0, 1.0), ("set_params",), *HELD[:4]), controllers=("nnc",),
         needs=("w_hat_bound",)),
]
