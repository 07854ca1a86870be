// Textures, mappings, bump mapping and the mix material, end to end: each
// case renders a small scene with the toftracer binary (film "image", the
// "L" channel = mean over the bands) and compares pixels with closed forms.
//
// Setup shared by the renders: an orthographic camera at z = 5 looking down
// at the origin (screen window [-1, 1]^2, pbrt's LookAt: raster x runs along
// world -x, raster y along world -y), a distant light along -z with L = pi,
// so a matte surface with reflectance Kd and normal n shows L = Kd n_z.
// Each pixel's expectation is the mean of the closed form over the pixel's
// square (8 x 8 midpoints, box filter); stratified 4 x 4 jitter leaves an
// error below (within-pixel sd) / sqrt(16), and tolerances are 5 of those
// plus 2e-3 absolute for float32 and the per-band clamp of RGB upsampling.
#include "film/exr_writer.h"
#include "flatten/flat_scene.h"
#include "flatten/spectrum.h"
#include "scene/scene.h"
#include "shared/texture_types.h"

#include "render_support.h"

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

using namespace tof_test;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kRes = 16;

std::string header(int res, const std::string& sampler = "\"stratified\" \"integer xsamples\" [4] \"integer ysamples\" [4]") {
  return "LookAt 0 0 5  0 0 0  0 1 0\nCamera \"orthographic\"\n"
         "Film \"image\" \"integer xresolution\" [" + std::to_string(res) + "] \"integer yresolution\" [" +
         std::to_string(res) + "]\nSampler " + sampler + "\n"
         "SurfaceIntegrator \"directlighting\" \"integer maxdepth\" [1]\nWorldBegin\n"
         "LightSource \"distant\" \"point from\" [0 0 1] \"point to\" [0 0 0] \"spectrum L\" [300 3.14159265358979 1100 3.14159265358979]\n";
}

// The unit quad [-1, 1]^2 at height z with uv = ((x + 1) / 2, (y + 1) / 2).
std::string quad(double z = 0.0) {
  std::string zs = std::to_string(z);
  return "Shape \"trianglemesh\" \"point P\" [-1 -1 " + zs + "  1 -1 " + zs + "  1 1 " + zs + "  -1 1 " + zs +
         "] \"integer indices\" [0 1 2 0 2 3] \"float uv\" [0 0 1 0 1 1 0 1]\n";
}

struct Rendered {
  int code = -1;
  std::string log;
  tof::ExrImage im;
  const std::vector<float>& L() const {
    for (const auto& c : im.channels)
      if (c.name == "L") return c.data;
    static std::vector<float> none;
    return none;
  }
};

Rendered render(const TempDir& dir, const std::string& name, const std::string& scene, const std::string& extra = "") {
  std::string sp = dir.write(name + ".pbrt", scene + "WorldEnd\n"), out = dir.file(name + ".exr");
  Rendered r;
  Run run = run_tof("--quiet " + extra + " --outfile \"" + out + "\" \"" + sp + "\"");
  r.code = run.code;
  r.log = run.out;
  if (r.code == 0) r.im = tof::read_exr(out);
  return r;
}

// World point (x, y) seen through raster position (px, py).
void raster_to_world(double px, double py, int res, double& x, double& y) {
  x = -(-1.0 + 2.0 * px / res);
  y = 1.0 - 2.0 * py / res;
}

// Compares every pixel for which f is defined (f returns false where the
// closed form does not apply, e.g. off the sphere or across a texture edge).
int check_pixels(const Rendered& r, int res, const std::function<bool(double, double, double&)>& f,
                 const std::string& what, int* checked = nullptr) {
  REQUIRE_MESSAGE(r.code == 0, what, ":\n", r.log);
  const auto& L = r.L();
  REQUIRE(L.size() == size_t(res) * res);
  int bad = 0, n = 0;
  double worst = 0;
  for (int j = 0; j < res; ++j)
    for (int i = 0; i < res; ++i) {
      const int m = 8;
      double s = 0, s2 = 0;
      bool ok = true;
      for (int b = 0; b < m && ok; ++b)
        for (int a = 0; a < m && ok; ++a) {
          double x, y, v;
          raster_to_world(i + (a + 0.5) / m, j + (b + 0.5) / m, res, x, y);
          ok = f(x, y, v);
          s += v;
          s2 += v * v;
        }
      if (!ok) continue;
      ++n;
      double mean = s / (m * m), sd = std::sqrt(std::max(0.0, s2 / (m * m) - mean * mean));
      double got = L[size_t(j) * res + i], tol = 5 * sd / 4.0 + 2e-3;
      worst = std::max(worst, std::abs(got - mean));
      if (std::abs(got - mean) > tol && ++bad <= 5)
        MESSAGE(what << ": pixel (" << i << ", " << j << ") L = " << got << ", expected " << mean << " +- " << tol);
    }
  MESSAGE(what << ": " << n << " pixels checked, worst |error| " << worst);
  if (checked) *checked = n;
  CHECK(n > 0);
  CHECK(bad == 0);
  return bad;
}

