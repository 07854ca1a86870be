// Several OpenCL devices in one render (--device all, --device 1,0;
// host/render/tile_driver.cpp): PoCL with POCL_DEVICES="pthread pthread"
// exposes two CPU devices. A pixel's samples run on one device in the same
// batches whatever the devices, and its random numbers depend on (seed,
// pixel, sample, bounce) only, so the output is byte-identical to the
// one-device render. TOF_TILE_ROUND_ROBIN=1 deals the tiles out in turn, so
// that both devices surely render (the shared queue alone lets whichever is
// free take the next tile).
#include "cli_support.h"
#include "scene_texts.h"

#include <regex>
#include <sstream>

using namespace tof_test;

namespace {

const std::string kTwo = "POCL_DEVICES='pthread pthread'";

// Each device's "I NAME: P% of the samples, T tiles" from the statistics line.
struct Share {
  int index;
  double percent;
  int tiles;
};
std::vector<Share> shares(const std::string& out) {
  std::vector<Share> v;
  // "on 2 devices (0 NAME: 31.2% of the samples, 90 tiles; 1 NAME: ...)"
  const std::regex re("(?:\\(|; )([0-9]+) [^;]*?: ([0-9.]+)% of the samples, ([0-9]+) tiles?");
  for (auto it = std::sregex_iterator(out.begin(), out.end(), re); it != std::sregex_iterator(); ++it)
    v.push_back({std::stoi((*it)[1]), std::stod((*it)[2]), std::stoi((*it)[3])});
  return v;
}

// "..., 12 tiles, peak memory" from the statistics line.
int tiles(const std::string& out) {
  std::smatch m;
  REQUIRE_MESSAGE(std::regex_search(out, m, std::regex("([0-9]+) tiles?, peak memory")), out);
  return std::stoi(m[1]);
}

// Renders `scene` on device 0 alone, then on both devices three ways (the
// shared queue; tiles dealt in turn; the devices listed the other way round)
// and checks every output is the same bytes. Returns the dealt run's shares.
std::vector<Share> check_identical(const TempDir& dir, const std::string& name, const std::string& scene,
                                   const std::string& ext, const std::string& args) {
  const std::string sc = dir.write(name + ".pbrt", scene);
  const std::string one = dir.file(name + "_one." + ext);
  Run r1 = run_tof_env(kTwo, "--seed 3 --device 0 " + args + " --outfile " + one + " " + sc);
  REQUIRE_MESSAGE(r1.code == 0, r1.out);
  const std::string ref = slurp(one);
  REQUIRE(ref.size() > 0);
  std::vector<Share> dealt;
  for (const std::string& how : {std::string("queue"), std::string("dealt"), std::string("reversed")}) {
    const std::string out = dir.file(name + "_" + how + "." + ext);
    const std::string env = kTwo + (how == "dealt" ? " TOF_TILE_ROUND_ROBIN=1" : "");
    const std::string dev = how == "reversed" ? "1,0" : "all";
    Run r = run_tof_env(env, "--seed 3 --device " + dev + " " + args + " --outfile " + out + " " + sc);
    REQUIRE_MESSAGE(r.code == 0, r.out);
    INFO(name << " " << how << ": " << r.out);
    CHECK(slurp(out) == ref);
    const std::vector<Share> s = shares(r.out);
    REQUIRE(s.size() == 2);
    CHECK(s[0].index == (how == "reversed" ? 1 : 0));
    CHECK(s[1].index == (how == "reversed" ? 0 : 1));
    CHECK(s[0].percent + s[1].percent == doctest::Approx(100.0).epsilon(0.002));
    CHECK(s[0].tiles + s[1].tiles == tiles(r.out));
    if (how == "dealt") dealt = s;
  }
  return dealt;
}

}  // namespace

TEST_CASE("POCL_DEVICES=\"pthread pthread\" exposes two CPU devices") {
  Run r = run_tof_env(kTwo, "--list-devices");
  REQUIRE_MESSAGE(r.code == 0, r.out);
  CHECK_MESSAGE(has(r.out, "0: "), r.out);
  CHECK_MESSAGE(has(r.out, "1: "), r.out);
  CHECK_MESSAGE(!has(r.out, "2: "), r.out);
}

