// End-to-end tests of the steady-state renderer (film "image"): each renders
// a small scene with the toftracer binary and checks numbers from a closed
// form, with tolerances set by the sample count (derivations in comments).
//
//   white furnace (two-sided and reversed-orientation emitters, radii 1e-3, 1, 1e4)
//   point light over a Lambertian plane, per pixel (also translated by 1e4 m)
//   sampler stratification: stratified / lowdiscrepancy / halton vs random
//   bit-identical output across work-group sizes and batch sizes
//   every scene under scenes/ and tests/data/scenes_v3/ runs
//   Cornell box: RMSE against a 1024-spp reference falls as 1/sqrt(spp)
#include "film/exr_writer.h"

#include <glm/glm.hpp>

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <iterator>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>
#include <regex>
#include <string>
#include <vector>

#include <unistd.h>

using namespace tof;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = 3.14159265358979323846;

fs::path temp_dir() {
  static fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("tof_render_image_test_" + std::to_string(::getpid()));
    fs::create_directories(p);
    return p;
  }();
  return d;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream o(p, std::ios::binary);
  o << text;
}

// Runs toftracer with `args` (already quoted); returns the exit code, the
// output in `log`.
int run_tof(const std::string& args, std::string* log = nullptr) {
  static int n = 0;
  fs::path logf = temp_dir() / ("run" + std::to_string(++n) + ".log");
  std::string cmd = std::string("\"") + TOF_BINARY + "\" " + args + " > \"" + logf.string() + "\" 2>&1";
  int rc = std::system(cmd.c_str());
  if (log) *log = read_text(logf);
  if (rc == -1) return -1;
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
}

// Renders scene text (written to <temp>/<name>.pbrt) and returns its image.
ExrImage render(const std::string& name, const std::string& scene, const std::string& extra = "") {
  fs::path sp = temp_dir() / (name + ".pbrt"), out = temp_dir() / (name + ".exr");
  write_text(sp, scene);
  std::string log;
  int rc = run_tof("--quiet " + extra + " --outfile \"" + out.string() + "\" \"" + sp.string() + "\"", &log);
  REQUIRE_MESSAGE(rc == 0, "toftracer failed on ", name, ":\n", log);
  return read_exr(out.string());
}

const std::vector<float>& channel(const ExrImage& im, const std::string& name) {
  for (const auto& c : im.channels)
    if (c.name == name) return c.data;
  FAIL("no channel ", name);
  static std::vector<float> none;
  return none;
}

