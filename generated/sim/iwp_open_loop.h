/* SPDX-License-Identifier: BSD-3-Clause */
#ifndef IWP_OPEN_LOOP_H
#define IWP_OPEN_LOOP_H

/* Open-loop replay of the generated plant under a given input sequence: what a rig logs while
 * it plays an excitation (simulation/excite.py) and what identification validates against
 * (simulation/identify.py). Hand-written, for the Python binding; not firmware.
 *
 *   long iwp_open_loop_run(opt, tau, n_steps, q, dq, qm)
 *
 * For k = 0 .. n_steps-1 (t_k = t0 + k period): q[2k..2k+1] and dq[2k..2k+1] get the true
 * angles and speeds at t_k; qm[2k..2k+1] the angles the encoders report at t_k (the options'
 * counts per revolution and phases; the true angles when opt->ideal_measurement is 1); then the
 * plant is integrated over [t_k, t_k + period) with tau[k] held (zero-order hold), with RK4 and
 * opt->substeps sub-steps, as in the closed-loop runs of iwp_runtime.h. Any output pointer may
 * be NULL. Returns n_steps, or IWP_RUN_BAD_OPTIONS for invalid options, a NULL tau or a
 * non-finite tau[k].
 */

#include "iwp_runtime.h"

#ifdef __cplusplus
extern "C" {
#endif

long iwp_open_loop_run(const iwp_sim_options *opt, const double *tau, long n_steps, double *q,
                       double *dq, double *qm);

#ifdef __cplusplus
}
#endif

#endif /* IWP_OPEN_LOOP_H */
