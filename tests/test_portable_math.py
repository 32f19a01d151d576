"""The portable math (codegen/portable_math.py): accuracy on samples (the exhaustive run is
`make mathcheck`), special values, the fast-math guard, the bit-based finiteness check, and that a
loop of tanh activations vectorises and calls nothing."""
import re
from fractions import Fraction
import shutil
import subprocess
import sys

import pytest

from codegen import portable_math

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1] / "c_runtime" / "firmware"))
import mathcheck  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is required (make setup installs it)")
STRICT = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion",
          "-Wdouble-promotion", "-Wshadow", "-Wmissing-prototypes", "-Werror"]


def _header(tmp_path, precision, functions=portable_math.FUNCTIONS, guard=True):
    text = "\n".join([portable_math.render_guard() if guard else "#define IWP_INLINE inline\n#define IWP_VECTOR_SELECT 1",
                      "#include <stdbool.h>", "#include <stdint.h>", "#include <string.h>",
                      portable_math.render(f"pm_{precision}", precision, functions)])
    path = tmp_path / f"pm_{precision}.h"
    path.write_text(text)
    return path


def _compile(tmp_path, source, flags=(), name="prog", link=True):
    src = tmp_path / f"{name}.c"
    src.write_text(source)
    out = tmp_path / (name if link else f"{name}.o")
    args = ["gcc", *flags, f"-I{tmp_path}", str(src), "-o", str(out)] + ([] if link else ["-c"])
    return subprocess.run(args + (["-lm"] if link else []), capture_output=True, text=True), out


@pytest.fixture(scope="module")
def checker(tmp_path_factory):
    if not shutil.os.path.exists("/usr/include/mpfr.h"):
        pytest.fail("libmpfr-dev is missing: run `make setup` (it installs it)")
    return mathcheck.build(tmp_path_factory.mktemp("mathcheck"))


@pytest.mark.parametrize("function", mathcheck.FUNCTIONS)
@pytest.mark.parametrize("precision,n,core", [("f32", 400_000, False), ("f64", 30_000, False), ("f64", 30_000, True)])
def test_sampled_error_is_within_the_stated_bound(checker, function, precision, n, core):
    interval = mathcheck.CORE[function] if core else None
    row = mathcheck.run(checker, precision, function, "sample", n, seed=7, interval=interval)
    assert row["nonfinite"] == 0, row
    assert row["max_ulp"] <= portable_math.FORMATS[precision].measured[function], row


def test_the_generated_comment_states_the_ranges_and_bounds():
    text = portable_math.render("pm", "f32")
    c = portable_math.constants("f32")
    assert f"|x| <= {c['trig_range']}" in text
    for function, bound in portable_math.F32.measured.items():
        assert f"max {bound}" in text or f"/ {bound} ulp" in text, function


