// Materials as sums of lobes (kernels/common/material.cl). Parameters that
// are constant (values, or constant / scale / mix textures of constants) are
// folded into the material's spectra; textures that vary over the surface
// are compiled into texture trees (flatten_textures.cpp) that the kernels
// evaluate at each hit (columns "textured" below; other parameters must be
// constant). Any material takes "texture bumpmap" (a float texture; pbrt-v2
// Material::Bump).
//
// | material    | parameters (pbrt-v2 defaults)                                         | textured                 |
// | matte       | Kd 0.5, sigma 0 (degrees; Oren-Nayar when > 0)                        | Kd sigma                 |
// | plastic     | Kd 0.25, Ks 0.25, roughness 0.1                                       | Kd Ks roughness          |
// | uber        | Kd 0.25, Ks 0.25, Kr 0, Kt 0, roughness 0.1, index 1.5, opacity 1     | all                      |
// | mirror      | Kr 0.9                                                                | Kr                       |
// | glass       | Kr 1, Kt 1, index 1.5                                                 | Kr Kt index              |
// | metal       | eta, k (pbrt-v2 copper), roughness 0.01                               | roughness                |
// | shinymetal  | Ks 1, Kr 1, roughness 0.1                                             | Ks Kr roughness          |
// | substrate   | Kd 0.5, Ks 0.5, uroughness/vroughness 0.1: pbrt-v2's FresnelBlend,    | Kd Ks u/vroughness       |
// |             | with Blinn exponent 1 / mean(u, v) (isotropic: a warning if u != v)   |                          |
// | translucent | Kd 0.25, Ks 0.25, reflect 0.5, transmit 0.5, roughness 0.1: Kd, Ks    | Kd Ks roughness          |
// |             | lobes reflect x reflect and transmit x transmit (pbrt's BRDFToBTDF)   |                          |
// | mix         | namedmaterial1, namedmaterial2, amount 0.5 (spectrum): amount weights | amount                   |
// |             | namedmaterial1 and 1 - amount namedmaterial2 (pbrt-v2/v3 MixMaterial) |                          |
// | disney      | pbrt-v3's (build_disney, any file): color 0.5, metallic 0, eta 1.5,  | color                    |
// |             | roughness 0.5, ... (docs/materials.md); scatterdistance: an error     |                          |
// | measured, subsurface, kdsubsurface: diffuse with their colour, with a warning |
//
// That is pbrt-v2's set, what pbrt-v2 files get. pbrt-v3 files (syntax 3)
// get pbrt-v3's models for plastic, metal, uber, substrate, translucent and
// rough glass (build_material_v3: Trowbridge-Reitz, remaproughness), and an
// error for subsurface and kdsubsurface; disney is pbrt-v3's in any file
// (build_disney); fourier and hair are an error in any file.
// docs/materials.md has both tables.
#include "flatten/flat_scene.h"
#include "flatten/spectrum.h"
#include "flatten/textures.h"

#include <fmt/format.h>

#include <cmath>

namespace tof::flatten_detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct MatBuilder {
  Context& c;
  const MaterialEntity& m;
  TextureCompiler& tc;
  MatTex& mt;

  // The texture a parameter names when its value varies over the surface.
  const TextureEntity* varying(const char* name, const std::string& value_type) {
    const Param* p = m.params.find(name);
    if (!p || p->type != ParamType::Texture) return nullptr;
    const TextureEntity& t = tc.lookup(m.params.get_texture(name), value_type, p->loc);
    return tc.is_constant(t) ? nullptr : &t;
  }
  [[noreturn]] void not_texturable(const char* name) {
    throw SceneError(m.params.loc_of(name, m.loc),
                     fmt::format("\"{}\" of material \"{}\" must be constant (a value or a constant texture)", name,
                                 m.type.empty() ? "matte" : m.type));
  }

  // A spectrum-valued parameter: a colour, or a texture. Returns
  // TOF_NO_SPECTRUM when the value is zero everywhere. A varying texture
  // goes to the device (slot) and the lobe gets a placeholder spectrum.
  tof_uint spectrum(const char* name, double def, int slot = -1) {
    if (const TextureEntity* t = varying(name, "spectrum")) {
      if (slot < 0) not_texturable(name);
      mt.tex[slot] = tc.compile(*t);
      return c.add_constant(1.0);
    }
    const ParamSet& ps = m.params;
    const Param* p = ps.find(name);
    std::vector<double> bands;
    int nb = c.opts.nbands;
    if (p && p->type == ParamType::Texture) {
      bands = texture_bands(tc.lookup(ps.get_texture(name), "spectrum", p->loc));
    } else if (p) {
      auto s = ps.get_spectrum(name);
      bands = c.bands(*s, SpectrumUse::Reflectance);
    } else {
      bands.assign(static_cast<size_t>(nb), def);
    }
    bool zero = true;
    for (double v : bands) zero = zero && v == 0.0;
    if (zero) return TOF_NO_SPECTRUM;
    return c.add_spectrum(bands);
  }

