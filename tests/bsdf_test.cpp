// The BSDFs of kernels/common/material.cl, run on the OpenCL CPU device
// through kernels/tests/bsdf_probe.cl, for every material in its pbrt-v2
// and pbrt-v3 forms as flatten_materials builds them from scene text:
//   * white furnace: the directional albedo (mean sampled weight) is <= 1,
//     and 1 within noise for non-absorbing dielectrics, from both sides;
//   * reciprocity: f(wo, wi) / eta_o^2 = f(wi, wo) / eta_i^2 (pbrt's
//     radiance BTDFs; eta_x the index on the side of x, 1 for reflection);
//   * the pdf that bsdf_eval returns integrates over the sphere to the
//     fraction of samples bsdf_sample returns (1 where none is lost);
//   * chi-squared: sampled directions follow that pdf (bins in cos theta
//     and phi, expected counts from the pdf's quadrature, bins expecting
//     fewer than 5 pooled, p >= 1e-3 with a fixed seed), as pbrt-v4's and
//     Mitsuba's tests do;
//   * remaproughness: a pbrt-v3 plastic's alpha is RoughnessToAlpha(r) or r.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "cl/runtime.h"
#include "flatten/flat_scene.h"
#include "render/kernel_program.h"
#include "scene/scene.h"
#include "shared/render_types.h"

using namespace tof;

namespace {

constexpr double kPi = 3.14159265358979323846;

struct F4 {
  float x, y, z, w;
};
struct F2 {
  float x, y;
};

struct Device {
  tof::cl::DeviceInfo info;
  std::unique_ptr<tof::cl::Context> ctx;
  tof::cl::Program prog;
};

// One program for every material: the v3 lobes and translucency compiled
// in (they are branches on the material's fields, so pbrt-v2 materials take
// the same code as in a render without them).
Device& device() {
  static Device d = [] {
    Device r;
    r.info = tof::cl::select_device("cpu");
    r.ctx = std::make_unique<tof::cl::Context>(r.info);
    r.prog = r.ctx->build("tests/bsdf_probe.cl", {"-DTOF_NBANDS=1", "-DTOF_HAS_TRANSLUCENT", "-DTOF_HAS_MICROFACET",
                                                  "-DTOF_HAS_ANISOTROPIC", "-DTOF_HAS_DISNEY"});
    return r;
  }();
  return d;
}

std::string sp(double v) { return "[300 " + std::to_string(v) + " 1100 " + std::to_string(v) + "]"; }

struct Mat {
  std::string label;
  Material m;
  std::vector<float> spectra;
  float eta_inside = 1.0f;  // the index behind n for transmission with refraction, else 1
  bool specular_only = false;
  bool mixed_transmission = false;  // a Lambertian and a refracting transmission (pbrt-v3 translucent)
  bool disney = false;
  int sample_shift = 0;  // the statistical checks take 2^-shift of their samples (disney: its lobes are smooth)
};

// A disney material's parameter (its block in the spectra table).
float dsn(const Mat& m, int k) { return m.spectra[m.m.eta_spec + tof_uint(k)]; }

// The material of `line` as flatten_materials builds it for a pbrt-v2 or a
// pbrt-v3 file (a v3 file: one that uses Integrator).
Mat flat_material(const std::string& label, const std::string& line, int version) {
  std::string text = std::string(version == 3 ? "Integrator \"path\"\n" : "") + "WorldBegin\n" + line + "\nWorldEnd\n";
  SceneDescription sd = parse_scene_string(text, "bsdf.pbrt");
  REQUIRE(sd.syntax == version);
  FlattenOptions o;
  o.nbands = 1;
  FlatScene fs = flatten_scene(sd, o);
  REQUIRE(fs.materials.size() == 2);
  Mat r;
  r.label = label + (version == 3 ? " (v3)" : " (v2)");
  r.m = fs.materials[1];
  r.spectra = fs.spectra;
  if (r.spectra.empty()) r.spectra.push_back(0.0f);
  const Material& m = r.m;
  // Refraction: the specular kt lobe, or the glossy lobe's transmission
  // (a Lambertian transmission does not refract).
  if (m.kt != TOF_NO_SPECTRUM || ((m.mflags & MATM_GLOSSY_T) && m.ks != TOF_NO_SPECTRUM)) r.eta_inside = m.eta;
  r.mixed_transmission = (m.mflags & MATM_GLOSSY_T) && m.ks != TOF_NO_SPECTRUM && m.kd != TOF_NO_SPECTRUM;
  r.specular_only = m.lobe_weight[0] + m.lobe_weight[1] == 0.0f;
  if (m.distribution == MAT_DIST_DISNEY) {
    // MicrofacetTransmission refracts into eta (thin surfaces too, as
    // pbrt-v3); a thin one's LambertianTransmission does not.
    r.disney = true;
    r.eta_inside = dsn(r, DSN_SPECTRANS) > 0.0f ? m.eta : 1.0f;
    r.mixed_transmission = dsn(r, DSN_SPECTRANS) > 0.0f && dsn(r, DSN_THIN) != 0.0f && dsn(r, DSN_DIFFTRANS) > 0.0f;
    // A quarter of the samples, except for a thin surface that both
    // transmissions spread over the two hemispheres: at 2^16 samples its
    // chi-squared p-values sat at 0.02-0.03 (bins expecting 5-20 dominate), at
    // 2^18 0.45-0.50.
    r.sample_shift = r.mixed_transmission ? 0 : 2;
  }
  return r;
}

struct Bound {
  tof::cl::Buffer mats, spectra;
};
Bound bind(const Mat& m) {
  auto& ctx = *device().ctx;
  return {ctx.upload(std::vector<Material>{m.m}), ctx.upload(m.spectra)};
}

// f and pdf for pairs (wo[i], wi[i]).
std::vector<F2> eval(const Mat& m, const std::vector<F4>& wo, const std::vector<F4>& wi) {
  Device& dev = device();
  Bound b = bind(m);
  auto bo = dev.ctx->upload(wo), bi = dev.ctx->upload(wi);
  auto out = dev.ctx->alloc(wo.size() * sizeof(F2));
  cl_kernel k = dev.prog.kernel("bsdf_probe_eval");
  tof::cl::KernelArgs(k, "bsdf_probe_eval").add(b.mats, b.spectra, cl_uint(0), bo, bi, out, cl_uint(wo.size())).done();
  dev.ctx->launch(k, wo.size(), 64, "bsdf_probe_eval");
  dev.ctx->finish();
  return dev.ctx->download<F2>(out, wo.size());
}

struct Samples {
  std::vector<F4> wi;  // w: 0 none, 1 non-specular, 2 specular
  std::vector<F2> wp;  // weight, pdf
};
Samples sample(const Mat& m, F4 wo, std::size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  auto uni = [&] { return float(rng() >> 8) * (1.0f / 16777216.0f); };
  std::vector<F4> u(n);
  for (auto& x : u) x = {uni(), uni(), uni(), uni()};
  Device& dev = device();
  Bound b = bind(m);
  auto bu = dev.ctx->upload(u);
  auto wi = dev.ctx->alloc(n * sizeof(F4)), wp = dev.ctx->alloc(n * sizeof(F2));
  cl_kernel k = dev.prog.kernel("bsdf_probe_sample");
  tof::cl::KernelArgs(k, "bsdf_probe_sample").add(b.mats, b.spectra, cl_uint(0), wo, bu, wi, wp, cl_uint(n)).done();
  dev.ctx->launch(k, n, 64, "bsdf_probe_sample");
  dev.ctx->finish();
  return {dev.ctx->download<F4>(wi, n), dev.ctx->download<F2>(wp, n)};
}

F4 dir(double cos_t, double phi) {
  double s = std::sqrt(std::max(0.0, 1.0 - cos_t * cos_t));
  return {float(s * std::cos(phi)), float(s * std::sin(phi)), float(cos_t), 0.0f};
}

// Regularized upper incomplete gamma Q(a, x) (series / continued fraction).
double gamma_q(double a, double x) {
  if (x <= 0.0) return 1.0;
  const double gln = std::lgamma(a);
  if (x < a + 1.0) {
    double ap = a, sum = 1.0 / a, del = sum;
    for (int n = 0; n < 100000; ++n) {
      ap += 1.0;
      del *= x / ap;
      sum += del;
      if (std::fabs(del) < std::fabs(sum) * 1e-15) break;
    }
    return 1.0 - sum * std::exp(-x + a * std::log(x) - gln);
  }
  double b = x + 1.0 - a, c = 1.0 / 1e-300, d = 1.0 / b, h = d;
  for (int i = 1; i < 100000; ++i) {
    double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::fabs(d) < 1e-300) d = 1e-300;
    c = b + an / c;
    if (std::fabs(c) < 1e-300) c = 1e-300;
    d = 1.0 / d;
    double del = d * c;
    h *= del;
    if (std::fabs(del - 1.0) < 1e-15) break;
  }
  return std::exp(-x + a * std::log(x) - gln) * h;
}

