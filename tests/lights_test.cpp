// End-to-end tests of the light sources added for pbrt-v2's goniometric,
// projection and environment-map lights, and of area lights on every
// quadric. Each renders a small image-film scene with the toftracer binary
// and checks a closed form:
//
//   goniometric: a constant map is a point light times the map's spectrum;
//                a two-row map lights each side of the plane y = y_light
//   projection:  only the frustum is lit, each quadrant with its texel
//   infinite:    a constant map under a sphere gives a Le (and the constant
//                light's image); half a map lights a plane with a Le (a Le / 2
//                rotated); a small bright patch: the mean matches the texel
//                sum and the variance is far below uniform sampling's
//   area lights: cylinders (partial, scaled non-uniformly), sphere zones,
//                partial annuli, tessellated cones, against the irradiance
//                integral at the centre of a receiving plane
//   the manual's sunlight + illuminator case; missing map files
//
// Images map texels to spectra as RGB illuminants (sigmoid polynomial times
// D65 of Y = 1), so a white texel of value v emits v * k_white where k_white
// is the band mean of D65 / Y(D65) (computed here with the library function).
#include "render_support.h"
#include "flatten/spectrum.h"

#include <glm/glm.hpp>

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

using namespace tof_test;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Mean over the default 16 bands of [400, 1000] nm of the illuminant
// upsampling of rgb (1, 1, 1): what a white texel of value 1 emits.
double k_white() {
  tof::SpectrumDesc d;
  d.kind = tof::SpectrumDesc::Kind::RGB;
  d.rgb = glm::dvec3(1.0);
  auto b = tof::spectrum_bands(d, 400.0, 1000.0, 16, tof::SpectrumUse::Illuminant);
  double m = 0;
  for (double v : b) m += v;
  return m / double(b.size());
}

// A PFM (little endian, rows bottom to top on disk); `grey` is top row first.
void write_pfm(const std::string& path, int w, int h, const std::vector<float>& grey) {
  std::ofstream f(path, std::ios::binary);
  f << "PF\n" << w << " " << h << "\n-1.0\n";
  for (int y = h - 1; y >= 0; --y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) f.write(reinterpret_cast<const char*>(&grey[size_t(y) * w + x]), 4);
}

