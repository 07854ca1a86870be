#include "render/film_output.h"

#include "film/exr_writer.h"
#include "flatten/spectrum.h"

#include <fmt/format.h>

#include <cstdio>
#include <stdexcept>

namespace tof {
namespace {
// Enough digits that nothing is lost (the original's %f rounded small bins away).
std::string fmt_g(double v) { return fmt::format("{:.9g}", v); }
}  // namespace

FilmOutput::FilmOutput(const FlatScene& scene, const render_setup::FilmPlan& plan, RenderStats& stats)
    : scene_(scene), film_(scene.film), stats_(stats), inv_spp_(1.0 / double(plan.spp)), nbins_(plan.nbins),
      binned_(plan.binned), raw_(plan.raw) {
  per_pixel_signal_ = film_.frequencies_hz.size() * film_.phases_rad.size();
  if (film_.kind != FilmKind::Image) out_ = std::make_unique<AtomicFile>(film_.filename);
}

void FilmOutput::put(const std::string& line) {
  if (std::fputs(line.c_str(), out_->file()) < 0) throw std::runtime_error("write failed: " + film_.filename);
}

void FilmOutput::signal_zeros_until(std::size_t id) {
  if (signal_next_ >= id) return;
  std::string zeros;
  for (std::size_t k = 0; k < per_pixel_signal_; ++k) zeros += k ? " 0" : "0";
  zeros += '\n';
  for (; signal_next_ < id; ++signal_next_) put(zeros);
}

void FilmOutput::begin_tile(std::size_t tile_pixels) {
  raw_records_.assign(raw_ ? tile_pixels : 0, {});
}

void FilmOutput::add_raw(std::size_t tp, std::size_t sb, std::uint32_t rpp, const std::vector<float>& len,
                         const std::vector<float>& val) {
  for (std::size_t p = 0; p < tp; ++p)
    for (std::size_t s = 0; s < sb; ++s)
      for (std::uint32_t k = 0; k < rpp; ++k) {
        std::size_t r = (p * sb + s) * rpp + k;
        if (val[r] == 0.0f) continue;
        if (len[r] >= film_.range_m) {
          stats_.energy_outside += val[r] * inv_spp_;
          stats_.energy_total += val[r] * inv_spp_;
          continue;
        }
        raw_records_[p].push_back({len[r], val[r]});
      }
}

void FilmOutput::end_tile(const PixelList& pixels, std::size_t t0, std::size_t tp,
                          const std::vector<double>& acc, const std::vector<double>& outside) {
  const double inv_spp = inv_spp_;
  if (binned_) {
    std::string line;
    for (std::size_t p = 0; p < tp; ++p) {
      int id = pixels[t0 + p];
      line = fmt::format("# {} {}", id % film_.xres, id / film_.xres);
      for (std::uint32_t b = 0; b < nbins_; ++b) {
        double v = acc[p * nbins_ + b] * inv_spp;
        stats_.energy_total += v;
        if (v < film_.minimum_l) continue;
        line += ' ';
        line += fmt_g(double(b) * film_.binsize_m);
        line += ' ';
        line += fmt_g(v);
      }
      line += '\n';
      stats_.energy_outside += outside[p] * inv_spp;
      stats_.energy_total += outside[p] * inv_spp;
      put(line);
    }
  } else if (raw_) {
    for (std::size_t p = 0; p < tp; ++p) {
      int id = pixels[t0 + p];
      std::string line = fmt::format("# {} {}", id % film_.xres, id / film_.xres);
      for (auto& [d, v] : raw_records_[p]) {
        stats_.energy_total += v * inv_spp;
        if (v * inv_spp < film_.minimum_l) continue;
        line += fmt::format(" {} {}", fmt_g(d), fmt_g(v * inv_spp));
      }
      line += '\n';
      put(line);
    }
  } else if (film_.kind == FilmKind::Signal) {
    // Streamed in raster order (the pixels are), every pixel of the film.
    const std::size_t per = per_pixel_signal_;
    std::string line;
    for (std::size_t p = 0; p < tp; ++p) {
      std::size_t id = static_cast<std::size_t>(pixels[t0 + p]);
      signal_zeros_until(id);
      line.clear();
      for (std::size_t k = 0; k < per; ++k) {
        if (k) line += ' ';
        line += fmt_g(acc[p * per + k] * inv_spp);
      }
      line += '\n';
      put(line);
      signal_next_ = id + 1;
    }
  } else if (film_.kind == FilmKind::GroundTruth) {
    for (std::size_t p = 0; p < tp; ++p) {
      int id = pixels[t0 + p];
      double hits = acc[p * 3 + 1];
      double d = hits > 0 ? acc[p * 3 + 0] / hits : 0.0;
      double L = hits == 0 ? 0.0 : acc[p * 3 + 2] * inv_spp;
      put(fmt::format("# {} {} {} {}\n", id % film_.xres, id / film_.xres, fmt_g(d), fmt_g(L)));
    }
  } else if (film_.kind == FilmKind::Image) {
    image_all_ = acc;  // one tile: every pixel, indexed by raster id
  }
  stats_.tiles += 1;
}

void FilmOutput::finish() {
  if (film_.kind == FilmKind::Signal) signal_zeros_until(std::size_t(film_.xres) * film_.yres);
  if (out_) out_->commit();
  if (film_.kind == FilmKind::Image) {
    std::size_t w = std::size_t(film_.xres), h = std::size_t(film_.yres);
    std::vector<ExrChannel> ch(4);
    ch[0].name = "R";
    ch[1].name = "G";
    ch[2].name = "B";
    ch[3].name = "L";
    for (auto& c : ch) c.data.assign(w * h, 0.0f);
    const PixelList& sampled = scene_.sampler.pixels;
    for (std::size_t i = 0; i < sampled.size(); ++i) {
      std::size_t id = static_cast<std::size_t>(sampled[i]);
      const double* a = &image_all_[id * 5];
      double wsum = a[4];
      glm::dvec3 xyz = wsum != 0.0 ? glm::dvec3(a[0], a[1], a[2]) / wsum : glm::dvec3(0.0);
      glm::dvec3 rgb = xyz_to_linear_srgb(xyz) * film_.image_scale;
      ch[0].data[id] = float(rgb.x);
      ch[1].data[id] = float(rgb.y);
      ch[2].data[id] = float(rgb.z);
      ch[3].data[id] = float(wsum != 0.0 ? a[3] / wsum : 0.0);
      stats_.energy_total += ch[3].data[id];
    }
    write_exr(film_.filename, film_.xres, film_.yres, ch);
  }
}

}  // namespace tof
