// Materials whose closed forms the other suites do not cover: translucent's
// diffuse transmission and reflection (pbrt-v2 TranslucentMaterial:
// Lambertian(reflect * Kd) + BRDFToBTDF(Lambertian(transmit * Kd))).
#include "render_support.h"

#include <doctest/doctest.h>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

using namespace tof_test;

namespace {

constexpr double kPi = 3.14159265358979323846;

// An orthographic camera at z = 5 looks down at a quad in z = 0 (translucent,
// Kd 0.5, Ks 0, reflect 0.3, transmit 0.6) over a 0.02 m square, a point light
// of intensity I = 2 on the axis at height h = +1 (front) or -1 (behind).
// Every pixel sees L = Kd * s / pi * I cos / d^2 with s = reflect or transmit,
// cos / d^2 = 1 / (1 + r^2)^(3/2) within 4e-4 of 1 over the square.
std::string slab(double light_z, const std::string& integrator) {
  std::ostringstream s;
  s << "LookAt 0 0 5  0 0 0  0 1 0\nCamera \"orthographic\" \"float screenwindow\" [-0.01 0.01 -0.01 0.01]\n"
    << "Film \"image\" \"integer xresolution\" [4] \"integer yresolution\" [4]\n"
    << "Sampler \"random\" \"integer pixelsamples\" [4]\n"
    << integrator << "\nWorldBegin\n"
    << "LightSource \"point\" \"point from\" [0 0 " << light_z << "] \"spectrum I\" [300 2 1100 2]\n"
    << "Material \"translucent\" \"spectrum Kd\" [300 0.5 1100 0.5] \"spectrum Ks\" [300 0 1100 0]\n"
    << "  \"spectrum reflect\" [300 0.3 1100 0.3] \"spectrum transmit\" [300 0.6 1100 0.6]\n"
    << "Shape \"trianglemesh\" \"integer indices\" [0 1 2 0 2 3] \"point P\" [-1 -1 0  1 -1 0  1 1 0  -1 1 0]\n"
    << "WorldEnd\n";
  return s.str();
}

}  // namespace

TEST_CASE("translucent: Kd reflects reflect x Kd / pi and transmits transmit x Kd / pi") {
  TempDir dir("translucent");
  const double front = 0.5 * 0.3 / kPi * 2.0, back = 0.5 * 0.6 / kPi * 2.0;
  for (const char* integ : {"SurfaceIntegrator \"directlighting\"", "SurfaceIntegrator \"path\" \"integer maxdepth\" [0]"}) {
    INFO(integ);
    auto f = render_L(dir, "front", slab(1.0, integ));
    auto b = render_L(dir, "back", slab(-1.0, integ));
    for (float v : f) CHECK(v == doctest::Approx(front).epsilon(5e-4));
    for (float v : b) CHECK(v == doctest::Approx(back).epsilon(5e-4));
  }
}

// A furnace of two surfaces: the camera inside an emitting sphere (Le 1,
// matte Kd 0) looks through a translucent disk at the sphere's wall. Without
// the disk the camera sees Le; through it, Le * (t + r) for a diffuse slab of
// Kd 1 under uniform radiance Le from both sides: each side's incident
// radiance is Le, transmitted t Le + reflected r Le (the ks lobe is off).
TEST_CASE("translucent: a slab under uniform radiance Le on both sides shows (reflect + transmit) Le") {
  TempDir dir("translucent_furnace");
  const double r = 0.3, t = 0.6;
  std::ostringstream s;
  s << "LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [20]\n"
    << "Film \"image\" \"integer xresolution\" [16] \"integer yresolution\" [16]\n"
    << "Sampler \"random\" \"integer pixelsamples\" [256]\nSurfaceIntegrator \"path\" \"integer maxdepth\" [2]\nWorldBegin\n"
    << "AttributeBegin\nReverseOrientation\nMaterial \"matte\" \"spectrum Kd\" [300 0 1100 0]\n"
    << "AreaLightSource \"diffuse\" \"spectrum L\" [300 1 1100 1]\nShape \"sphere\" \"float radius\" [10]\nAttributeEnd\n"
    << "Material \"translucent\" \"spectrum Kd\" [300 1 1100 1] \"spectrum Ks\" [300 0 1100 0]\n"
    << "  \"spectrum reflect\" [300 " << r << " 1100 " << r << "] \"spectrum transmit\" [300 " << t << " 1100 " << t << "]\n"
    << "Translate 0 0 2\nShape \"disk\" \"float radius\" [3]\nWorldEnd\n";
  auto L = render_L(dir, "furnace", s.str());
  double sum = 0, sum2 = 0;
  for (float v : L) sum += v, sum2 += double(v) * v;
  double n = double(L.size()), mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
  MESSAGE("translucent furnace: mean " << mean << " expected " << r + t << ", pixel sd " << sd);
  // The sphere (Kd 0) adds no bounce and the flat disk cannot see itself, so
  // the light sample alone is the estimate: unbiased, its noise from the
  // sampled point's cosines. The pixels are independent means of 256
  // samples: 5 standard errors of their mean (about 0.015). Without the
  // transmission the mean would be 0.3, with the reflection scaled twice
  // (Kd not multiplied by reflect) 1.2.
  CHECK(std::abs(mean - (r + t)) < 5 * sd / std::sqrt(n));
}

