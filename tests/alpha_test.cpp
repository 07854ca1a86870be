// Alpha cut-outs on triangle meshes (pbrt's "alpha" and pbrt-v3's
// "shadowalpha"; host/flatten/flatten_shapes.cpp, kernels/common/alpha.cl),
// end to end: each case renders a small scene with the toftracer binary (film
// "image", channel "L" = mean over the bands) and compares pixels with closed
// forms.
//
// Setup: an orthographic camera at z = 5 looking down at the origin (screen
// [-1, 1]^2; raster x runs along world -x, raster y along world -y), a matte
// floor at z = 0 (Kd 0.25, [-4, 4]^2) and a matte quad at z = 1 (Kd 0.75),
// directlighting with one distant light of L = pi, so a lit matte surface
// shows L = Kd cos(theta). The float checkerboard on the quad (uscale =
// vscale = 4) has checks of 0.5 m whose edges fall on pixel edges (16 x 16
// pixels of 0.125 m), so every pixel lies in one check: within a pixel the
// integrand is constant and the pixel value is exact up to float rounding
// whatever the sample count (4 x 4 stratified). Tolerance 1e-4: float32
// rounding of the shading, nothing statistical; only shadow edges under the
// slanted light allow one sample in a thin sliver (check_pixels).
#include "film/exr_writer.h"
#include "flatten/flat_scene.h"
#include "scene/scene.h"

#include "render_support.h"

#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

using namespace tof_test;

