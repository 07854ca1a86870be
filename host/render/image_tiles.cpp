#include "render/image_tiles.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tof {

int filter_halo(float width, int limit) {
  const float h = std::ceil(width - 0.5f);
  if (!(h > 0.0f)) return 0;
  return h >= float(limit) ? limit : static_cast<int>(h);
}

PixelRect bounding_rect(const PixelList& pixels, int xres) {
  if (pixels.rect) return {pixels.x0, pixels.x1, pixels.y0, pixels.y1};
  if (pixels.ids.empty()) return {};
  PixelRect r{xres, 0, pixels.ids.front() / xres, pixels.ids.back() / xres + 1};  // ids in raster order
  for (int id : pixels.ids) {
    const int x = id % xres;
    r.x0 = std::min(r.x0, x), r.x1 = std::max(r.x1, x + 1);
  }
  return r;
}

std::vector<int> pixels_in(const PixelList& pixels, const PixelRect& r, int xres) {
  std::vector<int> out;
  for (int y = r.y0; y < r.y1; ++y) {
    const long long row = static_cast<long long>(y) * xres;
    if (pixels.rect) {
      if (y < pixels.y0 || y >= pixels.y1) continue;
      for (int x = std::max(r.x0, pixels.x0); x < std::min(r.x1, pixels.x1); ++x) out.push_back(int(row + x));
    } else {
      auto lo = std::lower_bound(pixels.ids.begin(), pixels.ids.end(), static_cast<int>(row + r.x0));
      auto hi = std::lower_bound(lo, pixels.ids.end(), static_cast<int>(row + r.x1));
      out.insert(out.end(), lo, hi);
    }
  }
  return out;
}

std::uint64_t ImageTiling::traced_extent(int lo, int hi, int t, int halo, int res) {
  // Tiles [a, b) from lo in steps of t over [lo, hi); each traces
  // min(res, b + halo) - max(0, a - halo) = (b - a + 2 halo) minus what the
  // film's edges clip, which only tiles within `halo` of an edge lose.
  if (hi <= lo) return 0;
  const std::uint64_t n = (std::uint64_t(hi - lo) + std::uint64_t(t) - 1) / std::uint64_t(t);
  std::uint64_t sum = std::uint64_t(hi - lo) + 2 * std::uint64_t(halo) * n;
  for (std::uint64_t k = 0; k < n; ++k) {
    const long long a = lo + static_cast<long long>(k) * t;
    if (a >= halo) break;
    sum -= std::uint64_t(halo - a);
  }
  for (std::uint64_t k = n; k-- > 0;) {
    const long long b = std::min<long long>(hi, lo + static_cast<long long>(k + 1) * t);
    if (b + halo <= res) break;
    sum -= std::uint64_t(b + halo - res);
  }
  return sum;
}

