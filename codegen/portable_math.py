"""Portable elementary functions for the generated C: sin, cos, tanh, exp, fabs and a bit-based
finiteness test, as static C99 functions in plain arithmetic (no libm), float-pure for f32.

Why our own and not libm: newlib and glibc differ by 1-2 ulp in sinf/cosf/tanhf (a rig's log then
cannot be replayed bit for bit on the host), newlib's sinf takes a slow path once |x| > ~201 (the
step cost depends on t), and a libm call stops gcc from vectorising the NNC's activations. With
these functions and -ffp-contract=off every IEEE-754 target computes the same bits.

Design (every constant below is derived here, with mpmath, at generation time; nothing measured
is hard-coded except the error bounds, which `make mathcheck` re-measures and asserts):
- sin/cos: x = k pi/2 + r, k = nearest integer of x 2/pi. Cody-Waite with pi/2 split in
  `parts` pieces; every piece but the last has mant - kbits significant bits, so k * piece is exact
  for |k| < 2^kbits; the remainder is carried as a double-word (hi + lo, exact two-sums), so the
  reduction is exact to far below one ulp of r for every |x| <= trig_range (a range chosen so
  the NCO phase in [-pi, pi], q1 in offset +- pi and float time up to trig_range/omega fit).
  Outside it the functions return NaN, which the controllers' finiteness check turns into a fault.
  Kernels: near-minimax (Chebyshev) polynomials on |r| <= pi/4 (1 + 2^-10 margin); cos uses an
  exact r^2/2 (Dekker's product, no FMA) so 1 - r^2/2 loses nothing.
- exp: x = k ln2 + r with ln2 split in two (the first piece exact times k), e^r = 1 + r + r^2 E(r),
  scaled by 2^k in two exact power-of-two products (no exponent overflow in the factor).
- tanh: |x| < tanh_split: x + x^3 T(x^2); above it, clamped where tanh rounds to 1:
  - f64 (the rational form): 1 - 2/(e^2|x| + 1) with e^2|x| as a double-word from the exp
    kernel, branch-free so a loop over neurons vectorises on SIMD hosts;
  - f32 (a table, `tanh_bits`): |x| in [1/16, 8.5) in 2^tanh_bits intervals per binade, so a
    row's index is the bits of |x| shifted right minus a constant (no float-to-int conversion:
    the range check's operand is the index); Gal's accurate tables: each row (x0 near its
    interval's midpoint with tanh x0 within 1/64 ulp of a float c0, and Q) gives c0 + d Q(d),
    d = |x| - x0 exact (one binade), one rounding onto a c0 the correction moves by little:
    0.55 ulp in 27 instructions per activation on a Cortex-M4 (about 85 for the rational form).
    Below 1/16, x + x^3 T(x^2) with 2 terms costs about the same (the worst step has every
    activation in the dearer branch); from 8.5 tanh rounds to the float below 1 or to 1 (a
    compare). 226 rows of 8 (x0, c0, 4 terms, 2 zeros: a row of 32 bytes), 7232 bytes of const
    data. The f64 table would need twice the terms and 8 bytes each, and loses the SIMD loop,
    so f64 keeps the rational form.
  The sign is restored from the bits; NaN propagated.
- phase_sincos: sin and cos of the NCO phase 2 pi n / 2^32 (n a uint32_t) with no float range
  reduction: the quadrant is the top two bits of n + 2^29 (exact), the rest an exact integer r in
  [-2^29, 2^29) whose angle is formed as a double-word from exact products of r's parts with
  short pieces of 2 pi / 2^32 (two-sums, renormalised). Then the sin/cos kernels directly.
- finite: reads the IEEE bits (through a union), so -ffinite-math-only cannot fold it away; the
  header guard (fp_guard.h.j2) refuses __FAST_MATH__ and __FINITE_MATH_ONLY__ outright.
"""
import hashlib
import math
import os
import pickle
import struct
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import jinja2
import mpmath as mp

from . import template_cache

TEMPLATES = Path(__file__).resolve().parent / "templates"

FUNCTIONS = ("sin", "cos", "tanh", "exp", "fabs", "finite", "phase_sincos")
# what each public function needs besides itself (only what is used is emitted: -Wunused-function)
_NEEDS = {"sin": ("trig", "trig_kernels", "from_bits"), "cos": ("trig", "trig_kernels", "from_bits"),
          "tanh": ("exp_kernel",), "exp": ("exp_kernel", "isnan"), "exp_kernel": ("from_bits",),
          "fabs": ("from_bits",), "isnan": (), "finite": (), "trig": (), "trig_kernels": (), "from_bits": (),
          "phase_sincos": ("trig_kernels",)}
