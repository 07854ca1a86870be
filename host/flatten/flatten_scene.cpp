// The flatten driver: settings first (they fix the spectral band), then the
// camera (it fixes the recentring), materials, shapes with the BVH, lights.
#include "flatten/flat_scene.h"
#include "flatten/spectrum.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace tof {

std::vector<std::string> FeatureSet::defines() const {
  std::vector<std::string> d;
  d.push_back(fmt::format("-DTOF_NBANDS={}", nbands));
  if (color_rgb) d.push_back("-DTOF_COLOR_RGB");
  if (triangles) d.push_back("-DTOF_HAS_TRIANGLES");
  if (spheres) d.push_back("-DTOF_HAS_SPHERES");
  if (disks) d.push_back("-DTOF_HAS_DISKS");
  if (cylinders) d.push_back("-DTOF_HAS_CYLINDERS");
  if (area_lights) d.push_back("-DTOF_HAS_AREA_LIGHTS");
  if (infinite_light) d.push_back("-DTOF_HAS_INFINITE_LIGHT");
  if (light_maps) d.push_back("-DTOF_HAS_LIGHT_MAPS");
  if (envmap) d.push_back("-DTOF_HAS_ENVMAP");
  if (translucent) d.push_back("-DTOF_HAS_TRANSLUCENT");
  if (textures) d.push_back("-DTOF_HAS_TEXTURES");
  if (textures || alpha) d.push_back(fmt::format("-DTOF_TEX_STACK={}", tex_stack));
  if (alpha) d.push_back("-DTOF_HAS_ALPHA");
  return d;
}

namespace flatten_detail {

tof_uint Context::add_spectrum(const std::vector<double>& bands) {
  tof_uint off = static_cast<tof_uint>(out.spectra.size());
  for (double v : bands) out.spectra.push_back(static_cast<float>(v));
  return off;
}

tof_uint Context::add_spectrum(const SpectrumDesc& s, bool illuminant, double scale) {
  auto b = bands(s, illuminant ? SpectrumUse::Illuminant : SpectrumUse::Reflectance);
  for (double& v : b) v *= scale;
  return add_spectrum(b);
}

void Context::check_position(const glm::dvec3& p, const SourceLoc& loc, const char* what) const {
  for (int k = 0; k < 3; ++k)
    if (!(std::fabs(p[k]) <= kMaxCoordinate))
      throw SceneError(loc, fmt::format("{} at ({:g}, {:g}, {:g}) m from the camera is outside the supported range "
                                        "(|x| <= {:g} m: coordinates are floats on the device)",
                                        what, p.x, p.y, p.z, kMaxCoordinate));
}

tof_uint Context::add_constant(double v) {
  return add_spectrum(std::vector<double>(static_cast<size_t>(opts.nbands), v));
}

}  // namespace flatten_detail

FlatScene flatten_scene(const SceneDescription& scene, const FlattenOptions& opts) {
  FlatScene out;
  if (opts.color_rgb && opts.nbands != 3) throw std::invalid_argument("flatten: RGB mode needs nbands = 3");
  out.features.color_rgb = opts.color_rgb;
  out.features.nbands = opts.nbands;
  flatten_detail::Context c{scene, opts, out};
  flatten_detail::flatten_settings(c);
  flatten_detail::flatten_camera(c);
  flatten_detail::flatten_materials(c);
  flatten_detail::flatten_shapes(c);
  flatten_detail::flatten_lights(c);
  return out;
}

}  // namespace tof
