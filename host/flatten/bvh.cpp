// Binned-SAH BVH2 builder and its collapse into the 4-wide traversal layout
// (see bvh.h for the layout contracts).
//
// The builder works on a private copy of the primitive bounds that it
// partitions in place, so every pass over a node's range reads memory
// sequentially (a 1M-primitive build stays in cache-friendly streams instead
// of chasing an index array). Work is an explicit stack of node ranges: no
// recursion, any depth.
#include "flatten/bvh.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace tof {
namespace {

struct Box {
  float lo[3] = {FLT_MAX, FLT_MAX, FLT_MAX};
  float hi[3] = {-FLT_MAX, -FLT_MAX, -FLT_MAX};
  void grow(const float* l, const float* h) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], l[a]);
      hi[a] = std::max(hi[a], h[a]);
    }
  }
  void grow(const Box& b) { grow(b.lo, b.hi); }
  bool empty() const { return lo[0] > hi[0] || lo[1] > hi[1] || lo[2] > hi[2]; }
  // Surface area; 0 for an empty or degenerate box.
  double area() const {
    if (empty()) return 0.0;
    double dx = double(hi[0]) - lo[0], dy = double(hi[1]) - lo[1], dz = double(hi[2]) - lo[2];
    return 2.0 * (dx * dy + dy * dz + dz * dx);
  }
};

struct Bin {
  Box box;
  int count = 0;
};

struct Task {
  int node, begin, end, depth;
};

// The wide traversal stack (BVH_STACK_SIZE = 192 in kernels/shared/geometry.h)
// holds at most 3 (depth - 1) + 4 entries for a tree of `depth` inner levels,
// and collapsing never deepens the tree. Nodes whose SAH subtree could grow
// past this depth are split at the object median instead, which needs
// ceil(log2(count)) more levels at most.
constexpr int kMaxDepth = 63;

inline int ceil_log2(int n) {
  int l = 0;
  while ((1 << l) < n) ++l;
  return l;
}

// Sanitised centroid coordinate times two (lo + hi); NaN becomes 0 so that a
// broken primitive cannot poison bin indices.
inline float centroid2(const PrimBounds& p, int axis) {
  float c = p.lo[axis] + p.hi[axis];
  return std::isfinite(c) ? c : 0.0f;
}

struct AxisBinning {
  bool usable = false;
  float cmin = 0.0f, scale = 0.0f;
  int bin(float c2, int bins) const {
    float f = (c2 - cmin) * scale;
    int b = f > 0.0f ? int(f) : 0;  // NaN -> 0
    return b < bins ? b : bins - 1;
  }
};

void set_box(BvhNode& n, const Box& b) {
  for (int a = 0; a < 3; ++a) {
    n.lo[a] = b.lo[a];
    n.hi[a] = b.hi[a];
  }
}

}  // namespace

BvhBuild build_bvh(const std::vector<PrimBounds>& input, int max_leaf) {
  BvhOptions o;
  o.max_leaf = max_leaf;
  return build_bvh(input, o);
}