std::string num(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

// ------------------------------------------------------------ furnace ------

// A camera at the centre of a closed sphere of radius r, matte Kd = a
// everywhere, emitting Le = 1 inward at every point.
std::string furnace(double r, bool twosided, int res, int spp) {
  std::ostringstream s;
  s << "LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [60]\n"
    << "Film \"image\" \"integer xresolution\" [" << res << "] \"integer yresolution\" [" << res << "]\n"
    << "Sampler \"random\" \"integer pixelsamples\" [" << spp << "]\n"
    << "SurfaceIntegrator \"path\" \"integer maxdepth\" [100]\n"
    << "WorldBegin\nAttributeBegin\n"
    << (twosided ? "" : "  ReverseOrientation\n")
    << "  Material \"matte\" \"spectrum Kd\" [300 0.5 1100 0.5]\n"
    << "  AreaLightSource \"diffuse\" \"spectrum L\" [300 1 1100 1]"
    << (twosided ? " \"bool twosided\" \"true\"" : "") << "\n"
    << "  Shape \"sphere\" \"float radius\" [" << num(r) << "]\nAttributeEnd\nWorldEnd\n";
  return s.str();
}

// The furnace's estimator, as the kernels compute it (shade.cl): the camera
// ray sees Le; every vertex k adds a light sample a Le T_k, where T_k is the
// path throughput. For a sphere seen from inside, sampling the light by area
// is exact: f Le G / pdf = (a/pi) Le (1 / 4r^2) 4 pi r^2 = a Le, so the only
// randomness is Russian roulette, from vertex 3 on (rr_start_depth 3) with
// survival q = min(1, T): T_0..T_2 = 1, a, a^2 are fixed, vertex 3 survives
// with probability a^3 and then carries T = 1, each further vertex survives
// with probability a and keeps T = 1. So
//   X = Le (1 + a + a^2 + a^3) + a Le B (1 + K),  B ~ Bernoulli(a^3),
//   K ~ Geometric: P(K >= k) = a^k,
//   E[X] = Le (1 + a + a^2 + a^3 + a^4 / (1 - a)) = Le / (1 - a),
//   Var[X] = a^2 Le^2 (a^3 (1 + a) - a^6) / (1 - a)^2.
// For a = 0.5: E = 2 Le, Var = 0.171875 Le^2 (sigma = 0.4146 Le).
constexpr double kFurnaceA = 0.5;
const double kFurnaceMean = 1.0 / (1.0 - kFurnaceA);
const double kFurnaceVar = kFurnaceA * kFurnaceA *
                           (std::pow(kFurnaceA, 3) * (1 + kFurnaceA) - std::pow(kFurnaceA, 6)) /
                           ((1 - kFurnaceA) * (1 - kFurnaceA));

void check_furnace(const ExrImage& im, int spp, const std::string& what) {
  const auto& L = channel(im, "L");
  const double n = double(L.size());
  double sum = 0, sum2 = 0, worst = 0;
  for (float v : L) {
    sum += v;
    sum2 += double(v) * v;
    worst = std::max(worst, std::abs(v - kFurnaceMean));
  }
  double mean = sum / n, var_pix = (sum2 - n * mean * mean) / (n - 1);
  double sigma_pix = std::sqrt(kFurnaceVar / spp);
  MESSAGE(what << ": mean L " << mean << " (expected " << kFurnaceMean << "), pixel sd " << std::sqrt(var_pix)
               << " (theory " << sigma_pix << "), worst |err| " << worst);
  // The mean of n * spp independent samples: 5 sigma.
  CHECK(std::abs(mean - kFurnaceMean) < 5 * std::sqrt(kFurnaceVar / (n * spp)));
  // Every pixel: a mean of spp samples; 6 sigma over a few hundred pixels.
  CHECK(worst < 6 * sigma_pix);
  // The pixel variance matches the estimator's: (n-1) s^2 / sigma^2 is about
  // chi-square with n-1 dof (sd sqrt(2/(n-1)) relative; kurtosis of the
  // geometric tail widens it): within 35% for n = 1024.
  CHECK(var_pix / (sigma_pix * sigma_pix) == doctest::Approx(1.0).epsilon(0.35));
}

// ------------------------------------------------- point light and plane ---

struct PlaneSetup {
  double h = 2.0;                    // camera height above z = 0
  double fov_deg = 60.0;
  int res = 32;
  glm::dvec3 light{0.35, -0.25, 1.2};
  double I = 10.0, Kd = 0.5;
  glm::dvec3 offset{0.0};            // everything translated by this
};

std::string plane_scene(const PlaneSetup& p, int spp) {
  std::ostringstream s;
  s.precision(17);
  glm::dvec3 o = p.offset;
  s << "LookAt " << o.x << " " << o.y << " " << o.z + p.h << "  " << o.x << " " << o.y << " " << o.z
    << "  0 1 0\nCamera \"perspective\" \"float fov\" [" << p.fov_deg << "]\n"
    << "Film \"image\" \"integer xresolution\" [" << p.res << "] \"integer yresolution\" [" << p.res << "]\n"
    << "Sampler \"stratified\" \"integer xsamples\" [" << spp << "] \"integer ysamples\" [" << spp << "]\n"
    << "SurfaceIntegrator \"directlighting\" \"integer maxdepth\" [1]\n"
    << "WorldBegin\nTranslate " << o.x << " " << o.y << " " << o.z << "\n"
    << "LightSource \"point\" \"point from\" [" << p.light.x << " " << p.light.y << " " << p.light.z
    << "] \"spectrum I\" [300 " << p.I << " 1100 " << p.I << "]\n"
    << "Material \"matte\" \"spectrum Kd\" [300 " << p.Kd << " 1100 " << p.Kd << "]\n"
    << "Shape \"trianglemesh\" \"point P\" [-20 -20 0  20 -20 0  20 20 0  -20 20 0] \"integer indices\" [0 1 2 0 2 3]\n"
    << "WorldEnd\n";
  return s.str();
}

// Radiance at plane point (x, y): (Kd / pi) I cos(theta) / d^2, cos = z_l / d.
double plane_radiance(const PlaneSetup& p, double x, double y) {
  glm::dvec3 d = p.light - glm::dvec3(x, y, 0);
  double d2 = glm::dot(d, d);
  return p.Kd / kPi * p.I * (p.light.z / std::sqrt(d2)) / d2;
}

// Raster (px, py) to the plane point it sees. pbrt's LookAt from (0,0,h) to
// the origin with up +y: camera x = world -x, camera y = world +y; raster y
// runs down. Screen window [-1,1]^2 times tan(fov/2) (square image).
glm::dvec2 raster_to_plane(const PlaneSetup& p, double px, double py) {
  double t = std::tan(p.fov_deg * kPi / 360.0);
  double sx = 2.0 * px / p.res - 1.0, sy = 1.0 - 2.0 * py / p.res;
  return {-p.h * t * sx, p.h * t * sy};
}

// The pixel's expected value (box filter: the mean over the pixel's area) and
// the within-pixel standard deviation, by a 32x32 midpoint rule.
void plane_pixel(const PlaneSetup& p, int i, int j, double& mean, double& sd) {
  const int m = 32;
  double s = 0, s2 = 0;
  for (int b = 0; b < m; ++b)
    for (int a = 0; a < m; ++a) {
      glm::dvec2 q = raster_to_plane(p, i + (a + 0.5) / m, j + (b + 0.5) / m);
      double v = plane_radiance(p, q.x, q.y);
      s += v;
      s2 += v * v;
    }
  mean = s / (m * m);
  sd = std::sqrt(std::max(0.0, s2 / (m * m) - mean * mean));
}

// ---------------------------------------------------- stratification -------

// Slanted emissive stripes (Le = 1) on a black background, seen straight on:
// in raster space stripe k covers c_k + s y <= x < c_k + w + s y.
constexpr int kStripeRes = 64, kStripes = 6;
constexpr double kStripeSlope = 0.36, kStripeWidth = 4.7, kStripeGap = 10.3, kStripeStart = 3.1;

bool in_stripes(double x, double y) {
  for (int k = 0; k < kStripes; ++k) {
    double c = kStripeStart + k * kStripeGap + kStripeSlope * y;
    if (x >= c && x < c + kStripeWidth) return true;
  }
  return false;
}

std::string stripes_scene(const std::string& sampler) {
  // Camera at the origin looking down +z with fov 90: raster (x, y) sees the
  // plane z = 1 at (2x/W - 1, 1 - 2y/H) (camera x = world x for this LookAt).
  auto world = [](double x, double y) {
    return num(2.0 * x / kStripeRes - 1.0) + " " + num(1.0 - 2.0 * y / kStripeRes) + " 1  ";
  };
  std::ostringstream s;
  s << "LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [90]\n"
    << "Film \"image\" \"integer xresolution\" [" << kStripeRes << "] \"integer yresolution\" [" << kStripeRes << "]\n"
    << "Sampler " << sampler << "\nSurfaceIntegrator \"path\" \"integer maxdepth\" [1]\nWorldBegin\n"
    << "Material \"matte\" \"spectrum Kd\" [300 0 1100 0]\n"
    << "AreaLightSource \"diffuse\" \"spectrum L\" [300 1 1100 1] \"bool twosided\" \"true\"\n";
  for (int k = 0; k < kStripes; ++k) {
    double c = kStripeStart + k * kStripeGap, y0 = -2, y1 = kStripeRes + 2;
    s << "Shape \"trianglemesh\" \"integer indices\" [0 1 2 0 2 3] \"point P\" [" << world(c + kStripeSlope * y0, y0)
      << world(c + kStripeWidth + kStripeSlope * y0, y0) << world(c + kStripeWidth + kStripeSlope * y1, y1)
      << world(c + kStripeSlope * y1, y1) << "]\n";
  }
  s << "WorldEnd\n";
  return s.str();
}

std::uint32_t reverse_bits(std::uint32_t n) {
  std::uint32_t r = 0;
  for (int i = 0; i < 32; ++i) r |= ((n >> i) & 1u) << (31 - i);
  return r;
}
std::uint32_t sobol2(std::uint32_t n) {
  std::uint32_t r = 0;
  for (std::uint32_t v = 1u << 31; n != 0; n >>= 1, v ^= v >> 1)
    if (n & 1u) r ^= v;
  return r;
}
double radical_inverse3(std::uint32_t n) {
  double inv = 1.0 / 3, f = inv, r = 0;
  for (; n > 0; n /= 3, f *= inv) r += double(n % 3) * f;
  return r;
}

enum class Pattern { Random, Stratified, ZeroTwo, Halton };

// Expected variance, summed over the image, of the stripes render with N
// samples per pixel drawn from `pat` (randomised per pixel as the kernels do:
// jitter; XOR scrambles of the (0,2)-sequence; a Cranley-Patterson rotation
// of Halton 2,3), by simulation: `trials` independent pixel estimates each.
double simulated_variance(Pattern pat, int n, int trials) {
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int nx = int(std::lround(std::sqrt(double(n))));
  double total = 0;
  for (int j = 0; j < kStripeRes; ++j)
    for (int i = 0; i < kStripeRes; ++i) {
      // Skip pixels the stripes' edges do not cross (zero variance).
      bool a = in_stripes(i, j), mixed = false;
      for (int q = 0; q <= 8 && !mixed; ++q)
        for (int r = 0; r <= 8 && !mixed; ++r) mixed = in_stripes(i + q / 8.0 * 0.999999, j + r / 8.0 * 0.999999) != a;
      if (!mixed) continue;
      double s = 0, s2 = 0;
      for (int t = 0; t < trials; ++t) {
        std::uint32_t sx = std::uint32_t(rng()), sy = std::uint32_t(rng());
        double rx = U(rng), ry = U(rng);
        int hits = 0;
        for (int k = 0; k < n; ++k) {
          double x = 0, y = 0;
          switch (pat) {
            case Pattern::Random: x = U(rng), y = U(rng); break;
            case Pattern::Stratified: x = (k % nx + U(rng)) / nx, y = (k / nx + U(rng)) / nx; break;
            case Pattern::ZeroTwo:
              x = double((reverse_bits(std::uint32_t(k)) ^ sx) >> 8) / 16777216.0;
              y = double((sobol2(std::uint32_t(k)) ^ sy) >> 8) / 16777216.0;
              break;
            case Pattern::Halton:
              x = double(reverse_bits(std::uint32_t(k)) >> 8) / 16777216.0 + rx;
              y = radical_inverse3(std::uint32_t(k)) + ry;
              x -= std::floor(x);
              y -= std::floor(y);
              break;
          }
          hits += in_stripes(i + x, j + y);
        }
        double e = double(hits) / n;
        s += e;
        s2 += e * e;
      }
      double m = s / trials;
      total += (s2 - trials * m * m) / (trials - 1);
    }
  return total;
}

// Sum over pixels of (I1 - I2)^2 / 2 for two renders with different seeds:
// an unbiased estimate of the summed per-pixel variance.
double measured_variance(const std::string& sampler, const std::string& name) {
  std::string scene = stripes_scene(sampler);
  auto a = render(name + "_s1", scene, "--seed 1"), b = render(name + "_s2", scene, "--seed 2");
  const auto &la = channel(a, "L"), &lb = channel(b, "L");
  double v = 0;
  for (size_t i = 0; i < la.size(); ++i) v += 0.5 * double(la[i] - lb[i]) * double(la[i] - lb[i]);
  return v;
}

// ---------------------------------------------------------- Cornell box ----

std::string cornell_scene(int res, const std::string& sampler) {
  std::string s = read_text(fs::path(TOF_SOURCE_DIR) / "scenes/cornellbox/cornellbox.pbrt");
  auto replace = [&](const std::string& from, const std::string& to) {
    size_t p = s.find(from);
    REQUIRE_MESSAGE(p != std::string::npos, "cornellbox.pbrt lacks ", from);
    s.replace(p, from.size(), to);
  };
  replace("\"integer xresolution\" [256] \"integer yresolution\" [256]",
          "\"integer xresolution\" [" + std::to_string(res) + "] \"integer yresolution\" [" + std::to_string(res) + "]");
  replace("Sampler \"lowdiscrepancy\" \"integer pixelsamples\" [64]", "Sampler " + sampler);
  return s;
}

}  // namespace

