// SPDX-License-Identifier: BSD-3-Clause
// iwp-codegen closed-loop simulator: C++17, header-only, for the shared libraries and tests.
//
// The plant (plant/iwp_plant_f64.h of the kit) is integrated in double with classic RK4,
// h = T / substeps, the controller's output held constant over each period (ZOH), or, with a
// computation delay or sampling jitter (iwp_runtime.h), switched inside it. The encoder
// model is iwp_plant_f64_encoder per angle. Controllers are plugged in through a traits struct
// (IWP_SIM_CONTROLLER below): static calls only, no virtual functions, no heap (Eigen
// fixed-size types only; the build defines EIGEN_NO_MALLOC, so any Eigen allocation asserts),
// no recursion. See iwp_runtime.h for the order of events in a period.
#ifndef IWP_SIM_HPP
#define IWP_SIM_HPP

#include <Eigen/Core>

#include <cmath>
#include <cstdint>

#include "iwp_plant_f64.h"
#include "iwp_runtime.h"

namespace iwp {

using Vec4 = Eigen::Matrix<double, 4, 1>;  // x = [q1, q2, q1', q2']

// The plant as the RK4 stages use it: the coefficients A of q'' = A [q1', q2', sin q1, tau,
// tanh(q1'/eps), tanh(q2'/eps)] (iwp_plant_f64_coefficients, with the run's Coulomb levels),
// computed once per run, so a stage divides by nothing.
struct Plant {
  double coef[IWP_PLANT_F64_NUM_COEFFICIENTS];
};

inline Plant plant_of(const iwp_sim_options &opt) {
  Plant plant{};
  iwp_plant_f64_coefficients(opt.theta, opt.gravity, opt.coulomb, plant.coef);
  return plant;
}

// The plant over one sampling period [t, t + period) under the held input tau: the generated
// iwp_plant_f64_rk4_period_from (classic RK4, h = period / substeps, from the coefficients of the
// run), the arithmetic of the iwp_plant_f64_rk4_period the kit's example mains integrate with,
// so both see the same trajectory to the bit. One sub-step is enough at T = 1 ms: over 10 s it
// moves q1 by at most 7.6e-11 rad and q2 by 9.0e-7 rad from a 40-sub-step run (72 closed loops:
// every controller, ideal and encoders, three configs, theta x 0.8..1.2), against one encoder
// count of 1.6e-3 rad (q1) and 3.1e-3 rad (q2). simulation/accuracy.py measures it,
// codegen/run_protocol.py SUBSTEPS is the default, tests/test_substeps.py keeps q1 within 1e-9 rad.
inline Vec4 integrate_period(const Plant &plant, const Vec4 &x0, double tau, double period,
                             int substeps) {
  Vec4 x = x0;
  iwp_plant_f64_rk4_period_from(plant.coef, x.data(), tau, period, substeps);
  return x;
}

// The plant from x over `duration` (>= 0) under tau: a part of a period when the input switches
// inside it (delay) or the samples move (jitter), with enough sub-steps that none is longer than
// period / substeps (the step validate.integrable checked); nothing for a zero duration.
inline Vec4 integrate_span(const Plant &plant, const Vec4 &x0, double tau, double duration, double period,
                           int substeps) {
  if (!(duration > 0.0)) return x0;
  const double n = std::ceil(static_cast<double>(substeps) * (duration / period));
  return integrate_period(plant, x0, tau, duration, n < 1.0 ? 1 : static_cast<int>(n));
}

// The run's random draws, counter-based: draw (k, stream) is splitmix64's mix of the seed and
// the pair, so it depends on nothing else (not on which other disturbances are on, nor on the
// order of calls) and is the same bits with any C++ library (the std:: distributions are not
// specified to the bit, hence no <random>). Streams: 0 the jitter of sample k, 1 and 2 the
// Box-Muller pair of sample k's encoder noise.
inline uint64_t mix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
// uniform in (0, 1): 53 random bits, centred in their cell (never 0: the log below is finite)
inline double uniform_open(uint64_t seed, long k, uint64_t stream) {
  const uint64_t z = mix64(seed ^ mix64(static_cast<uint64_t>(k) * 4u + stream));
  return (static_cast<double>(z >> 11) + 0.5) * 0x1.0p-53;
}
// two independent standard normal draws of sample k (Box-Muller)
inline void gaussian_pair(uint64_t seed, long k, double *a, double *b) {
  const double r = std::sqrt(-2.0 * std::log(uniform_open(seed, k, 1)));
  const double phi = 6.283185307179586 * uniform_open(seed, k, 2);
  *a = r * std::cos(phi);
  *b = r * std::sin(phi);
}

// The angle an encoder with `counts` counts per revolution reports.
inline double encoder(double angle, double counts, double phase) {
  return iwp_plant_f64_encoder(angle, counts, phase);
}

inline bool finite(double v) { return std::isfinite(v); }

// IWP_RUN_BAD_OPTIONS conditions of iwp_runtime.h; true if the options can be run. The options'
// rules are codegen/sim_abi.py's, rendered into IWP_SIM_OPTIONS_VALID (sim/iwp_controllers.h).
inline bool valid_options(const iwp_sim_options *opt, long n_steps) {
  return opt != nullptr && n_steps >= 0 && IWP_SIM_OPTIONS_VALID(opt, finite);
}

// The outcome of one run that simulation.experiment.metrics needs and that does not depend on
// the order of a sum (maxima, counts, finiteness: exact in any order); the RMS values are the
// caller's, from the window's samples (numpy's pairwise sums, the one definition). Filled period
// by period: a batch records no log unless asked.
struct Summary {
  double lo, hi;             // the window: lo <= t_k <= hi
  double *y_window, *tau_window;  // the window's y and tau, in order (NULL: not kept)
  long count = 0;            // samples in the window
  double e1_max = -1.0;      // max |y| over the window; NaN once any is NaN
  double wheel_peak = -1.0;  // max |q2'| over the run
  long saturated = 0, faults = 0;
  bool finite = true;        // t, q, q', qd, y, tau and the adaptive estimates

