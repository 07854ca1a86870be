// The include expansion and #if: runtime_inc.h is first included inside a
// branch the compiler drops, then unconditionally; the second inclusion must
// still bring its text (the expansion cannot see which branch is taken).
#ifdef PROBE_NEVER_DEFINED
#include "tests/runtime_inc.h"
#endif
#include "tests/runtime_inc.h"
#include "tests/runtime_inc.h"  // a guarded repeat is harmless

__kernel void probe(__global float* y) { y[get_global_id(0)] = probe_value(); }
