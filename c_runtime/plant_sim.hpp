// SPDX-License-Identifier: BSD-3-Clause
// iwp-codegen simulator for any plant: C++17, header-only, sized by the plant's dimensions.
//
// The same loop as iwp_sim.hpp (the IWP's, kept as it is so that the IWP's kit stays
// byte-identical), written once for every PlantModel: the plant comes in through the generated
// sim/plant_sim_abi.h (PLANT_SIM_NUM_STATE, plant_sim_options, plant_sim_rk4_period,
// plant_sim_measure: codegen/plant_kernels.py), a controller through PLANT_SIM_CONTROLLER below.
// No heap (Eigen fixed-size types only; the build defines EIGEN_NO_MALLOC), no recursion, no
// virtual calls. A period: measure (encoders, or the true state when ideal), the controller's
// step, 0 V on a fault or a non-finite output, record, integrate under the held input (ZOH).
#ifndef PLANT_SIM_HPP
#define PLANT_SIM_HPP

#include <Eigen/Core>

#include <cmath>
#include <cstdint>

#include "plant_sim_abi.h"

namespace plant_sim {

constexpr int NQ = PLANT_SIM_NUM_Q;
constexpr int NX = PLANT_SIM_NUM_STATE;
constexpr int NENC = PLANT_SIM_NUM_ENCODERS;
using State = Eigen::Matrix<double, NX, 1>;  // x = [q, q'], passive coordinates first

inline bool finite(double v) { return std::isfinite(v); }

inline bool valid_options(const plant_sim_options *opt, long n_steps) {
  return opt != nullptr && n_steps >= 0 && PLANT_SIM_OPTIONS_VALID(opt, finite);
}

inline State initial_state(const plant_sim_options &opt) {
  State x;
  for (int i = 0; i < NX; ++i) x[i] = opt.x0[i];
  return x;
}

// Open loop: q, dq (n_steps x NQ) the true coordinates and speeds at t_k, qm (n_steps x NENC)
// what the encoders report; then tau[k] held over [t_k, t_k + period). Any output may be NULL.
inline long open_loop(const plant_sim_options *opt, const double *tau, long n_steps, double *q,
                      double *dq, double *qm) {
  if (!valid_options(opt, n_steps) || (n_steps > 0 && tau == nullptr)) return PLANT_RUN_BAD_OPTIONS;
  for (long k = 0; k < n_steps; ++k) {
    if (!finite(tau[k])) return PLANT_RUN_BAD_OPTIONS;
  }
  State x = initial_state(*opt);
  for (long k = 0; k < n_steps; ++k) {
    for (int i = 0; i < NQ; ++i) {
      if (q != nullptr) q[NQ * k + i] = x[i];
      if (dq != nullptr) dq[NQ * k + i] = x[NQ + i];
    }
    if (qm != nullptr) plant_sim_measure(opt, x.data(), qm + NENC * k);
    plant_sim_rk4_period(opt, x.data(), tau[k]);
  }
  return n_steps;
}

// n_runs open loops in one call: run i with opts[i] and tau + i n_steps, into the i-th block of
// each output; codes[i] its return.
inline long open_loop_batch(const plant_sim_options *opts, long n_runs, const double *tau,
                            long n_steps, double *q, double *dq, double *qm, long *codes) {
  if (opts == nullptr || codes == nullptr || n_runs < 0 || n_steps < 0 || (n_runs > 0 && tau == nullptr)) {
    return PLANT_RUN_BAD_OPTIONS;
  }
  for (long i = 0; i < n_runs; ++i) {
    auto at = [&](double *base, long width) { return base == nullptr ? nullptr : base + i * n_steps * width; };
    codes[i] = open_loop(opts + i, tau + i * n_steps, n_steps, at(q, NQ), at(dq, NQ), at(qm, NENC));
  }
  return n_runs;
}

// The outcome of one closed loop the experiment's metrics need (as iwp_sim.hpp's Summary).
struct Summary {
  double lo, hi;
  double *y_window, *tau_window;
  long count = 0;
  double e1_max = -1.0;
  double actuated_peak = -1.0;  // max |speed| of the actuated coordinate over the run
  long saturated = 0, faults = 0;
  bool finite = true;

