/* SPDX-License-Identifier: BSD-3-Clause */
#ifndef IWP_RUNTIME_H
#define IWP_RUNTIME_H

/* iwp-codegen simulation runtime: closed-loop batch runs of the generated controllers against
 * the generated plant (generated/plant/iwp_plant_f64.h), for the Python binding
 * (simulation/binding.py) and for host-side tests. Hand-written; not firmware.
 *
 * One shared library per precision (build/libiwp_f32.so, build/libiwp_f64.so) exports, for its
 * precision P in {f32, f64} and every controller C of the kit's sim/iwp_controllers.h:
 *   long iwp_P_run_C(opt, params, n_steps, log)   n_steps closed-loop periods
 *   long iwp_P_run_batch_C(...)                    n_runs such runs in one call (below)
 *   long iwp_P_batch_step_full_C(...)              one step_full per row of a batch
 *   long iwp_P_batch_step_measured_C(...)          one step_reference (estimator + law) per row
 *   int iwp_P_precision_bits(void)                 32 or 64
 *   const char *iwp_P_sources_hash(void)           sha256 of the sources the library was built from
 *   long iwp_P_layout_C(const iwp_layout_field **)  every field's offset and size (layout check)
 *   long iwp_P_layout_sim(const iwp_layout_field **) the same of iwp_sim_options, _log, _summary
 *
 * The plant is always simulated in double (RK4, opt->substeps steps per period, the input held
 * constant over each period: zero-order hold); only the controller runs in P.
 *
 * Period k (t_k = t0 + k period), in this order:
 *   1. log->adaptive[k] = the controller's adaptive estimates used at step k (before its update);
 *   2. ideal_measurement = 1: the controller gets x = [q1, q1', q2', qd, qd', qd''] from the true
 *      state and its own reference at t_k through _step_full;
 *      ideal_measurement = 0: it gets the encoder angles (quantised with pendulum_counts and
 *      wheel_counts counts per revolution, edges at encoder_phase) and t_k through _step;
 *   3. log t_k, the true q and q' at t_k, qd = out.x[3], y = qd - q1 (true q1), tau, status;
 *   4. the plant is integrated over [t_k, t_k + period) with tau (0 V after a controller fault:
 *      a fault does not stop the run).
 * With the disturbances of iwp_sim_options (noise, delay, jitter; all 0: the above exactly):
 * step 2's encoder angles carry the noise; sample k is taken at s_k = t_k + u_k period (s_0 = t0)
 * while the controller still gets t_k, and steps 3-4 log the plant at s_k and integrate it from
 * s_k to s_{k+1}, under the previous tau until s_k + delay period, then under tau.
 *
 * Compiles as C99 and as C++17. Declares only the functions of IWP_PRECISION (32 or 64) when it
 * is defined, both precisions otherwise.
 */

#include <stddef.h>
#include <stdint.h>

/* The controller list, generated from the specs: IWP_CONTROLLERS_f32(X), IWP_CONTROLLERS_f64(X). */
#include "iwp_controllers.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Return values of the run functions other than n_steps. */
#define IWP_RUN_BAD_OPTIONS (-1L)
#define IWP_RUN_BAD_PARAMS (-2L)

typedef struct {
  double theta[5];          /* plant theta1..theta5 (14)-(18) */
  double gravity;           /* g (m/s^2) */
  double x0[4];             /* q1, q2, q1', q2' at t0 */
  double period;            /* T (s), > 0 */
  int substeps;             /* RK4 sub-steps per period, >= 1 */
  int ideal_measurement;    /* 1: controller gets the true q, q' and the reference through _step_full;
                               0: quantised encoders through _step(q1m, q2m, t_k) */
  double pendulum_counts;   /* encoder counts per revolution (>= 1 when not ideal) */
  double wheel_counts;
  double encoder_phase[2];  /* count-edge offsets, in counts, [0,1) */
  double t0;                /* time of the first period (s) */
  double coulomb[2];        /* plant Coulomb friction levels (V, >= 0), pendulum then wheel:
                               c tanh(q'/eps) of derive/friction.py, beyond the paper ({0, 0}) */
  double pendulum_noise;    /* encoder noise: a Gaussian error of each reading's angle, standard
                               deviation in counts (>= 0; the reading stays on the count grid) */
  double wheel_noise;
  double delay;             /* computation delay: tau_k reaches the plant delay T after sample k,
                               in [0, 1] (the previous tau is held until then; 0 V before tau_0) */
  double jitter;            /* sampling jitter: sample k (k >= 1) is taken at t_k + u_k T, u_k uniform
                               in [-jitter, jitter], jitter in [0, 0.5); the controller still gets
                               t_k = t0 + k T; delay + 2 jitter <= 1 */
  uint64_t seed;            /* the run's draws (noise, jitter): same seed, same draws */
} iwp_sim_options;

