// SPDX-License-Identifier: BSD-3-Clause
// The extern "C" closed-loop run functions of iwp_runtime.h for one precision: compiled once
// with -DIWP_PRECISION=32 (iwp_f32_run_*) and once with -DIWP_PRECISION=64 (iwp_f64_run_*).
#include "iwp_sim.hpp"

#if !defined(IWP_PRECISION) || (IWP_PRECISION != 32 && IWP_PRECISION != 64)
#error "compile iwp_runner.cpp with -DIWP_PRECISION=32 or -DIWP_PRECISION=64"
#endif

// The traits struct of controller C in precision P, iwp_P_run_C forwarding to iwp::run,
// iwp_P_run_batch_C to iwp::run_batch and the one-step batches iwp_P_batch_step_full_C and
// iwp_P_batch_step_measured_C, for every controller of the generated list (the kit's
// sim/iwp_controllers.h).
#define IWP_RUNNER_DEFINE(P, C, UPPER, HAS_ADAPTIVE)                                              \
  namespace iwp {                                                                                 \
  IWP_SIM_CONTROLLER(C##_##P, iwp_##C##_##P, UPPER, HAS_ADAPTIVE);                                \
  }                                                                                               \
  extern "C" long iwp_##P##_run_##C(const iwp_sim_options *opt, const iwp_##C##_##P##_params *params, \
                                    long n_steps, iwp_sim_log *log) {                             \
    return iwp::run<iwp::C##_##P>(opt, params, n_steps, log);                                     \
  }                                                                                               \
  extern "C" long iwp_##P##_run_batch_##C(const iwp_sim_options *opts,                            \
                                          const iwp_##C##_##P##_params *params, long params_stride, \
                                          long n_runs, long n_steps, const iwp_sim_log *logs,     \
                                          const iwp_sim_summary *summary, long *codes) {          \
    return iwp::run_batch<iwp::C##_##P>(opts, params, params_stride, n_runs, n_steps, logs,       \
                                        summary, codes);                                          \
  }                                                                                               \
  extern "C" long iwp_##P##_batch_step_full_##C(                                                  \
      const iwp_##C##_##P##_params *params, long n, const iwp_##C##_##P##_real *x,                \
      const iwp_##C##_##P##_real *a, iwp_##C##_##P##_real *tau_unsat, iwp_##C##_##P##_real *tau,  \
      iwp_##C##_##P##_real *a_next, uint32_t *status) {                                           \
    return iwp::batch_step_full<iwp::C##_##P>(params, n, x, a, tau_unsat, tau, a_next, status);   \
  }                                                                                               \
  extern "C" long iwp_##P##_batch_step_measured_##C(                                              \
      const iwp_##C##_##P##_params *params, long n, const iwp_##C##_##P##_real *m,                \
      const iwp_##C##_##P##_real *a, iwp_##C##_##P##_real *tau_unsat, iwp_##C##_##P##_real *tau,  \
      iwp_##C##_##P##_real *a_next, iwp_##C##_##P##_real *v, uint32_t *status) {                  \
    return iwp::batch_step_measured<iwp::C##_##P>(params, n, m, a, tau_unsat, tau, a_next, v,     \
                                                  status);                                        \
  }

#if IWP_PRECISION == 32
IWP_CONTROLLERS_f32(IWP_RUNNER_DEFINE)
#else
IWP_CONTROLLERS_f64(IWP_RUNNER_DEFINE)
#endif
