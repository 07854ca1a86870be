#include "render/film_output.h"

#include "render/kernel_program.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <stdexcept>

namespace tof {
namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

FilmOutput::FilmOutput(const FlatScene& scene, const render_setup::FilmPlan& plan, RenderStats& stats,
                       std::uint32_t seed)
    : scene_(scene), film_(scene.film), stats_(stats), inv_spp_(1.0 / double(plan.spp)),
      values_(plan.film->values()), binned_(plan.film->binned()), raw_(plan.film->raw()) {
  open_writer(plan, seed);
}

FilmOutput::FilmOutput(const FlatScene& scene, const render_setup::FilmPlan& plan, RenderStats& stats,
                       const RenderOptions& opts, const cl::DeviceInfo& dev)
    : scene_(scene), film_(scene.film), stats_(stats), inv_spp_(1.0 / double(plan.spp)),
      values_(plan.film->values()), binned_(plan.film->binned()), raw_(plan.film->raw()) {
  if (opts.partial_path.empty()) {
    open_writer(plan, opts.seed);
    return;
  }
  PartialInfo info;
  // Which kernel makes the records (kernel_program.h; PathBackend refuses
  // --schedule lanes where lanes_scene does not hold, tofbipath has its own
  // kernels): the lanes kernel's agree with the others' to rounding only.
  const bool lanes = !scene.integrator.bidirectional &&
                     resolve_schedule(opts.schedule, dev.is_gpu, scene) == Schedule::Lanes;
  info.kernel = lanes ? "lanes" : "paths";
  info.fingerprint = render_fingerprint(scene, opts, dev.has_fp64, info.kernel);
  info.version = TOF_VERSION;
  info.device = dev.device_name;
  info.kind = film_.kind;
  info.binned = binned_;
  info.raw = raw_;
  info.xres = film_.xres;
  info.yres = film_.yres;
  info.spp = plan.spp;
  info.seed = opts.seed;
  info.samples = {plan.sample_begin, plan.sample_end};
  info.pixels = {plan.pixel_begin, plan.pixel_end};
  info.values = values_;
  info.outside_lower_bound = stats.outside_is_lower_bound;  // base_params set it before this
  info.film = film_;
  info.lambda_min_nm = scene.integrator.lambda_min_nm;
  info.lambda_max_nm = scene.integrator.lambda_max_nm;
  info.sampled = scene.sampler.pixels;
  partial_ = std::make_unique<PartialWriter>(opts.partial_path, info, scene);
}

void FilmOutput::open_writer(const render_setup::FilmPlan& plan, std::uint32_t seed) {
  kind_ = make_film(scene_);  // its own object: it holds the writer
  FilmMeta meta;
  meta.scene_file = film_.scene_file;
  meta.version = TOF_VERSION;
  meta.lambda_min_nm = scene_.integrator.lambda_min_nm;
  meta.lambda_max_nm = scene_.integrator.lambda_max_nm;
  meta.spp = plan.spp;
  meta.seed = seed;
  kind_->open(std::move(meta));
}

FilmOutput::~FilmOutput() {
  if (thread_.joinable()) thread_.join();
}

void FilmOutput::wait_writer() {
  if (thread_.joinable()) thread_.join();
  if (thread_error_) {
    std::exception_ptr e = thread_error_;
    thread_error_ = nullptr;
    std::rethrow_exception(e);
  }
}

void FilmOutput::add_raw(RawTile& tile, std::size_t tp, std::size_t sb, std::uint32_t rpp,
                         const std::vector<float>& len, const std::vector<float>& val) const {
  tile.records.resize(tp);
  for (std::size_t p = 0; p < tp; ++p)
    for (std::size_t s = 0; s < sb; ++s)
      for (std::uint32_t k = 0; k < rpp; ++k) {
        std::size_t r = (p * sb + s) * rpp + k;
        if (val[r] == 0.0f) continue;
        if (len[r] >= film_.range_m) {
          tile.outside += val[r] * inv_spp_;
          continue;
        }
        tile.records[p].push_back({len[r], val[r]});
      }
}

void FilmOutput::end_tile(const PixelList& pixels, std::size_t t0, std::size_t tp, TileAcc& tile,
                          RawTile* raw) {
  std::vector<fx::Int>& acc = tile.acc;
  std::vector<fx::Int>& outside = tile.outside;
  // The previous tile must be out first (pixels go out in raster order);
  // then this one is written while the next tile renders.
  auto tw = Clock::now();
  wait_writer();
  job_.ids.resize(tp);
  for (std::size_t p = 0; p < tp; ++p) job_.ids[p] = std::size_t(pixels[t0 + p]);
  job_.acc.swap(acc);
  job_.outside.swap(outside);
  job_.raw.clear();
  if (raw) {
    stats_.energy_outside += raw->outside;
    stats_.energy_total += raw->outside;
    job_.raw = std::move(raw->records);
    job_.raw.resize(tp);  // a tile with no batch records
  }
  blocking_seconds_ += since(tw);
  thread_ = std::thread([this] {
    try {
      write_tile(job_);
    } catch (...) {
      thread_error_ = std::current_exception();
    }
  });
  stats_.tiles += 1;
}

void FilmOutput::write_tile(const FilmTile& job) {
  auto t0 = Clock::now();
  if (partial_) {
    for (std::size_t p = 0; p < job.ids.size(); ++p) {
      const auto id = static_cast<std::uint32_t>(job.ids[p]);
      if (raw_)
        partial_->raw_pixel(id, job.raw[p]);
      else
        partial_->pixel(id, &job.acc[p * values_], binned_ ? &job.outside[p] : nullptr);
    }
  } else {
    kind_->write(job, inv_spp_, writer_energy_);  // the exact sums become doubles there, once
  }
  writer_seconds_ += since(t0);
}

std::shared_ptr<PendingCommit> FilmOutput::finish(bool defer) {
  auto tw = Clock::now();
  wait_writer();
  stats_.energy_total += writer_energy_.total;
  stats_.energy_outside += writer_energy_.outside;
  writer_energy_ = {};
  auto commit = [kind = std::shared_ptr<Film>(std::move(kind_)),
                 partial = std::shared_ptr<PartialWriter>(std::move(partial_))] {
    if (kind) kind->commit();
    if (partial) partial->commit();
  };
  std::shared_ptr<PendingCommit> pending;
  if (defer)
    pending = std::make_shared<PendingCommit>(commit);
  else
    commit();
  blocking_seconds_ += since(tw);
  return pending;
}

}  // namespace tof
