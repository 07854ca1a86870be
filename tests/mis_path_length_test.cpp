// MIS at glossy vertices and the optical path length (docs/path-length.md),
// at the CLI level against references computed here:
//  * a glass slab of thickness D in front of a wall delays the wall's return
//    by 2 (eta - 1) D under --path-length optical and by 0 under geometric
//    (tofpath and tofbipath), and changes nothing else;
//  * a glossy (pbrt-v2 Blinn plastic) plate lit by a small sphere light, a
//    quad light of three unequal triangles and a uniform infinite light
//    against numerical quadrature of f cos over the light; on a near-specular
//    plate MIS has a far smaller error than light sampling alone (--mis off);
//    under a mapped environment light and under scaled sphere, cylinder and
//    disk lights MIS agrees with light sampling alone;
//  * scenes without glossy materials or glass build the kernels they built
//    before and render the same bytes with either option (the corner and the
//    Cornell box, fused, wavefront and lanes);
//  * --check states the mode, and split parts of the two modes do not merge.
//
// The plate tests use an orthographic camera whose 16 x 16 pixels cover a
// 2 mm square of the plate: 256 independent estimates of (nearly) one value,
// so their spread gives the standard error of their mean. The footprint
// changes the reference by less than the tolerance's quadrature term
// (computed here at the footprint's corner).
#include <doctest/doctest.h>

#include "render_support.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace {

using namespace tof_test;

constexpr double kPi = 3.14159265358979323846;

std::string pt(V3 p) {
  char b[128];
  std::snprintf(b, sizeof b, "%.9g %.9g %.9g", p.x, p.y, p.z);
  return b;
}

// --- the glass slab ----------------------------------------------------------

// Camera at the origin looking down -z through a glass slab (faces z = -0.5
// and z = -0.5 - D, outward normals) at a Lambertian wall z = -2; the light is
// a two-sided annulus (radii 0.02 .. 0.3, a ring of 64 triangles) in the plane
// z = 0 around the camera, so the camera ray passes its hole and the wall's
// light comes back through the slab (the shadow rays stop at the glass; paths
// reach the light through its two specular transmissions). One pixel of a 0.5
// degree camera. A sphere 8 m behind the wall, which the wall hides from every
// point of the slab and the light, gives the scene the features (triangles,
// spheres, area lights) of schedule_test's room and bdpt_test's glass scenes,
// so that it shares their kernel programs instead of building its own.
std::string annulus_mesh(double r0, double r1, int n) {
  std::string pts, idx;
  char b[160];
  for (int i = 0; i < n; ++i) {
    const double a = 2 * kPi * i / n, c = std::cos(a), s = std::sin(a);
    std::snprintf(b, sizeof b, "%.9g %.9g 0  %.9g %.9g 0  ", r0 * c, r0 * s, r1 * c, r1 * s);
    pts += b;
    const int j = (i + 1) % n;
    std::snprintf(b, sizeof b, "%d %d %d  %d %d %d  ", 2 * i, 2 * i + 1, 2 * j + 1, 2 * i, 2 * j + 1, 2 * j);
    idx += b;
  }
  return "Shape \"trianglemesh\" \"point P\" [" + pts + "] \"integer indices\" [" + idx + "]\n";
}

