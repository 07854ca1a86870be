// Participating media (docs/media.md): the parser's and the flattener's
// errors at file:line:col, what flattening makes of pbrt-v3 and pbrt-v2
// media (presets, units, surface interfaces, the camera's medium), and a
// few quick renders against closed forms. Every render here builds one
// kernel feature set (triangles, media, one band).
#include <doctest/doctest.h>

#include "cli_support.h"
#include "flatten/flat_scene.h"
#include "scene/scene.h"

#include <cmath>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

using namespace tof;
using namespace tof_test;

namespace {

FlatScene flat(const std::string& text, FlattenOptions o = {}) {
  return flatten_scene(parse_scene_string(text, "m.pbrt"), o);
}

// The SceneError's "line:col: message" of flattening `text`, "" if none.
std::string error_of(const std::string& text) {
  try {
    flat(text);
  } catch (const SceneError& e) {
    return std::to_string(e.loc().line) + ":" + std::to_string(e.loc().col) + ": " + e.message();
  }
  return "";
}

const char* const kV3Head =
    "LookAt 0 0 0  0 0 1  0 1 0\n"
    "Camera \"perspective\" \"float fov\" [1]\n"
    "Film \"histogram\" \"integer xresolution\" [1] \"integer yresolution\" [1] \"float range\" [8] \"float binsize\" [0.5]\n"
    "Integrator \"pathtof\" \"integer maxdepth\" [1]\n";

}  // namespace

TEST_CASE("media: bad media are errors at their place") {
  const std::string h = kV3Head;
  // An undefined name, where MediumInterface wrote it (looked up at Shape, as pbrt-v3).
  CHECK(error_of(h + "WorldBegin\nMediumInterface \"fog\" \"\"\nShape \"sphere\"\n") ==
        "6:17: named medium \"fog\" is not defined");
  CHECK(error_of("MediumInterface \"\" \"mist\"\n" + h + "WorldBegin\n") == "1:20: named medium \"mist\" is not defined");
  // A grid whose density count is not nx*ny*nz, a grid size below 1, a negative coefficient, an unknown preset.
  CHECK(error_of(h + "MakeNamedMedium \"g\" \"string type\" \"heterogeneous\" \"integer nx\" [2] \"float density\" [1 1 1]\nWorldBegin\n") ==
        "5:68: medium \"g\" has 3 density values; expected nx*ny*nz = 2*1*1 = 2");
  CHECK(error_of(h + "MakeNamedMedium \"g\" \"string type\" \"heterogeneous\" \"integer nz\" [0] \"float density\" [1]\nWorldBegin\n") ==
        "5:51: \"nz\" of medium \"g\" must be from 1 to 4096, got 0");
  CHECK(error_of(h + "MakeNamedMedium \"a\" \"string type\" \"homogeneous\" \"rgb sigma_a\" [1 -1 1]\nWorldBegin\n")
            .rfind("5:49: an rgb component must be >= 0", 0) == 0);
  CHECK(error_of(h + "MakeNamedMedium \"a\" \"string type\" \"homogeneous\" \"float scale\" [-2]\nWorldBegin\n") ==
        "5:49: \"scale\" of medium \"a\" must be finite and not negative");
  CHECK(error_of(h + "MakeNamedMedium \"a\" \"string type\" \"homogeneous\" \"string preset\" \"Milk\"\nWorldBegin\n")
            .rfind("5:49: unknown medium preset \"Milk\" (pbrt-v3's table: Apple, ", 0) == 0);
  CHECK(error_of(h + "MakeNamedMedium \"a\" \"string type\" \"homogeneous\" \"float g\" [1]\nWorldBegin\n") ==
        "5:49: \"g\" of medium \"a\" must be in (-1, 1), got 1");
  CHECK(error_of(h + "MakeNamedMedium \"g\" \"string type\" \"heterogeneous\" \"float density\" [1] \"point p1\" [1 0 1]\nWorldBegin\n") ==
        "5:71: medium \"g\": p1 must exceed p0 on every axis (p0 = (0, 0, 0), p1 = (1, 0, 1))");
  CHECK(error_of(h + "MakeNamedMedium \"t\" \"string type\" \"fluid\"\nWorldBegin\n").find("unknown MakeNamedMedium \"fluid\"") !=
        std::string::npos);
  // pbrt-v2: emission is not simulated; one region per scene.
  const std::string v2 = "Camera \"perspective\"\nWorldBegin\n";
  CHECK(error_of(v2 + "Volume \"homogeneous\" \"rgb Le\" [1 1 1]\nWorldEnd\n") ==
        "3:22: volume emission (\"Le\") is not supported: only 0 (docs/media.md)");
  CHECK(error_of(v2 + "Volume \"homogeneous\"\nVolume \"exponential\"\nWorldEnd\n") ==
        "4:1: one pbrt-v2 Volume region per scene is supported (docs/media.md)");
  CHECK(error_of(v2 + "Volume \"volumegrid\" \"integer nx\" [2] \"float density\" [1]\nWorldEnd\n") ==
        "3:38: medium Volume \"volumegrid\" has 1 density values; expected nx*ny*nz = 2*1*1 = 2");
  // tofbipath renders media (tests/python/test_media.py); an NLOS camera does not: an error, not a silent vacuum.
  CHECK(error_of("SurfaceIntegrator \"tofbipath\"\n" + v2 + "Volume \"homogeneous\"\nWorldEnd\n") == "");
  CHECK(error_of("Camera \"nlos\" \"point laser\" [-1 0 1] \"point sensor\" [-1 0.1 1]\n"
                 "\"point wallcorner\" [0 0 0] \"vector wallu\" [1 0 0] \"vector wallv\" [0 1 0]\n"
                 "Film \"histogram\"\nSurfaceIntegrator \"tofpath\"\nWorldBegin\n"
                 "Shape \"trianglemesh\" \"integer indices\" [0 1 2] \"point P\" [0 0 0 1 0 0 0 1 0]\n"
                 "Volume \"homogeneous\"\nWorldEnd\n") ==
        "7:1: Camera \"nlos\" does not render participating media (docs/media.md)");
}

