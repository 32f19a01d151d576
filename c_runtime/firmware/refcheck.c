/* The reference (69) of _step_counts from the NCO phase against its exact value: for N random
 * phases n (and n = 0, +-2^29, 2^31), qd = a sin(phi) + b, qd' = a omega cos(phi) and
 * qd'' = -a omega^2 sin(phi) at phi = 2 pi n / 2^32 from the generated code (phase_sincos and
 * reference_phase_eq69 of iwp_pid_<p>.c, included: they are static), against long double (64-bit
 * significand: exact to far below one ulp of either precision; the quadrant by exact identities) with the controller's own a, b
 * and realised omega taken as exact. Error in ulp of the result's binade.
 *   refcheck N SEED   prints: <p> <output> max_ulp <value> max_abs <value>  (p = f32, f64) */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "iwp_pid_f32.c"
#include "iwp_pid_f64.c"

#include "splitmix64.h"

static long double ulp_of(long double ref, int bits)
{
  int e;
  (void)frexpl(ref, &e);
  return ldexpl(1.0L, e - bits);
}

static void track(long double y, long double ref, int bits, long double *max_ulp, long double *max_abs)
{
  long double d = fabsl(y - ref);
  long double u = (ref == 0.0L) ? ((y == 0.0L) ? 0.0L : INFINITY) : d / ulp_of(ref, bits);
  if (u > *max_ulp) *max_ulp = u;
  if (d > *max_abs) *max_abs = d;
}

int main(int argc, char **argv)
{
  static const char *names[3] = {"qd", "qd'", "qd''"};
  iwp_pid_f32_params p32;
  iwp_pid_f32_state s32;
  iwp_pid_f64_params p64;
  iwp_pid_f64_state s64;
  long double mu[2][3] = {{0}}, ma[2][3] = {{0}};
  unsigned long long n_total, k;
  int i;
  if (argc < 3) { fprintf(stderr, "usage: refcheck N SEED\n"); return 2; }
  n_total = strtoull(argv[1], NULL, 10);
  rng_state = strtoull(argv[2], NULL, 10);
  iwp_pid_f32_default_params(&p32);
  iwp_pid_f64_default_params(&p64);
  if (iwp_pid_f32_init(&s32, &p32) != 0u || iwp_pid_f64_init(&s64, &p64) != 0u) return 3;
  for (k = 0; k < n_total + 4u; ++k) {
    static const uint32_t edges[4] = {0u, 0x20000000u, 0xe0000000u, 0x80000000u};
    uint32_t n = (k < 4u) ? edges[k] : (uint32_t)(next_random() >> 32);
    /* exact identities: phi = q pi/2 + r pi/2^31, the remainder's sin and cos in long double */
    uint32_t q = (n + 0x20000000u) >> 30;
    int32_t r = (int32_t)((n + 0x20000000u) & 0x3fffffffu) - 0x20000000;
    long double x = ldexpl(3.14159265358979323846264338327950288L, -31) * (long double)r;
    long double sr = sinl(x), cr = cosl(x);
    long double sn = (q == 0u) ? sr : (q == 1u) ? cr : (q == 2u) ? -sr : -cr;
    long double cs = (q == 0u) ? cr : (q == 1u) ? -sr : (q == 2u) ? -cr : sr;
    float f_s, f_c, r32[3];
    double d_s, d_c, r64[3];
    long double a, b, w, exact[3];
    iwp_pid_f32_phase_sincos(n, &f_s, &f_c);
    iwp_pid_f32_reference_phase_eq69(f_s, f_c, s32.ref_frequency_nco, &s32.params, r32);
    iwp_pid_f64_phase_sincos(n, &d_s, &d_c);
    iwp_pid_f64_reference_phase_eq69(d_s, d_c, s64.ref_frequency_nco, &s64.params, r64);
    a = s32.params.ref_amplitude; b = s32.params.ref_offset; w = s32.ref_frequency_nco;
    exact[0] = a * sn + b; exact[1] = a * w * cs; exact[2] = -a * w * w * sn;
    for (i = 0; i < 3; ++i) track(r32[i], exact[i], 24, &mu[0][i], &ma[0][i]);
    a = s64.params.ref_amplitude; b = s64.params.ref_offset; w = s64.ref_frequency_nco;
    exact[0] = a * sn + b; exact[1] = a * w * cs; exact[2] = -a * w * w * sn;
    for (i = 0; i < 3; ++i) track(r64[i], exact[i], 53, &mu[1][i], &ma[1][i]);
  }
  for (i = 0; i < 6; ++i) {
    printf("%s %s max_ulp %.4Lf max_abs %.3Le\n", i < 3 ? "f32" : "f64", names[i % 3], mu[i / 3][i % 3],
           ma[i / 3][i % 3]);
  }
  return 0;
}
