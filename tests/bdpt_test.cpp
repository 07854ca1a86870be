// tofbipath (bidirectional path tracing with ToF records, host/render/bdpt.cpp,
// kernels/bdpt/): unbiased against tofpath on the corner (a point light: the
// s = 1 and s >= 2 strategies) and on the Cornell box (an area light: s = 0
// too), and the original tool's corner.txt numbers hold for it as well.
// Every comparison estimates its sigma from independent seeds of both
// integrators and allows 4 of them.
#include "cli_support.h"
#include "scene_texts.h"

#include <fmt/format.h>

#include <numeric>

using namespace tof_test;

namespace {

const fs::path kRef = fs::path(TOF_SHARED_DIR) / "reference" / "corner";

// The corner (tests/scene_texts.h) at pixel (50, 50) with `integrator`.
std::string corner_at_50_50(const std::string& integrator, int spp) {
  return corner_scene("Film \"histogram\" \"float range\" [15] \"float binsize\" [0.01]",
                      "Sampler \"subrange\" \"integer pixelsamples\" [" + std::to_string(spp) +
                          "] \"integer xcoordinates\" [50] \"integer ycoordinates\" [50]",
                      integrator);
}

struct MeanErr {
  double mean = 0, err = 0;  // err: standard error of the mean over the seeds
};

MeanErr mean_err(const std::vector<double>& v) {
  double m = std::accumulate(v.begin(), v.end(), 0.0) / double(v.size());
  double ss = 0;
  for (double x : v) ss += (x - m) * (x - m);
  return {m, std::sqrt(ss / double(v.size() - 1) / double(v.size()))};
}

// |a - b| within k sigma of the difference.
void check_agree(const char* what, const MeanErr& a, const MeanErr& b, double k = 4.0) {
  double sigma = std::sqrt(a.err * a.err + b.err * b.err);
  double z = (b.mean - a.mean) / sigma;
  MESSAGE(std::string(what) << ": tofpath " << a.mean << " +- " << a.err << ", tofbipath " << b.mean << " +- " << b.err
               << " (" << z << " sigma)");
  CHECK(sigma > 0);
  CHECK(std::fabs(z) < k);
}

double first_nonzero(const PixelHist& h) {
  for (auto& [d, v] : h.pairs)
    if (v > 0) return d;
  return -1;
}

}  // namespace

TEST_CASE("tofbipath agrees with tofpath on the corner (point light) within Monte Carlo noise") {
  TempDir dir("bdpt_corner");
  const int seeds = 8, spp = 16384;
  std::vector<double> direct[2], multi[2];
  const char* integ[2] = {"tofpath", "tofbipath"};
  for (int k = 0; k < 2; ++k) {
    std::string scene = dir.write(std::string(integ[k]) + ".pbrt",
                                  corner_at_50_50(fmt::format("SurfaceIntegrator \"{}\" \"integer maxdepth\" [5]", integ[k]), spp));
    for (int s = 1; s <= seeds; ++s) {
      std::string out = dir.file(fmt::format("{}_{}.txt", integ[k], s));
      auto r = run_tof(fmt::format("--quiet --seed {} --outfile {} {}", s, out, scene));
      INFO(r.out);
      REQUIRE(r.code == 0);
      auto h = read_histogram(out);
      REQUIRE(h.size() == 1);
      CHECK(first_nonzero(h[0]) == doctest::Approx(5.38).epsilon(1e-9));
      direct[k].push_back(h[0].sum(5.30, 5.50, 0.01));
      multi[k].push_back(h[0].sum(5.50, 15.0, 0.01));
    }
  }
  check_agree("corner [5.30, 5.50)", mean_err(direct[0]), mean_err(direct[1]));
  check_agree("corner [5.50, 15)", mean_err(multi[0]), mean_err(multi[1]));
  // The finer structure: the one-bounce shoulder and the long tail.
  std::vector<double> shoulder[2], tail[2];
  for (int k = 0; k < 2; ++k)
    for (int s = 1; s <= seeds; ++s) {
      auto h = read_histogram(dir.file(fmt::format("{}_{}.txt", integ[k], s)));
      shoulder[k].push_back(h[0].sum(5.50, 7.00, 0.01));
      tail[k].push_back(h[0].sum(9.00, 15.0, 0.01));
    }
  check_agree("corner [5.50, 7)", mean_err(shoulder[0]), mean_err(shoulder[1]));
  check_agree("corner [9, 15)", mean_err(tail[0]), mean_err(tail[1]));
}

