// The image film's tiles (host/render/image_tiles.h): the tiles' interiors
// cover the gathered pixels once, in raster order; each traces its interior
// grown by the filter's halo and clipped to the film; a band (a row of tiles,
// or one tile of one row) holds at most the budget's pixels; a tile traces
// at most a batch's pixels where the halo allows. Checked against brute-force
// enumeration of the film's pixels.
#include <doctest/doctest.h>

#include "render/image_tiles.h"

#include <algorithm>
#include <map>
#include <vector>

using namespace tof;

namespace {

struct Film {
  int xres, yres;
};

// Checks every property for `gathered` on the film, returns the tiles' count.
std::size_t check_tiling(const ImageTiling& t, const PixelList& gathered, Film f, int hx, int hy, std::size_t band_pixels,
                         std::size_t traced_pixels) {
  const std::size_t npix = std::size_t(f.xres) * std::size_t(f.yres);
  std::vector<int> owner(npix, -1);
  std::uint64_t traced_sum = 0;
  PixelRect prev_band{-1, -1, -1, -1};
  std::map<int, int> band_rows;  // band y0 -> tiles seen
  long long prev_key = -1;
  for (std::size_t j = 0; j < t.size(); ++j) {
    const PixelRect in = t.interior(j), tr = t.traced(j), b = t.band(j);
    REQUIRE(!in.empty());
    // Raster order of the tiles: by row of tiles, then left to right.
    const long long key = (long long)in.y0 * f.xres + in.x0;
    CHECK(key > prev_key);
    prev_key = key;
    // The traced rectangle: the interior and the halo, clipped.
    CHECK(tr.x0 == std::max(0, in.x0 - hx));
    CHECK(tr.x1 == std::min(f.xres, in.x1 + hx));
    CHECK(tr.y0 == std::max(0, in.y0 - hy));
    CHECK(tr.y1 == std::min(f.yres, in.y1 + hy));
    traced_sum += tr.size();
    CHECK(tr.size() <= t.max_traced_pixels());
    CHECK(in.size() <= t.max_interior_pixels());
    if (std::size_t(std::min(1 + 2 * hx, f.xres)) * std::size_t(std::min(1 + 2 * hy, f.yres)) <= traced_pixels)
      CHECK(tr.size() <= traced_pixels);
    // The band holds the tile and stays within the budget; a band's tiles
    // are consecutive.
    CHECK(b.x0 <= in.x0);
    CHECK(b.x1 >= in.x1);
    CHECK(b.y0 == in.y0);
    CHECK(b.y1 == in.y1);
    CHECK(b.size() <= std::max<std::size_t>(band_pixels, 1));
    CHECK(b.size() <= t.max_band_pixels());
    if (b != prev_band) {
      CHECK(band_rows.count(b.y0 * f.xres + b.x0) == 0);
      band_rows[b.y0 * f.xres + b.x0] = 0;
    }
    prev_band = b;
    // The device's description.
    const ImageTile dt = t.device_tile(j);
    CHECK(dt.x0 == in.x0);
    CHECK(dt.w == in.width());
    CHECK(dt.ty0 == tr.y0);
    CHECK(dt.th == tr.height());
    CHECK(dt.halo_x == hx);
    CHECK(dt.halo_y == hy);
    for (int y = in.y0; y < in.y1; ++y)
      for (int x = in.x0; x < in.x1; ++x) {
        int& o = owner[std::size_t(y) * std::size_t(f.xres) + std::size_t(x)];
        CHECK(o == -1);  // interiors do not overlap
        o = int(j);
      }
    // Each tile gathers a pixel at least.
    CHECK(!pixels_in(gathered, in, f.xres).empty());
  }
  // Every gathered pixel lies in a tile.
  for (std::size_t i = 0; i < gathered.size(); ++i) CHECK(owner[std::size_t(gathered[i])] >= 0);
  CHECK(t.traced_total() == traced_sum);
  return t.size();
}

}  // namespace

TEST_CASE("filter_halo: ceil(width - 0.5) pixels, clamped to the film") {
  CHECK(filter_halo(0.5f, 100) == 0);  // pbrt's default box
  CHECK(filter_halo(0.3f, 100) == 0);
  CHECK(filter_halo(0.51f, 100) == 1);
  CHECK(filter_halo(1.5f, 100) == 1);
  CHECK(filter_halo(2.0f, 100) == 2);  // the default gaussian and mitchell
  CHECK(filter_halo(2.5f, 100) == 2);
  CHECK(filter_halo(16.0f, 10) == 10);
}

