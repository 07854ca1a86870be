// Device tests of the geometry core (kernels/common/intersect.cl, bvh.cl,
// ray_offset.cl) on the OpenCL CPU device, through the probe kernels in
// kernels/tests/intersect_probe.cl: watertightness on closed meshes at every
// scale, grazing and axis-aligned rays, closed-form quadric distances,
// partial quadrics, agreement with a double-precision brute force and robust
// ray spawning. The shared struct layouts: layout_test.cpp.
#include <doctest/doctest.h>

#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "cl/runtime.h"
#include "flatten/bvh.h"
#include "shared/geometry.h"  // BVH_PACKET

using namespace tof;

namespace {

constexpr uint32_t kNoHit = 0xFFFFFFFFu;
constexpr float kPi = 3.14159265358979f;

struct F4 {
  float x, y, z, w;
};
F4 f4(glm::dvec3 v, double w = 0.0) { return {float(v.x), float(v.y), float(v.z), float(w)}; }

struct Device {
  tof::cl::DeviceInfo info;
  std::unique_ptr<tof::cl::Context> ctx;
  tof::cl::Program prog;
};

Device& device() {
  static Device d = [] {
    Device r;
    r.info = tof::cl::select_device("cpu");
    r.ctx = std::make_unique<tof::cl::Context>(r.info);
    r.prog = r.ctx->build("tests/intersect_probe.cl",
                          {"-DTOF_HAS_TRIANGLES", "-DTOF_HAS_SPHERES", "-DTOF_HAS_DISKS",
                           "-DTOF_HAS_CYLINDERS"});
    return r;
  }();
  return d;
}

// A scene of world-space triangles and quadrics with its BVH.
struct Scene {
  std::vector<F4> positions;
  std::vector<TriIndex> tris;
  std::vector<Quadric> quadrics;
  std::vector<uint32_t> quadric_kinds;
  BvhBuild bvh;

  uint32_t vertex(glm::dvec3 p) {
    positions.push_back(f4(p, 1.0));
    return uint32_t(positions.size() - 1);
  }
  uint32_t tri(uint32_t a, uint32_t b, uint32_t c, uint32_t surface = 0) {
    tris.push_back(TriIndex{{a, b, c}, surface});
    return PRIM_MAKE(PRIM_TRIANGLE, uint32_t(tris.size() - 1));
  }
  // Quad a b c d (in order) as two triangles sharing the diagonal a-c.
  void quad(glm::dvec3 a, glm::dvec3 b, glm::dvec3 c, glm::dvec3 d, uint32_t surface = 0) {
    uint32_t ia = vertex(a), ib = vertex(b), ic = vertex(c), id = vertex(d);
    tri(ia, ib, ic, surface);
    tri(ia, ic, id, surface);
  }
  // A quadric with object_to_world = m (world_to_object is its inverse).
  uint32_t quadric(uint32_t kind, const glm::dmat4& m, float radius, float zmin, float zmax,
                   float phimax_deg = 360.0f, float inner = 0.0f, uint32_t surface = 0) {
    Quadric q{};
    glm::dmat4 inv = glm::inverse(m);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        q.object_to_world[r * 4 + c] = float(m[c][r]);
        q.world_to_object[r * 4 + c] = float(inv[c][r]);
      }
    q.radius = radius;
    q.zmin = zmin;
    q.zmax = zmax;
    q.phimax = phimax_deg * kPi / 180.0f;
    q.inner_radius = inner;
    q.surface = surface;
    quadrics.push_back(q);
    quadric_kinds.push_back(kind);
    return PRIM_MAKE(kind, uint32_t(quadrics.size() - 1));
  }
  void build(int max_leaf = 4) {
    std::vector<PrimBounds> b;
    for (std::size_t i = 0; i < tris.size(); ++i) {
      const TriIndex& t = tris[i];
      b.push_back(triangle_bounds(&positions[t.v[0]].x, &positions[t.v[1]].x,
                                  &positions[t.v[2]].x, PRIM_MAKE(PRIM_TRIANGLE, uint32_t(i))));
    }
    for (std::size_t i = 0; i < quadrics.size(); ++i)
      b.push_back(quadric_bounds(quadrics[i], quadric_kinds[i],
                                 PRIM_MAKE(quadric_kinds[i], uint32_t(i))));
    bvh = build_bvh(b, max_leaf);
  }
  uint32_t surface_of(uint32_t ref) const {
    if (ref == kNoHit) return kNoHit;
    uint32_t i = PRIM_INDEX(ref);
    return PRIM_KIND(ref) == PRIM_TRIANGLE ? tris[i].surface : quadrics[i].surface;
  }
};

struct Rays {
  std::vector<F4> o, d;  // (origin, tmin), (direction, tmax)
  void add(glm::dvec3 org, glm::dvec3 dir, double tmin = 0.0, double tmax = INFINITY) {
    o.push_back(f4(org, tmin));
    d.push_back(f4(dir, tmax));
  }
  std::size_t size() const { return o.size(); }
};

