// Participating media (docs/media.md): pbrt-v3 MakeNamedMedium
// ("homogeneous", "heterogeneous") and pbrt-v2 Volume ("homogeneous",
// "exponential", "volumegrid") as Medium entries (kernels/shared/medium.h),
// the camera's medium, and the VolumeIntegrator. Coefficients are per scene
// unit in the file and per metre on the device.
//
// pbrt-v3 MakeNamedMedium:
// | type     | name      | default                  | meaning                          |
// | spectrum | sigma_a   | rgb (.0011 .0024 .014)   | absorption (1/unit)              |
// | spectrum | sigma_s   | rgb (2.55 3.21 3.77)     | scattering (1/unit)              |
// | string   | preset    | ""                       | pbrt-v3's measured table         |
// | float    | scale     | 1                        | multiplies sigma_a, sigma_s      |
// | float    | g         | 0                        | Henyey-Greenstein asymmetry      |
// | int      | nx ny nz  | 1                        | heterogeneous: grid size         |
// | float[]  | density   | -                        | heterogeneous: nx*ny*nz, x fastest |
// | point    | p0 p1     | (0,0,0) (1,1,1)          | heterogeneous: the grid's box    |
// pbrt-v2 Volume: sigma_a, sigma_s (default 0), g, Le (must be 0), p0, p1;
// exponential: a, b, updir; volumegrid: nx ny nz, density.
#include "flatten/flat_scene.h"

#include <fmt/format.h>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace tof::flatten_detail {

