// Time-of-flight histograms against closed forms and quadratures (CLI level):
// a point light at the camera over a Lambertian plane (one return at 2d with
// (Kd/pi) I cos / d^2), the one-bounce interreflection between two
// perpendicular planes binned by path length (numerical quadrature here), and
// the groundtruth renderer (mean first-hit length, direct radiance, 0 0 for
// pixels that see nothing; the distance and depth of the first hit).
//
// Each case writes its scene into a temporary folder and runs TOF_BINARY.
// Pixel averages are computed numerically over the pixel's square, and every
// Monte Carlo tolerance is a multiple of a standard deviation derived from the
// sample count (stated where it is used).
#include <doctest/doctest.h>

#include "cli_support.h"
#include "film/exr_writer.h"

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using namespace tof_test;

constexpr double kPi = 3.14159265358979323846;


std::string pt(V3 p) {
  char b[128];
  std::snprintf(b, sizeof b, "%.9g %.9g %.9g", p.x, p.y, p.z);
  return b;
}

// A quad p0 + s e1 + t e2, s, t in [-h, h] (or [0, a] x [0, b] via corners).
std::string quad_shape(V3 a, V3 b, V3 c, V3 d) {
  return "Shape \"trianglemesh\" \"point P\" [" + pt(a) + " " + pt(b) + " " + pt(c) + " " + pt(d) +
         "] \"integer indices\" [0 1 2 0 2 3]\n";
}

// pbrt-v2's perspective camera: LookAt eye -> look with up, fov on the
// shorter axis of a square res x res film; raster (px, py) -> unit direction.
struct Camera {
  V3 eye, dir, left, up;
  double t;
  int res;
  Camera(V3 eye_, V3 look, V3 up_, double fov_deg, int res_) : eye(eye_), res(res_) {
    dir = unit(look - eye);
    left = unit(cross(unit(up_), dir));
    up = cross(dir, left);
    t = std::tan(fov_deg * 0.5 * kPi / 180.0);
  }
  V3 ray(double px, double py) const {
    double u = -1.0 + 2.0 * px / res, v = 1.0 - 2.0 * py / res;
    return unit((u * t) * left + (v * t) * up + dir);
  }
  std::string text() const {
    char b[256];
    std::snprintf(b, sizeof b, "LookAt %s %s %s\nCamera \"perspective\" \"float fov\" [%.9g]\n", pt(eye).c_str(),
                  pt(eye + dir).c_str(), pt(up).c_str(), std::atan(t) * 2 * 180 / kPi);
    return b;
  }
};

// Mean and standard deviation over pixel (px, py)'s square of f(direction),
// q x q midpoints.
template <class F>
std::pair<double, double> pixel_mean_sd(const Camera& cam, int px, int py, F f, int q = 64) {
  double s = 0, s2 = 0;
  for (int i = 0; i < q; ++i)
    for (int j = 0; j < q; ++j) {
      double v = f(cam.ray(px + (i + 0.5) / q, py + (j + 0.5) / q));
      s += v;
      s2 += v * v;
    }
  double m = s / (q * q);
  return {m, std::sqrt(std::max(0.0, s2 / (q * q) - m * m))};
}

// Distance along unit d from o to the plane through p0 with normal n.
double plane_hit(V3 o, V3 d, V3 p0, V3 n) { return dot(p0 - o, n) / dot(d, n); }

}  // namespace

// --- 2a. one return from a Lambertian plane ------------------------------------