def test_the_pi_half_pieces_sum_to_pi_half_far_below_the_reduction_needs():
    for precision in ("f32", "f64"):
        c = portable_math.constants(precision)
        fmt = c["fmt"]
        assert c["split_error"] < 2.0 ** -(2 * fmt.mant + fmt.kbits)
        for piece in c["pieces"][:-1]:  # k * piece exact for |k| < 2^kbits
            numerator = Fraction(piece).numerator
            significant = (numerator // (numerator & -numerator)).bit_length()
            assert significant <= fmt.mant - fmt.kbits, (precision, piece)


SPECIAL = r"""
#include <math.h>
#include <stdio.h>
#include "pm_f32.h"
#include "pm_f64.h"
int main(void)
{
  volatile float big = 1e30f, nan = NAN, inf = INFINITY;
  volatile double dnan = NAN, dinf = INFINITY;
  int bad = 0;
  bad |= !isnan(pm_f32_sin(nan)) << 0;
  bad |= !isnan(pm_f32_cos(inf)) << 1;
  bad |= !isnan(pm_f32_sin(big)) << 2;            /* outside the exact range: NaN, a fault */
  bad |= (pm_f32_tanh(inf) != 1.0f || pm_f32_tanh(-inf) != -1.0f) << 3;
  bad |= !isnan(pm_f32_tanh(nan)) << 4;
  bad |= (pm_f32_exp(-inf) != 0.0f || !isinf(pm_f32_exp(inf)) || !isnan(pm_f32_exp(nan))) << 5;
  bad |= (pm_f32_exp(0.0f) != 1.0f || pm_f32_cos(0.0f) != 1.0f || pm_f32_sin(0.0f) != 0.0f) << 6;
  bad |= (!signbit(pm_f32_sin(-0.0f)) || !signbit(pm_f32_tanh(-0.0f))) << 7;
  bad |= (pm_f32_fabs(-2.5f) != 2.5f || pm_f32_finite(nan) || pm_f32_finite(-inf) || !pm_f32_finite(big)) << 8;
  bad |= (!isnan(pm_f64_sin(dnan)) || !isnan(pm_f64_cos(dinf)) || !isnan(pm_f64_sin(1e300))) << 9;
  bad |= (pm_f64_tanh(dinf) != 1.0 || !isnan(pm_f64_tanh(dnan)) || pm_f64_exp(-dinf) != 0.0) << 10;
  bad |= (pm_f64_finite(dnan) || pm_f64_finite(dinf) || !pm_f64_finite(1e300)) << 11;
  printf("%d\n", bad);
  return bad != 0;
}
"""


def test_special_values(tmp_path):
    _header(tmp_path, "f32")
    _header(tmp_path, "f64")
    result, exe = _compile(tmp_path, SPECIAL, ["-std=c99", "-O2", "-ffp-contract=off", "-Wno-unused-function"])
    assert result.returncode == 0, result.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0, f"special-value checks failed (bit mask {run.stdout.strip()})"


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_only_the_requested_functions_are_emitted_and_compile_warning_free(tmp_path, precision):
    _header(tmp_path, precision, functions=("sin", "finite"))
    use = f"double use(double x);\ndouble use(double x) {{ return (double)pm_{precision}_sin(({'float' if precision == 'f32' else 'double'})x) + (double)pm_{precision}_finite(0); }}\n"
    result, _ = _compile(tmp_path, f'#include "pm_{precision}.h"\n' + use, STRICT, link=False)
    assert result.returncode == 0, result.stderr
    assert f"pm_{precision}_tanh" not in (tmp_path / f"pm_{precision}.h").read_text()


def test_unknown_function_is_a_clear_error():
    with pytest.raises(ValueError, match="no function .*'atan2'.*expected some of"):
        portable_math.render("pm", "f32", ("sin", "atan2"))


@pytest.mark.parametrize("flag,macro", [("-ffast-math", "built with -ffast-math"),
                                        ("-ffinite-math-only", "built with -ffinite-math-only")])
def test_fast_math_builds_are_refused(tmp_path, flag, macro):
    _header(tmp_path, "f32", functions=("finite",))
    source = '#include "pm_f32.h"\nint f(float v);\nint f(float v) { return pm_f32_finite(v); }\n'
    result, _ = _compile(tmp_path, source, [*STRICT, flag], link=False)
    assert result.returncode != 0 and macro in result.stderr, result.stderr
    plain, _ = _compile(tmp_path, source, STRICT, link=False, name="plain")
    assert plain.returncode == 0, plain.stderr


FINITE = r"""
#include <stdio.h>
#include <stdlib.h>
#include "pm_f32.h"
static int subtract_check(float v) { float d = v - v; return d == d; } /* the old check */
int main(int argc, char **argv)
{
  uint32_t bits = (uint32_t)strtoul(argv[1], NULL, 16); /* at run time: nothing to fold */
  float v;
  (void)argc;
  memcpy(&v, &bits, sizeof v);
  printf("%d %d\n", pm_f32_finite(v), subtract_check(v));
  return 0;
}
"""


@pytest.mark.parametrize("bits", ["7fc00000", "ffc00001", "7f800000", "ff800000"])
def test_the_bit_check_catches_nan_and_inf_even_under_finite_math_only(tmp_path, bits):
    """With the guard removed (it would refuse the build) and -ffinite-math-only -O2, the
    IEEE-bit check still reports NaN/Inf; the `v - v == v - v` check it replaces may not."""
    _header(tmp_path, "f32", functions=("finite",), guard=False)
    result, exe = _compile(tmp_path, FINITE, ["-std=c99", "-O2", "-ffinite-math-only"])
    assert result.returncode == 0, result.stderr
    bit_check, subtract = subprocess.run([str(exe), bits], capture_output=True, text=True,
                                         check=True).stdout.split()
    assert bit_check == "0", f"{bits}: the bit check said finite under -ffinite-math-only"
    print(f"{bits}: bit check {bit_check}, v - v check {subtract} (1 = wrongly finite)")


LOOPS = """
#include "pm_f32.h"
#include "pm_f64.h"
void act12(float v[12]);
void act12(float v[12]) { int i; for (i = 0; i < 12; ++i) { v[i] = pm_f32_tanh(v[i]); } }
void act(const float *restrict v, float *restrict y, int n);
void act(const float *restrict v, float *restrict y, int n) { int i; for (i = 0; i < n; ++i) { y[i] = pm_f32_tanh(v[i]); } }
void act_d(const double *restrict v, double *restrict y, int n);
void act_d(const double *restrict v, double *restrict y, int n) { int i; for (i = 0; i < n; ++i) { y[i] = pm_f64_tanh(v[i]); } }
"""


def _vectorised_lines(tmp_path, flags):
    result, obj = _compile(tmp_path, LOOPS, ["-std=c99", "-ffp-contract=off", "-Wno-unused-function",
                                             "-fopt-info-vec-optimized", *flags], link=False, name="loops")
    assert result.returncode == 0, result.stderr
    lines = {int(m.group(1)) for m in re.finditer(r"loops\.c:(\d+):\d+: optimized: loop vectorized", result.stderr)}
    disassembly = subprocess.run(["objdump", "-d", str(obj)], capture_output=True, text=True, check=True).stdout
    return lines, disassembly


def test_tanh_loops_call_nothing_and_vectorise_where_the_math_says(tmp_path):
    """The float tanh's table keeps its loop scalar, the double's rational form vectorises (with
    SSE4.2's 64-bit compares): as portable_math.vectorises states, which the controllers' padded
    loops follow."""
    _header(tmp_path, "f32", functions=("tanh",))
    _header(tmp_path, "f64", functions=("tanh",))
    lines, disassembly = _vectorised_lines(tmp_path, ["-O2"])
    assert "\tcall" not in disassembly, "an activation loop calls a function"
    assert (5 in lines) == portable_math.vectorises("tanh", "f32")
    lines, _ = _vectorised_lines(tmp_path, ["-O3", "-msse4.2"])  # 64-bit integer compares
    assert ({5, 7} <= lines) == portable_math.vectorises("tanh", "f32")
    assert (9 in lines) == portable_math.vectorises("tanh", "f64") is True, "the double loop did not vectorise"


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="make setup installs gcc-arm-none-eabi")
def test_the_activation_loop_has_no_call_on_the_cortex_m4(tmp_path):
    _header(tmp_path, "f32", functions=("tanh",))
    _header(tmp_path, "f64", functions=("tanh",))
    src = tmp_path / "loops.c"
    src.write_text(LOOPS)
    obj = tmp_path / "loops_m4.o"
    subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb",
                    "-std=c99", "-O2", "-ffp-contract=off", "-Wno-unused-function", f"-I{tmp_path}", "-c", str(src),
                    "-o", str(obj)], check=True)
    text = subprocess.run(["arm-none-eabi-objdump", "-d", "-j", ".text", str(obj)], capture_output=True, text=True,
                          check=True).stdout
    act12 = text.split("<act12>:")[1].split(">:")[0]
    assert "\tbl\t" not in act12 and "vsqrt" not in act12, "the M4 activation loop calls out"


