/* Replays a recorded closed loop through a generated step and its hand-written yardstick.
 *
 *   replay check C P FILE   both implementations side by side on the same inputs: prints
 *                           n, status mismatches, max |tau| differences, max adaptive difference
 *                           (relative to max |estimate|), and max |tau_generated - tau_recorded|
 *   replay run IMPL C P FILE  only IMPL (gen or hand) over FILE's inputs, for callgrind
 *                           (--toggle-collect=iwp_C_P_step or hw_C_P_step)
 * C: pid, model_based, rac, nnc; P: f32, f64. FILE: n rows of 4 doubles (native byte order):
 * t_k, the encoder angles q1m, q2m given to the controller at t_k, and the recorded applied tau.
 * Both start from _init with the generated default parameters (the config's values). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hand_written.h"

static double *read_rows(const char *path, long *n)
{
  FILE *f = fopen(path, "rb");
  double *rows;
  long size;
  if (f == NULL) {
    fprintf(stderr, "replay: cannot open %s\n", path);
    exit(2);
  }
  fseek(f, 0, SEEK_END);
  size = ftell(f);
  fseek(f, 0, SEEK_SET);
  if (size <= 0 || size % (long)(4 * sizeof(double)) != 0) {
    fprintf(stderr, "replay: %s: expected rows of 4 doubles, got %ld bytes\n", path, size);
    exit(2);
  }
  *n = size / (long)(4 * sizeof(double));
  rows = malloc((size_t)size);
  if (rows == NULL || fread(rows, 1, (size_t)size, f) != (size_t)size) {
    fprintf(stderr, "replay: cannot read %s\n", path);
    exit(2);
  }
  fclose(f);
  return rows;
}

static double max_abs(double a, double b) { return fabs(a) > b ? fabs(a) : b; }

#define REPLAY(C, P, R)                                                                        \
  static int check_##C##_##P(const double *rows, long n)                                      \
  {                                                                                            \
    iwp_##C##_##P##_params p;                                                                  \
    iwp_##C##_##P##_state sg, sh;                                                              \
    iwp_##C##_##P##_output og, oh;                                                             \
    R ag[IWP_NNC_F64_NUM_ADAPTIVE + 1], ah[IWP_NNC_F64_NUM_ADAPTIVE + 1];                      \
    long k, mismatches = 0, faults = 0;                                                        \
    int i;                                                                                     \
    double d_tau = 0.0, d_unsat = 0.0, d_adapt = 0.0, scale = 0.0, d_rec = 0.0;                \
    iwp_##C##_##P##_default_params(&p);                                                        \
    if (iwp_##C##_##P##_init(&sg, &p) != 0u || iwp_##C##_##P##_init(&sh, &p) != 0u) {          \
      fprintf(stderr, "replay: init failed\n");                                                \
      return 2;                                                                                \
    }                                                                                          \
    for (k = 0; k < n; ++k) {                                                                  \
      const double *r = rows + 4 * k;                                                          \
      uint32_t stg = iwp_##C##_##P##_step(&sg, (R)r[1], (R)r[2], (R)r[0], &og);            \
      uint32_t sth = hw_##C##_##P##_step(&sh, (R)r[1], (R)r[2], (R)r[0], &oh);             \
      mismatches += stg != sth;                                                                \
      faults += (stg & IWP_FAULT_MASK) != 0u;                                                  \
      d_tau = max_abs((double)og.tau - (double)oh.tau, d_tau);                                 \
      d_unsat = max_abs((double)og.tau_unsaturated - (double)oh.tau_unsaturated, d_unsat);     \
      d_rec = max_abs((double)og.tau - r[3], d_rec);                                           \
      iwp_##C##_##P##_adaptive(&sg, ag);                                                       \
      iwp_##C##_##P##_adaptive(&sh, ah);                                                       \
      for (i = 0; i < IWP_##C##_NUM_ADAPTIVE(P); ++i) {                                        \
        d_adapt = max_abs((double)ag[i] - (double)ah[i], d_adapt);                             \
        scale = max_abs((double)ag[i], scale);                                                 \
      }                                                                                        \
    }                                                                                          \
    printf("n %ld faults %ld status_mismatches %ld tau %.3e tau_unsaturated %.3e adaptive_rel %.3e "      \
           "recorded %.3e\n", n, faults, mismatches, d_tau, d_unsat, scale > 0.0 ? d_adapt / scale : d_adapt, \
           d_rec);                                                                             \
    return 0;                                                                                  \
  }                                                                                            \
  static int run_##C##_##P(int hand, const double *rows, long n)                               \
  {                                                                                            \
    iwp_##C##_##P##_params p;                                                                  \
    iwp_##C##_##P##_state s;                                                                   \
    iwp_##C##_##P##_output o;                                                                  \
    double sum = 0.0;                                                                          \
    long k;                                                                                    \
    iwp_##C##_##P##_default_params(&p);                                                        \
    iwp_##C##_##P##_init(&s, &p);                                                              \
    for (k = 0; k < n; ++k) {                                                                  \
      const double *r = rows + 4 * k;                                                          \
      if (hand) {                                                                              \
        hw_##C##_##P##_step(&s, (R)r[1], (R)r[2], (R)r[0], &o);                            \
      } else {                                                                                 \
        iwp_##C##_##P##_step(&s, (R)r[1], (R)r[2], (R)r[0], &o);                           \
      }                                                                                        \
      sum += (double)o.tau;                                                                    \
    }                                                                                          \
    printf("%.17g\n", sum);                                                                    \
    return 0;                                                                                  \
  }

/* The fault bits, the same for every controller (codegen.controllers declares them once). */
#define IWP_FAULT_MASK IWP_PID_F64_FAULT_MASK

