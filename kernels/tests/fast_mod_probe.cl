// tof_mod (shared/fast_mod.h) on the device, scalar and in 16 lanes, for
// tests/fast_mod_test.cpp: out[i] = x[i] % n by the magic m.
#include "shared/fast_mod.h"

TOF_MOD_OPS(uint16, _16, tof_mul_hi16)  // as trace_lanes.cl

__kernel void mod_scalar(__global const uint* x, __global uint* out, uint n, uint m, uint count) {
  uint i = get_global_id(0);
  if (i < count) out[i] = tof_mod(x[i], n, m);
}

__kernel void mod_lanes(__global const uint* x, __global uint* out, uint n, uint m, uint count16) {
  uint i = get_global_id(0);
  if (i < count16) vstore16(tof_mod_16(vload16(i, x), n, m), i, out);
}
