// Shapes to world-space triangles and analytic quadrics (recentred on the
// camera, in double before the conversion to float). Spheres, disks and
// cylinders stay analytic so path lengths are exact; cones, paraboloids and
// hyperboloids are tessellated finely; meshes come from host/flatten/mesh.h.
// Area lights become one Light per primitive; every shape can emit (partial
// spheres, disks with innerradius/phimax and cylinders included).
#include "flatten/flat_scene.h"
#include "flatten/bvh.h"
#include "flatten/mesh.h"
#include "flatten/spectrum.h"
#include "flatten/textures.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>

namespace tof::flatten_detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool swaps_handedness(const glm::dmat4& m) { return glm::determinant(glm::dmat3(m)) < 0.0; }

void to_rowmajor34(const glm::dmat4& m, float* out) {
  for (int r = 0; r < 3; ++r)
    for (int col = 0; col < 4; ++col) out[r * 4 + col] = static_cast<float>(m[col][r]);
}

struct ShapeFlattener {
  Context& c;

  // Adds the light entries of an emissive shape and returns the first index.
  int add_area_lights(const ShapeEntity& s, const std::vector<std::pair<tof_uint, double>>& prims) {
    const AreaLightEntity& al = c.scene.area_lights.at(static_cast<size_t>(s.area_light));
    const ParamSet& ps = al.params;
    if (al.type != "diffuse" && al.type != "area")  // "area": pbrt-v2's other name for it
      throw SceneError(al.loc, fmt::format("area light \"{}\" is not supported; supported: diffuse (area)", al.type));
    auto L = ps.get_spectrum("L");
    double scale = 1.0;
    if (auto sc = ps.get_spectrum("scale")) {
      scale = c.mean(*sc, SpectrumUse::Reflectance);
    }
    ps.get_int("nsamples", 1);
    ps.get_int("samples", 1);
    bool twosided = ps.get_bool("twosided", false);
    tof_uint spec;
    double mean;
    if (L) {
      spec = c.add_spectrum(*L, true, scale);  // rgb L: an RGB illuminant (times D65)
      mean = c.mean(*L, SpectrumUse::Illuminant) * scale;
    } else {
      spec = c.add_constant(scale);
      mean = scale;
    }
    int first = static_cast<int>(c.out.lights.size());
    for (auto& [ref, area] : prims) {
      Light l{};
      l.type = LIGHT_AREA;
      l.spectrum = spec;
      l.prim = ref;
      l.flags = (twosided ? LIGHT_TWOSIDED : 0u) | light_medium_flags(c, s.medium_outside);
      l.area = static_cast<float>(area);
      l.power = static_cast<float>(std::max(0.0, mean) * area * kPi * (twosided ? 2.0 : 1.0));
      c.out.lights.push_back(l);
    }
    c.out.stats.area_lights += 1;
    c.out.features.area_lights = true;
    return first;
  }

  tof_uint add_surface(const ShapeEntity& s, const glm::dmat4& xf, tof_uint flags) {
    SurfaceInfo si{};
    si.material = static_cast<tof_uint>(s.material + 1);
    si.area_light = -1;
    si.alpha = -1;
    si.flags = flags | surface_medium_flags(c, s);
    if ((si.flags & SURF_INTERFACE) && s.area_light >= 0)
      c.out.warnings.push_back(fmt::format(
          "{}: warning: an area light on a Material \"\" surface in a scene with media is a medium interface: "
          "only light samples reach it, camera rays and bounces pass it without seeing it (docs/media.md); "
          "give the emitter a material (\"matte\" with Kd 0) to see it",
          s.loc.str()));
    if (s.reverse_orientation != swaps_handedness(xf)) si.flags |= SURF_REVERSE_ORIENTATION;
    c.out.surfaces.push_back(si);
    return static_cast<tof_uint>(c.out.surfaces.size() - 1);
  }

  // A mesh's "alpha" or "shadowalpha" as pbrt-v2/v3 CreateTriangleMeshShape
  // read it: a float texture, or a float of which only 0 matters (then a
  // constant 0 texture: the mesh is invisible, or casts no shadow). Returns
  // the texture root, -1 for none.
  tof_int alpha_root(const ShapeEntity& s, const char* name) {
    const ParamSet& ps = s.params;
    const Param* p = ps.find(name);
    if (!p) return -1;
    if (!tex) tex = std::make_unique<TextureCompiler>(c);
    if (p->type == ParamType::Texture) return tex->compile(tex->lookup(ps.get_texture(name), "float", p->loc));
    if (ps.get_float(name, 1.0) != 0.0) return -1;
    return tex->compile_param(ps, name, "float", 0.0);
  }