struct SceneBuffers {
  tof::cl::Buffer nodes, prims, positions, tris, quadrics;
};
SceneBuffers upload(const Scene& s) {
  auto& ctx = *device().ctx;
  WideBvh wide = build_wide_bvh(s.bvh, s.positions.empty() ? nullptr : &s.positions[0].x, s.tris);
  return {ctx.upload(wide.cells), ctx.upload(s.bvh.prims), ctx.upload(s.positions),
          ctx.upload(s.tris), ctx.upload(s.quadrics)};
}

// mode 0: closest hit; mode 1: any hit (Hit.prim = 1 when occluded).
std::vector<Hit> trace(const Scene& s, const Rays& r, uint32_t mode = 0) {
  auto& dev = device();
  SceneBuffers sb = upload(s);
  auto ro = dev.ctx->upload(r.o), rd = dev.ctx->upload(r.d);
  auto out = dev.ctx->alloc(std::max<std::size_t>(1, r.size()) * sizeof(Hit));
  cl_kernel k = dev.prog.kernel("intersect_probe");
  tof::cl::set_args(k, "intersect_probe", sb.nodes, sb.prims, sb.positions, sb.tris, sb.quadrics,
                    ro, rd, mode, out, uint32_t(r.size()));
  dev.ctx->launch(k, r.size(), 64, "intersect_probe");
  dev.ctx->finish();
  return dev.ctx->download<Hit>(out, r.size());
}

// The same through intersect_probe_packet (BVH_PACKET rays per work-item).
std::vector<Hit> trace_packet(const Scene& s, const Rays& r, uint32_t mode = 0) {
  auto& dev = device();
  SceneBuffers sb = upload(s);
  auto ro = dev.ctx->upload(r.o), rd = dev.ctx->upload(r.d);
  auto out = dev.ctx->alloc(std::max<std::size_t>(1, r.size()) * sizeof(Hit));
  cl_kernel k = dev.prog.kernel("intersect_probe_packet");
  tof::cl::set_args(k, "intersect_probe_packet", sb.nodes, sb.prims, sb.positions, sb.tris,
                    sb.quadrics, ro, rd, mode, out, uint32_t(r.size()));
  dev.ctx->launch(k, (r.size() + BVH_PACKET - 1) / BVH_PACKET, 8, "intersect_probe_packet");
  dev.ctx->finish();
  return dev.ctx->download<Hit>(out, r.size());
}

struct Spawned {
  std::vector<Hit> first, second;
  std::vector<F4> origin;
};
Spawned spawn(const Scene& s, const Rays& r, const std::vector<F4>& w) {
  auto& dev = device();
  SceneBuffers sb = upload(s);
  auto ro = dev.ctx->upload(r.o), rd = dev.ctx->upload(r.d), wb = dev.ctx->upload(w);
  std::size_t n = std::max<std::size_t>(1, r.size());
  auto h1 = dev.ctx->alloc(n * sizeof(Hit)), h2 = dev.ctx->alloc(n * sizeof(Hit)),
       org = dev.ctx->alloc(n * sizeof(F4));
  cl_kernel k = dev.prog.kernel("spawn_probe");
  tof::cl::set_args(k, "spawn_probe", sb.nodes, sb.prims, sb.positions, sb.tris, sb.quadrics,
                    ro, rd, wb, h1, h2, org, uint32_t(r.size()));
  dev.ctx->launch(k, r.size(), 64, "spawn_probe");
  dev.ctx->finish();
  return {dev.ctx->download<Hit>(h1, r.size()), dev.ctx->download<Hit>(h2, r.size()),
          dev.ctx->download<F4>(org, r.size())};
}

int count_misses(const std::vector<Hit>& h) {
  return int(std::count_if(h.begin(), h.end(), [](const Hit& x) { return x.prim == kNoHit; }));
}

// Icosphere: icosahedron subdivided `levels` times, vertices on the sphere.
// Shared vertices are indexed once, so neighbouring triangles use the very
// same float vertex values (what watertightness is about).
void add_icosphere(Scene& s, glm::dvec3 c, double radius, int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<glm::dvec3> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                               {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                               {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<std::array<int, 3>> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                       {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                       {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                       {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& p : v) p = glm::normalize(p);
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back(glm::normalize(v[a] + v[b]));
      return mid[key] = int(v.size() - 1);
    };
    std::vector<std::array<int, 3>> nf;
    for (auto& tr : f) {
      int a = midpoint(tr[0], tr[1]), b = midpoint(tr[1], tr[2]), cc = midpoint(tr[2], tr[0]);
      nf.push_back({tr[0], a, cc});
      nf.push_back({tr[1], b, a});
      nf.push_back({tr[2], cc, b});
      nf.push_back({a, b, cc});
    }
    f = nf;
  }
  uint32_t base = uint32_t(s.positions.size());
  for (auto& p : v) s.vertex(c + radius * p);
  for (auto& tr : f) s.tri(base + tr[0], base + tr[1], base + tr[2]);
}

// Cube [c - h, c + h]^3, each face an n x n grid of quads (two triangles).
void add_grid_cube(Scene& s, glm::dvec3 c, double h, int n) {
  std::map<std::array<int, 3>, uint32_t> index;  // shared vertices on the lattice
  auto vert = [&](int i, int j, int k) {
    std::array<int, 3> key{i, j, k};
    auto it = index.find(key);
    if (it != index.end()) return it->second;
    glm::dvec3 p = c + h * (glm::dvec3(i, j, k) * (2.0 / n) - 1.0);
    return index[key] = s.vertex(p);
  };
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side <= n; side += n)
      for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) {
          auto at = [&](int u, int v) {
            int q[3];
            q[axis] = side;
            q[(axis + 1) % 3] = u;
            q[(axis + 2) % 3] = v;
            return vert(q[0], q[1], q[2]);
          };
          uint32_t i00 = at(a, b), i10 = at(a + 1, b), i11 = at(a + 1, b + 1), i01 = at(a, b + 1);
          s.tri(i00, i10, i11);
          s.tri(i00, i11, i01);
        }
}

