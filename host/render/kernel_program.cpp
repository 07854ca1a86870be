#include "render/kernel_program.h"

#include "shared/geometry.h"

namespace tof {

KernelProgram kernel_program(const FlatScene& scene, bool gpu, int layout) {
  KernelProgram k;
  // tofbipath runs its own program (kernels/bdpt_program.cl), so the
  // unidirectional stages are untouched by it.
  k.main_file = scene.integrator.bidirectional ? "bdpt_program.cl" : "tof_program.cl";
  k.defines = scene.features.defines();
  // Band-major state on GPUs (coalesced), path-major on CPUs (one path's
  // bands in one cache line); --layout forces either, so the GPU layout is
  // tested on CPUs too.
  if (layout == 1 || (layout < 0 && gpu)) k.defines.push_back("-DTOF_BAND_MAJOR");
  // Packets of BVH_PACKET rays per work-item in the intersect stages, except
  // with alpha cut-outs, which the packet traversal does not test
  // (kernels/common/packets.cl checks the kernels agree).
  if (!scene.integrator.bidirectional) {
    k.rays_per_item = scene.features.alpha ? 1 : BVH_PACKET;
    k.defines.push_back("-DTOF_RAYS_PER_ITEM=" + std::to_string(k.rays_per_item));
  }
  return k;
}

}  // namespace tof
