// Materials as sums of lobes (kernels/common/material.cl). Textures: constant
// and scale-of-constant textures are folded into the material's spectra; the
// other texture classes fail with a clear message until textures land.
//
// | material    | parameters (pbrt-v2 defaults)                                         |
// | matte       | Kd 0.5, sigma 0 (degrees; Oren-Nayar when > 0)                        |
// | plastic     | Kd 0.25, Ks 0.25, roughness 0.1                                       |
// | uber        | Kd 0.25, Ks 0.25, Kr 0, Kt 0, roughness 0.1, index 1.5, opacity 1     |
// | mirror      | Kr 0.9                                                                |
// | glass       | Kr 1, Kt 1, index 1.5                                                 |
// | metal       | eta, k (pbrt-v2 copper), roughness 0.01                               |
// | substrate   | Kd 0.5, Ks 0.5, uroughness/vroughness 0.1 (Kd + dielectric glossy)    |
// | translucent | Kd 0.25, Ks 0.25, reflect 0.5, transmit 0.5 (reflection part only)    |
// | measured, subsurface, kdsubsurface: diffuse with their colour, with a warning |
#include "flatten/flat_scene.h"
#include "flatten/spectrum.h"

#include <fmt/format.h>

#include <cmath>

namespace tof::flatten_detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

const TextureEntity* find_texture(const SceneDescription& s, const std::string& name,
                                  const std::string& value_type) {
  const TextureEntity* found = nullptr;
  for (const auto& t : s.textures)  // the last definition wins, as in pbrt
    if (t.name == name && (value_type.empty() || t.value_type == value_type)) found = &t;
  return found;
}

struct MatBuilder {
  Context& c;
  const MaterialEntity& m;

  // A spectrum-valued parameter: a colour, or a constant texture. Returns
  // TOF_NO_SPECTRUM when the value is zero everywhere.
  tof_uint spectrum(const char* name, double def, bool* present = nullptr) {
    const ParamSet& ps = m.params;
    if (present) *present = ps.has(name);
    const Param* p = ps.find(name);
    std::vector<double> bands;
    const auto& it = c.out.integrator;
    int nb = c.opts.nbands;
    if (p && p->type == ParamType::Texture) {
      bands = texture_bands(ps.get_texture(name), p->loc, "spectrum");
    } else if (p) {
      auto s = ps.get_spectrum(name);
      bands = spectrum_bands(*s, it.lambda_min_nm, it.lambda_max_nm, nb, SpectrumUse::Reflectance);
    } else {
      bands.assign(static_cast<size_t>(nb), def);
    }
    bool zero = true;
    for (double v : bands) zero = zero && v == 0.0;
    if (zero) return TOF_NO_SPECTRUM;
    return c.add_spectrum(bands);
  }

  std::vector<double> texture_bands(const std::string& tex, const SourceLoc& loc,
                                    const std::string& value_type) {
    const TextureEntity* t = find_texture(c.scene, tex, value_type);
    if (!t) throw SceneError(loc, fmt::format("{} texture \"{}\" is not defined", value_type, tex));
    const auto& it = c.out.integrator;
    int nb = c.opts.nbands;
    if (t->type == "constant") {
      if (value_type == "float") return std::vector<double>(static_cast<size_t>(nb), t->params.get_float("value", 1.0));
      auto s = t->params.get_spectrum("value");
      if (!s) return std::vector<double>(static_cast<size_t>(nb), 1.0);
      return spectrum_bands(*s, it.lambda_min_nm, it.lambda_max_nm, nb, SpectrumUse::Reflectance);
    }
    if (t->type == "scale") {
      auto a = operand(*t, "tex1", value_type), b = operand(*t, "tex2", value_type);
      for (size_t i = 0; i < a.size(); ++i) a[i] *= b[i];
      return a;
    }
    throw SceneError(t->loc, fmt::format("texture class \"{}\" is not supported yet (only \"constant\" and \"scale\" of constants)", t->type));
  }