namespace {

// pbrt-v3's measured media (core/medium.cpp, GetMediumScatteringProperties):
// sigma'_s and sigma_a in mm^-1, as RGB; Jensen et al. 2001 and Narasimhan
// et al. 2006.
struct Preset {
  const char* name;
  double sigma_prime_s[3], sigma_a[3];
};
const Preset kPresets[] = {
    {"Apple", {2.29, 2.39, 1.97}, {0.0030, 0.0034, 0.046}},
    {"Chicken1", {0.15, 0.21, 0.38}, {0.015, 0.077, 0.19}},
    {"Chicken2", {0.19, 0.25, 0.32}, {0.018, 0.088, 0.20}},
    {"Cream", {7.38, 5.47, 3.15}, {0.0002, 0.0028, 0.0163}},
    {"Ketchup", {0.18, 0.07, 0.03}, {0.061, 0.97, 1.45}},
    {"Marble", {2.19, 2.62, 3.00}, {0.0021, 0.0041, 0.0071}},
    {"Potato", {0.68, 0.70, 0.55}, {0.0024, 0.0090, 0.12}},
    {"Skimmilk", {0.70, 1.22, 1.90}, {0.0014, 0.0025, 0.0142}},
    {"Skin1", {0.74, 0.88, 1.01}, {0.032, 0.17, 0.48}},
    {"Skin2", {1.09, 1.59, 1.79}, {0.013, 0.070, 0.145}},
    {"Spectralon", {11.6, 20.4, 14.9}, {0.00, 0.00, 0.00}},
    {"Wholemilk", {2.55, 3.21, 3.77}, {0.0011, 0.0024, 0.014}},
    {"Lowfat Milk", {0.89187, 1.5136, 2.532}, {0.002875, 0.00575, 0.0115}},
    {"Reduced Milk", {2.4858, 3.1669, 4.5214}, {0.0025556, 0.0051111, 0.012778}},
    {"Regular Milk", {4.5513, 5.8294, 7.136}, {0.0015333, 0.0046, 0.019933}},
    {"Espresso", {0.72378, 0.84557, 1.0247}, {4.7984, 6.5751, 8.8493}},
    {"Mint Mocha Coffee", {0.31602, 0.38538, 0.48131}, {3.772, 5.8228, 7.82}},
    {"Lowfat Soy Milk", {0.30576, 0.34233, 0.61664}, {0.0014375, 0.0071875, 0.035937}},
    {"Regular Soy Milk", {0.59223, 0.73866, 1.4693}, {0.0019167, 0.0095833, 0.065167}},
    {"Lowfat Chocolate Milk", {0.64925, 0.83916, 1.1057}, {0.0115, 0.0368, 0.1564}},
    {"Regular Chocolate Milk", {1.4585, 2.1289, 2.9527}, {0.010063, 0.043125, 0.14375}},
    {"Coke", {8.9053e-05, 8.372e-05, 0}, {0.10014, 0.16503, 0.2468}},
    {"Pepsi", {6.1697e-05, 4.2564e-05, 0}, {0.091641, 0.14158, 0.20729}},
    {"Sprite", {6.0306e-06, 6.4139e-06, 6.5504e-06}, {0.001886, 0.0018308, 0.0020025}},
    {"Gatorade", {0.0024574, 0.003007, 0.0037325}, {0.024794, 0.019289, 0.008878}},
    {"Chardonnay", {1.7982e-05, 1.3758e-05, 1.2023e-05}, {0.010782, 0.011855, 0.023997}},
    {"White Zinfandel", {1.7501e-05, 1.9069e-05, 1.288e-05}, {0.012072, 0.016184, 0.019843}},
    {"Merlot", {2.1129e-05, 0, 0}, {0.11632, 0.25191, 0.29434}},
    {"Budweiser Beer", {2.4356e-05, 2.4079e-05, 1.0564e-05}, {0.011492, 0.024911, 0.057786}},
    {"Coors Light Beer", {5.0922e-05, 4.301e-05, 0}, {0.006164, 0.013984, 0.034983}},
    {"Clorox", {0.0024035, 0.0031373, 0.003991}, {0.0033542, 0.014892, 0.026297}},
    {"Apple Juice", {0.00013612, 0.00015836, 0.000227}, {0.012957, 0.023741, 0.052184}},
    {"Cranberry Juice", {0.00010402, 0.00011646, 7.8139e-05}, {0.039437, 0.094223, 0.12426}},
    {"Grape Juice", {5.382e-05, 0, 0}, {0.10404, 0.23958, 0.29325}},
    {"Ruby Grapefruit Juice", {0.011002, 0.010927, 0.011036}, {0.085867, 0.18314, 0.25262}},
    {"White Grapefruit Juice", {0.22826, 0.23998, 0.32748}, {0.0138, 0.018831, 0.056781}},
    {"Shampoo", {0.0007176, 0.0008303, 0.0009016}, {0.014107, 0.045693, 0.061717}},
    {"Strawberry Shampoo", {0.00015671, 0.00015947, 1.518e-05}, {0.01449, 0.05796, 0.075823}},
    {"Head & Shoulders Shampoo", {0.023805, 0.028804, 0.034306}, {0.084621, 0.15688, 0.20365}},
    {"Lemon Tea Powder", {0.040224, 0.045264, 0.051081}, {2.4288, 4.5757, 7.2127}},
    {"Orange Powder", {0.00015617, 0.00017482, 0.0001762}, {0.001449, 0.003441, 0.007863}},
    {"Pink Lemonade Powder", {0.00012103, 0.00013073, 0.00012528}, {0.001165, 0.002366, 0.003195}},
    {"Cappuccino Powder", {1.8436, 2.5851, 2.1662}, {35.844, 49.547, 61.084}},
    {"Salt Powder", {0.027333, 0.032451, 0.031979}, {0.28415, 0.3257, 0.34148}},
    {"Sugar Powder", {0.00022272, 0.00025513, 0.000271}, {0.012638, 0.031051, 0.050124}},
    {"Suisse Mocha Powder", {2.7979, 3.5452, 4.3365}, {17.502, 27.004, 35.433}},
    {"Pacific Ocean Surface Water", {0.0001764, 0.00032095, 0.00019617}, {0.031845, 0.031324, 0.030147}},
};

SpectrumDesc rgb_desc(const double* v) {
  SpectrumDesc s;
  s.kind = SpectrumDesc::Kind::RGB;
  s.rgb = glm::dvec3(v[0], v[1], v[2]);
  return s;
}

struct MediumBuilder {
  Context& c;
  const MediumEntity& e;
  bool v2;

