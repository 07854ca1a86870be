/* Included by runtime_repeat_include.cl: a guarded file that includes
   another, after a block comment.
#ifndef NOT_A_DIRECTIVE (inside the comment) */
#ifndef TOF_RUNTIME_INC2_H
#define TOF_RUNTIME_INC2_H
#include "tests/runtime_inc.h"
inline float probe_value2(void) { return 0.25f; }
#endif  // TOF_RUNTIME_INC2_H
