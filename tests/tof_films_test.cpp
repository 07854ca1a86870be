// CLI-level tests of the time-of-flight films against the original tool and
// against references derived here: the reference corner scene (first bin and
// the direct / multipath sums of the original tool's corner.txt), convergence
// of the corner's direct + one-bounce histogram to a numerical quadrature as
// the sample count grows, and the film invariants that tie the outputs
// together (histogram bins sum to the image film's L; the signal film is the
// correlation of the raw records; binsize 0, range and minimumL; error exits).
//
// Every case writes its scene into a fresh temporary folder and runs
// TOF_BINARY. Tolerances are derived from the sample counts in comments: the
// per-sample standard deviations quoted were measured with this renderer
// (sample standard deviation over seeds), and bounds are 4-5 sigma.
#include "film/exr_writer.h"

#include <doctest/doctest.h>

#include "cli_support.h"
#include "scene_texts.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <iterator>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using namespace tof_test;

constexpr double kPi = 3.14159265358979323846;

std::vector<std::vector<double>> read_rows(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::vector<double>> rows;
  std::string line;
  while (std::getline(f, line)) {
    std::istringstream ls(line);
    rows.emplace_back();
    double v;
    while (ls >> v) rows.back().push_back(v);
  }
  return rows;
}

// --- the corner scene --------------------------------------------------------

const fs::path kRef = fs::path(TOF_SHARED_DIR) / "reference" / "corner";

bool have_reference() {
  if (fs::exists(kRef / "corner.pbrt") && fs::exists(kRef / "geometry" / "room_geometry.pbrt"))
    return true;
  MESSAGE("skipped: " << kRef.string() << " is missing");
  return false;
}

// The point light's mean spectral intensity over [400, 1000] nm:
// (area of the I spectrum = 8 nm) x 20 / 600 nm.
constexpr double kImean = 8.0 * 20.0 / 600.0;


// pbrt-v2's perspective camera for LookAt (2 2 2) -> (0 0.5 1), up z, fov
// 60 on a square 100x100 film: raster (px, py) -> world direction.
V3 corner_ray_dir(double px, double py) {
  const V3 eye{2, 2, 2}, look{0, 0.5, 1}, up{0, 0, 1};
  V3 dir = unit(look - eye);
  V3 left = unit(cross(unit(up), dir));
  V3 new_up = cross(dir, left);
  double t = std::tan(30.0 * kPi / 180.0);
  double u = -1.0 + 2.0 * px / 100.0, v = 1.0 - 2.0 * py / 100.0;
  return unit((u * t) * left + (v * t) * new_up + dir);
}

// Radiance binned by path length for one pixel of the corner with a
// Lambertian Kd = 1 and the point light at the eye: the direct term
// (Kd/pi) I cos / d^2 at camera->x1->light length 2 d, and the one-bounce
// term (Kd/pi)^2 I cos2 / |x2 - L|^2 * cos1 cos2' / |x1 - x2|^2 integrated
// over the two other walls (midpoint rule, m x m cells per 6 m wall), at
// length d1 + |x1 - x2| + |x2 - L|. In the positive octant every wall point
// sees every point of the other walls and the light, so there is no
// visibility term. Averaged over the pixel with q x q midpoints.
struct CornerQuadrature {
  double binsize;
  std::vector<double> direct, bounce;  // per bin
  double sum(const std::vector<double>& h, double lo, double hi) const {
    double s = 0;
    for (size_t i = 0; i < h.size(); ++i)
      if (double(i) * binsize >= lo - 0.5 * binsize && double(i) * binsize < hi - 0.5 * binsize) s += h[i];
    return s;
  }
};