  std::vector<double> coefficient(const char* name, const SpectrumDesc& def, double scale) {
    std::optional<SpectrumDesc> s = e.params.get_spectrum(name);
    std::vector<double> b = c.bands(s ? *s : def, SpectrumUse::Reflectance);
    for (double v : b)
      if (!(v >= 0.0) || !std::isfinite(v))
        throw SceneError(e.params.loc_of(name, e.loc),
                         fmt::format("\"{}\" of medium {} must be finite and not negative", name, label()));
    if (!(scale >= 0.0) || !std::isfinite(scale))
      throw SceneError(e.params.loc_of("scale", e.loc), fmt::format("\"scale\" of medium {} must be finite and not negative", label()));
    // Per scene unit in the file, per metre on the device.
    for (double& v : b) v *= scale / c.scene.metres_per_unit;
    return b;
  }
  std::string label() const { return v2 ? fmt::format("Volume \"{}\"", e.type) : fmt::format("\"{}\"", e.name); }

  // The grid's densities: nx*ny*nz values, each finite and not negative.
  void grid(Medium& m) {
    int n[3] = {e.params.get_int("nx", 1), e.params.get_int("ny", 1), e.params.get_int("nz", 1)};
    const char* names[3] = {"nx", "ny", "nz"};
    for (int k = 0; k < 3; ++k)
      if (n[k] < 1 || n[k] > 4096)
        throw SceneError(e.params.loc_of(names[k], e.loc),
                         fmt::format("\"{}\" of medium {} must be from 1 to 4096, got {}", names[k], label(), n[k]));
    std::vector<double> d = e.params.get_floats("density");
    const double count = double(n[0]) * n[1] * n[2];
    if (d.empty()) throw SceneError(e.loc, fmt::format("medium {} needs \"float density\" (nx*ny*nz values)", label()));
    if (double(d.size()) != count)
      throw SceneError(e.params.loc_of("density", e.loc),
                       fmt::format("medium {} has {} density values; expected nx*ny*nz = {}*{}*{} = {:.0f}", label(),
                                   d.size(), n[0], n[1], n[2], count));
    double mx = 0.0;
    for (double v : d) {
      if (!(v >= 0.0) || !std::isfinite(v))
        throw SceneError(e.params.loc_of("density", e.loc),
                         fmt::format("the densities of medium {} must be finite and not negative", label()));
      mx = std::max(mx, v);
    }
    m.nx = n[0];
    m.ny = n[1];
    m.nz = n[2];
    m.data = static_cast<tof_uint>(c.out.medium_data.size());
    for (double v : d) c.out.medium_data.push_back(static_cast<float>(v));
    max_density = mx;
  }

  double max_density = 1.0;

