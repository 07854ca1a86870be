// tofbipath: bidirectional path tracing with time-of-flight records
// (kernels/bdpt/), a backend of the tile driver (tile_driver.h);
// render_scene() picks it for such scenes.
#pragma once

#include "render/render.h"

#include <memory>

namespace tof {

// Records per path of tofbipath at maxdepth D: one slot per strategy (s, t),
// t = 1..D+1 camera vertices, s = 0..D+1-t light vertices.
inline std::uint32_t bdpt_records_per_path(int max_depth) {
  std::uint32_t d = static_cast<std::uint32_t>(max_depth);
  return (d + 1u) * (d + 2u) / 2u;
}

// Bytes of device state per path: TOF_BDPT_STATE (kernels/shared/bdpt_types.h).
std::size_t bdpt_bytes_per_path(int max_depth, int nbands);

// Whether a batch runs camera subpaths, light subpaths and connections as one
// kernel, bdpt_paths (CPUs: the program then holds it alone,
// -DTOF_BDPT_ONE_KERNEL), or as three (GPUs; CPUs with TOF_BDPT_SPLIT=1).
bool bdpt_one_kernel(bool gpu);

class IntegratorBackend;
std::unique_ptr<IntegratorBackend> make_bdpt_backend(const FlatScene& scene);

}  // namespace tof