  // Band values of a constant texture (TextureCompiler::is_constant).
  std::vector<double> texture_bands(const TextureEntity& t) {
    int nb = c.opts.nbands;
    const std::string& vt = t.value_type;
    if (t.type == "constant") {
      if (vt == "float") return std::vector<double>(static_cast<size_t>(nb), t.params.get_float("value", 1.0));
      auto s = t.params.get_spectrum("value");
      if (!s) return std::vector<double>(static_cast<size_t>(nb), 1.0);
      return c.bands(*s, SpectrumUse::Reflectance);
    }
    if (t.type == "scale") {
      auto a = operand(t, "tex1", vt, 1.0), b = operand(t, "tex2", vt, 1.0);
      for (size_t i = 0; i < a.size(); ++i) a[i] *= b[i];
      return a;
    }
    if (t.type == "mix") {
      auto a = operand(t, "tex1", vt, 0.0), b = operand(t, "tex2", vt, 1.0);
      double amount = operand(t, "amount", "float", 0.5)[0];
      for (size_t i = 0; i < a.size(); ++i) a[i] = (1.0 - amount) * a[i] + amount * b[i];
      return a;
    }
    throw SceneError(t.loc, fmt::format("texture \"{}\" is not constant", t.name));
  }

  std::vector<double> operand(const TextureEntity& t, const char* name, const std::string& value_type, double def) {
    const Param* p = t.params.find(name);
    int nb = c.opts.nbands;
    if (!p) return std::vector<double>(static_cast<size_t>(nb), def);
    if (p->type == ParamType::Texture) {
      int self = static_cast<int>(&t - c.scene.textures.data());
      return texture_bands(tc.lookup(t.params.get_texture(name), value_type, p->loc, self));
    }
    if (p->type == ParamType::Float || value_type == "float")
      return std::vector<double>(static_cast<size_t>(nb), t.params.get_float(name, def));
    auto s = t.params.get_spectrum(name);
    return c.bands(*s, SpectrumUse::Reflectance);
  }

  // A float parameter: a value or a texture (varying ones go to `slot`; the
  // returned default then only stands in).
  double scalar(const char* name, double def, int slot = -1) {
    if (const TextureEntity* t = varying(name, "float")) {
      if (slot < 0) not_texturable(name);
      mt.tex[slot] = tc.compile(*t);
      return def;
    }
    const ParamSet& ps = m.params;
    const Param* p = ps.find(name);
    double v = def;
    if (p && p->type == ParamType::Texture) {
      auto b = texture_bands(tc.lookup(ps.get_texture(name), "float", p->loc));
      v = b.empty() ? def : b[0];
    } else {
      v = ps.get_float(name, def);
    }
    // Physical quantities: a negative roughness or a non-positive index of
    // refraction renders black (or NaN) without a word.
    const std::string n = name;
    if ((n == "roughness" || n == "uroughness" || n == "vroughness" || n == "sigma") && v < 0.0)
      throw SceneError(ps.loc_of(name, m.loc), fmt::format("\"{}\" must be >= 0 (got {})", n, v));
    if ((n == "index" || n == "eta") && !(v > 0.0))
      throw SceneError(ps.loc_of(name, m.loc), fmt::format("\"{}\" (index of refraction) must be > 0 (got {})", n, v));
    return v;
  }

  tof_uint spectrum_or_default(const char* name, const SpectrumDesc& def) {
    const ParamSet& ps = m.params;
    if (ps.has(name)) return spectrum(name, 0.0);
    return c.add_spectrum(c.bands(def, SpectrumUse::Reflectance));
  }
};

Material blank() {
  Material mat{};
  mat.kd = mat.ks = mat.kr = mat.kt = mat.eta_spec = mat.k_spec = TOF_NO_SPECTRUM;
  mat.glossy_fresnel = MAT_FRESNEL_NONE;
  mat.specular_fresnel = MAT_FRESNEL_NONE;
  mat.sigma_a = 1.0f;
  mat.sigma_b = 0.0f;
  mat.exponent = 10.0f;
  mat.eta = 1.5f;
  mat.opacity = 1.0f;
  mat.refl_scale = mat.trans_scale = TOF_NO_SPECTRUM;
  mat.p_transmit = 0.0f;
  return mat;
}

void set_oren_nayar(Material& mat, double sigma_deg) {
  double s = sigma_deg * kPi / 180.0, s2 = s * s;
  mat.sigma_a = static_cast<float>(1.0 - s2 / (2.0 * (s2 + 0.33)));
  mat.sigma_b = static_cast<float>(0.45 * s2 / (s2 + 0.09));
}

bool mt_has(const MatTex& mt, int slot) { return mt.tex[slot] >= 0; }

float blinn_exponent(double roughness) {
  if (!(roughness > 0.0)) roughness = 1e-4;
  return static_cast<float>(1.0 / roughness);
}

