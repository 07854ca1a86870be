// trianglemesh, heightfield and the tessellated quadrics (see mesh.h).
//
// | shape        | parameters                                                     |
// | trianglemesh | point P[], integer indices[] (v2: required), normal N[], float uv[]/st[], alpha, shadowalpha (cut-outs: flatten_shapes.cpp) |
// | heightfield  | integer nu, nv, float Pz[nu*nv] over [0,1]^2                   |
// | cone         | radius 1, height 1, phimax 360 (tessellated)                    |
// | paraboloid   | radius 1, zmin 0, zmax 1, phimax 360 (tessellated)              |
// | hyperboloid  | point p1 (0 0 0), p2 (1 1 1), phimax 360 (tessellated)          |
#include "flatten/mesh.h"

#include <fmt/format.h>

#include <cmath>

namespace tof {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kTessU = 256, kTessV = 64;  // ~32k triangles: sub-mm error at metre scale

// Grid over (u, v) in [0,1]^2 from a surface function.
template <class F>
MeshData grid(int nu, int nv, F&& surf) {
  MeshData m;
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) {
      glm::dvec3 p, n;
      surf(double(i) / nu, double(j) / nv, p, n);
      m.positions.push_back(p);
      m.normals.push_back(n);
      m.uvs.push_back({double(i) / nu, double(j) / nv});
    }
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      int a = j * (nu + 1) + i, b = a + 1, c = a + nu + 1, d = c + 1;
      m.indices.insert(m.indices.end(), {a, b, d, a, d, c});
    }
  return m;
}

}  // namespace

MeshData mesh_from_params(const ShapeEntity& s, bool need_indices) {
  const ParamSet& ps = s.params;
  MeshData m;
  m.positions = ps.get_point3s("P");
  if (m.positions.empty()) throw SceneError(ps.loc_of("P", s.loc), fmt::format("shape \"{}\" needs \"point P\"", s.type));
  auto idx = ps.get_ints("indices");
  if (idx.empty()) {
    if (need_indices && m.positions.size() != 3)
      throw SceneError(ps.loc_of("indices", s.loc), fmt::format("shape \"{}\" needs \"integer indices\"", s.type));
    if (m.positions.size() == 3) idx = {0, 1, 2};
  }
  if (idx.size() % 3 != 0)
    throw SceneError(ps.loc_of("indices", s.loc), fmt::format("\"indices\" has {} values: not a multiple of 3", idx.size()));
  for (int i : idx)
    if (i < 0 || static_cast<size_t>(i) >= m.positions.size())
      throw SceneError(ps.loc_of("indices", s.loc), fmt::format("index {} is out of range: \"P\" has {} points", i, m.positions.size()));
  m.indices = idx;
  m.normals = ps.get_normals("N");
  if (!m.normals.empty() && m.normals.size() != m.positions.size())
    throw SceneError(ps.loc_of("N", s.loc), fmt::format("\"N\" has {} normals for {} points", m.normals.size(), m.positions.size()));
  for (size_t i = 0; i < m.normals.size(); ++i)
    if (m.normals[i] == glm::dvec3(0.0))
      throw SceneError(ps.loc_of("N", s.loc), fmt::format("normal {} of \"N\" is (0, 0, 0): a shading normal must have a direction", i));
  const char* uvname = ps.has("uv") ? "uv" : (ps.has("st") ? "st" : nullptr);
  if (uvname) {
    const Param* p = ps.find(uvname);
    std::vector<glm::dvec2> uv;
    if (p->type == ParamType::Float) {
      auto f = ps.get_floats(uvname);
      if (f.size() != 2 * m.positions.size())
        throw SceneError(p->loc, fmt::format("\"{}\" has {} values for {} points (2 each)", uvname, f.size(), m.positions.size()));
      for (size_t i = 0; i + 1 < f.size(); i += 2) uv.push_back({f[i], f[i + 1]});
    } else {
      uv = ps.get_point2s(uvname);
      if (uv.size() != m.positions.size())
        throw SceneError(p->loc, fmt::format("\"{}\" has {} values for {} points", uvname, uv.size(), m.positions.size()));
    }
    m.uvs = uv;
  }
  ps.get_vector3s("S");
  return m;
}

