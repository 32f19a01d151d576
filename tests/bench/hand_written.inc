/* Straightforward hand-written C of the four controllers' step, the yardstick of `make bench`
 * (issue 10): written from the paper and docs/paper_notes.md, not from the generated code. It
 * uses the generated headers' parameter, state and output structs, so both sides do the same
 * memory work, and has the generated step's semantics (see generated/<c>/iwp_<c>_<p>.h):
 *   reference (69) at t; estimator: readings finite and within +-max_angle, steps within
 *   max speed x dt, dt = T (1 + consecutive faults), backward difference then v += a (raw - v);
 *   after reprime_after_faults consecutive faults the reading re-primes (v = 0, STATUS_REPRIMED);
 *   tracking y = qd - q1, y', s = alpha y + y' (19), (20); the law; saturation |tau| <=
 *   saturation; adaptation forward Euler at T (a compensated sum in float); a fault (non-finite
 *   input, angle range, encoder jump, non-finite law, increment or estimate) gives 0 V and
 *   commits nothing (estimator and adaptive states as before, one more consecutive fault).
 * The checks are the generated step's, in their leanest form (issue 26: no more, no fewer): the
 *   velocity estimates untested (finite by the jump bound), one finiteness test of each new
 *   estimate in double, of the compensations' sum in float (any Inf or NaN makes it non-finite,
 *   finite ones cannot overflow it), and one fault branch after the adaptive loop.
 * Included by hand_written_f32.c and hand_written_f64.c, which define:
 *   R (the real type), P (f32 or f64), UP (F32 or F64), SIN, COS, TANH, FABS, ZERO, ONE,
 *   COMPENSATED (1: the state carries adaptive_comp). */

#define GLUE3_(a, b, c) a##b##c
#define GLUE3(a, b, c) GLUE3_(a, b, c)
#define TYPE(c, suffix) GLUE3(iwp_##c##_, P, suffix)
#define BIT(c, name) GLUE3(IWP_##c##_, UP, name)
#define HW(c) GLUE3(hw_##c##_, P, _step)

static int hw_finite(R v)
{
  R d = v - v;
  return d == d;
}

#if COMPENSATED
/* Kahan's compensated sum (float only: T Gamma Phi s is ~1e-9 against estimates ~0.2): *comp
 * carries what the last addition lost into the next one, and *sum is the estimate. */
static void hw_add(R *sum, R *comp, R increment)
{
  const R y = increment - *comp;
  const R total = *sum + y;
  *comp = (total - *sum) - y;
  *sum = total;
}
#endif

/* The steps share everything before the law: reference (69), estimator, tracking. On a
 * measurement fault it returns from the step; v holds the velocity estimates to commit. */
#define HW_MEASURE(CU)                                                                        \
  const R wt = p->ref_frequency * t;                                                          \
  const R sw = SIN(wt);                                                                       \
  const R aw = p->ref_amplitude * p->ref_frequency;                                           \
  R x[6];                                                                                     \
  R v0 = s->dq_est[0], v1 = s->dq_est[1];                                                     \
  R y, dy, sv, tau;                                                                           \
  uint32_t status = 0u;                                                                       \
  x[0] = q1;                                                                                  \
  x[1] = v0;                                                                                  \
  x[2] = v1;                                                                                  \
  x[3] = p->ref_amplitude * sw + p->ref_offset;                                               \
  x[4] = aw * COS(wt);                                                                        \
  x[5] = -(aw * p->ref_frequency) * sw;                                                       \
  out->tau = out->tau_unsaturated = out->y = out->dy = out->s = ZERO;                         \
  hw_copy_x(out->x, x);                                                                       \
  if (!s->initialised) {                                                                      \
    return BIT(CU, _FAULT_NOT_INITIALISED);                                                   \
  }                                                                                           \
  if (!hw_finite(q1)) {                                                                       \
    return hw_fault(&s->consecutive_faults, BIT(CU, _FAULT_NONFINITE_INPUT));                 \
  }                                                                                           \
  if (FABS(q1) > p->max_angle) {                                                              \
    return hw_fault(&s->consecutive_faults, BIT(CU, _FAULT_ANGLE_RANGE));                     \
  }                                                                                           \
  if (!hw_finite(q2)) {                                                                       \
    return hw_fault(&s->consecutive_faults, BIT(CU, _FAULT_NONFINITE_INPUT));                 \
  }                                                                                           \
  if (FABS(q2) > p->max_angle) {                                                              \
    return hw_fault(&s->consecutive_faults, BIT(CU, _FAULT_ANGLE_RANGE));                     \
  }                                                                                           \
  if (s->primed && s->consecutive_faults >= p->reprime_after_faults) {                        \
    /* K consecutive faults: re-prime here, the velocity estimates from 0 (the contract's) */ \
    v0 = v1 = ZERO;                                                                           \
    x[1] = out->x[1] = ZERO;                                                                  \
    x[2] = out->x[2] = ZERO;                                                                  \
    status = BIT(CU, _STATUS_REPRIMED);                                                       \
  } else if (s->primed) {                                                                     \
    const R dt = p->period * (ONE + (R)s->consecutive_faults);                                \
    const R d1 = q1 - s->q_prev[0];                                                           \
    const R d2 = q2 - s->q_prev[1];                                                           \
    if (FABS(d1) > p->max_pendulum_speed * dt || FABS(d2) > p->max_wheel_speed * dt) {        \
      return hw_fault(&s->consecutive_faults, BIT(CU, _FAULT_ENCODER_JUMP));                  \
    }                                                                                         \
    v0 += s->lowpass_gain * (d1 / dt - v0);                                                   \
    v1 += s->lowpass_gain * (d2 / dt - v1);                                                   \
    x[1] = out->x[1] = v0;                                                                    \
    x[2] = out->x[2] = v1;                                                                    \
  }                                                                                           \
  /* v0, v1 need no test: committed finite, and each step bounded by max speed x dt */          \
  if (!hw_finite(x[3]) || !hw_finite(x[4]) || !hw_finite(x[5])) {                             \
    return hw_fault(&s->consecutive_faults, BIT(CU, _FAULT_NONFINITE_INPUT));                 \
  }                                                                                           \
  y = x[3] - q1;                                                                              \
  dy = x[4] - v0;                                                                             \
  sv = p->alpha * y + dy;                                                                     \
  out->y = y;                                                                                 \
  out->dy = dy;                                                                               \
  out->s = sv

