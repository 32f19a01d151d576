/* libFuzzer target for one generated controller in one precision.
 *
 * The input bytes drive a sequence of at most FZ_MAX_STEPS steps: encoder readings (plausible ones
 * near the last reading, and NaN, Inf, the largest finite, huge, denormal, -0, raw bits), the time
 * or the reference, the full state, raw counter readings and ticks (_step_counts, where the header
 * has it: counts near the last committed ones, the extremes of int32, raw bits; the tick one or a
 * few periods on, unchanged, back, or raw), parameter edits after init, re-init. After every step it
 * checks the fault contract (see contract.py, which writes fuzz_target.h from the generated header
 * and spec):
 *   - the status has only declared bits; tau is finite and |tau| <= the saturation init validated;
 *     on a fault tau is 0;
 *   - on a fault every state field is unchanged, except a field the contract lets move (by its
 *     rule); _set_params (where there is one) moves only the params, or nothing when it refuses;
 *   - no reading beyond FZ_MAX_ABS_ANGLE (never a valid angle) becomes the estimator's reference;
 *   - every real state field stays finite;
 *   - after the params were edited to values check_params refuses, a step either faults or gives
 *     exactly what the params init validated give (a twin step from the same state);
 *   - with a projection (FZ_HAS_PROJECTION: the kit was generated with one): STATUS_PROJECTED is
 *     no fault bit and never comes with one; after init and after every step that commits, every
 *     estimate lies in the box of the validated params, and on one of its ends when the step
 *     reported STATUS_PROJECTED (set_params keeps the estimates, so the box of new params holds
 *     from the next committed step on).
 * A violation prints one line naming its class and aborts (libFuzzer then saves the input).
 * IWP_FUZZ_TOLERATE=C1,C4 makes those classes stop the input instead (known open issues; see
 * c_runtime/fuzz/known_open.txt). IWP_FUZZ_STATS=1 prints at exit how many steps ran, faulted,
 * saturated and were projected, and how many _set_params were accepted and refused (the tests use
 * it to see that an input reaches what it is for).
 */
#include "fuzz_target.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FZ_MAX_STEPS 4000u

enum { FZ_C1 = 1, FZ_C4 = 2, FZ_OTHER = 4 };
/* the op byte: its low 3 bits pick the op; bit 3 a variant (OP_STEP: _step_counts instead; OP_INIT:
 * _set_params; OP_TRACK: hold the pendulum) */
enum { OP_STEP, OP_STEP_REFERENCE, OP_STEP_FULL, OP_EDIT, OP_INIT, OP_DEFAULTS, OP_TRACK, OP_EDIT_INIT,
       OP_STEP_COUNTS };

static const char *const op_names[] = {"step", "step_reference", "step_full", "edit", "init", "defaults",
                                       "track", "edit+init", "step_counts"};

typedef struct {
  int32_t count[2];
  uint32_t tick;
} fz_counts;

static unsigned tolerated_classes;
static unsigned long tolerated_hits[3];
static unsigned long step_counts[6]; /* steps, faulted, saturated, projected; set_params accepted, refused */

#if FZ_HAS_PROJECTION
_Static_assert((FZ_PROJECTED & FZ_FAULT_MASK) == 0u, "STATUS_PROJECTED must not be a fault bit");
#endif

typedef struct {
  const uint8_t *data;
  size_t size;
} fz_input;

typedef struct {
  fz_params params;    /* what the steps are passed: edits after init land here */
  fz_params validated; /* the params of the last init that returned OK */
  int has_validated;
  fz_state state;
  fz_state twin;
  fz_real t;
  fz_real q[2]; /* the base of plausible readings: the last reading a step accepted */
  fz_counts counts; /* the same for _step_counts: the last counts and tick it committed */
  unsigned steps;
  int op;
  int edited_field; /* the last edited parameter field, for the messages */
} fz_run;