// uber's opacity: the probability of a surface event (a varying texture
// goes to the device, MT_OPACITY).
double uber_opacity(Context& c, MatBuilder& b) {
  const ParamSet& ps = b.m.params;
  const Param* op = ps.find("opacity");
  double opacity = 1.0;
  if (op && op->type == ParamType::Texture) {
    const TextureEntity& ot = b.tc.lookup(ps.get_texture("opacity"), "spectrum", op->loc);
    if (!b.tc.is_constant(ot)) {
      b.mt.tex[MT_OPACITY] = b.tc.compile(ot);
      opacity = 0.5;  // below 1: the kernel's opacity test stays on
    } else {
      auto bands = b.texture_bands(ot);
      opacity = 0.0;
      for (double v : bands) opacity += v / static_cast<double>(bands.size());
    }
  } else if (op) {
    if (op->type == ParamType::Float) opacity = ps.get_float("opacity", 1.0);
    else {
      auto s = ps.get_spectrum("opacity");
      opacity = s ? c.mean(*s, SpectrumUse::Reflectance) : 1.0;
    }
  }
  if (opacity < 0.0 || opacity > 1.0) throw SceneError(ps.loc_of("opacity", b.m.loc), "\"opacity\" must be in [0, 1]");
  return opacity;
}

// pbrt-v3 TrowbridgeReitzDistribution::RoughnessToAlpha (the device has
// the same in kernels/common/material.cl for textured roughness).
double roughness_to_alpha(double r) {
  double x = std::log(std::max(r, 1e-3));
  return 1.62142 + x * (0.819955 + x * (0.1734 + x * (0.0171201 + x * 0.000640711)));
}

double spectrum_mean(const Context& c, tof_uint off) {
  if (off == TOF_NO_SPECTRUM) return 0.0;
  double s = 0.0;
  for (int k = 0; k < c.opts.nbands; ++k) s += c.out.spectra[off + static_cast<tof_uint>(k)];
  return s / c.opts.nbands;
}

