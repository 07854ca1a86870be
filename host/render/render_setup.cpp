#include "render/render_setup.h"

#include "render/device_types.h"
#include "render/quantity_format.h"
#include "shared/fast_mod.h"

#include "film/atomic_file.h"
#include "flatten/spectrum.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tof::render_setup {

namespace {

void rowmajor34(const glm::dmat4& m, float* out) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) out[r * 4 + c] = static_cast<float>(m[c][r]);
}

}  // namespace

PixelList restrict_pixels(const PixelList& p, std::uint64_t begin, std::uint64_t end) {
  if (p.empty()) return p;
  if (begin <= std::uint64_t(p[0]) && end > std::uint64_t(p[p.size() - 1])) return p;  // all of it
  PixelList r;
  if (!p.rect) {
    for (int id : p.ids)
      if (std::uint64_t(id) >= begin && std::uint64_t(id) < end) r.ids.push_back(id);
    return r;
  }
  // Rows of the rectangle, clipped to the raster range.
  for (std::uint64_t y = std::uint64_t(p.y0); y < std::uint64_t(p.y1); ++y) {
    const std::uint64_t row = y * std::uint64_t(p.xres);
    if (row + std::uint64_t(p.x1) <= begin) continue;
    if (row + std::uint64_t(p.x0) >= end) break;
    for (std::uint64_t x = std::uint64_t(p.x0); x < std::uint64_t(p.x1); ++x)
      if (row + x >= begin && row + x < end) r.ids.push_back(int(row + x));
  }
  return r;
}

FilmPlan plan_film(const FlatScene& scene, const RenderOptions& opts) {
  const FilmSettings& film = scene.film;
  std::string why;
  if (!opts.partial_path.empty()) {
    if (!can_write_file(opts.partial_path, &why))
      throw std::runtime_error(fmt::format("cannot write the partial film \"{}\": {}", opts.partial_path, why));
  } else if (!can_write_file(film.filename, &why)) {
    throw std::runtime_error(fmt::format("{}: error: cannot write the output \"{}\": {}",
                                         film.filename_loc.str(), film.filename, why));
  }
  FilmPlan fp;
  fp.spp = static_cast<std::uint32_t>(scene.sampler.spp);
  const std::uint64_t npix_film = std::uint64_t(film.xres) * std::uint64_t(film.yres);
  fp.sample_begin = static_cast<std::uint32_t>(opts.sample_begin);
  fp.sample_end = opts.sample_end ? static_cast<std::uint32_t>(opts.sample_end) : fp.spp;
  fp.pixel_begin = opts.pixel_begin;
  fp.pixel_end = opts.pixel_end ? opts.pixel_end : npix_film;
  if (fp.sample_begin >= fp.sample_end || fp.sample_end > fp.spp)
    throw OptionError(fmt::format("--samples {}:{}: the render has {} samples per pixel (0 <= A < B <= {})",
                                  fp.sample_begin, fp.sample_end, fp.spp, fp.spp));
  if (fp.pixel_begin >= fp.pixel_end || fp.pixel_end > npix_film)
    throw OptionError(fmt::format("--pixels {}:{}: the film has {} x {} = {} pixels (0 <= A < B <= {})",
                                  fp.pixel_begin, fp.pixel_end, film.xres, film.yres, npix_film, npix_film));
  // A --pixels range that holds none of the pixels the sampler selects (a
  // subrange sampler) is an empty part: run_tiles writes it without
  // rendering, so that every part of a partition exists and merges.
  // The image film traces its tiles' halos as well (BatchPlan::image).
  fp.pixels = restrict_pixels(scene.sampler.pixels, fp.pixel_begin, fp.pixel_end);
  fp.film = make_film(scene);
  fp.binned = fp.film->binned();
  fp.raw = fp.film->raw();
  fp.streamed = fp.binned || fp.raw || film.kind == FilmKind::GroundTruth;
  fp.acc_values = std::max<std::size_t>(1, fp.film->values() + (fp.binned ? 1 : 0));
  fp.acc_per_pixel = fp.acc_values * kAccBytesPerValue;
  fp.output_bytes = opts.partial_path.empty() ? fp.film->output_bytes() : 0;
  return fp;
}