static void report_stats(void)
{
  fprintf(stderr, "iwp-fuzz: %s: steps %lu, faulted %lu, saturated %lu, projected %lu; set_params accepted %lu, "
          "refused %lu\n", FZ_NAME, step_counts[0], step_counts[1], step_counts[2], step_counts[3], step_counts[4],
          step_counts[5]);
}

static void report_tolerated(void)
{
  if (tolerated_hits[0] + tolerated_hits[1] + tolerated_hits[2]) {
    fprintf(stderr, "iwp-fuzz: %s: inputs stopped at a tolerated violation: C1 %lu, C4 %lu\n", FZ_NAME,
            tolerated_hits[0], tolerated_hits[1]);
  }
}

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerInitialize(int *argc, char ***argv)
{
  const char *tolerate = getenv("IWP_FUZZ_TOLERATE");
  (void)argc;
  (void)argv;
  if (tolerate) {
    tolerated_classes |= strstr(tolerate, "C1") ? (unsigned)FZ_C1 : 0u;
    tolerated_classes |= strstr(tolerate, "C4") ? (unsigned)FZ_C4 : 0u;
  }
  atexit(report_tolerated);
  if (getenv("IWP_FUZZ_STATS")) {
    atexit(report_stats);
  }
  return 0;
}

/* One violation: 1 (stop this input) when its class is tolerated, else abort. */
static int violation(const fz_run *r, unsigned cls, const char *fmt, ...)
{
  va_list args;
  if (cls & tolerated_classes) {
    tolerated_hits[cls == FZ_C1 ? 0 : 1] += 1;
    return 1;
  }
  fprintf(stderr, "iwp-fuzz: %s: contract violation [%s] at step %u (%s): ", FZ_NAME,
          cls == FZ_C1 ? "C1" : cls == FZ_C4 ? "C4" : "contract", r->steps, op_names[r->op]);
  va_start(args, fmt);
  vfprintf(stderr, fmt, args);
  va_end(args);
  fputc('\n', stderr);
  abort();
}

static int take(fz_input *in, uint8_t *b)
{
  if (in->size == 0) {
    return 0;
  }
  *b = *in->data++;
  in->size--;
  return 1;
}

/* One value: a byte picks a class; plausible values are base + scale x (small signed) x 2^k. */
static int value(fz_input *in, fz_real base, fz_real scale, fz_real *v)
{
  uint8_t c, b;
  if (!take(in, &c)) {
    return 0;
  }
  switch (c & 15u) {
  case 0: *v = (fz_real)NAN; break;
  case 1: *v = (fz_real)INFINITY; break;
  case 2: *v = -(fz_real)INFINITY; break;
  case 3: *v = FZ_REAL_MAX; break;
  case 4: *v = -FZ_REAL_MAX; break;
  case 5: *v = (c & 16u) ? -FZ_REAL_TRUE_MIN : FZ_REAL_TRUE_MIN; break;
  case 6: *v = (fz_real)((c & 16u) ? -0.5 : 0.5) * FZ_REAL_MIN; break; /* a larger denormal */
  case 7: *v = -(fz_real)0; break;
  case 8: *v = (c & 16u) ? -FZ_HUGE : FZ_HUGE; break;
  case 9:
    if (in->size < sizeof(fz_real)) {
      return 0;
    }
    memcpy(v, in->data, sizeof(fz_real));
    in->data += sizeof(fz_real);
    in->size -= sizeof(fz_real);
    break;
  default:
    if (!take(in, &b)) {
      return 0;
    }
    *v = base + scale * (fz_real)((double)((int)b - 128) / 128.0 * ldexp(1.0, (int)(c >> 4) - 4));
    break;
  }
  return 1;
}

static fz_real field_value(const fz_params *p, size_t field, size_t element)
{
  fz_real v;
  memcpy(&v, (const char *)p + fz_param_fields[field].offset + element * sizeof(fz_real), sizeof v);
  return v;
}

static const fz_params *step_params(const fz_run *r)
{
  return r->has_validated ? &r->validated : &r->params;
}