  // The majorant grid: per cell of a coarse grid over the box, the largest
  // density any point of the cell can have, times the largest sigma_t (per
  // metre). Trilinear lookups are bounded by the samples around the cell
  // (pbrt-v3's are 0 outside the grid, pbrt-v2's clamp to its edge); the
  // exponential by its value at the cell's lowest corner along up.
  void majorant_grid(Medium& m, double st_max, glm::dvec3 p0, glm::dvec3 p1) {
    const int n[3] = {m.nx, m.ny, m.nz};
    int cells[3];
    for (int k = 0; k < 3; ++k)
      cells[k] = m.type == MEDIUM_EXPONENTIAL ? 8 : std::min(MEDIUM_MAJORANT_CELLS, std::max(1, n[k]));
    m.mx = cells[0];
    m.my = cells[1];
    m.mz = cells[2];
    m.maj_data = static_cast<tof_uint>(c.out.medium_data.size());
    const float* dens = m.type == MEDIUM_EXPONENTIAL ? nullptr : c.out.medium_data.data() + m.data;
    std::vector<float> out;
    out.reserve(size_t(cells[0]) * cells[1] * cells[2]);
    for (int cz = 0; cz < cells[2]; ++cz)
      for (int cy = 0; cy < cells[1]; ++cy)
        for (int cx = 0; cx < cells[0]; ++cx) {
          const int cc[3] = {cx, cy, cz};
          double mx = 0.0;
          if (m.type == MEDIUM_EXPONENTIAL) {
            glm::dvec3 up(m.up[0], m.up[1], m.up[2]);
            for (int k = 0; k < 8; ++k) {
              glm::dvec3 u((cx + (k & 1)) / double(cells[0]), (cy + ((k >> 1) & 1)) / double(cells[1]),
                           (cz + ((k >> 2) & 1)) / double(cells[2]));
              glm::dvec3 q = p0 + u * (p1 - p0);
              mx = std::max(mx, double(m.exp_a) * std::exp(-double(m.exp_b) * glm::dot(q - p0, up)));
            }
          } else {
            int lo[3], hi[3];
            for (int k = 0; k < 3; ++k) {
              // Samples s = u n - 0.5 over u in the cell: floor(s) .. floor(s) + 1.
              lo[k] = static_cast<int>(std::floor(double(cc[k]) / cells[k] * n[k] - 0.5));
              hi[k] = static_cast<int>(std::floor(double(cc[k] + 1) / cells[k] * n[k] - 0.5)) + 1;
              lo[k] = std::clamp(lo[k], 0, n[k] - 1);
              hi[k] = std::clamp(hi[k], 0, n[k] - 1);
            }
            for (int z = lo[2]; z <= hi[2]; ++z)
              for (int y = lo[1]; y <= hi[1]; ++y)
                for (int x = lo[0]; x <= hi[0]; ++x)
                  mx = std::max(mx, double(dens[(size_t(z) * n[1] + y) * n[0] + x]));
          }
          out.push_back(static_cast<float>(mx * st_max * (1.0 + 1e-5)));
        }
    c.out.medium_data.insert(c.out.medium_data.end(), out.begin(), out.end());
  }

