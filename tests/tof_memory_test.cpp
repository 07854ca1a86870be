// The histogram film's memory: a film larger than the memory budget is
// rendered in pixel tiles streamed to the output, with bounded peak memory,
// and the tiling does not change a single byte of the output.
#include "cli_support.h"
#include "scene_texts.h"

#include <regex>
#include <sstream>

using namespace tof_test;

namespace {

// The corner (tests/scene_texts.h) at one sample per pixel, maxdepth 3.
std::string room(int xres, int yres, const std::string& film) {
  return corner_scene_xy(film, "Sampler \"random\" \"integer pixelsamples\" [1]",
                         "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]", xres, yres);
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// "..., 28 tiles, peak memory 412.3 MiB -> ..." from the statistics line.
std::pair<int, double> tiles_and_peak(const std::string& out) {
  std::smatch m;
  REQUIRE_MESSAGE(std::regex_search(out, m, std::regex("([0-9]+) tiles?, peak memory ([0-9.]+) MiB")), out);
  return {std::stoi(m[1]), std::stod(m[2])};
}

}  // namespace

TEST_CASE("histogram film: tiling under a memory budget leaves the output unchanged, byte for byte") {
  // 64 x 48 pixels x 1501 exact accumulators (1500 bins and the energy past
  // the range) of 16 bytes on the device and 16 on the host: 48032 bytes a
  // pixel. A 1 MiB budget gives tiles of 21 pixels, so 147 tiles.
  TempDir dir("tiles");
  std::string scene = dir.write("s.pbrt", room(64, 48, "Film \"histogram\" \"float range\" [15] \"float binsize\" [0.01]"));
  auto one = run_tof("--outfile " + dir.file("one.txt") + " " + scene);
  auto many = run_tof("--memory-budget 1 --outfile " + dir.file("many.txt") + " " + scene);
  INFO(one.out, many.out);
  REQUIRE(one.code == 0);
  REQUIRE(many.code == 0);
  CHECK(tiles_and_peak(one.out).first == 1);
  CHECK(tiles_and_peak(many.out).first == 147);
  std::string a = slurp(dir.file("one.txt")), b = slurp(dir.file("many.txt"));
  REQUIRE(a.size() > 64 * 48 * 1500 * 2);  // every bin of every pixel is written
  CHECK(a == b);
}

TEST_CASE("histogram film: 640 x 480 x 1500 bins (3.7 GB by the manual's equation) renders in tiles with bounded peak memory") {
  // The manual's equation: 640 * 480 * 1500 * 8 bytes = 3.69e9 bytes. With a
  // 256 MiB budget the accumulators of one tile (device + host copy) take at
  // most 256 MiB, so the process peaks far below the film's size. minimumL
  // skips the empty bins so the output stays small; every pixel is written.
  TempDir dir("bigfilm");
  std::string scene = dir.write(
      "s.pbrt", room(640, 480, "Film \"histogram\" \"float range\" [15] \"float binsize\" [0.01] \"float minimumL\" [1e-30]"));
  auto r = run_tof("--memory-budget 256 --outfile " + dir.file("o.txt") + " " + scene);
  INFO(r.out);
  REQUIRE(r.code == 0);
  auto [tiles, peak_mib] = tiles_and_peak(r.out);
  MESSAGE("640x480x1500: " << tiles << " tiles, peak " << peak_mib << " MiB");
  CHECK(tiles >= 14);                 // 3.69 GB / (256 MiB / 2)
  CHECK(peak_mib < 0.35 * 3.69e9 / 1048576.0);  // < 1.2 GiB, a third of the film
  auto h = read_histogram(dir.file("o.txt"));
  REQUIRE(h.size() == 640u * 480u);
  CHECK(h.front().x == 0);
  CHECK(h.front().y == 0);
  CHECK(h.back().x == 639);
  CHECK(h.back().y == 479);
  // Every pixel sees a wall lit by the point light at the camera: one bin at
  // least holds its direct return.
  std::size_t lit = 0;
  for (const auto& p : h) lit += p.total() > 0.0;
  CHECK(lit == h.size());
}
