// Ray throughput of the OpenCL traversal (kernels/common/bvh.cl through
// kernels/tests/intersect_probe.cl) against Embree 3 on exactly the same rays,
// in the same run: primary, diffuse-bounce and shadow rays on the corner room,
// a Cornell box and a procedurally displaced sphere of ~528k triangles.
//
//   rays_bench [--rays N] [--runs COUNT] [--scene corner|cornell|sphere|all]
//              [--max-leaf L] [--leaf-block B] [--traversal-cost C]
//              [--local WG] [--threads T] [--packet K] [--define NAME]
//
// Prints one table row per scene and ray kind: Mrays/s for the OpenCL kernel
// with packet traversal (intersect_probe_packet, K = 8 or 16 rays per
// work-item, default 16) and with single-ray traversal (intersect_probe), for
// Embree's rtcIntersect1/rtcOccluded1 loop and for rtcIntersect1M /
// rtcOccluded1M streams (T host threads), the ratios of both OpenCL columns
// to the better Embree variant, the number of rays on which packet and
// single-ray results differ in any bit (hit prim, t, u, v; must be 0), and
// the number on which the single-ray kernel and Embree disagree about
// hit/miss or distance.
// Each rate is the best (or with --stat median, the median) of R interleaved
// runs. Not a test: numbers depend on the machine.
#include <embree3/rtcore.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "cl/runtime.h"
#include "flatten/bvh.h"

namespace {

struct V3 {
  float x, y, z;
};
V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 operator*(float s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
float dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
V3 normalize(V3 a) { return (1.0f / std::sqrt(dot(a, a))) * a; }

struct F4 {
  float x, y, z, w;
};

struct Mesh {
  std::vector<V3> v;
  std::vector<std::array<uint32_t, 3>> t;
  void quad(V3 a, V3 b, V3 c, V3 d) {
    uint32_t i = uint32_t(v.size());
    v.insert(v.end(), {a, b, c, d});
    t.push_back({i, i + 1, i + 2});
    t.push_back({i, i + 2, i + 3});
  }
};

struct Camera {
  V3 eye, at, up;
  float fov_deg;
};

struct BenchScene {
  std::string name;
  Mesh mesh;
  Camera cam;
  V3 light;
};

// (a) The corner: room_geometry.pbrt of the reference scene, verbatim.
BenchScene corner_scene() {
  BenchScene s;
  s.name = "corner (6 tris)";
  s.mesh.v = {{6, 2e-6f, 0},       {6, 6, 0},       {-2e-6f, 6, 0},       {2e-6f, -2e-6f, 0},
              {0, 2e-6f, 6},       {0, -2e-6f, 2e-6f}, {0, 6, -2e-6f},    {0, 6, 6},
              {6, 6e-6f, 6},       {6, 2e-6f, 2e-6f}, {2e-6f, -2e-6f, 2e-6f}, {2e-6f, 2e-6f, 6}};
  s.mesh.t = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}, {8, 9, 10}, {8, 10, 11}};
  s.cam = {{2, 2, 2}, {0, 0.5f, 1}, {0, 0, 1}, 60};
  s.light = {2, 2, 2};
  return s;
}