// The quadrature grid over the sphere: NC rows in cos theta (-1..1) by NP
// columns in phi, midpoints; CB x PB chi-squared bins of whole cells.
constexpr int NC = 1024, NP = 256, CB = 32, PB = 32;

struct Quadrature {
  std::vector<double> pdf;  // per cell, pdf * cell solid angle
  double integral = 0.0;
};
Quadrature quadrature(const Mat& m, F4 wo) {
  std::vector<F4> wos(std::size_t(NC) * NP, wo), wis(std::size_t(NC) * NP);
  for (int r = 0; r < NC; ++r)
    for (int c = 0; c < NP; ++c) wis[std::size_t(r) * NP + c] = dir(-1.0 + (r + 0.5) * 2.0 / NC, (c + 0.5) * 2.0 * kPi / NP);
  auto out = eval(m, wos, wis);
  Quadrature q;
  q.pdf.resize(out.size());
  const double dw = (2.0 / NC) * (2.0 * kPi / NP);
  for (std::size_t i = 0; i < out.size(); ++i) {
    q.pdf[i] = double(out[i].y) * dw;
    q.integral += q.pdf[i];
  }
  return q;
}

int bin_of(F4 w) {
  int r = std::clamp(int((w.z + 1.0) * 0.5 * CB), 0, CB - 1);
  double phi = std::atan2(double(w.y), double(w.x));
  if (phi < 0.0) phi += 2.0 * kPi;
  int c = std::clamp(int(phi / (2.0 * kPi) * PB), 0, PB - 1);
  return r * PB + c;
}

struct SamplingResult {
  double integral, valid_fraction, p_value;
  int dof;
};