std::string num(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

// A camera at height h over the plane z = 0 (matte Kd), looking down with
// up +y; the scene body goes between WorldBegin and the plane.
struct View {
  double h = 2.0, fov = 60.0;
  int res = 16, strata = 2;
  std::string integrator = "\"directlighting\" \"integer maxdepth\" [1]";
  double kd = 0.5;
  bool plane = true;
};

std::string scene(const View& v, const std::string& body) {
  std::ostringstream s;
  s << "LookAt 0 0 " << num(v.h) << "  0 0 0  0 1 0\nCamera \"perspective\" \"float fov\" [" << num(v.fov) << "]\n"
    << "Film \"image\" \"integer xresolution\" [" << v.res << "] \"integer yresolution\" [" << v.res << "]\n"
    << "Sampler \"stratified\" \"integer xsamples\" [" << v.strata << "] \"integer ysamples\" [" << v.strata << "]\n"
    << "SurfaceIntegrator " << v.integrator << "\nWorldBegin\nAttributeBegin\n" << body << "\nAttributeEnd\n";
  if (v.plane)
    s << "AttributeBegin\nMaterial \"matte\" \"spectrum Kd\" [300 " << num(v.kd) << " 1100 " << num(v.kd) << "]\n"
      << "Shape \"trianglemesh\" \"point P\" [-40 -40 0  40 -40 0  40 40 0  -40 40 0] \"integer indices\" [0 1 2 0 2 3]\n"
      << "AttributeEnd\n";
  s << "WorldEnd\n";
  return s.str();
}

// The plane rectangle pixel (i, j) sees: camera x = world -x, camera y =
// world +y, raster y down; screen [-1, 1]^2 times tan(fov / 2).
struct Footprint {
  double x0, x1, y0, y1;
};
Footprint footprint(const View& v, int i, int j) {
  double t = std::tan(v.fov * kPi / 360.0) * v.h;
  auto X = [&](double px) { return -t * (2.0 * px / v.res - 1.0); };
  auto Y = [&](double py) { return t * (1.0 - 2.0 * py / v.res); };
  return {std::min(X(i), X(i + 1)), std::max(X(i), X(i + 1)), std::min(Y(j), Y(j + 1)), std::max(Y(j), Y(j + 1))};
}

// Mean of f over pixel (i, j)'s footprint by a 32x32 midpoint rule.
double pixel_mean(const View& v, int i, int j, const std::function<double(double, double)>& f) {
  Footprint p = footprint(v, i, j);
  const int m = 32;
  double s = 0;
  for (int b = 0; b < m; ++b)
    for (int a = 0; a < m; ++a) s += f(p.x0 + (a + 0.5) / m * (p.x1 - p.x0), p.y0 + (b + 0.5) / m * (p.y1 - p.y0));
  return s / (m * m);
}

// Radiance of a Lambertian plane point (x, y) under a point light of
// intensity I at lp: (Kd / pi) I cos / d^2.
double point_radiance(double kd, glm::dvec3 lp, double I, double x, double y) {
  glm::dvec3 d = lp - glm::dvec3(x, y, 0);
  double d2 = glm::dot(d, d);
  return kd / kPi * I * (lp.z / std::sqrt(d2)) / d2;
}

struct Stats {
  double mean = 0, sd = 0;
  int n = 0;
};
Stats stats(const std::vector<float>& L, const std::function<bool(int)>& keep = nullptr) {
  Stats s;
  double a = 0, a2 = 0;
  for (int k = 0; k < int(L.size()); ++k) {
    if (keep && !keep(k)) continue;
    a += L[k];
    a2 += double(L[k]) * L[k];
    s.n += 1;
  }
  s.mean = a / s.n;
  s.sd = std::sqrt(std::max(0.0, (a2 - s.n * s.mean * s.mean) / std::max(1, s.n - 1)));
  return s;
}

}  // namespace

// ---------------------------------------------------------- goniometric ----

TEST_CASE("goniometric: a constant map equals a point light times k_white; a two-row map splits the plane at y = y_light") {
  TempDir dir("gonio");
  View v;
  const glm::dvec3 lp(0.35, -0.25, 1.2);
  const double I = 10.0, k = k_white();
  write_pfm(dir.file("one.pfm"), 1, 1, {1.0f});
  write_pfm(dir.file("rows.pfm"), 1, 2, {1.0f, 3.0f});  // top row: theta < 90 deg from the light's +y
  std::string spec = "\"spectrum I\" [300 " + num(I) + " 1100 " + num(I) + "]";
  std::string at = "Translate " + num(lp.x) + " " + num(lp.y) + " " + num(lp.z) + "\n";
  auto point = render_L(dir, "point", scene(v, at + "LightSource \"point\" " + spec));
  auto one = render_L(dir, "one", scene(v, at + "LightSource \"goniometric\" \"string mapname\" \"one.pfm\" " + spec));
  auto rows = render_L(dir, "rows", scene(v, at + "LightSource \"goniometric\" \"string mapname\" \"rows.pfm\" " + spec));
  auto none = render_L(dir, "none", scene(v, at + "LightSource \"goniometric\" " + spec));
  // from/to (the spot light's frame): to - from = +z gives light y = world -x.
  std::string lps = num(lp.x) + " " + num(lp.y) + " ";
  auto fromto = render_L(dir, "fromto", scene(v, "LightSource \"goniometric\" \"string mapname\" \"rows.pfm\" "
                                                 "\"point from\" [" + lps + num(lp.z) + "] \"point to\" [" + lps +
                                                 num(lp.z + 1) + "] " + spec));
  // Delta lights use no random numbers: with the same seed every sample sees
  // the same points, so the ratios are exact up to float rounding.
  int above = 0, below = 0;
  for (int j = 0; j < v.res; ++j)
    for (int i = 0; i < v.res; ++i) {
      int id = j * v.res + i;
      REQUIRE(point[id] > 0.0f);
      CHECK(one[id] / point[id] == doctest::Approx(k).epsilon(1e-4));
      CHECK(none[id] / point[id] == doctest::Approx(1.0).epsilon(1e-5));
      Footprint f = footprint(v, i, j);
      if (f.y0 > lp.y) {
        CHECK(rows[id] / point[id] == doctest::Approx(1.0 * k).epsilon(1e-4));
        ++above;
      } else if (f.y1 < lp.y) {
        CHECK(rows[id] / point[id] == doctest::Approx(3.0 * k).epsilon(1e-4));
        ++below;
      }
      if (f.x1 < lp.x) CHECK(fromto[id] / point[id] == doctest::Approx(1.0 * k).epsilon(1e-4));
      if (f.x0 > lp.x) CHECK(fromto[id] / point[id] == doctest::Approx(3.0 * k).epsilon(1e-4));
      // And against the closed form I * map * cos / d^2 (stratified 2x2: the
      // error is below the within-pixel spread / 2; 2% covers it).
      double e = pixel_mean(v, i, j, [&](double x, double y) { return point_radiance(v.kd, lp, I, x, y); });
      CHECK(one[id] == doctest::Approx(k * e).epsilon(0.02));
    }
  CHECK(above > 20);
  CHECK(below > 20);
}

