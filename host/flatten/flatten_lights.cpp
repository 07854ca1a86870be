// Light sources (area lights come with their shapes). pbrt-v2's "from"
// semantics for point lights: the light sits at CTM(origin) + from in v2
// files (pbrt-v2 applies Translate(from) after the light's transform), and at
// CTM(from) in v3 files. Lights are chosen half by power, half uniformly.
//
// | light       | parameters                                                          |
// | point       | spectrum I 1, scale 1, point from 0 0 0                             |
// | spot        | I, scale, from 0 0 0, to 0 0 1, coneangle 30, conedeltaangle 5 (degrees) |
// | distant     | L 1, scale 1, from 0 0 0, to 0 0 1                                  |
// | infinite    | L 1, scale 1, string mapname "" (lat-long), integer nsamples 1      |
// | goniometric | I 1, scale 1, string mapname ""; from, to (optional, as spot)       |
// | projection  | I 1, scale 1, float fov 45, string mapname ""; from, to (optional)  |
//
// Image maps (pbrt-v2 GonioPhotometricLight, ProjectionLight,
// InfiniteAreaLight): the light frame is the CTM (with from/to: CTM *
// Translate(from) * the spot light's frame of to - from, toftracer's
// extension). Directions map to the image as pbrt-v2 does:
//   goniometric: w in the light frame, y and z swapped, s = phi / 2pi,
//                t = theta / pi;
//   projection:  (x/z, y/z) / tan(fov/2) in the screen window [-aspect, aspect]
//                x [-1, 1] (the shorter side spans [-1, 1]), s, t from the
//                window's low corner; nothing behind z = 1e-3 or outside;
//   infinite:    s = phi / 2pi, t = theta / pi of the light-frame direction.
// Row t = 0 is the image's top row. Texels are looked up without filtering
// (pbrt uses a bilinear MIP-map lookup), so the environment map's sampling
// pdf is exactly proportional to what is rendered. 8-bit images (PNG, TGA)
// are decoded with the sRGB curve. Texel RGB becomes a spectrum on the device
// as an RGB illuminant (pbrt-v4's RGBIlluminantSpectrum: sigmoid polynomial
// times D65), times the light's I or L.
//
// light_data (floats), present when any light has a frame or map:
//   [0, block)        the RGB upsampling block (shared/rgb_spectrum.h,
//                     rgb_spectrum_block)
//   per light, at Light.data (LIGHT_MAP_HEADER floats, then the tables):
//     [0..8]  world-to-light 3x3 (row-major)   [9..17] light-to-world 3x3
//     [18] width  [19] height (0: no map)      [20] screen x0  [21] y0
//     [22] 1 / tan(fov/2)                      [23] unused
//     then width*height RGB texels (top row first); infinite light only:
//     the marginal CDF over rows (height floats), then one CDF over columns
//     per row (height*width), of texel luminance * sin(theta) (pbrt's
//     Distribution2D). Memory: 16 bytes a texel for an environment map
//     (2048x1024: 32 MiB), 12 for the other maps; per-texel bands would take
//     4 * nbands + 4 (68 at 16 bands).
#include "flatten/flat_scene.h"
#include "flatten/spectrum.h"
#include "image/image_io.h"
#include "shared/rgb_spectrum.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace tof::flatten_detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct LightSpectrum {
  tof_uint offset;
  double mean;
};

