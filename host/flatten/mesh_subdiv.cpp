// "loopsubdiv" (Loop subdivision with pbrt's boundary rules, vertices pushed to
// the limit surface, limit normals) and "nurbs" (rational B-spline patch
// tessellated into a grid, normals from dP/du x dP/dv). See mesh.h.
//
// | shape      | parameters                                                          |
// | loopsubdiv | point P[], integer indices[], integer levels (v3) / nlevels (v2), default 3 |
// | nurbs      | integer nu, nv, uorder, vorder; float uknots[nu+uorder], vknots[nv+vorder]; |
// |            | float u0 u1 v0 v1 (default: the knots' valid range); point P[nu*nv] or     |
// |            | float Pw[4*nu*nv] (homogeneous x*w y*w z*w w), index v*nu + u              |
#include "flatten/mesh.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>

namespace tof {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------- Loop ----

std::uint64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (std::uint64_t(std::uint32_t(a)) << 32) | std::uint32_t(b);
}

struct EdgeInfo {
  int faces = 0;
  int opp[2] = {-1, -1};  // vertex opposite the edge in its first two faces
  int mid = -1;           // index of the odd vertex
};

// One level of topology around the vertices of a triangle mesh.
struct Topology {
  std::unordered_map<std::uint64_t, EdgeInfo> edges;
  std::vector<std::vector<int>> nbrs;      // distinct neighbours per vertex
  std::vector<std::vector<int>> bnbrs;     // neighbours along boundary edges
  std::vector<std::vector<int>> vfaces;    // incident faces per vertex
};

Topology build_topology(size_t nverts, const std::vector<int>& idx) {
  Topology t;
  t.edges.reserve(idx.size());
  t.nbrs.resize(nverts);
  t.bnbrs.resize(nverts);
  t.vfaces.resize(nverts);
  for (size_t f = 0; f * 3 < idx.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      int a = idx[3 * f + k], b = idx[3 * f + (k + 1) % 3], c = idx[3 * f + (k + 2) % 3];
      EdgeInfo& e = t.edges[edge_key(a, b)];
      if (e.faces < 2) e.opp[e.faces] = c;
      ++e.faces;
      t.vfaces[a].push_back(int(f));
    }
  }
  for (const auto& [key, e] : t.edges) {
    int a = int(key >> 32), b = int(key & 0xffffffffu);
    t.nbrs[a].push_back(b);
    t.nbrs[b].push_back(a);
    if (e.faces != 2) {  // boundary (1 face) or non-manifold (>2): boundary rules
      t.bnbrs[a].push_back(b);
      t.bnbrs[b].push_back(a);
    }
  }
  // Deterministic order (the hash map's order is not).
  for (auto& n : t.nbrs) std::sort(n.begin(), n.end());
  for (auto& n : t.bnbrs) std::sort(n.begin(), n.end());
  return t;
}

double loop_beta(size_t n) { return n == 3 ? 3.0 / 16.0 : 3.0 / (8.0 * double(n)); }

// Even-vertex (mask `beta`) or limit (mask `gamma`) rule at vertex v.
glm::dvec3 one_ring_rule(const std::vector<glm::dvec3>& p, const std::vector<int>& ring, int v, double w) {
  glm::dvec3 s(0.0);
  for (int r : ring) s += p[r];
  return (1.0 - double(ring.size()) * w) * p[v] + w * s;
}

// Ordered one-ring of v, counter-clockwise as seen from the face normals;
// for a boundary vertex it runs from one boundary neighbour to the other.
// Empty if the neighbourhood is not a manifold disk or half-disk.
std::vector<int> ordered_ring(int v, const Topology& t, const std::vector<int>& idx) {
  std::unordered_map<int, int> succ;  // a -> b for each face (v, a, b)
  std::unordered_map<int, int> npred;
  for (int f : t.vfaces[v]) {
    int k = idx[3 * f] == v ? 0 : (idx[3 * f + 1] == v ? 1 : 2);
    int a = idx[3 * f + (k + 1) % 3], b = idx[3 * f + (k + 2) % 3];
    if (succ.count(a)) return {};
    succ[a] = b;
    ++npred[b];
  }
  int start = -1;
  for (const auto& [a, b] : succ)
    if (!npred.count(a)) {
      if (start != -1) return {};  // more than one fan
      start = a;
    }
  bool boundary = start != -1;
  if (!boundary) start = t.vfaces[v].empty() ? -1 : succ.begin()->first;
  if (start == -1) return {};
  std::vector<int> ring{start};
  int cur = start;
  for (size_t guard = 0; guard <= succ.size(); ++guard) {
    auto it = succ.find(cur);
    if (it == succ.end()) break;
    cur = it->second;
    if (cur == start) break;
    ring.push_back(cur);
  }
  size_t expect = boundary ? succ.size() + 1 : succ.size();
  if (ring.size() != expect) return {};
  return ring;
}

}  // namespace