def test_the_c_printer_calls_the_portable_names_when_given_them():
    import casadi as ca

    from codegen import c_printer

    x = ca.SX.sym("x")
    function = ca.Function("f", [x], [ca.sin(x) + ca.tanh(x) + ca.exp(x)])
    names = portable_math.names("iwp_rac_f32")
    body = "\n".join(c_printer.function_body(function, c_printer.FLOAT, [["x[0]"]], [["y[0]"]], math_names=names))
    assert "iwp_rac_f32_sin(" in body and "iwp_rac_f32_tanh(" in body and "iwp_rac_f32_exp(" in body
    assert "sinf(" not in body and "tanhf(" not in body and "expf(" not in body
    plain = "\n".join(c_printer.function_body(function, c_printer.FLOAT, [["x[0]"]], [["y[0]"]]))
    assert "sinf(" in plain


SELECT = r"""
#include <stdio.h>
#include "pm_f32.h"
#include "pm_f64.h"
int main(void)
{
  uint32_t b;
  unsigned long long h = 1469598103934665603ull;
  for (b = 0u; b < 0xffffffffu - 40009u; b += 40009u) { /* a spread of float bit patterns, NaNs included */
    pm_f32_pun u;
    pm_f64_pun d;
    u.bits = b;
    u.value = pm_f32_tanh(u.value);
    d.bits = ((uint64_t)b << 32) | b;
    d.value = pm_f64_tanh(d.value);
    h = (h ^ u.bits) * 1099511628211ull;
    h = (h ^ d.bits) * 1099511628211ull;
  }
  printf("%llx\n", h);
  return 0;
}
"""


