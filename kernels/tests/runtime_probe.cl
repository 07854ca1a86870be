// A tiny program for the runtime test: an include, a -D option and a result.
#include "shared/compat.h"

__kernel void saxpy(__global const float* x, __global float* y, float a, uint n) {
  uint i = get_global_id(0);
  if (i >= n) return;
  y[i] = a * x[i] + y[i] + PROBE_OFFSET;
}