CornerQuadrature corner_quadrature(int px, int py, double binsize, double range, int q, int m) {
  CornerQuadrature r{binsize, std::vector<double>(size_t(range / binsize) + 1, 0.0), {}};
  r.bounce = r.direct;
  const V3 eye{2, 2, 2};
  const V3 normals[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};  // walls x=0, y=0, z=0
  auto add = [&](std::vector<double>& h, double length, double v) {
    size_t b = size_t(std::floor(length / binsize));
    if (b < h.size()) h[b] += v;
  };
  const double w_pix = 1.0 / (q * q), cell = 6.0 / m, dA = cell * cell;
  for (int a = 0; a < q; ++a)
    for (int b = 0; b < q; ++b) {
      V3 d = corner_ray_dir(px + (a + 0.5) / q, py + (b + 0.5) / q);
      // Nearest wall: t such that one coordinate of eye + t d is 0, the other two in [0, 6].
      double best = 1e30;
      int wall = -1;
      for (int k = 0; k < 3; ++k) {
        double dk = k == 0 ? d.x : k == 1 ? d.y : d.z;
        if (dk >= 0) continue;
        double t = -2.0 / dk;
        V3 p = eye + t * d;
        bool inside = p.x > -1e-9 && p.y > -1e-9 && p.z > -1e-9 && p.x < 6 && p.y < 6 && p.z < 6;
        if (inside && t < best) best = t, wall = k;
      }
      REQUIRE(wall >= 0);
      V3 x1 = eye + best * d, n1 = normals[wall];
      double d1 = best;
      double cos1 = dot(n1, eye - x1) / d1;
      add(r.direct, 2 * d1, w_pix * (1 / kPi) * kImean * cos1 / (d1 * d1));
      for (int k = 0; k < 3; ++k) {
        if (k == wall) continue;
        V3 n2 = normals[k];
        for (int i = 0; i < m; ++i)
          for (int j = 0; j < m; ++j) {
            double s = (i + 0.5) * cell, t = (j + 0.5) * cell;
            V3 x2 = k == 0 ? V3{0, s, t} : k == 1 ? V3{s, 0, t} : V3{s, t, 0};
            V3 e = x2 - x1;
            double r12 = len(e);
            V3 l = eye - x2;
            double r2l = len(l);
            double c1 = dot(n1, e) / r12, c2 = -dot(n2, e) / r12, c2l = dot(n2, l) / r2l;
            if (c1 <= 0 || c2 <= 0 || c2l <= 0) continue;
            double v = (1 / kPi) * (1 / kPi) * kImean * c2l / (r2l * r2l) * c1 * c2 / (r12 * r12) * dA;
            add(r.bounce, d1 + r12 + r2l, w_pix * v);
          }
      }
    }
  return r;
}

}  // namespace

// --- 1. compatibility with the original tool ---------------------------------

TEST_CASE("corner.pbrt at its 8192 samples matches the original tool's corner.txt") {
  if (!have_reference()) return;
  TempDir dir("corner");
  fs::copy(kRef / "corner.pbrt", dir.path / "corner.pbrt");
  fs::copy(kRef / "geometry", dir.path / "geometry", fs::copy_options::recursive);
  auto r = run_tof("--quiet --outfile " + dir.file("corner.txt") + " " + dir.file("corner.pbrt"));
  INFO(r.out);
  REQUIRE(r.code == 0);
  auto h = read_histogram(dir.file("corner.txt"));
  REQUIRE(h.size() == 1);
  CHECK(h[0].x == 50);
  CHECK(h[0].y == 50);
  CHECK(h[0].pairs.size() == 1500);  // range 15 / binsize 0.01, minimumL 0 keeps every bin
  double first = -1;
  for (auto& [d, v] : h[0].pairs)
    if (v > 0) {
      first = d;
      break;
    }
  CHECK(first == doctest::Approx(5.38).epsilon(1e-9));
  // Per-sample standard deviations (measured over 16 seeds): 9.0e-5 for the
  // direct sum (the pixel's spread of cos/d^2), 0.0171 for the multipath sum.
  // At 8192 samples that is 1.0e-6 (0.012 %) and 1.9e-4 (1.4 %). The
  // original's corner.txt is one 8192-sample run with about the same noise,
  // so the 5 % bound on the multipath sum is 2.5 sigma of the difference of
  // two runs (the mean of 16 seeds here, 0.013671, is 0.7 % above it); the
  // 3 % bound on the direct sum is far outside its noise and catches a wrong
  // cos, 1/d^2, Kd/pi or spectral mean. The default seed makes the run
  // deterministic, so the case is not flaky.
  double direct = h[0].sum(5.30, 5.50, 0.01), multi = h[0].sum(5.50, 15.0, 0.01);
  MESSAGE("corner 8192 spp: direct " << direct << ", multipath " << multi);
  CHECK(direct == doctest::Approx(0.008515).epsilon(0.03));
  CHECK(multi == doctest::Approx(0.01358).epsilon(0.05));
}