double rgb_mean(double r, double g, double b) {
  tof::SpectrumDesc d;
  d.kind = tof::SpectrumDesc::Kind::RGB;
  d.rgb = glm::dvec3(r, g, b);
  return tof::spectrum_mean(d, 400.0, 1000.0, tof::SpectrumUse::Reflectance);
}

std::string flat(double v) { return "[300 " + std::to_string(v) + " 1100 " + std::to_string(v) + "]"; }

// --- pbrt-v2's Perlin noise, for the procedural textures' references -------
const int kPerm[256] = {TOF_NOISE_PERM};
float grad(int x, int y, int z, float dx, float dy, float dz) {
  int h = kPerm[(kPerm[(kPerm[x & 255] + y) & 255] + z) & 255] & 15;
  float u = h < 8 || h == 12 || h == 13 ? dx : dy, v = h < 4 || h == 12 || h == 13 ? dy : dz;
  return ((h & 1) ? -u : u) + ((h & 2) ? -v : v);
}
float weight(float t) { return 6 * t * t * t * t * t - 15 * t * t * t * t + 10 * t * t * t; }
float lerp(float t, float a, float b) { return (1 - t) * a + t * b; }
float noise(float x, float y, float z) {
  int ix = int(std::floor(x)), iy = int(std::floor(y)), iz = int(std::floor(z));
  float dx = x - ix, dy = y - iy, dz = z - iz;
  ix &= 255, iy &= 255, iz &= 255;
  float wx = weight(dx), wy = weight(dy), wz = weight(dz);
  float x00 = lerp(wx, grad(ix, iy, iz, dx, dy, dz), grad(ix + 1, iy, iz, dx - 1, dy, dz));
  float x10 = lerp(wx, grad(ix, iy + 1, iz, dx, dy - 1, dz), grad(ix + 1, iy + 1, iz, dx - 1, dy - 1, dz));
  float x01 = lerp(wx, grad(ix, iy, iz + 1, dx, dy, dz - 1), grad(ix + 1, iy, iz + 1, dx - 1, dy, dz - 1));
  float x11 = lerp(wx, grad(ix, iy + 1, iz + 1, dx, dy - 1, dz - 1), grad(ix + 1, iy + 1, iz + 1, dx - 1, dy - 1, dz - 1));
  return lerp(wz, lerp(wy, x00, x10), lerp(wy, x01, x11));
}
float fbm(float x, float y, float z, float omega, int octaves, bool turbulence) {
  float sum = 0, lambda = 1, o = 1;
  for (int i = 0; i < octaves; ++i) {
    float n = noise(lambda * x, lambda * y, lambda * z);
    sum += o * (turbulence ? std::fabs(n) : n);
    lambda *= 1.99f;
    o *= omega;
  }
  return sum;
}

}  // namespace

TEST_CASE("uv texture, uv mapping scale/offset, and the uv of triangles") {
  TempDir dir("tex_uv");
  auto r = render(dir, "uv", header(kRes) + "Texture \"t\" \"spectrum\" \"uv\"\nMaterial \"matte\" \"texture Kd\" \"t\"\n" + quad());
  check_pixels(r, kRes, [](double x, double y, double& v) {
    v = rgb_mean((x + 1) / 2, (y + 1) / 2, 0.0);
    return true;
  }, "uv texture");
  // uscale 2, vdelta 0.25: (frac(2u), frac(v + 0.25)); pixels across a wrap are skipped.
  auto r2 = render(dir, "uv2", header(kRes) + "Texture \"t\" \"spectrum\" \"uv\" \"float uscale\" [2] \"float vdelta\" [0.25]\n"
                                              "Material \"matte\" \"texture Kd\" \"t\"\n" + quad());
  check_pixels(r2, kRes, [](double x, double y, double& v) {
    double s = 2 * (x + 1) / 2, t = (y + 1) / 2 + 0.25;
    double fs = s - std::floor(s), ft = t - std::floor(t);
    if (fs < 0.02 || fs > 0.98 || ft < 0.02 || ft > 0.98) return false;
    v = rgb_mean(fs, ft, 0.0);
    return true;
  }, "uv texture, uscale 2 vdelta 0.25");
  // A mesh without uv: pbrt's (0,0), (1,0), (1,1) per triangle; the first
  // triangle (-1,-1) (1,-1) (1,1) then has u = (x + 1) / 2, v = (y + 1) / 2.
  auto r3 = render(dir, "uv3", header(kRes) + "Texture \"t\" \"spectrum\" \"uv\"\nMaterial \"matte\" \"texture Kd\" \"t\"\n"
                   "Shape \"trianglemesh\" \"point P\" [-1 -1 0  1 -1 0  1 1 0] \"integer indices\" [0 1 2]\n");
  check_pixels(r3, kRes, [](double x, double y, double& v) {
    if (y > x - 0.15) return false;
    v = rgb_mean((x + 1) / 2, (y + 1) / 2, 0.0);
    return true;
  }, "default triangle uv");
}