// (b) The Cornell box (the classic measured data, mm -> m): 5 walls, the
// light quad, two blocks: 32 triangles.
BenchScene cornell_scene() {
  BenchScene s;
  s.name = "Cornell box (32 tris)";
  auto q = [&](std::array<float, 12> p) {
    const float k = 1e-3f;
    s.mesh.quad({k * p[0], k * p[1], k * p[2]}, {k * p[3], k * p[4], k * p[5]},
                {k * p[6], k * p[7], k * p[8]}, {k * p[9], k * p[10], k * p[11]});
  };
  q({552.8f, 0, 0, 0, 0, 0, 0, 0, 559.2f, 549.6f, 0, 559.2f});
  q({556, 548.8f, 0, 556, 548.8f, 559.2f, 0, 548.8f, 559.2f, 0, 548.8f, 0});
  q({549.6f, 0, 559.2f, 0, 0, 559.2f, 0, 548.8f, 559.2f, 556, 548.8f, 559.2f});
  q({0, 0, 559.2f, 0, 0, 0, 0, 548.8f, 0, 0, 548.8f, 559.2f});
  q({552.8f, 0, 0, 549.6f, 0, 559.2f, 556, 548.8f, 559.2f, 556, 548.8f, 0});
  q({343, 548.7f, 227, 343, 548.7f, 332, 213, 548.7f, 332, 213, 548.7f, 227});
  q({130, 165, 65, 82, 165, 225, 240, 165, 272, 290, 165, 114});
  q({290, 0, 114, 290, 165, 114, 240, 165, 272, 240, 0, 272});
  q({130, 0, 65, 130, 165, 65, 290, 165, 114, 290, 0, 114});
  q({82, 0, 225, 82, 165, 225, 130, 165, 65, 130, 0, 65});
  q({240, 0, 272, 240, 165, 272, 82, 165, 225, 82, 0, 225});
  q({423, 330, 247, 265, 330, 296, 314, 330, 456, 472, 330, 406});
  q({423, 0, 247, 423, 330, 247, 472, 330, 406, 472, 0, 406});
  q({472, 0, 406, 472, 330, 406, 314, 330, 456, 314, 0, 456});
  q({314, 0, 456, 314, 330, 456, 265, 330, 296, 265, 0, 296});
  q({265, 0, 296, 265, 330, 296, 423, 330, 247, 423, 0, 247});
  s.cam = {{0.278f, 0.273f, -0.8f}, {0.278f, 0.273f, 0}, {0, 1, 0}, 39.3f};
  s.light = {0.278f, 0.5f, 0.2795f};
  return s;
}

// (c) A unit sphere on a latitude/longitude grid (400 x 660 quads, 528k
// triangles) displaced radially by a sum of sines, inside a large box so that
// bounce and shadow rays keep hitting geometry.
BenchScene sphere_scene() {
  BenchScene s;
  const int stacks = 400, slices = 660;
  const float pi = 3.14159265f;
  for (int i = 0; i <= stacks; ++i) {
    float th = pi * float(i) / stacks;
    for (int j = 0; j < slices; ++j) {
      float ph = 2 * pi * float(j) / slices;
      float r = 1.0f + 0.04f * std::sin(7 * th) * std::cos(9 * ph) +
                0.015f * std::sin(31 * th + 2) * std::sin(37 * ph) +
                0.005f * std::sin(97 * th) * std::cos(113 * ph + 1);
      s.mesh.v.push_back({r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph),
                          r * std::cos(th)});
    }
  }
  for (int i = 0; i < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      uint32_t a = i * slices + j, b = i * slices + (j + 1) % slices;
      uint32_t c = (i + 1) * slices + (j + 1) % slices, d = (i + 1) * slices + j;
      if (i != 0) s.mesh.t.push_back({a, b, c});
      if (i != stacks - 1) s.mesh.t.push_back({a, c, d});
    }
  // Enclosing box [-4, 4]^3 (12 triangles).
  const float h = 4;
  s.mesh.quad({-h, -h, -h}, {h, -h, -h}, {h, h, -h}, {-h, h, -h});
  s.mesh.quad({-h, -h, h}, {-h, h, h}, {h, h, h}, {h, -h, h});
  s.mesh.quad({-h, -h, -h}, {-h, h, -h}, {-h, h, h}, {-h, -h, h});
  s.mesh.quad({h, -h, -h}, {h, -h, h}, {h, h, h}, {h, h, -h});
  s.mesh.quad({-h, -h, -h}, {-h, -h, h}, {h, -h, h}, {h, -h, -h});
  s.mesh.quad({-h, h, -h}, {h, h, -h}, {h, h, h}, {-h, h, h});
  s.name = "displaced sphere (" + std::to_string(s.mesh.t.size() / 1000) + "k tris)";
  s.cam = {{0, -3.2f, 0.8f}, {0, 0, 0}, {0, 0, 1}, 45};
  s.light = {1.5f, -2.5f, 2.5f};
  return s;
}