BatchPlan plan_batches(const FlatScene& scene, const FilmPlan& fp, const RenderOptions& opts,
                       const cl::DeviceInfo& dev, std::size_t per_path, std::size_t cpu_capacity,
                       std::size_t min_capacity) {
  const FilmSettings& film = scene.film;
  const std::size_t npix = fp.pixels.size();
  // The accumulators live on the device and again on the host, the paths on
  // the device: a GPU's own memory (CL_DEVICE_GLOBAL_MEM_SIZE) bounds them as
  // the host's does (on a CPU device they are the same memory).
  std::size_t avail = available_memory_bytes();
  if (dev.is_gpu) avail = std::min<std::size_t>(avail, dev.global_mem_bytes);
  BatchPlan bp;
  bp.capacity = opts.path_capacity;
  if (bp.capacity == 0) {
    bp.capacity = dev.is_gpu ? (std::size_t(1) << 20) : cpu_capacity;
    std::size_t max_by_mem =
        std::max<std::size_t>(min_capacity, std::min<std::size_t>(dev.max_alloc_bytes, avail / 4) / per_path);
    bp.capacity = std::min(bp.capacity, max_by_mem);
  }
  std::size_t budget = opts.memory_budget;
  if (budget == 0) budget = std::min<std::size_t>(avail / 3, dev.max_alloc_bytes);
  // A film whose single pixel does not fit (a signal film with 10^5
  // frequencies x 100 phases: 305 MiB a pixel) is refused, not run into bad_alloc.
  // The output's buffers (its writer's rows, tables and libraries') are
  // charged first; the tiles get the rest.
  if (fp.output_bytes + fp.acc_per_pixel > budget)
    throw OptionError(fmt::format(
        "the {} film needs {} of accumulators per pixel (on the device and in the host's tiles in flight){}, "
        "more than the memory budget of {}; raise --memory-budget (MiB) or make the film smaller{}",
        fp.film->name(), format_bytes(double(fp.acc_per_pixel)),
        fp.output_bytes == 0 ? std::string()
                             : fmt::format(" and {} for its output's buffers, {} in all",
                                           format_bytes(double(fp.output_bytes)),
                                           format_bytes(double(fp.output_bytes + fp.acc_per_pixel))),
        format_bytes(double(budget)), fp.film->smaller_hint()));
  bp.tile_pixels = bp.budget_pixels = std::max<std::size_t>(1, (budget - fp.output_bytes) / fp.acc_per_pixel);
  if (film.kind == FilmKind::Image) bp.tile_image(scene, fp.pixels, bp.capacity);
  // Text films: eight tiles or more from 4096 pixels on, so that the writer
  // thread formats and writes tile k while tile k + 1 renders (one tile's
  // text could only be written once the whole render is done), and the text
  // of the last tile, written after the render, is short. Measured on the
  // corner at 128 spp (BENCHMARKS.md, "Text output and the final fsync"): eight tiles 0.70 s against
  // four 0.77 s (output wait 0.019 against 0.037 s, the reduction's
  // accumulators closer in cache), the same at 1024 spp.
  if (fp.streamed && npix >= 4096)
    bp.tile_pixels = std::min(bp.tile_pixels, (npix + 7) / 8);
  if (film.kind != FilmKind::Image) {
    bp.tile_pixels = std::min({bp.tile_pixels, npix, bp.capacity});
    bp.acc_pixels = bp.tile_pixels;
  }
  if (bp.tile_pixels == 0) throw std::runtime_error("the sampler selects no pixels");
  if (fp.acc_per_pixel * bp.acc_pixels + fp.output_bytes > avail)
    throw std::runtime_error(fmt::format("the film needs {} per pixel tile but only {} are available",
                                         format_bytes(double(fp.acc_per_pixel * bp.acc_pixels + fp.output_bytes)),
                                         format_bytes(double(avail))));
  const std::size_t nsamples = fp.sample_end - fp.sample_begin;
  bp.spp_batch = static_cast<std::uint32_t>(std::clamp<std::size_t>(bp.capacity / bp.tile_pixels, 1, nsamples));
  // The progress bar moves once a batch: split a render into 8 or more
  // batches while each keeps 2^16 paths (CPU; GPU 2^19) or more, as many as
  // a launch needs to fill the device. Results do not depend on the split.
  if (opts.path_capacity == 0) {
    const std::size_t floor_paths = dev.is_gpu ? (std::size_t(1) << 19) : (std::size_t(1) << 16);
    const std::size_t eighth = (nsamples + 7) / 8;
    const std::size_t by_floor = (floor_paths + bp.tile_pixels - 1) / bp.tile_pixels;
    bp.spp_batch = static_cast<std::uint32_t>(
        std::min<std::size_t>(bp.spp_batch, std::max<std::size_t>({eighth, by_floor, 1})));
  }
  bp.capacity = bp.tile_pixels * bp.spp_batch;
  return bp;
}