TEST_CASE("checkerboard 2D and 3D: L = Kd of the check, away from the edges") {
  TempDir dir("tex_checker");
  auto r = render(dir, "c2", header(kRes) +
                  "Texture \"c\" \"spectrum\" \"checkerboard\" \"float uscale\" [4] \"float vscale\" [4] "
                  "\"spectrum tex1\" " + flat(0.2) + " \"spectrum tex2\" " + flat(0.7) + " \"string aamode\" \"none\"\n"
                  "Material \"matte\" \"texture Kd\" \"c\"\n" + quad());
  check_pixels(r, kRes, [](double x, double y, double& v) {
    double s = 4 * (x + 1) / 2, t = 4 * (y + 1) / 2;
    if (std::fabs(s - std::round(s)) < 0.02 || std::fabs(t - std::round(t)) < 0.02) return false;
    v = (int(std::floor(s)) + int(std::floor(t))) % 2 == 0 ? 0.2 : 0.7;
    return true;
  }, "checkerboard 2D");
  // 3D: the texture's CTM (Scale 2) maps the point: checks of side 0.5.
  auto r3 = render(dir, "c3", header(kRes) +
                   "AttributeBegin\nScale 2 2 2\nTexture \"c\" \"float\" \"checkerboard\" \"integer dimension\" [3] "
                   "\"float tex1\" [0.3] \"float tex2\" [0.9]\nAttributeEnd\n"
                   "Texture \"k\" \"spectrum\" \"mix\" \"spectrum tex1\" " + flat(0.0) + " \"spectrum tex2\" " + flat(1.0) +
                   " \"texture amount\" \"c\"\nMaterial \"matte\" \"texture Kd\" \"k\"\n" + quad(0.25));
  check_pixels(r3, kRes, [](double x, double y, double& v) {
    double s = 2 * x, t = 2 * y;
    if (std::fabs(s - std::round(s)) < 0.02 || std::fabs(t - std::round(t)) < 0.02) return false;
    v = (int(std::floor(s)) + int(std::floor(t)) + 0) % 2 == 0 ? 0.3 : 0.9;
    return true;
  }, "checkerboard 3D (float, through a mix)");
}

TEST_CASE("scale, mix and bilerp nest: Kd = (1 - u) 0.2 + u (0.5 * 0.8)") {
  TempDir dir("tex_nest");
  auto r = render(dir, "nest", header(kRes) +
                  "Texture \"a\" \"float\" \"bilerp\" \"float v00\" [0] \"float v01\" [0] \"float v10\" [1] \"float v11\" [1]\n"
                  "Texture \"half\" \"spectrum\" \"constant\" \"spectrum value\" " + flat(0.5) + "\n"
                  "Texture \"s\" \"spectrum\" \"scale\" \"texture tex1\" \"half\" \"spectrum tex2\" " + flat(0.8) + "\n"
                  "Texture \"m\" \"spectrum\" \"mix\" \"spectrum tex1\" " + flat(0.2) + " \"texture tex2\" \"s\" \"texture amount\" \"a\"\n"
                  "Material \"matte\" \"texture Kd\" \"m\"\n" + quad());
  check_pixels(r, kRes, [](double x, double, double& v) {
    double u = (x + 1) / 2;
    v = (1 - u) * 0.2 + u * 0.4;
    return true;
  }, "scale / mix / bilerp");
}

