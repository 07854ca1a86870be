#include "render/film_output.h"

#include "film/cwtof.h"
#include "film/film_writer.h"
#include "flatten/spectrum.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <stdexcept>

namespace tof {
namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
constexpr std::size_t kFlushBytes = std::size_t(8) << 20;
}  // namespace

FilmOutput::FilmOutput(const FlatScene& scene, const render_setup::FilmPlan& plan, RenderStats& stats,
                       std::uint32_t seed)
    : scene_(scene), film_(scene.film), stats_(stats), inv_spp_(1.0 / double(plan.spp)), nbins_(plan.nbins),
      binned_(plan.binned), raw_(plan.raw) {
  per_pixel_signal_ = film_.frequencies_hz.size() * film_.phases_rad.size();
  open_writer(plan, seed);
}

FilmOutput::FilmOutput(const FlatScene& scene, const render_setup::FilmPlan& plan, RenderStats& stats,
                       const RenderOptions& opts, const cl::DeviceInfo& dev)
    : scene_(scene), film_(scene.film), stats_(stats), inv_spp_(1.0 / double(plan.spp)), nbins_(plan.nbins),
      binned_(plan.binned), raw_(plan.raw) {
  per_pixel_signal_ = film_.frequencies_hz.size() * film_.phases_rad.size();
  if (opts.partial_path.empty()) {
    open_writer(plan, opts.seed);
    return;
  }
  PartialInfo info;
  info.fingerprint = render_fingerprint(scene, opts, dev.has_fp64);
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
  info.values = binned_ ? plan.nbins : raw_ ? 0 : plan.acc_values;
  info.outside_lower_bound = stats.outside_is_lower_bound;  // base_params set it before this
  info.film = film_;
  info.lambda_min_nm = scene.integrator.lambda_min_nm;
  info.lambda_max_nm = scene.integrator.lambda_max_nm;
  info.sampled = scene.sampler.pixels;
  partial_ = std::make_unique<PartialWriter>(opts.partial_path, info, scene);
}