std::string slab_scene(const std::string& integrator, double D, int spp) {
  char b[2048];
  std::snprintf(b, sizeof b,
                "LookAt 0 0 0  0 0 -1  0 1 0\nCamera \"perspective\" \"float fov\" [0.5]\n"
                "Film \"histogram\" \"integer xresolution\" [3] \"integer yresolution\" [3] \"float range\" [6] "
                "\"float binsize\" [0.01]\n"
                "Sampler \"subrange\" \"integer pixelsamples\" [%d] \"integer xcoordinates\" [1] "
                "\"integer ycoordinates\" [1]\n"
                "SurfaceIntegrator \"%s\" \"integer maxdepth\" [6]\nWorldBegin\n"
                "AttributeBegin\n"
                "  AreaLightSource \"diffuse\" \"spectrum L\" [400 10 1000 10] \"bool twosided\" \"true\"\n"
                "  Material \"matte\" \"spectrum Kd\" [400 0 1000 0]\n"
                "  ANNULUS"
                "AttributeEnd\n"
                "Material \"glass\" \"float index\" [1.5]\n"
                "Shape \"trianglemesh\" \"point P\" [-5 -5 -0.5  5 -5 -0.5  5 5 -0.5  -5 5 -0.5] "
                "\"integer indices\" [0 1 2 0 2 3]\n"
                "Shape \"trianglemesh\" \"point P\" [-5 -5 %.9g  -5 5 %.9g  5 5 %.9g  5 -5 %.9g] "
                "\"integer indices\" [0 1 2 0 2 3]\n"
                "Material \"matte\" \"spectrum Kd\" [400 0.5 1000 0.5]\n"
                "Shape \"trianglemesh\" \"point P\" [-5 -5 -2  5 -5 -2  5 5 -2  -5 5 -2] "
                "\"integer indices\" [0 1 2 0 2 3]\n"
                "AttributeBegin\n  Translate 0 0 -10\n  Shape \"sphere\" \"float radius\" [0.1]\nAttributeEnd\nWorldEnd\n",
                spp, integrator.c_str(), -0.5 - D, -0.5 - D, -0.5 - D, -0.5 - D);
  std::string text = b;
  text.replace(text.find("ANNULUS"), 7, annulus_mesh(0.02, 0.3, 32));
  return text;
}

struct Peak {
  double total = 0, centroid = 0;
  int argmax = -1;
};

Peak peak_of(const PixelHist& h) {
  Peak p;
  double best = -1, m = 0;
  for (std::size_t b = 0; b < h.pairs.size(); ++b) {
    const double v = h.pairs[b].second;
    p.total += v;
    m += v * h.pairs[b].first;
    if (v > best) best = v, p.argmax = int(b);
  }
  p.centroid = p.total > 0 ? m / p.total : 0;
  return p;
}

TEST_CASE("optical path length: a glass slab delays the wall's return by 2 (eta - 1) D, geometric by 0") {
  // eta 1.5, D = 0.2 m: 0.2 m, 20 bins of 1 cm. The same seed draws the same
  // paths in both modes, so the totals agree and every record moves by
  // (eta - 1) (D / cos t1 + D / cos t2) for its refraction angles t inside the
  // slab (at most 0.1 rad: 1 / cos <= 1.005), 0.2 .. 0.2005 m; the centroid
  // of the binned histogram moves by that within a bin's rounding, the peak
  // by 20 bins (21 where the shift carries a record over a bin edge).
  // Geometric: camera -> wall 2 m and wall -> annulus 2 .. sqrt(4 + 0.09) m,
  // the no-slab lengths, 4.0 .. 4.023 m.
  const double D = 0.2, eta = 1.5, delay = 2 * (eta - 1) * D;
  for (const std::string integ : {"tofpath", "tofbipath"}) {
    INFO(integ);
    TempDir dir("slab");
    const int spp = integ == "tofpath" ? 32768 : 8192;
    const std::string sp = dir.write("slab.pbrt", slab_scene(integ, D, spp));
    Peak mode[2];
    for (int k = 0; k < 2; ++k) {
      const std::string out = dir.file(k ? "g.txt" : "o.txt");
      Run r = run_tof(std::string("--quiet --seed 3 --path-length ") + (k ? "geometric" : "optical") + " --outfile " +
                      out + " " + sp);
      INFO(r.out);
      REQUIRE(r.code == 0);
      auto hist = read_histogram(out);
      REQUIRE(hist.size() == 1);
      mode[k] = peak_of(hist[0]);
    }
    const Peak &o = mode[0], &g = mode[1];
    MESSAGE(integ << ": geometric centroid " << g.centroid << " m (peak bin " << g.argmax << "), optical "
                  << o.centroid << " m (peak bin " << o.argmax << "): delay " << o.centroid - g.centroid
                  << " m, expected 2 (eta - 1) D = " << delay << " m; totals " << g.total << " / " << o.total);
    REQUIRE(g.total > 0);
    CHECK(o.total == doctest::Approx(g.total).epsilon(1e-6));
    CHECK(g.centroid >= 4.0);
    CHECK(g.centroid <= 4.03);
    CHECK(std::fabs(o.centroid - g.centroid - delay) < 0.005);
    CHECK(o.argmax - g.argmax >= 20);
    CHECK(o.argmax - g.argmax <= 21);
  }
}

