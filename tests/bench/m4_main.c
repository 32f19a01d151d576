/* The M4 cost harness of tests/bench/m4.py: 8 calls of the float _step at t = k T from 0, then 8 of
 * _step_counts from tick 0 and counters at 0, then 8 from one day of ticks (8.64e7) with the
 * counters where a day of the wheel's spin leaves them (they wrap). Each call goes through a
 * noinline wrapper, so the instructions of one call are those from the step function's entry to
 * the return into its wrapper (counted outside, from QEMU's per-instruction trace). */
#include <stdint.h>

#include "controller_select.h"
#include "semihost.h"

#define STEPS 8
#define DAY_TICKS 86400000u

volatile uint32_t iwp_m4_sink;

__attribute__((noinline)) void iwp_m4_step(IWP_STATE *s, IWP_REAL q1, IWP_REAL q2, IWP_REAL t, IWP_OUTPUT *out);
__attribute__((noinline)) void iwp_m4_step(IWP_STATE *s, IWP_REAL q1, IWP_REAL q2, IWP_REAL t, IWP_OUTPUT *out)
{
  iwp_m4_sink = IWP_STEP(s, q1, q2, t, out);
}

__attribute__((noinline)) void iwp_m4_counts(IWP_STATE *s, int32_t c1, int32_t c2, uint32_t tick, IWP_OUTPUT *out);
__attribute__((noinline)) void iwp_m4_counts(IWP_STATE *s, int32_t c1, int32_t c2, uint32_t tick, IWP_OUTPUT *out)
{
  iwp_m4_sink = IWP_STEP_COUNTS(s, c1, c2, tick, out);
}

int main(void)
{
  IWP_PARAMS params;
  IWP_STATE state;
  IWP_OUTPUT out;
  int k;
  IWP_DEFAULT_PARAMS(&params);
  (void)IWP_INIT(&state, &params);
  /* a pendulum near its offset pi, a wheel spinning at 50 rad/s: encoder-sized steps */
  for (k = 0; k < STEPS; ++k) {
    iwp_m4_step(&state, (IWP_REAL)3.1400 + (IWP_REAL)0.0016 * (IWP_REAL)k, (IWP_REAL)0.05 * (IWP_REAL)k,
                (IWP_REAL)k * (IWP_REAL)0.001, &out);
  }
  (void)IWP_INIT(&state, &params);
  for (k = 0; k < STEPS; ++k) {
    iwp_m4_counts(&state, 1999 + k, 16 * k, (uint32_t)k, &out);
  }
  (void)IWP_INIT(&state, &params);
  for (k = 0; k < STEPS; ++k) {
    /* 16 wheel counts per tick for a day: 1.3824e9 counts, past INT32_MAX in 32-bit counters */
    uint32_t wheel = 16u * (DAY_TICKS + (uint32_t)k);
    iwp_m4_counts(&state, 1999 + k, (int32_t)(wheel & 0x7fffffffu), DAY_TICKS + (uint32_t)k, &out);
  }
  iwp_io_print("done\n");
  return 0;
}