// ----------------------------------------------------------- projection ----

TEST_CASE("projection: only the frustum is lit, each quadrant of a 2x2 map where pbrt-v2 puts it, at I * map / d^2") {
  TempDir dir("proj");
  View v;
  v.res = 24;
  const double I = 10.0, k = k_white(), hgt = 1.2, fov = 40.0;
  // Top row first: (s < .5, t < .5) = 1, (s > .5, t < .5) = 2, bottom row 3, 4.
  write_pfm(dir.file("quad.pfm"), 2, 2, {1.0f, 2.0f, 3.0f, 4.0f});
  std::string spec = "\"spectrum I\" [300 " + num(I) + " 1100 " + num(I) + "]";
  // Rotate 180 about x: the light looks down -z with light x = world x and
  // light y = world -y; s grows with x and t with -y, row 0 at the top.
  std::string at = "Translate 0 0 " + num(hgt) + "\nRotate 180 1 0 0\n";
  auto point = render_L(dir, "point", scene(v, "LightSource \"point\" \"point from\" [0 0 " + num(hgt) + "] " + spec));
  auto plain = render_L(dir, "plain", scene(v, at + "LightSource \"projection\" \"float fov\" [" + num(fov) + "] " + spec));
  auto quad = render_L(dir, "quad", scene(v, at + "LightSource \"projection\" \"float fov\" [" + num(fov) +
                                                  "] \"string mapname\" \"quad.pfm\" " + spec));
  const double half = hgt * std::tan(fov * kPi / 360.0);  // the frustum's half-side on the plane
  int inside = 0, outside = 0;
  for (int j = 0; j < v.res; ++j)
    for (int i = 0; i < v.res; ++i) {
      int id = j * v.res + i;
      Footprint f = footprint(v, i, j);
      bool in = f.x0 > -half && f.x1 < half && f.y0 > -half && f.y1 < half;
      bool out = f.x0 > half || f.x1 < -half || f.y0 > half || f.y1 < -half;
      if (out) {
        CHECK(plain[id] == 0.0f);
        CHECK(quad[id] == 0.0f);
        ++outside;
      }
      if (!in) continue;
      CHECK(plain[id] / point[id] == doctest::Approx(1.0).epsilon(1e-5));
      double val = 0;
      if (f.x1 < 0 && f.y0 > 0) val = 1;
      if (f.x0 > 0 && f.y0 > 0) val = 2;
      if (f.x1 < 0 && f.y1 < 0) val = 3;
      if (f.x0 > 0 && f.y1 < 0) val = 4;
      if (val == 0) continue;
      CHECK(quad[id] / point[id] == doctest::Approx(val * k).epsilon(1e-4));
      ++inside;
    }
  CHECK(inside >= 16);
  CHECK(outside > 100);
}

