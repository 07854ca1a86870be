// Colour handling end to end (docs/colour-and-units.md): RGB in renders the same RGB
// out (Jakob-Hanika upsampling, RGB lights times D65, the image film's
// XYZ -> sRGB with the bands' own white), and --color rgb (pbrt-v3's RGB
// arithmetic) agrees with the spectral default on the Cornell box.
#include "render_support.h"

#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

using namespace tof_test;

namespace {

struct Rgb {
  std::vector<float> r, g, b, l;
  int w = 0, h = 0;
};

Rgb render_rgb(const TempDir& dir, const std::string& name, const std::string& scene, const std::string& extra = "") {
  std::string sp = dir.write(name + ".pbrt", scene), out = dir.file(name + ".exr");
  Run run = run_tof("--quiet " + extra + " --outfile '" + out + "' '" + sp + "'");
  REQUIRE_MESSAGE(run.code == 0, name, ":\n", run.out);
  tof::ExrImage im = tof::read_exr(out);
  Rgb o;
  o.w = im.width;
  o.h = im.height;
  for (auto& c : im.channels) {
    if (c.name == "R") o.r = c.data;
    if (c.name == "G") o.g = c.data;
    if (c.name == "B") o.b = c.data;
    if (c.name == "L") o.l = c.data;
  }
  REQUIRE(o.r.size() == size_t(o.w) * o.h);
  return o;
}

double mean(const std::vector<float>& v) {
  double s = 0;
  for (float x : v) s += x;
  return s / double(v.size());
}

// The shipped Cornell box at res x res (the file's 256 replaced).
std::string cornell(int res) {
  std::ifstream f(TOF_SOURCE_DIR "/scenes/cornellbox/cornellbox.pbrt");
  std::stringstream ss;
  ss << f.rdbuf();
  std::string s = ss.str();
  for (size_t at; (at = s.find("[256]")) != std::string::npos;) s.replace(at, 5, "[" + std::to_string(res) + "]");
  REQUIRE(s.find("rgb L") != std::string::npos);
  return s;
}

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (size_t at = 0; (at = s.find(from, at)) != std::string::npos; at += to.size()) s.replace(at, from.size(), to);
  return s;
}

const char* kQuad =
    "Shape \"trianglemesh\" \"point P\" [-1 -1 0  1 -1 0  1 1 0  -1 1 0] \"integer indices\" [0 1 2 0 2 3]\n";

std::string ortho_header() {
  return "LookAt 0 0 5  0 0 0  0 1 0\nCamera \"orthographic\"\n"
         "Film \"image\" \"integer xresolution\" [8] \"integer yresolution\" [8]\n"
         "Sampler \"stratified\" \"integer xsamples\" [1] \"integer ysamples\" [1] \"bool jitter\" \"false\"\n"
         "SurfaceIntegrator \"directlighting\" \"integer maxdepth\" [1]\nWorldBegin\n";
}

}  // namespace

TEST_CASE("white furnace with rgb inputs: (1, 1, 1) out, in both colour modes") {
  // (a) The camera sees only an "rgb L" [1 1 1] environment: every pixel is
  //     the light's RGB. (b) A white Lambertian quad ("rgb Kd" [1 1 1]) under
  //     a distant light of "rgb L" [pi pi pi] along the normal:
  //     L = Kd / pi * pi * cos 0 = 1. Both have no variance, so 1e-3 holds
  //     whatever the sample count; the spectral render passes 16 bands over
  //     400..1000 nm through the film's XYZ -> sRGB.
  TempDir dir("colour_furnace");
  // (The sphere behind the camera, which no ray meets, gives the spectral
  // render of (a) the feature set of lights_test's constant environment
  // under a sphere, a sphere and an infinite light at 16 bands: one cold
  // kernel build fewer in the suite.)
  const std::string env = ortho_header() + "LightSource \"infinite\" \"rgb L\" [1 1 1]\nTranslate 0 0 10\n" +
                          "Shape \"sphere\" \"float radius\" [1]\nWorldEnd\n";
  const std::string quad = ortho_header() +
                           "LightSource \"distant\" \"point from\" [0 0 1] \"point to\" [0 0 0] "
                           "\"rgb L\" [3.14159265358979 3.14159265358979 3.14159265358979]\n"
                           "Material \"matte\" \"rgb Kd\" [1 1 1]\n" + kQuad + "WorldEnd\n";
  for (const char* mode : {"spectral", "rgb"}) {
    for (const auto& [name, scene] : {std::pair<const char*, std::string>{"env", env}, {"quad", quad}}) {
      CAPTURE(mode);
      CAPTURE(name);
      Rgb im = render_rgb(dir, name, scene, std::string("--color ") + mode);
      const size_t centre = size_t(im.w) * (im.h / 2) + im.w / 2;
      CHECK(im.r[centre] == doctest::Approx(1.0).epsilon(1e-3));
      CHECK(im.g[centre] == doctest::Approx(1.0).epsilon(1e-3));
      CHECK(im.b[centre] == doctest::Approx(1.0).epsilon(1e-3));
      CHECK(mean(im.r) == doctest::Approx(1.0).epsilon(1e-3));
      CHECK(mean(im.g) == doctest::Approx(1.0).epsilon(1e-3));
      CHECK(mean(im.b) == doctest::Approx(1.0).epsilon(1e-3));
    }
  }
  // A coloured quad: "rgb Kd" c under the same light renders c (the band
  // discretisation of 16 bands allows 1 %; --color rgb is exact).
  const std::string red = replace_all(quad, "\"rgb Kd\" [1 1 1]", "\"rgb Kd\" [0.8 0.4 0.2]");
  Rgb s = render_rgb(dir, "red", red), r = render_rgb(dir, "red_rgb", red, "--color rgb");
  CHECK(mean(s.r) == doctest::Approx(0.8).epsilon(0.01));
  CHECK(mean(s.g) == doctest::Approx(0.4).epsilon(0.01));
  CHECK(mean(s.b) == doctest::Approx(0.2).epsilon(0.01));
  CHECK(mean(r.r) == doctest::Approx(0.8).epsilon(1e-5));
  CHECK(mean(r.g) == doctest::Approx(0.4).epsilon(1e-5));
  CHECK(mean(r.b) == doctest::Approx(0.2).epsilon(1e-5));
}