TEST_CASE("optical path length: --check states the mode; parts of the two modes are not one render") {
  TempDir dir("slabcheck");
  const std::string sp = dir.write("slab.pbrt", slab_scene("tofpath", 0.2, 16));
  Run a = run_tof("--check " + sp);
  CHECK(a.code == 0);
  CHECK(has(a.out, "path length optical"));
  Run b = run_tof("--check --path-length geometric " + sp);
  CHECK(b.code == 0);
  CHECK(has(b.out, "path length geometric"));
  Run bad = run_tof("--check --path-length metric " + sp);
  CHECK(bad.code == 2);
  // A split render: samples 0:8 optical, 8:16 geometric.
  Run p0 = run_tof("--quiet --samples 0:8 --outfile " + dir.file("a.tofpart") + " " + sp);
  Run p1 = run_tof("--quiet --samples 8:16 --path-length geometric --outfile " + dir.file("b.tofpart") + " " + sp);
  REQUIRE(p0.code == 0);
  REQUIRE(p1.code == 0);
  Run m = run_tof("merge -o " + dir.file("m.txt") + " " + dir.file("a.tofpart") + " " + dir.file("b.tofpart"));
  INFO(m.out);
  CHECK(m.code != 0);
  CHECK(!fs::exists(dir.file("m.txt")));
}

// --- glossy plates -----------------------------------------------------------

// pbrt-v2 plastic with Kd 0, Ks 1: Torrance-Sparrow with the Blinn
// distribution D = (e + 2) / 2pi cos^e(h), e = 1 / roughness, the V-cavity G
// and the dielectric Fresnel term of index 1.5 at the half vector.
double fresnel_dielectric(double ci, double ei, double et) {
  ci = std::clamp(ci, -1.0, 1.0);
  if (ci < 0) std::swap(ei, et), ci = -ci;
  const double st = ei / et * std::sqrt(std::max(0.0, 1 - ci * ci));
  if (st >= 1) return 1;
  const double ct = std::sqrt(std::max(0.0, 1 - st * st));
  const double rpar = (et * ci - ei * ct) / (et * ci + ei * ct), rper = (ei * ci - et * ct) / (ei * ci + et * ct);
  return 0.5 * (rpar * rpar + rper * rper);
}

double blinn_plastic(V3 n, V3 wo, V3 wi, double e) {
  const double co = dot(n, wo), ci = dot(n, wi);
  if (co <= 0 || ci <= 0) return 0;
  const V3 wh = unit(wo + wi);
  const double ch = std::max(0.0, dot(n, wh)), oh = dot(wo, wh);
  const double Dm = (e + 2) / (2 * kPi) * std::pow(ch, e);
  const double G = std::min(1.0, std::min(2 * ch * co / oh, 2 * ch * ci / oh));
  return fresnel_dielectric(dot(wi, wh), 1.0, 1.5) * Dm * G / (4 * co * ci);
}

// The orthographic camera above the plate z = 0 (x, y in [-1, 1]), looking
// along (1, 0, -1) / sqrt(2) at the origin; the mirror direction points to
// c = 2 (1, 0, 1) / sqrt(2).
const V3 kWo = unit(V3{-1, 0, 1}), kN{0, 0, 1}, kAxis = unit(V3{1, 0, 1}), kC = 2.0 * kAxis;
// The footprint's corner: 1 mm along y, 1 mm along the camera's up (sqrt 2 mm in x on the plate).
const V3 kCorner{0.0014142, 0.001, 0};