namespace {

constexpr int kRes = 16;
constexpr double kTol = 1e-4;
const double kCos45 = std::sqrt(0.5);

// syntax 2: SurfaceIntegrator; syntax 3: Integrator (the parser then reads v3).
// light_x: the distant light comes from (light_x, 0, 1).
std::string header(int syntax, double light_x) {
  std::string integ = syntax == 3 ? "Integrator \"directlighting\" \"integer maxdepth\" [1]\n"
                                  : "SurfaceIntegrator \"directlighting\" \"integer maxdepth\" [1]\n";
  return "LookAt 0 0 5  0 0 0  0 1 0\nCamera \"orthographic\"\n"
         "Film \"image\" \"integer xresolution\" [" + std::to_string(kRes) + "] \"integer yresolution\" [" +
         std::to_string(kRes) + "]\nSampler \"stratified\" \"integer xsamples\" [4] \"integer ysamples\" [4]\n" + integ +
         "WorldBegin\n"
         "LightSource \"distant\" \"point from\" [" + std::to_string(light_x) + " 0 1] \"point to\" [0 0 0] "
         "\"spectrum L\" [300 3.14159265358979 1100 3.14159265358979]\n"
         "Texture \"chk\" \"float\" \"checkerboard\" \"float uscale\" [4] \"float vscale\" [4] \"float tex1\" [1] \"float tex2\" [0]\n"
         "Texture \"chk2\" \"float\" \"checkerboard\" \"float uscale\" [2] \"float vscale\" [2] \"float tex1\" [0] \"float tex2\" [1]\n"
         "Material \"matte\" \"spectrum Kd\" [300 0.25 1100 0.25]\n"
         "Shape \"trianglemesh\" \"point P\" [-4 -4 0  4 -4 0  4 4 0  -4 4 0] \"integer indices\" [0 1 2 0 2 3]\n"
         "Material \"matte\" \"spectrum Kd\" [300 0.75 1100 0.75]\n";
}

// The quad [x0, x0 + 2] x [-1, 1] at z = 1, uv = ((x - x0) / 2, (y + 1) / 2),
// with extra parameters (the alpha ones).
std::string quad(double x0, const std::string& params) {
  std::string a = std::to_string(x0), b = std::to_string(x0 + 2);
  return "Shape \"trianglemesh\" \"point P\" [" + a + " -1 1  " + b + " -1 1  " + b + " 1 1  " + a +
         " 1 1] \"integer indices\" [0 1 2 0 2 3] \"float uv\" [0 0 1 0 1 1 0 1] " + params + "\n";
}

// The checkerboards above at the quad point (x, y): 1 where
// floor(scale u) + floor(scale v) is even for "chk", the reverse for "chk2".
double chk(double x0, double x, double y, double scale = 4, bool even_value = true) {
  double u = (x - x0) / 2, v = (y + 1) / 2;
  bool even = (int(std::floor(scale * u)) + int(std::floor(scale * v))) % 2 == 0;
  return even == even_value ? 1.0 : 0.0;
}
double chk2(double x0, double x, double y) { return chk(x0, x, y, 2, false); }

struct Rendered {
  int code = -1;
  std::string log, path;
  std::vector<float> L;
};

// args: extra options (a schedule).
Rendered render(const TempDir& dir, const std::string& name, const std::string& scene, const std::string& args = "") {
  std::string sp = dir.write(name + ".pbrt", scene + "WorldEnd\n"), out = dir.file(name + ".exr");
  Rendered r;
  Run run = run_tof("--quiet --seed 3 " + args + " --outfile \"" + out + "\" \"" + sp + "\"");
  r.code = run.code;
  r.log = run.out;
  r.path = out;
  if (r.code == 0) {
    auto im = tof::read_exr(out);
    for (const auto& c : im.channels)
      if (c.name == "L") r.L = c.data;
  }
  return r;
}

// Every pixel against expect(x, y) at the pixel centre (world coordinates).
// With `sliver` > 0, a pixel that borders an edge of expect (a neighbour's
// centre differs) may be off by one sample of 16 times `sliver`: a shadow
// edge is where a floor point's shadow ray crosses a check edge, and the ray
// starts offset_ray_origin's ~2^-16 m above the floor (kernels/common/
// ray_offset.cl), which moves the edge by that much along the 45-degree ray,
// off the pixel edge; a sample inside that sliver (chance ~1e-4 per sample)
// sees the other side.
void check_pixels(const Rendered& r, const std::function<double(double, double)>& expect, const std::string& what,
                  double sliver = 0.0) {
  REQUIRE_MESSAGE(r.code == 0, what, ":\n", r.log);
  REQUIRE(r.L.size() == size_t(kRes) * kRes);
  int bad = 0, sliver_pixels = 0;
  double worst = 0;
  for (int j = 0; j < kRes; ++j)
    for (int i = 0; i < kRes; ++i) {
      double x = -(-1.0 + 2.0 * (i + 0.5) / kRes), y = 1.0 - 2.0 * (j + 0.5) / kRes;
      double want = expect(x, y), got = r.L[size_t(j) * kRes + i], tol = kTol;
      const double h = 2.0 / kRes;
      if (sliver > 0 && (expect(x - h, y) != want || expect(x + h, y) != want || expect(x, y - h) != want ||
                         expect(x, y + h) != want || expect(x - h, y - h) != want || expect(x + h, y + h) != want ||
                         expect(x - h, y + h) != want || expect(x + h, y - h) != want)) {
        tol += sliver / 16;
        if (std::abs(got - want) > kTol) ++sliver_pixels;
      }
      worst = std::max(worst, std::abs(got - want));
      if (std::abs(got - want) > tol && ++bad <= 5)
        MESSAGE(what << ": pixel (" << i << ", " << j << ") at (" << x << ", " << y << ") L = " << got << ", expected " << want);
    }
  MESSAGE(what << ": worst |error| " << worst << ", edge pixels with a sample in the sliver: " << sliver_pixels);
  CHECK(bad == 0);
  CHECK(sliver_pixels <= 3);  // expected ~0.1 (64 edge pixels x 16 samples x ~1e-4)
}


}  // namespace

