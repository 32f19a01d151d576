/* Processor-in-the-loop harness, one source for the target (QEMU, semihosting) and the host
 * (stdio): the controller, initialised with its generated default parameters, steps through the records of
 * pil_inputs.bin ({real q1, q2, t} per period) and writes, per period, the status and the raw
 * bytes of its output and state structs to pil_outputs.bin. The two files are compared byte for
 * byte by tests/test_firmware_pil.py. */
#include <stdint.h>
#include <string.h>

#include "controller_select.h"
#include "semihost.h"

#define CHUNK 64

typedef struct {
  IWP_REAL q1;
  IWP_REAL q2;
  IWP_REAL t;
} input_record;

typedef struct {
  uint32_t status;
  IWP_OUTPUT out;
  IWP_STATE state;
} output_record;

static input_record inputs[CHUNK];
static output_record outputs[CHUNK];

int main(void)
{
  IWP_PARAMS params;
  IWP_STATE state;
  int in = iwp_io_open("pil_inputs.bin", 0);
  int out = iwp_io_open("pil_outputs.bin", 1);
  size_t got;
  if (in < 0 || out < 0) {
    iwp_io_print("pil: cannot open pil_inputs.bin or pil_outputs.bin\n");
    return 2;
  }
  IWP_DEFAULT_PARAMS(&params);
  if (IWP_INIT(&state, &params) != 0u) {
    iwp_io_print("pil: init refused the default parameters\n");
    return 3;
  }
  while ((got = iwp_io_read(in, inputs, sizeof inputs)) > 0u) {
    size_t n = got / sizeof inputs[0];
    size_t i;
    for (i = 0; i < n; ++i) {
      memset(&outputs[i], 0, sizeof outputs[i]);
      outputs[i].status = IWP_STEP(&state, inputs[i].q1, inputs[i].q2, inputs[i].t, &outputs[i].out);
      outputs[i].state = state;
    }
    if (iwp_io_write(out, outputs, n * sizeof outputs[0]) != n * sizeof outputs[0]) {
      iwp_io_print("pil: short write\n");
      return 4;
    }
  }
  iwp_io_close(in);
  iwp_io_close(out);
  return 0;
}