namespace {
void write_pfm(const std::string& path, int w, int h, const std::vector<float>& rgb_top_first) {
  std::ofstream f(path, std::ios::binary);
  f << "PF\n" << w << " " << h << "\n-1.0\n";
  for (int y = h - 1; y >= 0; --y) f.write(reinterpret_cast<const char*>(&rgb_top_first[size_t(y) * w * 3]), w * 3 * 4);
}
void write_tga(const std::string& path, int w, int h, const std::vector<uint8_t>& rgb_top_first) {
  std::ofstream f(path, std::ios::binary);
  uint8_t hd[18] = {0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, uint8_t(w), uint8_t(w >> 8), uint8_t(h), uint8_t(h >> 8), 24, 0x20};
  f.write(reinterpret_cast<const char*>(hd), 18);
  for (size_t i = 0; i < rgb_top_first.size(); i += 3) {
    char bgr[3] = {char(rgb_top_first[i + 2]), char(rgb_top_first[i + 1]), char(rgb_top_first[i])};
    f.write(bgr, 3);
  }
}
}  // namespace

TEST_CASE("imagemap: PFM texels (bilinear, clamp) and an 8-bit TGA with pbrt-v2 gamma") {
  TempDir dir("tex_image");
  // 4 x 4 RGB, quadrants of four colours; row 0 (top of the file) is t = 0.
  const float q[4][3] = {{0.8f, 0.4f, 0.2f}, {0.1f, 0.5f, 0.9f}, {0.3f, 0.3f, 0.3f}, {0.6f, 0.6f, 0.1f}};
  std::vector<float> px(4 * 4 * 3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x)
      for (int c = 0; c < 3; ++c) px[(y * 4 + x) * 3 + c] = q[(y < 2 ? 0 : 2) + (x < 2 ? 0 : 1)][c];
  write_pfm(dir.file("quad.pfm"), 4, 4, px);
  auto texel = [&](int x, int y, int c) {
    x = std::clamp(x, 0, 3), y = std::clamp(y, 0, 3);
    return double(px[(y * 4 + x) * 3 + c]);
  };
  auto bilinear = [&](double s, double t, int c) {  // pbrt-v2 MIPMap::triangle at level 0
    double fs = s * 4 - 0.5, ft = t * 4 - 0.5;
    int s0 = int(std::floor(fs)), t0 = int(std::floor(ft));
    double ds = fs - s0, dt = ft - t0;
    return (1 - ds) * (1 - dt) * texel(s0, t0, c) + (1 - ds) * dt * texel(s0, t0 + 1, c) +
           ds * (1 - dt) * texel(s0 + 1, t0, c) + ds * dt * texel(s0 + 1, t0 + 1, c);
  };
  auto r = render(dir, "pfm", header(kRes) +
                  "Texture \"im\" \"spectrum\" \"imagemap\" \"string filename\" \"quad.pfm\" \"string wrap\" \"clamp\" "
                  "\"float maxanisotropy\" [8] \"bool trilinear\" \"false\"\n"
                  "Material \"matte\" \"texture Kd\" \"im\"\n" + quad());
  check_pixels(r, kRes, [&](double x, double y, double& v) {
    double s = (x + 1) / 2, t = (y + 1) / 2;
    v = rgb_mean(bilinear(s, t, 0), bilinear(s, t, 1), bilinear(s, t, 2));
    return true;
  }, "PFM imagemap");
  // "scale" 0.5 and "float gamma" 2: texel = (0.5 v)^2 (pbrt-v2 convertIn);
  // a float texture takes the luminance y of the texel.
  std::vector<uint8_t> tga(2 * 2 * 3, 0);
  const uint8_t code[4] = {51, 102, 204, 255};
  for (int i = 0; i < 4; ++i) tga[i * 3] = tga[i * 3 + 1] = tga[i * 3 + 2] = code[i];
  write_tga(dir.file("g.tga"), 2, 2, tga);
  auto r2 = render(dir, "tga", header(kRes) +
                   "Texture \"g\" \"float\" \"imagemap\" \"string filename\" \"g.tga\" \"float scale\" [0.5] \"float gamma\" [2] "
                   "\"string wrap\" \"clamp\"\n"
                   "Texture \"k\" \"spectrum\" \"mix\" \"spectrum tex1\" " + flat(0.0) + " \"spectrum tex2\" " + flat(1.0) +
                   " \"texture amount\" \"g\"\nMaterial \"matte\" \"texture Kd\" \"k\"\n" + quad());
  auto g = [&](int x, int y) {
    x = std::clamp(x, 0, 1), y = std::clamp(y, 0, 1);
    double v = 0.5 * code[y * 2 + x] / 255.0 * (0.212671 + 0.715160 + 0.072169);
    return v * v;
  };
  check_pixels(r2, kRes, [&](double x, double y, double& v) {
    double fs = (x + 1) / 2 * 2 - 0.5, ft = (y + 1) / 2 * 2 - 0.5;
    int s0 = int(std::floor(fs)), t0 = int(std::floor(ft));
    double ds = fs - s0, dt = ft - t0;
    v = (1 - ds) * (1 - dt) * g(s0, t0) + (1 - ds) * dt * g(s0, t0 + 1) + ds * (1 - dt) * g(s0 + 1, t0) + ds * dt * g(s0 + 1, t0 + 1);
    return true;
  }, "TGA float imagemap, scale 0.5 gamma 2");
}