TEST_CASE("alpha checkerboard: the floor shows through the alpha-0 checks, lit through them") {
  // Light straight down: a floor point under a hole sees the light through
  // the same hole (shadow rays test alpha too, pbrt-v2 IntersectP).
  TempDir dir("alpha_chk");
  auto r = render(dir, "chk", header(2, 0) + quad(-1, "\"texture alpha\" \"chk\""));
  check_pixels(r, [](double x, double y) { return chk(-1, x, y) ? 0.75 : 0.25; }, "checkerboard alpha");
  // The same with pbrt-v3 syntax.
  auto r3 = render(dir, "chk3", header(3, 0) + quad(-1, "\"texture alpha\" \"chk\""));
  check_pixels(r3, [](double x, double y) { return chk(-1, x, y) ? 0.75 : 0.25; }, "checkerboard alpha (v3)");
}

TEST_CASE("constant alpha 0: the mesh is invisible and casts no shadow; alpha 1 is opaque") {
  TempDir dir("alpha_zero");
  auto zero = render(dir, "zero", header(2, 0) + quad(-1, "\"float alpha\" [0]"));
  check_pixels(zero, [](double, double) { return 0.25; }, "alpha 0");
  // Exactly the image without the quad: same hits, same random numbers. The
  // pixels are compared, not the bytes: the header names the scene file.
  auto none = render(dir, "none", header(2, 0));
  REQUIRE(none.code == 0);
  auto pixels = [](const std::string& path) {
    std::vector<std::pair<std::string, std::vector<float>>> all;
    for (const auto& c : tof::read_exr(path).channels) all.emplace_back(c.name, c.data);
    return all;
  };
  CHECK(pixels(zero.path) == pixels(none.path));
  // plymesh takes alpha too (pbrt-v3 CreatePLYMesh).
  dir.write("q.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                     "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                     "-1 -1 1\n1 -1 1\n1 1 1\n-1 1 1\n4 0 1 2 3\n");
  auto ply = render(dir, "ply", header(3, 0) + "Shape \"plymesh\" \"string filename\" \"q.ply\" \"float alpha\" [0]\n");
  check_pixels(ply, [](double, double) { return 0.25; }, "plymesh alpha 0");
  auto ply_opaque = render(dir, "ply1", header(3, 0) + "Shape \"plymesh\" \"string filename\" \"q.ply\"\n");
  check_pixels(ply_opaque, [](double, double) { return 0.75; }, "plymesh without alpha");
  // A non-zero constant is no cut-out at all (pbrt makes no texture for it).
  auto one = render(dir, "one", header(2, 0) + quad(-1, "\"float alpha\" [0.5]"));
  check_pixels(one, [](double, double) { return 0.75; }, "alpha 0.5");
  // Side light from (-1, 0, 1): the floor at x shadowed by the quad at x - 1.
  auto side = render(dir, "side", header(2, -1) + quad(-3, "\"float alpha\" [0]"));
  check_pixels(side, [](double, double) { return 0.25 * kCos45; }, "alpha 0, side light");
}