LightSpectrum emission(Context& c, const ParamSet& ps, const char* name) {
  std::vector<double> scale_bands(static_cast<size_t>(c.opts.nbands), 1.0);
  if (auto sc = ps.get_spectrum("scale"))
    scale_bands = c.bands(*sc, SpectrumUse::Reflectance);
  if (ps.has("power")) ps.get_float("power", -1.0);  // v3: radiometric normalisation not applied
  // An emitter's rgb is an RGB illuminant (times D65); its default is 1 at every wavelength.
  std::vector<double> bands(static_cast<size_t>(c.opts.nbands), 1.0);
  if (auto s = ps.get_spectrum(name)) bands = c.bands(*s, SpectrumUse::Illuminant);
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

// The band mean of a texel's spectrum (what the device makes of it:
// light.cl texel_spec / texel_band).
double texel_mean(const float* rgb, const std::vector<float>& blk, int nbands, bool color_rgb) {
  if (color_rgb) return (double(rgb[0]) + rgb[1] + rgb[2]) / 3.0;
  float c[3];
  const double scale = rgbs_coeffs(blk.data(), rgb[0], rgb[1], rgb[2], 1, c);
  double m = 0.0;
  for (int b = 0; b < nbands; ++b) m += rgbs_band(blk.data(), c, b, 1);
  return scale * m / nbands;
}

struct MapLight {
  tof_uint header = 0;
  double mean_lum = 1.0;  // the map's mean luminance (sin(theta)-weighted for lat-long maps)
  glm::dvec3 pos{0.0};
};

// The RGB upsampling block at offset 0 of light_data (once); in RGB mode
// texels are the bands and 4 unused floats stand there (map headers are never
// at offset 0: Light.data = 0 means no map).
const std::vector<float>& ensure_basis(Context& c) {
  static const std::vector<float> none(4, 0.0f);
  const std::vector<float>& blk =
      c.out.features.color_rgb
          ? none
          : rgb_spectrum_block(c.out.integrator.lambda_min_nm, c.out.integrator.lambda_max_nm, c.opts.nbands);
  if (c.out.light_data.empty()) c.out.light_data.assign(blk.begin(), blk.end());
  c.out.features.light_maps = true;
  return blk;
}

// The light frame: the CTM, or with from/to the spot light's frame inside it.
glm::dmat4 light_frame(const LightEntity& e) {
  const ParamSet& ps = e.params;
  glm::dmat4 m = e.light_to_world;
  if (!ps.has("from") && !ps.has("to")) return m;
  glm::dvec3 from = ps.get_point3("from").value_or(glm::dvec3(0.0));
  glm::dvec3 to = ps.get_point3("to").value_or(glm::dvec3(0, 0, 1));
  glm::dvec3 dir = to - from;
  if (glm::length(dir) == 0.0) throw SceneError(ps.loc_of("to", e.loc), "\"from\" and \"to\" coincide");
  dir = glm::normalize(dir);
  // pbrt-v2 CoordinateSystem(dir, &du, &dv); the frame maps x, y, z to du, dv, dir.
  glm::dvec3 du;
  if (std::fabs(dir.x) > std::fabs(dir.y)) du = glm::dvec3(-dir.z, 0.0, dir.x) / std::sqrt(dir.x * dir.x + dir.z * dir.z);
  else du = glm::dvec3(0.0, dir.z, -dir.y) / std::sqrt(dir.y * dir.y + dir.z * dir.z);
  glm::dvec3 dv = glm::cross(dir, du);
  glm::dmat4 f(1.0);
  f[0] = glm::dvec4(du, 0.0);
  f[1] = glm::dvec4(dv, 0.0);
  f[2] = glm::dvec4(dir, 0.0);
  f[3] = glm::dvec4(from, 1.0);
  return m * f;
}

// Appends a light's header and texels; lat_long: and the sampling tables;
// spherical: rows are theta bands (the power's mean is weighted by sin(theta)).
MapLight add_map_light(Context& c, const LightEntity& e, const glm::dmat4& l2w, bool lat_long, bool spherical,
                       double fov_deg) {
  const ParamSet& ps = e.params;
  const std::vector<float>& blk = ensure_basis(c);
  ImageRGB im;
  std::string name = ps.get_string("mapname", "");
  if (!name.empty()) {
    std::filesystem::path path(name);
    if (path.is_relative() && e.loc.file && !e.loc.file->empty())
      path = std::filesystem::path(*e.loc.file).parent_path() / path;
    // One message for a missing file whatever the format's reader says.
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
      throw SceneError(ps.loc_of("mapname", e.loc),
                       fmt::format("cannot open image \"{}\": {}", path.string(),
                                   std::filesystem::exists(path, ec) ? "not a regular file" : "no such file"));
    im = read_image(path.string(), ps.loc_of("mapname", e.loc));
  }
  std::vector<float>& ld = c.out.light_data;
  MapLight ml;
  ml.header = tof_uint(ld.size());
  glm::dmat3 l2w3(l2w);
  if (std::fabs(glm::determinant(l2w3)) < 1e-300) throw SceneError(e.loc, fmt::format("light \"{}\": the transform is singular", e.type));
  glm::dmat3 w2l3 = glm::inverse(l2w3);
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) ld.push_back(float(w2l3[k][r]));
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) ld.push_back(float(l2w3[k][r]));
  const int w = im.width, h = im.height;
  double aspect = w > 0 ? double(w) / double(h) : 1.0;
  double x0 = aspect > 1.0 ? -aspect : -1.0, y0 = aspect > 1.0 ? -1.0 : -1.0 / aspect;
  double tan_half = std::tan(fov_deg * kPi / 360.0);
  ld.push_back(float(w));
  ld.push_back(float(h));
  ld.push_back(float(x0));
  ld.push_back(float(y0));
  ld.push_back(float(tan_half > 0.0 ? 1.0 / tan_half : 0.0));
  ld.push_back(0.0f);
  ml.pos = glm::dvec3(l2w * glm::dvec4(0, 0, 0, 1)) - c.origin_shift;
  if (w == 0) return ml;
  std::vector<double> lum(size_t(w) * size_t(h));
  double sum = 0.0, wsum = 0.0;
  for (int y = 0; y < h; ++y) {
    double sin_t = std::sin(kPi * (y + 0.5) / h);
    for (int x = 0; x < w; ++x) {
      float t[3];
      for (int k = 0; k < 3; ++k) {
        float v = im.at(x, y, k);
        if (im.eight_bit) v = srgb_to_linear(v);
        t[k] = std::isfinite(v) && v > 0.0f ? v : 0.0f;  // negative or NaN texels emit nothing
        ld.push_back(t[k]);
      }
      double l = texel_mean(t, blk, c.opts.nbands, c.out.features.color_rgb);
      double wt = spherical ? sin_t : 1.0;
      lum[size_t(y) * w + x] = l * wt;
      sum += l * wt;
      wsum += wt;
    }
  }
  ml.mean_lum = wsum > 0.0 ? sum / wsum : 0.0;
  if (!lat_long) return ml;
  // Distribution2D: a marginal CDF over rows, one conditional CDF per row.
  std::vector<double> row(size_t(h), 0.0);
  double total = 0.0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) row[y] += lum[size_t(y) * w + x];
    total += row[y];
  }
  double acc = 0.0;
  for (int y = 0; y < h; ++y) {
    acc += total > 0.0 ? row[y] / total : 1.0 / h;
    ld.push_back(y + 1 == h ? 1.0f : float(acc));
  }
  for (int y = 0; y < h; ++y) {
    double a = 0.0;
    for (int x = 0; x < w; ++x) {
      a += row[y] > 0.0 ? lum[size_t(y) * w + x] / row[y] : 1.0 / w;
      ld.push_back(x + 1 == w ? 1.0f : float(a));
    }
  }
  return ml;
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
      // v2: from is a world-space offset, in scene units (--scene-unit).
      glm::dvec3 pos = c.scene.syntax >= 3 ? world_point(c, m, from)
                                           : world_point(c, m, glm::dvec3(0.0)) + from * c.scene.metres_per_unit;
      l.type = LIGHT_POINT;
      l.spectrum = sp.offset;
      set3(l.pos, pos);
      l.power = float(4.0 * kPi * sp.mean);
    } else if (e.type == "spot") {
      auto sp = emission(c, ps, "I");
      glm::dvec3 from = ps.get_point3("from").value_or(glm::dvec3(0.0));
      glm::dvec3 to = ps.get_point3("to").value_or(glm::dvec3(0, 0, 1));
      double cone = ps.get_float("coneangle", 30.0), delta = ps.get_float("conedeltaangle", 5.0);
      if (glm::length(glm::dvec3(m * glm::dvec4(to - from, 0.0))) == 0.0)
        throw SceneError(ps.loc_of("to", e.loc), "spot light: \"from\" and \"to\" coincide");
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
      ps.get_int("nsamples", 1);
      ps.get_int("samples", 1);
      if (c.out.infinite_light != TOF_NO_SPECTRUM) throw SceneError(e.loc, "only one infinite light is supported");
      auto sp = emission(c, ps, "L");
      double mean_lum = 1.0;
      if (!ps.get_string("mapname", "").empty()) {
        MapLight ml = add_map_light(c, e, m, true, true, 0.0);
        l.data = ml.header;
        mean_lum = ml.mean_lum;
        c.out.features.envmap = true;
      }
      l.type = LIGHT_INFINITE;
      l.spectrum = sp.offset;
      l.power = float(4.0 * kPi * kPi * c.out.scene_radius * c.out.scene_radius * sp.mean * mean_lum);
      c.out.infinite_light = tof_uint(c.out.lights.size());
      c.out.features.infinite_light = true;
    } else if (e.type == "goniometric" || e.type == "projection") {
      bool proj = e.type == "projection";
      auto sp = emission(c, ps, "I");
      double fov = proj ? ps.get_float("fov", 45.0) : 0.0;
      if (proj && !(fov > 0.0 && fov < 180.0)) throw SceneError(ps.loc_of("fov", e.loc), "\"fov\" must be in (0, 180) degrees");
      MapLight ml = add_map_light(c, e, light_frame(e), false, !proj, fov);
      l.type = proj ? LIGHT_PROJECTION : LIGHT_GONIOMETRIC;
      l.spectrum = sp.offset;
      l.data = ml.header;
      set3(l.pos, ml.pos);
      if (proj) {
        // pbrt-v2: the cone around the frustum's corners bounds the power.
        const float* hd = &c.out.light_data[ml.header];
        double tan_diag = std::hypot(double(hd[20]), double(hd[21])) / double(hd[22]);
        l.cos_total = float(std::cos(std::atan(tan_diag)));
        l.power = float(2.0 * kPi * (1.0 - l.cos_total) * sp.mean * ml.mean_lum);
      } else {
        l.power = float(4.0 * kPi * sp.mean * ml.mean_lum);
      }
    } else {
      throw SceneError(e.loc, fmt::format("light \"{}\" is not supported", e.type));
    }
    if (e.type != "distant" && e.type != "infinite")
      c.check_position(glm::dvec3(l.pos[0], l.pos[1], l.pos[2]), e.loc, "the light");
    if (!std::isfinite(l.power))
      throw SceneError(e.loc, fmt::format("light \"{}\": its power is past the float range (3.4e38)", e.type));
    l.flags |= light_medium_flags(c, e.medium);
    c.out.lights.push_back(l);
    c.out.stats.lights += 1;
  }
  // Selection: half by power, half uniform. Pure power starves the light a
  // ToF camera cares about when sunlight is in the scene (a distant light's
  // power is pi R^2 L over the whole scene disc): with the mixture every light
  // keeps at least 1 / (2 N), and the power-heavy one at least half its share.
  // The kernel divides by the cdf step it drew from, so any mixture is unbiased.
  double total = 0.0;
  for (const auto& l : c.out.lights) total += std::max(0.0f, l.power);
  c.out.light_cdf.clear();
  double acc = 0.0;
  const double n = double(c.out.lights.size());
  for (const auto& l : c.out.lights) {
    double by_power = total > 0.0 ? std::max(0.0f, l.power) / total : 1.0 / n;
    acc += 0.5 * by_power + 0.5 / n;
    c.out.light_cdf.push_back(float(acc));
  }
  if (!c.out.light_cdf.empty()) c.out.light_cdf.back() = 1.0f;
  if (c.out.lights.empty())
    c.out.warnings.push_back(fmt::format("{}: warning: the scene has no lights; everything renders black",
                                         c.scene.top_file.empty() ? "<scene>" : c.scene.top_file));
}

}  // namespace tof::flatten_detail