// pdf integral, the fraction of non-specular samples, and the chi-squared
// p-value of their directions against the pdf.
SamplingResult check_sampling(const Mat& m, F4 wo, std::size_t n, uint32_t seed) {
  Quadrature q = quadrature(m, wo);
  std::vector<double> expected(std::size_t(CB) * PB, 0.0), observed(expected.size(), 0.0);
  for (int r = 0; r < NC; ++r)
    for (int c = 0; c < NP; ++c)
      expected[std::size_t(r / (NC / CB)) * PB + std::size_t(c / (NP / PB))] += q.pdf[std::size_t(r) * NP + c] * double(n);
  Samples s = sample(m, wo, n, seed);
  std::size_t valid = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (s.wi[i].w == 1.0f) {
      ++valid;
      observed[std::size_t(bin_of(s.wi[i]))] += 1.0;
    }
  // Pool the bins expecting fewer than 5 (pbrt-v4's chi2test).
  std::vector<std::size_t> idx(expected.size());
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return expected[a] < expected[b]; });
  double pooled_e = 0.0, pooled_o = 0.0, chi2 = 0.0;
  int dof = 0;
  bool impossible = false;
  for (std::size_t i : idx) {
    if (expected[i] == 0.0) {
      if (observed[i] > double(n) * 1e-5) impossible = true;  // samples where the pdf is 0
      pooled_o += observed[i];
    } else if (expected[i] < 5.0) {
      pooled_e += expected[i];
      pooled_o += observed[i];
    } else {
      double d = observed[i] - expected[i];
      chi2 += d * d / expected[i];
      ++dof;
    }
  }
  if (pooled_e > 0.0) {
    double d = pooled_o - pooled_e;
    chi2 += d * d / pooled_e;
    ++dof;
  }
  dof -= 1;
  double p = impossible ? 0.0 : dof > 0 ? gamma_q(0.5 * dof, 0.5 * chi2) : 1.0;
  return {q.integral, double(valid) / double(n), p, dof};
}

double roughness_to_alpha_ref(double r) {  // pbrt-v3's polynomial, written out independently
  double x = std::log(std::max(r, 1e-3));
  return 1.62142 + 0.819955 * x + 0.1734 * x * x + 0.0171201 * x * x * x + 0.000640711 * x * x * x * x;
}

// Every material, v2 and v3 forms.
std::vector<Mat> all_materials() {
  std::vector<Mat> v;
  for (int ver : {2, 3}) {
    auto add = [&](const std::string& label, const std::string& line) { v.push_back(flat_material(label, line, ver)); };
    add("matte", "Material \"matte\" \"spectrum Kd\" " + sp(0.8));
    add("matte sigma 30", "Material \"matte\" \"spectrum Kd\" " + sp(0.8) + " \"float sigma\" 30");
    add("plastic", "Material \"plastic\" \"spectrum Kd\" " + sp(0.3) + " \"spectrum Ks\" " + sp(0.6) +
                       " \"float roughness\" 0.1");
    add("metal", "Material \"metal\" \"float roughness\" 0.05");
    add("substrate", "Material \"substrate\" \"spectrum Kd\" " + sp(0.5) + " \"spectrum Ks\" " + sp(0.3) +
                         " \"float uroughness\" 0.15 \"float vroughness\" 0.15");
    add("translucent", "Material \"translucent\" \"spectrum Kd\" " + sp(0.4) + " \"spectrum Ks\" " + sp(0.3) +
                           " \"spectrum reflect\" " + sp(0.4) + " \"spectrum transmit\" " + sp(0.5) +
                           " \"float roughness\" 0.1");
    add("translucent diffuse", "Material \"translucent\" \"spectrum Kd\" " + sp(0.8) + " \"spectrum Ks\" " + sp(0.0) +
                                   " \"spectrum reflect\" " + sp(0.4) + " \"spectrum transmit\" " + sp(0.6));
    add("translucent glossy", "Material \"translucent\" \"spectrum Kd\" " + sp(0.0) + " \"spectrum Ks\" " + sp(1.0) +
                                  " \"spectrum reflect\" " + sp(0.4) + " \"spectrum transmit\" " + sp(0.6) +
                                  " \"float roughness\" 0.1");
    add("uber", "Material \"uber\" \"spectrum Kd\" " + sp(0.3) + " \"spectrum Ks\" " + sp(0.2) + " \"spectrum Kr\" " +
                    sp(0.2) + " \"spectrum Kt\" " + sp(0.2) + " \"float roughness\" 0.1");
    add("glass", "Material \"glass\" \"float index\" 1.5");
    add("mirror", "Material \"mirror\" \"spectrum Kr\" " + sp(0.9));
    if (ver == 2) {
      add("shinymetal", "Material \"shinymetal\" \"spectrum Ks\" " + sp(0.5) + " \"spectrum Kr\" " + sp(0.4) +
                            " \"float roughness\" 0.1");
    } else {
      add("plastic remap false", "Material \"plastic\" \"spectrum Kd\" " + sp(0.3) + " \"spectrum Ks\" " + sp(0.6) +
                                     " \"float roughness\" 0.2 \"bool remaproughness\" \"false\"");
      add("metal anisotropic", "Material \"metal\" \"float uroughness\" 0.1 \"float vroughness\" 0.4 "
                               "\"bool remaproughness\" \"false\"");
      add("substrate anisotropic", "Material \"substrate\" \"spectrum Kd\" " + sp(0.5) + " \"spectrum Ks\" " + sp(0.3) +
                                       " \"float uroughness\" 0.15 \"float vroughness\" 0.35 \"bool remaproughness\" \"false\"");
      add("rough glass", "Material \"glass\" \"float index\" 1.5 \"float uroughness\" 0.2 \"float vroughness\" 0.2 "
                         "\"bool remaproughness\" \"false\"");
      add("rough glass alpha 0.03", "Material \"glass\" \"float index\" 1.5 \"float uroughness\" 0.03 "
                                    "\"float vroughness\" 0.03 \"bool remaproughness\" \"false\"");
      add("rough glass anisotropic", "Material \"glass\" \"float index\" 1.33 \"float uroughness\" 0.1 "
                                     "\"float vroughness\" 0.3 \"bool remaproughness\" \"false\"");
      // pbrt-v3's disney: its lobes one group at a time, then thin surfaces.
      add("disney", "Material \"disney\" \"rgb color\" [0.6 0.6 0.6]");
      add("disney rough 1", "Material \"disney\" \"rgb color\" [0.8 0.8 0.8] \"float roughness\" 1");
      add("disney metallic anisotropic", "Material \"disney\" \"rgb color\" [0.8 0.8 0.8] \"float metallic\" 1 "
                                         "\"float roughness\" 0.4 \"float anisotropic\" 0.6");
      add("disney sheen clearcoat", "Material \"disney\" \"rgb color\" [0.5 0.5 0.5] \"float roughness\" 0.3 "
                                    "\"float sheen\" 1 \"float clearcoat\" 1 \"float clearcoatgloss\" 0.5 "
                                    "\"float speculartint\" 0.5 \"float metallic\" 0.3");
      add("disney glass", "Material \"disney\" \"rgb color\" [1 1 1] \"float spectrans\" 1 \"float roughness\" 0.4");
      add("disney glass smooth", "Material \"disney\" \"rgb color\" [1 1 1] \"float spectrans\" 1 "
                                 "\"float roughness\" 0.1 \"float eta\" 1.33");
      add("disney thin", "Material \"disney\" \"rgb color\" [0.7 0.7 0.7] \"bool thin\" \"true\" "
                         "\"float flatness\" 0.5 \"float difftrans\" 1.2");
      add("disney thin spectrans", "Material \"disney\" \"rgb color\" [0.9 0.9 0.9] \"bool thin\" \"true\" "
                                   "\"float spectrans\" 0.5 \"float difftrans\" 0.6 \"float roughness\" 0.6");
    }
  }
  return v;
}