static fz_real max_step(const fz_run *r, int i)
{
  const fz_params *p = step_params(r);
  fz_real s = FZ_MAX_SPEED(p, i) * p->period;
  return isfinite(s) && s > 0 ? s : (fz_real)1;
}

static unsigned call(int kind, fz_state *s, const fz_params *p, fz_real q1, fz_real q2, fz_real t,
                     const fz_real ref[3], const fz_real x[6], const fz_counts *c, fz_output *out)
{
  memset(out, 0, sizeof *out);
  switch (kind) {
  case OP_STEP_REFERENCE: return FZ_STEP_REFERENCE(s, p, q1, q2, ref, out);
  case OP_STEP_FULL: return FZ_STEP_FULL(s, p, x, out);
#if FZ_HAS_STEP_COUNTS
  case OP_STEP_COUNTS: return FZ_STEP_COUNTS(s, p, c->count[0], c->count[1], c->tick, out);
#endif
  default: (void)c; return FZ_STEP(s, p, q1, q2, t, out);
  }
}

static int field_equal(const fz_state *a, const fz_state *b, const fz_field *f)
{
  return memcmp((const char *)a + f->offset, (const char *)b + f->offset, f->size) == 0;
}

static double state_real(const fz_state *s, const fz_field *f, size_t i)
{
  fz_real v;
  memcpy(&v, (const char *)s + f->offset + i * sizeof(fz_real), sizeof v);
  return (double)v;
}

static int check_state_finite(const fz_run *r, unsigned cls)
{
  size_t i, k;
  for (i = 0; i < FZ_N_STATE_FIELDS; ++i) {
    const fz_field *f = &fz_state_fields[i];
    for (k = 0; f->real && k < f->count; ++k) {
      double v = state_real(&r->state, f, k);
      if (!isfinite(v)) {
        return violation(r, cls, "state field %s[%zu] = %g is not finite", f->name, k, v);
      }
    }
  }
  return 0;
}

/* The contract after one step; 1 stops the input (a tolerated violation). */
static double reference_bound(const fz_run *r)
{
#if FZ_HAS_MAX_ANGLE
  if (r->has_validated) {
    return (double)r->validated.max_angle;
  }
#endif
  (void)r;
  return (double)FZ_MAX_ABS_ANGLE;
}

/* May field f have moved from pre to post on a faulted step of this kind? */
static int allowed_move(const fz_field *f, const fz_state *pre, const fz_state *post, int kind, unsigned status)
{
  unsigned before, after;
  int rule_applies = (f->move == FZ_MOVE_PLUS1_ON_FAULT) ||
                     (f->move == FZ_MOVE_PLUS1_ON_MEASUREMENT_FAULT && (status & FZ_MEASUREMENT_FAULTS));
  /* the moves are for the steps with a reading, _step, _step_reference and _step_counts (the
   * contract: _step_full has no reading to count) */
  if (!rule_applies || (kind != OP_STEP && kind != OP_STEP_REFERENCE && kind != OP_STEP_COUNTS) ||
      f->size != sizeof(unsigned)) {
    return 0;
  }
  memcpy(&before, (const char *)pre + f->offset, sizeof before);
  memcpy(&after, (const char *)post + f->offset, sizeof after);
  return after == before + 1u;
}

#if FZ_HAS_PROJECTION
/* Every estimate in the box of the validated params; on_bound: one lies on an end of it. */
static int check_box(const fz_run *r, unsigned cls, unsigned status, int *on_bound)
{
  const fz_params *p = &r->validated;
  fz_real estimate[FZ_NUM_ADAPTIVE];
  size_t i;
  FZ_ADAPTIVE(&r->state, estimate);
  *on_bound = 0;
  for (i = 0; i < FZ_NUM_ADAPTIVE; ++i) {
    fz_real low = FZ_BOX_LOW(p, i), high = FZ_BOX_HIGH(p, i);
    if (!(low <= estimate[i] && estimate[i] <= high)) {
      return violation(r, cls, "estimate %zu = %.9g lies outside its projection box [%.9g, %.9g] (status %u)", i,
                       (double)estimate[i], (double)low, (double)high, status);
    }
    *on_bound |= estimate[i] == low || estimate[i] == high;
  }
  return 0;
}
#endif