std::string plate_scene(const std::string& integrator, double roughness, int spp, const std::string& light) {
  char b[1024];
  std::snprintf(b, sizeof b,
                "LookAt -2 0 2  0 0 0  0 0 1\n"
                "Camera \"orthographic\" \"float screenwindow\" [-0.001 0.001 -0.001 0.001]\n"
                "Film \"histogram\" \"integer xresolution\" [16] \"integer yresolution\" [16] \"float range\" [20] "
                "\"float binsize\" [1]\n"
                "Sampler \"random\" \"integer pixelsamples\" [%d]\n"
                "SurfaceIntegrator \"%s\" \"integer maxdepth\" [2]\nWorldBegin\n",
                spp, integrator.c_str());
  char m[256];
  std::snprintf(m, sizeof m,
                "Material \"plastic\" \"spectrum Kd\" [400 0 1000 0] \"spectrum Ks\" [400 1 1000 1] "
                "\"float roughness\" [%.9g]\n",
                roughness);
  return std::string(b) + light + m +
         "Shape \"trianglemesh\" \"point P\" [-1 -1 0  1 -1 0  1 1 0  -1 1 0] \"integer indices\" [0 1 2 0 2 3]\n"
         "WorldEnd\n";
}

// Per-pixel totals of a histogram render.
std::vector<double> pixel_totals(const std::string& path) {
  std::vector<double> v;
  for (const auto& h : read_histogram(path)) v.push_back(h.total());
  return v;
}

struct Estimate {
  double mean = 0, se = 0, rms_err = 0;  // mean over pixels, its standard error, per-pixel RMS error
};

Estimate estimate(const std::vector<double>& v, double ref) {
  Estimate e;
  double s = 0, s2 = 0, r2 = 0;
  for (double x : v) s += x, s2 += x * x, r2 += (x - ref) * (x - ref);
  const double n = double(v.size());
  e.mean = s / n;
  e.se = std::sqrt(std::max(0.0, s2 / n - e.mean * e.mean) / (n - 1));
  e.rms_err = std::sqrt(r2 / n);
  return e;
}

Estimate render_plate(const TempDir& dir, const std::string& name, const std::string& scene, double ref,
                      const std::string& extra = "") {
  const std::string sp = dir.write(name + ".pbrt", scene), out = dir.file(name + ".txt");
  Run r = run_tof("--quiet --seed 5 " + extra + " --outfile " + out + " " + sp);
  INFO(r.out);
  REQUIRE(r.code == 0);
  auto v = pixel_totals(out);
  REQUIRE(v.size() == 256);
  return estimate(v, ref);
}

// L times the integral of f cos over the cone of directions from p to the
// sphere (centre c, radius R), in polar coordinates about the cone's axis.
double sphere_reference(V3 p, double R, double L, double e) {
  const V3 d = kC - p;
  const double dist = len(d), tmax = std::asin(R / dist);
  const V3 ax = unit(d), u = unit(cross(ax, V3{0, 1, 0})), v = cross(ax, u);
  const int nt = 8000, np = 64;
  double s = 0;
  for (int i = 0; i < nt; ++i) {
    const double t = (i + 0.5) * tmax / nt;
    for (int j = 0; j < np; ++j) {
      const double ph = (j + 0.5) * 2 * kPi / np;
      const V3 wi = std::cos(t) * ax + std::sin(t) * (std::cos(ph) * u + std::sin(ph) * v);
      s += blinn_plastic(kN, kWo, wi, e) * dot(kN, wi) * std::sin(t);
    }
  }
  return L * s * (tmax / nt) * (2 * kPi / np);
}