void BatchPlan::tile_image(const FlatScene& scene, const PixelList& pixels, std::size_t traced_pixels) {
  // The image film gathers from neighbouring pixels: tiles traced with their
  // filter's halo, in bands whose accumulators fit the budget (image_tiles.h).
  const FilmSettings& film = scene.film;
  image = ImageTiling(pixels, filter_halo(scene.filter.xwidth, film.xres), filter_halo(scene.filter.ywidth, film.yres),
                      film.xres, film.yres, budget_pixels, traced_pixels);
  tile_pixels = image.max_traced_pixels();
  acc_pixels = image.max_interior_pixels();
  capacity = std::max(capacity, tile_pixels);  // a tile traces one sample of each pixel at least
}

namespace {
// Every FlatScene array the scene buffers are uploaded from holds elements
// of the size the kernels read (render/device_types.h).
using namespace device_types;
#define TOF_SCENE_BUFFER_SIZE_CHECK(type, name, member)                                \
  static_assert(sizeof(type) == sizeof(decltype(FlatScene::member)::value_type),        \
                "scene buffer " #name ": FlatScene::" #member " does not hold the kernels' " #type);
TOF_SCENE_BUFFERS(TOF_SCENE_BUFFER_SIZE_CHECK)
#undef TOF_SCENE_BUFFER_SIZE_CHECK
}  // namespace

SceneBuffers upload_scene(cl::Context& ctx, const FlatScene& scene) {
  SceneBuffers b;
#define TOF_SCENE_BUFFER_UPLOAD(type, name, member) b.name = ctx.upload(scene.member);
  TOF_SCENE_BUFFERS(TOF_SCENE_BUFFER_UPLOAD)
#undef TOF_SCENE_BUFFER_UPLOAD
  return b;
}

void bind_scene(cl::KernelArgs& args, const SceneBuffers& sb) {
#define TOF_SCENE_BUFFER_BIND(type, name, member) args.add(sb.name);
  TOF_SCENE_BUFFERS(TOF_SCENE_BUFFER_BIND)
#undef TOF_SCENE_BUFFER_BIND
}
RenderParams base_params(const FlatScene& scene, const RenderOptions& opts, std::uint32_t rpp,
                         RenderStats& stats) {
  const FilmSettings& film = scene.film;
  RenderParams rp{};
  rowmajor34(scene.camera.camera_to_world, rp.camera_to_world);
  rp.screen_min[0] = float(scene.camera.screen[0]);
  rp.screen_max[0] = float(scene.camera.screen[1]);
  rp.screen_min[1] = float(scene.camera.screen[2]);
  rp.screen_max[1] = float(scene.camera.screen[3]);
  rp.lens_radius = float(scene.camera.lens_radius);
  rp.focal_distance = float(scene.camera.focal_distance);
  rp.tan_half_fov = float(std::tan(scene.camera.fov_deg * 0.5 * 3.14159265358979323846 / 180.0));
  rp.camera_type = scene.camera.type;
  rp.width = film.xres;
  rp.height = film.yres;
  rp.total_spp = static_cast<tof_uint>(scene.sampler.spp);
  rp.ld_mod_magic = tof_mod_magic(rp.total_spp);
  rp.seed = opts.seed;
  rp.sampler_type = scene.sampler.kind;
  rp.strata_x = static_cast<tof_uint>(scene.sampler.strata_x);
  rp.strata_y = static_cast<tof_uint>(scene.sampler.strata_y);
  rp.max_depth = static_cast<tof_uint>(scene.integrator.max_depth);
  rp.num_lights = static_cast<tof_uint>(scene.lights.size());
  rp.records_per_path = rpp;
  rp.film_range_m = float(std::min(film.range_m, 3.0e38));
  // A histogram's paths end at its range, since nothing past it is kept. The
  // out-of-range warning is then a lower bound; --trace-past-range traces
  // them to the end to state the exact fraction.
  rp.path_cut_m = film.kind == FilmKind::Histogram && !opts.trace_past_range ? rp.film_range_m : 3.0e38f;
  stats.outside_is_lower_bound = rp.path_cut_m < 3.0e38f;
  rp.rr_threshold = 1.0f;
  rp.rr_start_depth = static_cast<tof_uint>(scene.integrator.rr_start_depth);
  rp.scene_radius = float(scene.scene_radius);
  rp.infinite_light = scene.infinite_light;
  rp.camera_medium = static_cast<tof_uint>(scene.camera_medium + 1);
  return rp;
}

// PoCL runs a work-group's items on one thread whose stack (8 MiB) holds
// every item's private arrays; left to choose it takes groups of up to 4096,
// and with many bands (--nbands 224 on the Cornell box) that overflowed the
// stack and crashed. PoCL reports a placeholder for
// CL_KERNEL_PRIVATE_MEM_SIZE (1024 bytes for every kernel), so the callers
// estimate it. The default is the backend's `preferred`
// (IntegratorBackend::cpu_group_items), 64 items for a work-item a path:
// measured as fast as 256 and 1024 on the Cornell box (3.24-3.30 s against
// 3.21-3.33 s, 16 spp), far from the limit. GPUs keep the driver's choice.
std::size_t cpu_local_size(const cl::DeviceInfo& dev, const RenderOptions& opts, std::size_t private_bytes,
                           std::size_t preferred) {
  if (dev.is_gpu) return opts.local_size;
  const std::size_t stack = std::size_t(8) << 20;
  if (opts.local_size != 0) {
    if (private_bytes * opts.local_size > stack)
      throw OptionError(fmt::format(
          "--local-size {}: about {} bytes of private memory per work-item make {:.1f} MiB per work-group, more than "
          "a CPU thread's 8 MiB stack holds; use {} or less",
          opts.local_size, private_bytes, private_bytes * opts.local_size / 1048576.0, stack / private_bytes));
    return opts.local_size;
  }
  std::size_t l = std::max<std::size_t>(1, preferred);
  while (l > 1 && private_bytes * l > stack / 2) l /= 2;
  return l;
}

Progress::Progress(bool quiet, std::uint64_t total) : quiet_(quiet), total_(total) {
  t0_ = t_update_ = std::chrono::steady_clock::now();
  if (quiet_ || total_ == 0) return;
  ticker_ = std::thread([this] {
    std::unique_lock<std::mutex> lk(m_);
    while (!stop_) {
      draw_locked(false);
      cv_.wait_for(lk, std::chrono::milliseconds(200));
    }
  });
}

Progress::~Progress() { stop(); }

void Progress::stop() {
  {
    std::lock_guard<std::mutex> lk(m_);
    stop_ = true;
  }
  cv_.notify_all();
  if (ticker_.joinable()) ticker_.join();
}

void Progress::update(std::uint64_t done) {
  if (quiet_ || total_ == 0) return;
  std::lock_guard<std::mutex> lk(m_);
  last_step_ = done > done_ ? done - done_ : last_step_;
  done_ = done;
  t_update_ = std::chrono::steady_clock::now();
  draw_locked(false);
}

void Progress::writing() {
  if (quiet_ || total_ == 0) return;
  std::lock_guard<std::mutex> lk(m_);
  label_ = "Writing  ";
  draw_locked(false);
}

void Progress::done() {
  if (quiet_ || total_ == 0 || finished_) return;
  stop();
  std::lock_guard<std::mutex> lk(m_);
  finished_ = true;
  done_ = total_;
  draw_locked(true);
  std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

namespace {
std::string clock_text(double s) {
  if (!(s >= 0) || s > 359999) return "--:--";
  const long t = static_cast<long>(s + 0.5);
  return t >= 3600 ? fmt::format("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60)
                   : fmt::format("{:02}:{:02}", t / 60, t % 60);
}
}  // namespace

void Progress::draw_locked(bool final) {
  using sec = std::chrono::duration<double>;
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = sec(now - t0_).count();
  // Between updates, move on at the average rate so far, but not past the
  // end of the batch in flight (its size: the last step).
  double est = double(done_);
  if (!final && done_ > 0 && done_ < total_) {
    const double rate = double(done_) / std::max(1e-9, sec(t_update_ - t0_).count());
    const double ahead = rate * sec(now - t_update_).count();
    est += std::min(ahead, 0.99 * double(std::max<std::uint64_t>(last_step_, 1)));
  }
  const double f = std::clamp(est / double(total_), 0.0, 1.0);
  const int width = 40, fill = static_cast<int>(f * width);
  const std::string eta = final ? "" : done_ == 0 || f <= 0 ? ", ETA --:--" : ", ETA " + clock_text(elapsed * (1 - f) / f);
  std::fprintf(stderr, "\r%s: [%s%s] %3d%% %s%s   ", label_, std::string(static_cast<size_t>(fill), '+').c_str(),
               std::string(static_cast<size_t>(width - fill), ' ').c_str(), static_cast<int>(100.0 * f),
               clock_text(elapsed).c_str(), eta.c_str());
  std::fflush(stderr);
}

}  // namespace tof::render_setup