  static void raise_to(double &m, double a) {
    if (a > m || a != a) {
      if (m == m) m = a;
    }
  }
  template <class Real>
  void adaptive(const Real *a, int n) {
    Real zero = 0;
    for (int i = 0; i < n; ++i) zero += a[i] - a[i];
    finite = finite && zero == Real(0);
  }
  void period(double t, const State &x, double qd, double y, double tau, uint32_t status,
              uint32_t saturated_bit, uint32_t fault_mask) {
    double zero = ((t - t) + (qd - qd)) + ((y - y) + (tau - tau));
    for (int i = 0; i < NX; ++i) zero += x[i] - x[i];
    finite = finite && zero == 0.0;
    raise_to(actuated_peak, std::fabs(x[PLANT_SIM_ACTUATED_SPEED]));
    saturated += (status & saturated_bit) != 0u;
    faults += (status & fault_mask) != 0u;
    if (t >= lo && t <= hi) {
      raise_to(e1_max, std::fabs(y));
      if (y_window != nullptr) y_window[count] = y;
      if (tau_window != nullptr) tau_window[count] = tau;
      ++count;
    }
  }
  double e1_max_or_nan() const { return count > 0 ? e1_max : std::nan(""); }
  double peak_or_nan(long n_steps) const { return n_steps > 0 ? actuated_peak : std::nan(""); }
};

// The closed loop for n_steps periods; Controller is a PLANT_SIM_CONTROLLER traits struct. The
// controllers' full state is [passive q, q', qd, qd', qd''] (the IWP's and the Furuta's layout).
template <class Controller>
long run(const plant_sim_options *opt, const typename Controller::params *params, long n_steps,
         const plant_sim_log *log, Summary *summary = nullptr) {
  using real = typename Controller::real;
  constexpr int na = Controller::num_adaptive;
  static_assert(Controller::num_encoders == NENC, "the controller reads another number of encoders");
  static_assert(NENC == 2, "the controllers' step takes two encoder angles");
  static_assert(Controller::num_state == 1 + NQ + Controller::num_ref,
                "the controller's full state is not [q1, q', reference]");
  if (params == nullptr || log == nullptr || !valid_options(opt, n_steps)) return PLANT_RUN_BAD_OPTIONS;
  typename Controller::state state;
  if (Controller::init(&state, params) != 0u) return PLANT_RUN_BAD_PARAMS;
  const bool ideal = opt->ideal_measurement != 0;
  const plant_sim_log lg = *log;
  State x = initial_state(*opt);
  for (long k = 0; k < n_steps; ++k) {
    const double t = opt->t0 + static_cast<double>(k) * opt->period;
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
      real full[Controller::num_state];
      full[0] = static_cast<real>(x[0]);
      for (int i = 0; i < NQ; ++i) full[1 + i] = static_cast<real>(x[NQ + i]);
      for (int i = 0; i < Controller::num_ref; ++i) full[1 + NQ + i] = ref[i];
      status = Controller::step_full(&state, full, &out);
    } else {
      double qm[NENC];
      plant_sim_measure(opt, x.data(), qm);
      status = Controller::step(&state, static_cast<real>(qm[0]), static_cast<real>(qm[1]),
                                static_cast<real>(t), &out);
    }
    double tau = static_cast<double>(out.tau);
    if ((status & Controller::fault_mask) != 0u || !finite(tau)) tau = 0.0;  // 0 V on a fault
    const double qd = static_cast<double>(out.x[1 + NQ]);
    const double y = qd - x[0];
    if (lg.t != nullptr) lg.t[k] = t;
    for (int i = 0; i < NQ; ++i) {
      if (lg.q != nullptr) lg.q[NQ * k + i] = x[i];
      if (lg.dq != nullptr) lg.dq[NQ * k + i] = x[NQ + i];
    }
    if (lg.qd != nullptr) lg.qd[k] = qd;
    if (lg.y != nullptr) lg.y[k] = y;
    if (lg.tau != nullptr) lg.tau[k] = tau;
    if (lg.status != nullptr) lg.status[k] = status;
    if (summary != nullptr) {
      summary->period(t, x, qd, y, tau, status, Controller::saturated_bit, Controller::fault_mask);
    }
    plant_sim_rk4_period(opt, x.data(), tau);
  }
  return n_steps;
}