const std::vector<Mat>& materials() {
  static const std::vector<Mat> v = all_materials();
  return v;
}

bool transmits(const Mat& m) { return m.m.kt != TOF_NO_SPECTRUM || m.m.p_transmit > 0.0f; }

}  // namespace

TEST_CASE("bsdf: the file's version picks the model (v2 Blinn, v3 Trowbridge-Reitz)") {
  for (const Mat& m : materials()) {
    INFO(m.label);
    bool v3 = m.label.find("(v3)") != std::string::npos;
    bool glossy = m.m.ks != TOF_NO_SPECTRUM;
    if (glossy && m.label.rfind("shinymetal", 0) != 0) CHECK(m.m.distribution == (v3 ? MAT_DIST_TR : MAT_DIST_BLINN));
    if (!v3) CHECK(m.m.distribution == MAT_DIST_BLINN);
  }
}

TEST_CASE("bsdf: white furnace, directional albedo <= 1, = 1 for lossless dielectrics from both sides") {
  const std::size_t n_all = 1u << 17;
  for (const Mat& m : materials()) {
    // Power needs to know which transmission a sample took: pbrt-v3's
    // translucent is checked lobe by lobe ("translucent diffuse",
    // "translucent glossy").
    if (m.mixed_transmission) continue;
    std::vector<double> cosines = {0.95, 0.6, 0.25};
    // disney from behind too: an opaque or thin one is outside on both sides.
    if (transmits(m) || m.disney) cosines.insert(cosines.end(), {-0.95, -0.6, -0.25});
    const std::size_t n = n_all >> m.sample_shift;
    for (double ct : cosines) {
      F4 wo = dir(ct, 0.7);
      Samples s = sample(m, wo, n, 17u);
      double sum = 0.0, sum2 = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        double w = s.wi[i].w > 0.0f ? double(s.wp[i].x) : 0.0;
        // Power, not radiance: a refracted sample's radiance weight carries
        // (eta_o / eta_i)^2; its power does not.
        if (s.wi[i].w > 0.0f && s.wi[i].z * wo.z < 0.0f) {
          double eo = wo.z > 0 ? 1.0 : m.eta_inside, ei = wo.z > 0 ? m.eta_inside : 1.0;
          w *= (ei / eo) * (ei / eo);
        }
        sum += w;
        sum2 += w * w;
      }
      double mean = sum / double(n), se = std::sqrt(std::max(0.0, sum2 / double(n) - mean * mean) / double(n));
      MESSAGE(m.label << " cos_o " << ct << ": albedo " << mean << " +- " << se);
      INFO(m.label << " cos_o " << ct << ": albedo " << mean << " +- " << se);
      // (A Blinn reflection below the horizon, mirrored to translucent's
      // other side, gave "translucent glossy (v2)" 1.35 at cos 0.25.)
      CHECK(mean <= 1.0 + 4.0 * se + 1e-6);
      if (m.label.rfind("glass", 0) == 0) CHECK(mean >= 1.0 - 4.0 * se);  // F + (1 - F): noise alone
      if (m.label.rfind("rough glass alpha 0.03", 0) == 0) {
        // Smith's single-scattering model misses the light that meets a
        // second microfacet: nothing measurable at alpha 0.03 except at
        // grazing from inside (1 % at cos 0.25); at alpha 0.2 it is 5 % and more.
        CHECK(mean >= 1.0 - 4.0 * se - (std::fabs(ct) < 0.5 ? 0.015 : 0.0));
      }
      if (m.label == "disney glass smooth (v3)") {
        // alpha 0.01: what Smith's separable G loses (2 % at grazing from inside).
        CHECK(mean >= 1.0 - 4.0 * se - (std::fabs(ct) < 0.5 ? 0.03 : 0.005));
      }
    }
  }
}