TEST_CASE("mappings on a sphere: spherical, cylindrical, planar, and the sphere's own (u, v)") {
  TempDir dir("tex_sphere");
  // bilerp with v10 = v11 = 1 is s; with v01 = v11 = 1 it is t. Seen from
  // +z, the unit sphere's point (x, y, z = sqrt(1 - x^2 - y^2)) has L = Kd z.
  auto scene = [&](const std::string& map, bool use_t) {
    std::string one = flat(1.0), zero = flat(0.0);
    return header(kRes) + "Texture \"b\" \"spectrum\" \"bilerp\" " + map + " \"spectrum v00\" " + zero +
           " \"spectrum v01\" " + (use_t ? one : zero) + " \"spectrum v10\" " + (use_t ? zero : one) +
           " \"spectrum v11\" " + one + "\nMaterial \"matte\" \"texture Kd\" \"b\"\nShape \"sphere\" \"float radius\" [1]\n";
  };
  auto on_sphere = [](double x, double y, double& z) {
    double r2 = x * x + y * y;
    if (r2 > 0.9) return false;
    z = std::sqrt(1 - r2);
    return true;
  };
  auto r1 = render(dir, "spherical", scene("\"string mapping\" \"spherical\"", false));
  check_pixels(r1, kRes, [&](double x, double y, double& v) {
    double z;
    if (!on_sphere(x, y, z)) return false;
    v = std::acos(z) / kPi * z;  // s = theta / pi
    return true;
  }, "spherical mapping");
  auto r2 = render(dir, "cylindrical", scene("\"string mapping\" \"cylindrical\"", true));
  check_pixels(r2, kRes, [&](double x, double y, double& v) {
    double z;
    if (!on_sphere(x, y, z)) return false;
    v = z * z;  // t = z of the normalised point
    return true;
  }, "cylindrical mapping");
  auto r3 = render(dir, "planar", scene("\"string mapping\" \"planar\" \"vector v1\" [0.5 0 0] \"float udelta\" [0.5]", false));
  check_pixels(r3, kRes, [&](double x, double y, double& v) {
    double z;
    if (!on_sphere(x, y, z)) return false;
    v = (0.5 + 0.5 * x) * z;
    return true;
  }, "planar mapping");
  auto r4 = render(dir, "sphere_uv", scene("", true));
  check_pixels(r4, kRes, [&](double x, double y, double& v) {
    double z;
    if (!on_sphere(x, y, z)) return false;
    v = (1 - std::acos(z) / kPi) * z;  // pbrt's sphere v = (theta - pi) / (0 - pi)
    return true;
  }, "sphere (u, v)");
}

TEST_CASE("bump mapping: a displacement a u on a quad tilts the normal by atan(a / |dp/du|)") {
  TempDir dir("tex_bump");
  // dp/du = (2, 0, 0), dp/dv = (0, 2, 0); d = a u gives dp/du' = (2, 0, a),
  // n' = (-a, 0, 2) / |.|. With a = 2 tan 20 deg, n' is tilted 20 deg toward
  // -x; a light from 30 deg toward +x then gives L = Kd cos 50 deg (flat:
  // Kd cos 30 deg).
  const double a = 2 * std::tan(20 * kPi / 180), th = 30 * kPi / 180;
  std::string light = "LightSource \"distant\" \"point from\" [" + std::to_string(std::sin(th)) + " 0 " +
                      std::to_string(std::cos(th)) + "] \"point to\" [0 0 0] \"spectrum L\" [300 3.14159265358979 1100 3.14159265358979]\n";
  std::string hdr = header(kRes);
  hdr = hdr.substr(0, hdr.find("LightSource")) + light;
  auto r = render(dir, "bump", hdr +
                  "Texture \"d\" \"float\" \"bilerp\" \"float v00\" [0] \"float v01\" [0] \"float v10\" [" + std::to_string(a) +
                  "] \"float v11\" [" + std::to_string(a) + "]\nMaterial \"matte\" \"spectrum Kd\" " + flat(0.5) +
                  " \"texture bumpmap\" \"d\"\n" + quad());
  check_pixels(r, kRes, [&](double, double, double& v) {
    v = 0.5 * std::cos(50 * kPi / 180);
    return true;
  }, "bumped quad");
  CHECK(!has(r.log, "bump mapping is not supported"));
  auto flat_r = render(dir, "flat", hdr + "Material \"matte\" \"spectrum Kd\" " + flat(0.5) + "\n" + quad());
  check_pixels(flat_r, kRes, [&](double, double, double& v) {
    v = 0.5 * std::cos(th);
    return true;
  }, "flat quad");
}