TEST_CASE("image tiles cover a film, a crop window and a pixel list once, in raster order, within the limits") {
  const Film f{37, 23};
  struct Limits {
    std::size_t band, traced;
  };
  const Limits limits[] = {{1u << 20, 1u << 18}, {200, 150}, {74, 60}, {20, 30}, {5, 30}, {1, 1}, {37 * 4, 1}};
  const int halos[][2] = {{0, 0}, {2, 2}, {1, 3}, {5, 0}};
  std::vector<PixelList> lists;
  lists.push_back(PixelList::rectangle(0, f.xres, 0, f.yres, f.xres));
  lists.push_back(PixelList::rectangle(7, 19, 4, 21, f.xres));  // a crop window
  PixelList some;  // a subrange's list, raster order
  for (int id : {0, 5, 36, 200, 201, 202, 450, 600, 37 * 23 - 1}) some.ids.push_back(id);
  lists.push_back(some);
  PixelList range;  // --pixels 100:300 of the whole film
  for (int id = 100; id < 300; ++id) range.ids.push_back(id);
  lists.push_back(range);
  for (const PixelList& g : lists)
    for (const Limits& l : limits)
      for (const auto& h : halos) {
        INFO("list of " << g.size() << ", band " << l.band << ", traced " << l.traced << ", halo " << h[0] << " "
                        << h[1]);
        const ImageTiling t(g, h[0], h[1], f.xres, f.yres, l.band, l.traced);
        check_tiling(t, g, f, h[0], h[1], l.band, l.traced);
      }
}

TEST_CASE("image tiles: a pixel list traces only the tiles that hold its pixels") {
  // 100 x 100, tiles of 10 x 10 interiors at most (band 1000 pixels, 196
  // traced: 14 x 14 with a halo of 2). Two pixels far apart: two tiles.
  PixelList two;
  two.ids = {5 * 100 + 5, 95 * 100 + 95};
  const ImageTiling t(two, 2, 2, 100, 100, 1000, 196);
  REQUIRE(t.size() == 2);
  CHECK(t.traced_total() == t.traced(0).size() + t.traced(1).size());
  CHECK(t.traced_total() < 2 * 196);
}

TEST_CASE("image tiles: the halo's share of the samples") {
  // No halo (the default box): nothing traced twice.
  const PixelList hd = PixelList::rectangle(0, 1920, 0, 1080, 1920);
  CHECK(ImageTiling(hd, 0, 0, 1920, 1080, std::size_t(1) << 30, std::size_t(1) << 18).halo_overhead() == 0.0);
  // 1920 x 1080, a halo of 2, 2^18 paths a batch (CPU): tiles as square as
  // they fit. A tile of w x h interior traces (w + 4)(h + 4) <= 2^18, so
  // the overhead is at least 4 (w + h) / (w h) - edges, ~1.6 % for 508 x 508.
  const ImageTiling t(hd, 2, 2, 1920, 1080, std::size_t(1) << 30, std::size_t(1) << 18);
  MESSAGE("1920x1080, halo 2: tiles " << t.tile_width() << " x " << t.tile_height() << ", " << t.size()
                                      << " tiles, halo overhead " << 100.0 * t.halo_overhead() << " %");
  check_tiling(t, hd, {1920, 1080}, 2, 2, std::size_t(1) << 30, std::size_t(1) << 18);
  CHECK(t.halo_overhead() > 0.0);
  CHECK(t.halo_overhead() < 0.02);
  // The largest film, 46340^2, under --memory-budget 64 (bands of 419430
  // pixels: 9 rows): tiles of 9 rows trace 13.
  const PixelList big = PixelList::rectangle(0, 46340, 0, 46340, 46340);
  const ImageTiling b(big, 2, 2, 46340, 46340, (std::size_t(64) << 20) / 160, std::size_t(1) << 18);
  MESSAGE("46340^2, halo 2, 64 MiB: tiles " << b.tile_width() << " x " << b.tile_height() << ", " << b.size()
                                            << " tiles, halo overhead " << 100.0 * b.halo_overhead() << " %");
  CHECK(b.max_band_pixels() <= (std::size_t(64) << 20) / 160);
  CHECK(b.tile_height() == 9);
  // 4 rows of halo per 9 (less at the film's top and bottom), and 4 columns
  // per tile width of ~20000.
  CHECK(b.halo_overhead() > 4.0 / 9.0 - 0.001);
  CHECK(b.halo_overhead() < 4.0 / 9.0 + 0.002);
}