TEST_CASE("bsdf: reciprocity f(wo, wi) / eta_o^2 = f(wi, wo) / eta_i^2") {
  std::mt19937 rng(5u);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::size_t n = 4096;
  std::vector<F4> a(n), b(n);
  for (std::size_t i = 0; i < n; ++i) {
    a[i] = dir(2.0 * u(rng) - 1.0, 2.0 * kPi * u(rng));
    b[i] = dir(2.0 * u(rng) - 1.0, 2.0 * kPi * u(rng));
  }
  for (const Mat& m : materials()) {
    if (m.specular_only) continue;
    // pbrt-v3's translucent sums a Lambertian transmission (symmetric) and
    // a refracting one (eta-scaled): each is reciprocal in its own sense,
    // the sum in neither; its two lobes are checked alone.
    if (m.label == "translucent (v3)" || m.mixed_transmission) continue;
    INFO(m.label);
    auto f1 = eval(m, a, b), f2 = eval(m, b, a);
    int nonzero = 0, bad = 0;
    for (std::size_t i = 0; i < n; ++i) {
      auto eta = [&](const F4& w) { return w.z > 0.0f ? 1.0 : double(m.eta_inside); };
      double x = double(f1[i].x) / (eta(a[i]) * eta(a[i])), y = double(f2[i].x) / (eta(b[i]) * eta(b[i]));
      if (std::max(x, y) > 1e-6) ++nonzero;
      // Float rounding: 2e-4 for reflection; a refraction's denominator
      // (wo.wh + eta wi.wh)^2 cancels, 3e-3 (a wrong eta^2 would be 2.25x).
      bool refracts = a[i].z * b[i].z < 0.0f && m.eta_inside != 1.0f;
      if (std::fabs(x - y) > (refracts ? 3e-3 : 2e-4) * std::max(x, y) + (refracts ? 1e-5 : 1e-7)) ++bad;
    }
    CHECK(nonzero > int(n / 8));
    CHECK(bad == 0);
  }
}

TEST_CASE("bsdf: the pdf integrates to the sampled fraction and sampled directions follow it (chi-squared)") {
  const std::size_t n_all = 1u << 18;
  for (const Mat& m : materials()) {
    if (m.specular_only) continue;
    // Its lobe is narrower than the quadrature grid resolves (the furnace
    // test takes it; "rough glass" is the sampling test's dielectric).
    if (m.label.rfind("rough glass alpha 0.03", 0) == 0 || m.label == "disney glass smooth (v3)") continue;
    const std::size_t n = n_all >> m.sample_shift;
    std::vector<double> cosines = {0.9, 0.5, 0.2};
    if (transmits(m)) cosines.push_back(-0.5);
    for (double ct : cosines) {
      F4 wo = dir(ct, 0.7);
      SamplingResult r = check_sampling(m, wo, n, 23u);
      double share = double(m.m.lobe_weight[0] + m.m.lobe_weight[1]);
      MESSAGE(m.label << " cos_o " << ct << ": pdf integral " << r.integral << ", non-specular samples "
                      << r.valid_fraction << " (share " << share << "), chi2 p " << r.p_value << " (dof " << r.dof << ")");
      INFO(m.label << " cos_o " << ct);
      // The integral: what bsdf_sample returns; each sample lost (below the
      // horizon, total internal reflection) lowers both. Binomial noise of
      // the fraction, 4 sigma, plus the quadrature's 2e-3.
      double sigma = std::sqrt(r.valid_fraction * (1.0 - r.valid_fraction) / double(n));
      CHECK(std::fabs(r.integral - r.valid_fraction) <= 4.0 * sigma + 2e-3);
      CHECK(r.integral <= share + 2e-3);
      CHECK(r.p_value >= 1e-3);
    }
  }
}

TEST_CASE("bsdf: a lambertian pdf integrates to 1") {
  for (const Mat& m : materials()) {
    if (m.label.rfind("matte", 0) != 0) continue;
    for (double ct : {0.9, 0.3}) {
      Quadrature q = quadrature(m, dir(ct, 0.3));
      INFO(m.label << " " << ct);
      CHECK(q.integral == doctest::Approx(1.0).epsilon(1e-3));
    }
  }
}