void FilmOutput::open_writer(const render_setup::FilmPlan& plan, std::uint32_t seed) {
  const FlatScene& scene = scene_;
  if (raw_) {
    out_ = std::make_unique<AtomicFile>(film_.filename);
    return;
  }
  FilmLayout layout;
  layout.xres = film_.xres;
  layout.yres = film_.yres;
  FilmMeta meta;
  meta.scene_file = film_.scene_file;
  meta.version = TOF_VERSION;
  meta.lambda_min_nm = scene.integrator.lambda_min_nm;
  meta.lambda_max_nm = scene.integrator.lambda_max_nm;
  meta.spp = plan.spp;
  meta.seed = seed;
  TextStyle style = TextStyle::Histogram;
  if (binned_) {
    layout.dims = {nbins_};
    layout.dataset = meta.film = "histogram";
    // EXR: a channel per bin, t0000, t0001, ... (more digits past 10000 bins).
    const int digits = std::max<int>(4, int(std::to_string(nbins_ - 1).size()));
    for (std::uint32_t b = 0; b < nbins_; ++b) layout.channels.push_back(fmt::format("t{:0{}}", b, digits));
    meta.units = "radiance W sr^-1 m^-2 per bin; bin i holds path lengths [i*binsize, (i+1)*binsize) m";
    meta.binsize_m = film_.binsize_m;
    meta.range_m = film_.range_m;
  } else if (film_.kind == FilmKind::Signal) {
    layout.dims = {film_.frequencies_hz.size(), film_.phases_rad.size()};
    layout.dataset = meta.film = "signal";
    for (std::size_t f = 0; f < film_.frequencies_hz.size(); ++f)
      for (std::size_t p = 0; p < film_.phases_rad.size(); ++p) layout.channels.push_back(fmt::format("corr.{}.{}", f, p));
    meta.units = "sum of L cos(2 pi f d / c + phase), L in W sr^-1 m^-2";
    meta.frequencies_hz = film_.frequencies_hz;
    meta.phases_rad = film_.phases_rad;
    style = TextStyle::Signal;
  } else if (film_.kind == FilmKind::GroundTruth) {
    // The text format writes d and L only.
    layout.dims = {4};
    layout.dataset = meta.film = "groundtruth";
    layout.channels = {"d", "L", "distance", "depth"};
    meta.units = "d: mean camera -> first hit -> light length, m; L: radiance W sr^-1 m^-2; distance: mean camera -> "
                 "first hit, m; depth: mean camera-space z of the first hit, m";
    style = TextStyle::GroundTruth;
  } else if (film_.kind == FilmKind::CwTof) {
    cwtof_ = std::make_unique<CwTofCamera>(film_);
    layout.channels = cwtof_->channels();
    layout.dims = {layout.channels.size()};
    layout.dataset = meta.film = "cwtof";
    meta.units = "depth, error: m; phase: rad; intensity, amplitude, corr: W sr^-1 m^-2 (README \"Film cwtof\")";
    meta.frequencies_hz = film_.frequencies_hz;
    meta.phases_rad = film_.phases_rad;
    meta.range_m = film_.unwrap_range_m;
  } else if (film_.kind == FilmKind::Gated) {
    const std::size_t ng = film_.gate_start_m.size();
    layout.dims = {ng};
    layout.dataset = meta.film = "gated";
    for (std::size_t g = 0; g < ng; ++g) layout.channels.push_back(fmt::format("gate.{:04}", g));
    meta.units = "radiance W sr^-1 m^-2 of the paths with length in [gate_start, gate_start + gate_width) m";
    meta.gate_start_m = film_.gate_start_m;
    meta.gate_width_m = film_.gate_width_m;
    if (film_.format == OutputFormat::Png) {
      values_.assign(ng, 0.0);
      writer_ = make_png_series_writer(film_.filename, layout, film_.image_scale);
      return;
    }
  } else {
    layout.dims = {4};
    layout.dataset = meta.film = "image";
    layout.channels = {"R", "G", "B", "L"};
    meta.units = "R, G, B: linear sRGB; L: band-mean radiance W sr^-1 m^-2";
  }
  values_.assign(layout.per_pixel(), 0.0);
  if (film_.format == OutputFormat::Text)
    writer_ = make_text_writer(film_.filename, layout, style, film_.binsize_m, film_.minimum_l);
  else
    writer_ = make_film_writer(film_.format, film_.filename, layout, meta);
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

void FilmOutput::end_tile(const PixelList& pixels, std::size_t t0, std::size_t tp, render_setup::TileAcc& tile,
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

void FilmOutput::write_tile(const TileJob& job) {
  auto t0 = Clock::now();
  const std::size_t per_partial = binned_ ? nbins_ : raw_ ? 0 : job.ids.empty() ? 0 : job.acc.size() / job.ids.size();
  if (partial_) {
    for (std::size_t p = 0; p < job.ids.size(); ++p) {
      const auto id = static_cast<std::uint32_t>(job.ids[p]);
      if (raw_)
        partial_->raw_pixel(id, job.raw[p]);
      else
        partial_->pixel(id, &job.acc[p * per_partial], binned_ ? &job.outside[p] : nullptr);
    }
    writer_seconds_ += since(t0);
    return;
  }
  const double inv_spp = inv_spp_;
  // The exact sums become doubles here, once (film/fixed_point.h).
  const std::vector<fx::Int>& acc = job.acc;
  const std::vector<fx::Int>& outside = job.outside;
  auto a_ = [&](std::size_t i) { return fx::to_double(acc[i]); };
  const std::size_t tp = job.ids.size();
  if (binned_) {
    for (std::size_t p = 0; p < tp; ++p) {
      for (std::uint32_t b = 0; b < nbins_; ++b) {
        values_[b] = a_(p * nbins_ + b) * inv_spp;
        writer_total_ += values_[b];
      }
      writer_outside_ += fx::to_double(outside[p]) * inv_spp;
      writer_total_ += fx::to_double(outside[p]) * inv_spp;
      writer_->pixel(job.ids[p], values_.data());
    }
  } else if (raw_) {
    for (std::size_t p = 0; p < tp; ++p) {
      const std::size_t id = job.ids[p];
      raw_text_.put("# ");
      raw_text_.put_int(static_cast<long long>(id % std::size_t(film_.xres)));
      raw_text_.put(' ');
      raw_text_.put_int(static_cast<long long>(id / std::size_t(film_.xres)));
      for (auto& [d, v] : job.raw[p]) {
        writer_total_ += v * inv_spp;
        if (v * inv_spp < film_.minimum_l) continue;
        char* q = raw_text_.reserve(2 * TextBuffer::kMaxNumber + 2);
        *q++ = ' ';
        q = TextBuffer::format_g9(q, d);
        *q++ = ' ';
        raw_text_.commit(TextBuffer::format_g9(q, v * inv_spp));
      }
      raw_text_.put('\n');
      if (raw_text_.size() >= kFlushBytes && !raw_text_.flush_to(out_->file()))
        throw std::runtime_error("write failed: " + film_.filename);
    }
    if (!raw_text_.flush_to(out_->file())) throw std::runtime_error("write failed: " + film_.filename);
  } else if (film_.kind == FilmKind::Signal) {
    const std::size_t per = per_pixel_signal_;
    for (std::size_t p = 0; p < tp; ++p) {
      for (std::size_t k = 0; k < per; ++k) values_[k] = a_(p * per + k) * inv_spp;
      writer_->pixel(job.ids[p], values_.data());
    }
  } else if (film_.kind == FilmKind::GroundTruth) {
    for (std::size_t p = 0; p < tp; ++p) {
      const double hits = a_(p * 5 + 1);
      values_[0] = hits > 0 ? a_(p * 5 + 0) / hits : 0.0;
      values_[1] = hits == 0 ? 0.0 : a_(p * 5 + 2) * inv_spp;
      values_[2] = hits > 0 ? a_(p * 5 + 3) / hits : 0.0;
      values_[3] = hits > 0 ? a_(p * 5 + 4) / hits : 0.0;
      writer_->pixel(job.ids[p], values_.data());
    }
  } else if (film_.kind == FilmKind::CwTof) {
    const std::size_t per = 3 + film_.frequencies_hz.size() * film_.phases_rad.size();
    scratch_.resize(per);
    for (std::size_t p = 0; p < tp; ++p) {
      const std::size_t id = job.ids[p];
      for (std::size_t k = 0; k < per; ++k) scratch_[k] = a_(p * per + k);
      cwtof_->pixel(id, scratch_.data(), inv_spp, values_.data());
      writer_total_ += values_[1];
      writer_->pixel(id, values_.data());
    }
  } else if (film_.kind == FilmKind::Gated) {
    const std::size_t ng = film_.gate_start_m.size();
    for (std::size_t p = 0; p < tp; ++p) {
      for (std::size_t g = 0; g < ng; ++g) values_[g] = a_(p * ng + g) * inv_spp;
      writer_->pixel(job.ids[p], values_.data());
    }
  } else if (film_.kind == FilmKind::Image) {
    for (std::size_t p = 0; p < tp; ++p) {
      const double wsum = a_(p * 5 + 4);
      glm::dvec3 xyz = wsum != 0.0 ? glm::dvec3(a_(p * 5 + 0), a_(p * 5 + 1), a_(p * 5 + 2)) / wsum : glm::dvec3(0.0);
      glm::dvec3 rgb = xyz_to_linear_srgb(xyz) * film_.image_scale;  // weights white balanced (band_xyz_weights)
      // float first, as the EXR has always stored them
      values_ = {double(float(rgb.x)), double(float(rgb.y)), double(float(rgb.z)),
                 double(float(wsum != 0.0 ? a_(p * 5 + 3) / wsum : 0.0))};
      writer_total_ += values_[3];
      writer_->pixel(job.ids[p], values_.data());
    }
  }
  writer_seconds_ += since(t0);
}

void FilmOutput::finish() {
  auto tw = Clock::now();
  wait_writer();
  stats_.energy_total += writer_total_;
  stats_.energy_outside += writer_outside_;
  writer_total_ = writer_outside_ = 0.0;
  if (out_) out_->commit();
  if (writer_) writer_->commit();
  if (partial_) partial_->commit();
  blocking_seconds_ += since(tw);
}

}  // namespace tof