// Rays from `origins` towards every vertex and several points on every edge of
// the mesh (vertices as stored in float, edges interpolated in double).
Rays rays_at_vertices_and_edges(const Scene& s, const std::vector<glm::dvec3>& origins,
                                std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<glm::dvec3> targets;
  auto pos = [&](uint32_t i) {
    return glm::dvec3(s.positions[i].x, s.positions[i].y, s.positions[i].z);
  };
  for (std::size_t i = 0; i < s.positions.size(); ++i) targets.push_back(pos(uint32_t(i)));
  for (const TriIndex& t : s.tris)
    for (int e = 0; e < 3; ++e) {
      glm::dvec3 a = pos(t.v[e]), b = pos(t.v[(e + 1) % 3]);
      targets.push_back(0.5 * (a + b));
      targets.push_back(glm::mix(a, b, u(rng)));
    }
  Rays r;
  for (auto& o : origins)
    for (auto& t : targets) r.add(o, t - o);
  return r;
}

void check_watertight(const Scene& s, glm::dvec3 c, double scale, std::mt19937& rng,
                      const std::string& what) {
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<glm::dvec3> origins = {c};
  for (int i = 0; i < 3; ++i) origins.push_back(c + scale * glm::dvec3(u(rng), u(rng), u(rng)));
  Rays r = rays_at_vertices_and_edges(s, origins, rng);
  std::vector<Hit> h = trace(s, r);
  CAPTURE(what);
  CAPTURE(scale);
  CAPTURE(r.size());
  CHECK(count_misses(h) == 0);
  // The any-hit query agrees: every ray from inside a closed mesh is occluded.
  std::vector<Hit> occ = trace(s, r, 1);
  CHECK(std::count_if(occ.begin(), occ.end(), [](const Hit& x) { return x.prim == 1; }) ==
        long(r.size()));
  // The hit lies at the target (t = 1), to float precision of the scene.
  int far_off = 0;
  for (std::size_t i = 0; i < h.size(); ++i)
    if (h[i].prim != kNoHit && std::fabs(h[i].t - 1.0f) > 1e-3f) {
      if (far_off++ < 5)
        MESSAGE("ray " << i << " o " << r.o[i].x << " " << r.o[i].y << " " << r.o[i].z << " d "
                       << r.d[i].x << " " << r.d[i].y << " " << r.d[i].z << " t " << h[i].t);
    }
  CHECK(far_off == 0);
}

}  // namespace

TEST_CASE("watertight: rays from inside a closed icosphere through its vertices and edges all hit") {
  std::mt19937 rng(1);
  // Scales 1 mm, 1 m, 10 km at the origin, and 1 m translated by 1e4 m.
  struct Case {
    glm::dvec3 c;
    double r;
  };
  for (Case cs : {Case{{0, 0, 0}, 1e-3}, Case{{0.3, -0.2, 0.1}, 1.0}, Case{{0, 0, 0}, 1e4},
                  Case{{1e4, -1e4, 1e4}, 1.0}, Case{{-2e3, 5e3, 1e4}, 1e4}}) {
    Scene s;
    add_icosphere(s, cs.c, cs.r, 3);  // 1280 triangles
    s.build();
    check_watertight(s, cs.c, cs.r, rng, "icosphere");
  }
}

TEST_CASE("watertight: rays from inside a tessellated cube through grid vertices and edges all hit") {
  std::mt19937 rng(2);
  // 1 mm, 1 m, 10 km at the origin; 1 m and 10 km translated by 1e4 m (a 1 mm
  // cube at 1e4 m would be one float ulp wide).
  for (double h : {1e-3, 1.0, 1e4}) {
    for (glm::dvec3 c : {glm::dvec3(0.0), glm::dvec3(1e4, 1e4, -1e4)}) {
      if (h < 1.0 && c.x != 0.0) continue;
      Scene s;
      add_grid_cube(s, c, h, 8);  // 768 triangles
      s.build();
      check_watertight(s, c, h, rng, "grid cube");
    }
  }
}