TEST_CASE("media: a light's medium is the outside medium current at it (tofbipath's light subpaths start there)") {
  const std::string s = std::string("MakeNamedMedium \"a\" \"string type\" \"homogeneous\"\n"
                                    "MakeNamedMedium \"b\" \"string type\" \"homogeneous\"\n") +
                        kV3Head +
                        "WorldBegin\n"
                        "LightSource \"point\"\n"
                        "MediumInterface \"a\" \"b\"\nLightSource \"spot\"\n"
                        "AreaLightSource \"diffuse\"\nShape \"disk\"\n";
  FlatScene f = flat(s);
  REQUIRE(f.lights.size() == 3);
  int point = 0, spot = 0, area = 0;
  for (const Light& l : f.lights) {
    if (l.type == LIGHT_POINT) point = LIGHT_MEDIUM(l.flags) + 10;
    if (l.type == LIGHT_SPOT) spot = LIGHT_MEDIUM(l.flags) + 10;
    if (l.type == LIGHT_AREA) area = LIGHT_MEDIUM(l.flags) + 10;
  }
  CHECK(point == 9);   // vacuum
  CHECK(spot == 11);   // "b", the outside medium
  CHECK(area == 11);   // the disk's outside medium (its interface picks the side a ray leaves into)
  // pbrt-v2: the one volume is everywhere, the lights in it; without media no bits.
  FlatScene v2 = flat("Camera \"perspective\"\nWorldBegin\nVolume \"homogeneous\"\nLightSource \"point\"\nWorldEnd\n");
  REQUIRE(v2.lights.size() == 1);
  CHECK(LIGHT_MEDIUM(v2.lights[0].flags) == 0);
  FlatScene plain = flat(std::string(kV3Head) + "WorldBegin\nLightSource \"point\"\n");
  CHECK(plain.lights[0].flags == 0u);
}

