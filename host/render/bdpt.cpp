// The tofbipath host loop (bidirectional path tracing with time-of-flight
// records; kernels/bdpt/). Tiles and batches as render.cpp makes them; a
// batch runs
//   bdpt_camera -> bdpt_light -> bdpt_connect -> <film>_accumulate
// one work-item per path in each. Every path has bdpt_records_per_path slots
// (one per strategy (s, t)), reduced by the same film kernels as tofpath.
#include "render/bdpt.h"
#include "render/film_output.h"
#include "render/kernel_program.h"
#include "render/render_setup.h"

#include "cl/runtime.h"
#include "film/atomic_file.h"
#include "film/exr_writer.h"
#include "flatten/spectrum.h"
#include "shared/bdpt_types.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>

namespace tof {

std::size_t bdpt_bytes_per_path(int max_depth, int nbands) {
  const std::size_t d = static_cast<std::size_t>(max_depth), nb = static_cast<std::size_t>(nbands);
  std::size_t bytes = 0;
  bytes += (d + 1) * (sizeof(BdptVertex) + nb * 4);  // camera vertices and throughputs
  bytes += d * (sizeof(BdptVertex) + nb * 4);        // light vertices and throughputs
  bytes += 2 * 4;                                    // vertex counts
  bytes += std::size_t(bdpt_records_per_path(max_depth)) * 8;  // rec_len, rec_val
  bytes += nb * 4 + 8 + 4;                           // radiance, film_pos, first_len
  return bytes;
}

RenderStats render_bdpt(const FlatScene& scene, const RenderOptions& opts) {
  auto t_start = std::chrono::steady_clock::now();
  RenderStats stats;
  const int nb = scene.features.nbands;
  const int D = scene.integrator.max_depth;

  using namespace render_setup;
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

  const std::uint32_t rpp = bdpt_records_per_path(D);
  const std::size_t per_path = bdpt_bytes_per_path(D, nb) + std::size_t(rpp) * 4;
  const BatchPlan bp = plan_batches(scene, fp, opts, dev, per_path, std::size_t(1) << 16, 1);
  const std::size_t tile_pixels = bp.tile_pixels, capacity = bp.capacity;
  const std::uint32_t spp_batch = bp.spp_batch;

  // Which light each emitting primitive is (s = 0 needs its selection
  // probability): triangles first, then quadrics.
  std::vector<tof_uint> prim_light(scene.tris.size() + scene.quadrics.size() + 1, 0xFFFFFFFFu);
  const tof_uint quad_base = static_cast<tof_uint>(scene.tris.size());
  for (std::size_t li = 0; li < scene.lights.size(); ++li) {
    const Light& l = scene.lights[li];
    if (l.type != LIGHT_AREA) continue;
    tof_uint idx = PRIM_INDEX(l.prim);
    std::size_t at = PRIM_KIND(l.prim) == PRIM_TRIANGLE ? idx : quad_base + idx;
    if (at < prim_light.size()) prim_light[at] = static_cast<tof_uint>(li);
  }

  const SceneBuffers sb_ = upload_scene(ctx, scene);
  auto b_prim_light = ctx.upload(prim_light);
  auto b_params = ctx.alloc(sizeof(RenderParams), nullptr, CL_MEM_READ_ONLY);
  auto b_pixels = ctx.alloc(tile_pixels * 4);
  auto b_counters = ctx.alloc(4 * 4);
  const std::size_t dd = static_cast<std::size_t>(D), nbs = static_cast<std::size_t>(nb);
  auto b_cam_v = ctx.alloc(capacity * (dd + 1) * sizeof(BdptVertex));
  auto b_cam_beta = ctx.alloc(capacity * (dd + 1) * nbs * 4);
  auto b_cam_n = ctx.alloc(capacity * 4);
  auto b_light_v = ctx.alloc(capacity * dd * sizeof(BdptVertex));
  auto b_light_beta = ctx.alloc(capacity * dd * nbs * 4);
  auto b_light_n = ctx.alloc(capacity * 4);
  auto b_rec_len = ctx.alloc(capacity * rpp * 4);
  auto b_rec_val = ctx.alloc(capacity * rpp * 4);
  auto b_radiance = ctx.alloc(capacity * nbs * 4);
  auto b_film_pos = ctx.alloc(capacity * 8);
  auto b_first = ctx.alloc(capacity * 4);

  const char* names[] = {"bdpt_camera", "bdpt_light", "bdpt_connect"};
  cl_kernel ks[3];
  for (int s = 0; s < 3; ++s) {
    ks[s] = prog.kernel(names[s]);
    cl::set_args(ks[s], names[s], b_params, sb_.nodes, sb_.prims, sb_.pos, sb_.nrm, sb_.uv, sb_.tris, sb_.quad,
                 sb_.surf, sb_.mat, sb_.spec, sb_.lights, sb_.cdf, sb_.light_data, sb_.tex_nodes, sb_.tex_data,
                 sb_.mat_tex, b_pixels, b_prim_light,
                 quad_base, b_counters, b_cam_v, b_cam_beta, b_cam_n, b_light_v, b_light_beta, b_light_n,
                 b_rec_len, b_rec_val, b_radiance, b_film_pos, b_first);
  }
  // CPU work-groups: as render.cpp, with a larger private-memory estimate
  // (each work-item runs whole subpaths: a traversal stack and several band
  // arrays).
  const std::size_t local =
      cpu_local_size(dev, opts, 4096 + std::size_t(scene.features.textures ? 96 : 48) * std::size_t(nb));

  FilmReduce red = setup_reduce(ctx, prog, scene, fp, tile_pixels, b_params, b_rec_len, b_rec_val, b_first,
                                b_radiance, b_film_pos);
  cl_kernel reduce = red.kernel;
  const std::size_t acc_len = red.acc_len;

  RenderParams rp = base_params(scene, opts, rpp, stats);
  rp.integrator = INTEGRATOR_PATH;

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
      ctx.fill_zero(b_counters);
      std::size_t n = tp * sb;
      for (int k = 0; k < 3; ++k) ctx.launch(ks[k], n, local, names[k]);
      if (reduce) ctx.launch(reduce, tp, 0, "reduce");
      ctx.finish();
      cl_uint cnt[4];
      ctx.read(b_counters, cnt, sizeof(cnt));
      stats.rays += cnt[0];
      if (fp.raw)
        fo.add_raw(tp, sb, rpp, ctx.download<float>(b_rec_len, n * rpp), ctx.download<float>(b_rec_val, n * rpp));
      done += std::uint64_t(tp) * sb;
      progress.update(done);
    }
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