TEST_CASE("shadowalpha (v3): seen by the camera, no shadow where it is 0; alpha still cuts shadows") {
  TempDir dir("alpha_shadow");
  // Light straight down, quad in view: shadowalpha does not touch camera rays.
  auto seen = render(dir, "seen", header(3, 0) + quad(-1, "\"float shadowalpha\" [0]"));
  check_pixels(seen, [](double, double) { return 0.75; }, "shadowalpha 0, camera rays");
  // Side light from (-1, 0, 1), quad [-3, -1] out of view: it shadows the
  // floor on [-2, 0] (floor x <- quad x - 1).
  const double lit = 0.25 * kCos45;
  auto opaque = render(dir, "opaque", header(3, -1) + quad(-3, ""));
  check_pixels(opaque, [&](double x, double) { return x < 0 ? 0.0 : lit; }, "opaque quad, side light", lit);
  auto noshadow = render(dir, "noshadow", header(3, -1) + quad(-3, "\"float shadowalpha\" [0]"));
  check_pixels(noshadow, [&](double, double) { return lit; }, "shadowalpha 0");
  // shadowalpha texture alone: the shadow has the checkerboard's holes.
  auto holes = render(dir, "holes", header(3, -1) + quad(-3, "\"texture shadowalpha\" \"chk\""));
  check_pixels(holes, [&](double x, double y) { return x < 0 && chk(-3, x - 1, y) ? 0.0 : lit; },
               "shadowalpha checkerboard", lit);
  // Both: a shadow ray passes where either is 0 (pbrt-v3 Triangle::IntersectP).
  auto both = render(dir, "both", header(3, -1) + quad(-3, "\"texture alpha\" \"chk\" \"texture shadowalpha\" \"chk2\""));
  check_pixels(both, [&](double x, double y) {
    return x < 0 && chk(-3, x - 1, y) && chk2(-3, x - 1, y) ? 0.0 : lit;
  }, "alpha and shadowalpha checkerboards, shadows", lit);
  // ... while camera rays see only alpha's holes.
  auto both_cam = render(dir, "both_cam", header(3, 0) + quad(-1, "\"texture alpha\" \"chk\" \"texture shadowalpha\" \"chk2\""));
  check_pixels(both_cam, [](double x, double y) { return chk(-1, x, y) ? 0.75 : 0.25; },
               "alpha and shadowalpha checkerboards, camera");
}

TEST_CASE("the wavefront stages cut the same holes: alpha and shadowalpha in packets") {
  // The tests above render in the lanes kernel (a CPU's default); the
  // wavefront's intersect stages (the GPUs' schedule) trace their closest
  // and shadow rays in packets of BVH_PACKET, which test the cut-outs too.
  TempDir dir("alpha_wavefront");
  const double lit = 0.25 * kCos45;
  auto both = render(dir, "both", header(3, -1) + quad(-3, "\"texture alpha\" \"chk\" \"texture shadowalpha\" \"chk2\""),
                     "--schedule wavefront");
  check_pixels(both, [&](double x, double y) {
    return x < 0 && chk(-3, x - 1, y) && chk2(-3, x - 1, y) ? 0.0 : lit;
  }, "wavefront: alpha and shadowalpha checkerboards, shadows", lit);
  auto cam = render(dir, "cam", header(3, 0) + quad(-1, "\"texture alpha\" \"chk\" \"texture shadowalpha\" \"chk2\""),
                    "--schedule wavefront");
  check_pixels(cam, [](double x, double y) { return chk(-1, x, y) ? 0.75 : 0.25; },
               "wavefront: alpha and shadowalpha checkerboards, camera");
}

TEST_CASE("alpha compiles in only where a mesh has a cut-out") {
  auto defines = [](const std::string& text) { return feature_defines(text); };
  CHECK(!has(defines(header(2, 0) + quad(-1, "") + "WorldEnd\n"), "TOF_HAS_ALPHA"));
  CHECK(!has(defines(header(2, 0) + quad(-1, "\"float alpha\" [1]") + "WorldEnd\n"), "TOF_HAS_ALPHA"));
  CHECK(has(defines(header(2, 0) + quad(-1, "\"float alpha\" [0]") + "WorldEnd\n"), "TOF_HAS_ALPHA"));
  std::string chk_defs = defines(header(2, 0) + quad(-1, "\"texture alpha\" \"chk\"") + "WorldEnd\n");
  CHECK(has(chk_defs, "TOF_HAS_ALPHA"));
  CHECK(!has(chk_defs, "TOF_HAS_TEXTURES"));  // the materials stay untextured
}

TEST_CASE("an alpha texture that is not defined is an error at the parameter") {
  TempDir dir("alpha_err");
  std::string sp = dir.write("e.pbrt", header(2, 0) + quad(-1, "\"texture alpha\" \"nothere\"") + "WorldEnd\n");
  Run run = run_tof("--quiet --outfile \"" + dir.file("e.exr") + "\" \"" + sp + "\"");
  CHECK(run.code != 0);
  CHECK(has(run.out, "float texture \"nothere\" is not defined"));
}
