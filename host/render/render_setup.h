// What the tile driver (tile_driver.cpp) sets up for every integrator
// backend (render.cpp, bdpt.cpp): the traced pixels and the film's kind
// (film/film.h: its accumulators, reduction and output), the tile and batch
// sizes that fit the memory, the scene buffers on the device, the per-render
// constants and the CPU work-group size.
#pragma once

#include "cl/runtime.h"
#include "film/film.h"
#include "flatten/flat_scene.h"
#include "render/image_tiles.h"
#include "render/render.h"
#include "shared/scene_buffers.h"

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>
#include <cstdio>
#include <string>
#include <vector>

namespace tof::render_setup {

// An exact accumulator (kernels/shared/fixed_point.h) takes 16 bytes on the
// device and 16 in each of the host's tiles in flight: the tile the writer
// thread formats, the one read back or queued for it, and a spare the next
// read goes into (tile_driver.cpp TileQueue). --memory-budget charges all
// four (docs/memory.md): measured, counting one host copy let a budget of 64
// MiB peak at 122 MiB over the fixed base.
constexpr std::size_t kAccBytesPerValue = 16 * (1 + 3);

struct FilmPlan {
  PixelList pixels;          // sampled, raster ids in raster order (the image film traces halos too: BatchPlan::image)
  std::uint32_t spp = 1;     // samples per pixel of the whole render
  // This render's share (--samples, --pixels): samples [sample_begin,
  // sample_end) of the pixels with raster ids in [pixel_begin, pixel_end).
  std::uint32_t sample_begin = 0, sample_end = 1;
  std::uint64_t pixel_begin = 0, pixel_end = 0;
  std::shared_ptr<const Film> film;  // the film's kind: its accumulators and reduction (film/film.h)
  bool binned = false, raw = false;  // histogram with bins / raw records
  // Histogram, raw and groundtruth films: each tile's pixels are written
  // out (text, npy, h5) while the next tile renders.
  bool streamed = false;
  // Accumulator bytes per pixel charged to the memory budget: kAccBytesPerValue
  // for each of its values (their number: acc_values, the binned histogram's
  // out-of-range energy included).
  std::size_t acc_values = 1, acc_per_pixel = kAccBytesPerValue;
  // Bytes the output holds whatever the tiles (Film::output_bytes; 0 for a
  // partial film), charged to the memory budget first.
  std::size_t output_bytes = 0;
};
// The pixels of p with raster ids in [begin, end), in raster order.
PixelList restrict_pixels(const PixelList& p, std::uint64_t begin, std::uint64_t end);

// Fails (runtime_error with file:line:col) if the output cannot be written.
// Checks the --samples and --pixels ranges (OptionError).
FilmPlan plan_film(const FlatScene& scene, const RenderOptions& opts);

struct BatchPlan {
  std::size_t tile_pixels = 0, capacity = 0;  // traced pixels per tile (at most), paths per batch
  std::uint32_t spp_batch = 1;                // samples per pixel per batch
  std::size_t budget_pixels = 0;              // pixels whose accumulators (device and host) fit the budget
  std::size_t acc_pixels = 0;                 // pixels whose accumulators a tile holds on the device
  ImageTiling image;                          // the image film's tiles and bands (image_tiles.h)
  // The image film: tiles tracing at most traced_pixels (and bands within
  // budget_pixels); sets image, tile_pixels, acc_pixels and capacity.
  void tile_image(const FlatScene& scene, const PixelList& pixels, std::size_t traced_pixels);
};
// per_path: device bytes per path; cpu_capacity: paths per batch on CPUs
// (GPUs: 2^20) unless --batch-paths; min_capacity: the floor when memory is short.
BatchPlan plan_batches(const FlatScene& scene, const FilmPlan& fp, const RenderOptions& opts,
                       const cl::DeviceInfo& dev, std::size_t per_path, std::size_t cpu_capacity,
                       std::size_t min_capacity);

// The scene on the device: one buffer per entry of TOF_SCENE_BUFFERS
// (kernels/shared/scene_buffers.h), named as the kernels' Scene names it.
#define TOF_SCENE_BUFFER_MEMBER(type, name, member) cl::Buffer name;
struct SceneBuffers {
  TOF_SCENE_BUFFERS(TOF_SCENE_BUFFER_MEMBER)
};
#undef TOF_SCENE_BUFFER_MEMBER
SceneBuffers upload_scene(cl::Context& ctx, const FlatScene& scene);
// Sets the scene buffers as the next arguments, in the list's order: every
// kernel takes them first (SCENE_PARAMS, kernels/common/scene.cl).
void bind_scene(cl::KernelArgs& args, const SceneBuffers& sb);

// Per-render constants but the integrator kind and the per-batch fields;
// sets stats.outside_is_lower_bound.
RenderParams base_params(const FlatScene& scene, const RenderOptions& opts, std::uint32_t rpp,
                         RenderStats& stats);

// Work-group size on CPUs from an estimate of a work-item's private bytes
// (see render_setup.cpp); 0 (the driver's choice) on GPUs; an explicit
// --local-size that cannot fit throws.
std::size_t cpu_local_size(const cl::DeviceInfo& dev, const RenderOptions& opts, std::size_t private_bytes,
                           std::size_t preferred);

}  // namespace tof::render_setup
namespace tof::render_setup {

// The progress bar on stderr (off with --quiet): the samples done, elapsed
// time and ETA. A ticker thread redraws it 5 times a second, moving on
// between batches at the rate measured so far (never past the next batch's
// end), so a render of few large batches still moves smoothly. writing()
// relabels it while the output is written; done() ends the line.
class Progress {
 public:
  Progress(bool quiet, std::uint64_t total);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;
  void update(std::uint64_t done);  // samples finished so far
  void writing();
  void done();

 private:
  void draw_locked(bool final);
  void stop();

  bool quiet_;
  std::uint64_t total_, done_ = 0, last_step_ = 0;
  std::chrono::steady_clock::time_point t0_, t_update_;
  const char* label_ = "Rendering";
  bool finished_ = false, stop_ = false;
  std::mutex m_;
  std::condition_variable cv_;
  std::thread ticker_;
};

}  // namespace tof::render_setup