/* Every array is provided by the caller with n_steps entries (q, dq: 2 n_steps, q1 q2
 * interleaved; adaptive: n_steps x NUM_ADAPTIVE, row-major). Any pointer may be NULL to skip
 * that signal. */
typedef struct {
  double *t;
  double *q;         /* 2n, q1 q2 interleaved */
  double *dq;        /* 2n */
  double *qd;
  double *y;         /* qd - true q1 */
  double *tau;       /* applied over [t_k, t_k + T) */
  double *adaptive;  /* n x NUM_ADAPTIVE, the estimates used at step k (before its update);
                        may be NULL when NUM_ADAPTIVE == 0 */
  uint32_t *status;
} iwp_sim_log;

/* What a batch run records per run beside (or instead of) its log: the parts of the Table 2
 * metrics (simulation.experiment.metrics) that are exact in any order, and the window's samples
 * of y and tau for the RMS values (the caller sums them: numpy's pairwise sums are the metrics').
 * Every pointer may be NULL to skip it; arrays hold n_runs entries (y_window, tau_window: n_runs x
 * n_steps, row i for run i, its first window_count[i] entries written). */
typedef struct {
  double window[2];          /* the metrics window: the periods with window[0] <= t_k <= window[1] */
  double *y_window;          /* y of the window's periods, in order */
  double *tau_window;        /* tau of the window's periods, in order */
  long *window_count;        /* periods in the window */
  double *e1_max;            /* max |y| over the window; NaN if any is NaN or the window is empty */
  double *wheel_speed_peak;  /* max |q2'| over the run; NaN if any is NaN or n_steps = 0 */
  long *saturated;           /* periods whose status has SATURATED */
  long *faults;              /* periods whose status has a fault bit */
  uint8_t *finite;           /* 1 if t, q, q', qd, y, tau and the adaptive estimates stayed finite */
} iwp_sim_summary;

/* One row of a layout table (the kit's sim/iwp_layout_P.c): field of struct ("params",
 * "state" or "output" of a controller, or the C name of one of the structs above) lies at offset
 * and takes size bytes; field "" gives sizeof the struct. */
typedef struct {
  const char *structure;
  const char *field;
  size_t offset;
  size_t size;
} iwp_layout_field;

/* Each run function returns n_steps on success, IWP_RUN_BAD_OPTIONS (-1) for bad options
 * (NULL opt/params/log, n_steps < 0, or options against the rules of codegen/sim_abi.py, rendered
 * into IWP_SIM_OPTIONS_VALID: substeps < 1, period <= 0 or non-finite, non-finite
 * theta/gravity/x0/t0/encoder_phase, a Coulomb level negative or non-finite, and when not ideal: counts < 1 or non-finite, phase outside
 * [0, 1)),
 * IWP_RUN_BAD_PARAMS (-2) if the controller's _init rejects params. */

/* iwp_P_run_batch_C(opts, params, params_stride, n_runs, n_steps, logs, summary, codes): n_runs
 * runs of n_steps periods, one after another in the calling thread (a caller runs batches on
 * several threads at once: nothing is shared but the inputs, read-only). Run i takes opts[i] and
 * params[i * params_stride] (params_stride 0: one params for every run, 1: one each), records into
 * logs (NULL, or an iwp_sim_log whose every array holds n_runs logs, run i's at i x its size) and
 * summary (NULL or above), and codes[i] receives what iwp_P_run_C would return for it. Returns
 * n_runs, IWP_RUN_BAD_OPTIONS for NULL opts/params/codes, n_runs or n_steps < 0, or a stride
 * other than 0 and 1 (then nothing is run). */