// ------------------------------------------------------------- envmaps -----

TEST_CASE("infinite light with a constant map: background k Le, a diffuse sphere a Le, as the constant light") {
  TempDir dir("envconst");
  const double k = k_white(), a = 0.5;
  // A constant 8x4 EXR of value 1.
  std::vector<tof::ExrChannel> ch(3);
  const char* names[] = {"R", "G", "B"};
  for (int c = 0; c < 3; ++c) ch[c] = {names[c], std::vector<float>(32, 1.0f)};
  tof::write_exr(dir.file("const.exr"), 8, 4, ch);
  View v;
  v.h = 5.0;
  v.fov = 30.0;
  v.res = 32;
  v.strata = 8;
  v.plane = false;
  std::string sphere = "Material \"matte\" \"spectrum Kd\" [300 0.5 1100 0.5]\nShape \"sphere\" \"float radius\" [1]\n";
  auto env = render_L(dir, "env", scene(v, "LightSource \"infinite\" \"string mapname\" \"const.exr\" \"integer nsamples\" [4]\n" + sphere));
  auto cst = render_L(dir, "cst", scene(v, "LightSource \"infinite\"\n" + sphere));
  // Pixels whose every ray misses (or hits) the sphere: its angular radius
  // is asin(1/5); a pixel's corners are within 0.75 px of its centre.
  double t = std::tan(v.fov * kPi / 360.0), r_px = std::tan(std::asin(0.2)) / t * v.res / 2;
  auto dist = [&](int id) { return std::hypot(id % v.res + 0.5 - v.res / 2.0, id / v.res + 0.5 - v.res / 2.0); };
  auto in_sphere = [&](int id) { return dist(id) < r_px - 0.75; };
  auto in_bg = [&](int id) { return dist(id) > r_px + 0.75; };
  Stats bg = stats(env, in_bg), se = stats(env, in_sphere), sc = stats(cst, in_sphere);
  MESSAGE("k_white " << k << "; background " << bg.mean << " sd " << bg.sd << "; sphere env " << se.mean << " (sd "
                     << se.sd << ", n " << se.n << "), constant " << sc.mean);
  CHECK(bg.mean == doctest::Approx(k).epsilon(1e-5));
  CHECK(bg.sd < 1e-5);
  // The mean of n pixels: 5 standard errors of the measured pixel spread.
  REQUIRE(se.n > 200);
  CHECK(std::abs(se.mean - a * k) < 5 * se.sd / std::sqrt(se.n));
  CHECK(std::abs(sc.mean - a) < 5 * sc.sd / std::sqrt(sc.n));
  CHECK(std::abs(se.mean / k - sc.mean) < 5 * std::hypot(se.sd / k, sc.sd) / std::sqrt(se.n));
  // Same pdf (a constant map is sampled uniformly over the sphere): same noise.
  CHECK(se.sd / k == doctest::Approx(sc.sd).epsilon(0.2));
}