TEST_CASE("media: pbrt-v3 homogeneous media flatten to per-metre coefficients, presets and interfaces") {
  const std::string s = std::string(
                            "MakeNamedMedium \"milk\" \"string type\" \"homogeneous\" \"float scale\" [2] \"float g\" [0.5]\n"
                            "MakeNamedMedium \"soup\" \"string type\" \"homogeneous\" \"string preset\" \"Ketchup\"\n"
                            "MakeNamedMedium \"grey\" \"string type\" \"homogeneous\" \"spectrum sigma_a\" [300 0.25 1100 0.25] "
                            "\"spectrum sigma_s\" [300 1 1100 1]\n"
                            "MediumInterface \"\" \"grey\"\n") +
                        kV3Head +
                        "WorldBegin\n"
                        "MediumInterface \"milk\" \"grey\"\nMaterial \"\"\nShape \"sphere\"\n"
                        "MediumInterface \"\" \"\"\nMaterial \"matte\"\nShape \"disk\"\n";
  FlattenOptions o;
  o.keep_bands = true;
  FlatScene f = flat(s, o);
  REQUIRE(f.media.size() == 3);
  CHECK(f.features.media);
  CHECK(f.camera_medium == 2);
  const int nb = f.features.nbands;
  auto band = [&](tof_uint off, int b) { return f.spectra[off + tof_uint(b)]; };
  CHECK(f.media[0].type == MEDIUM_HOMOGENEOUS);
  CHECK(f.media[0].g == doctest::Approx(0.5));
  // The defaults (pbrt-v3's whole milk) with scale 2, and the Ketchup preset
  // (sigma'_s as sigma_s), against the same RGB values written out.
  FlatScene r = flat(std::string("MakeNamedMedium \"w\" \"string type\" \"homogeneous\" \"rgb sigma_a\" [.0011 .0024 .014] "
                                 "\"rgb sigma_s\" [2.55 3.21 3.77]\n"
                                 "MakeNamedMedium \"k\" \"string type\" \"homogeneous\" \"rgb sigma_a\" [0.061 0.97 1.45] "
                                 "\"rgb sigma_s\" [0.18 0.07 0.03]\n") + kV3Head + "WorldBegin\n", o);
  REQUIRE(r.media.size() == 2);
  REQUIRE(r.features.nbands == nb);
  for (int m = 0; m < 2; ++m) {
    const double scale = m == 0 ? 2.0 : 1.0;  // after the RGB's conversion, as pbrt-v3
    for (int b = 0; b < nb; ++b) {
      CHECK(band(f.media[m].sigma_a, b) == doctest::Approx(scale * r.spectra[r.media[m].sigma_a + tof_uint(b)]).epsilon(1e-5));
      CHECK(band(f.media[m].sigma_s, b) == doctest::Approx(scale * r.spectra[r.media[m].sigma_s + tof_uint(b)]).epsilon(1e-5));
    }
  }
  for (int b = 0; b < nb; ++b) {
    CHECK(band(f.media[2].sigma_a, b) == doctest::Approx(0.25));
    CHECK(band(f.media[2].sigma_s, b) == doctest::Approx(1.0));
  }
  // The sphere: an interface (Material "") from milk (inside) to grey
  // (outside); the disk: opaque, no transition.
  bool sphere = false, disk = false;
  for (const SurfaceInfo& si : f.surfaces) {
    if (si.flags & SURF_INTERFACE) {
      sphere = true;
      CHECK((si.flags & SURF_MEDIUM_TRANSITION) != 0u);
      CHECK(((si.flags >> SURF_MEDIUM_INSIDE_SHIFT) & SURF_MEDIUM_MASK) == 1u);
      CHECK(((si.flags >> SURF_MEDIUM_OUTSIDE_SHIFT) & SURF_MEDIUM_MASK) == 3u);
    } else {
      disk = true;
      CHECK((si.flags & SURF_MEDIUM_TRANSITION) == 0u);
    }
  }
  CHECK(sphere);
  CHECK(disk);
  // An emitter that is an interface: camera rays pass it unseen, so the
  // scene says so at the shape (a matte emitter does not).
  const std::string lit = std::string("MakeNamedMedium \"g\" \"string type\" \"homogeneous\"\n") + kV3Head +
                          "WorldBegin\nMediumInterface \"g\" \"\"\nMaterial \"\"\nShape \"sphere\"\n"
                          "AttributeBegin\nAreaLightSource \"diffuse\"\n";
  FlatScene li = flat(lit + "Shape \"disk\"\nAttributeEnd\n");
  REQUIRE(li.warnings.size() == 1);
  CHECK(li.warnings[0].rfind("m.pbrt:12:1: warning:", 0) == 0);  // the emitting Shape
  CHECK(li.warnings[0].find("warning: an area light on a Material \"\" surface") != std::string::npos);
  CHECK(flat(lit + "Material \"matte\"\nShape \"disk\"\nAttributeEnd\n").warnings.empty());
  CHECK(flat(std::string(kV3Head) + "WorldBegin\nMaterial \"\"\nAreaLightSource \"diffuse\"\nShape \"disk\"\n")
            .warnings.empty());  // without media Material "" is "none": the emitter is seen
  // Media compile in their kernels; a scene without them builds what it built before.
  bool has = false;
  for (const auto& d : f.features.defines()) has = has || d == "-DTOF_HAS_MEDIA";
  CHECK(has);
  FlatScene plain = flat(std::string(kV3Head) + "WorldBegin\nMaterial \"\"\nShape \"disk\"\n");
  CHECK_FALSE(plain.features.media);
  CHECK(plain.surfaces[0].flags == 0u);
  // Without media pbrt-v3's Material "" is "none" as well: no surface for the
  // rays that meet it (opacity 0, uber's pass-through), not a matte one.
  CHECK(plain.materials[plain.surfaces[0].material].opacity == 0.0f);
  FlatScene none = flat(std::string(kV3Head) + "WorldBegin\nMaterial \"none\"\nShape \"disk\"\n");
  CHECK(none.materials[none.surfaces[0].material].opacity == 0.0f);
  FlatScene v2 = flat("SurfaceIntegrator \"tofpath\"\nWorldBegin\nMaterial \"\"\nShape \"disk\"\nWorldEnd\n");
  CHECK(v2.materials[v2.surfaces[0].material].opacity == 1.0f);  // pbrt-v2: its default, matte
}