TEST_CASE("corner with maxdepth 2 converges to the quadrature of the direct and one-bounce terms as 1/sqrt(N)") {
  // Reference: CornerQuadrature at pixel (50, 50). The direct sum over
  // [5.30, 5.50) in closed form is 0.0085150 (README); the one-bounce term
  // lies in [5.38, 15).
  CornerQuadrature quad = corner_quadrature(50, 50, 0.01, 15.0, 4, 600);
  const double ref_direct = quad.sum(quad.direct, 5.30, 5.50) + quad.sum(quad.bounce, 5.30, 5.50);
  const double ref_bounce = quad.sum(quad.bounce, 5.50, 15.0);
  MESSAGE("quadrature: direct " << quad.sum(quad.direct, 0, 15) << " (closed form 0.0085150), [5.30,5.50) "
                                << ref_direct << ", [5.50,15) " << ref_bounce);
  CHECK(quad.sum(quad.direct, 0, 15) == doctest::Approx(0.0085150).epsilon(2e-4));

  TempDir dir("conv");
  std::string scene = dir.write(
      "c.pbrt", corner_scene("Film \"histogram\" \"float range\" [15] \"float binsize\" [0.01]",
                             "Sampler \"subrange\" \"integer pixelsamples\" [8192] \"integer xcoordinates\" [50] "
                             "\"integer ycoordinates\" [50]",
                             "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [2]"));
  // K independent seeds at N and at 16 N samples.
  const int K = 8, N = 8192;
  auto estimate = [&](int spp, int seed) {
    auto r = run_tof("--quiet --spp " + std::to_string(spp) + " --seed " + std::to_string(seed) +
                     " --outfile " + dir.file("o.txt") + " " + scene);
    INFO(r.out);
    REQUIRE(r.code == 0);
    auto h = read_histogram(dir.file("o.txt"));
    REQUIRE(h.size() == 1);
    return std::pair<double, double>{h[0].sum(5.30, 5.50, 0.01), h[0].sum(5.50, 15.0, 0.01)};
  };
  double e2_lo = 0, e2_hi = 0, mean_hi = 0, var_lo = 0;
  std::vector<double> lo(K);
  for (int k = 0; k < K; ++k) {
    auto a = estimate(N, 100 + k), b = estimate(16 * N, 200 + k);
    lo[k] = a.second;
    e2_lo += (a.second - ref_bounce) * (a.second - ref_bounce) / K;
    e2_hi += (b.second - ref_bounce) * (b.second - ref_bounce) / K;
    mean_hi += b.second / K;
    // The direct sum is a smooth function of the pixel position only:
    // per-sample sd 9e-5, so at N = 8192 it is within 5 sigma = 5e-6 (0.06 %),
    // at 16 N within 1.3e-6 (0.015 %).
    CHECK(a.first == doctest::Approx(ref_direct).epsilon(6e-4));
    CHECK(b.first == doctest::Approx(ref_direct).epsilon(1.5e-4));
  }
  double mean_lo = 0;
  for (double v : lo) mean_lo += v / K;
  for (double v : lo) var_lo += (v - mean_lo) * (v - mean_lo) / (K - 1);
  const double sigma1 = std::sqrt(var_lo * N);  // per-sample sd of the one-bounce sum
  const double rms_lo = std::sqrt(e2_lo), rms_hi = std::sqrt(e2_hi);
  MESSAGE("one-bounce: per-sample sd " << sigma1 << "; rms error at N=" << N << ": " << rms_lo
                                       << ", at 16N: " << rms_hi << " (ratio " << rms_lo / rms_hi
                                       << ", 1/sqrt(N) predicts 4); mean at 16N " << mean_hi << " vs "
                                       << ref_bounce);
  // Unbiased: the mean of K runs at 16 N is within 4.5 sigma/sqrt(16 N K) of
  // the quadrature (the quadrature's own error, 1 cm cells, is ~1e-5 relative).
  CHECK(std::fabs(mean_hi - ref_bounce) < 4.5 * sigma1 / std::sqrt(16.0 * N * K) + 1e-5 * ref_bounce);
  // Each run's error is sigma/sqrt(N): the rms over K runs at N and at 16 N
  // is within the chi-square bounds of sigma/sqrt(N) (K = 8: rms/sigma_N in
  // [0.35, 1.9] at 99.9 %).
  CHECK(rms_lo < 1.9 * sigma1 / std::sqrt(double(N)));
  CHECK(rms_hi < 1.9 * sigma1 / std::sqrt(16.0 * N));
  // ... and falls as 1/sqrt(N): the ratio of two such rms values, F(8, 8)
  // distributed around 4, is above 4 / sqrt(12) = 1.15 at 99.9 %; a biased
  // renderer stalls at ratio 1 once the bias dominates.
  CHECK(rms_lo / rms_hi > 1.15);
}

// --- 2c. energy: histogram bins against the image film -----------------------