BvhBuild build_bvh(const std::vector<PrimBounds>& input, const BvhOptions& opt) {
  if (input.size() > std::size_t(PRIM_INDEX_MASK))
    throw std::length_error("build_bvh: too many primitives for a 29-bit index");
  const int max_leaf = std::max(1, opt.max_leaf);
  const int bins = std::clamp(opt.bins, 2, 64);
  const int block = std::max(1, opt.leaf_block);
  auto blocks = [block](int count) { return double((count + block - 1) / block); };
  const int n = int(input.size());

  BvhBuild out;
  out.nodes.reserve(n > 0 ? std::size_t(2) * std::size_t(n) : 1);
  BvhNode root{};
  set_box(root, Box{});
  root.left_first = 0;
  root.count = 0;
  out.nodes.push_back(root);
  if (n == 0) return out;  // empty root: count 0, left_first 0 (the kernels check this)

  std::vector<PrimBounds> items(input);
  std::vector<Task> stack;
  stack.push_back({0, 0, n, 1});
  bool padded = false;

  std::vector<Bin> bin_data(std::size_t(3) * bins);
  std::vector<double> right_cost(bins);

  while (!stack.empty()) {
    Task task = stack.back();
    stack.pop_back();
    const int count = task.end - task.begin;

    // Node box and centroid box in one pass.
    Box box, cbox;
    for (int i = task.begin; i < task.end; ++i) {
      const PrimBounds& p = items[i];
      box.grow(p.lo, p.hi);
      float c[3] = {centroid2(p, 0), centroid2(p, 1), centroid2(p, 2)};
      cbox.grow(c, c);
    }
    set_box(out.nodes[task.node], box);

    auto make_leaf = [&] {
      out.nodes[task.node].left_first = task.begin;
      out.nodes[task.node].count = count;
    };
    if (count <= 1) {
      make_leaf();
      continue;
    }

    // Bin along every axis whose centroid extent is non-degenerate.
    AxisBinning axis_bin[3];
    for (int a = 0; a < 3; ++a) {
      float extent = cbox.hi[a] - cbox.lo[a];
      float scale = extent > 0.0f ? float(bins) / extent : 0.0f;
      if (extent > 0.0f && std::isfinite(scale) && scale > 0.0f) {
        axis_bin[a].usable = true;
        axis_bin[a].cmin = cbox.lo[a];
        axis_bin[a].scale = scale;
      }
    }
    for (Bin& b : bin_data) b = Bin{};
    for (int i = task.begin; i < task.end; ++i) {
      const PrimBounds& p = items[i];
      for (int a = 0; a < 3; ++a) {
        if (!axis_bin[a].usable) continue;
        Bin& b = bin_data[std::size_t(a) * bins + axis_bin[a].bin(centroid2(p, a), bins)];
        b.box.grow(p.lo, p.hi);
        b.count++;
      }
    }

    // Sweep: cost of splitting after bin k is A_L * N_L + A_R * N_R (not yet
    // divided by the parent area; compared against leaf cost times the area).
    double best_cost = INFINITY;
    int best_axis = -1, best_split = 0;
    for (int a = 0; a < 3; ++a) {
      if (!axis_bin[a].usable) continue;
      const Bin* ab = &bin_data[std::size_t(a) * bins];
      Box racc;
      int rcount = 0;
      for (int k = bins - 1; k > 0; --k) {
        racc.grow(ab[k].box);
        rcount += ab[k].count;
        right_cost[k] = rcount ? racc.area() * blocks(rcount) : -1.0;
      }
      Box lacc;
      int lcount = 0;
      for (int k = 0; k < bins - 1; ++k) {
        lacc.grow(ab[k].box);
        lcount += ab[k].count;
        if (lcount == 0 || lcount == count) continue;  // both sides non-empty
        double cost = lacc.area() * blocks(lcount) + right_cost[k + 1];
        if (cost < best_cost) {
          best_cost = cost;
          best_axis = a;
          best_split = k + 1;
        }
      }
    }

    const double parent_area = box.area();
    const double leaf_cost = double(opt.intersect_cost) * blocks(count) * parent_area;
    const double split_cost =
        best_axis >= 0 ? double(opt.traversal_cost) * parent_area + opt.intersect_cost * best_cost
                       : INFINITY;
    if (count <= max_leaf && leaf_cost <= split_cost) {
      make_leaf();
      continue;
    }

    int mid;
    if (task.depth + ceil_log2(count) >= kMaxDepth - 1) {
      // Depth budget nearly spent: object median on the widest centroid axis.
      int axis = 0;
      for (int a = 1; a < 3; ++a)
        if (cbox.hi[a] - cbox.lo[a] > cbox.hi[axis] - cbox.lo[axis]) axis = a;
      mid = task.begin + count / 2;
      std::nth_element(items.begin() + task.begin, items.begin() + mid, items.begin() + task.end,
                       [axis](const PrimBounds& x, const PrimBounds& y) {
                         float cx = centroid2(x, axis), cy = centroid2(y, axis);
                         return cx < cy || (cx == cy && x.ref < y.ref);
                       });
    } else if (best_axis >= 0) {
      // Hoare-style partition: bins below best_split to the left.
      const AxisBinning& ab = axis_bin[best_axis];
      int i = task.begin, j = task.end - 1;
      while (true) {
        while (i <= j && ab.bin(centroid2(items[i], best_axis), bins) < best_split) ++i;
        while (i <= j && ab.bin(centroid2(items[j], best_axis), bins) >= best_split) --j;
        if (i >= j) break;
        std::swap(items[i], items[j]);
        ++i;
        --j;
      }
      mid = i;
    } else {
      mid = task.begin + count / 2;  // all centroids coincide: split by position
    }
    if (mid <= task.begin || mid >= task.end) mid = task.begin + count / 2;  // cannot happen; be safe

    if (!padded) {  // keep children pairs on even indices (one cache line each)
      BvhNode pad{};
      set_box(pad, Box{});
      out.nodes.push_back(pad);
      padded = true;
    }
    const int left = int(out.nodes.size());
    out.nodes.push_back(BvhNode{});
    out.nodes.push_back(BvhNode{});
    out.nodes[task.node].left_first = left;
    out.nodes[task.node].count = 0;
    stack.push_back({left + 1, mid, task.end, task.depth + 1});
    stack.push_back({left, task.begin, mid, task.depth + 1});  // left first: depth-first, left-to-right
  }

  out.prims.resize(std::size_t(n));
  for (int i = 0; i < n; ++i) out.prims[i] = items[i].ref;
  return out;
}