static int check_step(fz_run *r, int kind, const fz_state *pre, unsigned status, const fz_output *out, int edited,
                      int twin_ran, unsigned twin_status, const fz_output *twin_out)
{
  unsigned cls = edited ? FZ_C4 : FZ_OTHER;
  size_t i;
  double tau = (double)out->tau;
  if (status & ~FZ_DECLARED_BITS) {
    return violation(r, cls, "status %u has bits outside the declared set %u", status, FZ_DECLARED_BITS);
  }
  if (!isfinite(tau)) {
    return violation(r, cls, "tau = %g is not finite (status %u)", tau, status);
  }
  if ((status & FZ_FAULT_MASK) && tau != 0.0) {
    return violation(r, cls, "tau = %g on a fault (status %u): must be 0", tau, status);
  }
  if (r->has_validated && !(fabs(tau) <= (double)r->validated.saturation)) {
    return violation(r, cls, "|tau| = %g exceeds the saturation %g init validated (status %u, edited field %s)",
                     fabs(tau), (double)r->validated.saturation, status,
                     edited ? fz_param_fields[r->edited_field].name : "none");
  }
  if (status & FZ_FAULT_MASK) {
    for (i = 0; i < FZ_N_STATE_FIELDS; ++i) {
      const fz_field *f = &fz_state_fields[i];
      if (field_equal(pre, &r->state, f) || allowed_move(f, pre, &r->state, kind, status)) {
        continue;
      }
      if (f->real) {
        return violation(r, FZ_C1, "state field %s moved on a fault (status %u): [0] %.9g -> %.9g", f->name,
                         status, state_real(pre, f, 0), state_real(&r->state, f, 0));
      }
      return violation(r, FZ_C1, "state field %s moved on a fault (status %u)", f->name, status);
    }
  }
  /* a q_prev that changed was committed (by any step: _step_counts commits without priming) */
  if (memcmp(pre->q_prev, r->state.q_prev, sizeof pre->q_prev) != 0) {
    for (i = 0; i < 2; ++i) {
      if (!(fabs((double)r->state.q_prev[i]) <= reference_bound(r))) {
        return violation(r, FZ_C1, "q_prev[%zu] = %g became the estimator's reference (status %u); "
                         "|q| > %g is never a valid angle", i, (double)r->state.q_prev[i], status,
                         reference_bound(r));
      }
    }
  }
  if (check_state_finite(r, cls)) {
    return 1;
  }
#if FZ_HAS_PROJECTION
  if ((status & FZ_PROJECTED) && (status & FZ_FAULT_MASK)) {
    return violation(r, cls, "STATUS_PROJECTED on a faulted step (status %u): nothing was committed", status);
  }
  if (!(status & FZ_FAULT_MASK)) {
    int on_bound;
    if (check_box(r, cls, status, &on_bound)) {
      return 1;
    }
    if ((status & FZ_PROJECTED) && !on_bound) {
      return violation(r, cls, "STATUS_PROJECTED (status %u) but no estimate lies on an end of its box", status);
    }
  }
#endif
  if (twin_ran && !(status & FZ_FAULT_MASK)) {
    int same = status == twin_status && memcmp(&out->tau, &twin_out->tau, sizeof out->tau) == 0 &&
               memcmp(&out->tau_unsaturated, &twin_out->tau_unsaturated, sizeof out->tau) == 0;
    for (i = 0; same && i < FZ_N_STATE_FIELDS; ++i) {
      same = field_equal(&r->state, &r->twin, &fz_state_fields[i]);
    }
    if (!same) {
      return violation(r, FZ_C4, "params edited after init (%s = %g) that check_params refuses were used: "
                       "status %u, tau %g; the validated params give status %u, tau %g",
                       fz_param_fields[r->edited_field].name,
                       (double)field_value(&r->params, (size_t)r->edited_field, 0), status, tau, twin_status,
                       (double)twin_out->tau);
    }
  }
  return 0;
}

