// SPDX-License-Identifier: BSD-3-Clause
// Open-loop replay of the plant under a logged or planned input (iwp_open_loop.h). It reuses
// the closed-loop simulator's integrator and encoder model (iwp_sim.hpp), so a replay and a
// closed-loop run of the same plant integrate identically.
#include "iwp_open_loop.h"

#include "iwp_sim.hpp"

extern "C" long iwp_open_loop_run(const iwp_sim_options *opt, const double *tau, long n_steps,
                                  double *q, double *dq, double *qm) {
  if (!iwp::valid_options(opt, n_steps) || (n_steps > 0 && tau == nullptr)) {
    return IWP_RUN_BAD_OPTIONS;
  }
  for (long k = 0; k < n_steps; ++k) {
    if (!iwp::finite(tau[k])) {
      return IWP_RUN_BAD_OPTIONS;
    }
  }
  const iwp::Plant plant = iwp::plant_of(*opt);
  iwp::Vec4 x(opt->x0[0], opt->x0[1], opt->x0[2], opt->x0[3]);
  for (long k = 0; k < n_steps; ++k) {
    if (q != nullptr) {
      q[2 * k] = x[0];
      q[2 * k + 1] = x[1];
    }
    if (dq != nullptr) {
      dq[2 * k] = x[2];
      dq[2 * k + 1] = x[3];
    }
    if (qm != nullptr) {
      if (opt->ideal_measurement) {
        qm[2 * k] = x[0];
        qm[2 * k + 1] = x[1];
      } else {
        qm[2 * k] = iwp::encoder(x[0], opt->pendulum_counts, opt->encoder_phase[0]);
        qm[2 * k + 1] = iwp::encoder(x[1], opt->wheel_counts, opt->encoder_phase[1]);
      }
    }
    x = iwp::integrate_period(plant, x, tau[k], opt->period, opt->substeps);
  }
  return n_steps;
}