  // Cut-outs on the surface (kernels/shared/geometry.h, SurfaceInfo.alpha).
  void set_alpha(SurfaceInfo& si, tof_int alpha, tof_int shadow) {
    if (alpha < 0 && shadow < 0) return;
    c.out.features.alpha = true;
    if (alpha >= 0) si.flags |= SURF_ALPHA;
    if (shadow >= 0) si.flags |= SURF_SHADOW_ALPHA;
    si.alpha = alpha >= 0 ? alpha : shadow;
    if (alpha >= 0 && shadow >= 0) {
      TexNode pair{};
      pair.type = TEX_PAIR;
      pair.first = static_cast<tof_uint>(c.out.tex_nodes.size());
      for (auto& ch : pair.child) ch = -1;
      pair.child[0] = alpha;
      pair.child[1] = shadow;
      c.out.tex_nodes.push_back(pair);
      si.alpha = static_cast<tof_int>(c.out.tex_nodes.size() - 1);
    }
  }

  void add_mesh(const ShapeEntity& s, const glm::dmat4& xf, const MeshData& mesh, tof_int alpha = -1,
                tof_int shadow_alpha = -1) {
    if (mesh.indices.empty()) return;
    tof_uint flags = 0;
    if (!mesh.normals.empty()) flags |= SURF_HAS_NORMALS;
    if (!mesh.uvs.empty()) flags |= SURF_HAS_UV;
    tof_uint surface = add_surface(s, xf, flags);
    set_alpha(c.out.surfaces[surface], alpha, shadow_alpha);
    tof_uint base = static_cast<tof_uint>(c.out.positions.size());
    glm::dmat3 nxf = glm::transpose(glm::inverse(glm::dmat3(xf)));
    std::vector<glm::dvec3> wp(mesh.positions.size());
    for (size_t i = 0; i < mesh.positions.size(); ++i) {
      glm::dvec3 p = glm::dvec3(xf * glm::dvec4(mesh.positions[i], 1.0)) - c.origin_shift;
      c.check_position(p, s.loc, "a vertex");
      wp[i] = p;
      c.out.positions.push_back({float(p.x), float(p.y), float(p.z), 1.0f});
      glm::dvec3 n(0.0);
      if (!mesh.normals.empty()) {
        n = nxf * mesh.normals[i];
        double len = glm::length(n);
        if (len > 0) n /= len;
      }
      c.out.normals.push_back({float(n.x), float(n.y), float(n.z), mesh.normals.empty() ? 0.0f : 1.0f});
      glm::dvec2 uv = mesh.uvs.empty() ? glm::dvec2(0.0) : mesh.uvs[i];
      c.out.uvs.push_back({float(uv.x), float(uv.y)});
    }
    std::vector<std::pair<tof_uint, double>> emitters;
    for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
      TriIndex ti{};
      for (int k = 0; k < 3; ++k) ti.v[k] = base + static_cast<tof_uint>(mesh.indices[t + k]);
      ti.surface = surface;
      tof_uint idx = static_cast<tof_uint>(c.out.tris.size());
      c.out.tris.push_back(ti);
      if (s.area_light >= 0) {
        glm::dvec3 a = wp[mesh.indices[t]], b = wp[mesh.indices[t + 1]], d = wp[mesh.indices[t + 2]];
        emitters.emplace_back(PRIM_MAKE(PRIM_TRIANGLE, idx), 0.5 * glm::length(glm::cross(b - a, d - a)));
      }
    }
    c.out.stats.triangles += static_cast<int>(mesh.indices.size() / 3);
    c.out.stats.vertices += static_cast<int>(mesh.positions.size());
    c.out.features.triangles = true;
    if (s.area_light >= 0) c.out.surfaces[surface].area_light = add_area_lights(s, emitters);
  }

  void add_quadric(const ShapeEntity& s, const glm::dmat4& xf_in, tof_uint kind, double radius,
                   double zmin, double zmax, double phimax_deg, double inner) {
    glm::dmat4 shift(1.0);
    shift[3] = glm::dvec4(-c.origin_shift, 1.0);
    glm::dmat4 xf = shift * xf_in;
    Quadric q{};
    to_rowmajor34(xf, q.object_to_world);
    to_rowmajor34(glm::inverse(xf), q.world_to_object);
    q.radius = float(radius);
    q.zmin = float(std::min(zmin, zmax));
    q.zmax = float(std::max(zmin, zmax));
    q.phimax = float(std::clamp(phimax_deg, 0.0, 360.0) * kPi / 180.0);
    q.inner_radius = float(inner);
    q.surface = add_surface(s, xf_in, 0);
    {
      PrimBounds b = quadric_bounds(q, kind, 0);
      c.check_position(glm::dvec3(b.lo[0], b.lo[1], b.lo[2]), s.loc, "the shape's bounding box corner");
      c.check_position(glm::dvec3(b.hi[0], b.hi[1], b.hi[2]), s.loc, "the shape's bounding box corner");
    }
    tof_uint idx = static_cast<tof_uint>(c.out.quadrics.size());
    c.out.quadrics.push_back(q);
    c.out.stats.quadrics += 1;
    if (kind == PRIM_SPHERE) c.out.features.spheres = true;
    if (kind == PRIM_DISK) c.out.features.disks = true;
    if (kind == PRIM_CYLINDER) c.out.features.cylinders = true;
    quadric_kinds.push_back(kind);
    if (s.area_light >= 0) {
      // Points are sampled uniformly by object-space area (light.cl); the
      // kernel turns the object-space density into a world-space one with
      // |M^-T n| per sample, so Light.area holds the object area times |det M|
      // and the estimate is exact under any affine transform.
      double pm = double(q.phimax);
      double obj_area = kind == PRIM_DISK ? 0.5 * pm * (radius * radius - inner * inner)
                                          : pm * radius * (double(q.zmax) - double(q.zmin));
      if (!(obj_area > 0.0)) throw SceneError(s.loc, "area light on a shape with no area");
      double det = std::fabs(glm::determinant(glm::dmat3(xf_in)));
      double world_area = obj_area * std::cbrt(det * det);  // for the power only
      c.out.surfaces[q.surface].area_light = add_area_lights(s, {{PRIM_MAKE(kind, idx), world_area}});
      c.out.lights.back().area = static_cast<float>(obj_area * det);
    }
  }

  void shape(const ShapeEntity& s, const glm::dmat4& xf) {
    const ParamSet& ps = s.params;
    const std::string& t = s.type;
    c.out.stats.shapes += 1;
    if (t == "sphere") {
      double r = ps.get_float("radius", 1.0);
      double zmin = ps.get_float("zmin", -r), zmax = ps.get_float("zmax", r);
      double phimax = ps.get_float("phimax", 360.0);
      if (!(r > 0.0)) throw SceneError(ps.loc_of("radius", s.loc), "\"radius\" must be > 0");
      add_quadric(s, xf, PRIM_SPHERE, r, std::clamp(zmin, -r, r), std::clamp(zmax, -r, r), phimax, 0.0);
    } else if (t == "disk") {
      double h = ps.get_float("height", 0.0), r = ps.get_float("radius", 1.0);
      double ri = ps.get_float("innerradius", 0.0), phimax = ps.get_float("phimax", 360.0);
      if (!(r > 0.0)) throw SceneError(ps.loc_of("radius", s.loc), "\"radius\" must be > 0");
      if (ri < 0.0 || ri >= r) throw SceneError(ps.loc_of("innerradius", s.loc), "\"innerradius\" must be in [0, radius)");
      add_quadric(s, xf, PRIM_DISK, r, h, h, phimax, ri);
    } else if (t == "cylinder") {
      double r = ps.get_float("radius", 1.0);
      double zmin = ps.get_float("zmin", -1.0), zmax = ps.get_float("zmax", 1.0);
      double phimax = ps.get_float("phimax", 360.0);
      if (!(r > 0.0)) throw SceneError(ps.loc_of("radius", s.loc), "\"radius\" must be > 0");
      add_quadric(s, xf, PRIM_CYLINDER, r, zmin, zmax, phimax, 0.0);
    } else {
      MeshData mesh = build_mesh(s, c.scene, c.out.warnings);
      bool cutouts = t == "trianglemesh" || t == "plymesh";  // pbrt's shapes with alpha
      tof_int alpha = cutouts ? alpha_root(s, "alpha") : -1;
      tof_int shadow_alpha = cutouts ? alpha_root(s, "shadowalpha") : -1;
      add_mesh(s, xf, mesh, alpha, shadow_alpha);
    }
  }

  std::vector<tof_uint> quadric_kinds;
  std::unique_ptr<TextureCompiler> tex;  // alpha textures, made on first use
};