TEST_CASE("tofbipath agrees with tofpath on the Cornell box (an area light) within Monte Carlo noise") {
  TempDir dir("bdpt_cornell");
  std::ifstream in(fs::path(TOF_SOURCE_DIR) / "scenes" / "cornellbox" / "cornellbox.pbrt");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto replace = [&](std::string& s, const std::string& from, const std::string& to) {
    auto at = s.find(from);
    REQUIRE(at != std::string::npos);
    s.replace(at, from.size(), to);
  };
  // Histograms (mm: range 20 m, 100 mm bins) at pixels on the floor, the
  // ceiling beside the light, a block, the red wall and the light itself.
  replace(text, "Film \"image\" \"string filename\" [\"cornellbox.exr\"]",
          "Film \"histogram\" \"float range\" [20000] \"float binsize\" [100]");
  replace(text, "\"integer xresolution\" [256] \"integer yresolution\" [256]",
          "\"integer xresolution\" [32] \"integer yresolution\" [32]");
  replace(text, "Sampler \"lowdiscrepancy\" \"integer pixelsamples\" [64]",
          "Sampler \"subrange\" \"integer pixelsamples\" [4096] \"integer xcoordinates\" [16 16 4 28 16] "
          "\"integer ycoordinates\" [16 2 28 8 5]");
  const char* integ[2] = {"tofpath", "tofbipath"};
  const int seeds = 6;
  // [pixel][range][integrator] -> per-seed sums
  const double ranges[3][2] = {{0, 1700}, {1700, 2500}, {2500, 20000}};
  std::vector<double> sums[5][3][2];
  for (int k = 0; k < 2; ++k) {
    std::string t = text;
    replace(t, "SurfaceIntegrator \"path\" \"integer maxdepth\" [8]",
            fmt::format("SurfaceIntegrator \"{}\" \"integer maxdepth\" [5]", integ[k]));
    std::string scene = dir.write(std::string(integ[k]) + ".pbrt", t);
    for (int s = 1; s <= seeds; ++s) {
      std::string out = dir.file(fmt::format("{}_{}.txt", integ[k], s));
      auto r = run_tof(fmt::format("--quiet --seed {} --outfile {} {}", s, out, scene));
      INFO(r.out);
      REQUIRE(r.code == 0);
      auto h = read_histogram(out);
      REQUIRE(h.size() == 5);
      for (int p = 0; p < 5; ++p)
        for (int g = 0; g < 3; ++g) sums[p][g][k].push_back(h[static_cast<size_t>(p)].sum(ranges[g][0], ranges[g][1], 100));
    }
  }
  for (int p = 0; p < 5; ++p)
    for (int g = 0; g < 3; ++g) {
      if (sums[p][g][0][0] == 0 && sums[p][g][1][0] == 0) continue;
      std::string what = fmt::format("cornell pixel {} [{}, {}) mm", p, ranges[g][0], ranges[g][1]);
      check_agree(what.c_str(), mean_err(sums[p][g][0]), mean_err(sums[p][g][1]));
    }
}

TEST_CASE("corner.pbrt rendered by tofbipath matches the original tool's corner.txt") {
  if (!fs::exists(kRef / "corner.pbrt") || !fs::exists(kRef / "geometry" / "room_geometry.pbrt")) {
    MESSAGE("skipped: " << kRef.string() << " is missing");
    return;
  }
  TempDir dir("bdpt_ref");
  std::ifstream in(kRef / "corner.pbrt");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto at = text.find("SurfaceIntegrator \"tofpath\"");
  REQUIRE(at != std::string::npos);
  text.replace(at, std::string("SurfaceIntegrator \"tofpath\"").size(), "SurfaceIntegrator \"tofbipath\"");
  std::ofstream(dir.path / "corner.pbrt") << text;
  fs::copy(kRef / "geometry", dir.path / "geometry", fs::copy_options::recursive);
  auto r = run_tof("--quiet --outfile " + dir.file("corner.txt") + " " + dir.file("corner.pbrt"));
  INFO(r.out);
  REQUIRE(r.code == 0);
  auto h = read_histogram(dir.file("corner.txt"));
  REQUIRE(h.size() == 1);
  CHECK(h[0].pairs.size() == 1500);
  CHECK(first_nonzero(h[0]) == doctest::Approx(5.38).epsilon(1e-9));
  double direct = h[0].sum(5.30, 5.50, 0.01), multi = h[0].sum(5.50, 15.0, 0.01);
  MESSAGE("corner 8192 spp, tofbipath: direct " << direct << ", multipath " << multi);
  CHECK(direct == doctest::Approx(0.008515).epsilon(0.03));
  CHECK(multi == doctest::Approx(0.01358).epsilon(0.05));
}

