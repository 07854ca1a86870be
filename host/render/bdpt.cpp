// The tofbipath host loop (bidirectional path tracing with time-of-flight
// records; kernels/bdpt/). Tiles and batches as render.cpp makes them; a
// batch runs
//   bdpt_camera -> bdpt_light -> bdpt_connect -> <film>_accumulate
// one work-item per path in each. Every path has bdpt_records_per_path slots
// (one per strategy (s, t)), reduced by the same film kernels as tofpath.
#include "render/bdpt.h"
#include "render/film_output.h"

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

namespace {

void rowmajor34_b(const glm::dmat4& m, float* out) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) out[r * 4 + c] = static_cast<float>(m[c][r]);
}

struct FilterParamsB {
  tof_uint type;
  float xwidth, ywidth;
  float alpha, exp_x, exp_y;
  float b, c;
  float tau;
  float max_y;
  float pad[2];
};


void progress_bar(bool quiet, std::uint64_t done, std::uint64_t total) {
  if (quiet || total == 0) return;
  int width = 40;
  int fill = static_cast<int>(double(done) / double(total) * width);
  std::fprintf(stderr, "\rRendering: [%s%s] %3d%%", std::string(static_cast<size_t>(fill), '+').c_str(),
               std::string(static_cast<size_t>(width - fill), ' ').c_str(),
               static_cast<int>(100.0 * double(done) / double(total)));
  std::fflush(stderr);
}

}  // namespace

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
  const FilmSettings& film = scene.film;
  const int nb = scene.features.nbands;
  const int D = scene.integrator.max_depth;

  std::string why;
  if (!can_write_file(film.filename, &why))
    throw std::runtime_error(fmt::format("{}: error: cannot write the output \"{}\": {}",
                                         film.filename_loc.str(), film.filename, why));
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
  if (opts.layout == 1 || (opts.layout < 0 && dev.is_gpu)) defines.push_back("-DTOF_BAND_MAJOR");
  cl::Program prog = ctx.build("bdpt_program.cl", defines);
  stats.build_seconds = prog.build_seconds();

  const std::uint32_t rpp = bdpt_records_per_path(D);
  const std::size_t per_path = bdpt_bytes_per_path(D, nb);
  std::size_t avail = available_memory_bytes();
  std::size_t capacity = opts.path_capacity;
  if (capacity == 0) {
    capacity = dev.is_gpu ? (std::size_t(1) << 20) : (std::size_t(1) << 16);
    std::size_t max_by_mem = std::max<std::size_t>(
        1, std::min<std::size_t>(dev.max_alloc_bytes, avail / 4) / (per_path + std::size_t(rpp) * 4));
    capacity = std::min(capacity, max_by_mem);
  }
  std::size_t acc_per_pixel = 8;
  if (hist_binned) acc_per_pixel = std::size_t(nbins) * 8 + 8;
  if (film.kind == FilmKind::Signal) acc_per_pixel = film.frequencies_hz.size() * film.phases_rad.size() * 8;
  if (film.kind == FilmKind::GroundTruth) acc_per_pixel = 24;
  if (film.kind == FilmKind::Image) acc_per_pixel = 40;
  std::size_t budget = opts.memory_budget;
  if (budget == 0) budget = std::min<std::size_t>(avail / 3, dev.max_alloc_bytes);
  std::size_t tile_pixels = std::max<std::size_t>(1, budget / (2 * acc_per_pixel));
  if (film.kind == FilmKind::Image) {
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
    cl::set_args(ks[s], names[s], b_params, b_nodes, b_prims, b_pos, b_nrm, b_uv, b_tris, b_quad, b_surf, b_mat,
                 b_spec, b_lights, b_cdf, b_light_data, b_tex_nodes, b_tex_data, b_mat_tex, b_pixels, b_prim_light,
                 quad_base, b_counters, b_cam_v, b_cam_beta, b_cam_n, b_light_v, b_light_beta, b_light_n,
                 b_rec_len, b_rec_val, b_radiance, b_film_pos, b_first);
  }
  // CPU work-groups: as render.cpp, with a larger private-memory estimate
  // (each work-item runs whole subpaths: a traversal stack and several band
  // arrays).
  std::size_t local = opts.local_size;
  if (!dev.is_gpu) {
    const std::size_t priv_est = 4096 + std::size_t(scene.features.textures ? 96 : 48) * nbs;
    if (local != 0 && priv_est * local > (std::size_t(8) << 20))
      throw std::runtime_error(fmt::format(
          "--local-size {}: about {} bytes of private memory per work-item make {:.1f} MiB per work-group, more than "
          "a CPU thread's 8 MiB stack holds; use {} or less",
          local, priv_est, priv_est * local / 1048576.0, (std::size_t(8) << 20) / priv_est));
    if (local == 0) {
      local = 64;
      while (local > 1 && priv_est * local > (std::size_t(4) << 20)) local /= 2;
    }
  }

  cl::Buffer b_acc, b_outside, b_freq, b_phase, b_filter, b_bandxyz;
  cl_kernel reduce = nullptr;
  const std::size_t nf = film.frequencies_hz.size(), nphase = film.phases_rad.size();
  std::size_t acc_len = 0;
  if (hist_binned) {
    acc_len = tile_pixels * nbins;
    b_acc = ctx.alloc(acc_len * 8);
    b_outside = ctx.alloc(tile_pixels * 8);
    reduce = prog.kernel("histogram_accumulate");
    cl::set_args(reduce, "histogram_accumulate", b_params, b_rec_len, b_rec_val, b_acc, b_outside,
                 static_cast<float>(film.binsize_m), nbins);
  } else if (film.kind == FilmKind::Signal) {
    acc_len = tile_pixels * nf * nphase;
    b_acc = ctx.alloc(acc_len * 8);
    b_freq = ctx.upload(film.frequencies_hz);
    b_phase = ctx.upload(film.phases_rad);
    reduce = prog.kernel("signal_accumulate");
    cl::set_args(reduce, "signal_accumulate", b_params, b_rec_len, b_rec_val, b_freq, b_phase,
                 static_cast<cl_uint>(nf), static_cast<cl_uint>(nphase), b_acc);
  } else if (film.kind == FilmKind::GroundTruth) {
    acc_len = tile_pixels * 3;
    b_acc = ctx.alloc(acc_len * 8);
    reduce = prog.kernel("groundtruth_accumulate");
    cl::set_args(reduce, "groundtruth_accumulate", b_params, b_rec_val, b_first, b_acc);
  } else if (film.kind == FilmKind::Image) {
    acc_len = tile_pixels * 5;
    b_acc = ctx.alloc(acc_len * 8);
    FilterParamsB fp{};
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
    cl::set_args(reduce, "image_accumulate", b_params, b_filter, b_radiance, b_film_pos, b_bandxyz, b_acc);
  }

  RenderParams rp{};
  rowmajor34_b(scene.camera.camera_to_world, rp.camera_to_world);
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
  rp.max_depth = static_cast<tof_uint>(D);
  rp.integrator = INTEGRATOR_PATH;
  rp.num_lights = static_cast<tof_uint>(scene.lights.size());
  rp.records_per_path = rpp;
  rp.film_range_m = float(std::min(film.range_m, 3.0e38));
  rp.path_cut_m = film.kind == FilmKind::Histogram && !opts.trace_past_range ? rp.film_range_m : 3.0e38f;
  stats.outside_is_lower_bound = rp.path_cut_m < 3.0e38f;
  rp.rr_threshold = 1.0f;
  rp.rr_start_depth = static_cast<tof_uint>(scene.integrator.rr_start_depth);
  rp.scene_radius = float(scene.scene_radius);
  rp.infinite_light = scene.infinite_light;

  FilmOutput fo(scene, spp, nbins, stats);  // opens the output now: an unwritable path fails here
  std::vector<double> host_acc(acc_len), host_outside;

  const std::uint64_t total = std::uint64_t(npix) * spp;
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
      ctx.fill_zero(b_counters);
      std::size_t n = tp * sb;
      for (int k = 0; k < 3; ++k) ctx.launch(ks[k], n, local, names[k]);
      if (reduce) ctx.launch(reduce, tp, 0, "reduce");
      ctx.finish();
      cl_uint cnt[4];
      ctx.read(b_counters, cnt, sizeof(cnt));
      stats.rays += cnt[0];
      if (hist_raw)
        fo.add_raw(tp, sb, rpp, ctx.download<float>(b_rec_len, n * rpp), ctx.download<float>(b_rec_val, n * rpp));
      done += std::uint64_t(tp) * sb;
      progress_bar(opts.quiet, done, total);
    }
    if (acc_len) ctx.read(b_acc, host_acc.data(), host_acc.size() * 8);
    if (hist_binned) host_outside = ctx.download<double>(b_outside, tp);
    fo.end_tile(pixels, t0, tp, host_acc, host_outside);
  }
  if (!opts.quiet && total > 0) std::fprintf(stderr, "\n");

  fo.finish();
  stats.samples = std::uint64_t(npix) * spp;
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  stats.peak_rss_bytes = peak_rss_bytes();
  return stats;
}

}  // namespace tof
