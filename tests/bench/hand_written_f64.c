/* The hand-written steps in double (hand_written.inc). */
#include <math.h>

#include "hand_written.h"

#define R double
#define P f64
#define UP F64
#define SIN sin
#define COS cos
#define TANH tanh
#define FABS fabs
#define ZERO 0.0
#define ONE 1.0
#define COMPENSATED 0
#include "hand_written.inc"