TEST_CASE("infinite light with half a map bright: a plane gets a Le, a Le / 2 rotated; escaped rays see the map") {
  TempDir dir("envhalf");
  const double k = k_white(), a = 0.5;
  std::vector<float> half(8 * 8, 0.0f);
  std::fill(half.begin(), half.begin() + 32, 1.0f);  // rows 0..3: theta < 90 degrees (+z)
  write_pfm(dir.file("half.pfm"), 8, 8, half);
  View v;
  v.res = 16;
  v.strata = 4;
  auto up = render_L(dir, "up", scene(v, "LightSource \"infinite\" \"string mapname\" \"half.pfm\""));
  auto side = render_L(dir, "side", scene(v, "Rotate 90 1 0 0\nLightSource \"infinite\" \"string mapname\" \"half.pfm\""));
  Stats su = stats(up), ss = stats(side);
  MESSAGE("plane under the bright hemisphere " << su.mean << " (sd " << su.sd << "), rotated " << ss.mean << " (sd "
                                               << ss.sd << "); expected " << a * k << ", " << a * k / 2);
  // Sampling only the bright half by sin(theta): X = 2 a k cos(theta), sd
  // a k / sqrt(3) per sample; the measured spread sets the tolerance.
  CHECK(std::abs(su.mean - a * k) < 5 * su.sd / std::sqrt(su.n) + 1e-6);
  CHECK(su.sd < a * k / std::sqrt(3.0) / std::sqrt(16.0) * 1.3);
  CHECK(std::abs(ss.mean - a * k / 2) < 5 * ss.sd / std::sqrt(ss.n) + 1e-6);
  // No geometry: looking up the camera sees k everywhere, looking down 0.
  View sky;
  sky.plane = false;
  sky.res = 8;
  sky.strata = 1;
  // (A triangle out of view keeps the kernel build the plane scenes' one.)
  std::string sky_body = "LightSource \"infinite\" \"string mapname\" \"half.pfm\"\n"
                         "Shape \"trianglemesh\" \"point P\" [50 0 0  51 0 0  50 1 0] \"integer indices\" [0 1 2]";
  sky.h = -1.0;  // from (0, 0, -1) to the origin: looking up +z
  auto look_up = render_L(dir, "lookup", scene(sky, sky_body));
  sky.h = 1.0;
  auto look_down = render_L(dir, "lookdown", scene(sky, sky_body));
  for (float x : look_up) CHECK(x == doctest::Approx(k).epsilon(1e-5));
  for (float x : look_down) CHECK(x == 0.0f);
}

TEST_CASE("infinite light importance sampling: a small bright patch gives the texel sum at far lower variance than uniform") {
  TempDir dir("envpatch");
  const double k = k_white(), a = 0.5;
  const int W = 32, H = 16;
  std::vector<float> map(size_t(W) * H, 0.01f);
  map[3 * W + 5] = map[3 * W + 6] = 1000.0f;  // theta in [3/16, 4/16] pi, phi in [5/32, 7/32] 2 pi
  write_pfm(dir.file("patch.pfm"), W, H, map);
  // Closed forms over texels of the upper hemisphere (rows 0..7), plane normal +z:
  //   E = sum Le dphi (sin^2 t1 - sin^2 t0) / 2,   L = (a / pi) k E;
  //   uniform sampling, X = 4 a k Le cos+: E[X^2] = 16 a^2 k^2 sum Le^2 dphi (cos^3 t0 - cos^3 t1) / 3 / (4 pi).
  double E = 0, EX2 = 0;
  for (int y = 0; y < H / 2; ++y)
    for (int x = 0; x < W; ++x) {
      double t0 = kPi * y / H, t1 = kPi * (y + 1) / H, dphi = 2 * kPi / W, le = map[size_t(y) * W + x];
      E += le * dphi * (std::pow(std::sin(t1), 2) - std::pow(std::sin(t0), 2)) / 2;
      EX2 += 16 * a * a * k * k * le * le * dphi * (std::pow(std::cos(t0), 3) - std::pow(std::cos(t1), 3)) / 3 / (4 * kPi);
    }
  double L = a / kPi * k * E, var_uniform = EX2 - L * L;
  View v;
  v.res = 16;
  v.strata = 2;
  auto im = render_L(dir, "patch", scene(v, "LightSource \"infinite\" \"string mapname\" \"patch.pfm\""));
  Stats s = stats(im);
  double sd_uniform_pixel = std::sqrt(var_uniform / 4);
  MESSAGE("patch: mean " << s.mean << " expected " << L << "; pixel sd " << s.sd << ", uniform sampling would give "
                         << sd_uniform_pixel);
  // Every pixel has the same expectation (light at infinity, no occluder).
  CHECK(std::abs(s.mean - L) < 5 * s.sd / std::sqrt(s.n) + 1e-4 * L);
  CHECK(s.sd < sd_uniform_pixel / 20);
}

// ---------------------------------------------------------- area lights ----