TEST_CASE("MIS: a glossy plate under a small sphere light matches quadrature; near-specular MIS beats light sampling") {
  // Sphere radius 0.1 at 2 m (a cone of 0.05 rad), L = 10, tofdirect. Rough
  // (roughness 0.05: light sampling carries it, both estimates agree with the
  // reference) and near-specular (1e-4: the lobe, 0.01 rad wide, sees a
  // sliver of each light sample's cone; MIS takes it from BSDF sampling).
  // Tolerance: 4 standard errors of the 256-pixel mean, plus the reference's
  // change over the footprint and 2e-3 relative for the quadrature.
  const std::string light =
      "AttributeBegin\n  Translate " + pt(kC) +
      "\n  AreaLightSource \"diffuse\" \"spectrum L\" [400 10 1000 10]\n"
      "  Material \"matte\" \"spectrum Kd\" [400 0 1000 0]\n  Shape \"sphere\" \"float radius\" [0.1]\nAttributeEnd\n";
  TempDir dir("mis_sphere");
  for (double rough : {0.05, 1e-4}) {
    INFO("roughness ", rough);
    const double e = 1.0 / rough;
    const double ref = sphere_reference({0, 0, 0}, 0.1, 10.0, e);
    const double drift = std::fabs(sphere_reference(kCorner, 0.1, 10.0, e) - ref);
    const std::string scene = plate_scene("tofdirect", rough, 64, light);
    const Estimate mis = render_plate(dir, "mis", scene, ref);
    const Estimate ls = render_plate(dir, "ls", scene, ref, "--mis off");
    MESSAGE("sphere light, roughness " << rough << ": reference " << ref << " (footprint drift " << drift
                                       << "); MIS " << mis.mean << " +- " << mis.se << " (per-pixel RMS error "
                                       << mis.rms_err << "), light sampling alone " << ls.mean << " +- " << ls.se
                                       << " (per-pixel RMS error " << ls.rms_err << ")");
    CHECK(std::fabs(mis.mean - ref) < 4 * mis.se + drift + 2e-3 * ref);
    if (rough > 1e-3) {
      CHECK(std::fabs(ls.mean - ref) < 4 * ls.se + drift + 2e-3 * ref);
    } else {
      // Measured: MIS 0.017, light sampling 0.19 per pixel at 64 spp.
      CHECK(mis.rms_err < 0.25 * ls.rms_err);
    }
  }
}

TEST_CASE("MIS: tofpath, a glossy plate under a quad light of three unequal triangles matches quadrature") {
  // A 0.2 m square facing the plate at c, split into triangles of 1/4, 1/4
  // and 1/2 of its area: each is a light, picked half by power (area) and
  // half uniformly, so light_sample's density differs between them by 40 %;
  // the BSDF-sampled ray's MIS weight must use the density of the triangle it
  // hits. Roughness 5e-4 puts the two strategies' densities within a factor
  // of a few over the lobe, where wrong weights would show; 1e-4 as above.
  // Reference: L int f cos_i cos_l / r^2 dA over the square (midpoint rule,
  // 1000 x 1000 cells).
  const double h = 0.1, L = 10.0;
  const V3 e1{0, 1, 0}, e2 = unit(V3{-1, 0, 1});
  const V3 p0 = kC - h * e1 - h * e2, p1 = kC + h * e1 - h * e2, p2 = kC + h * e1 + h * e2, p3 = kC - h * e1 + h * e2;
  const V3 p4 = 0.5 * (p0 + p1);
  const std::string light = "AttributeBegin\n  AreaLightSource \"diffuse\" \"spectrum L\" [400 10 1000 10] "
                            "\"bool twosided\" \"true\"\n  Material \"matte\" \"spectrum Kd\" [400 0 1000 0]\n"
                            "  Shape \"trianglemesh\" \"point P\" [" +
                            pt(p0) + " " + pt(p1) + " " + pt(p2) + " " + pt(p3) + " " + pt(p4) +
                            "] \"integer indices\" [0 4 3  4 1 2  4 2 3]\nAttributeEnd\n";
  auto reference = [&](V3 p, double e) {
    const int n = 1000;
    const double cell = 2 * h / n;
    const V3 ln = unit(cross(e1, e2));
    double s = 0;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const V3 x = kC + (-h + (i + 0.5) * cell) * e1 + (-h + (j + 0.5) * cell) * e2;
        const V3 d = x - p;
        const double r2 = dot(d, d);
        const V3 wi = (1.0 / std::sqrt(r2)) * d;
        s += blinn_plastic(kN, kWo, wi, e) * dot(kN, wi) * std::fabs(dot(ln, wi)) / r2;
      }
    return L * s * cell * cell;
  };
  TempDir dir("mis_quad");
  for (double rough : {5e-4, 1e-4}) {
    INFO("roughness ", rough);
    const double e = 1.0 / rough;
    const double ref = reference({0, 0, 0}, e), drift = std::fabs(reference(kCorner, e) - ref);
    const Estimate mis = render_plate(dir, "quad", plate_scene("tofpath", rough, 64, light), ref);
    MESSAGE("quad light, roughness " << rough << ": reference " << ref << " (footprint drift " << drift << "); MIS "
                                     << mis.mean << " +- " << mis.se << " (per-pixel RMS error " << mis.rms_err
                                     << ")");
    CHECK(std::fabs(mis.mean - ref) < 4 * mis.se + drift + 2e-3 * ref);
  }
}