TEST_CASE("grazing: rays at tiny angles to a plane hit it at the right distance") {
  // Plane z = 0 over [-1, 1]^2. A ray from (-1, y, h) along (2, 0, -h) meets
  // it at x = 1 - ... exactly at t = 1 (x = 1 - 2 + ... ): t = 1 at x = 1.
  // Start at x = -0.9 so the hit (t = 1, x = 0.5) is inside the quad.
  Scene s;
  s.quad({-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0});
  s.build();
  Rays r;
  std::vector<double> expect;
  for (double h : {1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6})
    for (double y : {-0.7, -0.01, 0.0, 0.013, 0.5}) {
      r.add({-0.9, y, h}, {1.4, 0.0, -h});
      r.add({-0.9, y, -h}, {1.4, 0.0, h});  // from below
      expect.push_back(1.0);
      expect.push_back(1.0);
    }
  std::vector<Hit> hits = trace(s, r);
  for (std::size_t i = 0; i < hits.size(); ++i) {
    CAPTURE(i);
    REQUIRE(hits[i].prim != kNoHit);
    CHECK(hits[i].t == doctest::Approx(expect[i]).epsilon(1e-5));
  }
}

TEST_CASE("grazing: axis-aligned rays on flat boxes, along the shared diagonal and through vertices hit") {
  // Zero direction components (inverse direction must stay finite) and flat
  // BVH boxes (the plane z = 0 has no thickness). Not the outer corners: a ray
  // lying exactly in a box face with a zero direction component is treated as
  // moving by +0 into the box or out of it, so on the open rim of a mesh it may
  // miss; inside a mesh the neighbouring box takes it (tested above).
  Scene s;
  s.quad({-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0});
  s.quad({-1, -1, 2}, {1, -1, 2}, {1, 1, 2}, {-1, 1, 2});
  s.build(1);
  Rays r;
  for (double x : {-0.999, -0.5, 0.0, 0.25, 0.75}) {
    r.add({x, x, 1}, {0, 0, -1});  // down the diagonal a-c of the lower quad
    r.add({x, x, 1}, {0, 0, 1});   // up to the upper quad
    r.add({x, -x, 1}, {0, 0, -0.5});
  }
  std::vector<Hit> hits = trace(s, r);
  for (std::size_t i = 0; i < hits.size(); ++i) {
    CAPTURE(i);
    REQUIRE(hits[i].prim != kNoHit);
    double expect = (i % 3 == 2) ? 2.0 : 1.0;
    CHECK(hits[i].t == doctest::Approx(expect).epsilon(1e-6));
  }
}

TEST_CASE("quadrics: sphere, disk and cylinder distances match the closed forms") {
  Scene s;
  // Sphere r = 1.5 at (0, 0, 5): a ray from the origin along +z (direction
  // length 2) enters at z = 3.5, t = 3.5 / 2, leaves at z = 6.5, t = 3.25.
  uint32_t sphere = s.quadric(PRIM_SPHERE, glm::translate(glm::dmat4(1), {0, 0, 5}), 1.5f, -1.5f, 1.5f);
  // Disk at height 0.25 in object space, object shifted to x = 10: a ray from
  // (10.3, 0.4, -2) along (0, 0, 3) reaches z = 0.25 at t = 2.25 / 3 = 0.75.
  uint32_t disk = s.quadric(PRIM_DISK, glm::translate(glm::dmat4(1), {10, 0, 0}), 1.0f, 0.25f, 0.25f);
  // Cylinder r = 0.5, z in [-1, 1], scaled by 2 (world radius 1) at y = -10:
  // a ray from (-4, -10, 0.5) along +x hits x = -1 at t = 3.
  uint32_t cyl = s.quadric(PRIM_CYLINDER,
                           glm::scale(glm::translate(glm::dmat4(1), {0, -10, 0}), {2, 2, 2}), 0.5f,
                           -1.0f, 1.0f);
  s.build();
  Rays r;
  r.add({0, 0, 0}, {0, 0, 2});
  r.add({0, 0, 0}, {0, 0, 2}, 1.8);  // tmin past the entry: the exit, t = 3.25
  r.add({0, 0, 5}, {1, 0, 0});       // from the centre: t = r = 1.5
  r.add({0.6, 0, 0}, {0, 0, 1});     // chord at x = 0.6: z = 5 - sqrt(2.25 - 0.36)
  r.add({10.3, 0.4, -2}, {0, 0, 3});
  r.add({-4, -10, 0.5}, {1, 0, 0});
  r.add({0, -10, 0.5}, {0, 1, 0});   // from the axis: t = 1
  std::vector<Hit> h = trace(s, r);
  const double expect[] = {1.75, 3.25, 1.5, 5.0 - std::sqrt(2.25 - 0.36), 0.75, 3.0, 1.0};
  const uint32_t prim[] = {sphere, sphere, sphere, sphere, disk, cyl, cyl};
  for (int i = 0; i < 7; ++i) {
    CAPTURE(i);
    REQUIRE(h[i].prim == prim[i]);
    CHECK(h[i].t == doctest::Approx(expect[i]).epsilon(1e-6));
  }
  // Parametric coordinates: the disk hit at radius 0.5 (v = 1 - 0.5) and
  // phi = atan2(0.4, 0.3); the cylinder hit at object z = 0.25 of [-1, 1].
  CHECK(h[4].u == doctest::Approx(std::atan2(0.4, 0.3)).epsilon(1e-6));
  CHECK(h[4].v == doctest::Approx(0.5).epsilon(1e-6));
  CHECK(h[5].v == doctest::Approx(0.625).epsilon(1e-6));
  CHECK(h[5].u == doctest::Approx(kPi).epsilon(1e-6));
}

