/* Cost harness for the target: steps the controller through closed-loop-like inputs, first at
 * t = k T from 0, then from IWP_BENCH_T_LATE (one day, or one day wrapped modulo the reference's
 * period). The instructions of each call are counted outside, from QEMU's per-instruction trace
 * (tests/firmware/firmware.py): from the entry of the step function to the return into
 * iwp_bench_step. Prints the deepest stack use seen (the stack below main is painted first). */
#include <stdint.h>

#include "controller_select.h"
#include "semihost.h"

#ifndef IWP_BENCH_T_LATE
#define IWP_BENCH_T_LATE 86400.0f
#endif
#define STEPS 8
#define PAINT_WORDS 2048u
#define PAINT 0xC5C5C5C5u

volatile uint32_t iwp_bench_sink;

__attribute__((noinline)) void iwp_bench_step(IWP_STATE *s, IWP_REAL q1, IWP_REAL q2, IWP_REAL t, IWP_OUTPUT *out);
__attribute__((noinline)) void iwp_bench_step(IWP_STATE *s, IWP_REAL q1, IWP_REAL q2, IWP_REAL t, IWP_OUTPUT *out)
{
  iwp_bench_sink = IWP_STEP(s, q1, q2, t, out);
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

static void run(IWP_STATE *state, IWP_REAL t0)
{
  IWP_OUTPUT out;
  int k;
  /* a pendulum near its offset pi, a wheel spinning at 50 rad/s: encoder-sized steps */
  for (k = 0; k < STEPS; ++k) {
    IWP_REAL kt = (IWP_REAL)k * (IWP_REAL)0.001;
    iwp_bench_step(state, (IWP_REAL)3.1400 + (IWP_REAL)0.0016 * (IWP_REAL)k, (IWP_REAL)0.05 * (IWP_REAL)k,
                   t0 + kt, &out);
  }
}

int main(void)
{
  IWP_PARAMS params;
  IWP_STATE state;
  uint32_t marker;
  /* the painted words end 256 B below main's marker (an address computation, not an array index) */
  uint32_t *bottom = (uint32_t *)((uintptr_t)&marker - (PAINT_WORDS + 64u) * 4u);
  uint32_t i;
  paint(bottom);
  IWP_DEFAULT_PARAMS(&params);
  (void)IWP_INIT(&state, &params);
  run(&state, (IWP_REAL)0);
  (void)IWP_INIT(&state, &params);
  run(&state, (IWP_REAL)IWP_BENCH_T_LATE);
  for (i = 0u; i < PAINT_WORDS && bottom[i] == PAINT; ++i) {
  }
  print_unsigned("stack_bytes_below_main ", (uint32_t)((uintptr_t)&marker - (uintptr_t)&bottom[i]));
  return 0;
}