TEST_CASE("histogram film: the bins of each pixel sum to the image film's L channel at that pixel") {
  // Same seed, same samples per pixel: the paths of a pixel get the same
  // random numbers whichever film collects them, so sum over bins of the
  // histogram (range 100 m: no corner path of 5 bounces is that long) equals
  // the box-filtered image's L (the sample mean) up to float rounding.
  TempDir dir("energy");
  const int res = 16, spp = 16;
  std::string sub = "Sampler \"subrange\" \"integer pixelsamples\" [" + std::to_string(spp) +
                    "] \"integer xcoordinates\" [0 3 8 12 15] \"integer ycoordinates\" [0 5 8 14 9]";
  std::string hs = dir.write("h.pbrt", corner_scene("Film \"histogram\" \"float range\" [100] \"float binsize\" [0.05]",
                                                    sub, "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]", res));
  std::string is = dir.write("i.pbrt", corner_scene("Film \"image\"", "Sampler \"random\" \"integer pixelsamples\" [" +
                                                    std::to_string(spp) + "]",
                                                    "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]", res));
  auto rh = run_tof("--quiet --seed 7 --outfile " + dir.file("h.txt") + " " + hs);
  auto ri = run_tof("--quiet --seed 7 --outfile " + dir.file("i.exr") + " " + is);
  INFO(rh.out, ri.out);
  REQUIRE(rh.code == 0);
  REQUIRE(ri.code == 0);
  auto h = read_histogram(dir.file("h.txt"));
  tof::ExrImage img = tof::read_exr(dir.file("i.exr"));
  REQUIRE(img.width == res);
  REQUIRE(img.height == res);
  const std::vector<float>* L = nullptr;
  for (auto& c : img.channels)
    if (c.name == "L") L = &c.data;
  REQUIRE(L != nullptr);
  REQUIRE(h.size() == 5);
  for (size_t k = 0; k < h.size(); ++k) {
    // Pixels come out in raster order: (0,0) (3,5) (8,8) (15,9) (12,14).
    double img_l = (*L)[size_t(h[k].y) * res + h[k].x];
    INFO("pixel ", h[k].x, " ", h[k].y);
    CHECK(img_l > 0);
    CHECK(h[k].total() == doctest::Approx(img_l).epsilon(1e-5));
  }
  CHECK(h[3].x == 15);
  CHECK(h[3].y == 9);
}

// --- 2d. the signal film is the correlation of the raw records ---------------

TEST_CASE("signal film: each value is sum L cos(2 pi f d / c + phi) over the raw records, frequency-major") {
  TempDir dir("signal");
  const int res = 8;
  std::string sub =
      "Sampler \"subrange\" \"integer pixelsamples\" [64] \"integer xcoordinates\" [2 5] \"integer ycoordinates\" [3 6]";
  const double freqs[] = {1e7, 3e7}, phases[] = {0, 1.5707963, 3.14159265};
  std::string ss = dir.write("s.pbrt", corner_scene("Film \"signal\" \"float frequencies\" [1e7 3e7] "
                                                    "\"float phases\" [0 1.5707963 3.14159265]",
                                                    sub, "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]", res));
  std::string rs = dir.write("r.pbrt", corner_scene("Film \"histogram\" \"float range\" [1000] \"float binsize\" [0]",
                                                    sub, "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]", res));
  auto a = run_tof("--quiet --seed 3 --outfile " + dir.file("s.txt") + " " + ss);
  auto b = run_tof("--quiet --seed 3 --outfile " + dir.file("r.txt") + " " + rs);
  INFO(a.out, b.out);
  REQUIRE(a.code == 0);
  REQUIRE(b.code == 0);
  auto rows = read_rows(dir.file("s.txt"));
  auto raw = read_histogram(dir.file("r.txt"));
  REQUIRE(rows.size() == size_t(res * res));  // every pixel of the film, raster order
  REQUIRE(raw.size() == 2);
  for (int id = 0; id < res * res; ++id) {
    REQUIRE(rows[id].size() == 6);
    const PixelHist* p = nullptr;
    for (auto& r : raw)
      if (r.y * res + r.x == id) p = &r;
    if (!p) {  // unsampled pixels are written as zeros
      for (double v : rows[id]) CHECK(v == 0);
      continue;
    }
    REQUIRE(p->pairs.size() > 64);  // 64 paths, up to 3 records each
    double scale = 0;
    for (auto& [d, v] : p->pairs) scale += std::fabs(v);
    for (int f = 0; f < 2; ++f)
      for (int ph = 0; ph < 3; ++ph) {
        double s = 0;
        for (auto& [d, v] : p->pairs) s += v * std::cos(2 * kPi * freqs[f] * d / 299792458.0 + phases[ph]);
        // The raw lengths print the float exactly (%.9g), the values to 5e-10
        // relative, so only the film's %.9g rounding and the float phases'
        // parse are left: 1e-6 of the pixel's total radiance.
        INFO("pixel ", p->x, " ", p->y, " f ", freqs[f], " phase ", phases[ph]);
        CHECK(std::fabs(rows[id][size_t(f * 3 + ph)] - s) < 1e-6 * scale);
      }
    // phase 0 and pi are exact negatives
    CHECK(rows[id][0] == doctest::Approx(-rows[id][2]).epsilon(1e-6));
  }
}

// --- 2f. range, binsize 0, minimumL ------------------------------------------