// substrate is pbrt-v2's FresnelBlend(Rd = Kd, Rs = Ks, Blinn exponent
// 1 / roughness): f = 28 / (23 pi) Rd (1 - Rs) (1 - (1 - cos_i / 2)^5)
// (1 - (1 - cos_o / 2)^5) + D(wh) / (4 |wi.wh| max(cos_i, cos_o)) F(wi.wh),
// D = (e + 2) / (2 pi) cos_h^e, F = Rs + (1 - wi.wh)^5 (1 - Rs). An
// orthographic camera looks straight down (wo = +z) at a 2 mm square of the
// plane z = 0 around the origin; a point light of intensity I at (x, 0, h)
// gives L = f I cos_i / d^2 there. A pixel centre 0.5 mm off the axis
// changes cos_i / d^2 by up to 0.07 % and f by less (the specular peak is
// several degrees wide at e = 10): 3e-3 covers it (measured: 4e-4, 6e-4).
TEST_CASE("substrate: pbrt-v2's FresnelBlend under a point light, two geometries") {
  TempDir dir("substrate");
  const double Rd = 0.5, Rs = 0.2, e = 10.0, I = 2.0;
  auto fresnel_blend = [&](double ix, double iz) {  // wi = (ix, 0, iz) unit, wo = (0, 0, 1)
    double cos_i = iz, cos_o = 1.0;
    double hx = ix, hz = iz + 1.0, hl = std::sqrt(hx * hx + hz * hz);
    hx /= hl, hz /= hl;
    double ih = ix * hx + iz * hz;
    double D = (e + 2) / (2 * kPi) * std::pow(hz, e);
    double spec = D / (4 * ih * std::max(cos_i, cos_o));
    double F = Rs + std::pow(1 - ih, 5) * (1 - Rs);
    double diff = 28.0 / (23.0 * kPi) * Rd * (1 - Rs) * (1 - std::pow(1 - 0.5 * cos_i, 5)) * (1 - std::pow(1 - 0.5 * cos_o, 5));
    return diff + spec * F;
  };
  for (double lx : {0.3, 1.5}) {
    const double h = 1.0, d2 = lx * lx + h * h, ix = lx / std::sqrt(d2), iz = h / std::sqrt(d2);
    std::ostringstream s;
    s << "LookAt 0 0 5  0 0 0  0 1 0\nCamera \"orthographic\" \"float screenwindow\" [-0.001 0.001 -0.001 0.001]\n"
      << "Film \"image\" \"integer xresolution\" [2] \"integer yresolution\" [2]\n"
      << "Sampler \"random\" \"integer pixelsamples\" [4]\nSurfaceIntegrator \"directlighting\"\nWorldBegin\n"
      << "LightSource \"point\" \"point from\" [" << lx << " 0 " << h << "] \"spectrum I\" [300 " << I << " 1100 " << I << "]\n"
      << "Material \"substrate\" \"spectrum Kd\" [300 " << Rd << " 1100 " << Rd << "] \"spectrum Ks\" [300 " << Rs << " 1100 " << Rs
      << "] \"float uroughness\" [0.1] \"float vroughness\" [0.1]\n"
      << "Shape \"trianglemesh\" \"integer indices\" [0 1 2 0 2 3] \"point P\" [-1 -1 0  1 -1 0  1 1 0  -1 1 0]\nWorldEnd\n";
    auto L = render_L(dir, "sub", s.str());
    const double expected = fresnel_blend(ix, iz) * I * iz / d2;
    MESSAGE("substrate, light at x = " << lx << ": L " << L[0] << " expected " << expected);
    for (float v : L) CHECK(v == doctest::Approx(expected).epsilon(3e-3));
  }
}
