/* Cost harness for the target. The instructions of each call are counted outside, from QEMU's
 * per-instruction trace (c_runtime/firmware/firmware.py): from the entry of the step function to the
 * return into its wrapper (iwp_bench_step_counts, iwp_bench_step). In this order:
 *   1. _step_counts, STEPS periods from tick 0 with both counters at 0 (power-up, the pendulum
 *      hanging: pendulum_zero_count is half a revolution, so count 0 reads q1 = pi);
 *   2. _step_counts fast-forwarded through one day of the same loop in strides of STRIDE ticks (a
 *      missed-period step, which the API handles: FORWARD calls), WARM periods one tick apart, then
 *      STEPS periods from tick DAY_TICKS. The NCO phase wraps exactly, so it stands where a day of
 *      single ticks leaves it, and so do the tick and the counters (the wheel's has wrapped);
 *   3. the float _step, STEPS periods at t = k T from 0, then, after a fresh init, from
 *      IWP_BENCH_T_LATE (one day, or one day wrapped modulo the reference's period).
 * The motion: the pendulum one count per period within 8 counts of hanging, the wheel 64 counts
 * per period (201 rad/s at 2000 counts per revolution, the model-based loop's speed); the float
 * run the same angles. Prints the call counts, the faults of the counted periods (none expected:
 * a faulted step is not the cost of a step) and the deepest stack use seen (the stack below main
 * is painted first, up to paint_top_bytes below main's marker: a smaller use shows as that). */
#include <stdint.h>

#include "controller_select.h"
#include "semihost.h"

#ifndef IWP_BENCH_T_LATE
#define IWP_BENCH_T_LATE 86400.0f
#endif
#ifndef IWP_FAULT_MASK
#error "pass -DIWP_FAULT_MASK=IWP_<C>_<P>_FAULT_MASK"
#endif
#define STEPS 8u
#define WARM 8u
#define DAY_TICKS 86400000u
#define STRIDE 1000000u /* 1000 s: within the FAULT_TICK bound of the default parameters */
#define FORWARD ((DAY_TICKS - WARM) / STRIDE)
#define WHEEL_COUNTS_PER_TICK 64u
#define PAINT_WORDS 2048u
#define PAINT 0xC5C5C5C5u

volatile uint32_t iwp_bench_sink;

__attribute__((noinline)) uint32_t iwp_bench_step(IWP_STATE *s, IWP_REAL q1, IWP_REAL q2, IWP_REAL t,
                                                  IWP_OUTPUT *out);
__attribute__((noinline)) uint32_t iwp_bench_step(IWP_STATE *s, IWP_REAL q1, IWP_REAL q2, IWP_REAL t,
                                                  IWP_OUTPUT *out)
{
  uint32_t status = IWP_STEP(s, q1, q2, t, out);
  iwp_bench_sink = status;
  return status;
}

__attribute__((noinline)) uint32_t iwp_bench_step_counts(IWP_STATE *s, uint32_t tick, IWP_OUTPUT *out);
__attribute__((noinline)) uint32_t iwp_bench_step_counts(IWP_STATE *s, uint32_t tick, IWP_OUTPUT *out)
{
  /* the counters as the hardware holds them: modulo 2^32, read as two's complement */
  uint32_t pendulum = tick & 7u;
  uint32_t wheel = tick * WHEEL_COUNTS_PER_TICK;
  uint32_t status = IWP_STEP_COUNTS(s, (int32_t)pendulum, (int32_t)wheel, tick, out);
  iwp_bench_sink = status;
  return status;
}

__attribute__((noinline)) static void paint(uint32_t *bottom)
{
  uint32_t i;
  for (i = 0u; i < PAINT_WORDS; ++i) {
    bottom[i] = PAINT;
  }
}