/* One step of any kind (c: the counter readings of OP_STEP_COUNTS), the contract checked; 0 stops
 * the input. */
static int step_any(fz_run *r, int kind, fz_real q1, fz_real q2, fz_real t, const fz_real ref[3], const fz_real x[6],
                    const fz_counts *c)
{
  fz_state pre = r->state;
  fz_output out, twin_out;
  unsigned status, twin_status = 0u;
  int edited = r->has_validated && memcmp(&r->params, &r->validated, sizeof r->params) != 0;
  int twin_ran = edited && FZ(check_params)(&r->params) != 0u;
  memset(&twin_out, 0, sizeof twin_out);
  r->steps++;
  status = call(kind, &r->state, &r->params, q1, q2, t, ref, x, c, &out);
  step_counts[0] += 1;
  step_counts[1] += (status & FZ_FAULT_MASK) ? 1u : 0u;
  step_counts[2] += (status & FZ_SATURATED) ? 1u : 0u;
#if FZ_HAS_PROJECTION
  step_counts[3] += (status & FZ_PROJECTED) ? 1u : 0u;
#endif
  if (twin_ran) {
    r->twin = pre;
    twin_status = call(kind, &r->twin, &r->validated, q1, q2, t, ref, x, c, &twin_out);
  }
  if (check_step(r, kind, &pre, status, &out, edited, twin_ran, twin_status, &twin_out)) {
    return 0;
  }
  if (!(status & FZ_FAULT_MASK)) {
    if (kind == OP_STEP_COUNTS) {
      r->counts = *c;
      memcpy(r->q, r->state.q_prev, sizeof r->q); /* the angles it committed, for the next readings */
    } else if (kind != OP_STEP_FULL) {
      r->q[0] = q1;
      r->q[1] = q2;
    }
    if (kind == OP_STEP) {
      r->t = t;
    }
  }
  return 1;
}

static int do_step(fz_run *r, int kind, fz_real q1, fz_real q2, fz_real t, const fz_real ref[3], const fz_real x[6])
{
  return step_any(r, kind, q1, q2, t, ref, x, &r->counts);
}

#if FZ_HAS_STEP_COUNTS
/* A counter reading: near the last committed one (d x 2^k counts, |d| <= 128, k <= 15: the
 * per-period step at the default speeds and resolutions is tens of counts), the int32 extremes,
 * unchanged, or raw. */
static int count_value(fz_input *in, int32_t last, int32_t *v)
{
  uint8_t c, b;
  uint32_t raw;
  if (!take(in, &c)) {
    return 0;
  }
  switch (c & 7u) {
  case 0: *v = INT32_MAX; break;
  case 1: *v = INT32_MIN; break;
  case 2: *v = last; break;
  case 3:
    if (in->size < sizeof raw) {
      return 0;
    }
    memcpy(&raw, in->data, sizeof raw);
    in->data += sizeof raw;
    in->size -= sizeof raw;
    *v = (int32_t)raw;
    break;
  default:
    if (!take(in, &b)) {
      return 0;
    }
    /* wraps like the hardware counter: computed in uint32_t */
    *v = (int32_t)((uint32_t)last + (uint32_t)(((int32_t)b - 128) * ((int32_t)1 << ((c >> 3) & 15u))));
    break;
  }
  return 1;
}

