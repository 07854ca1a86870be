// Which OpenCL program a render of a scene builds and with which -D options:
// one place for the tile driver (tile_driver.cpp) and for `toftracer --kernel-source`, which
// hands the same program to tests/gpu_compile_check.py (clang's OpenCL front
// end for NVIDIA and AMD targets).
#pragma once

#include "flatten/flat_scene.h"
#include "render/render.h"  // Schedule

#include <cstddef>
#include <string>
#include <vector>

namespace tof {

struct KernelProgram {
  std::string main_file;             // under kernels/: tof_program.cl or bdpt_program.cl
  std::vector<std::string> defines;  // the scene's features, the state layout, TOF_RAYS_PER_ITEM
  // Queue entries per work-item of the tofpath intersect stages (in the
  // defines as -DTOF_RAYS_PER_ITEM): launches divide by it.
  std::size_t rays_per_item = 1;
};

// Whether the scene can render in lanes (kernels/stages/trace_lanes.cl):
// every integrator but tofbipath (alpha cut-outs are in: the packet
// traversal tests them; so are the NLOS camera and the direct-lighting
// integrators, their vertices all shade_vertex's).
// Every material kind is in: Lambertian ones (maybe with a textured Kd) in
// vector types, the others lane by lane with the scalar shade_vertex
// (kernels/common/vertex.cl; MATM_LANES_SCALAR); every light kind; media
// (their free flights and medium vertices lane by lane, kernels/common/medium.cl).
bool lanes_scene(const FlatScene& scene);
// Whether some material of the scene is shaded lane by lane with
// shade_vertex (-DTOF_LANES_SCALAR_VERTEX).
bool lanes_scalar_vertices(const FlatScene& scene);
// Whether some material of a lanes scene stays in the vector code with its
// glossy lobe evaluated lane by lane by the scalar bsdf_eval / bsdf_sample
// (metal, plastic without MIS: -DTOF_LANES_SCALAR_LOBES).
bool lanes_scalar_lobes(const FlatScene& scene);
// Sets MATM_LANES_SCALAR on the materials trace_lanes does not evaluate in
// vector types (flatten_scene calls it once the materials and textures are flat).
void mark_lanes_materials(FlatScene& scene);

// The schedule a tofpath render runs (--schedule; Auto resolved): CPUs
// run lanes scenes in lanes (trace_lanes), other scenes fused (trace_paths);
// GPUs keep the wavefront. Never Auto.
Schedule resolve_schedule(Schedule requested, bool gpu, const FlatScene& scene);

// gpu: the device is a GPU (band-major state unless `layout` says otherwise);
// layout: -1 the device's choice, 0 path-major, 1 band-major (--layout);
// schedule: --schedule (a render in lanes builds only trace_lanes and the
// reductions, -DTOF_LANES_PROGRAM).
// Build options beyond these (OpenCL C version, fp64) are cl::build_options'.
KernelProgram kernel_program(const FlatScene& scene, bool gpu, int layout, Schedule schedule);

}  // namespace tof