# the NCO phase of _step_counts: a uint32_t, 2^32 = one cycle (derive/reference.py PHASE_BITS)
PHASE_BITS = 32


@dataclass(frozen=True)
class Format:
    name: str          # "f32" / "f64"
    ctype: str         # "float" / "double"
    utype: str         # the same-width unsigned integer
    mant: int          # significand bits including the hidden one
    exp_bits: int
    kbits: int         # |k| < 2^kbits in the trig reduction
    trig_parts: int    # pieces of pi/2
    literal: str       # literal suffix
    tanh_bits: int     # tanh's table has 2^tanh_bits intervals per binade; 0: the rational form instead
    # the bound `make mathcheck` asserts (the aim: 1 ulp) ...
    max_ulp: dict = field(default_factory=dict, compare=False, hash=False)
    # ... and the maxima it measured, rounded up to 0.01 ulp: every float of each range for f32,
    # 2 x 10^7 random doubles for f64 (results/portable_math.md); mathcheck fails if they change
    measured: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def ubits(self):
        return 1 + self.exp_bits + self.mant - 1

    @property
    def bias(self):
        return (1 << (self.exp_bits - 1)) - 1


_BOUND = {"sin": 1.0, "cos": 1.0, "tanh": 1.0, "exp": 1.0, "phase_sin": 1.0, "phase_cos": 1.0}
F32 = Format("f32", "float", "uint32_t", 24, 8, 10, 4, "f", 5, max_ulp=_BOUND,
             measured={"sin": 0.80, "cos": 0.81, "tanh": 0.55, "exp": 0.87, "phase_sin": 0.81, "phase_cos": 0.81})
F64 = Format("f64", "double", "uint64_t", 53, 11, 20, 4, "", 0, max_ulp=_BOUND,
             measured={"sin": 0.79, "cos": 0.78, "tanh": 0.85, "exp": 0.86, "phase_sin": 0.78, "phase_cos": 0.79})
FORMATS = {"f32": F32, "f64": F64}

mp.mp.prec = 300


def _round(x, bits):
    """x rounded to nearest with `bits` significant bits, as a Python float (exact)."""
    with mp.workprec(bits):
        v = +mp.mpf(x)
    return float(v)


def _hex(value, fmt):
    """An exact C hex-float literal of the format (checks that the value is representable)."""
    if value == 0.0:
        return "0.0" + fmt.literal
    assert _round(value, fmt.mant) == value, value
    text = float(value).hex()
    sign = "-" if text.startswith("-") else ""
    mantissa, exponent = text.lstrip("-").split("p")
    mantissa = mantissa.rstrip("0").rstrip(".") if "." in mantissa else mantissa
    if "." not in mantissa:
        mantissa += ".0"
    return f"{sign}{mantissa}p{exponent}{fmt.literal}"


def _pi_half_split(fmt):
    """pi/2 = sum of pieces; all but the last with mant - kbits bits (exact times any |k| < 2^kbits)."""
    rest = mp.pi / 2
    pieces = []
    for i in range(fmt.trig_parts):
        bits = fmt.mant if i == fmt.trig_parts - 1 else fmt.mant - fmt.kbits
        piece = _round(rest, bits)
        pieces.append(piece)
        rest -= mp.mpf(piece)
    return pieces, float(abs(rest) / (mp.pi / 2))


def _fit(f, interval, fmt, target):
    """Chebyshev fit of f on interval with the fewest terms below target; coefficients rounded to
    the format, lowest degree first."""
    for n in range(2, 30):
        coeffs, err = mp.chebyfit(f, interval, n, error=True)
        if err < target:
            return [_round(c, fmt.mant) for c in reversed(coeffs)]
    raise ValueError(f"no polynomial fit below {target}")