PrimBounds triangle_bounds(const float* p0, const float* p1, const float* p2, std::uint32_t ref) {
  PrimBounds b;
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = std::min({p0[a], p1[a], p2[a]});
    b.hi[a] = std::max({p0[a], p1[a], p2[a]});
  }
  b.ref = ref;
  return b;
}

PrimBounds quadric_bounds(const Quadric& q, std::uint32_t kind, std::uint32_t ref) {
  const float r = std::fabs(q.radius);
  float olo[3] = {-r, -r, 0.0f}, ohi[3] = {r, r, 0.0f};
  float z0 = std::min(q.zmin, q.zmax), z1 = std::max(q.zmin, q.zmax);
  if (kind == PRIM_SPHERE) {
    olo[2] = std::max(z0, -r);
    ohi[2] = std::min(z1, r);
    if (olo[2] > ohi[2]) olo[2] = -r, ohi[2] = r;
  } else if (kind == PRIM_DISK) {
    olo[2] = ohi[2] = q.zmin;  // height
  } else {
    olo[2] = z0;
    ohi[2] = z1;
  }
  PrimBounds b;
  const float* m = q.object_to_world;  // row-major 3x4
  for (int row = 0; row < 3; ++row) {
    double c = m[row * 4 + 3], e = 0.0, mag = std::fabs(m[row * 4 + 3]);
    for (int col = 0; col < 3; ++col) {
      double oc = 0.5 * (double(olo[col]) + ohi[col]);
      double oe = 0.5 * (double(ohi[col]) - olo[col]);
      c += double(m[row * 4 + col]) * oc;
      e += std::fabs(double(m[row * 4 + col])) * oe;
      mag += std::fabs(double(m[row * 4 + col])) * (std::fabs(oc) + oe);
    }
    // Pad by 16 float ulps of the magnitudes involved, so the device's float
    // transform of a surface point can never land outside the box.
    double pad = mag * 16.0 * double(FLT_EPSILON) + 1e-30;
    b.lo[row] = float(c - e - pad);
    b.hi[row] = float(c + e + pad);
  }
  b.ref = ref;
  return b;
}

namespace {

// Writes the wide tree (see build_wide_bvh in bvh.h and BvhCell in
// kernels/shared/geometry.h).
class WideBuilder {
 public:
  WideBuilder(const BvhBuild& b, const float* positions, const std::vector<TriIndex>& tris)
      : b_(b), pos_(positions), tris_(tris) {}

  WideBvh build() {
    WideBvh out;
    const std::uint32_t root = alloc(BVH4_NODE_CELLS);
    clear_slots(root);
    const bool empty = b_.nodes.empty() || (b_.nodes[0].count == 0 && b_.nodes[0].left_first == 0);
    if (!empty) {
      if (b_.nodes[0].count > 0)
        set_slot(root, 0, 0, emit_leaf(b_.nodes[0]));
      else
        emit_inner(root, 0, 1);
    }
    out.cells = std::move(cells_);
    out.depth = depth_;
    return out;
  }