TEST_CASE("quadrics: partial spheres clip by phimax and zmin/zmax, partial disks and cylinders too") {
  Scene s;
  // Unit sphere at the origin, phi in [0, 90 deg]. A ray along +x at y = 0.5
  // enters at phi ~ 150 deg (clipped) and leaves at phi = 30 deg:
  // t = 5 + sqrt(0.75).
  s.quadric(PRIM_SPHERE, glm::dmat4(1), 1.0f, -1.0f, 1.0f, 90.0f);
  // Unit sphere at x = 10 with z >= 0: a ray up the z axis offset by (0.3, 0.2)
  // enters below zmin and hits the inside of the cap at z = sqrt(1 - 0.13).
  s.quadric(PRIM_SPHERE, glm::translate(glm::dmat4(1), {10, 0, 0}), 1.0f, 0.0f, 1.0f);
  // Disk at x = 20 with a hole of radius 0.5 and phimax 180 deg.
  s.quadric(PRIM_DISK, glm::translate(glm::dmat4(1), {20, 0, 0}), 1.0f, 0.0f, 0.0f, 180.0f, 0.5f);
  // Cylinder at x = 30, z in [0, 1]: a ray along its axis never meets the wall.
  s.quadric(PRIM_CYLINDER, glm::translate(glm::dmat4(1), {30, 0, 0}), 1.0f, 0.0f, 1.0f, 270.0f);
  s.build();
  Rays r;
  r.add({-5, 0.5, 0}, {1, 0, 0});            // 0: hit t = 5 + sqrt(0.75)
  r.add({-5, -0.5, -0.3}, {1, 0, 0});        // 1: crossings at phi > 90, z < 0 at x = 10: miss
  r.add({10.3, 0.2, -5}, {0, 0, 1});         // 2: hit t = 5 + sqrt(0.87)
  r.add({10, 0.2, -0.5}, {1, 0, 0});         // 3: z = -0.5 < zmin: miss... then exits to
  r.add({20.2, 0.1, -1}, {0, 0, 1});         // 4: through the hole: miss
  r.add({20.7, 0.1, -1}, {0, 0, 1});         // 5: ring, phi small: hit t = 1
  r.add({20.7, -0.1, -1}, {0, 0, 1});        // 6: phi ~ 352 deg > 180: miss
  r.add({30, 0, -1}, {0, 0, 1});             // 7: along the axis: miss
  r.add({25, -0.5, 0.5}, {1, 0, 0});         // 8: enters at phi ~ 210 (ok, < 270): t = 5 - sqrt(.75)
  r.add({30, 0, 0.5}, {std::cos(265 * kPi / 180), std::sin(265 * kPi / 180), 0});  // 9: phi = 265: t = 1
  r.add({30, 0, 0.5}, {0.7071, -0.7071, 0}); // 10: phi = 315 > 270: miss
  std::vector<Hit> h = trace(s, r);
  auto hit = [&](int i, double t) {
    CAPTURE(i);
    REQUIRE(h[i].prim != kNoHit);
    CHECK(h[i].t == doctest::Approx(t).epsilon(1e-6));
  };
  auto miss = [&](int i) {
    CAPTURE(i);
    CHECK(h[i].prim == kNoHit);
  };
  hit(0, 5 + std::sqrt(0.75));
  miss(1);
  hit(2, 5 + std::sqrt(0.87));
  miss(3);
  miss(4);
  hit(5, 1.0);
  miss(6);
  miss(7);
  hit(8, 5 - std::sqrt(0.75));
  hit(9, 1.0);
  miss(10);
}