static void print_unsigned(const char *label, uint32_t v)
{
  char text[48];
  char digits[12];
  int n = 0;
  int k = 0;
  while (label[k] != '\0') {
    text[k] = label[k];
    ++k;
  }
  do {
    digits[n++] = (char)('0' + (int)(v % 10u));
    v /= 10u;
  } while (v != 0u);
  while (n > 0) {
    text[k++] = digits[--n];
  }
  text[k++] = '\n';
  text[k] = '\0';
  iwp_io_print(text);
}

static uint32_t run_counts(IWP_STATE *state, uint32_t tick0)
{
  IWP_OUTPUT out;
  uint32_t faults = 0u;
  uint32_t k;
  for (k = 0u; k < STEPS; ++k) {
    faults |= iwp_bench_step_counts(state, tick0 + k, &out) & IWP_FAULT_MASK;
  }
  return faults;
}

static uint32_t run_float(IWP_STATE *state, IWP_REAL t0)
{
  IWP_OUTPUT out;
  uint32_t faults = 0u;
  uint32_t k;
  /* the angles of run_counts: 2 pi / 4000 per pendulum count, 64 x 2 pi / 2000 per wheel period */
  for (k = 0u; k < STEPS; ++k) {
    IWP_REAL kt = (IWP_REAL)k * (IWP_REAL)0.001;
    faults |= iwp_bench_step(state, (IWP_REAL)3.14159265 + (IWP_REAL)0.00157079633 * (IWP_REAL)k,
                             (IWP_REAL)0.201061930 * (IWP_REAL)k, t0 + kt, &out) & IWP_FAULT_MASK;
  }
  return faults;
}

int main(void)
{
  IWP_PARAMS params;
  IWP_STATE state;
  IWP_OUTPUT out;
  uint32_t marker;
  /* the painted words end 256 B below main's marker (an address computation, not an array index) */
  uint32_t *bottom = (uint32_t *)((uintptr_t)&marker - (PAINT_WORDS + 64u) * 4u);
  uint32_t faults_counts;
  uint32_t faults_step;
  uint32_t forward_faults = 0u;
  uint32_t calls = 0u;
  uint32_t i;
  paint(bottom);
  IWP_DEFAULT_PARAMS(&params);
  params.pendulum_zero_count = -(int32_t)(params.pendulum_counts_per_rev / 2u);
  if (IWP_INIT(&state, &params) != 0u) {
    iwp_io_print("bench: init refused the parameters\n");
    return 3;
  }
  faults_counts = run_counts(&state, 0u);
  for (i = 1u; i <= FORWARD; ++i) {
    forward_faults |= iwp_bench_step_counts(&state, i * STRIDE, &out) & IWP_FAULT_MASK;
    ++calls;
  }
  for (i = WARM; i > 0u; --i) {
    forward_faults |= iwp_bench_step_counts(&state, DAY_TICKS - i, &out) & IWP_FAULT_MASK;
    ++calls;
  }
  faults_counts |= run_counts(&state, DAY_TICKS);
  (void)IWP_INIT(&state, &params);
  faults_step = run_float(&state, (IWP_REAL)0);
  (void)IWP_INIT(&state, &params);
  faults_step |= run_float(&state, (IWP_REAL)IWP_BENCH_T_LATE);
  for (i = 0u; i < PAINT_WORDS && bottom[i] == PAINT; ++i) {
  }
  print_unsigned("steps ", STEPS);
  print_unsigned("forward_calls ", calls);
  print_unsigned("forward_faults ", forward_faults);
  print_unsigned("faults_counts ", faults_counts);
  print_unsigned("faults_step ", faults_step);
  print_unsigned("stack_bytes_below_main ", (uint32_t)((uintptr_t)&marker - (uintptr_t)&bottom[i]));
  /* the unpainted top: a use that stays in it shows as this figure */
  print_unsigned("paint_top_bytes ", (uint32_t)((uintptr_t)&marker - (uintptr_t)&bottom[PAINT_WORDS]));
  return 0;
}