TEST_CASE("media: --scene-unit converts coefficients to per metre; grids get their majorant") {
  const std::string s = std::string("MakeNamedMedium \"g\" \"string type\" \"heterogeneous\" \"integer nx\" [2] "
                                    "\"float density\" [0.5 3] \"spectrum sigma_a\" [300 1 1100 1] "
                                    "\"spectrum sigma_s\" [300 1 1100 1]\n") +
                        kV3Head + "WorldBegin\n";
  ParseOptions po;
  po.metres_per_unit = 0.01;  // cm
  FlatScene f = flatten_scene(parse_scene_string(s, "m.pbrt", po), FlattenOptions{});
  REQUIRE(f.media.size() == 1);
  CHECK(f.media[0].type == MEDIUM_GRID);
  CHECK(f.spectra[f.media[0].sigma_a] == doctest::Approx(100.0));
  CHECK(f.media[0].majorant == doctest::Approx(3 * 200.0).epsilon(1e-4));
  CHECK(f.media[0].nx == 2);
  CHECK(f.medium_data[f.media[0].data + 1] == 3.0f);
}

namespace {

// The histogram text film of one pixel: (bin start, value) pairs.
std::vector<std::pair<double, double>> read_hist(const std::string& path) {
  std::ifstream in(path);
  std::string tok;
  std::vector<double> v;
  while (in >> tok)
    if (tok != "#") v.push_back(std::stod(tok));
  std::vector<std::pair<double, double>> bins;
  for (size_t k = 2; k + 1 < v.size(); k += 2) bins.push_back({v[k], v[k + 1]});
  return bins;
}

double total(const std::vector<std::pair<double, double>>& h) {
  double s = 0.0;
  for (const auto& b : h) s += b.second;
  return s;
}

// Camera and point light at the origin looking at a wall at z = 3 through
// `between` (media, interfaces); pbrt-v3 syntax unless v2.
std::string slab_scene(const std::string& head, const std::string& world, const std::string& integrator, int spp,
                       const std::string& out) {
  return head + "LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [1]\n" +
         "Film \"histogram\" \"integer xresolution\" [1] \"integer yresolution\" [1] \"float range\" [8] "
         "\"float binsize\" [0.5] \"string filename\" \"" + out + "\"\n" +
         "Sampler \"random\" \"integer pixelsamples\" [" + std::to_string(spp) + "]\n" + integrator +
         "WorldBegin\nLightSource \"point\" \"point from\" [0 0 0] \"spectrum I\" [300 1 1100 1]\n" + world +
         "Material \"matte\" \"spectrum Kd\" [300 0.5 1100 0.5]\n"
         "Shape \"trianglemesh\" \"point P\" [-5 -5 3  5 -5 3  5 5 3  -5 5 3] \"integer indices\" [0 1 2 0 2 3]\n" +
         (head.empty() ? "" : "WorldEnd\n");
}

// The slab z in [1, 2]: two interface planes, normals away from the slab.
const char* const kSlabPlanes =
    "AttributeBegin\nMaterial \"\"\nMediumInterface \"slab\" \"\"\n"
    "Shape \"trianglemesh\" \"point P\" [-5 -5 1  -5 5 1  5 5 1  5 -5 1] \"integer indices\" [0 1 2 0 2 3]\n"
    "Shape \"trianglemesh\" \"point P\" [-5 -5 2  5 -5 2  5 5 2  -5 5 2] \"integer indices\" [0 1 2 0 2 3]\n"
    "AttributeEnd\n";

double render_total(const TempDir& dir, const std::string& name, const std::string& scene) {
  std::string sp = dir.write(name + ".pbrt", scene);
  Run r = run_tof("--quiet --outfile '" + dir.file(name + ".txt") + "' '" + sp + "'");
  REQUIRE_MESSAGE(r.code == 0, "toftracer failed on ", name, ":\n", r.out);
  return total(read_hist(dir.file(name + ".txt")));
}

}  // namespace