ImageTiling::ImageTiling(const PixelList& gathered, int halo_x, int halo_y, int xres, int yres, std::size_t band_pixels,
                         std::size_t traced_pixels)
    : region_(bounding_rect(gathered, xres)), hx_(halo_x), hy_(halo_y), xres_(xres), yres_(yres) {
  if (region_.empty()) return;
  const int W = region_.width(), H = region_.height();
  band_pixels = std::max<std::size_t>(1, band_pixels);
  traced_pixels = std::max<std::size_t>(1, traced_pixels);
  // The widest tile of height th whose traced pixels fit.
  auto width_for = [&](int th) -> int {
    const std::size_t traced_h = std::size_t(std::min(th + 2 * hy_, yres_));
    if (std::size_t(std::min(W + 2 * hx_, xres_)) * traced_h <= traced_pixels) return W;
    const long long w = static_cast<long long>(traced_pixels / traced_h) - 2 * hx_;
    return static_cast<int>(std::clamp<long long>(w, 0, W));
  };
  row_segments_ = band_pixels < std::size_t(W);
  if (row_segments_) {
    // One row's accumulators pass the budget: a band is one tile, a segment
    // of one row.
    th_ = 1;
    tw_ = std::max(1, std::min<int>(width_for(1), static_cast<int>(band_pixels)));
  } else {
    const int max_rows = static_cast<int>(std::min<std::size_t>(std::size_t(H), band_pixels / std::size_t(W)));
    // Every tile height a band allows, the widest tile that fits for it: keep
    // the fewest traced pixels, then the fewest tiles.
    std::uint64_t best_cost = std::numeric_limits<std::uint64_t>::max(), best_tiles = best_cost;
    for (int th = 1; th <= max_rows; ++th) {
      const int tw = width_for(th);
      if (tw < 1) break;  // taller tiles are narrower still
      const std::uint64_t cost =
          traced_extent(region_.y0, region_.y1, th, hy_, yres_) * traced_extent(region_.x0, region_.x1, tw, hx_, xres_);
      const std::uint64_t tiles = ((std::uint64_t(H) + th - 1) / th) * ((std::uint64_t(W) + tw - 1) / tw);
      if (cost < best_cost || (cost == best_cost && tiles <= best_tiles)) {
        best_cost = cost, best_tiles = tiles;
        tw_ = tw, th_ = th;
      }
    }
  }
  ntx_ = (W + tw_ - 1) / tw_;
  nty_ = (H + th_ - 1) / th_;
  if (gathered.rect) {
    // Every tile holds pixels of the rectangle.
    traced_total_ = traced_extent(region_.y0, region_.y1, th_, hy_, yres_) *
                    traced_extent(region_.x0, region_.x1, tw_, hx_, xres_);
    interior_total_ = region_.size();
    return;
  }
  all_ = false;
  needed_.reserve(gathered.ids.size());
  for (int id : gathered.ids) {
    const int x = id % xres_, y = id / xres_;
    needed_.push_back(std::size_t((y - region_.y0) / th_) * std::size_t(ntx_) + std::size_t((x - region_.x0) / tw_));
  }
  std::sort(needed_.begin(), needed_.end());
  needed_.erase(std::unique(needed_.begin(), needed_.end()), needed_.end());
  needed_.shrink_to_fit();
  for (std::size_t j = 0; j < needed_.size(); ++j) {
    traced_total_ += traced(j).size();
    interior_total_ += interior(j).size();
  }
}

PixelRect ImageTiling::grid_interior(std::size_t k) const {
  const int ty = static_cast<int>(k / std::size_t(ntx_)), tx = static_cast<int>(k % std::size_t(ntx_));
  PixelRect r;
  r.x0 = region_.x0 + tx * tw_;
  r.x1 = std::min(region_.x1, r.x0 + tw_);
  r.y0 = region_.y0 + ty * th_;
  r.y1 = std::min(region_.y1, r.y0 + th_);
  return r;
}

PixelRect ImageTiling::traced(std::size_t j) const {
  const PixelRect in = interior(j);
  PixelRect r;
  r.x0 = std::max(0, in.x0 - hx_);
  r.x1 = std::min(xres_, in.x1 + hx_);
  r.y0 = std::max(0, in.y0 - hy_);
  r.y1 = std::min(yres_, in.y1 + hy_);
  return r;
}

PixelRect ImageTiling::band(std::size_t j) const {
  PixelRect r = interior(j);
  if (!row_segments_) r.x0 = region_.x0, r.x1 = region_.x1;  // the row of tiles
  return r;
}

ImageTile ImageTiling::device_tile(std::size_t j) const {
  const PixelRect in = interior(j), t = traced(j);
  ImageTile it{};
  it.x0 = in.x0, it.y0 = in.y0, it.w = in.width(), it.h = in.height();
  it.tx0 = t.x0, it.ty0 = t.y0, it.tw = t.width(), it.th = t.height();
  it.halo_x = hx_, it.halo_y = hy_;
  return it;
}

std::size_t ImageTiling::max_traced_pixels() const {
  if (region_.empty()) return 0;
  return std::size_t(std::min(tw_ + 2 * hx_, xres_)) * std::size_t(std::min(th_ + 2 * hy_, yres_));
}

std::size_t ImageTiling::max_interior_pixels() const { return region_.empty() ? 0 : std::size_t(tw_) * std::size_t(th_); }

std::size_t ImageTiling::max_band_pixels() const {
  if (region_.empty()) return 0;
  return row_segments_ ? std::size_t(tw_) : std::size_t(region_.width()) * std::size_t(th_);
}

double ImageTiling::halo_overhead() const {
  return interior_total_ == 0 ? 0.0 : double(traced_total_) / double(interior_total_) - 1.0;
}

}  // namespace tof