  // max that keeps a NaN once seen (numpy's max propagates NaN)
  static void raise_to(double &m, double a) {
    if (a > m || a != a) {
      if (m == m) m = a;
    }
  }
  // v - v is 0 for a finite v and NaN for NaN or +-Inf, so a sum of them is 0 exactly when every
  // v is finite: no branch per value (the build keeps IEEE semantics: -fno-fast-math)
  // (in the controller's real type: a float is finite exactly when its double is)
  template <class Real>
  void adaptive(const Real *a, int n) {
    Real zero = 0;
    for (int i = 0; i < n; ++i) zero += a[i] - a[i];
    finite = finite && zero == Real(0);
  }
  void period(double t, const double *x, double qd, double y, double tau, uint32_t status,
              uint32_t saturated_bit, uint32_t fault_mask) {
    const double zero = (((t - t) + (x[0] - x[0])) + ((x[1] - x[1]) + (x[2] - x[2]))) +
                        (((x[3] - x[3]) + (qd - qd)) + ((y - y) + (tau - tau)));
    finite = finite && zero == 0.0;
    raise_to(wheel_peak, std::fabs(x[3]));
    saturated += (status & saturated_bit) != 0u;
    faults += (status & fault_mask) != 0u;
    if (t >= lo && t <= hi) {
      raise_to(e1_max, std::fabs(y));
      if (y_window != nullptr) y_window[count] = y;
      if (tau_window != nullptr) tau_window[count] = tau;
      ++count;
    }
  }
  // the maxima of nothing are NaN (numpy's empty max raises; metrics reports NaN)
  double e1_max_or_nan() const { return count > 0 ? e1_max : std::nan(""); }
  double wheel_peak_or_nan(long n_steps) const { return n_steps > 0 ? wheel_peak : std::nan(""); }
};

// The closed loop of iwp_runtime.h for n_steps periods; Controller is an IWP_SIM_CONTROLLER.
// Records into log (any pointer NULL to skip it) and, if summary is not NULL, into it.
template <class Controller>
long run(const iwp_sim_options *opt, const typename Controller::params *params, long n_steps,
         const iwp_sim_log *log, Summary *summary = nullptr) {
  using real = typename Controller::real;
  constexpr int na = Controller::num_adaptive;
  if (params == nullptr || log == nullptr || !valid_options(opt, n_steps)) {
    return IWP_RUN_BAD_OPTIONS;
  }
  typename Controller::state state;
  if (Controller::init(&state, params) != 0u) {
    return IWP_RUN_BAD_PARAMS;
  }
  const Plant plant = plant_of(*opt);
  const bool ideal = opt->ideal_measurement != 0;
  const double t0 = opt->t0, period = opt->period;
  const double pendulum_counts = opt->pendulum_counts, wheel_counts = opt->wheel_counts;
  const double pendulum_phase = opt->encoder_phase[0], wheel_phase = opt->encoder_phase[1];
  const int substeps = opt->substeps;
  // the disturbances (iwp_runtime.h); all 0 keeps the loop of one integrate_period per period
  const double pendulum_noise = opt->pendulum_noise, wheel_noise = opt->wheel_noise;
  const bool noisy = pendulum_noise != 0.0 || wheel_noise != 0.0;
  const double delay = opt->delay, jitter = opt->jitter;
  const bool timing = delay != 0.0 || jitter != 0.0;
  const uint64_t seed = opt->seed;
  double tau_held = 0.0;  // the tau the plant gets until this period's arrives (0 V before tau_0)
  double offset = 0.0;    // sample k is taken at t_k + offset (x0 is the state at t0: offset 0)
  const iwp_sim_log lg = *log;
  Vec4 x(opt->x0[0], opt->x0[1], opt->x0[2], opt->x0[3]);
  for (long k = 0; k < n_steps; ++k) {
    const double t = t0 + static_cast<double>(k) * period;
    if constexpr (na > 0) {
      if (lg.adaptive != nullptr || summary != nullptr) {
        real estimate[na > 0 ? na : 1];
        Controller::adaptive(&state, estimate);
        if (lg.adaptive != nullptr) {
          for (int i = 0; i < na; ++i) lg.adaptive[k * na + i] = static_cast<double>(estimate[i]);
        }
        if (summary != nullptr) summary->adaptive(estimate, na);
      }
    }
    typename Controller::output out;
    uint32_t status;
    if (ideal) {
      real ref[Controller::num_ref];
      Controller::reference(params, static_cast<real>(t), ref);
      const real full[Controller::num_state] = {static_cast<real>(x[0]), static_cast<real>(x[2]),
                                                static_cast<real>(x[3]), ref[0], ref[1], ref[2]};
      status = Controller::step_full(&state, full, &out);
    } else {
      double e1 = 0.0, e2 = 0.0;  // the readings' errors (rad) before quantisation
      if (noisy) {
        gaussian_pair(seed, k, &e1, &e2);
        e1 *= pendulum_noise * (6.283185307179586 / pendulum_counts);
        e2 *= wheel_noise * (6.283185307179586 / wheel_counts);
      }
      const double q1m = encoder(x[0] + e1, pendulum_counts, pendulum_phase);
      const double q2m = encoder(x[1] + e2, wheel_counts, wheel_phase);
      status = Controller::step(&state, static_cast<real>(q1m), static_cast<real>(q2m),
                                static_cast<real>(t), &out);
    }
    double tau = static_cast<double>(out.tau);
    if ((status & Controller::fault_mask) != 0u || !finite(tau)) {
      tau = 0.0;  // a fault does not stop the run: 0 V is applied
    }
    const double qd = static_cast<double>(out.x[3]);
    const double y = qd - x[0];
    if (lg.t != nullptr) lg.t[k] = t;
    if (lg.q != nullptr) {
      lg.q[2 * k] = x[0];
      lg.q[2 * k + 1] = x[1];
    }
    if (lg.dq != nullptr) {
      lg.dq[2 * k] = x[2];
      lg.dq[2 * k + 1] = x[3];
    }
    if (lg.qd != nullptr) lg.qd[k] = qd;
    if (lg.y != nullptr) lg.y[k] = y;
    if (lg.tau != nullptr) lg.tau[k] = tau;
    if (lg.status != nullptr) lg.status[k] = status;
    if (summary != nullptr) {
      summary->period(t, x.data(), qd, y, tau, status, Controller::saturated_bit,
                      Controller::fault_mask);
    }
    if (!timing) {
      x = integrate_period(plant, x, tau, period, substeps);
      continue;
    }
    // from this sample to the next (at t_{k+1} + next_offset): tau_held until delay T after this
    // sample, then tau (delay + 2 jitter <= 1: it arrives before the next sample)
    const double next_offset =
        jitter != 0.0 ? jitter * period * (2.0 * uniform_open(seed, k + 1, 0) - 1.0) : 0.0;
    const double before = delay * period;
    x = integrate_span(plant, x, tau_held, before, period, substeps);
    x = integrate_span(plant, x, tau, (period + next_offset - offset) - before, period, substeps);
    tau_held = tau;
    offset = next_offset;
  }
  return n_steps;
}

// The log of run i of a batch: each array of log advanced by i runs (NULL stays NULL).
inline iwp_sim_log log_of_run(const iwp_sim_log *log, long i, long n_steps, int num_adaptive) {
  iwp_sim_log one{};
  if (log == nullptr) return one;
  auto at = [&](double *base, long width) { return base == nullptr ? nullptr : base + i * n_steps * width; };
  one.t = at(log->t, 1);
  one.q = at(log->q, 2);
  one.dq = at(log->dq, 2);
  one.qd = at(log->qd, 1);
  one.y = at(log->y, 1);
  one.tau = at(log->tau, 1);
  one.adaptive = at(log->adaptive, num_adaptive);
  one.status = log->status == nullptr ? nullptr : log->status + i * n_steps;
  return one;
}

// n_runs closed loops (iwp_P_run_batch_C of iwp_runtime.h): run i with opts[i] and
// params[i * params_stride], into the i-th part of logs and summary; codes[i] = its return.
template <class Controller>
long run_batch(const iwp_sim_options *opts, const typename Controller::params *params,
               long params_stride, long n_runs, long n_steps, const iwp_sim_log *logs,
               const iwp_sim_summary *summary, long *codes) {
  if (opts == nullptr || params == nullptr || codes == nullptr || n_runs < 0 || n_steps < 0 ||
      (params_stride != 0 && params_stride != 1)) {
    return IWP_RUN_BAD_OPTIONS;
  }
  for (long i = 0; i < n_runs; ++i) {
    const iwp_sim_log log = log_of_run(logs, i, n_steps, Controller::num_adaptive);
    const typename Controller::params *p = params + i * params_stride;
    if (summary == nullptr) {
      codes[i] = run<Controller>(opts + i, p, n_steps, &log);
      continue;
    }
    Summary s{summary->window[0], summary->window[1],
              summary->y_window == nullptr ? nullptr : summary->y_window + i * n_steps,
              summary->tau_window == nullptr ? nullptr : summary->tau_window + i * n_steps};
    codes[i] = run<Controller>(opts + i, p, n_steps, &log, &s);
    if (summary->window_count != nullptr) summary->window_count[i] = s.count;
    if (summary->e1_max != nullptr) summary->e1_max[i] = s.e1_max_or_nan();
    if (summary->wheel_speed_peak != nullptr) summary->wheel_speed_peak[i] = s.wheel_peak_or_nan(n_steps);
    if (summary->saturated != nullptr) summary->saturated[i] = s.saturated;
    if (summary->faults != nullptr) summary->faults[i] = s.faults;
    if (summary->finite != nullptr) summary->finite[i] = s.finite ? 1u : 0u;
  }
  return n_runs;
}

// --- One-step batches (iwp_P_batch_step_full_C, iwp_P_batch_step_measured_C) -----------------

// Records one row of a batch: the law's values, the estimate after the step, the status.
template <class Controller>
void record_row(long i, const typename Controller::state &state,
                const typename Controller::output &out, uint32_t status,
                typename Controller::real *tau_unsat, typename Controller::real *tau,
                typename Controller::real *a_next, uint32_t *status_out) {
  constexpr int na = Controller::num_adaptive;
  if (tau_unsat != nullptr) tau_unsat[i] = out.tau_unsaturated;
  if (tau != nullptr) tau[i] = out.tau;
  if constexpr (na > 0) {
    if (a_next != nullptr) Controller::adaptive(&state, a_next + i * na);
  }
  if (status_out != nullptr) status_out[i] = status;
}

// A fresh state (init) with the adaptive estimate a (compensation terms 0); the status of
// set_adaptive (0 when there is nothing to set).
template <class Controller>
uint32_t fresh_state(typename Controller::state &state, const typename Controller::params *params,
                     const typename Controller::real *a) {
  Controller::init(&state, params);
  if constexpr (Controller::num_adaptive > 0) {
    return Controller::set_adaptive(&state, a);
  }
  return 0u;
}

// For each row i of x (n x 6): a fresh state (init), adaptive estimate a[i] (n x NA), one
// step_full; records tau_unsaturated, tau, the estimate after the step and the status.
template <class Controller>
long batch_step_full(const typename Controller::params *params, long n,
                     const typename Controller::real *x, const typename Controller::real *a,
                     typename Controller::real *tau_unsat, typename Controller::real *tau,
                     typename Controller::real *a_next, uint32_t *status) {
  constexpr int na = Controller::num_adaptive;
  constexpr int ns = Controller::num_state;
  if (params == nullptr || n < 0 || (n > 0 && x == nullptr) || (na > 0 && n > 0 && a == nullptr)) {
    return IWP_RUN_BAD_OPTIONS;
  }
  typename Controller::state state;
  if (Controller::init(&state, params) != 0u) {
    return IWP_RUN_BAD_PARAMS;
  }
  for (long i = 0; i < n; ++i) {
    typename Controller::output out{};
    uint32_t st = fresh_state<Controller>(state, params, na > 0 ? a + i * na : nullptr);
    if (st == 0u) st = Controller::step_full(&state, x + ns * i, &out);
    record_row<Controller>(i, state, out, st, tau_unsat, tau, a_next, status);
  }
  return n;
}

// For each row i of m (n x 9: q1_prev, q2_prev, v1_prev, v2_prev, q1, q2, qd, qd', qd''): a
// fresh state primed through set_estimator with q_prev and the velocity estimates v_prev,
// adaptive estimate a[i], one step_reference(q1, q2, [qd, qd', qd'']); records as
// batch_step_full and the velocity estimates after the step in v (n x 2).
template <class Controller>
long batch_step_measured(const typename Controller::params *params, long n,
                         const typename Controller::real *m, const typename Controller::real *a,
                         typename Controller::real *tau_unsat, typename Controller::real *tau,
                         typename Controller::real *a_next, typename Controller::real *v,
                         uint32_t *status) {
  using real = typename Controller::real;
  constexpr int na = Controller::num_adaptive;
  constexpr int ne = Controller::num_encoders;
  constexpr int width = 3 * ne + Controller::num_ref;  // q_prev, v_prev, q, ref
  if (params == nullptr || n < 0 || (n > 0 && m == nullptr) || (na > 0 && n > 0 && a == nullptr)) {
    return IWP_RUN_BAD_OPTIONS;
  }
  typename Controller::state state;
  if (Controller::init(&state, params) != 0u) {
    return IWP_RUN_BAD_PARAMS;
  }
  for (long i = 0; i < n; ++i) {
    const real *row = m + width * i;
    typename Controller::output out{};
    uint32_t st = fresh_state<Controller>(state, params, na > 0 ? a + i * na : nullptr);
    if (st == 0u) st = Controller::set_estimator(&state, row, row + ne);
    if (st == 0u) st = Controller::step_reference(&state, row[2 * ne], row[2 * ne + 1], row + 2 * ne + 2, &out);
    record_row<Controller>(i, state, out, st, tau_unsat, tau, a_next, status);
    if (v != nullptr) {
      real q_prev[ne];
      Controller::estimator(&state, q_prev, v + ne * i);
    }
  }
  return n;
}

}  // namespace iwp