TEST_CASE("tofpath histogram on two devices: the same bytes as on one, both devices render") {
  TempDir dir("md_hist");
  // 24 x 24 pixels, 8 samples, in tiles of a few pixels (--memory-budget), dealt in turn.
  const std::string scene = corner_scene("Film \"histogram\" \"float range\" [12] \"float binsize\" [0.05]",
                                         "Sampler \"random\" \"integer pixelsamples\" [8]",
                                         "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]", 24);
  auto s = check_identical(dir, "hist", scene, "txt", "--memory-budget 0.1");
  REQUIRE(s.size() == 2);
  CHECK(s[0].tiles > 0);
  CHECK(s[1].tiles > 0);
  CHECK(s[0].tiles - s[1].tiles <= 1);
  // Default tiles (eight a device, 4096 paths or more each): 576 pixels x 8
  // samples make 512-pixel tiles, so two.
  auto d = check_identical(dir, "hist_default", scene, "npy", "");
  CHECK(d[0].tiles == 1);
  CHECK(d[1].tiles == 1);
}

TEST_CASE("groundtruth on two devices, several batches per pixel: the same bytes") {
  // --batch-paths 64 makes batches of a few samples; the groundtruth film
  // sums a batch's samples before adding them to the pixel, so the split into
  // batches must be the same on every device and tile size.
  TempDir dir("md_gt");
  const std::string scene = corner_scene("Film \"groundtruth\"", "Sampler \"random\" \"integer pixelsamples\" [16]",
                                         "SurfaceIntegrator \"tofdirect\"", 16);
  auto s = check_identical(dir, "gt", scene, "txt", "--batch-paths 64");
  REQUIRE(s.size() == 2);
  CHECK(s[0].tiles > 0);
  CHECK(s[1].tiles > 0);
}

TEST_CASE("raw histogram on two devices: the same bytes (records gathered on each device's thread)") {
  TempDir dir("md_raw");
  const std::string scene = corner_scene("Film \"histogram\" \"float range\" [12] \"float binsize\" [0]",
                                         "Sampler \"random\" \"integer pixelsamples\" [4]",
                                         "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]", 8);
  auto s = check_identical(dir, "raw", scene, "txt", "--batch-paths 64 --memory-budget 0.002");
  REQUIRE(s.size() == 2);
  CHECK(s[0].tiles > 0);
  CHECK(s[1].tiles > 0);
}

TEST_CASE("tofbipath histogram on two devices: the same bytes as on one") {
  TempDir dir("md_bdpt");
  const std::string scene = corner_scene("Film \"histogram\" \"float range\" [12] \"float binsize\" [0.05]",
                                         "Sampler \"random\" \"integer pixelsamples\" [4]",
                                         "SurfaceIntegrator \"tofbipath\" \"integer maxdepth\" [3]", 12);
  auto s = check_identical(dir, "bdpt", scene, "txt", "--memory-budget 0.04");
  REQUIRE(s.size() == 2);
  CHECK(s[0].tiles > 0);
  CHECK(s[1].tiles > 0);
}

TEST_CASE("image film on two devices: its tiles (with the filter's halo) are shared, the same bytes") {
  TempDir dir("md_image");
  // A gaussian of width 2 reaches 2 pixels each side; --memory-budget 0.02
  // holds 65 pixels of accumulators: bands of 4 rows of 16 pixels, tiles
  // traced with their halos on either device.
  const std::string scene = corner_scene("PixelFilter \"gaussian\"\nFilm \"image\"",
                                         "Sampler \"random\" \"integer pixelsamples\" [4]",
                                         "SurfaceIntegrator \"path\" \"integer maxdepth\" [3]", 16);
  auto s = check_identical(dir, "image", scene, "exr", "--memory-budget 0.02");
  REQUIRE(s.size() == 2);
  CHECK(s[0].tiles > 0);
  CHECK(s[1].tiles > 0);
}

TEST_CASE("--device lists: bad indices and repeats are bad input (exit 2)") {
  TempDir dir("md_bad");
  const std::string sc = dir.write("s.pbrt", corner_scene("Film \"histogram\" \"float range\" [12] \"float binsize\" [0.05]",
                                                          "Sampler \"random\" \"integer pixelsamples\" [1]",
                                                          "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [1]", 2));
  const std::string o = " --outfile " + dir.file("o.txt") + " " + sc;
  for (const char* bad : {"0,2", "0,0", "0,,1", ",0", "0,", "1,x", "all,0"}) {
    Run r = run_tof_env(kTwo, std::string("--device '") + bad + "'" + o);
    INFO(bad << ": " << r.out);
    CHECK(r.code == 2);
    CHECK(has(r.out, "--device"));
    CHECK(!fs::exists(dir.file("o.txt")));
  }
}