/* NUM_ADAPTIVE by controller and precision (model_based has none: loop bound 0). */
#define IWP_pid_NUM_ADAPTIVE(P) 1
#define IWP_rac_NUM_ADAPTIVE(P) 4
#define IWP_nnc_NUM_ADAPTIVE(P) 10
#define IWP_model_based_NUM_ADAPTIVE(P) 0
#define iwp_model_based_f32_adaptive(s, a) ((void)(s), (void)(a))
#define iwp_model_based_f64_adaptive(s, a) ((void)(s), (void)(a))

REPLAY(pid, f32, float)
REPLAY(pid, f64, double)
REPLAY(model_based, f32, float)
REPLAY(model_based, f64, double)
REPLAY(rac, f32, float)
REPLAY(rac, f64, double)
REPLAY(nnc, f32, float)
REPLAY(nnc, f64, double)

typedef struct {
  const char *controller;
  const char *precision;
  int (*check)(const double *, long);
  int (*run)(int, const double *, long);
} entry;

#define ENTRY(C, P) {#C, #P, check_##C##_##P, run_##C##_##P}
static const entry entries[] = {
  ENTRY(pid, f32), ENTRY(pid, f64), ENTRY(model_based, f32), ENTRY(model_based, f64),
  ENTRY(rac, f32), ENTRY(rac, f64), ENTRY(nnc, f32), ENTRY(nnc, f64),
};

static const entry *find(const char *c, const char *p)
{
  size_t i;
  for (i = 0; i < sizeof entries / sizeof entries[0]; ++i) {
    if (strcmp(entries[i].controller, c) == 0 && strcmp(entries[i].precision, p) == 0) {
      return &entries[i];
    }
  }
  fprintf(stderr, "replay: unknown controller/precision %s %s (pid, model_based, rac, nnc; f32, f64)\n", c, p);
  exit(2);
}

int main(int argc, char **argv)
{
  long n;
  if (argc == 5 && strcmp(argv[1], "check") == 0) {
    const entry *e = find(argv[2], argv[3]);
    const double *rows = read_rows(argv[4], &n);
    return e->check(rows, n);
  }
  if (argc == 6 && strcmp(argv[1], "run") == 0 &&
      (strcmp(argv[2], "gen") == 0 || strcmp(argv[2], "hand") == 0)) {
    const entry *e = find(argv[3], argv[4]);
    const double *rows = read_rows(argv[5], &n);
    return e->run(strcmp(argv[2], "hand") == 0, rows, n);
  }
  fprintf(stderr, "usage: replay check C P FILE | replay run gen|hand C P FILE\n");
  return 2;
}