  std::vector<double> operand(const TextureEntity& t, const char* name, const std::string& value_type) {
    const Param* p = t.params.find(name);
    int nb = c.opts.nbands;
    if (!p) return std::vector<double>(static_cast<size_t>(nb), 1.0);
    if (p->type == ParamType::Texture) return texture_bands(t.params.get_texture(name), p->loc, value_type);
    if (p->type == ParamType::Float) return std::vector<double>(static_cast<size_t>(nb), t.params.get_float(name, 1.0));
    auto s = t.params.get_spectrum(name);
    return spectrum_bands(*s, c.out.integrator.lambda_min_nm, c.out.integrator.lambda_max_nm, nb, SpectrumUse::Reflectance);
  }

  double scalar(const char* name, double def) {
    const ParamSet& ps = m.params;
    const Param* p = ps.find(name);
    if (p && p->type == ParamType::Texture) {
      auto b = texture_bands(ps.get_texture(name), p->loc, "float");
      return b.empty() ? def : b[0];
    }
    return ps.get_float(name, def);
  }

  tof_uint spectrum_or_default(const char* name, const SpectrumDesc& def) {
    const ParamSet& ps = m.params;
    const auto& it = c.out.integrator;
    if (ps.has(name)) return spectrum(name, 0.0);
    return c.add_spectrum(spectrum_bands(def, it.lambda_min_nm, it.lambda_max_nm, c.opts.nbands, SpectrumUse::Reflectance));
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
  return mat;
}

void set_oren_nayar(Material& mat, double sigma_deg) {
  double s = sigma_deg * kPi / 180.0, s2 = s * s;
  mat.sigma_a = static_cast<float>(1.0 - s2 / (2.0 * (s2 + 0.33)));
  mat.sigma_b = static_cast<float>(0.45 * s2 / (s2 + 0.09));
}

float blinn_exponent(double roughness) {
  if (!(roughness > 0.0)) roughness = 1e-4;
  return static_cast<float>(1.0 / roughness);
}

}  // namespace

std::string mat_summary(const MaterialEntity& m) {
  std::string s = m.type.empty() ? "matte (default)" : m.type;
  if (!m.name.empty()) s += " \"" + m.name + "\"";
  return s;
}

