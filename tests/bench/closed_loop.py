"""Where a 10 s closed-loop run spends its instructions (`make bench` section 1).

    from bench import closed_loop                      # with tests/ on sys.path
    exe = closed_loop.build(build_dir)
    split = closed_loop.split(exe, lib, "nnc", options, params, n_steps, tmp)   # Ir per period

One run as run_many makes it (iwp_P_run_batch_C with the Table 2 summary, no log) under callgrind
(deterministic, unlike time on a shared machine), split by inclusive cost into the controller's
step (libm and portable math included), the plant's RK4 period (its sin calls included), the
encoder model, the adaptive-estimate reads of the summary's finiteness check, and the rest (the
runner's loop, the summary, init).
"""
import re
from pathlib import Path

from . import harness

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
PARTS = ("step", "plant", "encoder", "adaptive", "rest")


def build(build_dir, cxx="g++"):
    """tests/bench/closed_loop (dlopens the binding's library: the very code run_many calls)."""
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    generated = REPO / "generated"
    includes = [f"-I{generated / d}" for d in ("sim", "plant", *harness.CONTROLLERS)]
    exe = build_dir / "closed_loop"
    harness._run([cxx, "-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", *includes, str(HERE / "closed_loop.cpp"),
                  "-ldl", "-o", str(exe)])
    return exe


def split(exe, lib, controller, options, params, n_steps, tmp):
    """{part: callgrind Ir per period} of one run (PARTS, and "total")."""
    from simulation import binding
    tmp = Path(tmp)
    inputs = tmp / f"{controller}_{lib.precision}.inputs"
    inputs.write_bytes(bytes(binding.make_sim_options(options)) + bytes(params))
    out = tmp / f"{controller}_{lib.precision}.callgrind"
    harness._run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", exe, lib.path, lib.precision,
                  controller, inputs, n_steps])
    text = harness._run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", out])
    p, c = lib.precision, controller

    def inclusive(function):
        m = re.search(rf"^\s*([\d,]+) \([^)]*\)\s+\S*:{re.escape(function)}[ \[]", text, re.M)
        return int(m.group(1).replace(",", "")) if m else 0

    ir = {"total": inclusive(f"iwp_{p}_run_batch_{c}"), "step": inclusive(f"iwp_{c}_{p}_step"),
          "plant": inclusive("iwp_plant_f64_rk4_period_from"), "encoder": inclusive("iwp_plant_f64_encoder"),
          "adaptive": inclusive(f"iwp_{c}_{p}_adaptive")}
    ir["rest"] = ir["total"] - sum(ir[k] for k in PARTS[:-1])
    return {k: v / n_steps for k, v in ir.items()}