/* The tick: 1 to 4 periods on, unchanged (FAULT_TICK), one back (2^32 - 1 periods on), or raw. */
static int tick_value(fz_input *in, uint32_t last, uint32_t *v)
{
  uint8_t c;
  uint32_t raw;
  if (!take(in, &c)) {
    return 0;
  }
  switch (c & 7u) {
  case 0: *v = last; break;
  case 1: *v = last - 1u; break;
  case 2:
    if (in->size < sizeof raw) {
      return 0;
    }
    memcpy(&raw, in->data, sizeof raw);
    in->data += sizeof raw;
    in->size -= sizeof raw;
    *v = raw;
    break;
  default: *v = last + 1u + ((c >> 3) & 3u); break;
  }
  return 1;
}

static int do_step_counts(fz_run *r, fz_input *in)
{
  fz_counts c;
  fz_real unused[6] = {0, 0, 0, 0, 0, 0};
  if (!count_value(in, r->counts.count[0], &c.count[0]) || !count_value(in, r->counts.count[1], &c.count[1]) ||
      !tick_value(in, r->counts.tick, &c.tick)) {
    return 0;
  }
  return step_any(r, OP_STEP_COUNTS, 0, 0, 0, unused, unused, &c);
}
#endif

static int do_init(fz_run *r)
{
  unsigned check = FZ(check_params)(&r->params);
  unsigned status = FZ(init)(&r->state, &r->params);
  if (status & ~FZ_DECLARED_BITS) {
    return !violation(r, FZ_OTHER, "init returned %u: bits outside the declared set", status);
  }
  if ((status == 0u) != (check == 0u)) {
    return !violation(r, FZ_OTHER, "init returned %u but check_params %u", status, check);
  }
  if (status == 0u) {
#if FZ_HAS_PROJECTION
    int on_bound;
#endif
    r->validated = r->params;
    r->has_validated = 1;
#if FZ_HAS_PROJECTION
    if (check_box(r, FZ_OTHER, status, &on_bound)) {
      return 0;
    }
#endif
    return !check_state_finite(r, FZ_OTHER);
  }
  if (!(status & FZ_BAD_PARAMS) || r->state.initialised) {
    return !violation(r, FZ_OTHER, "init refused the params with status %u, initialised = %d", status,
                      r->state.initialised);
  }
  return 1;
}

#if FZ_HAS_SET_PARAMS
/* _set_params: on success only the params (and what init derives from them) change; on a
 * refusal nothing does. */
static int do_set_params(fz_run *r)
{
  fz_state pre = r->state;
  unsigned check = FZ(check_params)(&r->params);
  unsigned status = FZ(set_params)(&r->state, &r->params);
  size_t i;
  if (status & ~FZ_DECLARED_BITS) {
    return !violation(r, FZ_OTHER, "set_params returned %u: bits outside the declared set", status);
  }
  if (status == 0u && check != 0u) {
    return !violation(r, FZ_OTHER, "set_params accepted params check_params refuses (%u)", check);
  }
  step_counts[status == 0u ? 4 : 5] += 1;
  for (i = 0; i < FZ_N_STATE_FIELDS; ++i) {
    const fz_field *f = &fz_state_fields[i];
    if (!field_equal(&pre, &r->state, f) && (status != 0u || !f->set_params_moves)) {
      return !violation(r, FZ_OTHER, "set_params (status %u) moved state field %s", status, f->name);
    }
  }
  if (status == 0u) {
    r->validated = r->params;
    r->has_validated = 1;
  }
  return 1;
}
#endif

