// Host-side tests of host/flatten/bvh.cpp: the layout contract the kernels
// rely on (every primitive once, children inside parents, adjacent children,
// leaf sizes, bounded depth), SAH cost sanity, determinism, scale, and
// closest-hit agreement between a traversal of the built tree and brute force
// on random triangle soups (C++ reference intersector in double precision).
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <vector>

#include "flatten/bvh.h"

using namespace tof;

namespace {

using V3 = std::array<double, 3>;
V3 sub(V3 a, V3 b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
V3 cross(V3 a, V3 b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(V3 a, V3 b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

struct Soup {
  std::vector<std::array<float, 9>> tris;
  std::vector<PrimBounds> bounds;
};

Soup random_soup(int n, unsigned seed, float size = 0.05f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> pos(-1.0f, 1.0f), off(-size, size);
  Soup s;
  for (int i = 0; i < n; ++i) {
    std::array<float, 9> t;
    float c[3] = {pos(rng), pos(rng), pos(rng)};
    for (int v = 0; v < 3; ++v)
      for (int a = 0; a < 3; ++a) t[v * 3 + a] = c[a] + off(rng);
    s.tris.push_back(t);
    s.bounds.push_back(triangle_bounds(&t[0], &t[3], &t[6], PRIM_MAKE(PRIM_TRIANGLE, uint32_t(i))));
  }
  return s;
}

// Möller-Trumbore in double: the reference, t in (0, tmax).
bool ref_tri(const std::array<float, 9>& t, V3 o, V3 d, double tmax, double* th) {
  V3 p0{t[0], t[1], t[2]}, p1{t[3], t[4], t[5]}, p2{t[6], t[7], t[8]};
  V3 e1 = sub(p1, p0), e2 = sub(p2, p0), pv = cross(d, e2);
  double det = dot(e1, pv);
  if (det == 0.0) return false;
  V3 tv = sub(o, p0);
  double u = dot(tv, pv) / det;
  if (u < 0 || u > 1) return false;
  V3 qv = cross(tv, e1);
  double v = dot(d, qv) / det;
  if (v < 0 || u + v > 1) return false;
  double tt = dot(e2, qv) / det;
  if (!(tt > 0 && tt < tmax)) return false;
  *th = tt;
  return true;
}

bool ref_box(const BvhNode& n, V3 o, V3 d, double tmax) {
  double t0 = 0, t1 = tmax;
  for (int a = 0; a < 3; ++a) {
    double inv = 1.0 / d[a];
    double tn = (n.lo[a] - o[a]) * inv, tf = (n.hi[a] - o[a]) * inv;
    if (tn > tf) std::swap(tn, tf);
    t0 = std::max(t0, tn);
    t1 = std::min(t1, tf);
  }
  return t0 <= t1 * (1 + 1e-12);
}

// Closest hit through the tree; returns prim index or -1.
int bvh_closest(const BvhBuild& b, const Soup& s, V3 o, V3 d, double* t) {
  double tmax = 1e30;
  int best = -1;
  if (b.nodes[0].count == 0 && b.nodes[0].left_first == 0) return -1;
  std::vector<int> stack{0};
  while (!stack.empty()) {
    const BvhNode& n = b.nodes[stack.back()];
    stack.pop_back();
    if (!ref_box(n, o, d, tmax)) continue;
    if (n.count > 0) {
      for (int i = n.left_first; i < n.left_first + n.count; ++i) {
        int idx = int(PRIM_INDEX(b.prims[i]));
        double th;
        if (ref_tri(s.tris[idx], o, d, tmax, &th)) tmax = th, best = idx;
      }
    } else {
      stack.push_back(n.left_first);
      stack.push_back(n.left_first + 1);
    }
  }
  *t = tmax;
  return best;
}

bool inside(const BvhNode& c, const BvhNode& p) {
  for (int a = 0; a < 3; ++a)
    if (c.lo[a] < p.lo[a] || c.hi[a] > p.hi[a]) return false;
  return true;
}

// Checks the layout contract; returns the number of primitive slots seen.
void check_invariants(const BvhBuild& b, const std::vector<PrimBounds>& prims, int max_leaf) {
  REQUIRE(!b.nodes.empty());
  REQUIRE(b.prims.size() == prims.size());
  std::vector<int> seen(prims.size(), 0);
  for (uint32_t ref : b.prims) {
    uint32_t i = PRIM_INDEX(ref);
    REQUIRE(i < prims.size());
    seen[i]++;
  }
  CHECK(std::all_of(seen.begin(), seen.end(), [](int c) { return c == 1; }));
  if (prims.empty()) {
    CHECK(b.nodes[0].count == 0);
    CHECK(b.nodes[0].left_first == 0);
    return;
  }
  std::vector<int> slot_use(prims.size(), 0), node_reached(b.nodes.size(), 0);
  std::vector<std::pair<int, int>> stack{{0, 1}};
  int max_depth = 0;
  bool children_even = true, children_inside = true, leaf_boxes_exact = true;
  while (!stack.empty()) {
    auto [i, depth] = stack.back();
    stack.pop_back();
    node_reached[i]++;
    max_depth = std::max(max_depth, depth);
    const BvhNode& n = b.nodes[i];
    if (n.count > 0) {
      CHECK(n.count <= max_leaf);
      float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
      for (int k = n.left_first; k < n.left_first + n.count; ++k) {
        slot_use[k]++;
        const PrimBounds& p = prims[PRIM_INDEX(b.prims[k])];
        for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p.lo[a]), hi[a] = std::max(hi[a], p.hi[a]);
      }
      for (int a = 0; a < 3; ++a)
        if (lo[a] != n.lo[a] || hi[a] != n.hi[a]) leaf_boxes_exact = false;
    } else {
      REQUIRE(n.left_first >= 2);
      REQUIRE(n.left_first + 1 < int(b.nodes.size()));
      children_even = children_even && n.left_first % 2 == 0;
      children_inside = children_inside && inside(b.nodes[n.left_first], n) &&
                        inside(b.nodes[n.left_first + 1], n);
      stack.push_back({n.left_first, depth + 1});
      stack.push_back({n.left_first + 1, depth + 1});
    }
  }
  CHECK(children_even);
  CHECK(children_inside);
  CHECK(leaf_boxes_exact);
  CHECK(std::all_of(slot_use.begin(), slot_use.end(), [](int c) { return c == 1; }));
  // Every node except the padding node 1 is reached exactly once.
  for (std::size_t i = 0; i < b.nodes.size(); ++i)
    if (i != 1) CHECK(node_reached[i] == 1);
  CHECK(max_depth <= 63);  // traversal stack of 64 never overflows
}

}  // namespace

TEST_CASE("bvh: an empty scene gives one empty root the kernels recognise") {
  std::vector<PrimBounds> none;
  BvhBuild b = build_bvh(none);
  REQUIRE(b.nodes.size() == 1);
  CHECK(b.nodes[0].count == 0);
  CHECK(b.nodes[0].left_first == 0);
  CHECK(b.prims.empty());
}

TEST_CASE("bvh: one primitive is a root leaf with its own box") {
  Soup s = random_soup(1, 1);
  BvhBuild b = build_bvh(s.bounds);
  REQUIRE(b.nodes.size() == 1);
  CHECK(b.nodes[0].count == 1);
  CHECK(b.nodes[0].left_first == 0);
  for (int a = 0; a < 3; ++a) {
    CHECK(b.nodes[0].lo[a] == s.bounds[0].lo[a]);
    CHECK(b.nodes[0].hi[a] == s.bounds[0].hi[a]);
  }
  check_invariants(b, s.bounds, 4);
}

TEST_CASE("bvh: random soups keep every invariant for leaf sizes 1..8") {
  for (int n : {2, 3, 5, 17, 100, 1000, 20000}) {
    Soup s = random_soup(n, unsigned(n));
    for (int leaf : {1, 2, 4, 8}) {
      CAPTURE(n);
      CAPTURE(leaf);
      check_invariants(build_bvh(s.bounds, leaf), s.bounds, leaf);
    }
  }
}

TEST_CASE("bvh: identical centroids fall back to a median split and still obey max_leaf") {
  std::vector<PrimBounds> prims;
  for (uint32_t i = 0; i < 1000; ++i) {
    float e = 0.001f * float(i % 7 + 1);  // different sizes, same centre
    prims.push_back(PrimBounds{{-e, -e, -e}, {e, e, e}, PRIM_MAKE(PRIM_SPHERE, i)});
  }
  BvhBuild b = build_bvh(prims, 4);
  check_invariants(b, prims, 4);
  BvhStats st = bvh_stats(b);
  CHECK(st.max_depth <= 12);  // balanced: ceil(log2(1000 / 4)) + 1 levels or so
}

TEST_CASE("bvh: degenerate input (points, a flat plane, NaN bounds) builds a valid tree") {
  std::vector<PrimBounds> prims;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-10, 10);
  for (uint32_t i = 0; i < 500; ++i) {
    float x = u(rng), y = u(rng);
    prims.push_back(PrimBounds{{x, y, 0}, {x, y, 0}, PRIM_MAKE(PRIM_TRIANGLE, i)});  // points in z=0
  }
  prims[7].lo[0] = prims[7].hi[0] = NAN;
  BvhBuild b = build_bvh(prims, 4);
  // NaN boxes make containment meaningless for that primitive; check the rest.
  CHECK(b.prims.size() == prims.size());
  std::vector<int> seen(prims.size(), 0);
  for (uint32_t r : b.prims) seen[PRIM_INDEX(r)]++;
  CHECK(std::all_of(seen.begin(), seen.end(), [](int c) { return c == 1; }));
  CHECK(bvh_stats(b).max_leaf_size <= 4);
}

TEST_CASE("bvh: a pathological exponential distribution stays within the stack depth") {
  // Centroids at 2^-i: SAH alone would peel one primitive per level.
  std::vector<PrimBounds> prims;
  for (uint32_t i = 0; i < 3000; ++i) {
    float x = std::ldexp(1.0f, -int(i % 120));
    float y = float(i / 120);
    prims.push_back(PrimBounds{{x, y, 0}, {x * 1.01f, y + 0.1f, 0.1f}, PRIM_MAKE(PRIM_TRIANGLE, i)});
  }
  BvhBuild b = build_bvh(prims, 1);
  check_invariants(b, prims, 1);
}

TEST_CASE("bvh: SAH cost of a uniform soup is sane") {
  Soup s = random_soup(20000, 11, 0.01f);
  BvhBuild b = build_bvh(s.bounds, 4);
  BvhStats st = bvh_stats(b);
  MESSAGE("SAH cost " << st.sah_cost << ", depth " << st.max_depth << ", leaves " << st.leaves);
  // Lower bound: every ray that enters the root pays at least one leaf test.
  CHECK(st.sah_cost > 1.0);
  // A uniform soup of small triangles: well under 100 (brute force is 20000).
  CHECK(st.sah_cost < 100.0);
  CHECK(st.leaves >= 20000 / 4);
  CHECK(st.inner == st.leaves - 1);
}

TEST_CASE("bvh: output is deterministic") {
  Soup s = random_soup(5000, 5);
  BvhBuild a = build_bvh(s.bounds), b = build_bvh(s.bounds);
  REQUIRE(a.nodes.size() == b.nodes.size());
  CHECK(std::memcmp(a.nodes.data(), b.nodes.data(), a.nodes.size() * sizeof(BvhNode)) == 0);
  CHECK(a.prims == b.prims);
}

TEST_CASE("bvh: closest hits through the tree agree with brute force on random soups") {
  for (unsigned seed : {1u, 2u, 3u}) {
    Soup s = random_soup(3000, seed, 0.1f);
    BvhBuild b = build_bvh(s.bounds, 4);
    std::mt19937 rng(seed + 100);
    std::uniform_real_distribution<double> u(-1.5, 1.5);
    int mismatches = 0, hits = 0;
    for (int r = 0; r < 2000; ++r) {
      V3 o{u(rng), u(rng), u(rng)}, d{u(rng), u(rng), u(rng)};
      double tb = 1e30, tt;
      int best = -1;
      for (int i = 0; i < int(s.tris.size()); ++i)
        if (ref_tri(s.tris[i], o, d, tb, &tt)) tb = tt, best = i;
      double tv;
      int got = bvh_closest(b, s, o, d, &tv);
      if (best >= 0) hits++;
      if (got != best) mismatches++;
    }
    CAPTURE(seed);
    CHECK(hits > 500);
    CHECK(mismatches == 0);
  }
}

TEST_CASE("bvh: triangle bounds are the vertex min/max") {
  float p0[3] = {1, -2, 3}, p1[3] = {-1, 5, 0}, p2[3] = {0, 0, 7};
  PrimBounds b = triangle_bounds(p0, p1, p2, 42);
  CHECK(b.lo[0] == -1);
  CHECK(b.lo[1] == -2);
  CHECK(b.lo[2] == 0);
  CHECK(b.hi[0] == 1);
  CHECK(b.hi[1] == 5);
  CHECK(b.hi[2] == 7);
  CHECK(b.ref == 42);
}

TEST_CASE("bvh: quadric bounds contain the transformed object-space box") {
  // Sphere r = 2 rotated 45 degrees about z, translated by (10, 0, -3):
  // the world box of the object box [-2,2]^2 x [-1,2] is
  // x: 10 +- 2 sqrt(2), y: +- 2 sqrt(2), z: [-4, -1].
  Quadric q{};
  const float c = std::sqrt(0.5f);
  float m[12] = {c, -c, 0, 10, c, c, 0, 0, 0, 0, 1, -3};
  std::memcpy(q.object_to_world, m, sizeof m);
  q.radius = 2;
  q.zmin = -1;
  q.zmax = 2;
  q.phimax = 6.2831853f;
  PrimBounds b = quadric_bounds(q, PRIM_SPHERE, PRIM_MAKE(PRIM_SPHERE, 0));
  const double s = 2 * std::sqrt(2.0);
  CHECK(b.lo[0] <= 10 - s);
  CHECK(b.lo[0] == doctest::Approx(10 - s).epsilon(1e-5));
  CHECK(b.hi[0] >= 10 + s);
  CHECK(b.lo[1] <= -s);
  CHECK(b.hi[1] >= s);
  CHECK(b.lo[2] <= -4);
  CHECK(b.lo[2] == doctest::Approx(-4).epsilon(1e-5));
  CHECK(b.hi[2] >= -1);
  CHECK(b.hi[2] == doctest::Approx(-1).epsilon(1e-5));
  // A disk at height 0.5 is flat in object space but the padded box is not empty.
  q.zmin = 0.5f;
  PrimBounds d = quadric_bounds(q, PRIM_DISK, PRIM_MAKE(PRIM_DISK, 0));
  CHECK(d.lo[2] < -2.5f);
  CHECK(d.hi[2] > -2.5f);
}

TEST_CASE("bvh: a million-primitive soup builds a valid tree") {
  // Build time is a benchmark matter (bench/), never asserted here: a loaded CI
  // machine took 14 s where a quiet one takes 2 s.
  Soup s = random_soup(1 << 20, 9, 0.002f);
  BvhBuild b = build_bvh(s.bounds, 4);
  MESSAGE("1M-primitive build: " << b.nodes.size() << " nodes, SAH " << bvh_stats(b).sah_cost);
  check_invariants(b, s.bounds, 4);
}

namespace {

float cell_f(const WideBvh& w, std::uint32_t cell, int lane) {
  float f;
  std::memcpy(&f, &w.cells.at(cell).w[lane], 4);
  return f;
}

// Walks the wide tree from the root and checks its contract (geometry.h,
// BvhCell): every primitive in exactly one block lane with its vertices
// copied bit for bit, unused lanes and empty slots NaN, child boxes inside
// the parent slot's box, depth within the stack bound.
void check_wide(const WideBvh& w, const BvhBuild& b, const std::vector<float>& pos,
                const std::vector<TriIndex>& tris) {
  REQUIRE(w.cells.size() >= BVH4_NODE_CELLS);
  std::vector<int> seen(b.prims.size(), 0);
  std::map<std::uint32_t, std::size_t> slot_of;
  for (std::size_t i = 0; i < b.prims.size(); ++i) slot_of[b.prims[i]] = i;
  bool vertices_exact = true, unused_nan = true, inside = true, refs_known = true;
  int max_level = 0;
  struct Item {
    std::uint32_t node;
    int level;
    float lo[3], hi[3];
  };
  std::vector<Item> stack{{0, 1, {-INFINITY, -INFINITY, -INFINITY}, {INFINITY, INFINITY, INFINITY}}};
  while (!stack.empty()) {
    Item it = stack.back();
    stack.pop_back();
    max_level = std::max(max_level, it.level);
    for (int lane = 0; lane < 4; ++lane) {
      std::uint32_t ref = w.cells[it.node + 6].w[lane];
      float lo[3], hi[3];
      for (int a = 0; a < 3; ++a) {
        lo[a] = cell_f(w, it.node + 2 * a, lane);
        hi[a] = cell_f(w, it.node + 2 * a + 1, lane);
      }
      if (std::isnan(lo[0])) {  // empty slot: NaN box, ref 0
        unused_nan = unused_nan && ref == 0 && std::isnan(hi[0]) && std::isnan(lo[1]) && std::isnan(hi[2]);
        continue;
      }
      for (int a = 0; a < 3; ++a) inside = inside && lo[a] >= it.lo[a] && hi[a] <= it.hi[a] && lo[a] <= hi[a];
      std::uint32_t cell = ref >> BVH4_CELL_SHIFT, blocks = ref & ((1u << BVH4_CELL_SHIFT) - 1u);
      if (blocks == 0) {
        REQUIRE(cell + BVH4_NODE_CELLS <= w.cells.size());
        Item c{cell, it.level + 1, {lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}};
        stack.push_back(c);
        continue;
      }
      REQUIRE(cell + blocks * BVH4_BLOCK_CELLS <= w.cells.size());
      for (std::uint32_t k = 0; k < blocks * 4; ++k) {
        std::uint32_t blk = cell + (k / 4) * BVH4_BLOCK_CELLS;
        int l = int(k % 4);
        std::uint32_t p = w.cells[blk + 9].w[l];
        if (p == BVH4_NO_PRIM) {
          unused_nan = unused_nan && std::isnan(cell_f(w, blk, l)) && std::isnan(cell_f(w, blk + 8, l));
          continue;
        }
        auto found = slot_of.find(p);
        if (found == slot_of.end()) {
          refs_known = false;
          continue;
        }
        seen[found->second]++;
        if (PRIM_KIND(p) != PRIM_TRIANGLE) {
          unused_nan = unused_nan && std::isnan(cell_f(w, blk, l));
          continue;
        }
        const TriIndex& t = tris[PRIM_INDEX(p)];
        for (int v = 0; v < 3; ++v)
          for (int a = 0; a < 3; ++a) {
            float x = cell_f(w, blk + 3 * v + a, l);
            vertices_exact = vertices_exact && x == pos[std::size_t(t.v[v]) * 4 + a];
            // the box of the slot holding the leaf contains the triangle
            inside = inside && x >= lo[a] && x <= hi[a];
          }
      }
    }
  }
  CHECK(refs_known);
  CHECK(std::all_of(seen.begin(), seen.end(), [](int c) { return c == 1; }));
  CHECK(vertices_exact);
  CHECK(unused_nan);
  CHECK(inside);
  CHECK(max_level == w.depth);
  CHECK(3 * (w.depth - 1) + 4 <= int(BVH_STACK_SIZE));
}

struct SoupMesh {
  std::vector<float> pos;
  std::vector<TriIndex> tris;
};
SoupMesh soup_mesh(const Soup& s) {
  SoupMesh m;
  for (std::size_t i = 0; i < s.tris.size(); ++i) {
    for (int v = 0; v < 3; ++v)
      m.pos.insert(m.pos.end(), {s.tris[i][v * 3], s.tris[i][v * 3 + 1], s.tris[i][v * 3 + 2], 1.0f});
    m.tris.push_back(TriIndex{{uint32_t(3 * i), uint32_t(3 * i + 1), uint32_t(3 * i + 2)}, 0});
  }
  return m;
}

}  // namespace

TEST_CASE("wide bvh: every primitive lies in one block lane, vertices copied, boxes nested") {
  for (int max_leaf : {1, 4, 8, 28}) {
    CAPTURE(max_leaf);
    Soup s = random_soup(3000, 21);
    SoupMesh m = soup_mesh(s);
    BvhBuild b = build_bvh(s.bounds, max_leaf);
    WideBvh w = build_wide_bvh(b, m.pos.data(), m.tris);
    check_wide(w, b, m.pos, m.tris);
    // Collapsing takes one BVH2 level at least per wide level.
    CHECK(w.depth <= bvh_stats(b).max_depth);
  }
}

TEST_CASE("wide bvh: quadric lanes carry their reference and NaN vertices") {
  Soup s = random_soup(50, 5);
  SoupMesh m = soup_mesh(s);
  std::vector<PrimBounds> bounds = s.bounds;
  for (uint32_t i = 0; i < 40; ++i) {  // unit boxes standing in for quadric bounds
    PrimBounds q{{-0.1f + 0.05f * i, 0, 0}, {0.1f + 0.05f * i, 0.2f, 0.2f}, PRIM_MAKE(PRIM_SPHERE + i % 3, i)};
    bounds.push_back(q);
  }
  BvhBuild b = build_bvh(bounds, 4);
  check_wide(build_wide_bvh(b, m.pos.data(), m.tris), b, m.pos, m.tris);
}

TEST_CASE("wide bvh: an empty scene is a root of empty slots; one primitive is a root with one leaf") {
  WideBvh e = build_wide_bvh(build_bvh({}, 4), nullptr, {});
  REQUIRE(e.cells.size() == BVH4_NODE_CELLS);
  for (int lane = 0; lane < 4; ++lane) {
    CHECK(std::isnan(cell_f(e, 0, lane)));
    CHECK(e.cells[6].w[lane] == 0u);
  }
  Soup s = random_soup(1, 3);
  SoupMesh m = soup_mesh(s);
  BvhBuild b = build_bvh(s.bounds, 4);
  WideBvh w = build_wide_bvh(b, m.pos.data(), m.tris);
  REQUIRE(w.cells.size() == BVH4_NODE_CELLS + BVH4_BLOCK_CELLS);
  CHECK(w.cells[6].w[0] == ((BVH4_NODE_CELLS << BVH4_CELL_SHIFT) | 1u));
  check_wide(w, b, m.pos, m.tris);
}