Material build_material(Context& c, const MaterialEntity& m) {
  MatBuilder b{c, m};
  Material mat = blank();
  const std::string& t = m.type;
  const ParamSet& ps = m.params;
  if (ps.has("bumpmap")) {
    ps.get_texture("bumpmap");
    c.out.warnings.push_back(fmt::format("{}: warning: bump mapping is not supported yet; \"bumpmap\" is ignored", ps.loc_of("bumpmap", m.loc).str()));
  }
  if (t.empty() || t == "matte") {
    mat.kd = b.spectrum("Kd", 0.5);
    set_oren_nayar(mat, b.scalar("sigma", 0.0));
  } else if (t == "plastic") {
    mat.kd = b.spectrum("Kd", 0.25);
    mat.ks = b.spectrum("Ks", 0.25);
    mat.exponent = blinn_exponent(b.scalar("roughness", 0.1));
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.eta = 1.5f;
    ps.get_bool("remaproughness", true);
  } else if (t == "uber") {
    mat.kd = b.spectrum("Kd", 0.25);
    mat.ks = b.spectrum("Ks", 0.25);
    mat.kr = b.spectrum("Kr", 0.0);
    mat.kt = b.spectrum("Kt", 0.0);
    mat.exponent = blinn_exponent(b.scalar("roughness", 0.1));
    mat.eta = static_cast<float>(b.scalar(ps.has("eta") ? "eta" : "index", 1.5));
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    mat.specular_fresnel = MAT_FRESNEL_DIELECTRIC;
    const Param* op = ps.find("opacity");
    double opacity = 1.0;
    if (op) {
      if (op->type == ParamType::Float) opacity = ps.get_float("opacity", 1.0);
      else {
        auto s = ps.get_spectrum("opacity");
        opacity = s ? spectrum_mean(*s, c.out.integrator.lambda_min_nm, c.out.integrator.lambda_max_nm, SpectrumUse::Reflectance) : 1.0;
      }
    }
    if (opacity < 0.0 || opacity > 1.0) throw SceneError(ps.loc_of("opacity", m.loc), "\"opacity\" must be in [0, 1]");
    mat.opacity = static_cast<float>(opacity);
    ps.get_bool("remaproughness", true);
  } else if (t == "mirror") {
    mat.kr = b.spectrum("Kr", 0.9);
  } else if (t == "glass") {
    mat.kr = b.spectrum("Kr", 1.0);
    mat.kt = b.spectrum("Kt", 1.0);
    mat.eta = static_cast<float>(b.scalar(ps.has("eta") ? "eta" : "index", 1.5));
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
      mat.exponent = blinn_exponent(b.scalar("roughness", 0.01));
      ps.get_bool("remaproughness", true);
    } else {
      mat.ks = b.spectrum("Ks", 1.0);
      mat.kr = b.spectrum("Kr", 1.0);
      mat.exponent = blinn_exponent(b.scalar("roughness", 0.1));
    }
  } else if (t == "substrate") {
    mat.kd = b.spectrum("Kd", 0.5);
    mat.ks = b.spectrum("Ks", 0.5);
    double ur = b.scalar("uroughness", 0.1), vr = b.scalar("vroughness", 0.1);
    mat.exponent = blinn_exponent(0.5 * (ur + vr));
    mat.glossy_fresnel = MAT_FRESNEL_DIELECTRIC;
    ps.get_bool("remaproughness", true);
    c.out.warnings.push_back(fmt::format("{}: warning: substrate is approximated as Lambert + dielectric Blinn lobe (isotropic)", m.loc.str()));
  } else if (t == "translucent") {
    mat.kd = b.spectrum("Kd", 0.25);
    mat.ks = b.spectrum("Ks", 0.25);
    b.spectrum("reflect", 0.5);
    b.spectrum("transmit", 0.5);
    mat.exponent = blinn_exponent(b.scalar("roughness", 0.1));
    c.out.warnings.push_back(fmt::format("{}: warning: translucent's transmission is not simulated yet: only its reflection", m.loc.str()));
  } else if (t == "measured" || t == "subsurface" || t == "kdsubsurface" || t == "fourier" ||
             t == "disney" || t == "hair") {
    for (const auto& p : ps.params()) p.looked_up = true;
    const char* colour = ps.has("Kd") ? "Kd" : (ps.has("Kr") ? "Kr" : nullptr);
    mat.kd = colour ? b.spectrum(colour, 0.5) : c.add_constant(0.5);
    c.out.warnings.push_back(fmt::format("{}: warning: material \"{}\" is not simulated: rendered as diffuse with its colour", m.loc.str(), t));
  } else if (t == "none" || t == "interface") {
    mat.opacity = 0.0f;
  } else if (t == "mix") {
    throw SceneError(m.loc, "material \"mix\" is not supported yet");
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
  double w[4] = {mean(m.kd), mean(m.ks), mean(m.kr), mean(m.kt)};
  double sum = w[0] + w[1] + w[2] + w[3];
  for (int k = 0; k < 4; ++k) m.lobe_weight[k] = static_cast<float>(sum > 0.0 ? w[k] / sum : 0.0);
}

void flatten_materials(Context& c) {
  // Material 0 is pbrt's default: matte with Kd 0.5.
  MaterialEntity def;
  def.type = "matte";
  c.out.materials.push_back(build_material(c, def));
  set_lobe_weights(c.out, c.opts.nbands, c.out.materials.back());
  for (const auto& m : c.scene.materials) {
    c.out.materials.push_back(build_material(c, m));
    set_lobe_weights(c.out, c.opts.nbands, c.out.materials.back());
    c.out.material_summaries.push_back(mat_summary(m));
  }
  c.out.stats.materials = static_cast<int>(c.scene.materials.size());
  c.out.stats.textures = static_cast<int>(c.scene.textures.size());
}

}  // namespace tof::flatten_detail
