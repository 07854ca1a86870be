// The stage loop. A render is a list of pixel tiles (contiguous in raster
// order, sized so the film's accumulators fit the memory budget); each tile is
// traced in batches of samples. A batch runs
//   generate -> [intersect_closest -> shade -> intersect_shadow -> advance] x maxdepth
//   -> <film>_accumulate
// with no host synchronisation between stages: queue counts live on the
// device and every stage is launched at capacity and returns past the count.
// A finished tile is streamed to the output file, so peak memory stays bounded.
#include "render/render.h"
#include "render/film_output.h"
#include "render/bdpt.h"

#include "cl/runtime.h"
#include "film/atomic_file.h"
#include "film/exr_writer.h"
#include "flatten/spectrum.h"
#include "shared/path_state.h"

#include <fmt/format.h>

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <stdexcept>

namespace tof {

std::size_t peak_rss_bytes() {
  struct rusage ru {};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<std::size_t>(ru.ru_maxrss) * 1024u;
}

std::size_t available_memory_bytes() {
  std::ifstream f("/proc/meminfo");
  std::string key;
  std::size_t kb = 0;
  std::string unit;
  while (f >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024u;
  return std::size_t(4) << 30;
}

std::size_t histogram_film_bytes(const FlatScene& s) {
  if (s.film.kind != FilmKind::Histogram || s.film.binsize_m <= 0.0) return 0;
  double bins = std::ceil(s.film.range_m / s.film.binsize_m);
  return static_cast<std::size_t>(double(s.sampler.pixels.size()) * bins * 8.0);
}

namespace {

constexpr std::size_t kSize_float = 4, kSize_float2 = 8, kSize_float4 = 16;
enum Mult { kONE, kBANDS, kRECORDS };
struct FieldInfo {
  const char* name;
  std::size_t elem;
  Mult mult;
};
#define TOF_FIELD_INFO(type, name, mult) FieldInfo{#name, kSize_##type, k##mult},
const FieldInfo kPathFields[] = {TOF_PATH_STATE(TOF_FIELD_INFO)};
#undef TOF_FIELD_INFO

void rowmajor34(const glm::dmat4& m, float* out) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) out[r * 4 + c] = static_cast<float>(m[c][r]);
}

constexpr std::size_t kPacket = 16;  // BVH_PACKET in kernels/common/bvh.cl

struct FilterParamsHost {
  tof_uint type;
  float xwidth, ywidth;
  float alpha, exp_x, exp_y;
  float b, c;
  float tau;
  float max_y;
  float pad[2];
};

class Progress {
 public:
  Progress(bool quiet, std::uint64_t total) : quiet_(quiet), total_(total) {}
  void update(std::uint64_t done) {
    if (quiet_ || total_ == 0) return;
    int width = 40;
    int fill = static_cast<int>(double(done) / double(total_) * width);
    std::fprintf(stderr, "\rRendering: [%s%s] %3d%%", std::string(static_cast<size_t>(fill), '+').c_str(),
                 std::string(static_cast<size_t>(width - fill), ' ').c_str(),
                 static_cast<int>(100.0 * double(done) / double(total_)));
    std::fflush(stderr);
  }
  void done() {
    if (!quiet_ && total_ > 0) std::fprintf(stderr, "\n");
  }

 private:
  bool quiet_;
  std::uint64_t total_;
};

}  // namespace

