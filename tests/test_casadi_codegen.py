"""Why codegen/ prints the C itself, and a cross-check against CasADi's own code generator.

CasADi's generator with casadi_real=float still calls tanh/sin and prints double literals, so a
"float" build pulls in double math (soft-double on a Cortex-M4). Our printer emits tanhf/sinf and
f literals from the same CasADi algorithm; in double, both generators compute the same numbers.
"""
import ctypes
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from codegen import c_printer, controllers, sympy_to_casadi
from codegen import config as config_module

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is required")


@pytest.fixture(scope="module")
def rac_control(repo):
    """The RAC's step kernel (y, y', s, tau of (51), the increment of (63)) as a CasADi Function."""
    cfg = config_module.load_config(repo / "configs/paper.toml")
    kernel = next(k for k in controllers.rac(cfg).kernels if k.name == "control_eq51")
    inputs = [(arg, list(symbols)) for arg, symbols in kernel.inputs]
    outputs = [(arg, list(exprs)) for arg, exprs in kernel.outputs]
    return kernel, sympy_to_casadi.sx_function("rac_control", inputs, outputs, None)


def _casadi_c(function, folder, real):
    name = f"casadi_{real}.c"
    generator = ca.CodeGenerator(name, {"casadi_real": real, "casadi_int": "int", "with_header": False})
    generator.add(function)
    generator.generate(str(folder) + "/")
    return folder / name


def _undefined(obj):
    out = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


def test_casadi_float_output_still_calls_double_math(rac_control, tmp_path):
    _, function = rac_control
    source = _casadi_c(function, tmp_path, "float")
    obj = tmp_path / "casadi_float.o"
    subprocess.run(["gcc", "-std=c99", "-O2", "-c", str(source), "-o", str(obj)], check=True)
    assert "sin" in _undefined(obj)        # the pitfall: double sin() in a "float" build
    assert "sinf" not in _undefined(obj)


def test_our_double_printer_agrees_with_casadis_generator(rac_control, tmp_path):
    kernel, function = rac_control
    casadi_source = _casadi_c(function, tmp_path, "double")
    names = [[f"in{i}[{k}]" for k in range(len(symbols))] for i, (_, symbols) in enumerate(kernel.inputs)]
    sizes_out = [len(exprs) for _, exprs in kernel.outputs]
    offsets = np.cumsum([0] + sizes_out)
    outputs = [[f"out[{offsets[j] + k}]" for k in range(n)] for j, n in enumerate(sizes_out)]
    body = c_printer.function_body(function, c_printer.DOUBLE, names, outputs)
    ours = tmp_path / "ours.c"
    ours.write_text("void ours(const double *in0, const double *in1, const double *in2, double *out);\n"
                    "void ours(const double *in0, const double *in1, const double *in2, double *out)\n{\n"
                    + "\n".join(body) + "\n}\n")
    lib = tmp_path / "libboth.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-fPIC", "-shared", str(ours), str(casadi_source), "-o", str(lib),
                    "-lm"], check=True)
    dll = ctypes.CDLL(str(lib))
    dbl = ctypes.POINTER(ctypes.c_double)
    rng = np.random.default_rng(5)
    sizes = [len(symbols) for _, symbols in kernel.inputs]
    assert len(sizes) == 3 and len(sizes_out) > 1
    for _ in range(200):
        ins = [np.ascontiguousarray(rng.uniform(-3, 3, n)) for n in sizes]
        mine = np.zeros(offsets[-1])
        dll.ours(*[i.ctypes.data_as(dbl) for i in ins], mine.ctypes.data_as(dbl))
        arg = (dbl * 3)(*[i.ctypes.data_as(dbl) for i in ins])
        theirs = [np.zeros(n) for n in sizes_out]
        res = (dbl * len(theirs))(*[t.ctypes.data_as(dbl) for t in theirs])
        iw = (ctypes.c_int * 1)()
        w = (ctypes.c_double * max(function.sz_w(), 1))()
        assert dll.rac_control(arg, res, iw, w, 0) == 0
        theirs = np.concatenate(theirs)
        assert np.all((mine == theirs) | (np.abs(mine - theirs) <= 1e-15 * np.maximum(1.0, np.abs(theirs))))
