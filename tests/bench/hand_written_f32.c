/* The hand-written steps in float (hand_written.inc): float math only. */
#include <math.h>

#include "hand_written.h"

#define R float
#define P f32
#define UP F32
#define SIN sinf
#define COS cosf
#define TANH tanhf
#define FABS fabsf
#define ZERO 0.0f
#define ONE 1.0f
#define COMPENSATED 1
#include "hand_written.inc"