TEST_CASE("bsdf: remaproughness: a v3 plastic's alpha is RoughnessToAlpha(r) when true, r when false") {
  // Ks only: at wo = wi = n the pdf is D(n) G1(n) / 4 = 1 / (4 pi alpha^2).
  for (double r : {0.05, 0.2, 0.5}) {
    for (bool remap : {true, false}) {
      Mat m = flat_material("plastic", "Material \"plastic\" \"spectrum Kd\" " + sp(0.0) + " \"spectrum Ks\" " + sp(1.0) +
                                           " \"float roughness\" " + std::to_string(r) +
                                           (remap ? "" : " \"bool remaproughness\" \"false\""),
                            3);
      F4 up = dir(1.0, 0.0);
      auto out = eval(m, {up}, {up});
      double alpha = std::sqrt(1.0 / (4.0 * kPi * double(out[0].y)));
      double want = remap ? roughness_to_alpha_ref(r) : r;
      MESSAGE("plastic roughness " << r << " remap " << remap << ": alpha from the pdf " << alpha << ", expected " << want);
      CHECK(alpha == doctest::Approx(want).epsilon(1e-4));
      // f at normal incidence: D G F / 4 with F = ((1 - 1.5) / (1 + 1.5))^2.
      CHECK(double(out[0].x) == doctest::Approx(0.04 / (4.0 * kPi * want * want)).epsilon(1e-3));
    }
  }
}

TEST_CASE("bsdf: fourier and hair are errors, never a stand-in") {
  for (const char* t : {"fourier", "hair"}) {
    std::string text = std::string("Integrator \"path\"\nWorldBegin\n  Material \"") + t + "\"\nWorldEnd\n";
    SceneDescription sd = parse_scene_string(text, "m.pbrt");
    std::string want = std::string("m.pbrt:3:3: error: material \"") + t + "\" is not supported";
    CHECK_THROWS_WITH(flatten_scene(sd, FlattenOptions{}), doctest::Contains(want.c_str()));
  }
  SceneDescription sd = parse_scene_string("Integrator \"path\"\nWorldBegin\nMaterial \"kdsubsurface\"\nWorldEnd\n", "k.pbrt");
  CHECK_THROWS_WITH(flatten_scene(sd, FlattenOptions{}), doctest::Contains("k.pbrt:3:1: error: material \"kdsubsurface\""));
}