namespace {

// Camera at height h looking down a narrow cone at the centre of the plane;
// an emitter (twosided, L 1) around or above it. Returns the pixel stats.
Stats emitter_render(const TempDir& dir, const std::string& name, const std::string& shape, double cam_h = 3.0) {
  View v;
  v.h = cam_h;
  v.fov = 2.0;
  v.res = 8;
  v.strata = 8;
  // One of each quadric below the plane (unseen, no shadow) so that every
  // case builds the same kernel (one OpenCL build instead of four).
  std::string body = "AttributeBegin\nTranslate 0 0 -5\nShape \"sphere\"\nShape \"disk\"\nShape \"cylinder\"\nAttributeEnd\n"
                     "Material \"matte\" \"spectrum Kd\" [300 0 1100 0]\n"
                     "AreaLightSource \"diffuse\" \"spectrum L\" [300 1 1100 1] \"bool twosided\" \"true\"\n" +
                     shape;
  return stats(render_L(dir, name, scene(v, body)));
}

void check_emitter(const Stats& s, double expected, const std::string& what) {
  MESSAGE(what << ": " << s.mean << " expected " << expected << " (pixel sd " << s.sd << ")");
  // 5 standard errors of the measured spread, plus 0.5% for the footprint
  // (radius 0.05 around the axis; the irradiance varies quadratically there).
  CHECK(std::abs(s.mean - expected) < 5 * s.sd / std::sqrt(s.n) + 0.005 * expected);
}

}  // namespace

TEST_CASE("area lights on cylinders, sphere zones, partial annuli and tessellated cones match the irradiance integral") {
  TempDir dir("area");
  const double a = 0.5;
  // Cylinder radius R, z in [z0, z1], phi <= phimax, seen from its axis at z = 0:
  //   E = (phimax / 2pi) pi R^2 (1 / (R^2 + z0^2) - 1 / (R^2 + z1^2)), L = a E / pi.
  auto cyl = [&](double R, double z0, double z1, double phimax) {
    return a * (phimax / 360.0) * R * R * (1 / (R * R + z0 * z0) - 1 / (R * R + z1 * z1));
  };
  check_emitter(emitter_render(dir, "cyl", "Shape \"cylinder\" \"float radius\" [1] \"float zmin\" [0] \"float zmax\" [1]"),
                cyl(1, 0, 1, 360), "cylinder");
  check_emitter(emitter_render(dir, "cylpart", "Shape \"cylinder\" \"float radius\" [1] \"float zmin\" [0.5] "
                                               "\"float zmax\" [1.5] \"float phimax\" [270]"),
                cyl(1, 0.5, 1.5, 270), "cylinder, z in [0.5, 1.5], phimax 270");
  // Non-uniform scale: world radius 2, z in [0, 1] (area exact via |det M| |M^-T n|).
  check_emitter(emitter_render(dir, "cylscaled", "Scale 2 2 0.5\nShape \"cylinder\" \"float radius\" [1] \"float zmin\" [0] \"float zmax\" [2]"),
                cyl(2, 0, 1, 360), "cylinder scaled 2 2 0.5");
  // Sphere zone z in [z0, z1] (>= 0) of radius R centred at the receiver:
  //   E = (phimax / 2pi) pi (z1^2 - z0^2) / R^2.
  check_emitter(emitter_render(dir, "zone", "Shape \"sphere\" \"float radius\" [1] \"float zmin\" [0] "
                                            "\"float zmax\" [0.6] \"float phimax\" [270]"),
                a * 0.75 * 0.36, "sphere zone z in [0, 0.6], phimax 270");
  // Annulus ri..R at height h: E = (phimax / 2pi) pi (R^2 / (h^2 + R^2) - ri^2 / (h^2 + ri^2)).
  check_emitter(emitter_render(dir, "annulus", "Shape \"disk\" \"float height\" [1] \"float radius\" [1] "
                                               "\"float innerradius\" [0.3] \"float phimax\" [180]"),
                a * 0.5 * (1.0 / 2.0 - 0.09 / 1.09), "annulus 0.3..1 at height 1, phimax 180");
  // A cone (tessellated) over the plane closes the hemisphere seen from its
  // base centre: E = pi, L = a, whatever the triangles. The camera is inside.
  check_emitter(emitter_render(dir, "cone", "Shape \"cone\" \"float radius\" [1] \"float height\" [1]", 0.4), a,
                "tessellated cone around the receiver");
}

