"""Every parameter set check_params accepts runs (issue 19, item 2): random measurement-chain
parameters over their whole intervals (counter width, counts per revolution of both encoders, the
zero count, the velocity cutoff, max_angle, K), the max speeds above what the plant reaches in the
loop, the rest at the paper's defaults; each set that check_params accepts runs 10^4 periods of
the paper's closed loop through _step_counts (c_runtime/host/param_soak.c: every set in one
process, no ctypes call per period; the eight soaks run on every core) with no faulted period.
The refused sets are refused for a constraint the binding names (param_problems), never
silently."""
import concurrent.futures
import math
import os
import subprocess

import numpy as np
import pytest

from codegen.controllers import CONTROLLER_NAMES
from simulation import binding

from test_step_counts import _plant_args

STEPS = 10_000
SETS = {"f32": 400, "f64": 200}  # accepted sets per controller: 2400 in all
# the loop's peak speeds on the paper's plant stay below these (25 rad/s pendulum, 846 rad/s wheel
# measured over the draws; the harness reports each run's peaks and the test checks them)
LOWEST_SPEED = {"max_pendulum_speed": 30.0, "max_wheel_speed": 1000.0}


def _log_uniform(rng, low, high):
    return float(np.exp(rng.uniform(math.log(low), math.log(high))))


def draw(rng, lib, controller):
    """One random set of the measurement chain's parameters: (changes, params struct)."""
    intervals = {p["name"]: p["interval"] for p in lib.spec(controller)["params"]}

    def upper(name):
        return intervals[name]["upper"]
    changes = dict(
        counter_bits=int(rng.integers(intervals["counter_bits"]["lower"], upper("counter_bits") + 1)),
        pendulum_counts_per_rev=int(_log_uniform(rng, 1, upper("pendulum_counts_per_rev"))),
        wheel_counts_per_rev=int(_log_uniform(rng, 1, upper("wheel_counts_per_rev"))),
        pendulum_zero_count=int(rng.integers(-2**31, 2**31)),
        max_pendulum_speed=_log_uniform(rng, LOWEST_SPEED["max_pendulum_speed"], upper("max_pendulum_speed")),
        max_wheel_speed=_log_uniform(rng, LOWEST_SPEED["max_wheel_speed"], upper("max_wheel_speed")),
        velocity_cutoff_hz=_log_uniform(rng, intervals["velocity_cutoff_hz"]["lower"], upper("velocity_cutoff_hz")),
        max_angle=_log_uniform(rng, intervals["max_angle"]["lower"], upper("max_angle")),
        reprime_after_faults=int(rng.integers(1, upper("reprime_after_faults") + 1)))
    return changes, lib.params(controller, **changes)


def build_soak(repo, controller, precision, folder):
    spec = binding.load(precision).spec(controller)
    reprimed = next(b["value"] for b in spec["status_bits"] if b["name"] == "STATUS_REPRIMED")
    exe = folder / f"param_soak_{controller}_{precision}"
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror",
                    f"-I{repo}/generated/{controller}", f"-I{repo}/generated/plant", f"-I{repo}/c_runtime/target",
                    f"-DIWP_CONTROLLER={controller}", f"-DIWP_PRECISION_TAG={precision}",
                    f"-DIWP_FAULT_MASK={spec['fault_mask']}u", f"-DIWP_REPRIMED={reprimed}u",
                    "-include", f"iwp_{controller}_{precision}.h", str(repo / "c_runtime/host/param_soak.c"),
                    str(repo / f"generated/{controller}/{spec['prefix']}.c"),
                    str(repo / "generated/plant/iwp_plant_f64.c"), "-lm", "-o", str(exe)], check=True)
    return exe


def _draw_sets(lib, controller, precision):
    """SETS[precision] accepted draws [(changes, params)], each refused draw checked to be refused
    for a constraint the binding names."""
    kind = lib.kind(controller)
    rng = np.random.default_rng([19, CONTROLLER_NAMES.index(controller), 32 if precision == "f32" else 64])
    accepted, refused = [], 0
    while len(accepted) < SETS[precision]:
        changes, params = draw(rng, lib, controller)
        problems = binding.param_problems(kind, params)
        if lib.check_params(controller, params) == binding.STATUS_OK:
            assert problems == [], (changes, problems)
            accepted.append((changes, params))
        else:
            refused += 1
            assert problems, changes  # refused for a reason the spec names
    assert refused > 0  # the draw reaches the constraints (about two refused per accepted)
    return accepted


@pytest.fixture(scope="module")
def soaks(repo, c_build, tmp_path_factory):
    """(controller, precision) -> (accepted draws, the harness's rows): the eight soaks, one
    process each, run on every core while the next controller's sets are drawn."""
    folder = tmp_path_factory.mktemp("param_soak")

    def soak(controller, precision, accepted):
        sets = folder / f"params_{controller}_{precision}.bin"
        sets.write_bytes(b"".join(bytes(params) for _, params in accepted))
        exe = build_soak(repo, controller, precision, folder)
        result = subprocess.run([str(exe), str(sets), str(STEPS), *_plant_args(repo)], capture_output=True,
                                text=True, check=True)
        return accepted, [line.split() for line in result.stdout.splitlines()]
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        futures = {(c, p): pool.submit(soak, c, p, _draw_sets(binding.load(p), c, p))
                   for p in ("f32", "f64") for c in CONTROLLER_NAMES}
        return {key: future.result() for key, future in futures.items()}


@pytest.mark.parametrize("precision", ["f32", "f64"])
@pytest.mark.parametrize("controller", CONTROLLER_NAMES)
def test_every_accepted_parameter_set_runs_without_a_fault(soaks, controller, precision):
    accepted, rows = soaks[(controller, precision)]
    assert len(rows) == len(accepted)
    for row in rows:
        index, init, faults, first, status = (int(v) for v in row[:5])
        peak_pendulum, peak_wheel = float(row[6]), float(row[7])
        changes = accepted[index][0]
        assert init == 0, changes
        # an in-range loop: the plant's speeds stay below the max speeds the set declares
        assert peak_pendulum < changes["max_pendulum_speed"] and peak_wheel < changes["max_wheel_speed"], row
        assert faults == 0, f"{controller} {precision}: first fault at period {first} (status {status}): {changes}"