TEST_CASE("white furnace: L = Le / (1 - a) in every pixel") {
  const int spp = 64, res = 32;
  check_furnace(render("furnace_twosided", furnace(1.0, true, res, spp)), spp, "two-sided, r = 1");
  check_furnace(render("furnace_reversed", furnace(1.0, false, res, spp)), spp, "ReverseOrientation, r = 1");
}

TEST_CASE("white furnace at radius 1e-3 and 1e4: no self-intersection, no leaks") {
  const int spp = 64, res = 32;
  check_furnace(render("furnace_small", furnace(1e-3, true, res, spp)), spp, "r = 1e-3");
  check_furnace(render("furnace_large", furnace(1e4, true, res, spp)), spp, "r = 1e4");
}

TEST_CASE("point light over a Lambertian plane: L = (Kd/pi) I cos / d^2 per pixel") {
  PlaneSetup p;
  const int strata = 4, spp = strata * strata;
  // Each pixel averages spp jittered samples of a smooth function: its error
  // is at most the within-pixel sd / sqrt(spp) (stratification only lowers
  // it); 5 of those, plus float rounding (1e-4 relative).
  auto check = [&](const ExrImage& im, const std::string& what) {
    const auto& L = channel(im, "L");
    REQUIRE(im.width == p.res);
    int bad = 0;
    double worst = 0;
    for (int j = 0; j < p.res; ++j)
      for (int i = 0; i < p.res; ++i) {
        double mean, sd;
        plane_pixel(p, i, j, mean, sd);
        double got = L[size_t(j) * p.res + i], tol = 5 * sd / std::sqrt(double(spp)) + 1e-4 * mean;
        worst = std::max(worst, std::abs(got - mean) / mean);
        if (std::abs(got - mean) > tol) {
          if (++bad <= 5) MESSAGE(what << ": pixel (" << i << ", " << j << ") L = " << got << ", expected " << mean << " +- " << tol);
        }
      }
    MESSAGE(what << ": worst relative error " << worst);
    CHECK(bad == 0);
  };
  check(render("plane", plane_scene(p, strata)), "plane at the origin");
  p.offset = glm::dvec3(1e4, 1e4, 1e4);
  // Float32 positions at 1e4 m have ulp ~1e-3 m: the hit point moves by up
  // to ~1e-3 m at d ~ 1.2 m, a relative change of ~3e-3 in cos/d^2.
  PlaneSetup q = p;
  auto im = render("plane_far", plane_scene(p, strata));
  const auto& L = channel(im, "L");
  int bad = 0;
  for (int j = 0; j < q.res; ++j)
    for (int i = 0; i < q.res; ++i) {
      double mean, sd;
      plane_pixel(q, i, j, mean, sd);
      double got = L[size_t(j) * q.res + i];
      if (std::abs(got - mean) > 5 * sd / std::sqrt(double(spp)) + 5e-3 * mean) {
        if (++bad <= 5) MESSAGE("translated by 1e4: pixel (" << i << ", " << j << ") L = " << got << ", expected " << mean);
      }
    }
  CHECK(bad == 0);
}

