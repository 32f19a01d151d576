/* Straightforward hand-written C of the four controllers' step, the yardstick of `make bench`
 * (issue 10): written from the paper and docs/paper_notes.md, not from the generated code. It
 * uses the generated headers' parameter, state and output structs, so both sides do the same
 * memory work, and has the generated step's semantics (see generated/<c>/iwp_<c>_<p>.h):
 *   estimator: backward difference over dt = T (1 + consecutive faults), then v += a (raw - v);
 *   reference (69); tracking y = qd - q1, y', s = alpha y + y' (19), (20);
 *   the law; saturation |tau| <= saturation; adaptation forward Euler at T (a compensated sum
 *   in float); faults: a non-finite input, an encoder jump, a non-finite law or increment give
 *   0 V and leave the adaptive states untouched.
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
/* Neumaier's compensated sum (float only: T Gamma Phi s is ~1e-9 against estimates ~0.2). */
static void hw_add(R *sum, R *comp, R increment)
{
  R total = *sum + increment;
  if (FABS(*sum) >= FABS(increment)) {
    *comp += (*sum - total) + increment;
  } else {
    *comp += (increment - total) + *sum;
  }
  *sum = total;
}
#endif

/* Everything the four controllers share before the law: the velocity estimator and the
 * reference (69). Returns 0 or a fault bit (the caller's controller has the same bit values,
 * codegen.controllers declares them once for all). x = [q1, q1', q2', qd, qd', qd'']. */
#define HW_MEASURE(C, CU)                                                                     \
  R x[6];                                                                                     \
  R y, dy, sv, tau;                                                                           \
  unsigned status = 0u;                                                                       \
  {                                                                                           \
    const R wt = p->ref_frequency * t;                                                        \
    const R sw = SIN(wt);                                                                     \
    const R aw = p->ref_amplitude * p->ref_frequency;                                         \
    x[0] = q1;                                                                                \
    x[3] = p->ref_amplitude * sw + p->ref_offset;                                             \
    x[4] = aw * COS(wt);                                                                      \
    x[5] = -(aw * p->ref_frequency) * sw;                                                     \
  }                                                                                           \
  out->tau = out->tau_unsaturated = out->y = out->dy = out->s = ZERO;                         \
  if (!s->initialised) {                                                                      \
    x[1] = s->dq_est[0];                                                                      \
    x[2] = s->dq_est[1];                                                                      \
    hw_copy_x(out->x, x);                                                                     \
    return BIT(CU, _FAULT_NOT_INITIALISED);                                                   \
  }                                                                                           \
  if (!hw_finite(q1) || !hw_finite(q2) || !hw_finite(x[3]) || !hw_finite(x[4]) ||             \
      !hw_finite(x[5])) {                                                                     \
    x[1] = s->dq_est[0];                                                                      \
    x[2] = s->dq_est[1];                                                                      \
    hw_copy_x(out->x, x);                                                                     \
    s->consecutive_faults += 1u;                                                              \
    return BIT(CU, _FAULT_NONFINITE_INPUT);                                                   \
  }                                                                                           \
  {                                                                                           \
    const R dt = p->period * (ONE + (R)s->consecutive_faults);                                \
    if (s->primed) {                                                                          \
      const R d1 = q1 - s->q_prev[0];                                                         \
      const R d2 = q2 - s->q_prev[1];                                                         \
      if (FABS(d1) > p->max_pendulum_speed * dt || FABS(d2) > p->max_wheel_speed * dt) {      \
        x[1] = s->dq_est[0];                                                                  \
        x[2] = s->dq_est[1];                                                                  \
        hw_copy_x(out->x, x);                                                                 \
        s->consecutive_faults += 1u;                                                          \
        return BIT(CU, _FAULT_ENCODER_JUMP);                                                  \
      }                                                                                       \
      s->dq_est[0] += s->lowpass_gain * (d1 / dt - s->dq_est[0]);                             \
      s->dq_est[1] += s->lowpass_gain * (d2 / dt - s->dq_est[1]);                             \
    }                                                                                         \
  }                                                                                           \
  s->primed = 1;                                                                              \
  s->q_prev[0] = q1;                                                                          \
  s->q_prev[1] = q2;                                                                          \
  s->consecutive_faults = 0u;                                                                 \
  x[1] = s->dq_est[0];                                                                        \
  x[2] = s->dq_est[1];                                                                        \
  hw_copy_x(out->x, x);                                                                       \
  if (!hw_finite(x[1]) || !hw_finite(x[2])) {                                                 \
    return BIT(CU, _FAULT_NONFINITE_INPUT);                                                   \
  }                                                                                           \
  y = x[3] - x[0];                                                                            \
  dy = x[4] - x[1];                                                                           \
  sv = p->alpha * y + dy;                                                                     \
  out->y = y;                                                                                 \
  out->dy = dy;                                                                               \
  out->s = sv

/* The law's value tau: non-finite is a fault, else saturate. */
#define HW_SATURATE(CU)                                                                       \
  out->tau_unsaturated = tau;                                                                 \
  if (!hw_finite(tau)) {                                                                      \
    return BIT(CU, _FAULT_NONFINITE_OUTPUT);                                                  \
  }                                                                                           \
  out->tau = tau;                                                                             \
  if (tau > p->saturation) {                                                                  \
    out->tau = p->saturation;                                                                 \
    status = BIT(CU, _STATUS_SATURATED);                                                      \
  } else if (tau < -p->saturation) {                                                          \
    out->tau = -p->saturation;                                                                \
    status = BIT(CU, _STATUS_SATURATED);                                                      \
  }

