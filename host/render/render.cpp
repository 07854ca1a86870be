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
#include "render/render_setup.h"
#include "render/bdpt.h"
#include "render/kernel_program.h"

#include "cl/runtime.h"
#include "film/atomic_file.h"
#include "film/exr_writer.h"
#include "flatten/spectrum.h"
#include "shared/path_state.h"

#include <fmt/format.h>

#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <sstream>
#include <memory>
#include <stdexcept>

namespace tof {

std::size_t peak_rss_bytes() {
  struct rusage ru {};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<std::size_t>(ru.ru_maxrss) * 1024u;
}

double seconds_since_process_start() {
  static const auto first = std::chrono::steady_clock::now();
  // Field 22 of /proc/self/stat: start time in clock ticks after boot.
  std::ifstream f("/proc/self/stat");
  std::string stat((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  auto rp = stat.rfind(')');
  timespec now {};
  if (rp != std::string::npos && clock_gettime(CLOCK_BOOTTIME, &now) == 0) {
    std::istringstream is(stat.substr(rp + 2));
    std::string field;
    for (int i = 3; i < 22 && is >> field; ++i) {
    }
    unsigned long long ticks = 0;
    if (is >> ticks) {
      double up = double(now.tv_sec) + double(now.tv_nsec) * 1e-9;
      return up - double(ticks) / double(sysconf(_SC_CLK_TCK));
    }
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - first).count();
}

void finish_profile(const cl::Context& ctx, const FilmOutput& fo, RenderStats& stats) {
  auto now = std::chrono::steady_clock::now();
  stats.wall_seconds = seconds_since_process_start();
  if (ctx.launched())
    stats.startup_seconds = stats.wall_seconds - std::chrono::duration<double>(now - ctx.first_launch()).count();
  for (const auto& s : ctx.profile()) stats.stages.push_back({s.stage, s.seconds, s.launches});
  stats.output_writer_seconds = fo.writer_seconds();
  stats.output_blocking_seconds = fo.blocking_seconds();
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

constexpr std::size_t kPacket = 16;  // BVH_PACKET in kernels/common/bvh.cl


}  // namespace

RenderStats render_scene(const FlatScene& scene, const RenderOptions& opts) {
  using namespace render_setup;
  auto t_start = std::chrono::steady_clock::now();
  RenderStats stats;
  const int nb = scene.features.nbands;

  // Check what can be checked before any work starts.
  if (!scene.integrator.unavailable.empty()) throw SceneError(scene.integrator.unavailable_loc, scene.integrator.unavailable);
  if (scene.integrator.bidirectional) return render_bdpt(scene, opts);  // tofbipath: host/render/bdpt.cpp
  const FilmPlan fp = plan_film(scene);
  const PixelList& pixels = fp.pixels;
  const std::size_t npix = pixels.size();
  const std::uint32_t spp = fp.spp;
  stats.film_bytes = histogram_film_bytes(scene);

  cl::DeviceInfo dev = cl::select_device(opts.device);
  stats.device_name = dev.device_name;
  cl::Context ctx(dev, opts.profile);
  const KernelProgram kp = kernel_program(scene, dev.is_gpu, opts.layout);
  cl::Program prog = ctx.build(kp.main_file, kp.defines, [&] {
    if (!opts.quiet) std::fprintf(stderr, "building kernels for this scene's features (first run, cached afterwards)…\n");
  });
  stats.build_seconds = prog.build_seconds();

  // Record slots (kernels/common/records.cl): a light sample per depth, and
  // an emission record per depth only where emitters can be hit.
  const bool emission_records = scene.features.area_lights || scene.features.infinite_light;
  const std::uint32_t rpp = (emission_records ? 2u : 1u) * static_cast<std::uint32_t>(scene.integrator.max_depth);
  std::size_t per_path = 3 * 4;  // queues
  for (const auto& f : kPathFields)
    per_path += f.elem * (f.mult == kONE ? 1 : f.mult == kBANDS ? std::size_t(nb) : rpp);
  const BatchPlan bp = plan_batches(scene, fp, opts, dev, per_path, std::size_t(1) << 18, 1024);
  const std::size_t tile_pixels = bp.tile_pixels, capacity = bp.capacity;
  const std::uint32_t spp_batch = bp.spp_batch;

  // Scene buffers, per-batch state.
  const SceneBuffers sb_ = upload_scene(ctx, scene);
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
    cl::set_args(k, stage_names[s], b_params, sb_.nodes, sb_.prims, sb_.pos, sb_.nrm, sb_.uv, sb_.tris, sb_.quad,
                 sb_.surf, sb_.mat, sb_.spec, sb_.lights, sb_.cdf, b_pixels, b_counters, b_qa, b_qb, b_qs,
                 sb_.light_data, sb_.tex_nodes, sb_.tex_data, sb_.mat_tex);
    cl_uint arg = 22;
    for (auto& buf : state) {
      cl_mem m = buf.get();
      CL_CHECK_STAGE(clSetKernelArg(k, arg++, sizeof(cl_mem), &m), stage_names[s]);
    }
  }
  // CPU work-groups (render_setup.cpp): a work-item's private memory is
  // estimated at 1 KiB plus 16 bytes a band (32 with textures), fitted above
  // the measured limit (4096 items crash from 224 bands and run at 192, where
  // the estimate already says 13 MiB; shade keeps the throughput in a private
  // band array since issue 8, hence 16, not 12).
  const std::size_t local1 =
      cpu_local_size(dev, opts, 1024 + std::size_t(scene.features.textures ? 32 : 16) * std::size_t(nb));
  const std::size_t local[5] = {local1, local1, local1, local1, local1};

  // Film accumulators on the device.
  FilmReduce red = setup_reduce(ctx, prog, scene, fp, tile_pixels, b_params, state[idx_rec_len], state[idx_rec_val],
                                state[idx_first], state[idx_radiance], state[idx_film_pos]);
  cl_kernel reduce = red.kernel;
  const std::size_t acc_len = red.acc_len;

  // Render parameters common to all batches.
  RenderParams rp = base_params(scene, opts, rpp, stats);
  rp.integrator = scene.integrator.kind == IntegratorKind::Path ? INTEGRATOR_PATH
                  : scene.integrator.light_after_specular ? INTEGRATOR_DIRECT_SPECULAR
                                                          : INTEGRATOR_DIRECT;
  FilmOutput fo(scene, fp, stats, opts.seed);  // opens the output now: an unwritable path fails here
  std::vector<double> host_acc, host_outside;  // read at each tile's end, then swapped into FilmOutput
  Progress progress(opts.quiet, std::uint64_t(npix) * spp);
  std::uint64_t done = 0;
  for (std::size_t t0 = 0; t0 < npix; t0 += tile_pixels) {
    std::size_t tp = std::min(tile_pixels, npix - t0);
    std::vector<cl_uint> ids(tp);
    for (std::size_t i = 0; i < tp; ++i) ids[i] = static_cast<cl_uint>(pixels[t0 + i]);
    ctx.write(b_pixels, ids.data(), ids.size() * 4);
    if (red.acc.get()) ctx.fill_zero(red.acc);
    if (red.outside.get()) ctx.fill_zero(red.outside);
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
      if (fp.raw)
        fo.add_raw(tp, sb, rpp, ctx.download<float>(state[idx_rec_len], n * rpp),
                   ctx.download<float>(state[idx_rec_val], n * rpp));
      done += std::uint64_t(tp) * sb;
      progress.update(done);
    }
    // The tile is complete: fold it into the output.
    if (acc_len) host_acc = read_acc(ctx, red.acc, acc_len);
    if (fp.binned) host_outside = read_acc(ctx, red.outside, tp);
    if (t0 + tp >= npix) progress.writing();  // the last tile's write, then finish()
    fo.end_tile(pixels, t0, tp, host_acc, host_outside);
  }
  progress.writing();
  fo.finish();
  progress.done();
  stats.samples = std::uint64_t(npix) * spp;
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  stats.peak_rss_bytes = peak_rss_bytes();
  finish_profile(ctx, fo, stats);
  return stats;
}

}  // namespace tof
