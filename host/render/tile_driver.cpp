// run_tiles: the tile and batch loop shared by every integrator (see
// tile_driver.h). A batch: write RenderParams, the backend's kernels, the
// film's reduction, then one wait and a read of the counters; a finished
// tile is folded into the output.
#include "render/tile_driver.h"

#include "render/film_output.h"
#include "render/kernel_program.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

namespace tof {

namespace {

// What a render holds on one device: its context and queue, the scene's
// program specialised for it, the scene buffers, the per-batch buffers, the
// backend bound to them and the film's reduction.
struct DeviceRun {
  DeviceRun(const FlatScene& scene, const RenderOptions& opts, const cl::DeviceInfo& info)
      : dev(info), ctx(dev, opts.profile) {
    // The program and its -D options (kernel_program.cpp: the integrator's
    // program, the scene's features, the state layout for this device).
    const KernelProgram kp = kernel_program(scene, dev.is_gpu, opts.layout);
    prog = ctx.build(kp.main_file, kp.defines, [&] {
      if (!opts.quiet) std::fprintf(stderr, "building kernels for this scene's features (first run, cached afterwards)…\n");
    });
  }

  // Uploads the scene, allocates the batch buffers for tiles of tile_pixels
  // pixels and batches of `capacity` paths, binds the backend and the reduction.
  void setup(const FlatScene& scene, const RenderOptions& opts, const render_setup::FilmPlan& fp,
             const IntegratorBackend& backend, std::size_t tile_pixels, std::size_t capacity) {
    using namespace render_setup;
    sb = upload_scene(ctx, scene);
    params = ctx.alloc(sizeof(RenderParams), nullptr, CL_MEM_READ_ONLY);
    pixels = ctx.alloc(tile_pixels * 4);
    counters = ctx.alloc(Q_COUNT * 4);
    local = cpu_local_size(dev, opts, backend.private_bytes());
    bound = backend.bind(ctx, prog, BatchBuffers{params, pixels, counters, sb}, capacity, local);
    const PathOutputs po = bound->outputs();
    red = setup_reduce(ctx, prog, scene, fp, tile_pixels, params, *po.rec_len, *po.rec_val, *po.first_len,
                       *po.radiance, *po.film_pos);
  }

  cl::DeviceInfo dev;
  cl::Context ctx;
  cl::Program prog;
  render_setup::SceneBuffers sb;
  cl::Buffer params, pixels, counters;
  std::size_t local = 0;
  std::unique_ptr<BoundBackend> bound;
  render_setup::FilmReduce red;
  std::uint64_t rays = 0;
};

}  // namespace

RenderStats run_tiles(const FlatScene& scene, const RenderOptions& opts, const IntegratorBackend& backend) {
  using namespace render_setup;
  auto t_start = std::chrono::steady_clock::now();
  RenderStats stats;

  const FilmPlan fp = plan_film(scene);  // fails now if the output cannot be written
  const PixelList& pixels = fp.pixels;
  const std::size_t npix = pixels.size();
  const std::uint32_t spp = fp.spp;
  stats.film_bytes = histogram_film_bytes(scene);

  DeviceRun d(scene, opts, cl::select_device(opts.device));
  stats.device_name = d.dev.device_name;
  stats.build_seconds = d.prog.build_seconds();

  const std::uint32_t rpp = backend.records_per_path();
  const BatchPlan bp = plan_batches(scene, fp, opts, d.dev, backend.bytes_per_path(), backend.cpu_batch_paths(),
                                    backend.min_batch_paths());
  const std::size_t tile_pixels = bp.tile_pixels;
  const std::uint32_t spp_batch = bp.spp_batch;
  d.setup(scene, opts, fp, backend, tile_pixels, bp.capacity);
  const PathOutputs po = d.bound->outputs();
  const std::size_t acc_len = d.red.acc_len;

  // Render parameters common to all batches.
  RenderParams rp = base_params(scene, opts, rpp, stats);
  rp.integrator = backend.params_integrator();

  FilmOutput fo(scene, fp, stats, opts.seed);  // opens the output now: an unwritable path fails here
  std::vector<double> host_acc, host_outside;  // read at each tile's end, then swapped into FilmOutput
  Progress progress(opts.quiet, std::uint64_t(npix) * spp);
  std::uint64_t done = 0;
  cl::Context& ctx = d.ctx;
  for (std::size_t t0 = 0; t0 < npix; t0 += tile_pixels) {
    const std::size_t tp = std::min(tile_pixels, npix - t0);
    std::vector<cl_uint> ids(tp);
    for (std::size_t i = 0; i < tp; ++i) ids[i] = static_cast<cl_uint>(pixels[t0 + i]);
    ctx.write(d.pixels, ids.data(), ids.size() * 4);
    if (d.red.acc.get()) ctx.fill_zero(d.red.acc);
    if (d.red.outside.get()) ctx.fill_zero(d.red.outside);
    fo.begin_tile(tp);
    for (std::uint32_t s0 = 0; s0 < spp; s0 += spp_batch) {
      const std::uint32_t sbatch = std::min(spp_batch, spp - s0);
      rp.pixel_count = static_cast<tof_uint>(tp);
      rp.spp_batch = sbatch;
      rp.sample_offset = s0;
      rp.path_capacity = static_cast<tof_uint>(tp * sbatch);
      ctx.write(d.params, &rp, sizeof(rp));
      const std::size_t n = tp * sbatch;
      d.bound->enqueue_batch(ctx, n);
      if (d.red.kernel) ctx.launch(d.red.kernel, tp, 0, "reduce");
      ctx.finish();
      cl_uint cnt[Q_COUNT];
      ctx.read(d.counters, cnt, sizeof(cnt));
      d.rays = d.bound->rays(cnt, d.rays);
      if (fp.raw)
        fo.add_raw(tp, sbatch, rpp, ctx.download<float>(*po.rec_len, n * rpp),
                   ctx.download<float>(*po.rec_val, n * rpp));
      done += std::uint64_t(tp) * sbatch;
      progress.update(done);
    }
    // The tile is complete: fold it into the output.
    if (acc_len) host_acc = read_acc(ctx, d.red.acc, acc_len);
    if (fp.binned) host_outside = read_acc(ctx, d.red.outside, tp);
    if (t0 + tp >= npix) progress.writing();  // the last tile's write, then finish()
    fo.end_tile(pixels, t0, tp, host_acc, host_outside);
  }
  stats.rays = d.rays;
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