// pbrt-v3 files: the glossy lobes are pbrt-v3's Trowbridge-Reitz microfacet
// BxDFs (docs/materials.md has the table). Returns false for the materials
// whose model does not depend on the file's version (matte, mirror, mix,
// none, ...), which build_material then builds as for pbrt-v2.
bool build_material_v3(Context& c, MatBuilder& b, Material& mat) {
  const MaterialEntity& m = b.m;
  const std::string& t = m.type;
  const ParamSet& ps = m.params;
  if (t == "kdsubsurface" || t == "subsurface")
    throw SceneError(m.loc, fmt::format("material \"{}\" is not supported (docs/materials.md lists the materials "
                                        "toftracer simulates)", t));
  if (t != "plastic" && t != "metal" && t != "uber" && t != "substrate" && t != "translucent" && t != "glass")
    return false;
  const bool remap = ps.get_bool("remaproughness", true);
  // A roughness parameter: its alpha (remapped), or for a texture the
  // stand-in 0 (the kernel evaluates and remaps it: MATM_REMAP).
  auto alpha = [&](const char* name, double def, int slot) {
    double r = b.scalar(name, def, slot);
    if (slot >= 0 && b.mt.tex[slot] >= 0) return 0.0;
    return remap ? roughness_to_alpha(r) : r;
  };
  // uroughness / vroughness, each falling back to roughness (pbrt-v3 metal, uber).
  auto alphas = [&](double def) {
    const bool hu = ps.has("uroughness"), hv = ps.has("vroughness");
    double r = (!hu || !hv) ? alpha("roughness", def, MT_ROUGH) : 0.0;
    mat.alpha_u = static_cast<float>(hu ? alpha("uroughness", def, MT_UROUGH) : r);
    mat.alpha_v = static_cast<float>(hv ? alpha("vroughness", def, MT_VROUGH) : r);
  };
  mat.distribution = MAT_DIST_TR;
  if (remap) mat.mflags |= MATM_REMAP;
  if (t == "plastic") {
    mat.kd = b.spectrum("Kd", 0.25, MT_KD);
    mat.ks = b.spectrum("Ks", 0.25, MT_KS);
    double a = alpha("roughness", 0.1, MT_ROUGH);
    mat.alpha_u = mat.alpha_v = static_cast<float>(a);
    // pbrt-v3's FresnelDielectric(1.5, 1): index 1 / 1.5 seen from the side of n.
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.eta = 1.0f / 1.5f;
  } else if (t == "metal") {
    auto table = [&](const char* name, const SpectrumDesc& def) {  // always a table: k may be 0
      if (!ps.has(name)) return c.add_spectrum(c.bands(def, SpectrumUse::Reflectance));
      tof_uint off = b.spectrum(name, 0.0);
      return off == TOF_NO_SPECTRUM ? c.add_constant(0.0) : off;
    };
    mat.eta_spec = table("eta", pbrt_v2_copper_eta());
    mat.k_spec = table("k", pbrt_v2_copper_k());
    mat.ks = c.add_constant(1.0);
    mat.glossy_fresnel = MAT_FRESNEL_CONDUCTOR;
    alphas(0.01);
  } else if (t == "uber") {
    mat.kd = b.spectrum("Kd", 0.25, MT_KD);
    mat.ks = b.spectrum("Ks", 0.25, MT_KS);
    mat.kr = b.spectrum("Kr", 0.0, MT_KR);
    mat.kt = b.spectrum("Kt", 0.0, MT_KT);
    alphas(0.1);
    mat.eta = static_cast<float>(b.scalar(ps.has("eta") ? "eta" : "index", 1.5, MT_ETA));
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.specular_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.opacity = static_cast<float>(uber_opacity(c, b));
  } else if (t == "substrate") {
    mat.kd = b.spectrum("Kd", 0.5, MT_KD);
    mat.ks = b.spectrum("Ks", 0.5, MT_KS);
    mat.alpha_u = static_cast<float>(alpha("uroughness", 0.1, MT_UROUGH));
    mat.alpha_v = static_cast<float>(alpha("vroughness", 0.1, MT_VROUGH));
    mat.glossy_fresnel = MAT_FRESNEL_BLEND;
  } else if (t == "translucent") {
    mat.kd = b.spectrum("Kd", 0.25, MT_KD);
    mat.ks = b.spectrum("Ks", 0.25, MT_KS);
    mat.alpha_u = mat.alpha_v = static_cast<float>(alpha("roughness", 0.1, MT_ROUGH));
    // pbrt-v3: MicrofacetReflection(reflect Ks, FresnelDielectric(1, 1.5))
    // and MicrofacetTransmission(transmit Ks, 1, 1.5); Lambertian
    // reflection and transmission of reflect Kd and transmit Kd.
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.eta = 1.5f;
    mat.mflags |= MATM_GLOSSY_T;
    mat.refl_scale = b.spectrum("reflect", 0.5);
    mat.trans_scale = b.spectrum("transmit", 0.5);
    double r = spectrum_mean(c, mat.refl_scale), tr = spectrum_mean(c, mat.trans_scale);
    if (r + tr <= 0.0) {
      mat.kd = mat.ks = TOF_NO_SPECTRUM;
    } else {
      mat.p_transmit = static_cast<float>(tr / (r + tr));
      if (mat.refl_scale == TOF_NO_SPECTRUM) mat.refl_scale = c.add_constant(0.0);
      if (mat.trans_scale == TOF_NO_SPECTRUM || mat.ks == TOF_NO_SPECTRUM) mat.mflags &= ~MATM_GLOSSY_T;
      c.out.features.translucent = c.out.features.translucent || tr > 0.0;
    }
  } else {  // glass
    mat.kr = b.spectrum("Kr", 1.0, MT_KR);
    mat.kt = b.spectrum("Kt", 1.0, MT_KT);
    mat.eta = static_cast<float>(b.scalar(ps.has("eta") ? "eta" : "index", 1.5, MT_ETA));
    mat.specular_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    double ur = b.scalar("uroughness", 0.0, MT_UROUGH), vr = b.scalar("vroughness", 0.0, MT_VROUGH);
    bool textured = mt_has(b.mt, MT_UROUGH) || mt_has(b.mt, MT_VROUGH);
    if (ur == 0.0 && vr == 0.0 && !textured) {  // specular: pbrt-v3 FresnelSpecular, as pbrt-v2's lobes
      mat.distribution = MAT_DIST_BLINN;
      mat.mflags = 0;
      return true;
    }
    mat.alpha_u = static_cast<float>(mt_has(b.mt, MT_UROUGH) ? 0.0 : remap ? roughness_to_alpha(ur) : ur);
    mat.alpha_v = static_cast<float>(mt_has(b.mt, MT_VROUGH) ? 0.0 : remap ? roughness_to_alpha(vr) : vr);
    // MicrofacetReflection(Kr, FresnelDielectric(1, eta)) and
    // MicrofacetTransmission(Kt, 1, eta): both in the glossy lobe.
    mat.ks = mat.kr;
    mat.kr = TOF_NO_SPECTRUM;
    mat.mflags |= MATM_GLOSSY_T | MATM_ROUGH_KT;
    if (mat.kt == TOF_NO_SPECTRUM) mat.mflags &= ~(MATM_GLOSSY_T | MATM_ROUGH_KT);
    if (mat.ks == TOF_NO_SPECTRUM && mat.kt != TOF_NO_SPECTRUM) mat.ks = c.add_constant(0.0);  // kt rides on ks
    double r = spectrum_mean(c, mat.ks), tr = spectrum_mean(c, mat.kt);
    mat.p_transmit = r + tr > 0.0 ? static_cast<float>(tr / (r + tr)) : 0.0f;
    if (b.mt.tex[MT_KR] >= 0) {  // Kr's texture is now the ks lobe's
      b.mt.tex[MT_KS] = b.mt.tex[MT_KR];
      b.mt.tex[MT_KR] = -1;
    }
  }
  // A zero alpha is a mirror the microfacet formulas cannot hold: pbrt-v3
  // itself degenerates there (RoughnessToAlpha clamps roughness at 1e-3);
  // the smallest alpha kept is 1e-4.
  mat.alpha_u = std::max(mat.alpha_u, 1e-4f);
  mat.alpha_v = std::max(mat.alpha_v, 1e-4f);
  if (mat.ks != TOF_NO_SPECTRUM) {
    c.out.features.microfacet = true;
    if (mat.alpha_u != mat.alpha_v || mt_has(b.mt, MT_UROUGH) || mt_has(b.mt, MT_VROUGH))
      c.out.features.anisotropic = true;
  }
  return true;
}