inline plant_sim_log log_of_run(const plant_sim_log *log, long i, long n_steps, int num_adaptive) {
  plant_sim_log one{};
  if (log == nullptr) return one;
  auto at = [&](double *base, long width) { return base == nullptr ? nullptr : base + i * n_steps * width; };
  one.t = at(log->t, 1);
  one.q = at(log->q, NQ);
  one.dq = at(log->dq, NQ);
  one.qd = at(log->qd, 1);
  one.y = at(log->y, 1);
  one.tau = at(log->tau, 1);
  one.adaptive = at(log->adaptive, num_adaptive);
  one.status = log->status == nullptr ? nullptr : log->status + i * n_steps;
  return one;
}

// n_runs closed loops in one call (as iwp_sim.hpp's run_batch).
template <class Controller>
long run_batch(const plant_sim_options *opts, const typename Controller::params *params,
               long params_stride, long n_runs, long n_steps, const plant_sim_log *logs,
               const plant_sim_summary *summary, long *codes) {
  if (opts == nullptr || params == nullptr || codes == nullptr || n_runs < 0 || n_steps < 0 ||
      (params_stride != 0 && params_stride != 1)) {
    return PLANT_RUN_BAD_OPTIONS;
  }
  for (long i = 0; i < n_runs; ++i) {
    const plant_sim_log log = log_of_run(logs, i, n_steps, Controller::num_adaptive);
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
    if (summary->PLANT_SIM_ACTUATED_PEAK_FIELD != nullptr) summary->PLANT_SIM_ACTUATED_PEAK_FIELD[i] = s.peak_or_nan(n_steps);
    if (summary->saturated != nullptr) summary->saturated[i] = s.saturated;
    if (summary->faults != nullptr) summary->faults[i] = s.faults;
    if (summary->finite != nullptr) summary->finite[i] = s.finite ? 1u : 0u;
  }
  return n_runs;
}

}  // namespace plant_sim

#define PLANT_SIM_ADAPTIVE_1(PREFIX)                                                               \
  static void adaptive(const state *s, real *estimate) { PREFIX##_adaptive(s, estimate); }         \
  static uint32_t set_adaptive(state *s, const real *estimate) {                                   \
    return PREFIX##_set_adaptive(s, estimate);                                                     \
  }
#define PLANT_SIM_ADAPTIVE_0(PREFIX)

// A traits struct NAME for the generated controller PREFIX (e.g. furuta_pid_f32), macros UPPER.
#define PLANT_SIM_CONTROLLER(NAME, PREFIX, UPPER, HAS_ADAPTIVE)                                    \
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
    static_assert((num_adaptive > 0) == (HAS_ADAPTIVE != 0), #PREFIX ": HAS_ADAPTIVE disagrees"); \
    static uint32_t init(state *s, const params *p) { return PREFIX##_init(s, p); }               \
    static uint32_t step(state *s, real q1, real q2, real t, output *out) {                       \
      return PREFIX##_step(s, q1, q2, t, out);                                                    \
    }                                                                                             \
    static uint32_t step_full(state *s, const real *x, output *out) {                             \
      return PREFIX##_step_full(s, x, out);                                                       \
    }                                                                                             \
    static void reference(const params *p, real t, real *ref) { PREFIX##_reference(p, t, ref); }  \
    PLANT_SIM_ADAPTIVE_##HAS_ADAPTIVE(PREFIX)                                                     \
  }

#endif  // PLANT_SIM_HPP