// --------------------------------------------------- the manual's case -----

// The distant light's power (pi R^2 L over the scene disc) dwarfs the point
// light's; chosen by power alone the point light got about 1 % of the samples
// and the image sum's sd was 11.7 (5 % of it). Chosen half uniformly it gets
// over a quarter: the sd measured 1.28 (0.6 %); 2 % catches starvation.
TEST_CASE("sunlight beside the camera's illuminator: distant + point lights sum their irradiances, neither starved") {
  TempDir dir("sun");
  View v;
  v.res = 16;
  v.strata = 8;
  const glm::dvec3 lp(0.35, -0.25, 1.2);
  const double I = 10.0, Ls = 2.0;
  const glm::dvec3 sd = glm::normalize(glm::dvec3(0.3, 0.2, -1.0));  // the direction sunlight travels
  std::string body = "LightSource \"point\" \"point from\" [" + num(lp.x) + " " + num(lp.y) + " " + num(lp.z) +
                     "] \"spectrum I\" [300 10 1100 10]\n"
                     "LightSource \"distant\" \"point from\" [0 0 0] \"point to\" [0.3 0.2 -1] \"spectrum L\" [300 2 1100 2]";
  auto i1 = render_L(dir, "s1", scene(v, body), "--seed 1");
  auto i2 = render_L(dir, "s2", scene(v, body), "--seed 2");
  double sum = 0, expected = 0, var = 0;
  for (int j = 0; j < v.res; ++j)
    for (int i = 0; i < v.res; ++i) {
      int id = j * v.res + i;
      sum += 0.5 * (i1[id] + i2[id]);
      var += 0.25 * std::pow(double(i1[id]) - i2[id], 2);  // var of the two-seed mean: (I1 - I2)^2 / 4
      expected += pixel_mean(v, i, j, [&](double x, double y) {
        return point_radiance(v.kd, lp, I, x, y) + v.kd / kPi * Ls * -sd.z;
      });
    }
  MESSAGE("image sum " << sum << " expected " << expected << " (sd " << std::sqrt(var) << ")");
  CHECK(std::abs(sum - expected) < 5 * std::sqrt(var) + 1e-3 * expected);
  CHECK(std::sqrt(var) < 0.02 * expected);
}

// -------------------------------------------------------------- errors -----

TEST_CASE("light map errors: a missing file is file:line:col: error: cannot open image, exit 2; bad fov") {
  TempDir dir("lerr");
  View v;
  v.res = 4;
  for (const char* type : {"goniometric", "projection", "infinite"}) {
    std::string sp = dir.write(std::string(type) + ".pbrt",
                               scene(v, std::string("LightSource \"") + type + "\" \"string mapname\" \"missing.exr\""));
    Run r = run_tof("--quiet --outfile '" + dir.file("x.exr") + "' '" + sp + "'");
    CHECK(r.code == 2);
    CHECK_MESSAGE(has(r.out, sp + ":8:"), r.out);
    CHECK_MESSAGE(has(r.out, "error: cannot open image"), r.out);
    CHECK_MESSAGE(has(r.out, "missing.exr"), r.out);
  }
  std::string sp = dir.write("fov.pbrt", scene(v, "LightSource \"projection\" \"float fov\" [180]"));
  Run r = run_tof("--quiet --outfile '" + dir.file("x.exr") + "' '" + sp + "'");
  CHECK(r.code == 2);
  CHECK_MESSAGE(has(r.out, "error: \"fov\" must be in (0, 180)"), r.out);
}

// ------------------------------------------------------------ spot light ---