TEST_CASE("histogram film: raw records (binsize 0) bin to the binned film, and minimumL only filters") {
  TempDir dir("raw");
  std::string sub =
      "Sampler \"subrange\" \"integer pixelsamples\" [256] \"integer xcoordinates\" [50 20] \"integer ycoordinates\" [50 70]";
  auto scene = [&](const std::string& name, const std::string& film) {
    return dir.write(name, corner_scene(film, sub));
  };
  std::string binned = scene("b.pbrt", "Film \"histogram\" \"float range\" [12] \"float binsize\" [0.01]");
  std::string raw = scene("r.pbrt", "Film \"histogram\" \"float range\" [12] \"float binsize\" [0]");
  std::string minl = scene("m.pbrt", "Film \"histogram\" \"float range\" [12] \"float binsize\" [0.01] \"float minimumL\" [2e-5]");
  for (auto* s : {&binned, &raw, &minl}) {
    auto r = run_tof("--quiet --seed 11 --outfile " + *s + ".txt " + *s);
    INFO(r.out);
    REQUIRE(r.code == 0);
  }
  auto hb = read_histogram(binned + ".txt"), hr = read_histogram(raw + ".txt"), hm = read_histogram(minl + ".txt");
  REQUIRE(hb.size() == 2);
  REQUIRE(hr.size() == 2);
  REQUIRE(hm.size() == 2);
  const double binsize_f = double(0.01f);  // the kernel bins with the float binsize, in double
  for (int p = 0; p < 2; ++p) {
    INFO("pixel ", hb[p].x, " ", hb[p].y);
    CHECK(hb[p].x == hr[p].x);
    CHECK(hb[p].y == hr[p].y);
    REQUIRE(hb[p].pairs.size() == 1200);
    // Raw records: every length inside (0, range), one record per light
    // sample or emitter hit, so at least one per path that saw the light.
    REQUIRE(hr[p].pairs.size() >= 256);
    std::vector<double> rebinned(1200, 0.0);
    for (auto& [d, v] : hr[p].pairs) {
      CHECK(d > 0);
      CHECK(d < 12);
      CHECK(v > 0);
      rebinned[size_t(std::floor(d / binsize_f))] += v;
    }
    // Binning the raw records by floor(d / binsize) gives the binned film:
    // the same paths, summed in double from the same floats.
    for (int b = 0; b < 1200; ++b) {
      CHECK(hb[p].pairs[b].first == doctest::Approx(b * 0.01).epsilon(1e-12));
      if (std::fabs(hb[p].pairs[b].second - rebinned[b]) > 1e-6 * hb[p].total()) {
        FAIL_CHECK("bin " << b << ": binned " << hb[p].pairs[b].second << " vs raw " << rebinned[b]);
      }
    }
    // minimumL writes exactly the bins with value >= minimumL, unchanged.
    std::vector<std::pair<double, double>> kept;
    for (auto& pr : hb[p].pairs)
      if (pr.second >= 2e-5) kept.push_back(pr);
    CHECK(kept.size() > 5);
    CHECK(kept.size() < 1200);
    CHECK(hm[p].pairs == kept);
  }
}

namespace {
double stated_outside_pct(const std::string& out, const std::string& range) {
  // "toftracer: warning: [at least ]39.2% of the energy came from paths of length >= range (7 m) and was dropped"
  auto at = out.find("% of the energy came from paths of length >= range (" + range + " m)");
  REQUIRE_MESSAGE(at != std::string::npos, "no range warning on stderr");
  auto start = out.rfind(' ', at);
  return std::stod(out.substr(start + 1, at - start - 1));
}
}  // namespace

TEST_CASE("histogram film: energy past the range is dropped, with a warning stating its fraction") {
  // The corner at pixel (50, 50) with range 7 m: the direct return (5.38 m)
  // and part of the multipath stay, the rest is dropped. The same seed with
  // range 100 m renders the same paths (each path's random numbers depend on
  // its sample and depth only), so the in-range bins agree and the dropped
  // fraction is the share of the range-100 histogram at >= 7 m. By default
  // paths end at the range: the same bins, and a warning giving a lower bound;
  // --trace-past-range gives the exact fraction.
  TempDir dir("range");
  std::string sub =
      "Sampler \"subrange\" \"integer pixelsamples\" [1024] \"integer xcoordinates\" [50] \"integer ycoordinates\" [50]";
  std::string s7 = dir.write("r7.pbrt", corner_scene("Film \"histogram\" \"float range\" [7] \"float binsize\" [0.01]", sub));
  std::string s100 = dir.write("r100.pbrt", corner_scene("Film \"histogram\" \"float range\" [100] \"float binsize\" [0.01]", sub));
  auto a = run_tof("--quiet --trace-past-range --outfile " + dir.file("a.txt") + " " + s7);
  auto c = run_tof("--quiet --outfile " + dir.file("c.txt") + " " + s7);
  auto b = run_tof("--quiet --trace-past-range --outfile " + dir.file("b.txt") + " " + s100);
  INFO(a.out, b.out, c.out);
  REQUIRE(a.code == 0);
  REQUIRE(b.code == 0);
  REQUIRE(c.code == 0);
  auto ha = read_histogram(dir.file("a.txt")), hb = read_histogram(dir.file("b.txt")),
       hc = read_histogram(dir.file("c.txt"));
  REQUIRE(ha.size() == 1);
  REQUIRE(hb.size() == 1);
  REQUIRE(hc.size() == 1);
  REQUIRE(ha[0].pairs.size() == 700);
  REQUIRE(hc[0].pairs.size() == 700);
  double kept = hb[0].sum(0, 7, 0.01), all = hb[0].total();
  CHECK(ha[0].total() == doctest::Approx(kept).epsilon(1e-6));
  for (int i = 0; i < 700; ++i) {
    CHECK(ha[0].pairs[i].second == doctest::Approx(hb[0].pairs[i].second).epsilon(1e-6));
    CHECK(hc[0].pairs[i].second == doctest::Approx(hb[0].pairs[i].second).epsilon(1e-6));
  }
  const double expected_pct = 100.0 * (all - kept) / all;
  MESSAGE("dropped past 7 m: " << expected_pct << " % of the energy");
  CHECK(expected_pct > 10);  // the case means something: a good share is dropped
  CHECK(!has(b.out, "warning"));  // nothing past 100 m
  CHECK(!has(a.out, "at least"));
  CHECK(stated_outside_pct(a.out, "7") == doctest::Approx(expected_pct).epsilon(0.01));  // printed with 3 digits
  // Paths ended at 7 m: the connections made at vertices before 7 m that end
  // past it are still counted, the rest of the tail is not traced.
  CHECK(has(c.out, "at least "));
  CHECK(has(c.out, "--trace-past-range"));
  double lower = stated_outside_pct(c.out, "7");
  MESSAGE("lower bound with paths ended at the range: " << lower << " %");
  CHECK(lower > 1.0);
  CHECK(lower < expected_pct * 0.999);
}