TEST_CASE("bump mapping in millimetres: --scene-unit mm converts the displacement, the tilt stays") {
  // The quad, camera and displacement of the case above, every length x 1000
  // and read with --scene-unit mm: the world is the metre scene, so the
  // bumped normal is tilted 20 deg again (L = Kd cos 50 deg). Left in scene
  // units, the displacement would be 1000x too steep (L = Kd cos ~89.9 deg).
  TempDir dir("tex_bump_mm");
  const double a = 2 * std::tan(20 * kPi / 180), th = 30 * kPi / 180;
  std::string scene =
      "LookAt 0 0 5000  0 0 0  0 1 0\nCamera \"orthographic\"\n"
      "Film \"image\" \"integer xresolution\" [" + std::to_string(kRes) + "] \"integer yresolution\" [" +
      std::to_string(kRes) + "]\nSampler \"stratified\" \"integer xsamples\" [4] \"integer ysamples\" [4]\n"
      "SurfaceIntegrator \"directlighting\" \"integer maxdepth\" [1]\nWorldBegin\n"
      "LightSource \"distant\" \"point from\" [" + std::to_string(std::sin(th)) + " 0 " + std::to_string(std::cos(th)) +
      "] \"point to\" [0 0 0] \"spectrum L\" [300 3.14159265358979 1100 3.14159265358979]\n"
      "Texture \"d\" \"float\" \"bilerp\" \"float v00\" [0] \"float v01\" [0] \"float v10\" [" +
      std::to_string(1000 * a) + "] \"float v11\" [" + std::to_string(1000 * a) + "]\n"
      "Material \"matte\" \"spectrum Kd\" " + flat(0.5) + " \"texture bumpmap\" \"d\"\n"
      "Shape \"trianglemesh\" \"point P\" [-1000 -1000 0  1000 -1000 0  1000 1000 0  -1000 1000 0] "
      "\"integer indices\" [0 1 2 0 2 3] \"float uv\" [0 0 1 0 1 1 0 1]\n";
  auto r = render(dir, "bump_mm", scene, "--scene-unit mm");
  check_pixels(r, kRes, [&](double, double, double& v) {
    v = 0.5 * std::cos(50 * kPi / 180);
    return true;
  }, "bumped quad in mm");
}
TEST_CASE("mix material: amount 0.25 weights namedmaterial1 (pbrt-v2), unbiased on average") {
  TempDir dir("tex_mix");
  const int res = 16, spp = 64;
  auto r = render(dir, "mix", header(res, "\"random\" \"integer pixelsamples\" [64]") +
                  "MakeNamedMaterial \"dark\" \"string type\" \"matte\" \"spectrum Kd\" " + flat(0.2) + "\n"
                  "MakeNamedMaterial \"light\" \"string type\" \"matte\" \"spectrum Kd\" " + flat(0.8) + "\n"
                  "Material \"mix\" \"string namedmaterial1\" \"dark\" \"string namedmaterial2\" \"light\" \"spectrum amount\" " +
                  flat(0.25) + "\n" + quad());
  REQUIRE_MESSAGE(r.code == 0, r.log);
  // Each sample is 0.2 or 0.8 (probabilities 0.25, 0.75): mean 0.65, sd
  // 0.6 sqrt(0.25 * 0.75) = 0.26 per sample; over 16384 samples the mean's
  // sd is 0.002: accept 5 of those.
  const auto& L = r.L();
  double sum = 0;
  for (float v : L) sum += v;
  double mean = sum / L.size(), sd = 0.6 * std::sqrt(0.25 * 0.75) / std::sqrt(double(res * res * spp));
  MESSAGE("mix: mean L " << mean << ", expected 0.65 +- " << 5 * sd);
  CHECK(std::abs(mean - 0.65) < 5 * sd + 1e-4);
  // Every pixel lies between the two materials (64 samples: within 5 sd of 0.65).
  for (float v : L) CHECK(std::abs(v - 0.65) < 5 * 0.26 / 8);
}

