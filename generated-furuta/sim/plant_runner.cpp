// SPDX-License-Identifier: BSD-3-Clause
// The extern "C" functions of the simulator for any plant (plant_sim.hpp), named by the plant's
// prefix (PLANT_SIM_NAME of the generated sim/plant_sim_abi.h, e.g. furuta_):
//   long <p>open_loop_run(opt, tau, n_steps, q, dq, qm)          one open loop
//   long <p>open_loop_batch(opts, n_runs, tau, n_steps, q, dq, qm, codes)   n_runs in one call
//   long <p><P>_run_<C>(opt, params, n_steps, log)                one closed loop
//   long <p><P>_run_batch_<C>(opts, params, stride, n_runs, n_steps, logs, summary, codes)
// the closed loops for every controller of the kit's sim/plant_sim_controllers.h (its
// PLANT_SIM_CONTROLLERS(X) list; absent: an open-loop-only library).
#include "plant_sim.hpp"


extern "C" long PLANT_SIM_NAME(open_loop_run)(const plant_sim_options *opt, const double *tau, long n_steps,
                                              double *q, double *dq, double *qm) {
  return plant_sim::open_loop(opt, tau, n_steps, q, dq, qm);
}

extern "C" long PLANT_SIM_NAME(open_loop_batch)(const plant_sim_options *opts, long n_runs, const double *tau,
                                                long n_steps, double *q, double *dq, double *qm, long *codes) {
  return plant_sim::open_loop_batch(opts, n_runs, tau, n_steps, q, dq, qm, codes);
}

#if __has_include("plant_sim_controllers.h")
#include "plant_sim_controllers.h"

// X(PREFIX, UPPER, HAS_ADAPTIVE, P, C): controller PREFIX (e.g. furuta_pid_f32) as <p>P_run_C
#define PLANT_RUNNER_DEFINE(PREFIX, UPPER, HAS_ADAPTIVE, P, C)                                    \
  namespace plant_sim {                                                                           \
  PLANT_SIM_CONTROLLER(PREFIX##_traits, PREFIX, UPPER, HAS_ADAPTIVE);                             \
  }                                                                                               \
  extern "C" long PLANT_SIM_NAME(P##_run_##C)(const plant_sim_options *opt,                        \
                                              const PREFIX##_params *params, long n_steps,        \
                                              plant_sim_log *log) {                               \
    return plant_sim::run<plant_sim::PREFIX##_traits>(opt, params, n_steps, log);                 \
  }                                                                                               \
  extern "C" long PLANT_SIM_NAME(P##_run_batch_##C)(                                               \
      const plant_sim_options *opts, const PREFIX##_params *params, long params_stride,           \
      long n_runs, long n_steps, const plant_sim_log *logs, const plant_sim_summary *summary,     \
      long *codes) {                                                                              \
    return plant_sim::run_batch<plant_sim::PREFIX##_traits>(opts, params, params_stride, n_runs,  \
                                                            n_steps, logs, summary, codes);       \
  }

PLANT_SIM_CONTROLLERS(PLANT_RUNNER_DEFINE)
#endif
