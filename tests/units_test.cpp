// Scene units (--scene-unit) and the out-of-range warning (docs/colour-and-units.md, "Units").
// The corner scene written in millimetres (every coordinate x 1000) and read
// with --scene-unit mm renders as the metre corner: the world is in metres
// after the parser's scale, so path lengths, the point light's 1/d^2 and the
// film's range and bins are the same; with one seed the paths are the same.
#include "cli_support.h"
#include "scene_texts.h"

#include <doctest/doctest.h>

#include <cmath>
#include <string>

using namespace tof_test;

namespace {

std::string replace_once(std::string s, const std::string& from, const std::string& to) {
  size_t at = s.find(from);
  REQUIRE_MESSAGE(at != std::string::npos, from);
  return s.replace(at, from.size(), to);
}

// The shipped corner's histogram of pixel (50, 50) (scenes/corner/corner.pbrt;
// tests/scene_texts.h) with every length times k.
std::string corner(double k, const std::string& film_range = "15") {
  return corner_scene("Film \"histogram\" \"float minimumL\" [0] \"float range\" [" + film_range +
                          "] \"float binsize\" [0.01]",
                      "Sampler \"subrange\" \"integer pixelsamples\" [8192] \"integer xcoordinates\" [50] "
                      "\"integer ycoordinates\" [50]",
                      "SurfaceIntegrator \"tofpath\" \"float lambdamin\" [400] \"float lambdamax\" [1000] "
                      "\"integer maxdepth\" [5]",
                      100, k);
}

struct Render {
  Run run;
  PixelHist px;
};

Render render(const TempDir& dir, const std::string& name, const std::string& scene, const std::string& extra) {
  std::string sp = dir.write(name + ".pbrt", scene), out = dir.file(name + ".txt");
  Render r;
  r.run = run_tof("--quiet --spp 2048 --seed 3 " + extra + " --outfile '" + out + "' '" + sp + "'");
  REQUIRE_MESSAGE(r.run.code == 0, name, ":\n", r.run.out);
  auto h = read_histogram(out);
  REQUIRE(h.size() == 1);
  r.px = h[0];
  return r;
}

}  // namespace

TEST_CASE("--scene-unit mm: the corner in millimetres renders as the corner in metres") {
  TempDir dir("units_corner");
  Render m = render(dir, "m", corner(1.0), "");
  Render mm = render(dir, "mm", corner(1000.0), "--scene-unit mm");
  Render num = render(dir, "num", corner(1000.0), "--scene-unit 0.001");
  // The direct return (camera -> wall -> light, about 5.4 m) and the
  // multipath after it; 1 cm bins labelled in metres.
  const double d_m = m.px.sum(5.30, 5.50, 0.01), d_mm = mm.px.sum(5.30, 5.50, 0.01);
  const double w_m = m.px.sum(5.50, 15.0, 0.01), w_mm = mm.px.sum(5.50, 15.0, 0.01);
  MESSAGE("direct " << d_m << " / " << d_mm << ", multipath " << w_m << " / " << w_mm);
  REQUIRE(d_m > 0.0);
  REQUIRE(w_m > 0.0);
  // One seed, the same world up to float rounding of the scaled
  // coordinates: the same paths, so far closer than the noise (about 1 % of
  // the multipath sum at 2048 samples).
  CHECK(d_mm == doctest::Approx(d_m).epsilon(1e-4));
  CHECK(w_mm == doctest::Approx(w_m).epsilon(1e-3));
  CHECK(num.px.sum(5.30, 5.50, 0.01) == doctest::Approx(d_mm).epsilon(1e-6));
  // The first non-empty bin is the same bin, labelled in metres.
  REQUIRE(!m.px.pairs.empty());
  REQUIRE(!mm.px.pairs.empty());
  const auto first = [](const PixelHist& p) {
    for (auto& [d, v] : p.pairs)
      if (v > 0.0) return d;
    return -1.0;
  };
  CHECK(first(mm.px) == doctest::Approx(first(m.px)));
  CHECK(first(m.px) > 5.3);
  CHECK(first(m.px) < 5.4);
}

TEST_CASE("--check prints the unit and the bounding box in metres") {
  TempDir dir("units_check");
  std::string sp = dir.write("mm.pbrt", corner(1000.0));
  Run r = run_tof("--check --scene-unit mm '" + sp + "'");
  REQUIRE_MESSAGE(r.code == 0, r.out);
  CHECK_MESSAGE(has(r.out, "1 scene unit = 0.001 m"), r.out);
  CHECK_MESSAGE(has(r.out, "[0, 6] x [0, 6] x [0, 6] m"), r.out);
  Run plain = run_tof("--check '" + sp + "'");
  CHECK_MESSAGE(has(plain.out, "[0, 6000] x [0, 6000] x [0, 6000] m"), plain.out);
  for (const char* bad : {"inch", "0", "-1", "1e400", "mm2"}) {
    Run b = run_tof(std::string("--check --scene-unit ") + bad + " '" + sp + "'");
    CAPTURE(bad);
    CHECK(b.code == 2);
    CHECK_MESSAGE(has(b.out, "--scene-unit"), b.out);
  }
}

TEST_CASE("more than half of the energy past the range: a warning with a hint about range and --scene-unit") {
  TempDir dir("units_warn");
  const char* hint = "give its unit with --scene-unit";
  // The millimetre corner read as metres: the first wall is 3.5 km away, far
  // past the 15 m range; every path ends at its first vertex, whose light
  // sample still counts as outside, so the fraction is known (100 %).
  Render mm = render(dir, "mm", corner(1000.0), "");
  CHECK(mm.px.total() == 0.0);
  CHECK_MESSAGE(has(mm.run.out, "at least 100% of the energy"), mm.run.out);
  CHECK_MESSAGE(has(mm.run.out, hint), mm.run.out);
  CHECK_MESSAGE(has(mm.run.out, "\"range\" (15 m)"), mm.run.out);
  // The same with --trace-past-range (exact fraction).
  Render exact = render(dir, "exact", corner(1000.0), "--trace-past-range");
  CHECK_MESSAGE(has(exact.run.out, "100% of the energy"), exact.run.out);
  CHECK_MESSAGE(has(exact.run.out, hint), exact.run.out);
  // tofbipath keeps the camera subpath's first vertex past the range, so the
  // same lower bound holds for it.
  std::string bip = corner(1000.0);
  bip = replace_once(bip, "SurfaceIntegrator \"tofpath\"", "SurfaceIntegrator \"tofbipath\"");
  Render bmm = render(dir, "bmm", bip, "");
  CHECK(bmm.px.total() == 0.0);
  CHECK_MESSAGE(has(bmm.run.out, "at least 100% of the energy"), bmm.run.out);
  CHECK_MESSAGE(has(bmm.run.out, hint), bmm.run.out);
  // The metre corner at its 15 m range: no hint; with a 3 m range every
  // return (the first at 5.3 m) lies past it: the hint.
  Render ok = render(dir, "ok", corner(1.0), "");
  CHECK_MESSAGE(!has(ok.run.out, hint), ok.run.out);
  Render short_range = render(dir, "short", corner(1.0, "3"), "");
  CHECK_MESSAGE(has(short_range.run.out, hint), short_range.run.out);
}