TEST_CASE("MIS: a glossy plate under a uniform infinite light matches its directional albedo") {
  // L = 1 from every direction, roughness 0.05 and 1e-3, tofdirect: the
  // value is the plate's directional albedo at 45 degrees, int f cos over the
  // hemisphere (polar coordinates about the mirror direction, where the lobe
  // peaks). The infinite light's density is uniform, 1 / 4pi.
  auto albedo = [](double e) {
    const V3 u{0, 1, 0}, v = cross(kAxis, u);
    const int nt = 8000, np = 256;
    double s = 0;
    for (int i = 0; i < nt; ++i) {
      const double t = (i + 0.5) * kPi / nt;
      for (int j = 0; j < np; ++j) {
        const double ph = (j + 0.5) * 2 * kPi / np;
        const V3 wi = std::cos(t) * kAxis + std::sin(t) * (std::cos(ph) * u + std::sin(ph) * v);
        if (dot(kN, wi) > 0) s += blinn_plastic(kN, kWo, wi, e) * dot(kN, wi) * std::sin(t);
      }
    }
    return s * (kPi / nt) * (2 * kPi / np);
  };
  TempDir dir("mis_sky");
  const std::string light = "LightSource \"infinite\" \"spectrum L\" [400 1 1000 1]\n";
  for (double rough : {0.05, 1e-3}) {
    INFO("roughness ", rough);
    const double ref = albedo(1.0 / rough);
    const Estimate mis = render_plate(dir, "sky", plate_scene("tofdirect", rough, 64, light), ref);
    MESSAGE("infinite light, roughness " << rough << ": albedo " << ref << "; MIS " << mis.mean << " +- " << mis.se
                                         << " (per-pixel RMS error " << mis.rms_err << ")");
    CHECK(std::fabs(mis.mean - ref) < 4 * mis.se + 2e-3 * ref);
  }
}

TEST_CASE("MIS: a glossy plate under a mapped environment light: MIS and light sampling alone agree") {
  // The light is tests/data/gpu_check/sky.pfm (two texels, 1 and 3), rotated
  // off the axes; roughness 0.05, tofpath. Light sampling alone
  // (--mis off: the texel-importance sampling the map had before) is the
  // reference; MIS weighs the BSDF ray's sky by infinite_light_pdf, the
  // density of that sampling. 4 combined standard errors.
  // Measured: 0.10005 +- 0.00013 alone, 0.10005 +- 0.00003 with MIS (3 seeds, 4096 spp).
  TempDir dir("mis_env");
  const std::string light = "AttributeBegin\n  Rotate 30 0 1 1\n  LightSource \"infinite\" \"string mapname\" \"" +
                            std::string(TOF_TEST_DATA) + "/gpu_check/sky.pfm\"\nAttributeEnd\n";
  const Estimate mis = render_plate(dir, "env_mis", plate_scene("tofpath", 0.05, 256, light), 0.0);
  const Estimate ls = render_plate(dir, "env_ls", plate_scene("tofpath", 0.05, 2048, light), 0.0, "--mis off");
  MESSAGE("mapped infinite light, roughness 0.05: MIS " << mis.mean << " +- " << mis.se << ", light sampling alone "
                                                        << ls.mean << " +- " << ls.se);
  CHECK(mis.se * std::sqrt(256.0) < 0.5 * ls.se * std::sqrt(2048.0));  // per sample: measured 0.003 against 0.014
  CHECK(std::fabs(mis.mean - ls.mean) < 4 * std::sqrt(mis.se * mis.se + ls.se * ls.se));
}