static void hw_copy_x(R dst[6], const R x[6])
{
  int i;
  for (i = 0; i < 6; ++i) {
    dst[i] = x[i];
  }
}

static R hw_sign(R v)
{
  return v > ZERO ? ONE : (v < ZERO ? -ONE : ZERO);
}

#if COMPENSATED
#define HW_ESTIMATE(s, i) ((s)->adaptive[i] + (s)->adaptive_comp[i])
#define HW_UPDATE(s, i, inc) hw_add(&(s)->adaptive[i], &(s)->adaptive_comp[i], (inc))
#else
#define HW_ESTIMATE(s, i) ((s)->adaptive[i])
#define HW_UPDATE(s, i, inc) ((s)->adaptive[i] += (inc))
#endif

/* PID (67): tau = -kp y - ki z - kd y', z' = y, z frozen while saturated against y. */
unsigned HW(pid)(TYPE(pid, _state) *s, const TYPE(pid, _params) *p, R q1, R q2, R t,
                 TYPE(pid, _output) *out)
{
  R inc;
  HW_MEASURE(pid, PID);
  tau = -(p->kp * y + p->ki * HW_ESTIMATE(s, 0) + p->kd * dy);
  HW_SATURATE(PID);
  inc = p->period * y;
  if (!hw_finite(inc)) {
    out->tau = ZERO;
    return BIT(PID, _FAULT_NONFINITE_OUTPUT);
  }
  if ((tau > p->saturation && inc < ZERO) || (tau < -p->saturation && inc > ZERO)) {
    inc = ZERO;
  }
  HW_UPDATE(s, 0, inc);
  return status;
}

/* Model-based (22) with the known theta. */
unsigned HW(model_based)(TYPE(model_based, _state) *s, const TYPE(model_based, _params) *p, R q1,
                         R q2, R t, TYPE(model_based, _output) *out)
{
  HW_MEASURE(model_based, MODEL_BASED);
  tau = -p->kp * y - p->kd * dy - p->delta * hw_sign(sv) - p->theta[0] * x[5] - p->theta[1] * x[1] +
        p->theta[2] * x[2] + p->theta[3] * p->gravity * SIN(q1);
  HW_SATURATE(MODEL_BASED);
  return status;
}

/* RAC (51) with Phi of (59), adaptation theta_hat' = + Gamma Phi^T s (63, sign per the notes). */
unsigned HW(rac)(TYPE(rac, _state) *s, const TYPE(rac, _params) *p, R q1, R q2, R t,
                 TYPE(rac, _output) *out)
{
  R phi[4];
  R inc[4];
  int i;
  HW_MEASURE(rac, RAC);
  phi[0] = x[5];
  phi[1] = x[1];
  phi[2] = -x[2];
  phi[3] = -p->gravity * SIN(q1);
  tau = -p->kp * y - p->kd * dy - p->delta * hw_sign(sv);
  for (i = 0; i < 4; ++i) {
    tau -= phi[i] * HW_ESTIMATE(s, i);
  }
  HW_SATURATE(RAC);
  for (i = 0; i < 4; ++i) {
    inc[i] = p->period * (p->gamma[i] * phi[i] * sv);
    if (!hw_finite(inc[i])) {
      out->tau = ZERO;
      return BIT(RAC, _FAULT_NONFINITE_OUTPUT);
    }
  }
  for (i = 0; i < 4; ++i) {
    HW_UPDATE(s, i, inc[i]);
  }
  return status;
}

/* NNC (39), (40), (43): sigma = tanh(V^T [1, q1, q1', q2', qd'']), f_hat = W^T sigma,
 * W' = N sigma s - kappa |s| N W. V is 5 x L row-major (row 0: thresholds). */
#define HW_L 10
unsigned HW(nnc)(TYPE(nnc, _state) *s, const TYPE(nnc, _params) *p, R q1, R q2, R t,
                 TYPE(nnc, _output) *out)
{
  R sigma[HW_L];
  R w[HW_L];
  R inc[HW_L];
  R abs_s;
  int i;
  HW_MEASURE(nnc, NNC);
  tau = -p->kp * y - p->kd * dy - p->delta * hw_sign(sv);
  for (i = 0; i < HW_L; ++i) {
    sigma[i] = TANH(p->v[i] + q1 * p->v[HW_L + i] + x[1] * p->v[2 * HW_L + i] +
                    x[2] * p->v[3 * HW_L + i] + x[5] * p->v[4 * HW_L + i]);
    w[i] = HW_ESTIMATE(s, i);
    tau -= w[i] * sigma[i];
  }
  HW_SATURATE(NNC);
  abs_s = FABS(sv);
  for (i = 0; i < HW_L; ++i) {
    inc[i] = p->period * (p->n_gain[i] * (sigma[i] * sv - p->kappa * abs_s * w[i]));
    if (!hw_finite(inc[i])) {
      out->tau = ZERO;
      return BIT(NNC, _FAULT_NONFINITE_OUTPUT);
    }
  }
  for (i = 0; i < HW_L; ++i) {
    HW_UPDATE(s, i, inc[i]);
  }
  return status;
}