TEST_CASE("fbm, wrinkled and windy follow pbrt-v2's noise; marble and dots render") {
  TempDir dir("tex_noise");
  // The plane z = 0.37; 3D textures see the world point. Kd = 0.5 + 0.2 f
  // stays positive (a negative Kd would switch the lobe off).
  auto scene = [&](const std::string& tex) {
    return header(kRes) + "Texture \"f\" \"float\" " + tex + "\n"
           "Texture \"k\" \"spectrum\" \"mix\" \"spectrum tex1\" " + flat(0.5) + " \"spectrum tex2\" " + flat(0.7) +
           " \"texture amount\" \"f\"\nMaterial \"matte\" \"texture Kd\" \"k\"\n" + quad(0.37);
  };
  struct Case {
    const char* tex;
    std::function<float(float, float, float)> f;
  };
  std::vector<Case> cases = {
      {"\"fbm\" \"integer octaves\" [6] \"float roughness\" [0.6]",
       [](float x, float y, float z) { return fbm(x, y, z, 0.6f, 6, false); }},
      // 40 octaves rendered black ((int)floor overflowed past 2^31 into NaN);
      // octaves past ~25 have no fraction left in float and add 0, so 40
      // saturates at the 30-octave sum (the rest is below 0.6^30 / 0.4 = 6e-7).
      {"\"fbm\" \"integer octaves\" [40] \"float roughness\" [0.6]",
       [](float x, float y, float z) { return fbm(x, y, z, 0.6f, 30, false); }},
      {"\"wrinkled\"", [](float x, float y, float z) { return fbm(x, y, z, 0.5f, 8, true); }},
      {"\"windy\"", [](float x, float y, float z) {
         return std::fabs(fbm(0.1f * x, 0.1f * y, 0.1f * z, 0.5f, 3, false)) * fbm(x, y, z, 0.5f, 6, false);
       }},
  };
  for (const auto& c : cases) {
    auto r = render(dir, "noise", scene(c.tex));
    check_pixels(r, kRes, [&](double x, double y, double& v) {
      v = 0.5 + 0.2 * c.f(float(x), float(y), 0.37f);
      return true;
    }, c.tex);
  }
  {
    // More than 64 octaves: clamped to 64, said out loud.
    auto r = render(dir, "many", scene("\"fbm\" \"integer octaves\" [100]"));
    REQUIRE_MESSAGE(r.code == 0, r.log);
    CHECK_MESSAGE(has(r.log, "warning: \"octaves\" 100 is clamped to 64"), r.log);
    auto n = render(dir, "neg", scene("\"fbm\" \"integer octaves\" [-1]"));
    CHECK(n.code == 2);
    CHECK_MESSAGE(has(n.log, "error: \"octaves\" must be >= 0 (got -1)"), n.log);
  }
  for (const char* t : {"\"marble\" \"float scale\" [2]", "\"dots\" \"float uscale\" [4] \"float vscale\" [4]"}) {
    auto r = render(dir, "m", header(kRes) + "Texture \"k\" \"spectrum\" " + t + "\nMaterial \"matte\" \"texture Kd\" \"k\"\n" + quad(0.37));
    REQUIRE_MESSAGE(r.code == 0, r.log);
    double lo = 1e9, hi = -1e9;
    for (float v : r.L()) {
      CHECK(std::isfinite(v));
      lo = std::min(lo, double(v));
      hi = std::max(hi, double(v));
    }
    MESSAGE(std::string(t) << ": L in [" << lo << ", " << hi << "]");
    CHECK(lo >= 0.0);
    CHECK(hi <= 1.5);
    CHECK(hi > lo);  // it varies
  }
}

TEST_CASE("scenes without textures compile the texture code out") {
  auto defines = [](const std::string& text) { return feature_defines(text); };
  std::string plain = header(8) + "Material \"matte\" \"spectrum Kd\" " + flat(0.5) + "\n" + quad() + "WorldEnd\n";
  CHECK(!has(defines(plain), "TOF_HAS_TEXTURES"));
  // Constant textures fold on the host: still no texture code.
  std::string folded = header(8) + "Texture \"c\" \"spectrum\" \"scale\" \"spectrum tex1\" " + flat(0.5) +
                       " \"spectrum tex2\" " + flat(0.5) + "\nMaterial \"matte\" \"texture Kd\" \"c\"\n" + quad() + "WorldEnd\n";
  CHECK(!has(defines(folded), "TOF_HAS_TEXTURES"));
  std::string textured = header(8) + "Texture \"t\" \"spectrum\" \"uv\"\nMaterial \"matte\" \"texture Kd\" \"t\"\n" + quad() + "WorldEnd\n";
  CHECK(has(defines(textured), "TOF_HAS_TEXTURES"));
}