TEST_CASE("samplers: stratified, (0,2) and Halton beat random on a sub-pixel edge") {
  // Only pixels crossed by a stripe edge vary. Random sampling: Var = p(1-p)/N
  // per pixel (p: covered fraction). Stratified jitter on 4x4 strata: only the
  // ~4-7 strata an edge crosses vary, Var = sum q_k (1 - q_k) / N^2, i.e.
  // O(N^-1.5). The (0,2)-sequence is 4x4-stratified too; Halton (2,3) is
  // nearly so. The expected ratios come from simulating the same patterns
  // over the same stripes; the measured ratio (two renders with different
  // seeds) has ~1000 varying pixels, so ~10% noise: accept 0.6x..1.6x.
  const int N = 16;
  const double sim_random = simulated_variance(Pattern::Random, N, 400);
  const double meas_random = measured_variance("\"random\" \"integer pixelsamples\" [16]", "stripes_random");
  MESSAGE("random: summed pixel variance " << meas_random << " (simulated " << sim_random << ")");
  CHECK(meas_random == doctest::Approx(sim_random).epsilon(0.25));
  struct Case {
    Pattern pat;
    const char* sampler;
    const char* name;
    double min_ratio;  // theory's lower bound on the improvement
  } cases[] = {
      {Pattern::Stratified, "\"stratified\" \"integer xsamples\" [4] \"integer ysamples\" [4] \"bool jitter\" \"true\"", "stratified", 2.0},
      {Pattern::ZeroTwo, "\"lowdiscrepancy\" \"integer pixelsamples\" [16]", "lowdiscrepancy", 2.0},
      {Pattern::Halton, "\"halton\" \"integer pixelsamples\" [16]", "halton", 1.5},
  };
  for (const auto& c : cases) {
    double sim = simulated_variance(c.pat, N, 400);
    double meas = measured_variance(c.sampler, std::string("stripes_") + c.name);
    double sim_ratio = sim_random / sim, ratio = meas_random / meas;
    MESSAGE(std::string(c.name) << ": variance ratio random/" << std::string(c.name) << " = " << ratio << " (simulated " << sim_ratio << ")");
    CHECK(sim_ratio > c.min_ratio);
    CHECK(ratio > 0.6 * sim_ratio);
    CHECK(ratio < 1.6 * sim_ratio);
  }
}