// Host copy of kernels/common/ray_offset.cl (same constants).
V3 offset_origin(V3 p, V3 n, V3 w) {
  n = normalize(n);
  if (dot(n, w) < 0) n = -1.0f * n;
  float pc[3] = {p.x, p.y, p.z}, nc[3] = {n.x, n.y, n.z}, out[3];
  float m = std::max({std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
  for (int a = 0; a < 3; ++a) {
    int32_t bits;
    std::memcpy(&bits, &pc[a], 4);
    int32_t of = int32_t(256.0f * nc[a]);
    bits += pc[a] < 0 ? -of : of;
    float pi;
    std::memcpy(&pi, &bits, 4);
    out[a] = std::fabs(pc[a]) < std::max(1.0f / 1024, m / 16)
                 ? pc[a] + std::max(1.0f / 4194304, m / 65536) * nc[a]
                 : pi;
  }
  return {out[0], out[1], out[2]};
}

struct RaySet {
  std::vector<F4> o, d;  // (origin, tmin), (direction, tmax)
};

// Embree scene over the same triangles.
struct EmbreeScene {
  RTCDevice dev = nullptr;
  RTCScene scene = nullptr;
  EmbreeScene(const Mesh& m, int threads) {
    std::string cfg = "threads=" + std::to_string(threads);
    dev = rtcNewDevice(cfg.c_str());
    scene = rtcNewScene(dev);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    float* vb = (float*)rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                3 * sizeof(float), m.v.size());
    std::memcpy(vb, m.v.data(), m.v.size() * sizeof(V3));
    uint32_t* ib = (uint32_t*)rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                      3 * sizeof(uint32_t), m.t.size());
    std::memcpy(ib, m.t.data(), m.t.size() * 3 * sizeof(uint32_t));
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
  }
  ~EmbreeScene() {
    rtcReleaseScene(scene);
    rtcReleaseDevice(dev);
  }
};