// pbrt-v3's DisneyMaterial (CreateDisneyMaterial's parameters and
// defaults; the lobes in kernels/common/material.cl, bsdf_eval_disney).
// color may be textured (the kd slot); the scalars must be constant. The
// BSSRDF (scatterdistance non-zero with thin false) is an error.
void build_disney(Context& c, MatBuilder& b, Material& mat) {
  const MaterialEntity& m = b.m;
  const ParamSet& ps = m.params;
  auto scalar = [&](const char* name, double def, double lo, double hi) {
    double v = b.scalar(name, def);
    if (!(v >= lo && v <= hi))
      throw SceneError(ps.loc_of(name, m.loc),
                       fmt::format("\"{}\" of material \"disney\" must be in [{:g}, {:g}] (got {:g})", name, lo, hi, v));
    return v;
  };
  const double metallic = scalar("metallic", 0.0, 0.0, 1.0), eta = scalar("eta", 1.5, 1e-3, 1e3);
  const double rough = scalar("roughness", 0.5, 0.0, 1.0), spec_tint = scalar("speculartint", 0.0, 0.0, 1.0);
  const double aniso = scalar("anisotropic", 0.0, 0.0, 1.0), sheen = scalar("sheen", 0.0, 0.0, 1e3);
  const double sheen_tint = scalar("sheentint", 0.5, 0.0, 1.0), cc = scalar("clearcoat", 0.0, 0.0, 1e3);
  const double cc_gloss = scalar("clearcoatgloss", 1.0, 0.0, 1.0), strans = scalar("spectrans", 0.0, 0.0, 1.0);
  const double flatness = scalar("flatness", 0.0, 0.0, 1.0), difftrans = scalar("difftrans", 1.0, 0.0, 2.0);
  const bool thin = ps.get_bool("thin", false);
  if (ps.has("scatterdistance")) {
    tof_uint sd = b.spectrum("scatterdistance", 0.0);
    if (sd != TOF_NO_SPECTRUM && !thin && (1.0 - metallic) * (1.0 - strans) > 0.0)
      throw SceneError(ps.loc_of("scatterdistance", m.loc),
                       "material \"disney\": subsurface scattering (\"scatterdistance\" non-zero, \"thin\" false) is "
                       "not supported (docs/materials.md)");
  }
  mat.kd = b.spectrum("color", 0.5, MT_KD);
  if (mat.kd == TOF_NO_SPECTRUM) mat.kd = c.add_constant(0.0);  // the lobes read it
  const double mean_c = spectrum_mean(c, mat.kd);
  mat.distribution = MAT_DIST_DISNEY;
  mat.eta = static_cast<float>(eta);
  double aspect = std::sqrt(1.0 - 0.9 * aniso);
  mat.alpha_u = static_cast<float>(std::max(0.001, rough * rough / aspect));
  mat.alpha_v = static_cast<float>(std::max(0.001, rough * rough * aspect));
  // Sampling: each strategy by a rough share of what it reflects (any
  // positive share of a lobe that is present keeps the estimate unbiased).
  const double dw = (1.0 - metallic) * (1.0 - strans), dt = thin ? 0.5 * difftrans : 0.0;
  const double w_diffuse = dw > 0.0 ? dw * (1.0 - dt) * std::max(mean_c, 0.05) + dw * sheen * 0.1 : 0.0;
  const double w_dtrans = thin ? dt * std::max(mean_c, 0.05) : 0.0;
  // Reflection against refraction 1 : 1 for a clear disney, as rough glass
  // (total internal reflection inside makes the reflection lobe carry all).
  const double w_spec = 0.1 + 0.9 * std::max(metallic, strans);
  const double w_cc = cc > 0.0 ? 0.25 * std::min(cc, 1.0) : 0.0;
  const double w_trans = strans > 0.0 ? strans * std::max(std::sqrt(std::max(mean_c, 0.0)), 0.05) : 0.0;
  const double w_sum = w_diffuse + w_dtrans + w_spec + w_cc + w_trans;
  std::vector<double> block(static_cast<size_t>(DSN_COUNT), 0.0);
  block[DSN_METALLIC] = metallic;
  block[DSN_ROUGHNESS] = rough;
  block[DSN_SPECTINT] = spec_tint;
  block[DSN_ANISOTROPIC] = aniso;
  block[DSN_SHEEN] = sheen;
  block[DSN_SHEENTINT] = sheen_tint;
  block[DSN_CLEARCOAT] = cc;
  block[DSN_CCGLOSS] = (1.0 - cc_gloss) * 0.1 + cc_gloss * 0.001;
  block[DSN_SPECTRANS] = strans;
  block[DSN_FLATNESS] = flatness;
  block[DSN_DIFFTRANS] = dt;
  block[DSN_THIN] = thin ? 1.0 : 0.0;
  block[DSN_P_DIFFUSE] = w_diffuse / w_sum;
  block[DSN_P_DTRANS] = w_dtrans / w_sum;
  block[DSN_P_SPEC] = w_spec / w_sum;
  block[DSN_P_CLEARCOAT] = w_cc / w_sum;
  block[DSN_P_TRANS] = w_trans / w_sum;
  // pbrt's Spectrum::y() over the bands (Y weights, normalised to sum 1 so
  // that white has luminance 1; the bands' mean where they miss the visible).
  const BandSpace space = c.out.band_space();
  const int nb = c.opts.nbands;
  std::vector<double> lum(static_cast<size_t>(nb), 1.0 / nb);
  if (space.rgb && nb == 3) {
    lum = {0.212671, 0.715160, 0.072169};
  } else {
    auto xyz = band_xyz_weights(space.lmin_nm, space.lmax_nm, nb);
    double sum = 0.0;
    for (const auto& w : xyz) sum += w.y;
    if (sum > 0.0)
      for (int k = 0; k < nb; ++k) lum[static_cast<size_t>(k)] = xyz[static_cast<size_t>(k)].y / sum;
  }
  block.insert(block.end(), lum.begin(), lum.end());
  mat.eta_spec = c.add_spectrum(block);
  mat.p_transmit = static_cast<float>((w_dtrans + w_trans) / w_sum);
  // bsdf_sample's lobe choice: all of it is the disney lobe (set_lobe_weights).
  c.out.features.microfacet = true;
  c.out.features.disney = true;
  if (strans > 0.0 && !thin) mat.mflags |= MATM_REFRACTS;  // the optical path length counts eta inside
  if (mat.alpha_u != mat.alpha_v) c.out.features.anisotropic = true;
}

}  // namespace