static int do_edit(fz_run *r, fz_input *in)
{
  uint8_t f, e;
  fz_real current, v;
  size_t field, element;
  if (!take(in, &f) || !take(in, &e)) {
    return 0;
  }
  field = f % FZ_N_PARAM_FIELDS;
  element = e % fz_param_fields[field].count;
  current = field_value(&r->params, field, element);
  if (!value(in, current, isfinite(current) && current != 0 ? (fz_real)fabs((double)current) : (fz_real)1, &v)) {
    return 0;
  }
  memcpy((char *)&r->params + fz_param_fields[field].offset + element * sizeof(fz_real), &v, sizeof v);
  r->edited_field = (int)field;
  return 1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  static fz_run run;
  fz_run *r = &run;
  fz_input in;
  uint8_t b;
  fz_real ref[3];
  in.data = data;
  in.size = size;
  memset(r, 0, sizeof *r);
  FZ(default_params)(&r->params);
  if (!do_init(r) || !r->has_validated) {
    return 0;
  }
  FZ(reference)(&r->params, 0, ref);
  r->q[0] = ref[0];
  while (r->steps < FZ_MAX_STEPS && take(&in, &b)) {
    fz_real q1, q2, t, x[6];
    const fz_params *p = step_params(r);
    r->op = (int)(b % 8u);
    switch (r->op) {
    case OP_STEP:
#if FZ_HAS_STEP_COUNTS
      if ((b >> 3) & 1) { /* bit 3: _step_counts */
        r->op = OP_STEP_COUNTS;
        if (!do_step_counts(r, &in)) {
          return 0;
        }
        break;
      }
#endif
      if (!value(&in, r->q[0], max_step(r, 0), &q1) || !value(&in, r->q[1], max_step(r, 1), &q2) ||
          !value(&in, r->t + p->period, p->period, &t) || !do_step(r, OP_STEP, q1, q2, t, ref, x)) {
        return 0;
      }
      break;
    case OP_STEP_REFERENCE:
      FZ(reference)(p, r->t + p->period, ref);
      if (!value(&in, r->q[0], max_step(r, 0), &q1) || !value(&in, r->q[1], max_step(r, 1), &q2) ||
          !value(&in, ref[0], 1, &ref[0]) || !value(&in, ref[1], 1, &ref[1]) || !value(&in, ref[2], 1, &ref[2]) ||
          !do_step(r, OP_STEP_REFERENCE, q1, q2, 0, ref, x)) {
        return 0;
      }
      r->t += p->period;
      break;
    case OP_STEP_FULL: {
      int i;
      FZ(reference)(p, r->t + p->period, ref);
      if (!value(&in, r->q[0], 1, &x[0]) || !value(&in, r->state.dq_est[0], 1, &x[1]) ||
          !value(&in, r->state.dq_est[1], 1, &x[2])) {
        return 0;
      }
      for (i = 0; i < 3; ++i) {
        if (!value(&in, ref[i], 1, &x[3 + i])) {
          return 0;
        }
      }
      if (!do_step(r, OP_STEP_FULL, 0, 0, 0, ref, x)) {
        return 0;
      }
      r->t += p->period;
      break;
    }
    case OP_EDIT:
      if (!do_edit(r, &in)) {
        return 0;
      }
      break;
    case OP_INIT:
#if FZ_HAS_SET_PARAMS
      if ((b >> 3) & 1) { /* bit 3: set_params instead of init */
        if (!do_set_params(r)) {
          return 0;
        }
        break;
      }
#endif
      if (!do_init(r)) {
        return 0;
      }
      break;
    case OP_DEFAULTS:
      FZ(default_params)(&r->params);
      if (!do_init(r)) {
        return 0;
      }
      break;
    case OP_TRACK: {
      /* 1..256 periods, the wheel still and the pendulum on the reference (or, with bit 3 of the
       * op byte, held at the last reading) */
      uint8_t n;
      unsigned k;
      int hold = (b >> 3) & 1;
      if (!take(&in, &n)) {
        return 0;
      }
      for (k = 0; k <= n && r->steps < FZ_MAX_STEPS; ++k) {
        t = r->t + p->period;
        FZ(reference)(p, t, ref);
        if (!do_step(r, OP_STEP, hold ? r->q[0] : ref[0], r->q[1], t, ref, x)) {
          return 0;
        }
        r->t = t;
      }
      break;
    }
    default: /* OP_EDIT_INIT */
      if (!do_edit(r, &in) || !do_init(r)) {
        return 0;
      }
      break;
    }
  }
  return 0;
}