TEST_CASE("bsdf: the lanes kernel: Lambert in vectors, glossy lobes lane by lane, every other material by shade_vertex") {
  // pbrt-v3 syntax, or pbrt-v2's with head "SurfaceIntegrator \"path\"".
  auto scene = [](const std::string& material, const std::string& light = "",
                  const std::string& head = "Integrator \"path\"") {
    std::string text = head + "\nWorldBegin\n" + light + material +
                       "\nShape \"sphere\" \"float radius\" 1\nWorldEnd\n";
    FlattenOptions o;
    o.nbands = 1;
    return flatten_scene(parse_scene_string(text, "l.pbrt"), o);
  };
  auto lanes = [&](const std::string& material, const std::string& light = "") {
    return lanes_scene(scene(material, light));
  };
  auto scalar_lobes = [&](const std::string& material, const std::string& light = "") {
    return lanes_scalar_lobes(scene(material, light));
  };
  // The last material (the sphere's) is shade_vertex's (MATM_LANES_SCALAR).
  auto vertex = [&](const std::string& material, const std::string& light = "") {
    const FlatScene fs = scene(material, light);
    REQUIRE(lanes_scene(fs));
    return (fs.materials.back().mflags & MATM_LANES_SCALAR) != 0u && lanes_scalar_vertices(fs);
  };
  const std::string area = "AttributeBegin\nAreaLightSource \"diffuse\"\nTranslate 0 0 3\nShape \"disk\"\nAttributeEnd\n";
  CHECK(lanes("Material \"matte\""));
  CHECK_FALSE(scalar_lobes("Material \"matte\""));
  CHECK_FALSE(vertex("Material \"matte\""));
  CHECK(lanes("Material \"plastic\" \"spectrum Ks\" " + sp(0.0)));  // Lambert alone
  CHECK_FALSE(scalar_lobes("Material \"plastic\" \"spectrum Ks\" " + sp(0.0)));
  // Trowbridge-Reitz reflection: bsdf_eval / bsdf_sample lane by lane in
  // the vector code, without MIS; with an area light (MIS) shade_vertex's.
  CHECK(scalar_lobes("Material \"plastic\""));
  CHECK_FALSE(vertex("Material \"plastic\""));
  CHECK(scalar_lobes("Material \"metal\""));
  CHECK(vertex("Material \"plastic\"", area));
  CHECK_FALSE(scalar_lobes("Material \"plastic\"", area));
  // pbrt-v3's metal and plastic (isotropic, untextured, without MIS): their
  // lobes in vectors (MATM_LANES_TR, common/microfacet_lanes.cl at the packet width).
  auto metal_lanes = [&](const std::string& material, const std::string& light = "") {
    return (scene(material, light).materials.back().mflags & MATM_LANES_TR) != 0u;
  };
  CHECK(metal_lanes("Material \"metal\""));
  CHECK(metal_lanes("Material \"metal\" \"float roughness\" 0.3 \"bool remaproughness\" \"false\""));
  CHECK(metal_lanes("Material \"plastic\""));
  CHECK_FALSE(metal_lanes("Material \"plastic\"", area));
  CHECK_FALSE(metal_lanes("Material \"matte\""));
  CHECK_FALSE(metal_lanes("Material \"substrate\""));
  CHECK_FALSE(metal_lanes("Texture \"c\" \"spectrum\" \"checkerboard\"\nMaterial \"plastic\" \"texture Kd\" \"c\""));
  CHECK_FALSE(metal_lanes("Material \"metal\"", area));
  CHECK_FALSE(metal_lanes("Material \"metal\" \"float uroughness\" 0.1 \"float vroughness\" 0.3"));
  CHECK_FALSE(metal_lanes("Texture \"f\" \"float\" \"checkerboard\"\nMaterial \"metal\" \"texture roughness\" \"f\""));
  // pbrt-v2's Blinn lobes (metal, plastic, uber) likewise (MATM_LANES_BLINN).
  auto blinn_lanes = [&](const std::string& material) {
    const FlatScene fs = scene(material, "", "SurfaceIntegrator \"path\"");
    REQUIRE(fs.materials.back().distribution == MAT_DIST_BLINN);
    return (fs.materials.back().mflags & MATM_LANES_BLINN) != 0u && !(fs.materials.back().mflags & MATM_LANES_TR);
  };
  CHECK(blinn_lanes("Material \"metal\""));
  CHECK(blinn_lanes("Material \"plastic\""));
  CHECK(blinn_lanes("Material \"uber\" \"spectrum Kr\" " + sp(0.0)));
  CHECK_FALSE(blinn_lanes("Material \"substrate\""));
  CHECK_FALSE(blinn_lanes("Material \"shinymetal\""));
  CHECK_FALSE(blinn_lanes("Material \"matte\""));
  CHECK_FALSE(vertex("Material \"matte\"", area));
  // Anisotropic lobes (dpdu), specular and transmitting lobes, translucency,
  // disney, Oren-Nayar, FresnelBlend, opacity: shade_vertex's.
  CHECK(vertex("Material \"metal\" \"float uroughness\" 0.1 \"float vroughness\" 0.3"));
  CHECK(vertex("Material \"glass\" \"float uroughness\" 0.1 \"float vroughness\" 0.1"));
  CHECK(vertex("Material \"mirror\""));
  CHECK(vertex("Material \"translucent\" \"spectrum Kd\" " + sp(0.0)));
  CHECK(vertex("Material \"disney\""));
  CHECK(vertex("Material \"matte\" \"float sigma\" 20"));
  CHECK(vertex("Material \"substrate\""));
  CHECK(vertex("Material \"uber\" \"spectrum opacity\" " + sp(0.5)));
  // Textures: textured reflectances in the vector code (Kd of matte, Kd and
  // Ks of plastic, material_at lane by lane); other textured parameters,
  // bump maps and mix materials shade_vertex's.
  const std::string ck = "Texture \"c\" \"spectrum\" \"checkerboard\"\nTexture \"f\" \"float\" \"checkerboard\"\n";
  CHECK_FALSE(vertex(ck + "Material \"matte\" \"texture Kd\" \"c\""));
  CHECK_FALSE(scalar_lobes(ck + "Material \"matte\" \"texture Kd\" \"c\""));
  CHECK_FALSE(vertex(ck + "Material \"plastic\" \"texture Kd\" \"c\" \"texture Ks\" \"c\""));
  CHECK(vertex(ck + "Material \"matte\" \"texture Kd\" \"c\" \"texture bumpmap\" \"f\""));
  CHECK(vertex(ck + "Material \"matte\" \"texture sigma\" \"f\""));
  CHECK(vertex(ck + "Material \"plastic\" \"texture roughness\" \"f\""));
  CHECK(vertex(ck + "MakeNamedMaterial \"a\" \"string type\" \"matte\"\n"
                    "MakeNamedMaterial \"b\" \"string type\" \"plastic\"\n"
                    "Material \"mix\" \"string namedmaterial1\" \"a\" \"string namedmaterial2\" \"b\" "
                    "\"texture amount\" \"c\""));
}

TEST_CASE("bsdf: disney at normal incidence, closed forms") {
  // wo = wi = n: the Schlick weights are 0, cos theta_d = 1, so DisneyRetro
  // is 0 and DisneyDiffuse color / pi; at roughness 1 alpha = 1, D(n) = 1 / pi,
  // G1(n) = 1, so the specular lobe is F / (4 pi) with F = FrDielectric(1) =
  // 0.04 (eta 1.5) or Schlick's R0 = color (metallic 1).
  struct Case {
    const char* params;
    double f;
  };
  for (const Case& k : {Case{"\"rgb color\" [0.5 0.5 0.5] \"float roughness\" 1", 0.5 / kPi + 0.04 / (4.0 * kPi)},
                        Case{"\"rgb color\" [0.8 0.8 0.8] \"float roughness\" 1 \"float metallic\" 1", 0.8 / (4.0 * kPi)},
                        Case{"\"rgb color\" [0.5 0.5 0.5] \"float roughness\" 1 \"float spectrans\" 0.5",
                             0.5 * 0.5 / kPi + 0.04 / (4.0 * kPi)}}) {
    Mat m = flat_material("disney", std::string("Material \"disney\" ") + k.params, 3);
    INFO(k.params);
    F4 up = dir(1.0, 0.0);
    auto out = eval(m, {up}, {up});
    CHECK(double(out[0].x) == doctest::Approx(k.f).epsilon(1e-4));
    double pdf = double(dsn(m, DSN_P_DIFFUSE)) / kPi + double(dsn(m, DSN_P_SPEC)) / (4.0 * kPi);
    CHECK(double(out[0].y) == doctest::Approx(pdf).epsilon(1e-4));
  }
  // Disney's separable G: metallic 1, color 1 (F = 1), roughness sqrt(0.5)
  // (alpha 0.5), wo and wi mirrored about n at cos 0.6 (wh = n): f = D(n)
  // G1(wo) G1(wi) / (4 cos^2) with D(n) = 1 / (pi alpha^2) and G1 = 1 / (1 +
  // Lambda), Lambda = (-1 + sqrt(1 + alpha^2 tan^2)) / 2; Smith's correlated
  // 1 / (1 + 2 Lambda) would be 0.8 % higher.
  Mat m = flat_material("disney", "Material \"disney\" \"rgb color\" [1 1 1] \"float metallic\" 1 \"float roughness\" " +
                                      std::to_string(std::sqrt(0.5)), 3);
  const double a = 0.5, c = 0.6, t2 = (1.0 - c * c) / (c * c);
  const double lambda = 0.5 * (-1.0 + std::sqrt(1.0 + a * a * t2)), g1 = 1.0 / (1.0 + lambda);
  auto out = eval(m, {dir(c, 0.0)}, {dir(c, kPi)});
  CHECK(double(out[0].x) == doctest::Approx(g1 * g1 / (kPi * a * a * 4.0 * c * c)).epsilon(2e-4));
}

