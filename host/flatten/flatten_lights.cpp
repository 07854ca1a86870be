// Light sources (area lights come with their shapes). pbrt-v2's "from"
// semantics for point lights: the light sits at CTM(origin) + from in v2
// files (pbrt-v2 applies Translate(from) after the light's transform), and at
// CTM(from) in v3 files. Lights are chosen by power.
//
// | light    | parameters                                                          |
// | point    | spectrum I 1, scale 1, point from 0 0 0                             |
// | spot     | I, scale, from 0 0 0, to 0 0 1, coneangle 30, conedelta 5 (degrees) |
// | distant  | L 1, scale 1, from 0 0 0, to 0 0 1                                  |
// | infinite | L 1, scale 1 (constant; environment maps not supported yet)         |
#include "flatten/flat_scene.h"
#include "flatten/spectrum.h"

#include <fmt/format.h>

#include <cmath>

namespace tof::flatten_detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct LightSpectrum {
  tof_uint offset;
  double mean;
};

LightSpectrum emission(Context& c, const ParamSet& ps, const char* name) {
  double lmin = c.out.integrator.lambda_min_nm, lmax = c.out.integrator.lambda_max_nm;
  std::vector<double> scale_bands(static_cast<size_t>(c.opts.nbands), 1.0);
  if (auto sc = ps.get_spectrum("scale"))
    scale_bands = spectrum_bands(*sc, lmin, lmax, c.opts.nbands, SpectrumUse::Reflectance);
  if (ps.has("power")) ps.get_float("power", -1.0);  // v3: radiometric normalisation not applied
  std::vector<double> bands(static_cast<size_t>(c.opts.nbands), 1.0);
  if (auto s = ps.get_spectrum(name)) bands = spectrum_bands(*s, lmin, lmax, c.opts.nbands, SpectrumUse::Reflectance);
  double mean = 0.0;
  for (size_t b = 0; b < bands.size(); ++b) {
    bands[b] *= scale_bands[b];
    mean += bands[b];
  }
  mean /= double(bands.size());
  return {c.add_spectrum(bands), mean};
}

glm::dvec3 world_point(Context& c, const glm::dmat4& m, glm::dvec3 p) {
  return glm::dvec3(m * glm::dvec4(p, 1.0)) - c.origin_shift;
}

void set3(float* dst, glm::dvec3 v) {
  dst[0] = float(v.x);
  dst[1] = float(v.y);
  dst[2] = float(v.z);
}

}  // namespace

void flatten_lights(Context& c) {
  for (const auto& e : c.scene.lights) {
    const ParamSet& ps = e.params;
    Light l{};
    const glm::dmat4& m = e.light_to_world;
    if (e.type == "point") {
      auto sp = emission(c, ps, "I");
      glm::dvec3 from = ps.get_point3("from").value_or(glm::dvec3(0.0));
      glm::dvec3 pos = c.scene.syntax >= 3 ? world_point(c, m, from) : world_point(c, m, glm::dvec3(0.0)) + from;
      l.type = LIGHT_POINT;
      l.spectrum = sp.offset;
      set3(l.pos, pos);
      l.power = float(4.0 * kPi * sp.mean);
    } else if (e.type == "spot") {
      auto sp = emission(c, ps, "I");
      glm::dvec3 from = ps.get_point3("from").value_or(glm::dvec3(0.0));
      glm::dvec3 to = ps.get_point3("to").value_or(glm::dvec3(0, 0, 1));
      double cone = ps.get_float("coneangle", 30.0), delta = ps.get_float("conedelta", 5.0);
      l.type = LIGHT_SPOT;
      l.spectrum = sp.offset;
      set3(l.pos, world_point(c, m, from));
      set3(l.dir, glm::normalize(glm::dvec3(m * glm::dvec4(to - from, 0.0))));
      l.cos_total = float(std::cos(cone * kPi / 180.0));
      l.cos_falloff = float(std::cos((cone - delta) * kPi / 180.0));
      l.power = float(2.0 * kPi * sp.mean * (1.0 - 0.5 * (l.cos_falloff + l.cos_total)));
    } else if (e.type == "distant") {
      auto sp = emission(c, ps, "L");
      glm::dvec3 from = ps.get_point3("from").value_or(glm::dvec3(0.0));
      glm::dvec3 to = ps.get_point3("to").value_or(glm::dvec3(0, 0, 1));
      glm::dvec3 d = glm::dvec3(m * glm::dvec4(to - from, 0.0));
      if (glm::length(d) == 0.0) throw SceneError(ps.loc_of("to", e.loc), "distant light: \"from\" and \"to\" coincide");
      l.type = LIGHT_DISTANT;
      l.spectrum = sp.offset;
      set3(l.dir, glm::normalize(d));
      l.power = float(kPi * c.out.scene_radius * c.out.scene_radius * sp.mean);
    } else if (e.type == "infinite") {
      if (ps.has("mapname")) {
        ps.get_string("mapname", "");
        throw SceneError(ps.loc_of("mapname", e.loc), "infinite light environment maps (\"mapname\") are not supported yet");
      }
      ps.get_int("nsamples", 1);
      ps.get_int("samples", 1);
      if (c.out.infinite_light != TOF_NO_SPECTRUM) throw SceneError(e.loc, "only one infinite light is supported");
      auto sp = emission(c, ps, "L");
      l.type = LIGHT_INFINITE;
      l.spectrum = sp.offset;
      l.power = float(4.0 * kPi * kPi * c.out.scene_radius * c.out.scene_radius * sp.mean);
      c.out.infinite_light = tof_uint(c.out.lights.size());
      c.out.features.infinite_light = true;
    } else if (e.type == "goniometric" || e.type == "projection") {
      throw SceneError(e.loc, fmt::format("light \"{}\" is not supported yet", e.type));
    } else {
      throw SceneError(e.loc, fmt::format("light \"{}\" is not supported", e.type));
    }
    c.out.lights.push_back(l);
    c.out.stats.lights += 1;
  }
  double total = 0.0;
  for (const auto& l : c.out.lights) total += std::max(0.0f, l.power);
  c.out.light_cdf.clear();
  double acc = 0.0;
  for (const auto& l : c.out.lights) {
    acc += total > 0.0 ? std::max(0.0f, l.power) / total : 1.0 / double(c.out.lights.size());
    c.out.light_cdf.push_back(float(acc));
  }
  if (!c.out.light_cdf.empty()) c.out.light_cdf.back() = 1.0f;
  if (c.out.lights.empty())
    c.out.warnings.push_back(fmt::format("{}: warning: the scene has no lights; everything renders black",
                                         c.scene.top_file.empty() ? "<scene>" : c.scene.top_file));
}

}  // namespace tof::flatten_detail
