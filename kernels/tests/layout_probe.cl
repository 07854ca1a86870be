// The device's layout of every shared struct (kernels/shared/layout.h), for
// tests/layout_test.cpp: out[0] = the number of entries, then for each
// struct in TOF_SHARED_STRUCTS order its sizeof and the offsetof of each
// field in its TOF_LAYOUT_<name> order.
#include "shared/layout.h"

#define TOF_PROBE_SIZE(type, bytes) out[k++] = (uint)sizeof(type);
#define TOF_PROBE_OFFSET(type, field, bytes) out[k++] = (uint)TOF_OFFSETOF(type, field);
#define TOF_PROBE_STRUCT(type) TOF_LAYOUT_##type(TOF_PROBE_SIZE, TOF_PROBE_OFFSET)

__kernel void layout_probe(__global uint* out) {
  if (get_global_id(0) != 0) return;
  uint k = 1;
  TOF_SHARED_STRUCTS(TOF_PROBE_STRUCT)
  out[0] = k - 1;
}