TEST_CASE("bit-identical images across work-group and batch sizes, and the GPU's band-major layout") {
  std::string scene = cornell_scene(24, "\"random\" \"integer pixelsamples\" [16]");
  auto a = render("bits_a", scene, "--seed 7 --local-size 16");
  auto b = render("bits_b", scene, "--seed 7 --local-size 64");
  auto c = render("bits_c", scene, "--seed 7 --local-size 64 --batch-paths 1000");
  auto d = render("bits_d", scene, "--seed 7 --batch-paths 4608");
  auto e = render("bits_e", scene, "--seed 8");
  // The band-major path state GPUs use, run here on the CPU: the same
  // arithmetic in the same order, only the addresses differ.
  auto g = render("bits_g", scene, "--seed 7 --layout band --batch-paths 1000");
  for (const ExrImage* o : {&b, &c, &d, &g}) {
    REQUIRE(o->channels.size() == a.channels.size());
    for (size_t k = 0; k < a.channels.size(); ++k) {
      size_t diff = 0;
      for (size_t i = 0; i < a.channels[k].data.size(); ++i)
        diff += std::memcmp(&a.channels[k].data[i], &o->channels[k].data[i], sizeof(float)) != 0;
      CHECK_MESSAGE(diff == 0, "channel ", a.channels[k].name, ": ", diff, " pixels differ");
    }
  }
  // A different seed does change the image.
  CHECK(channel(a, "L") != channel(e, "L"));
  // The files too, byte for byte, rendered from one scene file (the EXR
  // header records the scene file's name).
  std::string log;
  REQUIRE(run_tof("--quiet --seed 7 --local-size 64 --outfile \"" + (temp_dir() / "bits_b.exr").string() + "\" \"" +
                      (temp_dir() / "bits_a.pbrt").string() + "\"",
                  &log) == 0);
  std::ifstream fa(temp_dir() / "bits_a.exr", std::ios::binary), fb(temp_dir() / "bits_b.exr", std::ios::binary);
  std::string ba((std::istreambuf_iterator<char>(fa)), {}), bb((std::istreambuf_iterator<char>(fb)), {});
  CHECK(ba == bb);
}