def _tanh_table(fmt, split, eps):
    """Rows (x0, c0, q0, q1, ..., 0 pads) for |x| from split up to `end`, the first interval edge
    from which tanh rounds to the float below 1 or to 1 (both on interval edges), 2^tanh_bits
    intervals per binade, so row i holds the floats whose bits shifted right by `shift` are
    first_row + i. Gal's accurate tables: x0 is the float nearest the interval's midpoint whose
    tanh lies within a 64th of an ulp of a float, c0 (so the table needs no low word of c0), and
    tanh(x0 + d) = c0 + d Q(d) with Q the fewest Chebyshev terms (the same count in every row) of
    (tanh(x0 + d) - tanh x0) / d on the interval such that both errors together stay within a 32nd
    of an ulp of c0 (the rest of the budget is the final rounding and the correction's own);
    d = |x| - x0 is exact (one binade). Each row padded with zeros to a power-of-two length (an
    index shift). From end, tanh rounds to the float below 1 up to `one`, the first float whose
    tanh rounds to 1."""
    if fmt.ubits != 32:
        raise ValueError("the tanh table is fitted for float: it judges errors in double")
    with mp.workprec(4 * fmt.mant):  # the Chebyshev fits; the errors in double (2^-53 << ulp/64)
        return _tanh_table_fit(fmt, split, float(eps))


def _poly(coeffs, x):
    """coeffs[0] + x (coeffs[1] + x (...)) in double."""
    total = 0.0
    for c in reversed(coeffs):
        total = total * x + c
    return total


