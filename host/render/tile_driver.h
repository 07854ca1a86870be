// The one render loop: run_tiles() takes a flattened scene and an
// integrator backend and does what every integrator needs the same way —
// device selection, program build, film plan, tile and batch sizing, the
// scene upload, the film's reduction, the tile and batch loop, progress and
// statistics. A backend supplies only what differs: its record slots and
// device bytes per path, its CPU work-group estimate, and, bound on a device,
// its path state, the binding of its kernels, the kernels of one batch and
// the ray count. Its program is kernel_program()'s choice
// (host/render/kernel_program.cpp):
//
//   tofpath, tofdirect, path, ...  PathBackend   (host/render/render.cpp, kernels/tof_program.cl)
//   tofbipath                      BdptBackend   (host/render/bdpt.cpp,   kernels/bdpt_program.cl)
//
// A render is a list of pixel tiles (contiguous in raster order, sized so the
// film's accumulators fit the memory budget); each tile is traced in batches
// of samples, reduced into the film's accumulators on the device after every
// batch, and streamed to the output when complete, so peak memory stays
// bounded. The image film's tiles are rectangles traced with the filter's
// halo, grouped in bands of rows that are streamed (host/render/image_tiles.h).
// With several devices (--device all, 0,2) each device binds the
// backend once and takes tiles from a shared queue (tile_driver.cpp).
#pragma once

#include "cl/runtime.h"
#include "flatten/flat_scene.h"
#include "render/render.h"
#include "render/render_setup.h"

#include <cstdint>
#include <memory>
#include <vector>

namespace tof {

// The buffers the driver owns on a device for every batch, which every
// backend binds.
struct BatchBuffers {
  const cl::Buffer& params;    // RenderParams (__constant)
  const cl::Buffer& pixels;    // the tile's raster pixel ids
  const cl::Buffer& counters;  // Q_COUNT words (kernels/shared/render_types.h)
  const render_setup::SceneBuffers& scene;
  std::size_t rays_per_item;   // KernelProgram::rays_per_item of the program built
};

// The per-path buffers the film reduction reads (kernels/reduce/film_accumulate.cl).
struct PathOutputs {
  const cl::Buffer* rec_len = nullptr;
  const cl::Buffer* rec_val = nullptr;
  const cl::Buffer* first_len = nullptr;
  const cl::Buffer* first_hit = nullptr;  // (distance, depth) of the first hit
  const cl::Buffer* radiance = nullptr;
  const cl::Buffer* film_pos = nullptr;

  // Those of a backend's per-path state buffers, bound in the order of its
  // X-macro list, whose indices Index holds (k_rec_len, ...: TOF_STATE_INDEX,
  // render/device_types.h).
  template <class Index>
  static PathOutputs of(const std::vector<cl::Buffer>& state) {
    PathOutputs o;
    o.rec_len = &state[Index::k_rec_len];
    o.rec_val = &state[Index::k_rec_val];
    o.first_len = &state[Index::k_first_len];
    o.first_hit = &state[Index::k_first_hit];
    o.radiance = &state[Index::k_radiance];
    o.film_pos = &state[Index::k_film_pos];
    return o;
  }
};

// A backend bound on one device: its path state and kernels.
class BoundBackend {
 public:
  virtual ~BoundBackend() = default;
  virtual PathOutputs outputs() const = 0;
  // Enqueues the kernels of one batch (rp: the RenderParams written for it;
  // rp.path_capacity paths).
  virtual void enqueue_batch(cl::Context& ctx, const RenderParams& rp) = 0;
  // Whether the path kernel can bin into the film's accumulators itself
  // (RenderParams.lanes_accumulate; no records, no reduction launch), given
  // the film and its bound reduction; binds the kernel to them if so.
  virtual bool bind_film(const Film&, const FilmReduce&) { return false; }
  // The rays this device has traced so far, given its counters after a batch
  // and the count before it.
  virtual std::uint64_t rays(const cl_uint* counters, std::uint64_t before) const = 0;
};

class IntegratorBackend {
 public:
  virtual ~IntegratorBackend() = default;
  virtual std::uint32_t records_per_path() const = 0;    // record slots per path
  virtual std::size_t bytes_per_path() const = 0;        // device state per path, for the batch size
  virtual std::size_t cpu_batch_paths() const = 0;       // paths per batch on CPUs (GPUs: 2^20)
  virtual std::size_t min_batch_paths() const = 0;       // the floor when memory is short
  virtual std::size_t private_bytes() const = 0;         // per work-item, for the CPU work-group size
  // Work-items per CPU work-group where --local-size gives none (cpu_local_size).
  virtual std::size_t cpu_group_items() const { return 64; }
  virtual tof_uint params_integrator() const = 0;        // RenderParams.integrator
  // Allocates the state of `capacity` paths on ctx's device and binds every
  // kernel of the batch to it and to `bb`; `local` is the work-group size to
  // launch with. Called once per device.
  virtual std::unique_ptr<BoundBackend> bind(cl::Context& ctx, cl::Program& prog, const BatchBuffers& bb,
                                             std::size_t capacity, std::size_t local) const = 0;
};

// Throws std::runtime_error (not writable, does not fit), OptionError,
// tof::cl::ClError.
RenderStats run_tiles(const FlatScene& scene, const RenderOptions& opts, const IntegratorBackend& backend);

}  // namespace tof