TEST_CASE("tofdirect: a point light at the camera over a Lambertian plane gives one bin at 2d with Kd I cos / (pi d^2)") {
  // Camera and light at the origin, plane at distance d = 1.5025 m (2d =
  // 3.005 m, mid-bin, so float rounding of the length cannot change the
  // bin), Kd = 0.5, I = 10 (constant spectra: the band mean is exact).
  // Facing the camera, and tilted by 40 degrees about the vertical (cos = 0.766).
  // A 5x5 film with fov 0.1 degree, pixel (2, 2) at the centre: over the
  // pixel the ray direction changes by 2e-4 rad, so all returns lie in
  // [3.005, 3.0055) -> bin 300, label 3; the value is the pixel average of
  // (Kd/pi) I cos(theta) / r^2 computed by quadrature below.
  const double d = 1.5025, kd = 0.5, I = 10.0;
  const int spp = 256;
  const Camera cam({0, 0, 0}, {0, 0, -1}, {0, 1, 0}, 0.1, 5);
  for (double tilt_deg : {0.0, 40.0}) {
    INFO("tilt ", tilt_deg);
    TempDir dir("plane");
    double a = tilt_deg * kPi / 180;
    V3 p0{0, 0, -d}, n{std::sin(a), 0, std::cos(a)}, e1{std::cos(a), 0, -std::sin(a)}, e2{0, 1, 0};
    const double h = 5;
    std::string scene = cam.text() +
                        "Film \"histogram\" \"integer xresolution\" [5] \"integer yresolution\" [5] "
                        "\"float range\" [4] \"float binsize\" [0.01]\n"
                        "Sampler \"subrange\" \"integer pixelsamples\" [" + std::to_string(spp) +
                        "] \"integer xcoordinates\" [2] \"integer ycoordinates\" [2]\n"
                        "SurfaceIntegrator \"tofdirect\"\nWorldBegin\n"
                        "LightSource \"point\" \"point from\" [0 0 0] \"spectrum I\" [400 10 1000 10]\n"
                        "Material \"matte\" \"spectrum Kd\" [400 0.5 1000 0.5]\n" +
                        quad_shape(p0 + (-h) * e1 + (-h) * e2, p0 + h * e1 + (-h) * e2, p0 + h * e1 + h * e2,
                                   p0 + (-h) * e1 + h * e2) +
                        "WorldEnd\n";
    std::string path = dir.write("plane.pbrt", scene);
    auto r = run_tof("--quiet --outfile " + dir.file("o.txt") + " " + path);
    INFO(r.out);
    REQUIRE(r.code == 0);
    auto hist = read_histogram(dir.file("o.txt"));
    REQUIRE(hist.size() == 1);
    REQUIRE(hist[0].pairs.size() == 400);
    auto radiance = [&](V3 w) {
      double r1 = plane_hit({0, 0, 0}, w, p0, n);
      double c = std::fabs(dot(n, w));
      return kd / kPi * I * c / (r1 * r1);
    };
    auto [mean, sd] = pixel_mean_sd(cam, 2, 2, radiance);
    // Expected bin: floor(2 r / 0.01) for every r over the pixel.
    auto [len_mean, len_sd] = pixel_mean_sd(cam, 2, 2, [&](V3 w) { return 2 * plane_hit({0, 0, 0}, w, p0, n); });
    const int bin = int(std::floor(len_mean / 0.01));
    CHECK(bin == 300);
    CHECK(len_sd < 1e-3);
    for (int b = 0; b < 400; ++b) {
      INFO("bin ", b);
      CHECK(hist[0].pairs[b].first == doctest::Approx(b * 0.01).epsilon(1e-12));
      if (b != bin) CHECK(hist[0].pairs[b].second == 0);
    }
    // The value: Monte Carlo over the pixel's square only, sd / sqrt(256)
    // (sd is 3e-7 relative facing, 1e-4 relative tilted): 4 sigma plus 1e-6
    // for float arithmetic.
    MESSAGE("tilt " << tilt_deg << ": bin 300 holds " << hist[0].pairs[bin].second << ", expected " << mean
                    << " (Kd I cos/(pi d^2) = " << kd * I * std::cos(a) / (kPi * d * d) << ")");
    CHECK(std::fabs(hist[0].pairs[bin].second - mean) < 4 * sd / std::sqrt(double(spp)) + 1e-6 * mean);
  }
}

// --- 2b. one bounce between two perpendicular planes --------------------------

