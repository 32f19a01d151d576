/* hw_<controller>_<precision>_step: the hand-written yardstick of each generated
 * iwp_<controller>_<precision>_step (same arguments, structs and semantics). */
#ifndef IWP_BENCH_HAND_WRITTEN_H
#define IWP_BENCH_HAND_WRITTEN_H

#include <stdint.h>

#include "iwp_pid_f32.h"
#include "iwp_pid_f64.h"
#include "iwp_model_based_f32.h"
#include "iwp_model_based_f64.h"
#include "iwp_rac_f32.h"
#include "iwp_rac_f64.h"
#include "iwp_nnc_f32.h"
#include "iwp_nnc_f64.h"

#define HW_DECLARE(C, P, R)                                                                   \
  uint32_t hw_##C##_##P##_step(iwp_##C##_##P##_state *s, R q1, R q2, R t,                  \
                               iwp_##C##_##P##_output *out)
HW_DECLARE(pid, f32, float);
HW_DECLARE(pid, f64, double);
HW_DECLARE(model_based, f32, float);
HW_DECLARE(model_based, f64, double);
HW_DECLARE(rac, f32, float);
HW_DECLARE(rac, f64, double);
HW_DECLARE(nnc, f32, float);
HW_DECLARE(nnc, f64, double);

#endif