/* One-step batches, for cross-checks against a reference implementation: one C call for n
 * independent rows (real is the controller's real type, float for P = f32, double for f64;
 * every array row-major, NA = the controller's NUM_ADAPTIVE).
 *
 * iwp_P_batch_step_full_C: for each row i, a fresh state (_init), its adaptive estimate set to
 *   A[i] through _set_adaptive (n x NA; the float builds' compensation terms 0; a row it refuses,
 *   e.g. a non-finite A[i], records that status and no step), then _step_full(X[i]) with
 *   X (n x 6) = [q1, q1', q2', qd, qd', qd''].
 * iwp_P_batch_step_measured_C: for each row i of M (n x 9) = [q1_prev, q2_prev, v1_prev,
 *   v2_prev, q1, q2, qd, qd', qd''], a fresh state primed with q_prev = (q1_prev, q2_prev) and
 *   the velocity estimates dq_est = (v1_prev, v2_prev), no faults pending, its adaptive estimate
 *   A[i], then _step_reference(q1, q2, [qd, qd', qd'']): the velocity estimator and the law.
 *   V (n x 2) receives the velocity estimates after the step (unchanged on a fault). The priming
 *   goes through _set_estimator: a row it refuses records that status and no step.
 * Both record per row: tau_unsat[i] = out.tau_unsaturated, tau[i] = out.tau (0 on a fault),
 * A_next[i] (n x NA) = the adaptive estimate after the step (_adaptive; A[i] on a fault) and
 * status[i]. A may be NULL when NA == 0; every output pointer may be NULL to skip it.
 * Return n, IWP_RUN_BAD_OPTIONS (-1) for NULL params, n < 0, a NULL X/M (n > 0) or a NULL A
 * (NA > 0, n > 0), IWP_RUN_BAD_PARAMS (-2) if _init rejects params (then nothing is written). */

/* The run, batch and layout functions of controller C in precision P (real = iwp_C_P_real). */
#define IWP_RUNTIME_DECLARE(P, C, UPPER, HAS_ADAPTIVE)                                          \
  long iwp_##P##_run_##C(const iwp_sim_options *opt, const iwp_##C##_##P##_params *params,    \
      long n_steps, iwp_sim_log *log);                                                         \
  long iwp_##P##_run_batch_##C(const iwp_sim_options *opts, const iwp_##C##_##P##_params *params, \
      long params_stride, long n_runs, long n_steps, const iwp_sim_log *logs,                   \
      const iwp_sim_summary *summary, long *codes);                                              \
  long iwp_##P##_batch_step_full_##C(const iwp_##C##_##P##_params *params, long n,            \
      const iwp_##C##_##P##_real *X, const iwp_##C##_##P##_real *A,                            \
      iwp_##C##_##P##_real *tau_unsat, iwp_##C##_##P##_real *tau, iwp_##C##_##P##_real *A_next, \
      uint32_t *status);                                                                       \
  long iwp_##P##_batch_step_measured_##C(const iwp_##C##_##P##_params *params, long n,        \
      const iwp_##C##_##P##_real *M, const iwp_##C##_##P##_real *A,                            \
      iwp_##C##_##P##_real *tau_unsat, iwp_##C##_##P##_real *tau, iwp_##C##_##P##_real *A_next, \
      iwp_##C##_##P##_real *V, uint32_t *status);                                              \
  long iwp_##P##_layout_##C(const iwp_layout_field **fields);

#if !defined(IWP_PRECISION) || IWP_PRECISION == 32
IWP_CONTROLLERS_f32(IWP_RUNTIME_DECLARE)
int iwp_f32_precision_bits(void);
const char *iwp_f32_sources_hash(void);
long iwp_f32_layout_sim(const iwp_layout_field **fields);
#endif

#if !defined(IWP_PRECISION) || IWP_PRECISION == 64
IWP_CONTROLLERS_f64(IWP_RUNTIME_DECLARE)
int iwp_f64_precision_bits(void);
const char *iwp_f64_sources_hash(void);
long iwp_f64_layout_sim(const iwp_layout_field **fields);
#endif

#if defined(IWP_PRECISION) && IWP_PRECISION != 32 && IWP_PRECISION != 64
#error "IWP_PRECISION must be 32 or 64"
#endif

#ifdef __cplusplus
}
#endif

#endif /* IWP_RUNTIME_H */