TEST_CASE("MIS: quadric lights under non-uniform transforms (sphere, disk, cylinder): MIS and light sampling agree") {
  // Three lights around the mirror direction, each under a scaling that
  // makes the world-space area density vary over the shape (area_light_pdf_pos:
  // |M^T n| / A), picked half by power and half uniformly; roughness 0.002
  // (a lobe 0.13 rad wide sees all three), tofpath. Light sampling alone
  // (--mis off, 16 times the samples) is the reference; 4 combined standard
  // errors. Measured: 0.116 +- 0.0007 with MIS at 128 spp for the sphere
  // alone against 0.1157 +- 0.0002.
  const std::string light =
      "AttributeBegin\n  Translate " + pt(kC) +
      "\n  Rotate 45 0 1 0\n  AreaLightSource \"diffuse\" \"spectrum L\" [400 10 1000 10] \"bool twosided\" \"true\"\n"
      "  Material \"matte\" \"spectrum Kd\" [400 0 1000 0]\n"
      "  AttributeBegin\n    Scale 1 2 0.5\n    Shape \"sphere\" \"float radius\" [0.05]\n  AttributeEnd\n"
      "  AttributeBegin\n    Translate 0 0.15 0\n    Scale 1 1 0.5\n    Shape \"cylinder\" \"float radius\" [0.03] "
      "\"float zmin\" [-0.1] \"float zmax\" [0.1]\n  AttributeEnd\n"
      "  AttributeBegin\n    Translate 0 -0.15 0\n    Scale 2 1 1\n    Shape \"disk\" \"float radius\" [0.05]\n"
      "  AttributeEnd\nAttributeEnd\n";
  TempDir dir("mis_quadrics");
  const Estimate mis = render_plate(dir, "q_mis", plate_scene("tofpath", 0.002, 128, light), 0.0);
  const Estimate ls = render_plate(dir, "q_ls", plate_scene("tofpath", 0.002, 2048, light), 0.0, "--mis off");
  MESSAGE("sphere, cylinder and disk lights, roughness 0.002: MIS " << mis.mean << " +- " << mis.se
                                                                    << ", light sampling alone " << ls.mean << " +- "
                                                                    << ls.se);
  REQUIRE(ls.mean > 0);
  CHECK(std::fabs(mis.mean - ls.mean) < 4 * std::sqrt(mis.se * mis.se + ls.se * ls.se));
}

// --- Lambertian scenes are unchanged -----------------------------------------

TEST_CASE("MIS and the optical path length leave Lambertian scenes alone: same kernels, same bytes") {
  // Neither feature is compiled into scenes without a glossy lobe or a
  // dielectric, and either option renders the same bytes, in every
  // schedule. (The same seed with the build before MIS gives these bytes
  // too: docs/path-length.md.)
  struct Case {
    std::string scene, ext, extra;
  } cases[] = {
      {std::string(TOF_SOURCE_DIR) + "/scenes/corner/corner.pbrt", "txt", "--spp 16"},
      {std::string(TOF_SOURCE_DIR) + "/scenes/cornellbox/cornellbox.pbrt", "exr", "--spp 1"},
  };
  TempDir dir("lambert");
  for (const auto& c : cases) {
    INFO(c.scene);
    auto desc = tof::parse_scene_file(c.scene, tof::ParseOptions{});
    const auto flat = tof::flatten_scene(desc, tof::FlattenOptions{});
    std::string defs;
    for (const auto& d : flat.features.defines()) defs += d + " ";
    CHECK(!has(defs, "TOF_HAS_MIS"));
    CHECK(!has(defs, "TOF_OPTICAL_LENGTH"));
    for (const char* sched : {"fused", "wavefront", "lanes"}) {
      INFO(sched);
      std::string first;
      int k = 0;
      for (const char* opt : {"", "--mis off --path-length geometric"}) {
        const std::string out = dir.file(std::string(sched) + std::to_string(k++) + "." + c.ext);
        Run r = run_tof("--quiet --seed 11 " + c.extra + " --schedule " + sched + " " + opt + " --outfile " + out +
                        " " + c.scene);
        INFO(r.out);
        REQUIRE(r.code == 0);
        const std::string bytes = slurp(out);
        REQUIRE(!bytes.empty());
        if (first.empty())
          first = bytes;
        else
          CHECK(bytes == first);
      }
    }
  }
}

}  // namespace
