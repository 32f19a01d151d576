/* Accuracy of the portable math (codegen/portable_math.py) against a correctly rounded reference.
 *   mathcheck f32 FUNC exhaustive LO HI       every float in [LO, HI], reference: glibc in double
 *   mathcheck f32 FUNC sample N SEED LO HI    N random floats in [LO, HI] (uniform in value and in bits)
 *   mathcheck f64 FUNC sample N SEED LO HI    N random doubles, reference: MPFR at 160 bits
 *   mathcheck f32|f64 phase_sin|phase_cos exhaustive|sample N SEED
 *                                             the NCO phase's sin/cos at 2 pi n / 2^32: every n in
 *                                             [-2^29, 3 2^29) (two quadrants, so both kernels: the
 *                                             other two are their exact negations), or N
 *                                             random uint32 n; reference: f32 glibc in double, f64 MPFR
 * Prints: max_ulp <value> at <argument (hex)> count <n> nonfinite <n>
 * Error in ulp = |y - ref| / ulp(ref), ulp of the result's binade in the tested format. */
#include <math.h>
#include <mpfr.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pm_f32.h"
#include "pm_f64.h"

typedef float (*f32_fn)(float);
typedef double (*f64_fn)(double);
typedef int (*mpfr_fn)(mpfr_t, const mpfr_t, mpfr_rnd_t);

static const struct { const char *name; f32_fn f32; double (*ref32)(double); f64_fn f64; mpfr_fn ref64; } FUNCS[] = {
  {"sin", iwp_pm_f32_sin, sin, iwp_pm_f64_sin, mpfr_sin},
  {"cos", iwp_pm_f32_cos, cos, iwp_pm_f64_cos, mpfr_cos},
  {"tanh", iwp_pm_f32_tanh, tanh, iwp_pm_f64_tanh, mpfr_tanh},
  {"exp", iwp_pm_f32_exp, exp, iwp_pm_f64_exp, mpfr_exp},
};

#include "splitmix64.h"

static double ulp_error_f32(float y, double ref)
{
  int e;
  double ulp;
  if (isnan(y) || isinf(y) != isinf(ref)) return INFINITY;
  if (isinf(ref)) return (y == (float)ref) ? 0.0 : INFINITY;
  (void)frexp(ref, &e);
  if (e - 24 < -149) e = -149 + 24;
  ulp = ldexp(1.0, e - 24);
  return fabs((double)y - ref) / ulp;
}

static double ulp_error_f64(double y, double x, mpfr_fn ref_fn, mpfr_t ref, mpfr_t diff, mpfr_t arg)
{
  long e;
  if (isnan(y)) return INFINITY;
  mpfr_set_d(arg, x, MPFR_RNDN);
  ref_fn(ref, arg, MPFR_RNDN);
  if (mpfr_zero_p(ref)) return (y == 0.0) ? 0.0 : INFINITY;
  e = mpfr_get_exp(ref); /* ref = m 2^e, m in [0.5, 1) */
  if (e - 53 < -1074) e = -1074 + 53;
  mpfr_set_d(diff, y, MPFR_RNDN);
  mpfr_sub(diff, diff, ref, MPFR_RNDN);
  mpfr_mul_2si(diff, diff, 53 - e, MPFR_RNDN);
  return fabs(mpfr_get_d(diff, MPFR_RNDN));
}

static float float_in(uint64_t r, float lo, float hi)
{
  if (r & 1u) { /* uniform in value */
    return lo + (hi - lo) * (float)((double)(r >> 11) * 0x1.0p-53);
  }
  for (;;) { /* uniform in bits (every binade equally likely), within [lo, hi] */
    uint32_t b = (uint32_t)(r >> 32);
    float v;
    memcpy(&v, &b, sizeof v);
    if (v >= lo && v <= hi) return v;
    r = next_random();
  }
}