TEST_CASE("bvh on the device: closest hits and occlusion agree with double-precision brute force") {
  // Random triangles and spheres in [-1, 1]^3; reference: Möller-Trumbore and
  // the analytic sphere in double.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1), sz(0.02, 0.15);
  Scene s;
  std::vector<std::array<glm::dvec3, 3>> ref_tris;
  struct RefSphere {
    glm::dvec3 c;
    double r;
  };
  std::vector<RefSphere> ref_spheres;
  for (int i = 0; i < 2000; ++i) {
    glm::dvec3 c(u(rng), u(rng), u(rng));
    std::array<glm::dvec3, 3> t;
    for (auto& p : t) {
      p = c + sz(rng) * glm::dvec3(u(rng), u(rng), u(rng));
      F4 q = f4(p, 1);
      p = glm::dvec3(q.x, q.y, q.z);  // what the device sees
    }
    uint32_t a = s.vertex(t[0]), b = s.vertex(t[1]), cc = s.vertex(t[2]);
    s.tri(a, b, cc);
    ref_tris.push_back(t);
  }
  for (int i = 0; i < 200; ++i) {
    glm::dvec3 c(float(u(rng)), float(u(rng)), float(u(rng)));
    double r = float(0.5 * sz(rng));
    s.quadric(PRIM_SPHERE, glm::translate(glm::dmat4(1), c), float(r), -float(r), float(r));
    ref_spheres.push_back({c, r});
  }
  s.build();
  Rays rays;
  for (int i = 0; i < 20000; ++i) {
    glm::dvec3 o(1.5 * u(rng), 1.5 * u(rng), 1.5 * u(rng)), d(u(rng), u(rng), u(rng));
    rays.add(glm::dvec3(f4(o).x, f4(o).y, f4(o).z), glm::dvec3(f4(d).x, f4(d).y, f4(d).z), 0.0,
             i % 2 ? INFINITY : 0.8);
  }
  std::vector<Hit> h = trace(s, rays), occ = trace(s, rays, 1);
  int bad = 0, bad_occ = 0, hits = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    glm::dvec3 o(rays.o[i].x, rays.o[i].y, rays.o[i].z), d(rays.d[i].x, rays.d[i].y, rays.d[i].z);
    double tmax = rays.d[i].w, best = tmax;
    for (auto& t : ref_tris) {
      glm::dvec3 e1 = t[1] - t[0], e2 = t[2] - t[0], pv = glm::cross(d, e2);
      double det = glm::dot(e1, pv);
      if (det == 0) continue;
      glm::dvec3 tv = o - t[0];
      double bu = glm::dot(tv, pv) / det;
      glm::dvec3 qv = glm::cross(tv, e1);
      double bv = glm::dot(d, qv) / det, tt = glm::dot(e2, qv) / det;
      if (bu >= 0 && bv >= 0 && bu + bv <= 1 && tt > 0 && tt < best) best = tt;
    }
    for (auto& sp : ref_spheres) {
      glm::dvec3 oc = o - sp.c;
      double a = glm::dot(d, d), hb = glm::dot(oc, d), c = glm::dot(oc, oc) - sp.r * sp.r;
      double disc = hb * hb - a * c;
      if (disc < 0) continue;
      for (double tt : {(-hb - std::sqrt(disc)) / a, (-hb + std::sqrt(disc)) / a})
        if (tt > 0 && tt < best) {
          best = tt;
          break;
        }
    }
    bool ref_hit = best < tmax;
    hits += ref_hit;
    bool dev_hit = h[i].prim != kNoHit;
    // Near-ties (grazing an edge, two surfaces at the same distance) may go
    // either way in float; anything else must agree.
    if (ref_hit != dev_hit) {
      if (!(dev_hit && std::fabs(h[i].t - tmax) < 1e-4) && !(ref_hit && std::fabs(best - tmax) < 1e-4))
        ++bad;
    } else if (ref_hit && std::fabs(h[i].t - best) > 1e-4 * std::max(1.0, best)) {
      ++bad;
    }
    if ((occ[i].prim == 1) != dev_hit) ++bad_occ;
  }
  MESSAGE(hits << " of " << rays.size() << " rays hit");
  CHECK(hits > 3000);
  CHECK(bad <= 2);  // allowance for edge-grazing rays resolved differently in float
  CHECK(bad_occ == 0);
}

TEST_CASE("spawn: rays offset from a plane never re-hit it at scales 1e-6..1e7, a plane 1e-4 x scale away is still hit") {
  // Main plane P0 through a point c ~ scale from the origin with a random
  // orientation; a parallel plane P+ at distance 1e-4 * scale on its front side.
  // Rays from behind P0 hit it; from the hit point (barycentric), rays are
  // spawned in random directions: to the front they must hit P+ (not P0), to
  // the back nothing (P0 is the only surface there).
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1), u01(0, 1);
  for (double scale : {1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7}) {
    for (int orient = 0; orient < 6; ++orient) {
      glm::dvec3 n = orient == 0 ? glm::dvec3(0, 0, 1)
                                 : glm::normalize(glm::dvec3(u(rng), u(rng), u(rng)));
      glm::dvec3 t1 = glm::normalize(glm::cross(n, std::fabs(n.x) < 0.9 ? glm::dvec3(1, 0, 0)
                                                                          : glm::dvec3(0, 1, 0)));
      glm::dvec3 t2 = glm::cross(n, t1);
      // Cases 4 and 5: the plane through the origin (hit points much closer
      // to the origin than the vertices: the error bound comes from the
      // vertices, not from the point).
      glm::dvec3 c = orient >= 4 ? glm::dvec3(0.0) : scale * glm::dvec3(u(rng), u(rng), u(rng));
      double half = 2.0 * scale, delta = 1e-4 * scale;
      Scene s;
      auto plane = [&](glm::dvec3 at, uint32_t surface) {
        s.quad(at - half * t1 - half * t2, at + half * t1 - half * t2, at + half * t1 + half * t2,
               at - half * t1 + half * t2, surface);
      };
      plane(c, 0);
      plane(c + delta * n, 1);
      s.build();
      Rays r;
      std::vector<F4> w;
      std::vector<bool> front;
      for (int i = 0; i < 4000; ++i) {
        // Hit points well inside P0 (so spawned rays cannot leave past its rim
        // before reaching P+), reached from the back side.
        glm::dvec3 p = c + half * 0.5 * (u(rng) * t1 + u(rng) * t2);
        glm::dvec3 o = p - scale * n + 0.5 * scale * (u(rng) * t1 + u(rng) * t2);
        r.add(o, p - o);
        // Spawn direction: random, at least ~0.06 deg away from the plane.
        glm::dvec3 d;
        do d = glm::dvec3(u(rng), u(rng), u(rng));
        while (glm::length(d) > 1 || std::fabs(glm::dot(glm::normalize(d), n)) < 1e-3);
        w.push_back(f4(d));
        front.push_back(glm::dot(d, n) > 0);
      }
      Spawned sp = spawn(s, r, w);
      int first_wrong = 0, rehit = 0, missed_front = 0, hit_back = 0;
      for (std::size_t i = 0; i < r.size(); ++i) {
        if (s.surface_of(sp.first[i].prim) != 0) {
          first_wrong++;
          continue;
        }
        uint32_t s2 = s.surface_of(sp.second[i].prim);
        if (s2 == 0) rehit++;
        if (front[i] && s2 != 1) missed_front++;
        if (!front[i] && s2 != kNoHit) hit_back++;
      }
      CAPTURE(scale);
      CAPTURE(orient);
      CHECK(first_wrong == 0);
      CHECK(rehit == 0);
      CHECK(missed_front == 0);
      CHECK(hit_back == 0);
    }
  }
}