def _tanh_table_fit(fmt, split, eps):
    shift = fmt.mant - 1 - fmt.tanh_bits
    ubits = fmt.ubits

    def bits(v):
        return int.from_bytes(struct.pack("<f" if ubits == 32 else "<d", v), "little")

    def value(b):
        return struct.unpack("<f" if ubits == 32 else "<d", b.to_bytes(ubits // 8, "little"))[0]

    def ulp(c):  # of the floats below c (c > 0)
        return math.ldexp(eps, math.frexp(c)[1]) if c < 1 else eps

    def to_float(v):  # a double rounded to the nearest float
        return struct.unpack("<f", struct.pack("<f", v))[0]

    def accurate_point(i):
        """The float x0 of row i nearest its midpoint (first among the floats beside it, then the
        floats nearest atanh of the floats c near tanh of the midpoint, for where tanh is flat)
        whose tanh is within a 64th of an ulp of a float c0."""
        first, stop = base + (i << shift), base + ((i + 1) << shift)
        mid = first + (1 << (shift - 1))

        def accurate(b):
            t = math.tanh(value(b))
            c0 = to_float(t)
            return (value(b), c0) if first <= b < stop and abs(t - c0) < ulp(c0) / 64 else None

        for step in range(256):
            for b in (mid + step, mid - step):
                found = accurate(b)
                if found:
                    return found
        c_mid = to_float(math.tanh(value(mid)))
        for k in range(1 << 12):
            for c in (c_mid + k * ulp(c_mid), c_mid - k * ulp(c_mid)):
                if not 0 < c < 1:
                    continue
                b = bits(to_float(math.atanh(c)))
                for found in map(accurate, (b, b - 1, b + 1)):
                    if found:
                        return found
        raise ValueError(f"no accurate tanh table point in row {i}")

    base = bits(split)
    below_one = 1 - eps  # the float below 1 (eps: the spacing of the floats below 1)
    end_value = math.atanh(1 - 3 * eps / 2)  # tanh rounds to below_one or 1 from here
    end = ((bits(to_float(end_value)) >> shift) + 1) << shift
    one = bits(to_float(math.atanh(1 - eps / 2)))
    while mp.tanh(value(one)) < 1 - mp.mpf(eps) / 2:
        one += 1
    while mp.tanh(value(one - 1)) >= 1 - mp.mpf(eps) / 2:
        one -= 1
    if base % (1 << shift):
        raise ValueError(f"tanh_split {split} is not on an interval edge of 2^{fmt.tanh_bits} per binade")
    rows = (end - base) >> shift
    points = [accurate_point(i) for i in range(rows)]
    edges = [(mp.mpf(value(base + (i << shift))), mp.mpf(value(base + ((i + 1) << shift)))) for i in range(rows)]
    for n in range(1, 30):
        fits = []
        for (lo, hi), (x0, c0) in zip(edges, points):
            t0 = mp.tanh(x0)
            slope = 1 - t0 * t0

            def quotient(d, x0=x0, t0=t0, slope=slope):
                return (mp.tanh(x0 + d) - t0) / d if d != 0 else slope

            coeffs = mp.chebyfit(quotient, [lo - x0, hi - x0], n)
            fit = [_round(c, fmt.mant) for c in reversed(coeffs)]
            # the error of c0 + d Q(d), Q's coefficients rounded, over the interval (sampled: the
            # error estimate chebyfit returns is unreliable for this quotient)
            ds = [float(lo - x0) + float(hi - lo) * k / 64 for k in range(65)]
            err = max(abs(c0 + d * _poly(fit, d) - math.tanh(x0 + d)) for d in ds)
            if err >= ulp(c0) / 32:
                break
            fits.append(fit)
        else:
            cols = 1 << (n + 1).bit_length()  # x0, c0 and n terms, padded to a power of two
            return dict(shift=shift, first_row=base >> shift, end_row=rows, lo=float(split),
                        hi=value(end), end_bits=end, one_bits=one, one=value(one), below_one=float(below_one),
                        terms=n, cols=cols,
                        rows=[[x0, c0, *f] + [0.0] * (cols - 2 - n) for (x0, c0), f in zip(points, fits)])
    raise ValueError("no tanh table fit")


@lru_cache(maxsize=None)
def constants(name):
    """The format's polynomial fits, table and reduction constants (mpmath at 300 bits: about a
    second per format), kept on disk beside the derivation cache (derive/cache.py's folder and
    IWP_CACHE_DIR=off switch) under a key of this file's source and mpmath's version, so a warm
    `iwp generate` reads them instead of fitting again."""
    from derive import cache  # imports SymPy: only when the constants are first needed

    key = hashlib.sha256(Path(__file__).read_bytes() + f"|{mp.__version__}|{name}".encode()).hexdigest()[:24]
    disk = None if cache.disabled() else cache.cache_dir().parent / "portable_math" / f"constants-{key}.pkl"
    if disk is not None and disk.exists():
        try:
            return dict(pickle.loads(disk.read_bytes()), fmt=FORMATS[name])
        except Exception:  # a truncated or foreign file: compute and overwrite
            pass
    value = _constants(name)
    if disk is not None:
        disk.parent.mkdir(parents=True, exist_ok=True)
        tmp = disk.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(pickle.dumps({k: v for k, v in value.items() if k != "fmt"}))
        tmp.replace(disk)
    return value


def _constants(name):
    fmt = FORMATS[name]
    eps = mp.mpf(2) ** (-fmt.mant)
    pieces, split_error = _pi_half_split(fmt)
    assert sum(fmt.mant - fmt.kbits for _ in pieces[:-1]) + fmt.mant >= 2 * fmt.mant + fmt.kbits + 8, \
        "pi/2 split too short for an exact reduction"
    kmax = 2 ** fmt.kbits - 1
    # the largest x whose nearest integer to x 2/pi stays <= kmax, with room for the rounding of x 2/pi
    trig_range = _round(mp.mpf(kmax) * mp.pi / 2 + mp.pi / 8, fmt.mant)
    rmax = (mp.pi / 4) * (1 + mp.mpf(2) ** -10)
    zmax = rmax ** 2

    def sin_tail(z):  # (sin r - r) / r^3 with z = r^2
        r = mp.sqrt(z)
        return (mp.sin(r) - r) / (r * z)

    def cos_tail(z):  # (cos r - 1 + r^2/2) / r^4
        return (mp.cos(mp.sqrt(z)) - 1 + z / 2) / (z * z)

    ln2 = mp.log(2)
    # exp: |k| <= 2^11 for f64 (x >= -746), <= 2^8 for f32: ln2_hi exact times k
    exp_kbits = 11 if fmt.mant > 24 else 8
    ln2_hi = _round(ln2, fmt.mant - exp_kbits)
    ln2_lo = _round(ln2 - mp.mpf(ln2_hi), fmt.mant)
    emax = (ln2 / 2) * (1 + mp.mpf(2) ** -10)

    def exp_tail(r):  # (e^r - 1 - r) / r^2
        if r == 0:
            return mp.mpf(1) / 2
        return (mp.exp(r) - 1 - r) / (r * r)

    # the rational form (f64): tanh(0.5625) > 0.5, so its branch has q = 2/(e^2a + 1) < 1/2; the
    # table (f32) reaches down to 1/16, where x + x^3 T(x^2) takes 3 terms: its branch then costs
    # about what a table row does (the worst step has every activation in the dearer branch)
    tanh_split = 0.0625 if fmt.tanh_bits else 0.5625

    def tanh_tail(z):  # (tanh r - r) / r^3
        r = mp.sqrt(z)
        return (mp.tanh(r) - r) / (r * z)

    # the smallest round a from which tanh(a) rounds to 1 (1 - tanh a < half an ulp of 1-)
    tanh_clamp = float(mp.ceil(mp.atanh(1 - eps / 2) * 4) / 4)
    # exp: arguments beyond which the result is 0 or overflows, and the normal-result range
    exp_hi = float(mp.ceil(mp.log(mp.mpf(2) ** (fmt.bias + 1))))
    exp_lo = float(mp.floor(mp.log(mp.mpf(2) ** (-fmt.bias - fmt.mant))))
    exp_normal = (_round(mp.log(mp.mpf(2) ** (1 - fmt.bias)) * (1 - eps), fmt.mant),
                  _round(mp.log(mp.mpf(2) ** (fmt.bias + 1)) * (1 - eps), fmt.mant))
    # phase_sincos: the remainder r (|r| <= 2^29) times 2 pi / 2^32 as exact products. f32: r = r_hi +
    # r_lo, r_hi a multiple of 2^18 (<= 11 significant bits) times a 13-bit piece of the scale,
    # r_lo (<= 18 bits) times a 6-bit piece; f64: r (<= 29 bits) times a 24-bit piece. The rest of
    # the scale times r is small and carried in the low word.
    phase_scale = 2 * mp.pi / mp.mpf(2) ** PHASE_BITS
    phase_split = 18 if name == "f32" else 0
    phase_bits = PHASE_BITS - 3 - phase_split  # significant bits of r_hi (of r without a split)
    phase_hi = _round(phase_scale, fmt.mant - phase_bits)
    phase_hi2 = _round(phase_scale, fmt.mant - phase_split)
    return dict(
        fmt=fmt,
        phase_split=phase_split,
        phase_bits=phase_bits,
        phase_scale_hi=phase_hi,
        phase_scale_lo=_round(phase_scale - mp.mpf(phase_hi), fmt.mant),
        phase_scale_hi2=phase_hi2,
        phase_scale_lo2=_round(phase_scale - mp.mpf(phase_hi2), fmt.mant),
        pieces=pieces,
        split_error=split_error,
        trig_range=trig_range,
        kmax=kmax,
        two_over_pi=_round(2 / mp.pi, fmt.mant),
        shifter=float(3 * 2 ** (fmt.mant - 2)),  # 1.5 2^(mant-1): x + s - s rounds x to an integer
        split=float(2 ** ((fmt.mant + 1) // 2) + 1),  # Dekker's splitter
        sin=_fit(sin_tail, [mp.mpf(0), zmax], fmt, eps / 32 / zmax),
        cos=_fit(cos_tail, [mp.mpf(0), zmax], fmt, eps / 32 / (zmax * zmax)),
        log2e=_round(1 / ln2, fmt.mant),
        ln2_hi=ln2_hi,
        ln2_lo=ln2_lo,
        exp=_fit(exp_tail, [-emax, emax], fmt, eps / 32 / (emax * emax)),
        exp_hi=exp_hi,
        exp_lo=exp_lo,
        exp_normal=exp_normal,
        tanh_split=tanh_split,
        tanh_clamp=tanh_clamp,
        tanh=_fit(tanh_tail, [mp.mpf(0), mp.mpf(tanh_split) ** 2], fmt, eps / 32 / mp.mpf(tanh_split) ** 2),
        tanh_table=_tanh_table(fmt, tanh_split, eps) if fmt.tanh_bits else None,
    )


@jinja2.pass_context
def _lit_filter(context, value):
    """`|lit`: a value as an exact literal of the format being rendered (context["fmt"])."""
    return _hex(value, context["fmt"])


@lru_cache(maxsize=None)
def _environment():
    """The templates' Jinja settings, here so the module stands alone (emit moved in the spec
    rewrite); one per process, so each template is compiled once."""
    options = dict(undefined=jinja2.StrictUndefined, keep_trailing_newline=True, trim_blocks=True,
                   lstrip_blocks=True)
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), **options,
                             bytecode_cache=template_cache.bytecode_cache(**options))
    env.filters["lit"] = _lit_filter
    return env


def names(prefix):
    """C names of the portable functions for a symbol prefix: {"sin": "<prefix>_sin", ...}."""
    return {f: f"{prefix}_{f}" for f in FUNCTIONS}


def vectorises(function, precision):
    """Whether a loop of `function` calls vectorises on SIMD hosts (gcc -O2 with
    IWP_VECTOR_SELECT): tanh's rational form is branch-free, its table lookup (f32) is not."""
    return function == "tanh" and not FORMATS[precision].tanh_bits


def _needs(name, fmt):
    if name == "tanh" and fmt.tanh_bits:  # the table form: no exp
        return ("from_bits",)
    return _NEEDS[name]


def _closure(functions, fmt):
    unknown = sorted(set(functions) - set(FUNCTIONS))
    if unknown:
        raise ValueError(f"portable math: no function {unknown}; expected some of {FUNCTIONS}")
    need, todo = set(), list(functions)
    while todo:
        name = todo.pop()
        if name not in need:
            need.add(name)
            todo.extend(_needs(name, fmt))
    return need


def render(prefix, precision_name, functions=FUNCTIONS):
    """The static C functions (a block for a .c file, after <stdint.h> and <stdbool.h>): the
    requested ones of FUNCTIONS and what they need, nothing unused."""
    c = constants(precision_name)
    fmt = c["fmt"]
    need = _closure(functions, fmt)

    def lit(v):
        return _hex(v, fmt)

    def horner(coeffs, var):
        text = lit(coeffs[-1])
        for coeff in reversed(coeffs[:-1]):
            text = f"{lit(coeff)} + ({var} * ({text}))"
        return text

    def row_horner(terms):  # d * (q0 + (d * (q1 + (d * (...))))) of a tanh table row (x0, c0, q0, ...)
        text = f"row[{terms + 1}]"
        for k in range(terms, 1, -1):
            text = f"row[{k}] + (d * ({text}))"
        return f"d * ({text})"

    env = _environment()
    sign = 1 << (fmt.ubits - 1)
    exp_mask = ((1 << fmt.exp_bits) - 1) << (fmt.mant - 1)
    u = "u" if fmt.ubits == 32 else "ull"

    def bits_of(value):  # the IEEE bits of a non-negative constant, as an unsigned literal
        raw = struct.pack("<f", value) if fmt.ubits == 32 else struct.pack("<d", value)
        return f"0x{int.from_bytes(raw, 'little'):x}{u}"
    return env.get_template("portable_math.c.j2").render(
        P=prefix, R=fmt.ctype, S=f"int{fmt.ubits}_t", need=need, U=fmt.utype, c=c, fmt=fmt, horner=horner,
        sign_mask=f"0x{sign:x}{u}", abs_mask=f"0x{sign - 1:x}{u}", exp_mask=f"0x{exp_mask:x}{u}",
        nan_bits=f"0x{exp_mask | (1 << (fmt.mant - 2)):x}{u}", mant_shift=fmt.mant - 1, bias=fmt.bias,
        all_ones=f"0x{(1 << fmt.ubits) - 1:x}{u}", no_bits=f"0x0{u}", three_bits=f"0x3{u}",
        clamp_bits=bits_of(c['tanh_clamp']), tiny_bits=bits_of(2.0 ** -((fmt.mant + 1) // 2 + 1)),
        split_bits=bits_of(c['tanh_split']), one=lit(1.0), zero=lit(0.0), half=lit(0.5), two=lit(2.0),
        row_horner=row_horner(c["tanh_table"]["terms"]) if c["tanh_table"] else "")


def uses_vector_select(precision, functions=FUNCTIONS):
    """Whether code with these portable functions reads IWP_VECTOR_SELECT (tanh's rational form;
    a controller's padded loops need a function that vectorises, so the same)."""
    return any(vectorises(f, precision) for f in functions)


def render_guard(vector_select=True):
    """The preprocessor guard refusing fast-math builds (for a header); with vector_select also
    the IWP_VECTOR_SELECT default (only where something reads it: MISRA 2.5)."""
    return _environment().get_template("fp_guard.h.j2").render(vector_select=vector_select)


def main(argv=None):
    """`python -m codegen.portable_math --prefix P --precision f32 --out file.h`: a standalone
    header with the guard and the functions (for the PIL shim and `make mathcheck`)."""
    import argparse

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--prefix", required=True)
    parser.add_argument("--precision", choices=sorted(FORMATS), required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    guard = f"{args.prefix.upper()}_H"
    text = (f"/* Generated by codegen/portable_math.py; do not edit. */\n#ifndef {guard}\n#define {guard}\n"
            f"{render_guard(uses_vector_select(args.precision))}\n#include <stdbool.h>\n#include <stdint.h>\n\n"
            f"{render(args.prefix, args.precision)}\n#endif /* {guard} */\n")
    with open(args.out, "w", encoding="utf-8") as handle:
        handle.write(text)


if __name__ == "__main__":
    main()
