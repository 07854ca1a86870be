// The image film in tiles within the memory budget. Each pixel of the image
// film gathers the samples of the pixels around it, weighted by the
// reconstruction filter, so a tile traces its interior pixels plus a halo of
// filter_halo(width) pixels on each side and gathers only its interior. A
// halo pixel's samples are those the untiled render computes for it (every
// random number depends on (seed, pixel, sample) only) and the accumulators
// are exact integers (kernels/shared/fixed_point.h), so the tiling changes no
// bit of the output; it costs the halo's extra samples (halo_overhead()).
//
// The tiles split the bounding rectangle of the gathered pixels (the crop
// window, the subrange, the --pixels range) into a grid; only the tiles that
// hold a gathered pixel are traced, in raster order of the grid. A band is a
// row of tiles (or, when one row's accumulators pass the budget, one tile of
// a single row): the tile driver gathers a band's tiles on the host and hands
// the band's pixels to the writer in raster order.
#pragma once

#include "flatten/flat_scene.h"
#include "shared/image_tile.h"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace tof {

// The pixels [x0, x1) x [y0, y1) of a film.
struct PixelRect {
  int x0 = 0, x1 = 0, y0 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
  std::size_t size() const { return empty() ? 0 : std::size_t(width()) * std::size_t(height()); }
  bool empty() const { return x1 <= x0 || y1 <= y0; }
  bool operator==(const PixelRect& o) const { return x0 == o.x0 && x1 == o.x1 && y0 == o.y0 && y1 == o.y1; }
  bool operator!=(const PixelRect& o) const { return !(*this == o); }
};

// Pixels on each side from which a filter of radius `width` (pixels) reaches
// a pixel: a sample of pixel n lies in [n, n + 1), the pixel x's centre is
// x + 0.5, so samples up to ceil(width - 0.5) pixels away count (0 for pbrt's
// default box of 0.5). Computed in float, as the filter's width is; at most
// `limit` (the film's size: farther is off the film). The one place that says
// how far a filter reaches: the kernel takes it from ImageTile.
int filter_halo(float width, int limit);

// The bounding rectangle of a pixel list (a rectangle: itself).
PixelRect bounding_rect(const PixelList& pixels, int xres);
// The raster ids of the pixels of `pixels` in `r`, in raster order.
std::vector<int> pixels_in(const PixelList& pixels, const PixelRect& r, int xres);

class ImageTiling {
 public:
  ImageTiling() = default;  // no pixels: no tiles
  // gathered: the pixels to gather, raster ids in raster order (within the
  // xres x yres film); band_pixels: the most pixels a band's accumulators may
  // hold (from the memory budget); traced_pixels: the most pixels a tile may
  // trace (the paths of a batch, one sample each). Tiles are shaped to trace
  // the fewest halo pixels, then to be the fewest. A tile always gathers one
  // pixel at least, so max_traced_pixels() may pass traced_pixels when the
  // halo alone does.
  ImageTiling(const PixelList& gathered, int halo_x, int halo_y, int xres, int yres, std::size_t band_pixels,
              std::size_t traced_pixels);

  std::size_t size() const { return all_ ? grid_size() : needed_.size(); }  // tiles to trace
  PixelRect interior(std::size_t j) const { return grid_interior(grid_index(j)); }
  PixelRect traced(std::size_t j) const;  // the interior and its halo, clipped to the film
  PixelRect band(std::size_t j) const;    // the band that holds tile j
  ImageTile device_tile(std::size_t j) const;  // image_accumulate's description of tile j

  const PixelRect& region() const { return region_; }
  int halo_x() const { return hx_; }
  int halo_y() const { return hy_; }
  int tile_width() const { return tw_; }
  int tile_height() const { return th_; }
  std::size_t max_traced_pixels() const;    // the pixel list of a batch
  std::size_t max_interior_pixels() const;  // a tile's accumulators on the device
  std::size_t max_band_pixels() const;      // a band's accumulators on the host
  // Pixels traced over every tile (each once per sample), and the halo's
  // share: traced / the pixels of the tiles' interiors - 1.
  std::uint64_t traced_total() const { return traced_total_; }
  double halo_overhead() const;

 private:
  std::size_t grid_size() const { return std::size_t(ntx_) * std::size_t(nty_); }
  std::size_t grid_index(std::size_t j) const { return all_ ? j : needed_[j]; }
  PixelRect grid_interior(std::size_t k) const;
  // Along one axis: the sum of the traced extents (halo clipped to [0, res))
  // of the tiles of size t that split [lo, hi) from lo.
  static std::uint64_t traced_extent(int lo, int hi, int t, int halo, int res);
  PixelRect region_;
  int hx_ = 0, hy_ = 0, xres_ = 0, yres_ = 0;
  bool row_segments_ = false;  // a band is one tile of one row
  int tw_ = 1, th_ = 1, ntx_ = 0, nty_ = 0;
  bool all_ = true;                  // every tile of the grid holds a gathered pixel (a rectangle)
  std::vector<std::size_t> needed_;  // else the grid indices of those that do, in raster order
  std::uint64_t traced_total_ = 0, interior_total_ = 0;
};

}  // namespace tof