TEST_CASE("every shipped scene and the v3 test scenes run") {
  std::vector<fs::path> scenes;
  for (const auto& dir : fs::directory_iterator(fs::path(TOF_SOURCE_DIR) / "scenes"))
    if (dir.is_directory())
      for (const auto& f : fs::directory_iterator(dir.path()))
        if (f.path().extension() == ".pbrt") scenes.push_back(f.path());
  CHECK(scenes.size() >= 2);
  for (const auto& sp : scenes) {
    std::string log;
    {
      std::ifstream in(sp);
      std::string text((std::istreambuf_iterator<char>(in)), {});
      if (text.find("<var>") != std::string::npos) continue;  // a batch template (test_autogenerate.py)
    }
    int rc = run_tof("--check \"" + sp.string() + "\"", &log);
    CHECK_MESSAGE(rc == 0, sp.string(), ":\n", log);
    // The output format is the film's filename extension: keep it.
    std::smatch m;
    std::string ext = std::regex_search(log, m, std::regex("film -> [^\n]*(\\.[A-Za-z0-9]+)\n")) ? m[1].str() : ".txt";
    fs::path out = temp_dir() / ("shipped_" + sp.stem().string() + ext);
    rc = run_tof("--quiet --spp 1 --outfile \"" + out.string() + "\" \"" + sp.string() + "\"", &log);
    CHECK_MESSAGE(rc == 0, sp.string(), ":\n", log);
    CHECK(fs::exists(out));
  }
  std::vector<fs::path> v3;
  for (const auto& f : fs::directory_iterator(fs::path(TOF_TEST_DATA) / "scenes_v3"))
    if (f.path().extension() == ".pbrt") v3.push_back(f.path());
  std::sort(v3.begin(), v3.end());
  CHECK(v3.size() >= 4);
  for (const auto& sp : v3) {
    std::string log;
    int rc = run_tof("--check \"" + sp.string() + "\"", &log);
    CHECK_MESSAGE(rc == 0, sp.string(), ":\n", log);
    CHECK_MESSAGE(log.find("pbrt-v3 syntax") != std::string::npos, log);
    fs::path out = temp_dir() / ("v3_" + sp.stem().string() + ".exr");
    rc = run_tof("--quiet --spp 1 --outfile \"" + out.string() + "\" \"" + sp.string() + "\"", &log);
    CHECK_MESSAGE(rc == 0, sp.string(), ":\n", log);
  }
}

TEST_CASE("Cornell box: RMSE against a reference falls as 1/sqrt(spp)") {
  // With the random sampler each pixel is a mean of N i.i.d. samples, so
  // E[(I_N - I_ref)^2] = sigma^2 / N + sigma^2 / R (independent reference of
  // R = 1024 spp), and RMSE(4N) / RMSE(N) = sqrt((1/(4N) + 1/R) / (1/N + 1/R))
  // (0.511 for N = 16). The tolerance is 4 standard
  // errors of the measured ratio, from the spread of the squared pixel errors
  // (delta method: rel. sd(RMSE) = rel. sd(MSE) / 2).
  const int res = 32, R = 1024;
  // The reference is cached across runs in a fixed folder, keyed by the
  // scene text and invalidated when the binary changes.
  std::string ref_scene = cornell_scene(res, "\"random\" \"integer pixelsamples\" [" + std::to_string(R) + "]");
  fs::path cache = fs::temp_directory_path() / "tof_render_image_test_cache";
  fs::create_directories(cache);
  // Keyed by the binary's path too: worktrees built side by side share /tmp.
  fs::path ref = cache / ("cornell_ref_" + std::to_string(std::hash<std::string>{}(ref_scene + TOF_BINARY)) + ".exr");
  std::error_code ec;
  if (!fs::exists(ref) || fs::last_write_time(ref, ec) < fs::last_write_time(TOF_BINARY, ec)) {
    fs::path sp = cache / (ref.stem().string() + ".pbrt");
    write_text(sp, ref_scene);
    std::string log;
    REQUIRE_MESSAGE(run_tof("--quiet --seed 1000 --outfile \"" + ref.string() + "\" \"" + sp.string() + "\"", &log) == 0, log);
  }
  const auto reference = channel(read_exr(ref.string()), "L");
  double ref_mean = 0;
  for (float v : reference) ref_mean += v;
  ref_mean /= double(reference.size());
  CHECK(ref_mean > 0.05);

  // Squared pixel errors are heavy-tailed (light samples close to the
  // emitter on the ceiling), so each MSE pools K independent renders.
  const int K = 6;
  auto mse = [&](int spp, double& rel_sd) {
    double s = 0, s2 = 0, n = 0;
    for (int k = 0; k < K; ++k) {
      auto im = render("cornell_" + std::to_string(spp) + "_" + std::to_string(k),
                       cornell_scene(res, "\"random\" \"integer pixelsamples\" [" + std::to_string(spp) + "]"),
                       "--seed " + std::to_string(100 * spp + k));
      const auto& L = channel(im, "L");
      for (size_t i = 0; i < L.size(); ++i) {
        double e2 = double(L[i] - reference[i]) * double(L[i] - reference[i]);
        s += e2;
        s2 += e2 * e2;
        n += 1;
      }
    }
    double m = s / n;
    rel_sd = std::sqrt((s2 / n - m * m) / n) / m;
    return m;
  };
  const int N = 16;
  double rs1, rs4;
  double m1 = mse(N, rs1), m4 = mse(4 * N, rs4);
  double ratio = std::sqrt(m4 / m1);
  double expect = std::sqrt((1.0 / (4 * N) + 1.0 / R) / (1.0 / N + 1.0 / R));
  double sd = ratio * 0.5 * std::sqrt(rs1 * rs1 + rs4 * rs4);
  MESSAGE("RMSE(" << N << ") = " << std::sqrt(m1) << ", RMSE(" << 4 * N << ") = " << std::sqrt(m4) << ", ratio "
                  << ratio << " (expected " << expect << " +- " << sd << ")");
  CHECK(std::abs(ratio - expect) < 4 * sd);
  CHECK(sd < 0.1);  // the check means something: 1/N (0.25) or no convergence (1) fail it
}