// Shapes whose SurfaceInfo is the same (material, area light, flags, alpha:
// every field the kernels read) share one entry, the first, so that the lanes
// kernel finds the lanes of a packet on one surface more often and reads it
// once instead of gathering it (kernels/stages/trace_lanes.cl). The results
// are the same bytes: only the index changes.
void share_surfaces(FlatScene& out) {
  using Bytes = std::array<unsigned char, sizeof(SurfaceInfo)>;
  std::map<Bytes, tof_uint> index;
  std::vector<tof_uint> first(out.surfaces.size());
  std::vector<SurfaceInfo> kept;
  for (std::size_t i = 0; i < out.surfaces.size(); ++i) {
    Bytes key;
    std::memcpy(key.data(), &out.surfaces[i], key.size());
    auto [it, added] = index.try_emplace(key, static_cast<tof_uint>(kept.size()));
    if (added) kept.push_back(out.surfaces[i]);
    first[i] = it->second;
  }
  if (kept.size() == out.surfaces.size()) return;
  for (TriIndex& t : out.tris) t.surface = first[t.surface];
  for (Quadric& q : out.quadrics) q.surface = first[q.surface];
  out.surfaces = std::move(kept);
}

}  // namespace

void flatten_shapes(Context& c) {
  ShapeFlattener f{c, {}, nullptr};
  for (const auto& s : c.scene.shapes) f.shape(s, s.object_to_world);
  for (const auto& inst : c.scene.instances) {
    auto it = c.scene.objects.find(inst.object);
    if (it == c.scene.objects.end())
      throw SceneError(inst.loc, fmt::format("object \"{}\" is not defined", inst.object));
    c.out.stats.instances += 1;
    for (const auto& s : it->second.shapes) f.shape(s, inst.instance_to_world * s.object_to_world);
  }
  share_surfaces(c.out);
  // BVH over every primitive.
  std::vector<PrimBounds> bounds;
  bounds.reserve(c.out.tris.size() + c.out.quadrics.size());
  for (size_t i = 0; i < c.out.tris.size(); ++i) {
    const TriIndex& t = c.out.tris[i];
    bounds.push_back(triangle_bounds(&c.out.positions[t.v[0]].x, &c.out.positions[t.v[1]].x,
                                     &c.out.positions[t.v[2]].x, PRIM_MAKE(PRIM_TRIANGLE, tof_uint(i))));
  }
  for (size_t i = 0; i < c.out.quadrics.size(); ++i)
    bounds.push_back(quadric_bounds(c.out.quadrics[i], f.quadric_kinds[i], PRIM_MAKE(f.quadric_kinds[i], tof_uint(i))));
  // Scene bounds for distant/infinite lights.
  glm::dvec3 lo(1e30), hi(-1e30);
  for (auto& b : bounds)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], double(b.lo[k]));
      hi[k] = std::max(hi[k], double(b.hi[k]));
    }
  if (!bounds.empty()) {
    c.out.bounds_lo = lo + c.origin_shift;
    c.out.bounds_hi = hi + c.origin_shift;
    // The kernels intersect in float: the watertight triangle test's
    // distance is a product of three lengths of the scene's size, which
    // below 2^24 x the smallest normal float loses its precision and then
    // flushes to zero: every ray misses and the film is black without a
    // word (--scene-unit 1e-14). 2^24 x FLT_MIN = 2.0e-31, so scenes
    // smaller than 5.8e-11 m across are refused; the corner at 1e-10 m per
    // unit (a 2-unit quad, 0.28 nm across) still renders within 1e-7 of the
    // metre scene, at 1e-11 it is 1e-3 off.
    const double across = glm::length(hi - lo);
    const double min_across = std::cbrt(16777216.0 * double(FLT_MIN));
    if (across < min_across) {
      const SourceLoc loc = !c.scene.shapes.empty() ? c.scene.shapes.front().loc
                            : !c.scene.instances.empty() ? c.scene.instances.front().loc
                                                         : SourceLoc{};
      throw SceneError(loc, fmt::format("the scene is {:.3g} m across (at --scene-unit {:g} m per unit), smaller than "
                                        "the {:.2g} m the kernels' float arithmetic resolves (a ray-triangle distance is "
                                        "a product of three lengths, and below that it underflows to zero): give the "
                                        "scene in larger units (--scene-unit)",
                                        across, c.scene.metres_per_unit, min_across));
    }
  }
  if (bounds.empty()) {
    lo = glm::dvec3(-1.0);
    hi = glm::dvec3(1.0);
  }
  c.out.scene_center = 0.5 * (lo + hi);
  c.out.scene_radius = std::max(1e-3, 0.5 * glm::length(hi - lo)) + glm::length(c.out.scene_center);
  BvhBuild bvh = build_bvh(bounds, 4);
  c.out.bvh_cells = build_wide_bvh(bvh, c.out.positions.empty() ? nullptr : &c.out.positions[0].x, c.out.tris).cells;
  c.out.nodes = std::move(bvh.nodes);
  c.out.prims = std::move(bvh.prims);
}

}  // namespace tof::flatten_detail