TEST_CASE("malformed texture input: clear errors with file:line:col, exit code 2") {
  TempDir dir("tex_err");
  auto run_scene = [&](const std::string& name, const std::string& body) {
    std::string sp = dir.write(name + ".pbrt", header(8) + body + quad() + "WorldEnd\n");
    return run_tof("--quiet --outfile \"" + dir.file(name + ".exr") + "\" \"" + sp + "\"");
  };
  auto missing = run_scene("missing", "Texture \"im\" \"spectrum\" \"imagemap\" \"string filename\" \"nope.png\"\n"
                                      "Material \"matte\" \"texture Kd\" \"im\"\n");
  CHECK(missing.code == 2);
  CHECK_MESSAGE(has(missing.out, "missing.pbrt:8:"), missing.out);
  CHECK_MESSAGE(has(missing.out, "error: cannot open image"), missing.out);
  auto unknown = run_scene("unknown", "Texture \"t\" \"spectrum\" \"plaid\"\nMaterial \"matte\" \"texture Kd\" \"t\"\n");
  CHECK(unknown.code == 2);
  CHECK_MESSAGE(has(unknown.out, "unknown.pbrt:8:"), unknown.out);
  CHECK_MESSAGE(has(unknown.out, "plaid"), unknown.out);
  auto ptex = run_scene("ptex", "Texture \"t\" \"spectrum\" \"ptex\" \"string filename\" \"x.ptx\"\nMaterial \"matte\" \"texture Kd\" \"t\"\n");
  CHECK(ptex.code == 2);
  CHECK_MESSAGE(has(ptex.out, "error: texture class \"ptex\" is not supported"), ptex.out);
  auto undefined = run_scene("undef", "Material \"matte\" \"texture Kd\" \"nothere\"\n");
  CHECK(undefined.code == 2);
  CHECK_MESSAGE(has(undefined.out, "spectrum texture \"nothere\" is not defined"), undefined.out);
  auto mapping = run_scene("mapping", "Texture \"t\" \"spectrum\" \"uv\" \"string mapping\" \"conical\"\nMaterial \"matte\" \"texture Kd\" \"t\"\n");
  CHECK(mapping.code == 2);
  CHECK_MESSAGE(has(mapping.out, "unknown texture mapping \"conical\""), mapping.out);
  auto mix = run_scene("mix", "Material \"mix\" \"string namedmaterial1\" \"a\" \"string namedmaterial2\" \"b\"\n");
  CHECK(mix.code == 2);
  CHECK_MESSAGE(has(mix.out, "named material \"a\" is not defined"), mix.out);
  auto cycle = run_scene("cycle", "MakeNamedMaterial \"m\" \"string type\" \"mix\" \"string namedmaterial1\" \"m\" "
                                  "\"string namedmaterial2\" \"m\"\nNamedMaterial \"m\"\n");
  CHECK(cycle.code == 2);
  CHECK_MESSAGE(has(cycle.out, "mix materials nest more than"), cycle.out);
}

TEST_CASE("RGB texels are upsampled on the device exactly as constant rgb colours on the host") {
  // A 1x1 PFM texture of colour c against "rgb Kd" c: both go through
  // shared/rgb_spectrum.h (sigmoid polynomials), so R, G, B and L agree to
  // float rounding; a saturated, a pale and an above-1 colour.
  TempDir dir("tex_rgb_same");
  for (auto c : {std::array<float, 3>{0.8f, 0.1f, 0.05f}, std::array<float, 3>{0.3f, 0.6f, 0.9f},
                 std::array<float, 3>{1.5f, 0.7f, 0.2f}}) {
    write_pfm(dir.file("c.pfm"), 1, 1, {c[0], c[1], c[2]});
    const std::string rgb = std::to_string(c[0]) + " " + std::to_string(c[1]) + " " + std::to_string(c[2]);
    auto tex = render(dir, "tex", header(4) + "Texture \"c\" \"spectrum\" \"imagemap\" \"string filename\" \"c.pfm\"\n"
                                              "Material \"matte\" \"texture Kd\" \"c\"\n" + quad());
    auto con = render(dir, "con", header(4) + "Material \"matte\" \"rgb Kd\" [" + rgb + "]\n" + quad());
    REQUIRE_MESSAGE(tex.code == 0, tex.log);
    REQUIRE_MESSAGE(con.code == 0, con.log);
    REQUIRE(tex.im.channels.size() == con.im.channels.size());
    for (size_t k = 0; k < tex.im.channels.size(); ++k) {
      CAPTURE(tex.im.channels[k].name);
      const float a = tex.im.channels[k].data[5], e = con.im.channels[k].data[5];
      CHECK(a == doctest::Approx(e).epsilon(1e-5));
      CHECK(e > 0.0f);
    }
  }
}