/* The law's value tau: non-finite is a fault, else saturate. */
#define HW_SATURATE(CU)                                                                       \
  out->tau_unsaturated = tau;                                                                 \
  if (!hw_finite(tau)) {                                                                      \
    return hw_fault(&s->consecutive_faults, BIT(CU, _FAULT_NONFINITE_OUTPUT));                \
  }                                                                                           \
  out->tau = tau;                                                                             \
  if (tau > p->saturation) {                                                                  \
    out->tau = p->saturation;                                                                 \
    status |= BIT(CU, _STATUS_SATURATED);                                                     \
  } else if (tau < -p->saturation) {                                                          \
    out->tau = -p->saturation;                                                                \
    status |= BIT(CU, _STATUS_SATURATED);                                                     \
  }

/* A good step commits the reading and the velocity estimates. */
#define HW_COMMIT_ESTIMATOR()                                                                 \
  s->q_prev[0] = q1;                                                                          \
  s->q_prev[1] = q2;                                                                          \
  s->dq_est[0] = v0;                                                                          \
  s->dq_est[1] = v1;                                                                          \
  s->primed = 1u;                                                                             \
  s->consecutive_faults = 0u

static void hw_copy_x(R dst[6], const R x[6])
{
  int i;
  for (i = 0; i < 6; ++i) {
    dst[i] = x[i];
  }
}

static uint32_t hw_fault(uint32_t *consecutive_faults, uint32_t bit)
{
  if (*consecutive_faults < UINT32_MAX) {
    *consecutive_faults += 1u;
  }
  return bit;
}

static R hw_sign(R v)
{
  return v > ZERO ? ONE : (v < ZERO ? -ONE : ZERO);
}

#if COMPENSATED
#define HW_ESTIMATE(s, i) ((s)->adaptive[i])
/* next, next_comp: the adaptive state after adding inc to element i */
#define HW_NEXT(s, i, inc)                                                                    \
  next[i] = (s)->adaptive[i];                                                                 \
  next_comp[i] = (s)->adaptive_comp[i];                                                       \
  hw_add(&next[i], &next_comp[i], (inc))
#define HW_NEXT_FINITE(i) hw_finite(next_comp[i])
#define HW_COMMIT(s, i) ((s)->adaptive[i] = next[i], (s)->adaptive_comp[i] = next_comp[i])
#define HW_NEXT_DECLARE(n) R next[n], next_comp[n]; R lost = ZERO
/* the adaptive loop's finiteness test: the compensations summed, one test after the loop */
#define HW_NEXT_CHECK(i) (lost += next_comp[i])
#define HW_NEXT_BAD() (!hw_finite(lost))
#else
#define HW_ESTIMATE(s, i) ((s)->adaptive[i])
#define HW_NEXT(s, i, inc) next[i] = (s)->adaptive[i] + (inc)
#define HW_NEXT_FINITE(i) hw_finite(next[i])
#define HW_COMMIT(s, i) ((s)->adaptive[i] = next[i])
#define HW_NEXT_DECLARE(n) R next[n]; int bad = 0
#define HW_NEXT_CHECK(i) (bad |= !HW_NEXT_FINITE(i))
#define HW_NEXT_BAD() (bad)
#endif

/* PID (67): tau = -kp y - ki z - kd y', z' = y; with conditional_integration z is frozen while
 * saturated and integrating would go further in. */