// --- 2g. errors ----------------------------------------------------------------

namespace {
bool has_located_error(const std::string& out, const std::string& file) {
  // "<folder>/c.pbrt:<line>:<col>: error: ..."
  return std::regex_search(out, std::regex(std::regex_replace(file, std::regex("\\."), "\\.") +
                                           ":[0-9]+:[0-9]+: error: "));
}
}  // namespace

TEST_CASE("signal film: empty or negative frequencies are scene errors with file:line:col, exit code 2") {
  TempDir dir("sigerr");
  std::string sub = "Sampler \"random\" \"integer pixelsamples\" [1]";
  struct Case {
    const char* film;
    const char* text;
  } cases[] = {{"Film \"signal\" \"float frequencies\" [] \"float phases\" [0]", "frequencies"},
               {"Film \"signal\" \"float phases\" [0]", "frequencies"},
               {"Film \"signal\" \"float frequencies\" [-1e6] \"float phases\" [0]", "frequencies"},
               {"Film \"signal\" \"float frequencies\" [1e6] \"float phases\" []", "phases"}};
  int n = 0;
  for (const auto& c : cases) {
    std::string name = "s" + std::to_string(n++) + ".pbrt";
    std::string path = dir.write(name, corner_scene(c.film, sub, "SurfaceIntegrator \"tofpath\"", 4));
    auto r = run_tof("--quiet --outfile " + dir.file("o.txt") + " " + path);
    INFO(std::string(c.film), "\n", r.out);
    CHECK(r.code == 2);
    CHECK(has(r.out, ": error: "));
    CHECK(has_located_error(r.out, name));
    CHECK(has(r.out, c.text));
    CHECK(!fs::exists(dir.file("o.txt")));
  }
}

TEST_CASE("the progress bar moves before the first tile is done, and the output is the same") {
  TempDir dir("progress");
  // 64 x 64 pixels: eight tiles of 512. The lanes kernel bins in the kernel,
  // a tile a batch, so the first update came at 12 %; the device's first
  // batch is now an eighth of its first tile, 64 pixels: 1 %.
  const std::string path = dir.write(
      "c.pbrt", corner_scene("Film \"histogram\" \"float range\" [20] \"float binsize\" [0.1]",
                             "Sampler \"random\" \"integer pixelsamples\" [4]",
                             "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]", 64));
  auto r = run_tof("--schedule lanes --outfile " + dir.file("a.txt") + " " + path);
  INFO(r.out);
  REQUIRE(r.code == 0);
  std::vector<int> shown;  // the percentages drawn, in order
  const std::regex pct(R"(\] +([0-9]+)% )");
  for (auto it = std::sregex_iterator(r.out.begin(), r.out.end(), pct); it != std::sregex_iterator(); ++it)
    shown.push_back(std::stoi((*it)[1].str()));
  REQUIRE(!shown.empty());
  CHECK(shown.back() == 100);
  CHECK(std::any_of(shown.begin(), shown.end(), [](int v) { return v >= 1 && v < 12; }));
  // The same bytes as a render whose batches are split otherwise (a batch
  // of at most 64 x 4 paths: a pixel run of 64 each).
  auto q = run_tof("--quiet --schedule lanes --batch-paths 256 --outfile " + dir.file("b.txt") + " " + path);
  REQUIRE(q.code == 0);
  CHECK(tof_test::slurp(dir.file("a.txt")) == tof_test::slurp(dir.file("b.txt")));
}