static double double_in(uint64_t r, double lo, double hi)
{
  if (r & 1u) return lo + (hi - lo) * ((double)(r >> 11) * 0x1.0p-53);
  for (;;) {
    double v;
    memcpy(&v, &r, sizeof v);
    if (v >= lo && v <= hi) return v;
    r = next_random();
  }
}

/* the error of the portable sin or cos of the NCO phase n (2 pi n / 2^32) against MPFR */
static double phase_error(int is_f64, int is_cos, uint32_t n, mpfr_t ref, mpfr_t diff, mpfr_t arg)
{
  double y;
  long e;
  if (is_f64) {
    double s, c;
    iwp_pm_f64_phase_sincos(n, &s, &c);
    y = is_cos ? c : s;
  } else {
    /* f32 against glibc in double (the angle pi r / 2^31 of the remainder r exact to 2^-53, the
     * quadrant q by exact identities, so sin pi = 0 exactly): every n in seconds */
    float s, c;
    uint32_t q = (n + 0x20000000u) >> 30;
    double x = ldexp(3.141592653589793, -31) * (double)((int32_t)((n + 0x20000000u) & 0x3fffffffu) - 0x20000000);
    double sr = sin(x), cr = cos(x);
    double sn = (q == 0u) ? sr : (q == 1u) ? cr : (q == 2u) ? -sr : -cr;
    double cs = (q == 0u) ? cr : (q == 1u) ? -sr : (q == 2u) ? -cr : sr;
    iwp_pm_f32_phase_sincos(n, &s, &c);
    return ulp_error_f32(is_cos ? c : s, is_cos ? cs : sn);
  }
  {
    /* the remainder's angle at 160 bits and the quadrant by exact identities (sin pi = 0) */
    uint32_t q = (n + 0x20000000u) >> 30;
    int use_cos = is_cos ? ((q & 1u) == 0u) : ((q & 1u) != 0u);
    int negate = is_cos ? (((q + 1u) & 2u) != 0u) : ((q & 2u) != 0u);
    mpfr_const_pi(arg, MPFR_RNDN);
    mpfr_mul_si(arg, arg, (long)((int32_t)((n + 0x20000000u) & 0x3fffffffu) - 0x20000000), MPFR_RNDN);
    mpfr_div_2ui(arg, arg, 31, MPFR_RNDN);
    if (use_cos) mpfr_cos(ref, arg, MPFR_RNDN); else mpfr_sin(ref, arg, MPFR_RNDN);
    if (negate) mpfr_neg(ref, ref, MPFR_RNDN);
  }
  if (isnan(y)) return INFINITY;
  if (mpfr_zero_p(ref)) return (y == 0.0) ? 0.0 : INFINITY;
  e = mpfr_get_exp(ref);
  mpfr_set_d(diff, y, MPFR_RNDN);
  mpfr_sub(diff, diff, ref, MPFR_RNDN);
  mpfr_mul_2si(diff, diff, 53 - e, MPFR_RNDN);
  return fabs(mpfr_get_d(diff, MPFR_RNDN));
}

static int phase_main(int argc, char **argv)
{
  int is_f64 = strcmp(argv[1], "f64") == 0, is_cos = strcmp(argv[2], "phase_cos") == 0;
  double max_err = 0.0, err;
  uint32_t worst = 0u, n;
  unsigned long long count = 0, nonfinite = 0, k, total;
  mpfr_t ref, diff, arg;
  mpfr_inits2(160, ref, diff, arg, (mpfr_ptr)0);
  if (strcmp(argv[3], "exhaustive") == 0) {
    total = 1ull << 31;
  } else if (argc >= 6) {
    total = strtoull(argv[4], NULL, 10);
    rng_state = strtoull(argv[5], NULL, 10);
  } else {
    fprintf(stderr, "mathcheck: bad phase mode\n");
    return 2;
  }
  for (k = 0; k < total; ++k) {
    n = (strcmp(argv[3], "exhaustive") == 0) ? (uint32_t)(k - (1ull << 29)) : (uint32_t)(next_random() >> 32);
    err = phase_error(is_f64, is_cos, n, ref, diff, arg);
    if (isinf(err)) ++nonfinite;
    if (err > max_err) { max_err = err; worst = n; }
    ++count;
  }
  mpfr_clears(ref, diff, arg, (mpfr_ptr)0);
  printf("max_ulp %.4f at 0x%08x count %llu nonfinite %llu\n", max_err, (unsigned)worst, count, nonfinite);
  return 0;
}