TEST_CASE("tofpath maxdepth 2: the one-bounce histogram between a wall and a floor matches quadrature binned by length") {
  // Wall x = 0 (y in [-2, 2], z in [0, 4]) and floor z = 0 (x in [0, 4],
  // y in [-2, 2]), both Kd = 0.6; a point light I = 5 at (1, 0.5, 1.5);
  // the camera at (2, 0, 1) looks at x1 = (0, 0, 1) with fov 0.5 degree
  // (pixel (1, 1) of 3x3 spans +-3 mm on the wall).
  //   direct:   length |c - x1| + |x1 - L|, value (Kd/pi) I cos1 / |x1 - L|^2
  //   1 bounce: length |c - x1| + |x1 - x2| + |x2 - L| for x2 on the floor,
  //             value int (Kd/pi)^2 I cosL / |x2 - L|^2 cos1 cos2 / |x1 - x2|^2 dA(x2)
  // (the wall and floor see each other and the light everywhere; a surface
  // does not see itself). Indirect lengths are >= 2 + |mirror(x1) - L| =
  // 4.74 m, the direct one is 3.22 m, so raw records separate the two.
  const double kd = 0.6, I = 5.0;
  const V3 light{1, 0.5, 1.5}, eye{2, 0, 1}, x1{0, 0, 1};
  const Camera cam(eye, x1, {0, 0, 1}, 0.5, 3);
  const int spp = 65536;
  TempDir dir("bounce");
  std::string scene = cam.text() +
                      "Film \"histogram\" \"integer xresolution\" [3] \"integer yresolution\" [3] "
                      "\"float range\" [50] \"float binsize\" [0]\n"
                      "Sampler \"subrange\" \"integer pixelsamples\" [" + std::to_string(spp) +
                      "] \"integer xcoordinates\" [1] \"integer ycoordinates\" [1]\n"
                      "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [2]\nWorldBegin\n"
                      "LightSource \"point\" \"point from\" [" + pt(light) + "] \"spectrum I\" [400 5 1000 5]\n"
                      "Material \"matte\" \"spectrum Kd\" [400 0.6 1000 0.6]\n" +
                      quad_shape({0, -2, 0}, {0, 2, 0}, {0, 2, 4}, {0, -2, 4}) +
                      quad_shape({0, -2, 0}, {4, -2, 0}, {4, 2, 0}, {0, 2, 0}) + "WorldEnd\n";
  std::string path = dir.write("bounce.pbrt", scene);
  auto r = run_tof("--quiet --outfile " + dir.file("o.txt") + " " + path);
  INFO(r.out);
  REQUIRE(r.code == 0);
  auto hist = read_histogram(dir.file("o.txt"));
  REQUIRE(hist.size() == 1);

  // Quadrature (x1 fixed at the pixel centre: the +-3 mm over the pixel
  // changes the result by ~1e-5, far below the noise). Midpoint rule, 2 mm
  // cells, binned at 0.25 m.
  const double bw = 0.25, c1 = len(eye - x1);
  const int nb = 60;
  std::vector<double> q(nb, 0.0);
  const int m = 2000;
  const double cell = 4.0 / m;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) {
      V3 x2{(i + 0.5) * cell, -2 + (j + 0.5) * cell, 0};
      V3 e = x2 - x1, l = light - x2;
      double r12 = len(e), r2l = len(l);
      double cos1 = e.x / r12, cos2 = -e.z / r12, cosl = l.z / r2l;
      double v = (kd / kPi) * (kd / kPi) * I * cosl / (r2l * r2l) * cos1 * cos2 / (r12 * r12) * cell * cell;
      q[size_t((c1 + r12 + r2l) / bw)] += v;
    }
  double direct_len = c1 + len(light - x1);
  double direct_ref = kd / kPi * I * (dot({1, 0, 0}, light - x1) / len(light - x1)) / dot(light - x1, light - x1);

  // The film: one record per path for the direct light sample, one for the
  // light sample at x2 when the bounce hit the floor (values are L / spp).
  std::vector<double> s1(nb, 0.0), s2(nb, 0.0);
  int ndirect = 0;
  double direct_sum = 0;
  for (auto& [length, v] : hist[0].pairs) {
    if (length < 4.0) {
      // x1 moves by up to 2.9 mm over the pixel: the length by up to 2e-3 relative.
      CHECK(length == doctest::Approx(direct_len).epsilon(2.5e-3));
      ++ndirect;
      direct_sum += v;
      continue;
    }
    double x = v * spp;  // the per-sample value
    size_t b = size_t(length / bw);
    REQUIRE(b < size_t(nb));
    s1[b] += x;
    s2[b] += x * x;
  }
  CHECK(ndirect == spp);  // every path sees the light from x1
  // The direct value varies by ~1e-5 over the pixel.
  CHECK(direct_sum == doctest::Approx(direct_ref).epsilon(1e-4));
  double tot = 0, tot_ref = 0, tot_var = 0, qsum = 0;
  for (double v : q) qsum += v;
  int compared = 0;
  for (int b = 0; b < nb; ++b) {
    double mean = s1[b] / spp, var = s2[b] / spp - mean * mean;
    double sigma = std::sqrt(std::max(var, 0.0) / spp);
    tot += mean;
    tot_ref += q[b];
    tot_var += s2[b] / spp;
    if (q[b] == 0) {
      CHECK(mean == 0);  // no path length the geometry cannot produce
      continue;
    }
    // Bins at the ends of the length range hold a handful of records, too
    // few for a sample variance: only bins with >= 0.1 % of the total.
    if (q[b] < 1e-3 * qsum) continue;
    ++compared;
    // 4.5 sigma per bin (~25 bins: a false alarm ~1e-4), plus 1e-3 of the
    // bin for the quadrature's binning at 2 mm cells.
    INFO("bin [", b * bw, ", ", (b + 1) * bw, "): film ", mean, " +- ", sigma, ", quadrature ", q[b]);
    CHECK(std::fabs(mean - q[b]) < 4.5 * sigma + 1e-3 * q[b]);
  }
  CHECK(compared >= 18);
  double tot_sigma = std::sqrt((tot_var - tot * tot) / spp);
  MESSAGE("one bounce: film " << tot << " +- " << tot_sigma << ", quadrature " << tot_ref << " over " << compared
                              << " bins of 0.25 m; direct " << direct_sum << " vs " << direct_ref);
  CHECK(std::fabs(tot - tot_ref) < 4 * tot_sigma + 1e-4 * tot_ref);
}

