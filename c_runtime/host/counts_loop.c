/* Closed loop through the counter and tick API (_step_counts), for the evidence tests and the
 * 24-hour bench: the generated plant in double (RK4, ZOH) feeds ideal incremental encoders whose
 * counters start at chosen values and wrap at 2^counter_bits; the controller (selected with
 * -DIWP_CONTROLLER=rac -DIWP_PRECISION_TAG=f32 -DIWP_FAULT_MASK=<the spec's fault_mask>u -include
 * iwp_rac_f32.h) gets the raw counts and a
 * period counter starting at tick0. Hand-written host harness, not firmware.
 *
 * counts_loop STEPS TICK0 PENDULUM0 WHEEL0 BITS THETA1..THETA5 GRAVITY Q1 Q2 DQ1 DQ2 [OUT|-] [float|counts]
 *   [C1 C2]
 *   C1 C2: the plant's Coulomb levels (V, pendulum then wheel; derive/friction.py), 0 0 if absent
 *   (after the OUT and the float/counts word, which are then needed).
 *   float: the same loop through the float _step(q1, q2, t) instead (the angles of the same counts,
 *   t = k T formed in double), to tell the counter API's long-run behaviour from the loop's own.
 *   OUT: every period's status and output struct, raw bytes (the bit-identity tests compare them);
 *   "-": no record; always prints the e1 = qd - q1 RMS of the first minute, of every hour and of
 *   the last minute, and the last minute's mean wheel speed (one line each). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "controller_select.h"
#include "plant_loop.h"

#define SUBSTEPS 4

int main(int argc, char **argv)
{
  IWP_PARAMS params;
  IWP_STATE state;
  IWP_OUTPUT out;
  double theta[5], g, x[4], coulomb[2] = {0.0, 0.0}, period, sum = 0.0, hour = 0.0;
  long steps, k, per_minute, per_hour, faults = 0;
  uint32_t tick0, status;
  int64_t p0, w0;
  unsigned bits;
  FILE *log = NULL;
  int i;
  int use_float = argc > 17 && strcmp(argv[17], "float") == 0;
  if (argc < 16) {
    fprintf(stderr, "usage: %s STEPS TICK0 PENDULUM0 WHEEL0 BITS THETA1..5 GRAVITY Q1 Q2 DQ1 DQ2 [OUT|-]\n", argv[0]);
    return 2;
  }
  steps = atol(argv[1]);
  tick0 = (uint32_t)strtoul(argv[2], NULL, 10);
  p0 = strtoll(argv[3], NULL, 10);
  w0 = strtoll(argv[4], NULL, 10);
  bits = (unsigned)atoi(argv[5]);
  for (i = 0; i < 5; ++i) theta[i] = atof(argv[6 + i]);
  g = atof(argv[11]);
  for (i = 0; i < 4; ++i) x[i] = atof(argv[12 + i]);
  if (argc > 19) {
    coulomb[0] = atof(argv[18]);
    coulomb[1] = atof(argv[19]);
  }
  if (argc > 16 && strcmp(argv[16], "-") != 0 && (log = fopen(argv[16], "wb")) == NULL) {
    fprintf(stderr, "counts_loop: cannot write %s\n", argv[16]);
    return 2;
  }
  IWP_DEFAULT_PARAMS(&params);
  params.counter_bits = bits;
  /* the pendulum counter reads p0 + 0 upright (q1 = 0) */
  params.pendulum_zero_count = counter(0.0, (double)params.pendulum_counts_per_rev, p0, bits);
  if (IWP_INIT(&state, &params) != 0u) {
    fprintf(stderr, "counts_loop: init refused the parameters\n");
    return 3;
  }
  period = (double)params.period;
  per_minute = (long)(60.0 / period + 0.5);
  per_hour = 60 * per_minute;
  for (k = 0; k < steps; ++k) {
    int32_t pc = counter(x[0], (double)params.pendulum_counts_per_rev, p0, bits);
    int32_t wc = counter(x[1], (double)params.wheel_counts_per_rev, w0, bits);
    double e1;
    memset(&out, 0, sizeof out);
    if (use_float) {
      double c1 = floor(x[0] * (double)params.pendulum_counts_per_rev / TWO_PI);
      double c2 = floor(x[1] * (double)params.wheel_counts_per_rev / TWO_PI);
      status = IWP_STEP(&state, (IWP_REAL)(c1 * TWO_PI / (double)params.pendulum_counts_per_rev),
                        (IWP_REAL)(c2 * TWO_PI / (double)params.wheel_counts_per_rev), (IWP_REAL)((double)k * period),
                        &out);
    } else {
      status = IWP_STEP_COUNTS(&state, pc, wc, tick0 + (uint32_t)k, &out);
    }
    if (log != NULL && (fwrite(&status, sizeof status, 1, log) != 1 || fwrite(&out, sizeof out, 1, log) != 1)) {
      fprintf(stderr, "counts_loop: short write\n");
      return 4;
    }
    if ((status & IWP_FAULT_MASK) != 0u) ++faults;
    /* e1 = qd - q1 against the true angle, q1 taken within a turn of qd */
    e1 = (double)out.x[3] - x[0];
    e1 -= TWO_PI * floor(e1 / TWO_PI + 0.5);
    sum += e1 * e1;
    hour += e1 * e1;
    if (k + 1 == per_minute) printf("first_minute_rms %.9g\n", sqrt(sum / (double)per_minute));
    if ((k + 1) % per_hour == 0) {
      printf("hour %ld rms %.9g\n", (k + 1) / per_hour, sqrt(hour / (double)per_hour));
      hour = 0.0;
    }
    if (k >= steps - per_minute) {
      static double last = 0.0, wheel = 0.0;
      last += e1 * e1;
      wheel += x[3];
      if (k == steps - 1) {
        printf("last_minute_rms %.9g\n", sqrt(last / (double)per_minute));
        printf("last_minute_wheel_speed %.6g\n", wheel / (double)per_minute);
      }
    }
    for (i = 0; i < SUBSTEPS; ++i) rk4(theta, g, coulomb, x, (double)out.tau, period / SUBSTEPS);
  }
  printf("faults %ld\n", faults);
  printf("final_wheel_speed %.6g\n", x[3]);
  if (log != NULL) fclose(log);
  return 0;
}