TEST_CASE("media: an absorbing slab attenuates the wall's return by exp(-2 sigma_a d), pbrt-v3 and pbrt-v2") {
  TempDir dir("media");
  const std::string v3i = "Integrator \"pathtof\" \"integer maxdepth\" [1]\n";
  const int spp = 16384;
  // The wall's direct return without the slab, and with a slab of sigma_t = 0 (interfaces only).
  const double vac = render_total(dir, "vac", slab_scene("", "", v3i, spp, "vac.txt"));
  REQUIRE(vac > 0.0);
  auto slab = [&](const std::string& name, double sa, double ss) {
    std::string m = "MakeNamedMedium \"slab\" \"string type\" \"homogeneous\" \"spectrum sigma_a\" [300 " +
                    std::to_string(sa) + " 1100 " + std::to_string(sa) + "] \"spectrum sigma_s\" [300 " +
                    std::to_string(ss) + " 1100 " + std::to_string(ss) + "]\n";
    return render_total(dir, name, m + slab_scene("", kSlabPlanes, v3i, spp, name + ".txt"));
  };
  // Interfaces pass with no vertex and no depth (maxdepth 1 still sees the wall).
  CHECK(slab("clear", 0.0, 0.0) == doctest::Approx(vac).epsilon(1e-5));
  // Through the slab (d = 1) twice: exp(-2 sigma_a). The camera segment's
  // free flight survives with p = exp(-sigma_a) (binomial: relative sd
  // sqrt((1 - p) / (n p)) = 0.63 % at sigma_a 0.5, n = 16384); the shadow
  // ray's transmittance is exact. 3 % is 4.8 sd.
  CHECK(slab("absorb", 0.5, 0.0) / vac == doctest::Approx(std::exp(-1.0)).epsilon(0.03));
  // The same absorption as a pbrt-v3 constant grid, ratio and delta
  // tracking. pbrt-v3's lookup falls to 0 over the half voxel at the grid's
  // faces (samples outside are 0), so the grid reaches past the slab.
  {
    std::string m = "MakeNamedMedium \"slab\" \"string type\" \"heterogeneous\" \"spectrum sigma_a\" [300 0.5 1100 0.5] "
                    "\"spectrum sigma_s\" [300 0 1100 0] \"integer nx\" [2] \"integer ny\" [2] \"integer nz\" [4] "
                    "\"float density\" [1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1] \"point p0\" [-6 -6 0.5] \"point p1\" [6 6 2.5]\n";
    double g = render_total(dir, "grid", m + slab_scene("", kSlabPlanes, v3i, spp, "grid.txt"));
    CHECK(g / vac == doctest::Approx(std::exp(-1.0)).epsilon(0.03));
  }
  // pbrt-v2: a Volume region z in [1, 2] around the camera's path, no interfaces.
  {
    const std::string v2i = "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [1]\n";
    std::string vol = "Volume \"homogeneous\" \"spectrum sigma_a\" [300 0.5 1100 0.5] \"point p0\" [-5 -5 1] "
                      "\"point p1\" [5 5 2]\n";
    double v = render_total(dir, "v2", slab_scene(" ", vol, v2i, spp, "v2.txt"));
    CHECK(v / vac == doctest::Approx(std::exp(-1.0)).epsilon(0.03));
    // Exponential, density 2 exp(-0.8 (z - 1)) up z: optical depth
    // 0.5 x 2 (1 - exp(-0.8)) / 0.8 one way (its majorant grid: 8 cells an axis).
    std::string ex = "Volume \"exponential\" \"spectrum sigma_a\" [300 0.5 1100 0.5] \"float a\" [2] \"float b\" [0.8] "
                     "\"vector updir\" [0 0 1] \"point p0\" [-5 -5 1] \"point p1\" [5 5 2]\n";
    double e = render_total(dir, "v2exp", slab_scene(" ", ex, v2i, spp, "v2exp.txt"));
    CHECK(e / vac == doctest::Approx(std::exp(-2.0 * (1.0 - std::exp(-0.8)) / 0.8)).epsilon(0.03));
    // A grid of 4 z samples, pbrt-v2's clamped lookup: density 1, 1, 3, 3 at
    // z = 1.125 .. 1.875, trilinear between (optical depth 0.5 x 2 one way).
    std::string vg = "Volume \"volumegrid\" \"spectrum sigma_a\" [300 0.5 1100 0.5] \"integer nz\" [4] "
                     "\"float density\" [1 1 3 3] \"point p0\" [-5 -5 1] \"point p1\" [5 5 2]\n";
    double gv = render_total(dir, "v2grid", slab_scene(" ", vg, v2i, spp, "v2grid.txt"));
    CHECK(gv / vac == doctest::Approx(std::exp(-2.0)).epsilon(0.04));
  }
}