TEST_CASE("an unwritable output fails before rendering: non-zero exit, nothing written") {
  TempDir dir("unwritable");
  // 100x100 pixels at 10^7 samples would take hours: the run must stop first.
  std::string path = dir.write("c.pbrt", corner_scene("Film \"histogram\" \"float range\" [15] \"float binsize\" [0.01]",
                                                      "Sampler \"random\" \"integer pixelsamples\" [10000000]"));
  std::string bad = dir.file("no_such_folder/out.txt");
  auto r = run_tof("--outfile " + bad + " " + path);
  INFO(r.out);
  CHECK(r.code != 0);
  CHECK(has(r.out, "cannot write"));
  CHECK(!has(r.out, "Rendering"));  // no progress bar: it never started
  CHECK(!fs::exists(bad));
  CHECK(!fs::exists(dir.path / "no_such_folder"));
  // A folder in place of the file, likewise.
  fs::create_directories(dir.path / "taken");
  auto r2 = run_tof("--outfile " + dir.file("taken") + " " + path);
  INFO(r2.out);
  CHECK(r2.code != 0);
  CHECK(fs::is_directory(dir.path / "taken"));
  CHECK(fs::is_empty(dir.path / "taken"));
}

TEST_CASE("tofbipath renders (tests/bdpt_test.cpp checks it); subrange pixels must pair up and lie in the image") {
  TempDir dir("cli");
  auto film = "Film \"histogram\" \"float range\" [15] \"float binsize\" [0.01]";
  std::string bip = dir.write("b.pbrt", corner_scene(film, "Sampler \"random\" \"integer pixelsamples\" [1]",
                                                     "SurfaceIntegrator \"tofbipath\"", 4));
  auto r = run_tof("--quiet --outfile " + dir.file("b.txt") + " " + bip);
  INFO(r.out);
  CHECK(r.code == 0);
  CHECK(fs::exists(dir.file("b.txt")));

  std::string uneq = dir.write("u.pbrt", corner_scene(film, "Sampler \"subrange\" \"integer xcoordinates\" [1 2] "
                                                            "\"integer ycoordinates\" [1]", "SurfaceIntegrator \"tofpath\"", 4));
  auto ru = run_tof("--quiet --outfile " + dir.file("o.txt") + " " + uneq);
  INFO(ru.out);
  CHECK(ru.code == 2);
  CHECK(has_located_error(ru.out, "u.pbrt"));
  CHECK(has(ru.out, "must be equal"));

  std::string out = dir.write("x.pbrt", corner_scene(film, "Sampler \"subrange\" \"integer xcoordinates\" [1 4] "
                                                           "\"integer ycoordinates\" [1 0]", "SurfaceIntegrator \"tofpath\"", 4));
  auto rx = run_tof("--quiet --outfile " + dir.file("o.txt") + " " + out);
  INFO(rx.out);
  CHECK(rx.code == 2);
  CHECK(has_located_error(rx.out, "x.pbrt"));
  CHECK(has(rx.out, "(4, 0) is outside the 4x4 image"));
  CHECK(!fs::exists(dir.file("o.txt")));
}

// --- 3. fewer bands where they are exact (issue 8) ----------------------------

namespace {
// The "band" line of --check.
std::string band_line(const std::string& scene_path) {
  auto r = run_tof("--check " + scene_path);
  REQUIRE(r.code == 0);
  auto at = r.out.find("band ");
  REQUIRE(at != std::string::npos);
  return r.out.substr(at, r.out.find('\n', at) - at);
}
}  // namespace

TEST_CASE("bands: flat reflectances trace one band, which agrees with 16 bands to 1e-6 in every bin") {
  TempDir dir("bands1");
  std::string sc = dir.write(
      "c.pbrt", corner_scene("Film \"histogram\" \"float range\" [20] \"float binsize\" [0.1]",
                             "Sampler \"random\" \"integer pixelsamples\" [16]",
                             "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]", 12));
  std::string line = band_line(sc);
  INFO(line);
  CHECK(line.find("in 1 band (16 requested; every non-emitter spectrum is constant") != std::string::npos);
  auto a = run_tof("--quiet --seed 3 --outfile " + dir.file("one.txt") + " " + sc);
  auto b = run_tof("--quiet --seed 3 --keep-bands --outfile " + dir.file("all.txt") + " " + sc);
  INFO(a.out, b.out);
  REQUIRE(a.code == 0);
  REQUIRE(b.code == 0);
  auto ha = read_histogram(dir.file("one.txt")), hb = read_histogram(dir.file("all.txt"));
  REQUIRE(ha.size() == 144);
  REQUIRE(hb.size() == ha.size());
  // The same paths (the random numbers do not depend on the band count):
  // only float rounding of the band sums differs.
  double worst = 0.0;
  std::size_t nonzero = 0;
  for (std::size_t p = 0; p < ha.size(); ++p) {
    REQUIRE(ha[p].pairs.size() == hb[p].pairs.size());
    for (std::size_t k = 0; k < ha[p].pairs.size(); ++k) {
      CHECK(ha[p].pairs[k].first == hb[p].pairs[k].first);
      double x = ha[p].pairs[k].second, y = hb[p].pairs[k].second;
      if (y == 0.0) {
        CHECK(x == 0.0);
        continue;
      }
      ++nonzero;
      worst = std::max(worst, std::fabs(x - y) / std::fabs(y));
    }
  }
  MESSAGE("worst relative difference, 1 band against 16: " << worst << " over " << nonzero << " bins");
  CHECK(nonzero > 1000);
  CHECK(worst < 1e-6);
}