// ------------------------------------------------ maxdepth per syntax -------

// The furnace with maxdepth 1 has no Russian roulette (it starts at vertex 3)
// and exact light sampling (see the furnace above), so L is deterministic:
// Le (1 + a + ... + a^V) with V the number of light-sampling vertices.
// pbrt-v2's PathIntegrator samples the light at bounces 0..maxdepth (V = 2),
// pbrt-v3's at bounces 0..maxdepth-1 (V = 1), tofpath at maxdepth vertices.
TEST_CASE("maxdepth means what each syntax's integrator means: v2 path maxdepth+1 vertices, v3 path and tofpath maxdepth") {
  auto scene_with = [](const std::string& integrator) {
    std::string s = furnace(1.0, true, 8, 4);
    auto at = s.find("SurfaceIntegrator \"path\" \"integer maxdepth\" [100]");
    REQUIRE(at != std::string::npos);
    return s.replace(at, std::string("SurfaceIntegrator \"path\" \"integer maxdepth\" [100]").size(), integrator);
  };
  const double a = kFurnaceA;
  struct Case {
    const char* integrator;
    double expected;
  } cases[] = {
      {"SurfaceIntegrator \"path\" \"integer maxdepth\" [1]", 1 + a + a * a},
      {"Integrator \"path\" \"integer maxdepth\" [1]", 1 + a},
      {"SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [1]", 1 + a},
  };
  for (const auto& c : cases) {
    auto im = render(std::string("maxdepth_") + std::to_string(&c - cases), scene_with(c.integrator));
    INFO(c.integrator);
    for (float v : channel(im, "L")) CHECK(v == doctest::Approx(c.expected).epsilon(2e-5));
  }
}

// pbrt's directlighting lights the hits of specular chains too; tofdirect
// samples the light at the first hit only. A mirror (Kr 1) at z = 1 in front
// of a camera looking down +z reflects a Lambertian floor at z = -1 (Kd 0.5)
// lit by a point light at (0, 0, -0.5) of intensity I = 2: through the mirror
// the pixel sees L = Kd / pi * I cos / d^2 = 0.5 / pi * 2 / 0.25 at the axis;
// a 0.05 degree field of view keeps cos / d^2 within 2e-5 of the axis value
// (the floor point is at most 3 m * 0.44 mrad = 1.3 mm off the axis).
TEST_CASE("directlighting samples lights along specular chains; tofdirect only at the first hit") {
  auto scene = [](const std::string& integrator) {
    return std::string("LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [0.05]\n"
                       "Film \"image\" \"integer xresolution\" [4] \"integer yresolution\" [4]\n"
                       "Sampler \"random\" \"integer pixelsamples\" [4]\n") +
           integrator +
           "\nWorldBegin\nLightSource \"point\" \"point from\" [0 0 -0.5] \"spectrum I\" [300 2 1100 2]\n"
           "AttributeBegin\nMaterial \"mirror\" \"spectrum Kr\" [300 1 1100 1]\n"
           "Shape \"trianglemesh\" \"integer indices\" [0 1 2 0 2 3] \"point P\" [-5 -5 1  5 -5 1  5 5 1  -5 5 1]\n"
           "AttributeEnd\nMaterial \"matte\" \"spectrum Kd\" [300 0.5 1100 0.5]\n"
           "Shape \"trianglemesh\" \"integer indices\" [0 1 2 0 2 3] \"point P\" [-5 -5 -1  5 -5 -1  5 5 -1  -5 5 -1]\n"
           "WorldEnd\n";
  };
  const double expected = 0.5 / kPi * 2.0 / 0.25;
  auto dl = render("dl_mirror", scene("SurfaceIntegrator \"directlighting\" \"integer maxdepth\" [5]"));
  for (float v : channel(dl, "L")) CHECK(v == doctest::Approx(expected).epsilon(2e-4));
  auto dl1 = render("dl_mirror1", scene("SurfaceIntegrator \"directlighting\" \"integer maxdepth\" [1]"));
  for (float v : channel(dl1, "L")) CHECK(v == 0.0f);  // no specular bounce allowed
  auto td = render("td_mirror", scene("SurfaceIntegrator \"tofdirect\" \"integer maxdepth\" [5]"));
  for (float v : channel(td, "L")) CHECK(v == 0.0f);
}