TEST_CASE("media: the fused and wavefront kernels, and a split render merged, give the same bytes") {
  TempDir dir("media_sched");
  // A scattering slab (interfaces, medium vertices, shadow rays through the
  // slab), three vertices, a 2 x 2 film.
  std::string m = "MakeNamedMedium \"slab\" \"string type\" \"homogeneous\" \"spectrum sigma_a\" [300 0.1 1100 0.1] "
                  "\"spectrum sigma_s\" [300 0.9 1100 0.9] \"float g\" [0.3]\n";
  std::string s = m + slab_scene("", kSlabPlanes, "Integrator \"pathtof\" \"integer maxdepth\" [3]\n", 64, "x.txt");
  size_t at = s.find("[1] \"integer yresolution\" [1]");
  REQUIRE(at != std::string::npos);
  s.replace(at, 30, "[2] \"integer yresolution\" [2]");
  s.replace(s.find("\"float fov\" [1]"), 15, "\"float fov\" [20]");
  std::string sp = dir.write("s.pbrt", s);
  auto render = [&](const std::string& args, const std::string& out) {
    Run r = run_tof("--quiet " + args + " --outfile '" + dir.file(out) + "' '" + sp + "'");
    REQUIRE_MESSAGE(r.code == 0, r.out);
    std::ifstream in(dir.file(out), std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string fused = render("--schedule fused", "f.txt");
  CHECK(total(read_hist(dir.file("f.txt"))) > 0.0);
  CHECK(render("--schedule wavefront", "w.txt") == fused);
  render("--schedule fused --samples 0:24", "a.tofpart");
  render("--schedule fused --samples 24:64", "b.tofpart");
  Run r = run_tof("merge -o '" + dir.file("m.txt") + "' '" + dir.file("a.tofpart") + "' '" + dir.file("b.tofpart") + "'");
  REQUIRE_MESSAGE(r.code == 0, r.out);
  std::ifstream in(dir.file("m.txt"), std::ios::binary);
  CHECK(std::string(std::istreambuf_iterator<char>(in), {}) == fused);
}