TEST_CASE("bands: spectra constant over halves of the range trace 2 bands; a coloured or textured material keeps 16") {
  TempDir dir("bands2");
  auto scene_with = [&](const std::string& name, const std::string& material) {
    std::string s = corner_scene("Film \"histogram\" \"float range\" [20] \"float binsize\" [0.1]",
                                 "Sampler \"random\" \"integer pixelsamples\" [4]",
                                 "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]", 8);
    auto at = s.find("Material \"matte\"");
    s = s.substr(0, at) + material + "\n" + s.substr(s.find('\n', at) + 1);
    return dir.write(name, s);
  };
  // A step at 700 nm, the edge between bands 8 and 9 of 16 over [400, 1000].
  std::string halves = scene_with("h.pbrt", "Material \"matte\" \"spectrum Kd\" [400 0.3 700 0.3 700 0.9 1000 0.9]");
  std::string line = band_line(halves);
  INFO(line);
  bool two = line.find("in 2 bands (16 requested; every non-emitter spectrum is constant over each of 2") !=
             std::string::npos;
  CHECK(two);
  if (two) {
    auto a = run_tof("--quiet --seed 4 --outfile " + dir.file("a.txt") + " " + halves);
    auto b = run_tof("--quiet --seed 4 --keep-bands --outfile " + dir.file("b.txt") + " " + halves);
    REQUIRE(a.code == 0);
    REQUIRE(b.code == 0);
    auto ha = read_histogram(dir.file("a.txt")), hb = read_histogram(dir.file("b.txt"));
    REQUIRE(ha.size() == hb.size());
    double worst = 0.0;
    for (std::size_t p = 0; p < ha.size(); ++p) {
      REQUIRE(ha[p].pairs.size() == hb[p].pairs.size());
      for (std::size_t k = 0; k < ha[p].pairs.size(); ++k)
        if (hb[p].pairs[k].second != 0.0)
          worst = std::max(worst, std::fabs(ha[p].pairs[k].second - hb[p].pairs[k].second) / hb[p].pairs[k].second);
    }
    MESSAGE("worst relative difference, 2 bands against 16: " << worst);
    CHECK(worst < 1e-6);
  }
  std::string rgb = scene_with("r.pbrt", "Material \"matte\" \"rgb Kd\" [0.8 0.2 0.1]");
  std::string l2 = band_line(rgb);
  INFO(l2);
  CHECK(l2.find("in 16 bands") != std::string::npos);
  CHECK(l2.find("material \"matte\"") != std::string::npos);
  std::string tex = scene_with("t.pbrt", "Texture \"c\" \"spectrum\" \"checkerboard\"\nMaterial \"matte\" \"texture Kd\" \"c\"");
  CHECK(band_line(tex).find("in 16 bands (textures") != std::string::npos);
}

// --- 4. samplers: padded Sobol' over every dimension ---------------------------

TEST_CASE("samplers: sobol is bit-reproducible per seed whatever the batch split, and other seeds differ") {
  TempDir dir("sobol");
  std::string sc = dir.write(
      "c.pbrt", corner_scene("Film \"histogram\" \"float range\" [20] \"float binsize\" [0.1]",
                             "Sampler \"sobol\" \"integer pixelsamples\" [32]",
                             "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [4]", 8));
  auto run = [&](const std::string& extra, const std::string& out) {
    auto r = run_tof("--quiet " + extra + " --outfile " + dir.file(out) + " " + sc);
    INFO(r.out);
    REQUIRE(r.code == 0);
    std::ifstream f(dir.file(out));
    return std::string(std::istreambuf_iterator<char>(f), {});
  };
  std::string a = run("--seed 9", "a.txt"), b = run("--seed 9 --batch-paths 100", "b.txt"),
              c = run("--seed 10", "c.txt");
  CHECK(a.size() > 1000);
  CHECK(a == b);
  CHECK(a != c);
}