std::string mat_summary(const MaterialEntity& m) {
  std::string s = m.type.empty() ? "matte (default)" : m.type;
  if (!m.name.empty()) s += " \"" + m.name + "\"";
  return s;
}

Material build_material(Context& c, const MaterialEntity& m, TextureCompiler& tc, MatTex& mt) {
  MatBuilder b{c, m, tc, mt};
  Material mat = blank();
  const std::string& t = m.type;
  const ParamSet& ps = m.params;
  if (ps.has("bumpmap")) {  // a constant displacement leaves the normal as it is
    const Param* p = ps.find("bumpmap");
    const TextureEntity& bt = tc.lookup(ps.get_texture("bumpmap"), "float", p->loc);
    // The displacement is a length in scene units; the world is in metres.
    if (!tc.is_constant(bt)) mt.tex[MT_BUMP] = tc.compile_scaled(bt, c.scene.metres_per_unit);
  }
  if (t == "disney") {  // a pbrt-v3 material, whatever the file's version
    build_disney(c, b, mat);
    return mat;
  }
  // pbrt-v3's materials that toftracer does not simulate: an error, never a stand-in.
  if (t == "fourier" || t == "hair")
    throw SceneError(m.loc, fmt::format("material \"{}\" is not supported (docs/materials.md lists the materials "
                                        "toftracer simulates)", t));
  if (c.scene.syntax >= 3 && build_material_v3(c, b, mat)) return mat;
  // pbrt-v3 reads Material "" as "none" (no surface: MakeMaterial gives no
  // BSDF); pbrt-v2 has no such type and renders its default, matte.
  const bool none = t == "none" || t == "interface" || (t.empty() && c.scene.syntax >= 3);
  if (!none && (t.empty() || t == "matte")) {
    mat.kd = b.spectrum("Kd", 0.5, MT_KD);
    set_oren_nayar(mat, b.scalar("sigma", 0.0, MT_SIGMA));
  } else if (t == "plastic") {
    mat.kd = b.spectrum("Kd", 0.25, MT_KD);
    mat.ks = b.spectrum("Ks", 0.25, MT_KS);
    mat.exponent = blinn_exponent(b.scalar("roughness", 0.1, MT_ROUGH));
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.eta = 1.5f;
    ps.get_bool("remaproughness", true);
  } else if (t == "uber") {
    mat.kd = b.spectrum("Kd", 0.25, MT_KD);
    mat.ks = b.spectrum("Ks", 0.25, MT_KS);
    mat.kr = b.spectrum("Kr", 0.0, MT_KR);
    mat.kt = b.spectrum("Kt", 0.0, MT_KT);
    mat.exponent = blinn_exponent(b.scalar("roughness", 0.1, MT_ROUGH));
    mat.eta = static_cast<float>(b.scalar(ps.has("eta") ? "eta" : "index", 1.5, MT_ETA));
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.specular_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.opacity = static_cast<float>(uber_opacity(c, b));
    ps.get_bool("remaproughness", true);
  } else if (t == "mirror") {
    mat.kr = b.spectrum("Kr", 0.9, MT_KR);
  } else if (t == "glass") {
    mat.kr = b.spectrum("Kr", 1.0, MT_KR);
    mat.kt = b.spectrum("Kt", 1.0, MT_KT);
    mat.eta = static_cast<float>(b.scalar(ps.has("eta") ? "eta" : "index", 1.5, MT_ETA));
    mat.specular_fresnel = MAT_FRESNEL_DIELECTRIC;
    ps.get_float("uroughness", 0.0);
    ps.get_float("vroughness", 0.0);
    ps.get_bool("remaproughness", true);
  } else if (t == "metal" || t == "shinymetal") {
    if (t == "metal") {
      mat.eta_spec = b.spectrum_or_default("eta", pbrt_v2_copper_eta());
      mat.k_spec = b.spectrum_or_default("k", pbrt_v2_copper_k());
      mat.ks = c.add_constant(1.0);
      mat.glossy_fresnel = MAT_FRESNEL_CONDUCTOR;
      mat.exponent = blinn_exponent(b.scalar("roughness", 0.01, MT_ROUGH));
      ps.get_bool("remaproughness", true);
    } else {
      mat.ks = b.spectrum("Ks", 1.0, MT_KS);
      mat.kr = b.spectrum("Kr", 1.0, MT_KR);
      mat.exponent = blinn_exponent(b.scalar("roughness", 0.1, MT_ROUGH));
    }
  } else if (t == "substrate") {
    mat.kd = b.spectrum("Kd", 0.5, MT_KD);
    mat.ks = b.spectrum("Ks", 0.5, MT_KS);
    if (b.varying("uroughness", "float") || b.varying("vroughness", "float")) {  // the kernel needs both
      mt.tex[MT_UROUGH] = tc.compile_param(ps, "uroughness", "float", 0.1);
      mt.tex[MT_VROUGH] = tc.compile_param(ps, "vroughness", "float", 0.1);
    }
    double ur = mt.tex[MT_UROUGH] >= 0 ? 0.1 : b.scalar("uroughness", 0.1);
    double vr = mt.tex[MT_VROUGH] >= 0 ? 0.1 : b.scalar("vroughness", 0.1);
    mat.exponent = blinn_exponent(0.5 * (ur + vr));
    mat.glossy_fresnel = MAT_FRESNEL_BLEND;
    ps.get_bool("remaproughness", true);
    if (std::fabs(ur - vr) > 1e-9 || mt.tex[MT_UROUGH] >= 0)
      c.out.warnings.push_back(fmt::format("{}: warning: substrate's anisotropic roughness is rendered isotropic, with the mean of uroughness and vroughness", m.loc.str()));
  } else if (t == "translucent") {
    mat.kd = b.spectrum("Kd", 0.25, MT_KD);
    mat.ks = b.spectrum("Ks", 0.25, MT_KS);
    // pbrt-v2 uses FresnelDielectric(1.5, 1) here (indices swapped): the same
    // as index 1 / 1.5 seen from outside.
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.eta = 1.0f / 1.5f;
    mat.refl_scale = b.spectrum("reflect", 0.5);
    mat.trans_scale = b.spectrum("transmit", 0.5);
    auto mean = [&](tof_uint off) {
      if (off == TOF_NO_SPECTRUM) return 0.0;
      double s = 0.0;
      for (int k = 0; k < c.opts.nbands; ++k) s += c.out.spectra[off + static_cast<tof_uint>(k)];
      return s / c.opts.nbands;
    };
    double r = mean(mat.refl_scale), tr = mean(mat.trans_scale);
    if (r + tr <= 0.0) {
      mat.kd = mat.ks = TOF_NO_SPECTRUM;  // reflects and transmits nothing
    } else {
      mat.p_transmit = static_cast<float>(tr / (r + tr));
      // A zero side is written as a zero table, not "none" (which means 1).
      if (mat.refl_scale == TOF_NO_SPECTRUM) mat.refl_scale = c.add_constant(0.0);
      c.out.features.translucent = c.out.features.translucent || tr > 0.0;
    }
    mat.exponent = blinn_exponent(b.scalar("roughness", 0.1, MT_ROUGH));
  } else if (t == "measured" || t == "subsurface" || t == "kdsubsurface") {  // pbrt-v2 files
    for (const auto& p : ps.params()) p.looked_up = true;
    const char* colour = ps.has("Kd") ? "Kd" : (ps.has("Kr") ? "Kr" : nullptr);
    mat.kd = colour ? b.spectrum(colour, 0.5) : c.add_constant(0.5);
    c.out.warnings.push_back(fmt::format("{}: warning: material \"{}\" is not simulated: rendered as diffuse with its colour", m.loc.str(), t));
  } else if (none) {
    mat.opacity = 0.0f;
  } else if (t == "mix") {
    for (int k = 0; k < 2; ++k) {
      const char* pn = k == 0 ? "namedmaterial1" : "namedmaterial2";
      std::string name = ps.get_string(pn, "");
      if (name.empty()) throw SceneError(ps.loc_of(pn, m.loc), fmt::format("material \"mix\" needs \"string {}\"", pn));
      auto found = c.scene.named_materials.find(name);
      if (found == c.scene.named_materials.end())
        throw SceneError(ps.loc_of(pn, m.loc), fmt::format("named material \"{}\" is not defined", name));
      mt.mix[k] = static_cast<tof_uint>(found->second + 1);  // flat index: 0 is the default material
    }
    mt.flags |= MATF_MIX;
    mt.tex[MT_AMOUNT] = tc.compile_param(ps, "amount", "spectrum", 0.5);
  } else {
    throw SceneError(m.loc, fmt::format("material \"{}\" is not supported", t));
  }
  return mat;
}