TEST_CASE("the grey Cornell box renders grey: R/G and B/G within 1 %") {
  // Every Kd "rgb 0.5 0.5 0.5" and the light "rgb L" [10 10 10]: each band
  // carries the same multiple of D65, so R = G = B at every pixel up to the
  // band discretisation, which the film's white removes (before this, R/G was
  // 1.20 and B/G 0.90 of pbrt-v3's render: illuminant E shown as D65 white).
  TempDir dir("colour_grey");
  std::string s = cornell(32);
  for (const char* kd : {"[0.78 0.78 0.78]", "[0.725 0.71 0.68]", "[0.63 0.065 0.05]", "[0.14 0.45 0.091]"})
    s = replace_all(s, kd, "[0.5 0.5 0.5]");
  s = replace_all(s, "\"rgb L\" [17 12 4]", "\"rgb L\" [10 10 10]");
  Rgb im = render_rgb(dir, "grey", s, "--spp 4");
  const double r = mean(im.r), g = mean(im.g), b = mean(im.b);
  MESSAGE("grey Cornell box: R/G " << r / g << ", B/G " << b / g);
  CHECK(g > 0.01);
  CHECK(r / g == doctest::Approx(1.0).epsilon(0.01));
  CHECK(b / g == doctest::Approx(1.0).epsilon(0.01));
}

TEST_CASE("--color rgb agrees with the spectral default on the Cornell box") {
  // 64 x 64 pixels, 16 samples, one seed for both: the two renders trace the
  // same paths up to Russian roulette, whose survival depends on the
  // throughput, so their difference is almost free of noise (64 samples give
  // the same numbers to 0.1 %). What remains is the physics of the two
  // models: spectral products of the sigmoid spectra against products of RGB
  // triples (the red wall's blue is 47 % lower spectrally, a channel 40 times
  // darker than its red). Measured: channel means 0.985, 0.985, 0.988 of
  // RGB; block differences 3.6 %, 2.3 %, 3.7 % RMS of the channel's mean.
  TempDir dir("colour_mode");
  const std::string s = cornell(64);
  Rgb sp = render_rgb(dir, "spectral", s, "--spp 16 --seed 7");
  Rgb rg = render_rgb(dir, "rgb", s, "--spp 16 --seed 7 --color rgb");
  const std::vector<float>* chs[2][3] = {{&sp.r, &sp.g, &sp.b}, {&rg.r, &rg.g, &rg.b}};
  for (int c = 0; c < 3; ++c) {
    CAPTURE(c);
    const auto& a = *chs[0][c];
    const auto& e = *chs[1][c];
    const double ma = mean(a), me = mean(e);
    CHECK(ma / me == doctest::Approx(1.0).epsilon(0.02));
    // 16 x 16 blocks: the RMS over blocks of (spectral - rgb) / the rgb
    // channel's image mean.
    double sq = 0;
    int n = 0;
    for (int by = 0; by < 64; by += 16)
      for (int bx = 0; bx < 64; bx += 16) {
        double sa = 0, se = 0;
        for (int y = by; y < by + 16; ++y)
          for (int x = bx; x < bx + 16; ++x) {
            sa += a[size_t(y) * 64 + x];
            se += e[size_t(y) * 64 + x];
          }
        sq += std::pow((sa - se) / 256.0 / me, 2);
        ++n;
      }
    const double rms = std::sqrt(sq / n);
    MESSAGE("channel " << c << ": mean ratio " << ma / me << ", block RMS " << rms);
    CHECK(rms < 0.04);
  }
  // L is the band mean: (R + G + B) / 3 of linear sRGB in RGB mode.
  double lsum = 0, rgbsum = 0;
  for (size_t i = 0; i < rg.l.size(); ++i) {
    lsum += rg.l[i];
    rgbsum += (rg.r[i] + rg.g[i] + rg.b[i]) / 3.0;
  }
  CHECK(lsum == doctest::Approx(rgbsum).epsilon(1e-5));
}

TEST_CASE("--color rgb: --nbands does not apply, --check says the mode") {
  TempDir dir("colour_cli");
  std::string sp = dir.write("q.pbrt", ortho_header() + "Material \"matte\"\n" + kQuad + "WorldEnd\n");
  Run bad = run_tof("--color rgb --nbands 8 --check '" + sp + "'");
  CHECK(bad.code == 2);
  CHECK_MESSAGE(has(bad.out, "--color rgb renders 3 channels"), bad.out);
  Run ok = run_tof("--color rgb --check '" + sp + "'");
  CHECK(ok.code == 0);
  CHECK_MESSAGE(has(ok.out, "colour      rgb"), ok.out);
  Run wrong = run_tof("--color cmyk --check '" + sp + "'");
  CHECK(wrong.code == 2);
}