// A spot light of intensity I at height 1 above a Lambertian plane (Kd 0.5),
// pointing straight down, coneangle 30, conedeltaangle 10 (pbrt: full
// intensity inside 20 degrees, delta^4 falloff in cos theta out to 30). An
// orthographic camera looks down at the plane, so each pixel averages
// L(r) = Kd / pi * I * falloff(theta) * cos^3(theta) / h^2 over its square,
// tan(theta) = r / h. The test integrates that over each pixel with 16 x 16
// midpoints, the render uses 16 x 16 jittered stratified samples. Inside the
// falloff ring the function changes by up to 30 % across a pixel; a trial
// run of this setup put the render within 0.9 % of the quadrature everywhere,
// so 2 % (plus 2e-4 absolute, for the pixels at the cone's edge) bounds it.
// A falloff from the default conedeltaangle (5) would be off by up to 60 %.
TEST_CASE("spot light: coneangle and conedeltaangle give pbrt's falloff, per pixel") {
  TempDir dir("spot");
  const int res = 24;
  const double half = 0.8, I = 3.0, Kd = 0.5;
  const double cos_total = std::cos(30.0 * kPi / 180.0), cos_start = std::cos(20.0 * kPi / 180.0);
  std::string scene = "LookAt 0 0 5  0 0 0  0 1 0\nCamera \"orthographic\" \"float screenwindow\" [-" + num(half) + " " +
                      num(half) + " -" + num(half) + " " + num(half) + "]\n" +
                      "Film \"image\" \"integer xresolution\" [" + std::to_string(res) + "] \"integer yresolution\" [" +
                      std::to_string(res) + "]\nSampler \"stratified\" \"integer xsamples\" [16] \"integer ysamples\" [16] \"bool jitter\" \"true\"\n"
                      "SurfaceIntegrator \"directlighting\"\nWorldBegin\n"
                      "LightSource \"spot\" \"point from\" [0 0 1] \"point to\" [0 0 0] \"float coneangle\" [30] "
                      "\"float conedeltaangle\" [10] \"spectrum I\" [300 " + num(I) + " 1100 " + num(I) + "]\n"
                      "Material \"matte\" \"spectrum Kd\" [300 " + num(Kd) + " 1100 " + num(Kd) + "]\n"
                      "Shape \"trianglemesh\" \"integer indices\" [0 1 2 0 2 3] \"point P\" [-5 -5 0  5 -5 0  5 5 0  -5 5 0]\n"
                      "WorldEnd\n";
  auto L = render_L(dir, "spot", scene);
  REQUIRE(L.size() == size_t(res * res));
  auto radiance = [&](double x, double y) {
    double r2 = x * x + y * y, c = 1.0 / std::sqrt(1.0 + r2);  // cos theta, h = 1
    if (c < cos_total) return 0.0;
    double f = 1.0;
    if (c < cos_start) f = std::pow((c - cos_total) / (cos_start - cos_total), 4);
    return Kd / kPi * I * f * c * c * c;
  };
  const double px = 2 * half / res;
  int inside = 0, ring = 0, dark = 0;
  double worst = 0;
  for (int j = 0; j < res; ++j)
    for (int i = 0; i < res; ++i) {
      // The plane point of raster (i, j) up to the axis flips, which this
      // radial function does not see.
      double x0 = -half + i * px, y0 = -half + j * px, e = 0;
      for (int a = 0; a < 16; ++a)
        for (int b = 0; b < 16; ++b) e += radiance(x0 + (a + 0.5) * px / 16, y0 + (b + 0.5) * px / 16);
      e /= 256;
      double got = L[size_t(j) * res + i];
      double err = std::abs(got - e);
      worst = std::max(worst, err / (e + 1e-4));
      if (err > 0.02 * e + 2e-4) FAIL_CHECK("pixel " << i << "," << j << ": " << got << " vs " << e);
      double rc = std::hypot(x0 + px / 2, y0 + px / 2), c = 1 / std::sqrt(1 + rc * rc);
      inside += c > cos_start;
      ring += c < cos_start && c > cos_total;
      dark += c < cos_total;
    }
  MESSAGE("spot: worst relative error " << worst << " over " << inside << " inner, " << ring << " falloff, " << dark << " dark pixels");
  CHECK(ring > 40);  // the falloff ring is well covered
  CHECK(inside > 40);
  CHECK(dark > 40);
}
