"""Instructions per step and worst-case stack of the f32 controllers on the Cortex-M4F (QEMU
mps2-an386), for both entry points: the float `_step` and the firmware's `_step_counts` (at tick 0
and after one day of ticks). A development tool for issue 9's goals (350 pid, 450 model_based,
550 rac, 900 nnc; stack <= 256 B); `make firmware` (tests/firmware/firmware.py) writes the report.

    .venv/bin/python tests/bench/m4.py [--opt -O2] [--controllers nnc,rac] [--kit generated]

It reuses firmware.py's build, trace and call-graph code; the harness is tests/bench/m4_main.c.
"""
import argparse
import statistics
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(REPO / "tests" / "firmware"))

import firmware  # noqa: E402
from codegen.controllers import CONTROLLER_NAMES  # noqa: E402

GOALS = {"pid": 350, "model_based": 450, "rac": 550, "nnc": 900}
STACK_GOAL = 256


def measure(controller, opt="-O2", root=REPO / "build" / "m4"):
    build = firmware.compile_controller(controller, firmware.M4, opt, "libm", root=root)
    common = [firmware.CC, *firmware.M4.cpu, opt, "-std=c99", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off",
              f"-I{firmware.TARGET_DIR}", f"-I{firmware.GENERATED / controller}"]
    objs = []
    for source in (firmware.TARGET_DIR / "startup.c", firmware.TARGET_DIR / "semihost.c", HERE / "m4_main.c"):
        objs.append(build.folder / f"{source.stem}.o")
        firmware._run([*common, f"-DIWP_CONTROLLER={controller}", "-DIWP_PRECISION_TAG=f32", "-include",
                       f"iwp_{controller}_f32.h", "-c", source, "-o", objs[-1]])
    elf = build.folder / "m4_main.elf"
    firmware._run([firmware.CC, *firmware.M4.cpu, "-nostartfiles", "-T", firmware.TARGET_DIR / "mps2_an386.ld",
                   "-Wl,--gc-sections", *objs, build.obj, "-lm", "-lc", "-lgcc", "-o", elf], cwd=build.folder)
    trace = build.folder / "m4_trace.log"
    firmware.qemu(elf, firmware.M4.machine, build.folder, trace=trace)
    table = firmware.symbols(elf)
    name = f"iwp_{controller}_f32"
    step = firmware.instructions_per_call(trace, table[f"{name}_step"][0], table["iwp_m4_step"])
    counts = firmware.instructions_per_call(trace, table[f"{name}_step_counts"][0], table["iwp_m4_counts"])
    trace.unlink()
    functions = firmware.disassembly(elf)
    frames = firmware.su_frames([build.su])
    stacks = {root: firmware.worst_stack(functions, frames, f"{name}_{root}") for root in ("step", "step_counts")}
    return dict(step=step, day0=counts[:8], day1=counts[8:], stacks=stacks, text=firmware.sizes(build.obj)["text"])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--opt", default="-O2")
    parser.add_argument("--controllers", default=",".join(CONTROLLER_NAMES))
    args = parser.parse_args(argv)
    print(f"Cortex-M4F (QEMU mps2-an386), f32, {args.opt}: instructions per step (median of calls 2-8; max), "
          f"worst-case stack (B)")
    print(f"{'controller':<12}{'_step':>12}{'counts t0':>12}{'counts day':>12}{'day/t0':>8}{'goal':>6}"
          f"{'stack step':>12}{'stack counts':>14}{'.text':>7}")
    for controller in args.controllers.split(","):
        r = measure(controller, args.opt)
        med = {k: statistics.median(r[k][1:]) for k in ("step", "day0", "day1")}
        mx = {k: max(r[k][1:]) for k in ("step", "day0", "day1")}
        s1 = r["stacks"]["step"][0]
        s2, p2 = r["stacks"]["step_counts"]
        print(f"{controller:<12}{med['step']:>6.0f} ({mx['step']:>3}){med['day0']:>6.0f} ({mx['day0']:>3})"
              f"{med['day1']:>6.0f} ({mx['day1']:>3}){med['day1'] / med['day0']:>8.3f}{GOALS[controller]:>6}"
              f"{s1:>12}{s2:>14}{r['text']:>7}   {' > '.join(p2)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