RTCRayHit make_rayhit(const F4& o, const F4& d) {
  RTCRayHit rh;
  rh.ray.org_x = o.x;
  rh.ray.org_y = o.y;
  rh.ray.org_z = o.z;
  rh.ray.tnear = o.w;
  rh.ray.dir_x = d.x;
  rh.ray.dir_y = d.y;
  rh.ray.dir_z = d.z;
  rh.ray.tfar = d.w;
  rh.ray.time = 0;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

// Runs body(begin, end) over [0, n) on `threads` threads.
void parallel(std::size_t n, int threads, const std::function<void(std::size_t, std::size_t)>& body) {
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([=, &body] { body(n * t / threads, n * (t + 1) / threads); });
  for (auto& th : pool) th.join();
}

// Embree closest hits (tfar per ray, INFINITY/miss -> -1) or occlusion flags.
void embree_trace(const EmbreeScene& es, const RaySet& r, bool shadow, bool stream, bool coherent,
                  int threads, std::vector<float>& result) {
  result.assign(r.o.size(), -1.0f);
  parallel(r.o.size(), threads, [&](std::size_t b, std::size_t e) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    if (coherent) ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    constexpr std::size_t kChunk = 256;
    std::vector<RTCRayHit> rh(kChunk);
    std::vector<RTCRay> ray(kChunk);
    for (std::size_t i = b; i < e; i += kChunk) {
      std::size_t n = std::min(kChunk, e - i);
      if (!shadow) {
        for (std::size_t k = 0; k < n; ++k) rh[k] = make_rayhit(r.o[i + k], r.d[i + k]);
        if (stream)
          rtcIntersect1M(es.scene, &ctx, rh.data(), unsigned(n), sizeof(RTCRayHit));
        else
          for (std::size_t k = 0; k < n; ++k) rtcIntersect1(es.scene, &ctx, &rh[k]);
        for (std::size_t k = 0; k < n; ++k)
          result[i + k] = rh[k].hit.geomID != RTC_INVALID_GEOMETRY_ID ? rh[k].ray.tfar : -1.0f;
      } else {
        for (std::size_t k = 0; k < n; ++k) ray[k] = make_rayhit(r.o[i + k], r.d[i + k]).ray;
        if (stream)
          rtcOccluded1M(es.scene, &ctx, ray.data(), unsigned(n), sizeof(RTCRay));
        else
          for (std::size_t k = 0; k < n; ++k) rtcOccluded1(es.scene, &ctx, &ray[k]);
        for (std::size_t k = 0; k < n; ++k) result[i + k] = ray[k].tfar < 0 ? 1.0f : 0.0f;
      }
    }
  });
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Fastest of the runs: on a shared machine, other processes only ever add
// time, so the minimum is the least disturbed estimate (--stat median for the
// median instead).
bool g_use_median = false;
double pick(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return g_use_median ? v[v.size() / 2] : v.front();
}

struct Options {
  std::size_t rays = 1u << 21;
  int runs = 5, max_leaf = 4, leaf_block = 1, local = 64, threads = 2;  // the renderer's BVH options
  int packet = 16;
  float traversal_cost = 1.0f;
  std::string scene = "all";
  std::vector<std::string> defines;  // extra -D for the kernel (variants)
};

// Camera rays, `spp` per pixel on a square image, scanline order.
RaySet primary_rays(const Camera& c, std::size_t count) {
  int res = int(std::ceil(std::sqrt(double(count))));
  V3 f = normalize(c.at - c.eye), r = normalize(cross(f, c.up)), u = cross(r, f);
  float tan_half = std::tan(0.5f * c.fov_deg * 3.14159265f / 180.0f);
  RaySet rs;
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> jit(0, 1);
  for (std::size_t i = 0; i < count; ++i) {
    int px = int(i % res), py = int(i / res);
    float sx = (2 * (px + jit(rng)) / res - 1) * tan_half;
    float sy = (1 - 2 * (py + jit(rng)) / res) * tan_half;
    V3 d = normalize(f + sx * r + sy * u);
    rs.o.push_back({c.eye.x, c.eye.y, c.eye.z, 0});
    rs.d.push_back({d.x, d.y, d.z, INFINITY});
  }
  return rs;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  for (int i = 1; i + 1 < argc; i += 2) {
    std::string a = argv[i], v = argv[i + 1];
    if (a == "--rays") opt.rays = std::stoul(v);
    else if (a == "--runs") opt.runs = std::stoi(v);
    else if (a == "--scene") opt.scene = v;
    else if (a == "--max-leaf") opt.max_leaf = std::stoi(v);
    else if (a == "--leaf-block") opt.leaf_block = std::stoi(v);
    else if (a == "--traversal-cost") opt.traversal_cost = std::stof(v);
    else if (a == "--local") opt.local = std::stoi(v);
    else if (a == "--threads") opt.threads = std::stoi(v);
    else if (a == "--define") opt.defines.push_back("-D" + v);
    else if (a == "--stat") g_use_median = (v == "median");
    else if (a == "--packet") opt.packet = std::stoi(v);
    else {
      std::fprintf(stderr, "unknown option %s\n", a.c_str());
      return 2;
    }
  }

  auto dev = tof::cl::select_device("cpu");
  tof::cl::Context ctx(dev);
  std::vector<std::string> build_opts = {"-DTOF_HAS_TRIANGLES",
                                         "-DBVH_PACKET=" + std::to_string(opt.packet)};
  build_opts.insert(build_opts.end(), opt.defines.begin(), opt.defines.end());
  auto prog = ctx.build("tests/intersect_probe.cl", build_opts);
  cl_kernel kernel = prog.kernel("intersect_probe");
  cl_kernel kernel_pk = prog.kernel("intersect_probe_packet");
  std::printf("device: %s (%s)\nrays per kind: %zu, %s of %d interleaved runs, %d host threads for Embree\n\n",
              dev.device_name.c_str(), dev.platform_name.c_str(), opt.rays,
              g_use_median ? "median" : "best", opt.runs, opt.threads);
  std::printf("| scene | rays | packet %d | single | Embree 1 | Embree 1M | packet ratio | single ratio | packet != single | disagree |\n", opt.packet);
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");

  std::vector<BenchScene> scenes;
  if (opt.scene == "all" || opt.scene == "corner") scenes.push_back(corner_scene());
  if (opt.scene == "all" || opt.scene == "cornell") scenes.push_back(cornell_scene());
  if (opt.scene == "all" || opt.scene == "sphere") scenes.push_back(sphere_scene());

  for (const BenchScene& s : scenes) {
    // Flatten exactly as the renderer does: float4 positions, TriIndex, BVH.
    std::vector<F4> pos;
    for (V3 p : s.mesh.v) pos.push_back({p.x, p.y, p.z, 1});
    std::vector<TriIndex> tris;
    std::vector<tof::PrimBounds> bounds;
    for (std::size_t i = 0; i < s.mesh.t.size(); ++i) {
      auto& t = s.mesh.t[i];
      tris.push_back(TriIndex{{t[0], t[1], t[2]}, 0});
      bounds.push_back(tof::triangle_bounds(&s.mesh.v[t[0]].x, &s.mesh.v[t[1]].x,
                                            &s.mesh.v[t[2]].x, PRIM_MAKE(PRIM_TRIANGLE, uint32_t(i))));
    }
    auto t0 = std::chrono::steady_clock::now();
    tof::BvhOptions bo;
    bo.max_leaf = opt.max_leaf;
    bo.leaf_block = opt.leaf_block;
    bo.traversal_cost = opt.traversal_cost;
    tof::BvhBuild bvh = tof::build_bvh(bounds, bo);
    tof::WideBvh wide = tof::build_wide_bvh(bvh, &pos[0].x, tris);
    double build_s = seconds_since(t0);
    t0 = std::chrono::steady_clock::now();
    EmbreeScene es(s.mesh, opt.threads);
    double embree_build_s = seconds_since(t0);
    std::fprintf(stderr, "%s: BVH build %.3f s (%zu BVH2 nodes, SAH %.1f; %zu wide cells, depth %d), Embree build %.3f s\n",
                 s.name.c_str(), build_s, bvh.nodes.size(), tof::bvh_stats(bvh).sah_cost,
                 wide.cells.size(), wide.depth, embree_build_s);
    std::vector<Quadric> no_quadrics(1);
    auto b_nodes = ctx.upload(wide.cells), b_prims = ctx.upload(bvh.prims), b_pos = ctx.upload(pos),
         b_tris = ctx.upload(tris), b_quad = ctx.upload(no_quadrics);

    // Primary rays, then bounce and shadow rays from their hits (Embree's).
    RaySet primary = primary_rays(s.cam, opt.rays);
    std::vector<float> ph;
    embree_trace(es, primary, false, true, true, opt.threads, ph);
    RaySet bounce, shadow;
    std::mt19937 rng(2);
    std::uniform_real_distribution<float> u01(0, 1);
    std::vector<std::size_t> hit_ids;
    for (std::size_t i = 0; i < ph.size(); ++i)
      if (ph[i] > 0) hit_ids.push_back(i);
    if (hit_ids.empty()) {
      std::fprintf(stderr, "%s: no primary hits\n", s.name.c_str());
      continue;
    }
    // Geometric normals: one Embree closest query per hit for the primID.
    for (std::size_t k = 0; bounce.o.size() < opt.rays; ++k) {
      std::size_t i = hit_ids[k % hit_ids.size()];
      RTCIntersectContext c;
      rtcInitIntersectContext(&c);
      RTCRayHit rh = make_rayhit(primary.o[i], primary.d[i]);
      rtcIntersect1(es.scene, &c, &rh);
      auto& t = s.mesh.t[rh.hit.primID];
      V3 p0 = s.mesh.v[t[0]], p1 = s.mesh.v[t[1]], p2 = s.mesh.v[t[2]];
      V3 ng = normalize(cross(p1 - p0, p2 - p0));
      V3 p = (1 - rh.hit.u - rh.hit.v) * p0 + rh.hit.u * p1 + rh.hit.v * p2;
      V3 din = {primary.d[i].x, primary.d[i].y, primary.d[i].z};
      if (dot(ng, din) > 0) ng = -1.0f * ng;
      // Cosine-weighted direction about ng.
      float r1 = u01(rng), r2 = u01(rng), rr = std::sqrt(r1), ph2 = 6.2831853f * r2;
      V3 t1 = normalize(std::fabs(ng.x) > 0.5f ? cross(ng, {0, 1, 0}) : cross(ng, {1, 0, 0}));
      V3 t2 = cross(ng, t1);
      V3 w = rr * std::cos(ph2) * t1 + rr * std::sin(ph2) * t2 + std::sqrt(1 - r1) * ng;
      V3 ob = offset_origin(p, ng, w);
      bounce.o.push_back({ob.x, ob.y, ob.z, 0});
      bounce.d.push_back({w.x, w.y, w.z, INFINITY});
      V3 wl = s.light - p;
      V3 os = offset_origin(p, ng, wl);
      V3 dl = s.light - os;
      shadow.o.push_back({os.x, os.y, os.z, 0});
      shadow.d.push_back({dl.x, dl.y, dl.z, 0.9999f});
    }

    struct Kind {
      const char* name;
      const RaySet* rays;
      bool shadow, coherent;
    };
    for (Kind kind : {Kind{"primary", &primary, false, true}, Kind{"diffuse bounce", &bounce, false, false},
                      Kind{"shadow", &shadow, true, false}}) {
      const RaySet& r = *kind.rays;
      const std::size_t n = r.o.size();
      auto b_o = ctx.upload(r.o), b_d = ctx.upload(r.d);
      auto b_out = ctx.alloc(n * sizeof(Hit)), b_out_pk = ctx.alloc(n * sizeof(Hit));
      const std::size_t n_pk = (n + opt.packet - 1) / opt.packet;
      uint32_t mode = kind.shadow ? 1u : 0u;
      tof::cl::set_args(kernel, "intersect_probe", b_nodes, b_prims, b_pos, b_tris, b_quad, b_o, b_d,
                        mode, b_out, uint32_t(n));
      tof::cl::set_args(kernel_pk, "intersect_probe_packet", b_nodes, b_prims, b_pos, b_tris, b_quad,
                        b_o, b_d, mode, b_out_pk, uint32_t(n));
      ctx.launch(kernel, n, std::size_t(opt.local), "intersect_probe");  // warm-up (variant compile)
      ctx.launch(kernel_pk, n_pk, std::size_t(opt.local), "intersect_probe_packet");
      ctx.finish();
      // Interleaved runs, so that a change in machine load hits all three alike.
      std::vector<double> cl_t, pk_t, e1_t, em_t;
      std::vector<float> ref;
      for (int run = 0; run < opt.runs; ++run) {
        t0 = std::chrono::steady_clock::now();
        ctx.launch(kernel, n, std::size_t(opt.local), "intersect_probe");
        ctx.finish();
        cl_t.push_back(seconds_since(t0));
        t0 = std::chrono::steady_clock::now();
        ctx.launch(kernel_pk, n_pk, std::size_t(opt.local), "intersect_probe_packet");
        ctx.finish();
        pk_t.push_back(seconds_since(t0));
        t0 = std::chrono::steady_clock::now();
        embree_trace(es, r, kind.shadow, false, kind.coherent, opt.threads, ref);
        e1_t.push_back(seconds_since(t0));
        t0 = std::chrono::steady_clock::now();
        embree_trace(es, r, kind.shadow, true, kind.coherent, opt.threads, ref);
        em_t.push_back(seconds_since(t0));
      }
      auto out = ctx.download<Hit>(b_out, n);
      auto out_pk = ctx.download<Hit>(b_out_pk, n);
      std::size_t disagree = 0, mismatch = 0;
      for (std::size_t i = 0; i < n; ++i)
        if (std::memcmp(&out[i], &out_pk[i], sizeof(Hit)) != 0) mismatch++;
      for (std::size_t i = 0; i < n; ++i) {
        bool ours = kind.shadow ? out[i].prim == 1 : out[i].prim != 0xFFFFFFFFu;
        bool theirs = kind.shadow ? ref[i] > 0.5f : ref[i] >= 0;
        if (ours != theirs) disagree++;
        else if (!kind.shadow && ours && std::fabs(out[i].t - ref[i]) > 1e-3f * std::max(1.0f, ref[i]))
          disagree++;
      }
      double cl = n / pick(cl_t) * 1e-6, pk = n / pick(pk_t) * 1e-6, e1 = n / pick(e1_t) * 1e-6,
             em = n / pick(em_t) * 1e-6;
      std::printf("| %s | %s | %.1f | %.1f | %.1f | %.1f | %.2f | %.2f | %zu | %zu |\n", s.name.c_str(),
                  kind.name, pk, cl, e1, em, pk / std::max(e1, em), cl / std::max(e1, em), mismatch,
                  disagree);
      std::fflush(stdout);
    }
  }
  return 0;
}