TEST_CASE("spawn: rays offset from spheres and disks do not re-hit them") {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-1, 1);
  for (double scale : {1e-6, 1e-3, 1.0, 1e3, 1e7}) {
    Scene s;
    glm::dvec3 c = scale * glm::dvec3(0.3, -0.2, 0.5);
    s.quadric(PRIM_SPHERE, glm::scale(glm::translate(glm::dmat4(1), c), glm::dvec3(scale)), 1.0f,
              -1.0f, 1.0f);
    s.quadric(PRIM_DISK, glm::scale(glm::translate(glm::dmat4(1), c + glm::dvec3(0, 0, -3 * scale)),
                                    glm::dvec3(scale)),
              2.0f, 0.0f, 0.0f, 360.0f, 0.0f, 1);
    s.build();
    Rays r;
    std::vector<F4> w;
    for (int i = 0; i < 4000; ++i) {
      glm::dvec3 o = c + scale * glm::dvec3(3 * u(rng), 3 * u(rng), i % 2 ? 4.0 : -5.0);
      glm::dvec3 target = c + scale * glm::dvec3(0.9 * u(rng), 0.9 * u(rng), i % 2 ? 0.0 : -3.0);
      r.add(o, target - o);
      w.push_back(f4(glm::dvec3(u(rng), u(rng), u(rng))));
    }
    Spawned sp = spawn(s, r, w);
    int rehit_same = 0, hits = 0;
    for (std::size_t i = 0; i < r.size(); ++i) {
      if (sp.first[i].prim == kNoHit) continue;
      hits++;
      // A convex sphere spawned outward, or spawned inward and hitting the far
      // side: re-hitting at t close to 0 is the failure.
      if (sp.second[i].prim == sp.first[i].prim && sp.second[i].t < 1e-3f * float(scale) / 1.0f)
        rehit_same++;
    }
    CAPTURE(scale);
    CHECK(hits > 3000);
    CHECK(rehit_same == 0);
  }
}

// pk_bits/pk_any/pk_all take each lane's sign bit by one instruction where
// the target has it (common/bvh.cl): on every mask of a few kinds they equal
// the portable OR of lane bits and OpenCL's any() and all().
TEST_CASE("packets: the packet mask helpers equal the portable lane bits, any() and all()") {
  Device& dev = device();
  std::mt19937 rng(5);
  std::vector<int> masks;
  std::vector<std::uint32_t> expect;
  auto add = [&](std::uint32_t bits) {
    for (int l = 0; l < BVH_PACKET; ++l) masks.push_back((bits >> l) & 1u ? -1 : 0);
    expect.push_back(bits);
  };
  const std::uint32_t full = (1u << BVH_PACKET) - 1u;
  add(0u);
  add(full);
  for (int l = 0; l < BVH_PACKET; ++l) {
    add(1u << l);
    add(full & ~(1u << l));
  }
  for (int i = 0; i < 1000; ++i) add(rng() & full);
  const cl_uint count = cl_uint(expect.size());
  auto bm = dev.ctx->upload(masks);
  auto bo = dev.ctx->alloc(4 * count * 4), bo2 = dev.ctx->alloc(2 * count * 4);
  cl_kernel k = dev.prog.kernel("lane_mask_probe");
  tof::cl::set_args(k, "lane_mask_probe", bm, bo, bo2, count);
  dev.ctx->launch(k, count, 0, "lane_mask_probe");
  dev.ctx->finish();
  auto out = dev.ctx->download<std::uint32_t>(bo, 4 * count);
  auto out2 = dev.ctx->download<std::uint32_t>(bo2, 2 * count);
  int wrong = 0;
  for (cl_uint i = 0; i < count; ++i) {
    const std::uint32_t e = expect[i];
    wrong += out[4 * i] != e;
    wrong += out[4 * i + 1] != e;
    wrong += out[4 * i + 2] != (e != 0u ? 1u : 0u);
    wrong += out[4 * i + 3] != (e == full ? 1u : 0u);
    wrong += out2[2 * i] != out[4 * i + 2];
    wrong += out2[2 * i + 1] != out[4 * i + 3];
  }
  CHECK(count > 1000);
  CHECK(wrong == 0);
}