  Medium build() {
    Medium m{};
    const ParamSet& ps = e.params;
    std::vector<double> sa, ss;
    if (!v2) {
      // pbrt-v3 MakeMedium: the defaults (whole milk), a preset, then sigma_a/sigma_s, times scale.
      const double def_a[3] = {.0011, .0024, .014}, def_s[3] = {2.55, 3.21, 3.77};
      SpectrumDesc da = rgb_desc(def_a), ds = rgb_desc(def_s);
      std::string preset = ps.get_string("preset", "");
      if (!preset.empty()) {
        const Preset* found = nullptr;
        for (const Preset& p : kPresets)
          if (preset == p.name) found = &p;
        if (!found) {
          std::string list;
          for (const Preset& p : kPresets) list += (list.empty() ? "" : ", ") + std::string(p.name);
          throw SceneError(ps.loc_of("preset", e.loc),
                           fmt::format("unknown medium preset \"{}\" (pbrt-v3's table: {})", preset, list));
        }
        da = rgb_desc(found->sigma_a);
        ds = rgb_desc(found->sigma_prime_s);
      }
      double scale = ps.get_float("scale", 1.0);
      sa = coefficient("sigma_a", da, scale);
      ss = coefficient("sigma_s", ds, scale);
    } else {
      const double zero[3] = {0.0, 0.0, 0.0};
      sa = coefficient("sigma_a", rgb_desc(zero), 1.0);
      ss = coefficient("sigma_s", rgb_desc(zero), 1.0);
      if (std::optional<SpectrumDesc> le = ps.get_spectrum("Le")) {
        for (double v : c.bands(*le, SpectrumUse::Illuminant))
          if (v != 0.0)
            throw SceneError(ps.loc_of("Le", e.loc), "volume emission (\"Le\") is not supported: only 0 (docs/media.md)");
      }
    }
    double g = ps.get_float("g", 0.0);
    if (!(g > -1.0 && g < 1.0))
      throw SceneError(ps.loc_of("g", e.loc), fmt::format("\"g\" of medium {} must be in (-1, 1), got {:g}", label(), g));
    m.g = static_cast<float>(g);
    // pbrt-v2 VolumeIntegrator "emission": attenuation only (no in-scattering).
    if (v2 && c.scene.volume_integrator.type == "emission")
      for (size_t b = 0; b < sa.size(); ++b) {
        sa[b] += ss[b];
        ss[b] = 0.0;
      }
    m.sigma_a = c.add_spectrum(sa);
    m.sigma_s = c.add_spectrum(ss);
    glm::dvec3 p0(0.0), p1(1.0);
    if (auto p = ps.get_point3("p0")) p0 = *p;
    if (auto p = ps.get_point3("p1")) p1 = *p;
    const std::string& t = e.type;
    if (v2 || t == "heterogeneous") {
      for (int k = 0; k < 3; ++k)
        if (!(p1[k] > p0[k]))
          throw SceneError(ps.loc_of("p1", e.loc),
                           fmt::format("medium {}: p1 must exceed p0 on every axis (p0 = ({:g}, {:g}, {:g}), p1 = ({:g}, "
                                       "{:g}, {:g}))", label(), p0.x, p0.y, p0.z, p1.x, p1.y, p1.z));
    }
    if (!v2 && t == "homogeneous") {
      m.type = MEDIUM_HOMOGENEOUS;
    } else if (!v2 && t == "heterogeneous") {
      m.type = MEDIUM_GRID;
      grid(m);
    } else if (v2 && t == "homogeneous") {
      m.type = MEDIUM_BOX;
    } else if (v2 && t == "volumegrid") {
      m.type = MEDIUM_GRID_V2;
      grid(m);
    } else if (v2 && t == "exponential") {
      m.type = MEDIUM_EXPONENTIAL;
      double a = ps.get_float("a", 1.0), b = ps.get_float("b", 1.0);
      glm::dvec3 up(0.0, 1.0, 0.0);
      if (auto v = ps.get_vector3s("updir"); !v.empty()) up = v[0];
      if (!(glm::length(up) > 0.0)) throw SceneError(ps.loc_of("updir", e.loc), "\"updir\" of Volume \"exponential\" must not be 0");
      if (!(a >= 0.0) || !std::isfinite(a) || !std::isfinite(b))
        throw SceneError(ps.loc_of("a", e.loc), "Volume \"exponential\" needs a finite a >= 0 and a finite b");
      up = glm::normalize(up);
      m.exp_a = static_cast<float>(a);
      m.exp_b = static_cast<float>(b);
      for (int k = 0; k < 3; ++k) m.up[k] = static_cast<float>(up[k]);
      // Its largest density over the box: at the corner lowest (b > 0) or highest along up.
      double hlo = 1e300, hhi = -1e300;
      for (int k = 0; k < 8; ++k) {
        glm::dvec3 q((k & 1) ? p1.x : p0.x, (k & 2) ? p1.y : p0.y, (k & 4) ? p1.z : p0.z);
        double h = glm::dot(q - p0, up);
        hlo = std::min(hlo, h);
        hhi = std::max(hhi, h);
      }
      max_density = a * std::exp(-b * (b >= 0.0 ? hlo : hhi));
    } else {
      throw SceneError(e.loc, fmt::format("medium type \"{}\" is not supported", t));
    }
    for (int k = 0; k < 3; ++k) {
      m.p0[k] = static_cast<float>(p0[k]);
      m.p1[k] = static_cast<float>(p1[k]);
    }
    double st_max = 0.0;
    for (size_t b = 0; b < sa.size(); ++b) st_max = std::max(st_max, sa[b] + ss[b]);
    // The majorant, a little above the largest sigma_t so that float rounding
    // of the density never pushes a null collision's weight below 0.
    m.majorant = static_cast<float>(max_density * st_max * (1.0 + 1e-5));
    if (!std::isfinite(m.majorant)) throw SceneError(e.loc, fmt::format("medium {}: its largest sigma_t is not finite", label()));
    if (m.type == MEDIUM_GRID || m.type == MEDIUM_GRID_V2 || m.type == MEDIUM_EXPONENTIAL)
      majorant_grid(m, st_max, p0, p1);
    // The recentred world to the medium's space.
    glm::dmat4 w2m = glm::inverse(e.medium_to_world) * glm::translate(glm::dmat4(1.0), c.origin_shift);
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 4; ++col) m.world_to_medium[r * 4 + col] = static_cast<float>(w2m[col][r]);
    return m;
  }
};

}  // namespace