// Lobe selection probabilities: each lobe's mean albedo over the band,
// normalised (what the kernel samples lobes by).
static void set_lobe_weights(const FlatScene& out, int nbands, Material& m) {
  auto mean = [&](tof_uint off) {
    if (off == TOF_NO_SPECTRUM) return 0.0;
    double s = 0.0;
    for (int b = 0; b < nbands; ++b) s += out.spectra[off + static_cast<tof_uint>(b)];
    return s / nbands;
  };
  if (m.distribution == MAT_DIST_DISNEY) {  // its strategies are weighted in its parameter block
    m.lobe_weight[0] = 1.0f;
    m.lobe_weight[1] = m.lobe_weight[2] = m.lobe_weight[3] = 0.0f;
    return;
  }
  double w[4] = {mean(m.kd), mean(m.ks), mean(m.kr), mean(m.kt)};
  if (m.mflags & MATM_ROUGH_KT) {  // rough glass: Kt is the glossy lobe's transmission
    w[1] += w[3];
    w[3] = 0.0;
  }
  if (m.glossy_fresnel == MAT_FRESNEL_BLEND && w[0] + w[1] > 0.0)
    w[0] = w[1] = 0.5;  // FresnelBlend samples its two halves equally (pbrt: u < 0.5)
  double sum = w[0] + w[1] + w[2] + w[3];
  for (int k = 0; k < 4; ++k) m.lobe_weight[k] = static_cast<float>(sum > 0.0 ? w[k] / sum : 0.0);
}