 private:
  static bool is_inner(const BvhNode& n) { return n.count == 0; }
  static double area(const BvhNode& n) {
    double dx = double(n.hi[0]) - n.lo[0], dy = double(n.hi[1]) - n.lo[1], dz = double(n.hi[2]) - n.lo[2];
    return 2.0 * (dx * dy + dy * dz + dz * dx);
  }
  std::uint32_t alloc(std::uint32_t n) {
    std::size_t at = cells_.size();
    if (at + n > (std::size_t(1) << (32 - BVH4_CELL_SHIFT)))
      throw std::length_error("build_wide_bvh: the tree does not fit 29-bit cell offsets");
    cells_.resize(at + n);
    return std::uint32_t(at);
  }
  void put(std::uint32_t cell, int lane, float v) { std::memcpy(&cells_[cell].w[lane], &v, 4); }
  void clear_slots(std::uint32_t node) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (std::uint32_t c = 0; c < 6; ++c)
      for (int lane = 0; lane < 4; ++lane) put(node + c, lane, nan);
    for (int lane = 0; lane < 4; ++lane) cells_[node + 6].w[lane] = cells_[node + 7].w[lane] = 0;
  }
  void set_slot(std::uint32_t node, int lane, int child2, std::uint32_t ref) {
    const BvhNode& c = b_.nodes[child2];
    for (int a = 0; a < 3; ++a) {
      put(node + 2 * a, lane, c.lo[a]);
      put(node + 2 * a + 1, lane, c.hi[a]);
    }
    cells_[node + 6].w[lane] = ref;
  }
  std::uint32_t emit_leaf(const BvhNode& n) {
    const std::uint32_t count = std::uint32_t(n.count);
    const std::uint32_t blocks = (count + 3) / 4;
    if (blocks > BVH4_MAX_BLOCKS)
      throw std::length_error("build_wide_bvh: a leaf holds more than 4 * BVH4_MAX_BLOCKS primitives");
    const std::uint32_t at = alloc(blocks * BVH4_BLOCK_CELLS);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (std::uint32_t i = 0; i < blocks * 4; ++i) {
      const std::uint32_t blk = at + (i / 4) * BVH4_BLOCK_CELLS, lane = i % 4;
      const std::uint32_t ref = i < count ? b_.prims.at(std::size_t(n.left_first) + i) : BVH4_NO_PRIM;
      const bool tri = i < count && PRIM_KIND(ref) == PRIM_TRIANGLE;
      const TriIndex* t = tri ? &tris_.at(PRIM_INDEX(ref)) : nullptr;
      for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 3; ++a) put(blk + 3 * k + a, int(lane), tri ? pos_[std::size_t(t->v[k]) * 4 + a] : nan);
      cells_[blk + 9].w[lane] = ref;
    }
    return (at << BVH4_CELL_SHIFT) | blocks;
  }
  void emit_inner(std::uint32_t node, int n2, int level) {
    depth_ = std::max(depth_, level);
    if (3 * (level - 1) + 4 > int(BVH_STACK_SIZE))
      throw std::length_error("build_wide_bvh: tree too deep for the traversal stack");
    // Open the largest inner child until there are four children.
    int child[4] = {b_.nodes[n2].left_first, b_.nodes[n2].left_first + 1, -1, -1};
    int n = 2;
    while (n < 4) {
      int best = -1;
      double best_area = -1.0;
      for (int i = 0; i < n; ++i)
        if (is_inner(b_.nodes[child[i]]) && area(b_.nodes[child[i]]) > best_area) {
          best = i;
          best_area = area(b_.nodes[child[i]]);
        }
      if (best < 0) break;
      const int opened = child[best];
      for (int i = n; i > best + 1; --i) child[i] = child[i - 1];  // keep left-to-right order
      child[best] = b_.nodes[opened].left_first;
      child[best + 1] = b_.nodes[opened].left_first + 1;
      ++n;
    }
    for (int i = 0; i < n; ++i)
      if (!is_inner(b_.nodes[child[i]])) set_slot(node, i, child[i], emit_leaf(b_.nodes[child[i]]));
    for (int i = 0; i < n; ++i) {
      if (!is_inner(b_.nodes[child[i]])) continue;
      const std::uint32_t sub = alloc(BVH4_NODE_CELLS);
      clear_slots(sub);
      set_slot(node, i, child[i], sub << BVH4_CELL_SHIFT);
      emit_inner(sub, child[i], level + 1);
    }
  }

  const BvhBuild& b_;
  const float* pos_;
  const std::vector<TriIndex>& tris_;
  std::vector<BvhCell> cells_;
  int depth_ = 1;
};

}  // namespace

WideBvh build_wide_bvh(const BvhBuild& bvh, const float* positions, const std::vector<TriIndex>& tris) {
  return WideBuilder(bvh, positions, tris).build();
}

BvhStats bvh_stats(const BvhBuild& bvh) {
  BvhStats s;
  if (bvh.nodes.empty()) return s;
  auto area = [](const BvhNode& n) {
    Box b;
    b.grow(n.lo, n.hi);
    return b.area();
  };
  const double root_area = area(bvh.nodes[0]);
  const BvhOptions cost;
  std::vector<std::pair<int, int>> stack{{0, 1}};
  while (!stack.empty()) {
    auto [i, depth] = stack.back();
    stack.pop_back();
    const BvhNode& n = bvh.nodes[i];
    s.max_depth = std::max(s.max_depth, depth);
    double rel = root_area > 0.0 ? area(n) / root_area : 1.0;
    if (n.count > 0 || n.left_first == 0) {
      s.leaves++;
      s.max_leaf_size = std::max(s.max_leaf_size, int(n.count));
      s.sah_cost += cost.intersect_cost * n.count * rel;
    } else {
      s.inner++;
      s.sah_cost += cost.traversal_cost * rel;
      stack.push_back({n.left_first + 1, depth + 1});
      stack.push_back({n.left_first, depth + 1});
    }
  }
  return s;
}

}  // namespace tof