MeshData loop_subdivide(const ShapeEntity& s, std::vector<std::string>& warnings) {
  const ParamSet& ps = s.params;
  if (!ps.has("indices")) throw SceneError(s.loc, "shape \"loopsubdiv\" needs \"integer indices\"");
  MeshData base = mesh_from_params(s, true);
  int levels = ps.has("levels") ? ps.get_int("levels", 3) : ps.get_int("nlevels", 3);
  if (ps.has("levels") && ps.has("nlevels")) ps.get_int("nlevels", 3);
  SourceLoc lloc = ps.loc_of(ps.has("levels") ? "levels" : "nlevels", s.loc);
  if (levels < 0) throw SceneError(lloc, fmt::format("loopsubdiv levels must be >= 0, not {}", levels));
  // Faces grow 4x per level; cap the output at ~4M triangles.
  size_t nf0 = base.indices.size() / 3;
  int max_levels = 0;
  for (size_t f = nf0; f * 4 <= (size_t(1) << 22) && max_levels < 11; f *= 4) ++max_levels;
  if (levels > max_levels) {
    warnings.push_back(fmt::format("{}: warning: loopsubdiv levels {} would make {} x 4^{} triangles; using {}",
                                   lloc.str(), levels, nf0, levels, max_levels));
    levels = max_levels;
  }
  if (ps.has("scheme")) ps.get_string("scheme", "loop");

  std::vector<glm::dvec3> p = base.positions;
  std::vector<int> idx = base.indices;
  for (int level = 0; level < levels; ++level) {
    Topology t = build_topology(p.size(), idx);
    std::vector<glm::dvec3> np(p.size());
    // Even vertices.
    for (size_t v = 0; v < p.size(); ++v) {
      const auto& b = t.bnbrs[v];
      if (b.empty()) {
        np[v] = t.nbrs[v].empty() ? p[v] : one_ring_rule(p, t.nbrs[v], int(v), loop_beta(t.nbrs[v].size()));
      } else if (b.size() == 2) {
        np[v] = 0.75 * p[v] + 0.125 * (p[b[0]] + p[b[1]]);
      } else {
        np[v] = p[v];  // a corner where boundaries meet: kept fixed
      }
    }
    // Odd vertices, in a deterministic order: by face, then edge.
    for (size_t f = 0; f * 3 < idx.size(); ++f)
      for (int k = 0; k < 3; ++k) {
        int a = idx[3 * f + k], b = idx[3 * f + (k + 1) % 3];
        EdgeInfo& e = t.edges[edge_key(a, b)];
        if (e.mid >= 0) continue;
        e.mid = int(np.size());
        if (e.faces == 2)
          np.push_back(0.375 * (p[a] + p[b]) + 0.125 * (p[e.opp[0]] + p[e.opp[1]]));
        else
          np.push_back(0.5 * (p[a] + p[b]));
      }
    std::vector<int> ni;
    ni.reserve(idx.size() * 4);
    for (size_t f = 0; f * 3 < idx.size(); ++f) {
      int v0 = idx[3 * f], v1 = idx[3 * f + 1], v2 = idx[3 * f + 2];
      int e01 = t.edges[edge_key(v0, v1)].mid, e12 = t.edges[edge_key(v1, v2)].mid,
          e20 = t.edges[edge_key(v2, v0)].mid;
      ni.insert(ni.end(), {v0, e01, e20, v1, e12, e01, v2, e20, e12, e01, e12, e20});
    }
    p = std::move(np);
    idx = std::move(ni);
  }

  // Push to the limit surface and compute limit normals.
  Topology t = build_topology(p.size(), idx);
  MeshData m;
  m.indices = idx;
  m.positions.resize(p.size());
  m.normals.resize(p.size());
  std::vector<glm::dvec3> fsum(p.size(), glm::dvec3(0.0));  // area-weighted face normals
  for (size_t f = 0; f * 3 < idx.size(); ++f) {
    glm::dvec3 n = glm::cross(p[idx[3 * f + 1]] - p[idx[3 * f]], p[idx[3 * f + 2]] - p[idx[3 * f]]);
    for (int k = 0; k < 3; ++k) fsum[idx[3 * f + k]] += n;
  }
  for (size_t v = 0; v < p.size(); ++v) {
    const auto& b = t.bnbrs[v];
    const auto& n = t.nbrs[v];
    if (b.empty()) {
      if (n.empty()) {
        m.positions[v] = p[v];
      } else {
        double beta = loop_beta(n.size());
        double gamma = 1.0 / (double(n.size()) + 3.0 / (8.0 * beta));
        m.positions[v] = one_ring_rule(p, n, int(v), gamma);
      }
    } else if (b.size() == 2) {
      // The boundary is a cubic B-spline of the boundary polygon (even mask
      // 1/8 3/4 1/8): its limit mask is 1/6 2/3 1/6. (pbrt uses 1/5 3/5 1/5,
      // which is not the limit of its own boundary rule.)
      m.positions[v] = (2.0 / 3.0) * p[v] + (1.0 / 6.0) * (p[b[0]] + p[b[1]]);
    } else {
      m.positions[v] = p[v];
    }
  }
  for (size_t v = 0; v < p.size(); ++v) {
    glm::dvec3 N(0.0);
    std::vector<int> ring = ordered_ring(int(v), t, idx);
    const size_t k = ring.size();
    // Tangent masks (as in pbrt) applied to the last level's control points.
    if (k >= 3 && t.bnbrs[v].empty()) {
      glm::dvec3 S(0.0), T(0.0);
      for (size_t j = 0; j < k; ++j) {
        S += std::cos(2 * kPi * double(j) / double(k)) * p[ring[j]];
        T += std::sin(2 * kPi * double(j) / double(k)) * p[ring[j]];
      }
      N = glm::cross(S, T);
    } else if (k >= 2 && t.bnbrs[v].size() == 2) {
      glm::dvec3 S = p[ring[k - 1]] - p[ring[0]], T;
      if (k == 2) {
        T = p[ring[0]] + p[ring[1]] - 2.0 * p[v];
      } else if (k == 3) {
        T = p[ring[1]] - p[v];
      } else if (k == 4) {
        T = -p[ring[0]] + 2.0 * p[ring[1]] + 2.0 * p[ring[2]] - p[ring[3]] - 2.0 * p[v];
      } else {
        double theta = kPi / double(k - 1);
        T = std::sin(theta) * (p[ring[0]] + p[ring[k - 1]]);
        for (size_t j = 1; j + 1 < k; ++j) T += (2 * std::cos(theta) - 2) * std::sin(double(j) * theta) * p[ring[j]];
        T = -T;
      }
      N = glm::cross(S, T);
    }
    // The masks' orientation depends on the ring's direction: agree with the faces.
    double ln = glm::length(N), lf = glm::length(fsum[v]);
    if (!(ln > 1e-300) || !std::isfinite(ln)) N = lf > 0 ? fsum[v] / lf : glm::dvec3(0, 0, 1);
    else {
      N /= ln;
      if (lf > 0 && glm::dot(N, fsum[v]) < 0) N = -N;
    }
    m.normals[v] = N;
  }
  return m;
}