// Mix materials are followed on the device at most TOF_MIX_DEPTH deep.
static void check_mix_depth(const Context& c, tof_uint mi, int depth, const SourceLoc& loc) {
  const MatTex& mt = c.out.mat_tex[mi];
  if (!(mt.flags & MATF_MIX)) return;
  if (depth >= TOF_MIX_DEPTH)
    throw SceneError(loc, fmt::format("mix materials nest more than {} deep (or refer to themselves)", TOF_MIX_DEPTH));
  for (tof_uint k : mt.mix) check_mix_depth(c, k, depth + 1, loc);
}

void flatten_materials(Context& c) {
  TextureCompiler tc(c);
  auto add = [&](const MaterialEntity& m) {
    MatTex mt{};
    for (auto& s : mt.tex) s = -1;
    c.out.materials.push_back(build_material(c, m, tc, mt));
    for (int k = 0; k < MT_SLOTS; ++k)
      if (k != MT_AMOUNT && mt.tex[k] >= 0) mt.flags |= MATF_TEXTURED;
    if (mt.flags) c.out.features.textures = true;
    c.out.mat_tex.push_back(mt);
    set_lobe_weights(c.out, c.opts.nbands, c.out.materials.back());
  };
  // Material 0 is pbrt's default: matte with Kd 0.5.
  MaterialEntity def;
  def.type = "matte";
  add(def);
  for (const auto& m : c.scene.materials) {
    add(m);
    c.out.material_summaries.push_back(mat_summary(m));
  }
  for (size_t i = 0; i < c.scene.materials.size(); ++i)
    check_mix_depth(c, static_cast<tof_uint>(i + 1), 0, c.scene.materials[i].loc);
  c.out.stats.materials = static_cast<int>(c.scene.materials.size());
  c.out.stats.textures = static_cast<int>(c.scene.textures.size());
}

}  // namespace tof::flatten_detail
