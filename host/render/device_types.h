// The kernels' element types as the host sizes them, for the X-macro lists
// of device buffers: the scene (kernels/shared/scene_buffers.h), tofpath's
// path state (kernels/shared/path_state.h) and tofbipath's
// (kernels/shared/bdpt_types.h). Inside namespace device_types an entry's
// type is a host type of the device size: OpenCL's vector and scalar types
// by their size, the shared structs as themselves (kernels/shared/compat.h).
#pragma once

#include "shared/compat.h"

#include <cstddef>

namespace tof::device_types {

using float4 = float[4];
using float2 = float[2];
using uint = tof_uint;

// One per-path array of a state list: its element size and how many
// elements a path has (Count: the list's multiplicities, as k<NAME>).
template <class Count>
struct StateField {
  std::size_t elem;
  Count count;
};
// X(type, name, count) -> a StateField initialiser, and -> k_<name>, the
// array's index in the list (and in the bound buffers), for an enum.
#define TOF_STATE_FIELD(type, name, count) {sizeof(type), k##count},
#define TOF_STATE_INDEX(type, name, count) k_##name,

}  // namespace tof::device_types
