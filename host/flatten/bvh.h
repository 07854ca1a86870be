// BVH construction on the host: a BVH2 by binned SAH over primitive bounds
// (kernels/shared/geometry.h, BvhNode), then collapsed into the 4-wide cell
// array the kernels traverse (build_wide_bvh below).
//
// BVH2 layout contract (build_wide_bvh and the tests rely on it):
//  * nodes[0] is the root. An inner node has count == 0 and its two children
//    at left_first and left_first + 1. A leaf has count >= 1 (or 0 for the
//    root of an empty scene) and references prims[left_first .. +count).
//  * Children pairs start at even indices (2, 4, 6, ...), so a pair of 32-byte
//    nodes fills one 64-byte cache line; nodes[1] is therefore an unused
//    padding node (count 0, empty box) whenever the tree has more than a root.
//  * prims holds the primitive references (PRIM_MAKE(kind, index)) in leaf
//    order; every input primitive appears exactly once.
//  * Boxes are exact unions of the primitive boxes below them, so a child's box
//    is always inside its parent's. Output is deterministic (no threads, no
//    hashing, ties broken by position).
#pragma once

#include <cstdint>
#include <vector>

#include "shared/geometry.h"

namespace tof {

// Axis-aligned bounds of one primitive and its reference (kind << 29 | index).
struct PrimBounds {
  float lo[3], hi[3];
  std::uint32_t ref;
};

struct BvhBuild {
  std::vector<BvhNode> nodes;
  std::vector<std::uint32_t> prims;
};

struct BvhOptions {
  int max_leaf = 4;  // a leaf is split whenever it holds more than this
  int bins = 32;     // SAH bins per axis (clamped to 2..64)
  // SAH cost model: cost(node) = traversal + intersect * ceil(N / leaf_block) for a leaf.
  float traversal_cost = 1.0f;
  float intersect_cost = 1.0f;
  // Primitives intersected together: a leaf of N costs intersect * ceil(N /
  // leaf_block). 4 for the wide BVH, whose leaves test four triangles in one
  // float4 operation (build_wide_bvh), 1 for a plain BVH2.
  int leaf_block = 1;
};

// Binned SAH over the three axes (bins on each axis with non-zero centroid
// extent), median split on index order when every centroid coincides. Leaves
// hold at most `max_leaf` primitives. Iterative: no recursion depth limit.
BvhBuild build_bvh(const std::vector<PrimBounds>& prims, int max_leaf = 4);
BvhBuild build_bvh(const std::vector<PrimBounds>& prims, const BvhOptions& options);

// Bounds of a world-space triangle (three xyz points).
PrimBounds triangle_bounds(const float* p0, const float* p1, const float* p2, std::uint32_t ref);

// Object-space box of a quadric (pbrt semantics: sphere [-r,r]^2 x [zmin,zmax],
// disk [-r,r]^2 x {height = zmin}, cylinder [-r,r]^2 x [zmin,zmax]) mapped to
// world space with Arvo's method (|M| times the half extent), then padded by
// a few ulps so rounding in the transform never cuts off a surface point.
// `kind` is PRIM_SPHERE, PRIM_DISK or PRIM_CYLINDER.
PrimBounds quadric_bounds(const Quadric& q, std::uint32_t kind, std::uint32_t ref);

// The 4-wide BVH the kernels traverse (kernels/shared/geometry.h, BvhCell),
// collapsed from a BVH2: a wide node starts from the two children of a BVH2
// inner node and keeps opening the inner child of largest surface area until
// it has four children or only leaves. BVH2 leaves become leaves of
// ceil(count / 4) triangle blocks with the vertices copied in (`positions`:
// xyzw per vertex, as uploaded; may be null when there are no triangles).
// Every primitive of bvh.prims appears in exactly one block lane. Child boxes
// are the BVH2 boxes, so each is inside its parent's. Cells are written depth
// first, each inner node followed by the blocks of its leaf children.
struct WideBvh {
  std::vector<BvhCell> cells;
  int depth = 1;  // inner-node levels on the longest root-to-leaf path
};
WideBvh build_wide_bvh(const BvhBuild& bvh, const float* positions, const std::vector<TriIndex>& tris);

// Tree statistics for tests and logs. sah_cost uses the default BvhOptions cost
// model, relative to the root's surface area.
struct BvhStats {
  int inner = 0, leaves = 0, max_depth = 0, max_leaf_size = 0;
  double sah_cost = 0.0;
};
BvhStats bvh_stats(const BvhBuild& bvh);

}  // namespace tof