void flatten_media(Context& c) {
  const SceneDescription& s = c.scene;
  const bool any = !s.media.empty() || !s.volumes.empty();
  if (!s.volume_integrator.type.empty()) {
    for (const auto& p : s.volume_integrator.params.params()) p.looked_up = true;
    if (s.volumes.empty())
      c.out.warnings.push_back(fmt::format("{}: warning: VolumeIntegrator \"{}\" has no effect: the scene has no volumes",
                                           s.volume_integrator.loc.str(), s.volume_integrator.type));
  }
  if (!any) return;
  const SourceLoc& first = !s.media.empty() ? s.media.front().loc : s.volumes.front().loc;
  if (!s.media.empty() && !s.volumes.empty())
    throw SceneError(s.volumes.front().loc, "a scene has pbrt-v3 media (MakeNamedMedium) or pbrt-v2 volumes (Volume), not both");
  if (s.volumes.size() > 1)
    throw SceneError(s.volumes[1].loc, "one pbrt-v2 Volume region per scene is supported (docs/media.md)");
  if (c.out.features.nlos) throw SceneError(first, "Camera \"nlos\" does not render participating media (docs/media.md)");
  if (s.media.size() + s.volumes.size() > TOF_MAX_MEDIA)
    throw SceneError(first, fmt::format("more than {} media", TOF_MAX_MEDIA));
  for (const MediumEntity& e : s.media) c.out.media.push_back(MediumBuilder{c, e, false}.build());
  for (const MediumEntity& e : s.volumes) c.out.media.push_back(MediumBuilder{c, e, true}.build());
  // pbrt-v2's volume is everywhere (the camera is in it; its density is 0
  // outside p0..p1); pbrt-v3's camera is in the outside medium at Camera.
  c.out.camera_medium = !s.volumes.empty() ? 0 : s.camera.medium;
  if (!s.volumes.empty() && s.volume_integrator.type == "single")
    c.out.warnings.push_back(fmt::format(
        "{}: warning: VolumeIntegrator \"single\": every scattering order up to maxdepth is traced, not only single "
        "scattering (docs/media.md)", s.volume_integrator.loc.str()));
  c.out.features.media = true;
}

// Light.flags' medium bits (LIGHT_MEDIUM_SHIFT) for a light in pbrt-v3
// medium `medium` (-1: vacuum); pbrt-v2's volume is everywhere, the lights in it.
tof_uint light_medium_flags(const Context& c, int medium) {
  if (!c.out.features.media) return 0u;
  if (!c.scene.volumes.empty()) medium = 0;
  return tof_uint(medium + 1) << LIGHT_MEDIUM_SHIFT;
}

// SurfaceInfo flags for a shape's medium interface and material (docs/media.md).
tof_uint surface_medium_flags(const Context& c, const ShapeEntity& s) {
  if (!c.out.features.media) return 0u;
  tof_uint f = 0u;
  if (s.material >= 0) {
    const std::string& t = c.scene.materials[static_cast<size_t>(s.material)].type;
    if (t == "none" || (t.empty() && c.scene.syntax >= 3)) f |= SURF_INTERFACE;
  }
  if (s.medium_inside != s.medium_outside) {
    f |= SURF_MEDIUM_TRANSITION;
    f |= tof_uint(s.medium_inside + 1) << SURF_MEDIUM_INSIDE_SHIFT;
    f |= tof_uint(s.medium_outside + 1) << SURF_MEDIUM_OUTSIDE_SHIFT;
  }
  return f;
}

}  // namespace tof::flatten_detail
