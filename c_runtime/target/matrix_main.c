/* The build matrix's harness (c_runtime/firmware/build_matrix.py), one source for the host (stdio)
 * and the Cortex-M4 on QEMU (semihosting): every generated controller of the build (both
 * precisions, or those IWP_MATRIX_F64 leaves in) with its default parameters steps through the
 * records of matrix_<controller>.bin and writes, per period, the status and the raw bytes of its
 * output and state structs to out_<controller>_<precision>.bin; then one line per controller,
 * "<controller> <precision> <init status>" (an _init that refuses the build, FAULT_BUILD_FLAGS,
 * leaves the output file empty). A record is one period: mode 1 _step_counts with the raw
 * counters and the tick, mode 0 the float _step with q1, q2, t (doubles, converted to the
 * precision), mode 2 first re-initialises with counter_bits = 16. */
#include <stdint.h>
#include <string.h>

#include "iwp_controllers.h"
#include "semihost.h"

#ifndef IWP_MATRIX_F64
#define IWP_MATRIX_F64 1
#endif

#define CHUNK 32

typedef struct {
  uint32_t mode;
  int32_t pendulum_count;
  int32_t wheel_count;
  uint32_t tick;
  double q1;
  double q2;
  double t;
} matrix_record;

static matrix_record inputs[CHUNK];

/* "<controller> <precision> <status>\n" without stdio (newlib's would need syscalls on the target) */
static int report(const char *controller, const char *precision, uint32_t status)
{
  char line[96];
  char digits[12];
  size_t n = 0, k = 0;
  do {
    digits[k++] = (char)('0' + (int)(status % 10u));
    status /= 10u;
  } while (status != 0u);
  while (*controller != '\0' && n < 60u) line[n++] = *controller++;
  line[n++] = ' ';
  while (*precision != '\0' && n < 70u) line[n++] = *precision++;
  line[n++] = ' ';
  while (k > 0u) line[n++] = digits[--k];
  line[n++] = '\n';
  line[n] = '\0';
  iwp_io_print(line);
  return 0;
}

/* run_<C>_<P>: the records through one controller; 0, or 1 when a file could not be opened. */
#define IWP_MATRIX_RUN(P, C, UPPER, HAS_ADAPTIVE)                                                    \
  static int run_##C##_##P(void)                                                                     \
  {                                                                                                  \
    static struct {                                                                                  \
      uint32_t status;                                                                               \
      iwp_##C##_##P##_output out;                                                                    \
      iwp_##C##_##P##_state state;                                                                   \
    } outputs[CHUNK];                                                                                \
    iwp_##C##_##P##_params params;                                                                   \
    static iwp_##C##_##P##_state state;                                                              \
    uint32_t init;                                                                                   \
    size_t got;                                                                                      \
    int in = iwp_io_open("matrix_" #C ".bin", 0);                                                    \
    int out = iwp_io_open("out_" #C "_" #P ".bin", 1);                                               \
    if (in < 0 || out < 0) {                                                                         \
      iwp_io_print("matrix: cannot open matrix_" #C ".bin or out_" #C "_" #P ".bin\n");              \
      return 1;                                                                                      \
    }                                                                                                \
    memset(&params, 0, sizeof params); /* padding too: the state's copy is compared byte for byte */ \
    iwp_##C##_##P##_default_params(&params);                                                         \
    init = iwp_##C##_##P##_init(&state, &params);                                                    \
    while (init == 0u && (got = iwp_io_read(in, inputs, sizeof inputs)) > 0u) {                     \
      size_t n = got / sizeof inputs[0], i;                                                          \
      for (i = 0; i < n; ++i) {                                                                      \
        const matrix_record *r = &inputs[i];                                                         \
        memset(&outputs[i], 0, sizeof outputs[i]);                                                   \
        if (r->mode == 2u) {                                                                         \
          params.counter_bits = 16u;                                                                 \
          outputs[i].status = iwp_##C##_##P##_init(&state, &params);                                 \
        } else if (r->mode == 1u) {                                                                  \
          outputs[i].status = iwp_##C##_##P##_step_counts(&state, r->pendulum_count, r->wheel_count, \
                                                          r->tick, &outputs[i].out);                 \
        } else {                                                                                     \
          outputs[i].status = iwp_##C##_##P##_step(&state, (iwp_##C##_##P##_real)r->q1,              \
                                                   (iwp_##C##_##P##_real)r->q2,                      \
                                                   (iwp_##C##_##P##_real)r->t, &outputs[i].out);     \
        }                                                                                            \
        outputs[i].state = state;                                                                    \
      }                                                                                              \
      (void)iwp_io_write(out, outputs, n * sizeof outputs[0]);                                       \
    }                                                                                                \
    iwp_io_close(in);                                                                                \
    iwp_io_close(out);                                                                               \
    return report(#C, #P, init);                                                                     \
  }

IWP_CONTROLLERS_f32(IWP_MATRIX_RUN)
#if IWP_MATRIX_F64
IWP_CONTROLLERS_f64(IWP_MATRIX_RUN)
#endif

#define IWP_MATRIX_CALL(P, C, UPPER, HAS_ADAPTIVE) failed |= run_##C##_##P();

int main(void)
{
  int failed = 0;
  IWP_CONTROLLERS_f32(IWP_MATRIX_CALL)
#if IWP_MATRIX_F64
  IWP_CONTROLLERS_f64(IWP_MATRIX_CALL)
#endif
  iwp_io_print(failed ? "matrix: failed\n" : "matrix: done\n");
  return failed;
}