// --------------------------------------------------------------- NURBS ----

namespace {

// Index of the knot span [knot[i], knot[i+1]) holding t, order-1 <= i < n
// (n control points), and the `order` non-zero basis functions and their
// derivatives there (Cox-de Boor).
int basis(const std::vector<double>& knot, int order, int n, double t, std::vector<double>& N,
          std::vector<double>& dN) {
  int p = order - 1;
  int span = p;
  while (span < n - 1 && t >= knot[span + 1]) ++span;
  // Skip back over empty spans at the end (t == last valid knot).
  while (span > p && knot[span + 1] <= knot[span]) --span;
  std::vector<double> left(order), right(order);
  // ndu[j][r]: basis functions of degree j (Piegl & Tiller's triangular table).
  std::vector<std::vector<double>> ndu(order, std::vector<double>(order, 0.0));
  ndu[0][0] = 1.0;
  for (int j = 1; j <= p; ++j) {
    left[j] = t - knot[span + 1 - j];
    right[j] = knot[span + j] - t;
    double saved = 0.0;
    for (int r = 0; r < j; ++r) {
      double den = right[r + 1] + left[j - r];
      double tmp = den != 0.0 ? ndu[j - 1][r] / den : 0.0;
      ndu[j][r] = saved + right[r + 1] * tmp;
      saved = left[j - r] * tmp;
    }
    ndu[j][j] = saved;
  }
  N.assign(order, 0.0);
  dN.assign(order, 0.0);
  for (int r = 0; r <= p; ++r) N[r] = ndu[p][r];
  if (p >= 1) {
    // N'_{i,p} = p (N_{i,p-1} / (k_{i+p} - k_i) - N_{i+1,p-1} / (k_{i+p+1} - k_{i+1})).
    for (int r = 0; r <= p; ++r) {
      int i = span - p + r;
      double a = r >= 1 ? ndu[p - 1][r - 1] : 0.0;  // N_{i,p-1}
      double b = r <= p - 1 ? ndu[p - 1][r] : 0.0;  // N_{i+1,p-1}
      double d1 = knot[i + p] - knot[i], d2 = knot[i + p + 1] - knot[i + 1];
      dN[r] = p * ((d1 != 0 ? a / d1 : 0.0) - (d2 != 0 ? b / d2 : 0.0));
    }
  }
  return span;
}

}  // namespace