uint32_t HW(pid)(TYPE(pid, _state) *s, R q1, R q2, R t, TYPE(pid, _output) *out)
{
  const TYPE(pid, _params) *p = &s->params;
  R inc;
  HW_NEXT_DECLARE(1);
  HW_MEASURE(PID);
  tau = -(p->kp * y + p->ki * HW_ESTIMATE(s, 0) + p->kd * dy);
  HW_SATURATE(PID);
  inc = p->period * y;
  if (p->conditional_integration != 0u &&
      ((tau > p->saturation && inc < ZERO) || (tau < -p->saturation && inc > ZERO))) {
    inc = ZERO;
  }
  HW_NEXT(s, 0, inc);
  HW_NEXT_CHECK(0);
  if (HW_NEXT_BAD()) { /* a non-finite increment makes it non-finite too */
    out->tau = ZERO;
    return hw_fault(&s->consecutive_faults, BIT(PID, _FAULT_NONFINITE_OUTPUT));
  }
  HW_COMMIT_ESTIMATOR();
  HW_COMMIT(s, 0);
  return status;
}

/* Model-based (22) with the known theta. */
uint32_t HW(model_based)(TYPE(model_based, _state) *s, R q1, R q2, R t,
                         TYPE(model_based, _output) *out)
{
  const TYPE(model_based, _params) *p = &s->params;
  HW_MEASURE(MODEL_BASED);
  tau = -p->kp * y - p->kd * dy - p->delta * hw_sign(sv) - p->theta[0] * x[5] - p->theta[1] * v0 +
        p->theta[2] * v1 + p->theta[3] * p->gravity * SIN(q1);
  HW_SATURATE(MODEL_BASED);
  HW_COMMIT_ESTIMATOR();
  return status;
}

/* RAC (51) with Phi of (59), adaptation theta_hat' = + Gamma Phi^T s (63, sign per the notes). */
uint32_t HW(rac)(TYPE(rac, _state) *s, R q1, R q2, R t, TYPE(rac, _output) *out)
{
  const TYPE(rac, _params) *p = &s->params;
  R phi[4];
  int i;
  HW_NEXT_DECLARE(4);
  HW_MEASURE(RAC);
  phi[0] = x[5];
  phi[1] = v0;
  phi[2] = -v1;
  phi[3] = -p->gravity * SIN(q1);
  tau = -p->kp * y - p->kd * dy - p->delta * hw_sign(sv);
  for (i = 0; i < 4; ++i) {
    tau -= phi[i] * HW_ESTIMATE(s, i);
  }
  HW_SATURATE(RAC);
  for (i = 0; i < 4; ++i) {
    const R inc = p->period * (p->gamma[i] * phi[i] * sv);
    HW_NEXT(s, i, inc);
    HW_NEXT_CHECK(i);
  }
  if (HW_NEXT_BAD()) { /* one test after the loop, as the generated step: a fault is rare */
    out->tau = ZERO;
    return hw_fault(&s->consecutive_faults, BIT(RAC, _FAULT_NONFINITE_OUTPUT));
  }
  HW_COMMIT_ESTIMATOR();
  for (i = 0; i < 4; ++i) {
    HW_COMMIT(s, i);
  }
  return status;
}

/* NNC (39), (40), (43): sigma = tanh(V^T [1, q1, q1', q2', qd'']), f_hat = W^T sigma,
 * W' = N sigma s - kappa |s| N W. V is 5 x L row-major (row 0: thresholds). */
#define HW_L 10
uint32_t HW(nnc)(TYPE(nnc, _state) *s, R q1, R q2, R t, TYPE(nnc, _output) *out)
{
  const TYPE(nnc, _params) *p = &s->params;
  R sigma[HW_L];
  R w[HW_L];
  R abs_s;
  int i;
  HW_NEXT_DECLARE(HW_L);
  HW_MEASURE(NNC);
  tau = -p->kp * y - p->kd * dy - p->delta * hw_sign(sv);
  for (i = 0; i < HW_L; ++i) {
    sigma[i] = TANH(p->v[i] + q1 * p->v[HW_L + i] + v0 * p->v[2 * HW_L + i] +
                    v1 * p->v[3 * HW_L + i] + x[5] * p->v[4 * HW_L + i]);
    w[i] = HW_ESTIMATE(s, i);
    tau -= w[i] * sigma[i];
  }
  HW_SATURATE(NNC);
  abs_s = FABS(sv);
  for (i = 0; i < HW_L; ++i) {
    const R inc = p->period * (p->n_gain[i] * (sigma[i] * sv - p->kappa * abs_s * w[i]));
    HW_NEXT(s, i, inc);
    HW_NEXT_CHECK(i);
  }
  if (HW_NEXT_BAD()) {
    out->tau = ZERO;
    return hw_fault(&s->consecutive_faults, BIT(NNC, _FAULT_NONFINITE_OUTPUT));
  }
  HW_COMMIT_ESTIMATOR();
  for (i = 0; i < HW_L; ++i) {
    HW_COMMIT(s, i);
  }
  return status;
}