TEST_CASE("packets: packet traversal gives every ray bit for bit the single-ray hit and occlusion") {
  // Triangles with shared edges and vertices (icosphere, tessellated cube:
  // exact ties in t between neighbours), random triangles and spheres, a
  // disk and a cylinder; rays through vertices and edges, grazing rays along
  // faces, random rays, in coherent runs of 16 (as camera rays come) and
  // scattered ones; tmax finite and infinite.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  Scene s;
  add_icosphere(s, {0.1, 0.0, -0.1}, 0.7, 3);
  add_grid_cube(s, {0, 0, 0}, 1.5, 6);
  for (int i = 0; i < 300; ++i) {
    glm::dvec3 c(u(rng), u(rng), u(rng));
    uint32_t a = s.vertex(c + 0.1 * glm::dvec3(u(rng), u(rng), u(rng)));
    uint32_t b = s.vertex(c + 0.1 * glm::dvec3(u(rng), u(rng), u(rng)));
    uint32_t d = s.vertex(c + 0.1 * glm::dvec3(u(rng), u(rng), u(rng)));
    s.tri(a, b, d);
  }
  for (int i = 0; i < 40; ++i) {
    glm::dvec3 c(u(rng), u(rng), u(rng));
    s.quadric(PRIM_SPHERE, glm::translate(glm::dmat4(1), c), 0.05f, -0.05f, 0.05f);
  }
  s.quadric(PRIM_DISK, glm::translate(glm::dmat4(1), glm::dvec3(0.2, 0.3, 0.4)), 0.3f, 0.0f, 0.0f,
            360.0f, 0.1f);
  s.quadric(PRIM_CYLINDER, glm::translate(glm::dmat4(1), glm::dvec3(-0.3, 0.2, 0.0)), 0.2f, -0.3f,
            0.3f, 270.0f);
  s.build();
  Rays rays;
  // Through the vertices and edge midpoints of the triangles, from inside
  // and outside, in runs of 16 along each triangle.
  for (std::size_t t = 0; t < s.tris.size() && rays.size() < 6000; t += 3) {
    glm::dvec3 p[3];
    for (int k = 0; k < 3; ++k) {
      const F4& q = s.positions[s.tris[t].v[k]];
      p[k] = glm::dvec3(q.x, q.y, q.z);
    }
    glm::dvec3 o = (t / 3) % 2 ? glm::dvec3(0.05, -0.02, 0.01) : glm::dvec3(3.0, 2.5, -2.0);
    for (int k = 0; k < 16; ++k) {
      glm::dvec3 target = k < 3 ? p[k] : k < 6 ? 0.5 * (p[k - 3] + p[(k - 2) % 3])
                                           : p[0] + (p[1] - p[0]) * (k / 16.0) + (p[2] - p[0]) * (0.05 * (k % 4));
      rays.add(o, target - o, 0.0, k % 5 == 0 ? 0.9 : INFINITY);
    }
  }
  // Grazing: along the cube's faces (z = +-1.5 and x = +-1.5 planes) and the
  // grid lines on them.
  for (int i = 0; i < 64; ++i) {
    double y = -1.5 + 3.0 * i / 63.0;
    rays.add({-3.0, y, 1.5}, {1.0, 1e-7 * (i % 3), 0.0});
    rays.add({-3.0, 0.5, y}, {1.0, 0.0, 0.0});
    rays.add({1.5, -3.0, y}, {0.0, 1.0, 1e-6 * (i % 2)});
    rays.add({y, -3.0, 0.5}, {0.0, 1.0, 0.0});
  }
  // Random rays: coherent bundles and scattered ones.
  for (int b = 0; b < 200; ++b) {
    glm::dvec3 o(2.5 * u(rng), 2.5 * u(rng), 2.5 * u(rng)), d(u(rng), u(rng), u(rng));
    for (int k = 0; k < 16; ++k) {
      glm::dvec3 dk = b % 2 ? d + 0.02 * glm::dvec3(u(rng), u(rng), u(rng)) : glm::dvec3(u(rng), u(rng), u(rng));
      rays.add(o, dk, 0.0, k % 3 == 0 ? 1.0 : INFINITY);
    }
  }
  rays.add({0, 0, 0}, {1, 0, 0});  // a partial last packet
  for (auto& o : rays.o) o = F4{float(o.x), float(o.y), float(o.z), o.w};
  const std::size_t n = rays.size();
  std::vector<Hit> single = trace(s, rays), packet = trace_packet(s, rays);
  std::vector<Hit> occ = trace(s, rays, 1), occ_packet = trace_packet(s, rays, 1);
  int mismatch = 0, occ_mismatch = 0, hits = 0;
  for (std::size_t i = 0; i < n; ++i) {
    hits += single[i].prim != kNoHit;
    if (std::memcmp(&single[i], &packet[i], sizeof(Hit)) != 0) ++mismatch;
    if (occ[i].prim != occ_packet[i].prim) ++occ_mismatch;
  }
  MESSAGE(hits << " of " << n << " rays hit");
  CHECK(hits > int(n / 2));
  CHECK(mismatch == 0);
  CHECK(occ_mismatch == 0);
}