TEST_CASE("bsdf: disney furnace at roughness 0 against its closed form") {
  // Roughness 0: DisneyRetro is 0 and the specular lobe a mirror (alpha
  // 0.001) of FrDielectric(cos_o, 1, 1.5), so the directional albedo is
  // c (1 - F_o / 2) int (1 - F_i / 2) cos / pi = c (1 - F_o / 2) 41 / 42
  // (int_0^1 2 mu (1 - mu)^5 = 1 / 21) plus FrDielectric(cos_o).
  auto fr = [](double ci, double eta) {  // unpolarised Fresnel, from outside
    double st = std::sqrt(std::max(0.0, 1.0 - ci * ci)) / eta, ct = std::sqrt(1.0 - st * st);
    double rpar = (eta * ci - ct) / (eta * ci + ct), rper = (ci - eta * ct) / (ci + eta * ct);
    return 0.5 * (rpar * rpar + rper * rper);
  };
  Mat m = flat_material("disney", "Material \"disney\" \"rgb color\" [0.6 0.6 0.6] \"float roughness\" 0", 3);
  const std::size_t n = 1u << 15;
  for (double ct : {0.95, 0.6, 0.25}) {
    Samples s = sample(m, dir(ct, 0.4), n, 31u);
    double sum = 0.0, sum2 = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      double w = s.wi[i].w > 0.0f ? double(s.wp[i].x) : 0.0;
      sum += w;
      sum2 += w * w;
    }
    double mean = sum / double(n), se = std::sqrt(std::max(0.0, sum2 / double(n) - mean * mean) / double(n));
    double fo = std::pow(1.0 - ct, 5.0), want = 0.6 * (1.0 - 0.5 * fo) * 41.0 / 42.0 + fr(ct, 1.5);
    MESSAGE("disney roughness 0 cos_o " << ct << ": albedo " << mean << " +- " << se << ", closed form " << want);
    // 5e-4: what the mirror's G at alpha 0.001 may lose.
    CHECK(std::fabs(mean - want) <= 4.0 * se + 5e-4);
  }
}

TEST_CASE("bsdf: disney: the BSSRDF and textured scalars are errors, textured color is not") {
  auto flat = [](const std::string& body) {
    std::string text = "Integrator \"path\"\nWorldBegin\n" + body + "\nWorldEnd\n";
    return flatten_scene(parse_scene_string(text, "d.pbrt"), FlattenOptions{});
  };
  CHECK_THROWS_WITH(flat("Material \"disney\" \"rgb scatterdistance\" [0.1 0.1 0.1]"),
                    doctest::Contains("d.pbrt:3:19: error: material \"disney\": subsurface scattering"));
  // thin (or no diffuse part): pbrt-v3 ignores scatterdistance there.
  CHECK_NOTHROW(flat("Material \"disney\" \"rgb scatterdistance\" [0.1 0.1 0.1] \"bool thin\" \"true\""));
  const std::string tex = "Texture \"c\" \"float\" \"checkerboard\"\n";
  CHECK_THROWS_WITH(flat(tex + "Material \"disney\" \"texture roughness\" \"c\""),
                    doctest::Contains("\"roughness\" of material \"disney\" must be constant"));
  CHECK_THROWS_WITH(flat("Material \"disney\" \"float metallic\" 1.5"),
                    doctest::Contains("\"metallic\" of material \"disney\" must be in [0, 1]"));
  FlatScene fs = flat("Texture \"k\" \"spectrum\" \"checkerboard\"\nMaterial \"disney\" \"texture color\" \"k\"");
  CHECK(fs.features.disney);
  CHECK(fs.features.textures);
  std::string defs;
  for (const auto& d : fs.features.defines()) defs += d + " ";
  CHECK(defs.find("-DTOF_HAS_DISNEY") != std::string::npos);
  CHECK(defs.find("-DTOF_HAS_MICROFACET") != std::string::npos);
  CHECK(flat("Material \"plastic\"").features.disney == false);
  // pbrt-v3's material in a file without pbrt-v3 directives: the same model.
  FlatScene v2 = flatten_scene(parse_scene_string("WorldBegin\nMaterial \"disney\"\nWorldEnd\n", "d2.pbrt"), FlattenOptions{});
  REQUIRE(v2.materials.size() == 2);
  CHECK(v2.materials[1].distribution == MAT_DIST_DISNEY);
}