MeshData build_mesh(const ShapeEntity& s, const SceneDescription& scene,
                    std::vector<std::string>& warnings) {
  (void)scene;
  const ParamSet& ps = s.params;
  const std::string& t = s.type;
  if (t == "trianglemesh") {
    ps.get_bool("discarddegenerateUVs", false);
    return mesh_from_params(s, true);
  }
  if (t == "plymesh") return load_plymesh(s, warnings);
  if (t == "loopsubdiv") return loop_subdivide(s, warnings);
  if (t == "nurbs") return tessellate_nurbs(s, warnings);
  if (t == "heightfield") {
    int nu = ps.get_int("nu", -1), nv = ps.get_int("nv", -1);
    auto pz = ps.get_floats("Pz");
    if (nu < 2 || nv < 2) throw SceneError(ps.loc_of("nu", s.loc), "heightfield needs \"nu\" and \"nv\" >= 2");
    if (pz.size() != static_cast<size_t>(nu) * static_cast<size_t>(nv))
      throw SceneError(ps.loc_of("Pz", s.loc), fmt::format("\"Pz\" has {} values for nu*nv = {}", pz.size(),
                                                           static_cast<size_t>(nu) * static_cast<size_t>(nv)));
    MeshData m;
    for (int j = 0; j < nv; ++j)
      for (int i = 0; i < nu; ++i) {
        m.positions.push_back({double(i) / (nu - 1), double(j) / (nv - 1), pz[size_t(j) * nu + i]});
        m.uvs.push_back({double(i) / (nu - 1), double(j) / (nv - 1)});
      }
    for (int j = 0; j + 1 < nv; ++j)
      for (int i = 0; i + 1 < nu; ++i) {
        int a = j * nu + i, b = a + 1, c = a + nu, d = c + 1;
        m.indices.insert(m.indices.end(), {a, b, d, a, d, c});
      }
    return m;
  }
  if (t == "cone") {
    double r = ps.get_float("radius", 1.0), h = ps.get_float("height", 1.0);
    double phimax = ps.get_float("phimax", 360.0) * kPi / 180.0;
    return grid(kTessU, kTessV, [&](double u, double v, glm::dvec3& p, glm::dvec3& n) {
      double phi = u * phimax, rr = r * (1.0 - v);
      p = {rr * std::cos(phi), rr * std::sin(phi), v * h};
      n = glm::normalize(glm::dvec3(h * std::cos(phi), h * std::sin(phi), r));
    });
  }
  if (t == "paraboloid") {
    double r = ps.get_float("radius", 1.0), z0 = ps.get_float("zmin", 0.0), z1 = ps.get_float("zmax", 1.0);
    double phimax = ps.get_float("phimax", 360.0) * kPi / 180.0;
    return grid(kTessU, kTessV, [&](double u, double v, glm::dvec3& p, glm::dvec3& n) {
      double phi = u * phimax, z = z0 + v * (z1 - z0);
      double rr = r * std::sqrt(std::max(0.0, z / z1));
      p = {rr * std::cos(phi), rr * std::sin(phi), z};
      // Surface z = z1 (x^2+y^2)/r^2: gradient (2 z1 x / r^2, 2 z1 y / r^2, -1).
      n = glm::normalize(glm::dvec3(2 * z1 * p.x / (r * r), 2 * z1 * p.y / (r * r), -1.0));
      n = -n;
    });
  }
  if (t == "hyperboloid") {
    auto p1v = ps.get_point3("p1"), p2v = ps.get_point3("p2");
    glm::dvec3 p1 = p1v ? *p1v : glm::dvec3(0, 0, 0), p2 = p2v ? *p2v : glm::dvec3(1, 1, 1);
    double phimax = ps.get_float("phimax", 360.0) * kPi / 180.0;
    MeshData m = grid(kTessU, kTessV, [&](double u, double v, glm::dvec3& p, glm::dvec3& n) {
      glm::dvec3 pr = (1.0 - v) * p1 + v * p2;
      double phi = u * phimax;
      p = {pr.x * std::cos(phi) - pr.y * std::sin(phi), pr.x * std::sin(phi) + pr.y * std::cos(phi), pr.z};
      n = glm::dvec3(0.0);
    });
    m.normals.clear();  // flat shading from the tessellation
    return m;
  }
  if (t == "bilinearmesh" || t == "curve")
    throw SceneError(s.loc, fmt::format("shape \"{}\" is not supported yet", t));
  throw SceneError(s.loc, fmt::format("shape \"{}\" is not supported", t));
}

}  // namespace tof
