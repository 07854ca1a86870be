// The films' memory: a film larger than the memory budget is rendered in
// pixel tiles streamed to the output, with bounded peak memory, and the
// tiling does not change a single byte of the output (the histogram film;
// the image film's tiles with their filter halos).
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

// "..., 28 tiles, peak memory 412.3 MiB -> ..." from the statistics line.
std::pair<int, double> tiles_and_peak(const std::string& out) {
  std::smatch m;
  REQUIRE_MESSAGE(std::regex_search(out, m, std::regex("([0-9]+) tiles?, peak memory ([0-9.]+) MiB")), out);
  return {std::stoi(m[1]), std::stod(m[2])};
}

}  // namespace

TEST_CASE("histogram film: tiling under a memory budget leaves the output unchanged, byte for byte") {
  // 64 x 48 pixels x 1501 exact accumulators (1500 bins and the energy past
  // the range) of 16 bytes on the device and 16 in each of three host tiles:
  // 96064 bytes a pixel. A 1 MiB budget gives tiles of 10 pixels, so 308
  // tiles (the last one, 2 pixels, is not split).
  TempDir dir("tiles");
  std::string scene = dir.write("s.pbrt", room(64, 48, "Film \"histogram\" \"float range\" [15] \"float binsize\" [0.01]"));
  auto one = run_tof("--outfile " + dir.file("one.txt") + " " + scene);
  auto many = run_tof("--memory-budget 1 --outfile " + dir.file("many.txt") + " " + scene);
  INFO(one.out, many.out);
  REQUIRE(one.code == 0);
  REQUIRE(many.code == 0);
  CHECK(tiles_and_peak(one.out).first == 1);
  CHECK(tiles_and_peak(many.out).first == 308);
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

namespace {

// The corner as an image film: 32 x 24 pixels, 4 samples, the filter given.
std::string image_room(const std::string& film_params, const std::string& filter, const std::string& integrator,
                       const std::string& sampler = "Sampler \"random\" \"integer pixelsamples\" [4]") {
  return corner_scene_xy("PixelFilter " + filter + "\nFilm \"image\" " + film_params, sampler,
                         "SurfaceIntegrator \"" + integrator + "\" \"integer maxdepth\" [3]", 32, 24);
}

// "..., 3072 samples, ..." from the statistics line.
long samples_of(const std::string& out) {
  std::smatch m;
  REQUIRE_MESSAGE(std::regex_search(out, m, std::regex(" ([0-9]+) samples")), out);
  return std::stol(m[1]);
}

}  // namespace

TEST_CASE("image film: tiles with filter halos under a tiny memory budget leave the output unchanged, byte for byte") {
  // 32 x 24 pixels. --memory-budget 0.0367 holds the EXR output's buffers
  // (17.1 KiB: OpenEXR's 16-row block) and 65 pixels of exact accumulators
  // (5 values of 16 bytes on the device and in three host tiles): bands of 2
  // rows; --batch-paths 150 lets a tile trace 150 pixels with its halo.
  // --memory-budget 0.0207 (13 pixels) cuts each row into segments. A halo
  // pixel's samples are those the untiled render traces (random numbers of
  // (seed, pixel, sample)) and the sums are exact integers: the files are
  // equal.
  TempDir dir("imagetiles");
  const std::string sub = "Sampler \"subrange\" \"integer pixelsamples\" [4] \"integer xcoordinates\" [0 5 31 14 15 16] "
                          "\"integer ycoordinates\" [0 5 23 11 11 12]";
  const std::pair<const char*, std::string> cases[] = {
      {"box", image_room("", "\"box\"", "tofpath")},  // pbrt's 0.5: no halo
      {"wide_box", image_room("", "\"box\" \"float xwidth\" [1.3] \"float ywidth\" [0.9]", "tofpath")},
      {"gaussian", image_room("", "\"gaussian\"", "tofpath")},
      {"mitchell", image_room("", "\"mitchell\"", "tofpath")},
      {"wide_gaussian", image_room("", "\"gaussian\" \"float xwidth\" [4.7] \"float ywidth\" [3.2]", "tofpath")},
      {"bipath", image_room("", "\"mitchell\"", "tofbipath")},
      {"crop", image_room("\"float cropwindow\" [0.2 0.7 0.3 0.9]", "\"gaussian\"", "tofpath")},
      {"subrange", image_room("", "\"gaussian\"", "tofpath", sub)},
  };
  for (const auto& [name, scene] : cases) {
    INFO(name);
    const std::string sp = dir.write(std::string(name) + ".pbrt", scene);
    const std::string one = dir.file(std::string(name) + "_one.exr");
    auto r1 = run_tof("--seed 3 --outfile " + one + " " + sp);
    INFO(r1.out);
    REQUIRE(r1.code == 0);
    CHECK(tiles_and_peak(r1.out).first == 1);
    const std::string a = slurp(one);
    REQUIRE(a.size() > 0);
    for (const char* args : {"--memory-budget 0.0367 --batch-paths 150", "--memory-budget 0.0207 --batch-paths 40"}) {
      const std::string many = dir.file(std::string(name) + "_many.exr");
      auto r2 = run_tof("--seed 3 " + std::string(args) + " --outfile " + many + " " + sp);
      INFO(args << ": " << r2.out);
      REQUIRE(r2.code == 0);
      CHECK(tiles_and_peak(r2.out).first >= 3);
      CHECK(slurp(many) == a);
    }
  }
}

TEST_CASE("image film: a crop window traces only its tiles and their halos") {
  // A gaussian of width 2 reaches 2 pixels each side. The window x 8..15,
  // y 12..17 (8 x 6 pixels) traces 12 x 10 pixels; the box (no halo) its 48.
  TempDir dir("imagecrop");
  const std::string crop = "\"float cropwindow\" [0.25 0.5 0.5 0.75]";
  struct Case {
    std::string film, filter;
    long samples;
  };
  const Case cases[] = {{crop, "\"gaussian\"", 12 * 10 * 4},
                        {crop, "\"box\"", 8 * 6 * 4},
                        {"", "\"gaussian\"", 32 * 24 * 4}};  // the whole film: no halo past its edges
  for (const Case& c : cases) {
    const std::string sp = dir.write("s.pbrt", image_room(c.film, c.filter, "tofpath"));
    auto r = run_tof("--seed 3 --outfile " + dir.file("s.exr") + " " + sp);
    INFO(c.film << " " << c.filter << ": " << r.out);
    REQUIRE(r.code == 0);
    CHECK(samples_of(r.out) == c.samples);
  }
}