// --- 2e. groundtruth -------------------------------------------------------------

TEST_CASE("groundtruth renderer: d is the mean first-hit length, L the direct radiance, 0 0 where nothing is hit") {
  // Camera and light at the origin looking down -z, a plane at z = -2 that
  // covers only world x < 0: half of the 4x4 film (fov 20 degrees) sees it.
  // Per hit pixel, d = pixel mean of 2 r and L = pixel mean of
  // (Kd/pi) I cos / r^2 (r the distance along the ray); Monte Carlo over the
  // pixel with 1024 samples: 4.5 sd/sqrt(1024) plus float slack.
  const double kd = 0.5, I = 10, zd = 2;
  const int spp = 1024, res = 4;
  const Camera cam({0, 0, 0}, {0, 0, -1}, {0, 1, 0}, 20, res);
  TempDir dir("gt");
  std::string world = "WorldBegin\nLightSource \"point\" \"point from\" [0 0 0] \"spectrum I\" [400 10 1000 10]\n"
                      "Material \"matte\" \"spectrum Kd\" [400 0.5 1000 0.5]\n" +
                      quad_shape({-10, -10, -zd}, {0, -10, -zd}, {0, 10, -zd}, {-10, 10, -zd}) + "WorldEnd\n";
  std::string common = "Sampler \"random\" \"integer pixelsamples\" [" + std::to_string(spp) + "]\n"
                       "SurfaceIntegrator \"tofdirect\"\n";
  std::string res_s = " \"integer xresolution\" [4] \"integer yresolution\" [4]";
  std::string a = dir.write("a.pbrt", cam.text() + "Renderer \"groundtruth\"\nFilm \"histogram\"" + res_s + "\n" +
                                          common + world);
  std::string b = dir.write("b.pbrt", cam.text() + "Film \"groundtruth\"" + res_s + "\n" + common + world);
  auto ra = run_tof("--quiet --outfile " + dir.file("a.txt") + " " + a);
  auto rb = run_tof("--quiet --outfile " + dir.file("b.txt") + " " + b);
  INFO(ra.out, rb.out);
  REQUIRE(ra.code == 0);
  REQUIRE(rb.code == 0);
  auto ga = read_histogram(dir.file("a.txt")), gb = read_histogram(dir.file("b.txt"));
  REQUIRE(ga.size() == size_t(res * res));
  REQUIRE(gb.size() == ga.size());
  int hit = 0, missed = 0;
  const V3 p0{0, 0, -zd}, n{0, 0, 1};
  for (size_t k = 0; k < ga.size(); ++k) {
    const PixelHist& p = ga[k];
    INFO("pixel ", p.x, " ", p.y);
    CHECK(p.x == int(k) % res);  // raster order
    CHECK(p.y == int(k) / res);
    REQUIRE(p.pairs.size() == 1);  // "# x y d L"
    CHECK(gb[k].pairs == p.pairs);   // Film "groundtruth" writes the same
    double dd = p.pairs[0].first, L = p.pairs[0].second;
    V3 centre = cam.ray(p.x + 0.5, p.y + 0.5);
    if (centre.x > 0) {  // sees nothing
      CHECK(dd == 0);
      CHECK(L == 0);
      ++missed;
      continue;
    }
    ++hit;
    auto [dm, dsd] = pixel_mean_sd(cam, p.x, p.y, [&](V3 w) { return 2 * plane_hit({0, 0, 0}, w, p0, n); });
    auto [lm, lsd] = pixel_mean_sd(cam, p.x, p.y, [&](V3 w) {
      double r1 = plane_hit({0, 0, 0}, w, p0, n);
      return kd / kPi * I * std::fabs(w.z) / (r1 * r1);
    });
    CHECK(std::fabs(dd - dm) < 4.5 * dsd / std::sqrt(double(spp)) + 1e-6 * dm);
    CHECK(std::fabs(L - lm) < 4.5 * lsd / std::sqrt(double(spp)) + 1e-6 * lm);
    // d is about the round trip 2 zd / cos, not the one-way distance
    CHECK(dd > 2 * zd);
    CHECK(dd < 2 * zd / std::cos(cam.t * std::sqrt(2.0)) * 1.01);
  }
  CHECK(hit == 8);
  CHECK(missed == 8);
}