int main(int argc, char **argv)
{
  const char *fmt, *name, *mode;
  int fi = -1;
  double max_err = 0.0, worst = 0.0;
  unsigned long long count = 0, nonfinite = 0;
  size_t i;
  if (argc >= 4 && strncmp(argv[2], "phase_", 6) == 0) return phase_main(argc, argv);
  if (argc < 6) { fprintf(stderr, "usage: see the comment in mathcheck.c\n"); return 2; }
  fmt = argv[1]; name = argv[2]; mode = argv[3];
  for (i = 0; i < sizeof FUNCS / sizeof FUNCS[0]; ++i) if (strcmp(FUNCS[i].name, name) == 0) fi = (int)i;
  if (fi < 0) { fprintf(stderr, "mathcheck: unknown function %s\n", name); return 2; }
  if (strcmp(fmt, "f32") == 0 && strcmp(mode, "exhaustive") == 0) {
    float lo = strtof(argv[4], NULL), hi = strtof(argv[5], NULL);
    uint32_t b;
    /* every float in [lo, hi]: walk the bit patterns of each sign */
    for (b = 0; ; ++b) {
      float x, y;
      double err;
      memcpy(&x, &b, sizeof x);
      if (isnan(x)) break;
      if (x > hi) break;
      if (x >= lo) {
        y = FUNCS[fi].f32(x);
        err = ulp_error_f32(y, FUNCS[fi].ref32((double)x));
        if (isinf(err)) ++nonfinite;
        if (err > max_err) { max_err = err; worst = x; }
        ++count;
      }
    }
    for (b = 0x80000001u; ; ++b) {
      float x, y;
      double err;
      memcpy(&x, &b, sizeof x);
      if (isnan(x) || x < lo) break;
      if (x <= hi) {
        y = FUNCS[fi].f32(x);
        err = ulp_error_f32(y, FUNCS[fi].ref32((double)x));
        if (isinf(err)) ++nonfinite;
        if (err > max_err) { max_err = err; worst = x; }
        ++count;
      }
    }
  } else if (strcmp(mode, "sample") == 0 && argc >= 8) {
    unsigned long long n = strtoull(argv[4], NULL, 10), k;
    rng_state = strtoull(argv[5], NULL, 10);
    if (strcmp(fmt, "f32") == 0) {
      float lo = strtof(argv[6], NULL), hi = strtof(argv[7], NULL);
      for (k = 0; k < n; ++k) {
        float x = float_in(next_random(), lo, hi);
        double err = ulp_error_f32(FUNCS[fi].f32(x), FUNCS[fi].ref32((double)x));
        if (isinf(err)) ++nonfinite;
        if (err > max_err) { max_err = err; worst = x; }
        ++count;
      }
    } else {
      double lo = strtod(argv[6], NULL), hi = strtod(argv[7], NULL);
      mpfr_t ref, diff, arg;
      mpfr_inits2(160, ref, diff, arg, (mpfr_ptr)0);
      for (k = 0; k < n; ++k) {
        double x = double_in(next_random(), lo, hi);
        double err = ulp_error_f64(FUNCS[fi].f64(x), x, FUNCS[fi].ref64, ref, diff, arg);
        if (isinf(err)) ++nonfinite;
        if (err > max_err) { max_err = err; worst = x; }
        ++count;
      }
      mpfr_clears(ref, diff, arg, (mpfr_ptr)0);
    }
  } else {
    fprintf(stderr, "mathcheck: bad mode %s\n", mode);
    return 2;
  }
  printf("max_ulp %.4f at %a count %llu nonfinite %llu\n", max_err, worst, count, nonfinite);
  return 0;
}