TEST_CASE("tofbipath renders every film, and a seed reproduces it bit for bit") {
  TempDir dir("bdpt_films");
  const std::string base = "LookAt 2 2 2 0 0.5 1 0 0 1\nCamera \"perspective\" \"float fov\" [60]\n";
  const std::string world = kRoomWorld;
  const std::string integ = "SurfaceIntegrator \"tofbipath\" \"integer maxdepth\" [4]\n";
  const std::string films[] = {
      "Film \"histogram\" \"float range\" [30] \"float binsize\" [0.1]",
      "Film \"histogram\" \"float range\" [30] \"float binsize\" [0]",
      "Film \"signal\" \"float frequencies\" [1e7 3e7] \"float phases\" [0 1.5708]",
      "Film \"image\"",
  };
  int n = 0;
  for (const auto& f : films) {
    std::string ext = f.find("image") != std::string::npos ? "exr" : "txt";
    std::string scene = dir.write(fmt::format("f{}.pbrt", n),
                                  base + f + " \"integer xresolution\" [12] \"integer yresolution\" [12]\n" + integ +
                                      "Sampler \"random\" \"integer pixelsamples\" [16]\n" + world);
    std::string a = dir.file(fmt::format("a{}.{}", n, ext)), b = dir.file(fmt::format("b{}.{}", n, ext));
    auto ra = run_tof("--quiet --profile --seed 5 --outfile " + a + " " + scene);
    auto rb = run_tof("--quiet --seed 5 --batch-paths 200 --outfile " + b + " " + scene);
    INFO(f);
    INFO(ra.out);
    REQUIRE(ra.code == 0);
    REQUIRE(rb.code == 0);
    CHECK(has(ra.out, "\nbdpt_paths "));
    std::ifstream fa(a, std::ios::binary), fb(b, std::ios::binary);
    std::string sa((std::istreambuf_iterator<char>(fa)), std::istreambuf_iterator<char>());
    std::string sb((std::istreambuf_iterator<char>(fb)), std::istreambuf_iterator<char>());
    CHECK(!sa.empty());
    CHECK(sa == sb);
    // On a CPU the three kernels run as one (bdpt_paths); TOF_BDPT_SPLIT=1
    // launches them apart, as on GPUs: the same bytes.
    std::string c = dir.file(fmt::format("c{}.{}", n, ext));
    auto rc = run_tof_env("TOF_BDPT_SPLIT=1", "--quiet --profile --seed 5 --outfile " + c + " " + scene);
    INFO(rc.out);
    REQUIRE(rc.code == 0);
    CHECK(has(rc.out, "\nbdpt_connect "));
    CHECK_FALSE(has(rc.out, "bdpt_paths"));
    std::ifstream fc(c, std::ios::binary);
    CHECK(std::string((std::istreambuf_iterator<char>(fc)), std::istreambuf_iterator<char>()) == sa);
    ++n;
  }
  // The groundtruth film (meant for tofdirect) renders too, with its warning.
  std::string gt = dir.write("g.pbrt", base + "Film \"groundtruth\" \"integer xresolution\" [12] \"integer yresolution\" [12]\n" +
                                           integ + "Sampler \"random\" \"integer pixelsamples\" [4]\n" + world);
  auto rg = run_tof("--quiet --outfile " + dir.file("g.txt") + " " + gt);
  INFO(rg.out);
  CHECK(rg.code == 0);
}