MeshData tessellate_nurbs(const ShapeEntity& s, std::vector<std::string>& warnings) {
  const ParamSet& ps = s.params;
  auto need = [&](const char* name) {
    if (!ps.has(name)) throw SceneError(s.loc, fmt::format("shape \"nurbs\" needs \"{}\"", name));
  };
  for (const char* n : {"nu", "nv", "uorder", "vorder", "uknots", "vknots"}) need(n);
  int nu = ps.get_int("nu", -1), nv = ps.get_int("nv", -1);
  int uorder = ps.get_int("uorder", -1), vorder = ps.get_int("vorder", -1);
  if (nu < 1 || nv < 1 || nu > 100000 || nv > 100000 || size_t(nu) * size_t(nv) > 10000000)
    throw SceneError(ps.loc_of(nu < 1 || nu > 100000 ? "nu" : "nv", s.loc),
                     fmt::format("nurbs \"nu\" and \"nv\" must be >= 1 (got {} x {})", nu, nv));
  if (uorder < 2 || uorder > nu || uorder > 32)
    throw SceneError(ps.loc_of("uorder", s.loc), fmt::format("nurbs \"uorder\" {} must be in 2..nu ({})", uorder, nu));
  if (vorder < 2 || vorder > nv || vorder > 32)
    throw SceneError(ps.loc_of("vorder", s.loc), fmt::format("nurbs \"vorder\" {} must be in 2..nv ({})", vorder, nv));
  std::vector<double> uk = ps.get_floats("uknots"), vk = ps.get_floats("vknots");
  if (uk.size() != size_t(nu + uorder))
    throw SceneError(ps.loc_of("uknots", s.loc), fmt::format("\"uknots\" has {} values; nu + uorder = {}", uk.size(), nu + uorder));
  if (vk.size() != size_t(nv + vorder))
    throw SceneError(ps.loc_of("vknots", s.loc), fmt::format("\"vknots\" has {} values; nv + vorder = {}", vk.size(), nv + vorder));
  for (const auto* k : {&uk, &vk})
    for (size_t i = 1; i < k->size(); ++i)
      if ((*k)[i] < (*k)[i - 1])
        throw SceneError(ps.loc_of(k == &uk ? "uknots" : "vknots", s.loc), "knot vector is not non-decreasing");
  double u0 = ps.get_float("u0", uk[uorder - 1]), u1 = ps.get_float("u1", uk[nu]);
  double v0 = ps.get_float("v0", vk[vorder - 1]), v1 = ps.get_float("v1", vk[nv]);
  auto clampr = [](double x, double lo, double hi) { return std::min(std::max(x, lo), hi); };
  if (!(uk[nu] > uk[uorder - 1]) || !(vk[nv] > vk[vorder - 1]))
    throw SceneError(s.loc, "nurbs knot vectors have an empty parameter range");
  u0 = clampr(u0, uk[uorder - 1], uk[nu]);
  u1 = clampr(u1, uk[uorder - 1], uk[nu]);
  v0 = clampr(v0, vk[vorder - 1], vk[nv]);
  v1 = clampr(v1, vk[vorder - 1], vk[nv]);

  std::vector<glm::dvec4> cp;
  size_t ncp = size_t(nu) * size_t(nv);
  if (ps.has("P")) {
    auto P = ps.get_point3s("P");
    if (P.size() != ncp)
      throw SceneError(ps.loc_of("P", s.loc), fmt::format("\"P\" has {} points; nu * nv = {}", P.size(), ncp));
    for (const auto& q : P) cp.push_back({q, 1.0});
    if (ps.has("Pw")) ps.find("Pw");
  } else if (ps.has("Pw")) {
    auto P = ps.get_floats("Pw");
    if (P.size() != 4 * ncp)
      throw SceneError(ps.loc_of("Pw", s.loc), fmt::format("\"Pw\" has {} values; 4 * nu * nv = {}", P.size(), 4 * ncp));
    for (size_t i = 0; i < ncp; ++i) {
      cp.push_back({P[4 * i], P[4 * i + 1], P[4 * i + 2], P[4 * i + 3]});
      if (!(P[4 * i + 3] > 0))
        throw SceneError(ps.loc_of("Pw", s.loc), fmt::format("\"Pw\" weight {} of point {} must be > 0", P[4 * i + 3], i));
    }
  } else {
    throw SceneError(s.loc, "shape \"nurbs\" needs \"point P\" or \"float Pw\"");
  }
  (void)warnings;

  constexpr int kDice = 64;
  MeshData m;
  std::vector<double> Nu, dNu, Nv, dNv;
  for (int j = 0; j <= kDice; ++j)
    for (int i = 0; i <= kDice; ++i) {
      double u = u0 + (u1 - u0) * double(i) / kDice, v = v0 + (v1 - v0) * double(j) / kDice;
      int su = basis(uk, uorder, nu, u, Nu, dNu), sv = basis(vk, vorder, nv, v, Nv, dNv);
      glm::dvec4 S(0.0), Su(0.0), Sv(0.0);
      for (int b = 0; b < vorder; ++b)
        for (int a = 0; a < uorder; ++a) {
          const glm::dvec4& c = cp[size_t(sv - vorder + 1 + b) * nu + size_t(su - uorder + 1 + a)];
          S += Nu[a] * Nv[b] * c;
          Su += dNu[a] * Nv[b] * c;
          Sv += Nu[a] * dNv[b] * c;
        }
      glm::dvec3 pt = glm::dvec3(S) / S.w;
      // d(X/w) = (dX - pt dw) / w
      glm::dvec3 du = (glm::dvec3(Su) - pt * Su.w) / S.w, dv = (glm::dvec3(Sv) - pt * Sv.w) / S.w;
      glm::dvec3 n = glm::cross(du, dv);
      double ln = glm::length(n);
      m.positions.push_back(pt);
      m.normals.push_back(ln > 0 && std::isfinite(ln) ? n / ln : glm::dvec3(0.0));
      m.uvs.push_back({u, v});
    }
  // Degenerate normals (a collapsed edge): fall back to the faces around them.
  bool degenerate = false;
  for (const auto& n : m.normals) degenerate |= n == glm::dvec3(0.0);
  for (int j = 0; j < kDice; ++j)
    for (int i = 0; i < kDice; ++i) {
      int a = j * (kDice + 1) + i, b = a + 1, c = a + kDice + 1, d = c + 1;
      m.indices.insert(m.indices.end(), {a, b, d, a, d, c});
    }
  if (degenerate) {
    std::vector<glm::dvec3> acc(m.positions.size(), glm::dvec3(0.0));
    for (size_t f = 0; f * 3 < m.indices.size(); ++f) {
      const int* t = &m.indices[3 * f];
      glm::dvec3 n = glm::cross(m.positions[t[1]] - m.positions[t[0]], m.positions[t[2]] - m.positions[t[0]]);
      for (int k = 0; k < 3; ++k) acc[t[k]] += n;
    }
    for (size_t v = 0; v < m.normals.size(); ++v)
      if (m.normals[v] == glm::dvec3(0.0)) {
        double l = glm::length(acc[v]);
        m.normals[v] = l > 0 ? acc[v] / l : glm::dvec3(0, 0, 1);
      }
  }
  return m;
}

}  // namespace tof