// pbrt-v3's image film "scale" multiplies R, G, B on output (L stays the
// radiance); "maxsampleluminance" scales every sample brighter than it down
// to it. Inside a closed emitter (Le 1, Kd 0) every sample is the same, so
// with the limit at half the samples' Y every channel halves, and a limit
// above Y changes nothing.
TEST_CASE("image film: pbrt-v3 scale and maxsampleluminance") {
  auto scene = [](const std::string& film_extra) {
    return "LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [60]\n"
           "Film \"image\" \"integer xresolution\" [4] \"integer yresolution\" [4] " + film_extra +
           "\nSampler \"random\" \"integer pixelsamples\" [4]\nIntegrator \"path\" \"integer maxdepth\" [2]\nWorldBegin\n"
           "AttributeBegin\nReverseOrientation\nMaterial \"matte\" \"spectrum Kd\" [300 0 1100 0]\n"
           "AreaLightSource \"diffuse\" \"spectrum L\" [300 1 1100 1]\nShape \"sphere\" \"float radius\" [2]\nAttributeEnd\nWorldEnd\n";
  };
  auto base = render("film_base", scene(""));
  const auto &R = channel(base, "R"), &G = channel(base, "G"), &B = channel(base, "B"), &L = channel(base, "L");
  // pbrt-v2's linear sRGB -> Y row.
  const double Y0 = 0.212671 * R[0] + 0.715160 * G[0] + 0.072169 * B[0];
  REQUIRE(Y0 > 0.1);
  auto scaled = render("film_scale", scene("\"float scale\" [2.5]"));
  auto half = render("film_clamp", scene("\"float maxsampleluminance\" [" + num(0.5 * Y0) + "]"));
  auto loose = render("film_loose", scene("\"float maxsampleluminance\" [" + num(2.0 * Y0) + "]"));
  for (size_t i = 0; i < R.size(); ++i) {
    CHECK(channel(scaled, "R")[i] == doctest::Approx(2.5 * R[i]).epsilon(1e-6));
    CHECK(channel(scaled, "B")[i] == doctest::Approx(2.5 * B[i]).epsilon(1e-6));
    CHECK(channel(scaled, "L")[i] == L[i]);
    for (const char* c : {"R", "G", "B", "L"}) {
      CHECK(channel(half, c)[i] == doctest::Approx(0.5 * channel(base, c)[i]).epsilon(1e-5));
      CHECK(channel(loose, c)[i] == channel(base, c)[i]);
    }
  }
}

// --nbands 256 puts several KiB of private arrays in each work-item; PoCL's
// own choice of work-group size (up to 4096 items on one thread's 8 MiB
// stack) crashed on the Cornell box with it (as --local-size 4096 still
// does). The renderer bounds each stage's group by its private memory, so
// the largest band count renders; its band-mean radiance differs from 16
// bands' only by the spectral discretization (bench/bands_bench.py: well
// under 1 % at 16 bands), so the image means agree to 1 %.
TEST_CASE("the largest --nbands renders: work-groups are sized by private memory") {
  std::string scene = cornell_scene(24, "\"random\" \"integer pixelsamples\" [16]");
  auto a = render("bands16", scene, "--seed 5");
  auto b = render("bands256", scene, "--seed 5 --nbands 256");
  double sa = 0, sb = 0;
  for (float v : channel(a, "L")) sa += v;
  for (float v : channel(b, "L")) sb += v;
  MESSAGE("Cornell mean L: 16 bands " << sa << ", 256 bands " << sb);
  CHECK(sb == doctest::Approx(sa).epsilon(0.01));
}

TEST_CASE("an explicit --local-size too large for a CPU thread's stack is refused, not a crash") {
  fs::path sp = temp_dir() / "ls_refuse.pbrt", out = temp_dir() / "ls_refuse.exr";
  write_text(sp, cornell_scene(24, "\"random\" \"integer pixelsamples\" [16]"));
  std::string log;
  int rc = run_tof("--quiet --nbands 256 --local-size 4096 --outfile \"" + out.string() + "\" \"" + sp.string() + "\"", &log);
  INFO(log);
  CHECK(rc == 2);  // bad input, like other option errors
  CHECK(log.find("toftracer: error: --local-size 4096: about") != std::string::npos);
  CHECK(!fs::exists(out));
}
