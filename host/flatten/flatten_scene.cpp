// The flatten driver: settings first (they fix the spectral band), then the
// camera (it fixes the recentring), materials, shapes with the BVH, lights.
#include "flatten/flat_scene.h"
#include "flatten/spectrum.h"
#include "render/kernel_program.h"  // mark_lanes_materials

#include <fmt/format.h>

#include <algorithm>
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
  if (microfacet) d.push_back("-DTOF_HAS_MICROFACET");
  if (anisotropic) d.push_back("-DTOF_HAS_ANISOTROPIC");
  if (disney) d.push_back("-DTOF_HAS_DISNEY");
  if (textures) d.push_back("-DTOF_HAS_TEXTURES");
  // The evaluation stack rounded up to a multiple of 8 slots: scenes whose
  // texture trees differ only in depth then share one program build (a cold
  // build costs seconds of CPU; the larger private array changes no result).
  if (textures || alpha) d.push_back(fmt::format("-DTOF_TEX_STACK={}", (tex_stack + 7) / 8 * 8));
  if (alpha) d.push_back("-DTOF_HAS_ALPHA");
  if (mis) d.push_back("-DTOF_HAS_MIS");
  if (optical_length) d.push_back("-DTOF_OPTICAL_LENGTH");
  if (nlos) d.push_back("-DTOF_HAS_NLOS");
  if (media) d.push_back("-DTOF_HAS_MEDIA");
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

namespace {

bool close(float a, float b) { return std::fabs(a - b) <= 1e-6f * std::max(std::fabs(a), std::fabs(b)); }

// The fewest bands that give the same ToF result as `requested` bands. A
// record is the band mean of (emitter x the reflectances, Fresnel terms ...
// along the path); when every factor but the emitter is constant over each
// of g equal groups of the requested bands, the mean over a group of the
// product is the product of the group means, so g bands (the emitter's band
// means over the groups) give the same records. Emitters may vary freely:
// each path meets one. Only the non-emitter spectra (materials) are checked,
// from a scratch flatten of the settings and materials; scenes whose
// per-band values arise on the device (textures, light maps) and the image
// film (its colour needs the bands) keep the requested count.
BandChoice choose_bands(const SceneDescription& scene, const FlattenOptions& opts) {
  const int nb = opts.nbands;
  BandChoice keep{nb, nb, ""};
  if (nb == 1) return {1, 1, "one band requested"};
  if (opts.keep_bands) return {nb, nb, "--keep-bands"};
  FlatScene scratch;
  scratch.features.nbands = nb;
  try {
    flatten_detail::Context c{scene, opts, scratch};
    flatten_detail::flatten_settings(c);
    if (scratch.film.kind == FilmKind::Image) return {nb, nb, "the image film's colours need every band"};
    if (!scene.textures.empty()) return {nb, nb, "textures are evaluated per band on the device"};
    for (const auto& l : scene.lights)
      if (l.params.has("mapname")) return {nb, nb, "light maps' RGB texels are spectra on the device"};
    flatten_detail::flatten_materials(c);
    flatten_detail::flatten_media(c);  // sigma_a, sigma_s are non-emitter spectra too
  } catch (const std::exception&) {
    return keep;  // the real flatten reports it
  }
  if (scratch.features.textures) return {nb, nb, "textured or mix materials are evaluated per band"};
  const std::vector<float>& sp = scratch.spectra;
  if (sp.size() % std::size_t(nb) != 0) return keep;
  const std::size_t chunks = sp.size() / std::size_t(nb);
  for (int g = 1; g < nb; ++g) {
    if (nb % g != 0) continue;
    const int w = nb / g;
    bool ok = true;
    for (std::size_t k = 0; k < chunks && ok; ++k)
      for (int b = 0; b < nb && ok; ++b) ok = close(sp[k * nb + b], sp[k * nb + (b / w) * w]);
    if (ok)
      return {g, nb,
              g == 1 ? "every non-emitter spectrum is constant over [lambdamin, lambdamax]: one band is exact"
                     : fmt::format("every non-emitter spectrum is constant over each of {} equal sub-bands", g)};
  }
  // Name the first material whose spectra vary within every grouping.
  for (std::size_t m = 0; m < scratch.materials.size(); ++m) {
    const Material& mat = scratch.materials[m];
    for (tof_uint off : {mat.kd, mat.ks, mat.kr, mat.kt, mat.eta_spec, mat.k_spec, mat.refl_scale, mat.trans_scale}) {
      if (off == TOF_NO_SPECTRUM || off + tof_uint(nb) > sp.size()) continue;
      for (int b = 1; b < nb; ++b)
        if (!close(sp[off + tof_uint(b)], sp[off + tof_uint(b - 1)]))
          return {nb, nb, m == 0 ? std::string("the default material's spectra vary")
                                 : fmt::format("material \"{}\" ({}) varies between neighbouring bands",
                                               scene.materials[m - 1].type, scene.materials[m - 1].loc.str())};
    }
  }
  return {nb, nb, "some non-emitter spectrum varies between neighbouring bands"};
}

}  // namespace

FlatScene flatten_scene(const SceneDescription& scene, const FlattenOptions& opts_in) {
  FlatScene out;
  if (opts_in.color_rgb && opts_in.nbands != 3) throw std::invalid_argument("flatten: RGB mode needs nbands = 3");
  // RGB mode's three channels are R, G, B, never merged.
  const BandChoice bands = opts_in.color_rgb ? BandChoice{3, 3, "--color rgb: the R, G, B channels"}
                                             : choose_bands(scene, opts_in);
  FlattenOptions opts = opts_in;
  opts.nbands = bands.nbands;
  out.features.color_rgb = opts.color_rgb;
  out.features.nbands = opts.nbands;
  out.bands = bands;
  flatten_detail::Context c{scene, opts, out};
  flatten_detail::flatten_settings(c);
  flatten_detail::flatten_camera(c);
  flatten_detail::flatten_materials(c);
  flatten_detail::flatten_media(c);
  flatten_detail::flatten_shapes(c);
  flatten_detail::flatten_lights(c);
  // MIS (kernels/common/mis.cl) where a glossy lobe can see an emitter a ray
  // can hit; the optical path length where a dielectric changes the medium.
  // Scenes with neither build the program they built before.
  bool glossy = false, refracts = false;
  for (const Material& m : out.materials) {
    glossy = glossy || m.ks != TOF_NO_SPECTRUM || m.distribution == MAT_DIST_DISNEY;
    refracts = refracts || m.kt != TOF_NO_SPECTRUM || (m.mflags & MATM_REFRACTS) != 0u;
  }
  out.integrator.optical_length = opts.optical_length;
  // Medium vertices weigh their phase-sampled rays too (kernels/common/medium.cl).
  out.features.mis = opts.mis && (glossy || out.features.media) &&
                     (out.features.area_lights || out.features.infinite_light) &&
                     !out.integrator.bidirectional;  // tofbipath weighs its own strategies
  out.features.optical_length = opts.optical_length && refracts;
  if (out.features.nlos) flatten_detail::flatten_nlos(c);
  mark_lanes_materials(out);  // which materials trace_lanes shades lane by lane (MATM_LANES_SCALAR)
  return out;
}

}  // namespace tof