// The adaptive-state functions of a traits struct: HAS_ADAPTIVE 1 forwards to PREFIX_adaptive
// and PREFIX_set_adaptive, 0 declares none (the generated header has none when NUM_ADAPTIVE == 0).
#define IWP_SIM_ADAPTIVE_1(PREFIX)                                                                 \
  static void adaptive(const state *s, real *estimate) { PREFIX##_adaptive(s, estimate); }         \
  static uint32_t set_adaptive(state *s, const real *estimate) {                                   \
    return PREFIX##_set_adaptive(s, estimate);                                                     \
  }
#define IWP_SIM_ADAPTIVE_0(PREFIX)

// A traits struct NAME for the generated controller PREFIX (e.g. iwp_rac_f32) whose macros
// start with UPPER (e.g. IWP_RAC_F32). HAS_ADAPTIVE (0 or 1) is checked against UPPER_NUM_ADAPTIVE.
// Only the header's public functions are used: the state's fields stay private.
#define IWP_SIM_CONTROLLER(NAME, PREFIX, UPPER, HAS_ADAPTIVE)                                      \
  struct NAME {                                                                                   \
    using real = PREFIX##_real;                                                                   \
    using params = PREFIX##_params;                                                               \
    using state = PREFIX##_state;                                                                 \
    using output = PREFIX##_output;                                                               \
    static constexpr int num_adaptive = UPPER##_NUM_ADAPTIVE;                                     \
    static constexpr int num_state = UPPER##_NUM_STATE;                                           \
    static constexpr int num_ref = UPPER##_NUM_REF;                                               \
    static constexpr int num_encoders = UPPER##_NUM_ENCODERS;                                     \
    static constexpr uint32_t fault_mask = UPPER##_FAULT_MASK;                                    \
    static constexpr uint32_t saturated_bit = UPPER##_STATUS_SATURATED;                           \
    static_assert((num_adaptive > 0) == (HAS_ADAPTIVE != 0),                                      \
                  #PREFIX ": HAS_ADAPTIVE disagrees with " #UPPER "_NUM_ADAPTIVE");               \
    static uint32_t init(state *s, const params *p) { return PREFIX##_init(s, p); }               \
    static uint32_t step(state *s, real q1, real q2, real t, output *out) {                       \
      return PREFIX##_step(s, q1, q2, t, out);                                                    \
    }                                                                                             \
    static uint32_t step_reference(state *s, real q1, real q2, const real *ref, output *out) {    \
      return PREFIX##_step_reference(s, q1, q2, ref, out);                                        \
    }                                                                                             \
    static uint32_t step_full(state *s, const real *x, output *out) {                             \
      return PREFIX##_step_full(s, x, out);                                                       \
    }                                                                                             \
    static void reference(const params *p, real t, real *ref) { PREFIX##_reference(p, t, ref); }  \
    static uint32_t set_estimator(state *s, const real *q_prev, const real *dq_est) {             \
      return PREFIX##_set_estimator(s, q_prev, dq_est);                                           \
    }                                                                                             \
    static void estimator(const state *s, real *q_prev, real *dq_est) {                           \
      PREFIX##_estimator(s, q_prev, dq_est);                                                      \
    }                                                                                             \
    IWP_SIM_ADAPTIVE_##HAS_ADAPTIVE(PREFIX)                                                       \
  }

#endif  // IWP_SIM_HPP