def test_the_branching_and_the_selecting_tanh_give_the_same_bits(tmp_path):
    """Scalar cores branch, SIMD hosts select: the outputs must not depend on which."""
    _header(tmp_path, "f32", functions=("tanh",))
    _header(tmp_path, "f64", functions=("tanh",))
    digests = []
    for select in ("0", "1"):
        result, exe = _compile(tmp_path, SELECT, ["-std=c99", "-O2", "-ffp-contract=off", "-Wno-unused-function",
                                                  f"-DIWP_VECTOR_SELECT={select}"], name=f"select{select}")
        assert result.returncode == 0, result.stderr
        digests.append(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout)
    assert digests[0] == digests[1]


def test_the_phase_scale_pieces_make_exact_products():
    """phase_sincos: r_hi (a multiple of 2^split, at most phase_bits bits) times the scale's high
    piece, and r_lo (at most split bits) times its second piece, are exact in the format; the
    pieces sum to 2 pi / 2^32 within 1/16 ulp of the angle."""
    for precision in ("f32", "f64"):
        c = portable_math.constants(precision)
        fmt = c["fmt"]

        def bits(value):
            numerator = Fraction(value).numerator
            return (abs(numerator) // (abs(numerator) & -abs(numerator))).bit_length()
        assert bits(c["phase_scale_hi"]) + c["phase_bits"] <= fmt.mant, precision
        assert bits(c["phase_scale_hi2"]) + c["phase_split"] <= fmt.mant, precision
        mp = portable_math.mp
        exact = 2 * mp.pi / 2 ** 32
        for hi, lo in (("phase_scale_hi", "phase_scale_lo"), ("phase_scale_hi2", "phase_scale_lo2")):
            if c["phase_split"] or hi == "phase_scale_hi":
                assert abs(mp.mpf(c[hi]) + mp.mpf(c[lo]) - exact) < exact * mp.mpf(2) ** -(fmt.mant + 4)


def test_the_reference_from_the_phase_is_within_the_stated_error(tmp_path):
    """qd, qd', qd'' of _step_counts from the NCO phase (generated/pid) against long double on
    sampled phases: within what `make mathcheck` measured over 10^7 (REFERENCE_MEASURED)."""
    rows = mathcheck.run_reference(mathcheck.build_reference(tmp_path), 200_000, seed=5)
    assert set(rows) == set(mathcheck.REFERENCE_MEASURED)
    assert mathcheck.check_reference(rows, exact=False) == [], rows


def test_the_constants_are_kept_on_disk_and_a_damaged_file_is_fitted_again(tmp_path, monkeypatch):
    """A warm `iwp generate` reads the fits from the cache folder; a damaged file is recomputed."""
    monkeypatch.setenv("IWP_CACHE_DIR", str(tmp_path))
    portable_math.constants.cache_clear()
    try:
        first = portable_math.constants("f32")
        files = list((tmp_path / "portable_math").glob("constants-*.pkl"))
        assert len(files) == 1
        portable_math.constants.cache_clear()
        assert portable_math.constants("f32") == first and portable_math.constants("f32")["fmt"] is portable_math.F32
        files[0].write_bytes(b"not a pickle")
        portable_math.constants.cache_clear()
        assert portable_math.constants("f32") == first
        monkeypatch.setenv("IWP_CACHE_DIR", "off")
        portable_math.constants.cache_clear()
        assert portable_math.constants("f32") == first
    finally:
        portable_math.constants.cache_clear()