TEST_CASE("groundtruth film: distance = D / cos(theta) and depth = D for a plane facing the camera at D (tofdirect, tofpath, tofbipath)") {
  // Camera and point light at the origin looking down -z at the plane z = -D
  // (D = 2, far larger than the film's 60-degree view). A camera ray at angle
  // theta to the axis hits at distance D / cos(theta), camera-space z = D,
  // and d = 2 D / cos(theta) (the light is at the camera). Per pixel the film
  // averages over the pixel's square: distance against the quadrature of
  // D / cos over the square (5 sd / sqrt(spp) of it, plus float slack) and
  // against the closed form at the pixel centre within the spread of D / cos
  // over the pixel (its footprint); depth is D for every sample, so its mean
  // is D to float precision; d is twice the distance sample by sample. An
  // orthographic camera sees distance = depth = D everywhere.
  const double D = 2.0;
  const int spp = 64, res = 9;
  const Camera cam({0, 0, 0}, {0, 0, -1}, {0, 1, 0}, 60, res);
  TempDir dir("gtdepth");
  const std::string world = "WorldBegin\nLightSource \"point\" \"point from\" [0 0 0] \"spectrum I\" [400 10 1000 10]\n"
                            "Material \"matte\" \"spectrum Kd\" [400 0.5 1000 0.5]\n" +
                            quad_shape({-10, -10, -D}, {10, -10, -D}, {10, 10, -D}, {-10, 10, -D}) + "WorldEnd\n";
  const std::string film = "Film \"groundtruth\" \"integer xresolution\" [9] \"integer yresolution\" [9]\n"
                           "Sampler \"random\" \"integer pixelsamples\" [" + std::to_string(spp) + "]\n";
  auto render = [&](const std::string& name, const std::string& head) {
    std::string sp = dir.write(name + ".pbrt", head + film + world), out = dir.file(name + ".exr");
    auto r = run_tof("--quiet --outfile " + out + " " + sp);
    INFO(r.out);
    REQUIRE(r.code == 0);
    tof::ExrImage im = tof::read_exr(out);
    REQUIRE(im.width == res);
    REQUIRE(im.height == res);
    std::map<std::string, std::vector<float>> ch;
    for (auto& c : im.channels) ch[c.name] = c.data;
    for (const char* n : {"d", "L", "distance", "depth"}) REQUIRE_MESSAGE(ch.count(n), "channel ", n);
    return ch;
  };
  const V3 p0{0, 0, -D}, n{0, 0, 1};
  const std::pair<const char*, const char*> integrators[] = {
      {"direct", "\"tofdirect\""}, {"path", "\"tofpath\" \"integer maxdepth\" [2]"},
      {"bipath", "\"tofbipath\" \"integer maxdepth\" [2]"}};
  for (auto [name, integ] : integrators) {
    INFO("integrator ", std::string(integ));
    auto ch = render(name, cam.text() + "SurfaceIntegrator " + integ + "\n");
    double worst_theta = 0;
    for (int py = 0; py < res; ++py)
      for (int px = 0; px < res; ++px) {
        INFO("pixel ", px, " ", py);
        const std::size_t k = std::size_t(py) * res + px;
        const double dist = ch["distance"][k], depth = ch["depth"][k], d = ch["d"][k];
        auto r = [&](V3 w) { return plane_hit({0, 0, 0}, w, p0, n); };
        auto [mean, sd] = pixel_mean_sd(cam, px, py, r);
        double lo = 1e30, hi = 0;  // D / cos over the pixel's square: its corners bound it
        for (double cx : {0.0, 1.0})
          for (double cy : {0.0, 1.0}) {
            double v = r(cam.ray(px + cx, py + cy));
            lo = std::min(lo, v), hi = std::max(hi, v);
          }
        lo = std::min(lo, r(cam.ray(px + 0.5, py + 0.5)));  // the centre pixel's minimum is inside it
        const V3 wc = cam.ray(px + 0.5, py + 0.5);
        const double theta = std::acos(-wc.z);
        worst_theta = std::max(worst_theta, theta);
        CHECK(std::fabs(dist - D / std::cos(theta)) <= hi - lo + 1e-5);
        CHECK(std::fabs(dist - mean) < 5 * sd / std::sqrt(double(spp)) + 2e-6 * mean);
        CHECK(std::fabs(depth - D) < 2e-6 * D);
        CHECK(std::fabs(d - 2 * dist) < 2e-6 * d);
        CHECK(ch["L"][k] > 0);
        if (px == res / 2 && py == res / 2) {  // the centre pixel: distance = depth = D up to its footprint
          CHECK(theta < 1e-6);
          CHECK(dist > D * (1 - 1e-6));  // no sample is shorter than D
          CHECK(dist - D < 5e-3 * D);    // D / cos <= 1.0041 D over the pixel's square (its corners)
        }
      }
    const std::size_t c = std::size_t(res / 2) * res + res / 2, e = std::size_t(res) * res - 1;
    MESSAGE(std::string(name) << ": centre distance " << ch["distance"][c] << " depth " << ch["depth"][c] << "; corner distance "
                 << ch["distance"][e] << " (D / cos at its centre " << D / std::cos(worst_theta) << ") depth "
                 << ch["depth"][e]);
    CHECK(worst_theta > 0.6);  // the corners are 36 degrees off the axis: distance and depth differ by 23 %
  }
  // Orthographic: every ray runs along the axis from the film plane.
  auto ch = render("ortho", "LookAt 0 0 0  0 0 -1  0 1 0\nCamera \"orthographic\"\nSurfaceIntegrator \"tofdirect\"\n");
  for (std::size_t k = 0; k < std::size_t(res * res); ++k) {
    INFO("pixel ", k);
    CHECK(std::fabs(ch["distance"][k] - D) < 2e-6 * D);
    CHECK(std::fabs(ch["depth"][k] - D) < 2e-6 * D);
  }
}