RenderStats render_scene(const FlatScene& scene, const RenderOptions& opts) {
  auto t_start = std::chrono::steady_clock::now();
  RenderStats stats;
  const FilmSettings& film = scene.film;
  const int nb = scene.features.nbands;

  // Check what can be checked before any work starts.
  if (!scene.integrator.unavailable.empty()) throw SceneError(scene.integrator.unavailable_loc, scene.integrator.unavailable);
  if (scene.integrator.bidirectional) return render_bdpt(scene, opts);  // tofbipath: host/render/bdpt.cpp
  std::string why;
  if (!can_write_file(film.filename, &why))
    throw std::runtime_error(fmt::format("{}: error: cannot write the output \"{}\": {}",
                                         film.filename_loc.str(), film.filename, why));
  // The image film gathers each pixel from its neighbours' samples, so it
  // traces every pixel and masks the crop window / subrange when writing.
  std::vector<int> all_pixels;
  if (film.kind == FilmKind::Image) {
    all_pixels.resize(std::size_t(film.xres) * std::size_t(film.yres));
    for (std::size_t i = 0; i < all_pixels.size(); ++i) all_pixels[i] = static_cast<int>(i);
  }
  const std::vector<int>& pixels = film.kind == FilmKind::Image ? all_pixels : scene.sampler.pixels;
  const std::size_t npix = pixels.size();
  const std::uint32_t spp = static_cast<std::uint32_t>(scene.sampler.spp);
  const bool hist_binned = film.kind == FilmKind::Histogram && film.binsize_m > 0.0;
  const bool hist_raw = film.kind == FilmKind::Histogram && film.binsize_m == 0.0;
  const std::uint32_t nbins =
      hist_binned ? static_cast<std::uint32_t>(std::ceil(film.range_m / film.binsize_m - 1e-9)) : 0;
  stats.film_bytes = histogram_film_bytes(scene);

  cl::DeviceInfo dev = cl::select_device(opts.device);
  stats.device_name = dev.device_name;
  cl::Context ctx(dev);
  auto defines = scene.features.defines();
  // Band-major state on GPUs (coalesced), path-major on CPUs (one path's
  // bands in one cache line); --layout forces either, so the GPU layout is
  // tested on CPUs too.
  if (opts.layout == 1 || (opts.layout < 0 && dev.is_gpu)) defines.push_back("-DTOF_BAND_MAJOR");
  cl::Program prog = ctx.build("tof_program.cl", defines);
  stats.build_seconds = prog.build_seconds();

  const std::uint32_t rpp = 2u * static_cast<std::uint32_t>(scene.integrator.max_depth);
  std::size_t per_path = 3 * 4;  // queues
  for (const auto& f : kPathFields)
    per_path += f.elem * (f.mult == kONE ? 1 : f.mult == kBANDS ? std::size_t(nb) : rpp);

  std::size_t avail = available_memory_bytes();
  std::size_t capacity = opts.path_capacity;
  if (capacity == 0) {
    capacity = dev.is_gpu ? (std::size_t(1) << 20) : (std::size_t(1) << 18);
    std::size_t max_by_mem = std::max<std::size_t>(1024, std::min<std::size_t>(dev.max_alloc_bytes, avail / 4) / per_path);
    capacity = std::min(capacity, max_by_mem);
  }
  // Accumulator bytes per pixel on the device (and once more on the host).
  std::size_t acc_per_pixel = 8;
  if (hist_binned) acc_per_pixel = std::size_t(nbins) * 8 + 8;
  if (film.kind == FilmKind::Signal) acc_per_pixel = film.frequencies_hz.size() * film.phases_rad.size() * 8;
  if (film.kind == FilmKind::GroundTruth) acc_per_pixel = 24;
  if (film.kind == FilmKind::Image) acc_per_pixel = 40;
  std::size_t budget = opts.memory_budget;
  if (budget == 0) budget = std::min<std::size_t>(avail / 3, dev.max_alloc_bytes);
  std::size_t tile_pixels = std::max<std::size_t>(1, budget / (2 * acc_per_pixel));
  if (film.kind == FilmKind::Image) {
    // The image film gathers from neighbouring pixels: one tile, all pixels.
    tile_pixels = npix;
    capacity = std::max(capacity, npix);
  }
  tile_pixels = std::min({tile_pixels, npix, capacity});
  if (tile_pixels == 0) throw std::runtime_error("the sampler selects no pixels");
  if (acc_per_pixel * tile_pixels * 2 > avail && film.kind != FilmKind::Image)
    throw std::runtime_error(fmt::format("the film needs {:.1f} MiB per pixel tile but only {:.1f} MiB are available",
                                         acc_per_pixel * tile_pixels * 2 / 1048576.0, avail / 1048576.0));
  const std::uint32_t spp_batch =
      static_cast<std::uint32_t>(std::clamp<std::size_t>(capacity / tile_pixels, 1, spp));
  capacity = tile_pixels * spp_batch;

  // Scene buffers.
  auto b_nodes = ctx.upload(scene.bvh_cells);
  auto b_prims = ctx.upload(scene.prims);
  auto b_pos = ctx.upload(scene.positions);
  auto b_nrm = ctx.upload(scene.normals);
  auto b_uv = ctx.upload(scene.uvs);
  auto b_tris = ctx.upload(scene.tris);
  auto b_quad = ctx.upload(scene.quadrics);
  auto b_surf = ctx.upload(scene.surfaces);
  auto b_mat = ctx.upload(scene.materials);
  auto b_spec = ctx.upload(scene.spectra);
  auto b_lights = ctx.upload(scene.lights);
  auto b_cdf = ctx.upload(scene.light_cdf);
  auto b_light_data = ctx.upload(scene.light_data);
  auto b_tex_nodes = ctx.upload(scene.tex_nodes);
  auto b_tex_data = ctx.upload(scene.tex_data);
  auto b_mat_tex = ctx.upload(scene.mat_tex);
  auto b_params = ctx.alloc(sizeof(RenderParams), nullptr, CL_MEM_READ_ONLY);
  auto b_pixels = ctx.alloc(tile_pixels * 4);
  auto b_counters = ctx.alloc(Q_COUNT * 4);
  auto b_qa = ctx.alloc(capacity * 4), b_qb = ctx.alloc(capacity * 4), b_qs = ctx.alloc(capacity * 4);
  std::vector<cl::Buffer> state;
  int idx_rec_len = -1, idx_rec_val = -1, idx_first = -1, idx_film_pos = -1, idx_radiance = -1;
  for (const auto& f : kPathFields) {
    std::size_t n = f.mult == kONE ? 1 : f.mult == kBANDS ? std::size_t(nb) : rpp;
    std::string name = f.name;
    int i = static_cast<int>(state.size());
    if (name == "rec_len") idx_rec_len = i;
    if (name == "rec_val") idx_rec_val = i;
    if (name == "first_len") idx_first = i;
    if (name == "film_pos") idx_film_pos = i;
    if (name == "radiance") idx_radiance = i;
    state.push_back(ctx.alloc(capacity * n * f.elem));
  }

  // Bind the common stage arguments.
  const char* stage_names[] = {"generate", "intersect_closest", "shade", "intersect_shadow", "advance"};
  cl_kernel stages[5];
  for (int s = 0; s < 5; ++s) {
    cl_kernel k = prog.kernel(stage_names[s]);
    stages[s] = k;
    cl::set_args(k, stage_names[s], b_params, b_nodes, b_prims, b_pos, b_nrm, b_uv, b_tris, b_quad,
                 b_surf, b_mat, b_spec, b_lights, b_cdf, b_pixels, b_counters, b_qa, b_qb, b_qs,
                 b_light_data, b_tex_nodes, b_tex_data, b_mat_tex);
    cl_uint arg = 22;
    for (auto& buf : state) {
      cl_mem m = buf.get();
      CL_CHECK_STAGE(clSetKernelArg(k, arg++, sizeof(cl_mem), &m), stage_names[s]);
    }
  }
  // Work-group sizes on CPUs. PoCL runs a work-group's items on one thread
  // whose stack (8 MiB) holds every item's private arrays; left to choose it
  // takes groups of up to 4096, and with many bands (--nbands 224 on the
  // Cornell box) that overflowed the stack and crashed. PoCL reports a
  // placeholder for CL_KERNEL_PRIVATE_MEM_SIZE (1024 bytes for every kernel),
  // so it is estimated: 1 KiB plus 12 bytes a band (28 with textures),
  // fitted above the measured limit (4096 items crash from 224 bands and run
  // at 192, where the estimate already says 13 MiB).
  // The default is 64 items: measured as fast as 256 and 1024 on the Cornell
  // box (3.24-3.30 s against 3.21-3.33 s, 16 spp), far from the limit. An
  // explicit --local-size that cannot fit is refused before anything runs.
  // GPUs keep the driver's choice.
  std::size_t local[5];
  const std::size_t priv_est = 1024 + std::size_t(scene.features.textures ? 28 : 12) * std::size_t(nb);  // bytes
  for (int s = 0; s < 5; ++s) {
    local[s] = opts.local_size;
    if (dev.is_gpu) continue;
    if (opts.local_size != 0) {
      if (priv_est * opts.local_size > (std::size_t(8) << 20))
        throw std::runtime_error(fmt::format(
            "--local-size {}: about {} bytes of private memory per work-item make {:.1f} MiB per work-group, more than "
            "a CPU thread's 8 MiB stack holds; use {} or less",
            opts.local_size, priv_est, priv_est * opts.local_size / 1048576.0, (std::size_t(8) << 20) / priv_est));
      continue;
    }
    std::size_t l = 64;
    while (l > 1 && priv_est * l > (std::size_t(4) << 20)) l /= 2;
    local[s] = l;
  }

  // Film accumulators on the device.
  cl::Buffer b_acc, b_outside, b_freq, b_phase, b_filter, b_bandxyz;
  cl_kernel reduce = nullptr;
  const std::size_t nf = film.frequencies_hz.size(), nphase = film.phases_rad.size();
  std::size_t acc_len = 0;  // doubles per tile
  if (hist_binned) {
    acc_len = tile_pixels * nbins;
    b_acc = ctx.alloc(acc_len * 8);
    b_outside = ctx.alloc(tile_pixels * 8);
    reduce = prog.kernel("histogram_accumulate");
    cl::set_args(reduce, "histogram_accumulate", b_params, state[idx_rec_len], state[idx_rec_val], b_acc,
                 b_outside, static_cast<float>(film.binsize_m), nbins);
  } else if (film.kind == FilmKind::Signal) {
    acc_len = tile_pixels * nf * nphase;
    b_acc = ctx.alloc(acc_len * 8);
    b_freq = ctx.upload(film.frequencies_hz);
    b_phase = ctx.upload(film.phases_rad);
    reduce = prog.kernel("signal_accumulate");
    cl::set_args(reduce, "signal_accumulate", b_params, state[idx_rec_len], state[idx_rec_val], b_freq,
                 b_phase, static_cast<cl_uint>(nf), static_cast<cl_uint>(nphase), b_acc);
  } else if (film.kind == FilmKind::GroundTruth) {
    acc_len = tile_pixels * 3;
    b_acc = ctx.alloc(acc_len * 8);
    reduce = prog.kernel("groundtruth_accumulate");
    cl::set_args(reduce, "groundtruth_accumulate", b_params, state[idx_rec_val], state[idx_first], b_acc);
  } else if (film.kind == FilmKind::Image) {
    acc_len = tile_pixels * 5;
    b_acc = ctx.alloc(acc_len * 8);
    FilterParamsHost fp{};
    const FilterSettings& fs = scene.filter;
    fp.type = fs.type == "gaussian" ? 1 : fs.type == "mitchell" ? 2 : fs.type == "triangle" ? 3 : fs.type == "sinc" ? 4 : 0;
    fp.xwidth = fs.xwidth;
    fp.ywidth = fs.ywidth;
    fp.alpha = fs.alpha;
    fp.exp_x = std::exp(-fs.alpha * fs.xwidth * fs.xwidth);
    fp.exp_y = std::exp(-fs.alpha * fs.ywidth * fs.ywidth);
    fp.b = fs.b;
    fp.c = fs.c;
    fp.tau = fs.tau;
    fp.max_y = static_cast<float>(std::min(film.max_sample_luminance, 3.0e38));
    b_filter = ctx.alloc(sizeof(fp), &fp, CL_MEM_READ_ONLY);
    auto w = band_xyz_weights(scene.integrator.lambda_min_nm, scene.integrator.lambda_max_nm, nb);
    std::vector<float> wf;
    for (auto& v : w) {
      wf.push_back(float(v.x));
      wf.push_back(float(v.y));
      wf.push_back(float(v.z));
    }
    b_bandxyz = ctx.upload(wf);
    reduce = prog.kernel("image_accumulate");
    cl::set_args(reduce, "image_accumulate", b_params, b_filter, state[idx_radiance], state[idx_film_pos],
                 b_bandxyz, b_acc);
  }

  // Render parameters common to all batches.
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
  rp.total_spp = spp;
  rp.seed = opts.seed;
  rp.sampler_type = scene.sampler.kind;
  rp.strata_x = static_cast<tof_uint>(scene.sampler.strata_x);
  rp.strata_y = static_cast<tof_uint>(scene.sampler.strata_y);
  rp.max_depth = static_cast<tof_uint>(scene.integrator.max_depth);
  rp.integrator = scene.integrator.kind == IntegratorKind::Path ? INTEGRATOR_PATH
                  : scene.integrator.light_after_specular ? INTEGRATOR_DIRECT_SPECULAR
                                                          : INTEGRATOR_DIRECT;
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

  // Output.
  FilmOutput fo(scene, spp, nbins, stats);  // opens the output now: an unwritable path fails here
  std::vector<double> host_acc(acc_len), host_outside;

  Progress progress(opts.quiet, std::uint64_t(npix) * spp);
  std::uint64_t done = 0;
  for (std::size_t t0 = 0; t0 < npix; t0 += tile_pixels) {
    std::size_t tp = std::min(tile_pixels, npix - t0);
    std::vector<cl_uint> ids(pixels.begin() + static_cast<long>(t0), pixels.begin() + static_cast<long>(t0 + tp));
    ctx.write(b_pixels, ids.data(), ids.size() * 4);
    if (b_acc.get()) ctx.fill_zero(b_acc);
    if (b_outside.get()) ctx.fill_zero(b_outside);
    fo.begin_tile(tp);
    for (std::uint32_t s0 = 0; s0 < spp; s0 += spp_batch) {
      std::uint32_t sb = std::min(spp_batch, spp - s0);
      rp.pixel_count = static_cast<tof_uint>(tp);
      rp.spp_batch = sb;
      rp.sample_offset = s0;
      rp.path_capacity = static_cast<tof_uint>(tp * sb);
      ctx.write(b_params, &rp, sizeof(rp));
      std::size_t n = tp * sb;
      ctx.launch(stages[0], n, local[0], "generate");
      for (int d = 0; d < scene.integrator.max_depth; ++d) {
        // The intersect stages trace packets of kPacket queue entries per
        // work-item (kernels/common/bvh.cl, BVH_PACKET) unless alpha cut-outs are in.
        const std::size_t per = !scene.features.alpha ? kPacket : 1;
        ctx.launch(stages[1], (n + per - 1) / per, local[1], "intersect_closest");
        ctx.launch(stages[2], n, local[2], "shade");
        ctx.launch(stages[3], (n + per - 1) / per, local[3], "intersect_shadow");
        ctx.launch(stages[4], 1, 0, "advance");
      }
      if (reduce) ctx.launch(reduce, tp, 0, "reduce");
      ctx.finish();
      cl_uint cnt[Q_COUNT];
      ctx.read(b_counters, cnt, sizeof(cnt));
      stats.rays = (std::uint64_t(cnt[Q_TOTAL_HI]) << 32) | cnt[Q_TOTAL_LO];  // cumulative on the device
      if (hist_raw)
        fo.add_raw(tp, sb, rpp, ctx.download<float>(state[idx_rec_len], n * rpp),
                   ctx.download<float>(state[idx_rec_val], n * rpp));
      done += std::uint64_t(tp) * sb;
      progress.update(done);
    }
    // The tile is complete: fold it into the output.
    if (acc_len) ctx.read(b_acc, host_acc.data(), host_acc.size() * 8);
    if (hist_binned) host_outside = ctx.download<double>(b_outside, tp);
    fo.end_tile(pixels, t0, tp, host_acc, host_outside);
  }
  progress.done();

  fo.finish();
  stats.samples = std::uint64_t(npix) * spp;
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  stats.peak_rss_bytes = peak_rss_bytes();
  return stats;
}

}  // namespace tof
