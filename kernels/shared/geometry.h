// Geometry as the kernels see it: a BVH over primitive references (built as a
// BVH2, traversed as the 4-wide BvhCell array below), triangles in world
// space, analytic quadrics with their transforms.
#ifndef TOF_GEOMETRY_H
#define TOF_GEOMETRY_H
#include "shared/compat.h"

// 32 bytes, two per cache line. Inner node: children at left_first and
// left_first + 1, count == 0. Leaf: prims[left_first .. left_first + count).
typedef struct TOF_ALIGN(16) {
  float lo[3];
  tof_int left_first;
  float hi[3];
  tof_int count;
} BvhNode;
#define TOF_LAYOUT_BvhNode(S, F)                                                 \
  S(BvhNode, 32) F(BvhNode, lo, 0) F(BvhNode, left_first, 12) F(BvhNode, hi, 16) \
  F(BvhNode, count, 28)
TOF_CHECK_LAYOUT(BvhNode)

// The traversed BVH: a 4-wide tree (host/flatten/bvh.h, build_wide_bvh, collapses
// the BVH2 above) stored as one array of 16-byte cells, inner nodes and leaf
// triangle blocks side by side so that a node and the leaves it holds share
// cache lines. Child references are cell offsets tagged with a leaf size:
//   ref = (cell << BVH4_CELL_SHIFT) | blocks
// blocks == 0: an inner node of BVH4_NODE_CELLS cells at `cell`;
// blocks in 1..BVH4_MAX_BLOCKS: a leaf of that many consecutive triangle
// blocks of BVH4_BLOCK_CELLS cells each. The root is the inner node at cell 0.
//
// Inner node, 8 cells = 128 bytes (two cache lines): the four children's box
// coordinates in SoA float4 lanes, so one slab test covers all four children:
//   cell 0 lo.x[4], 1 hi.x[4], 2 lo.y[4], 3 hi.y[4], 4 lo.z[4], 5 hi.z[4],
//   cell 6 child ref[4], cell 7 unused.
// An empty child slot has NaN box corners (the slab test then never reports
// a hit, see kernels/common/bvh.cl) and ref 0.
//
// Triangle block, 10 cells = 160 bytes: up to four primitives as lanes.
//   cells 3 k + a (k = vertex 0..2, a = axis x, y, z): that coordinate of the
//   four triangles' vertex k; cell 9: the four primitive references. A lane
//   holding a quadric has its reference there and NaN vertices; an unused
//   lane has NaN vertices and reference BVH4_NO_PRIM.
typedef struct TOF_ALIGN(16) {
  tof_uint w[4];
} BvhCell;
#define TOF_LAYOUT_BvhCell(S, F)  \
  S(BvhCell, 16) F(BvhCell, w, 0)
TOF_CHECK_LAYOUT(BvhCell)
#define BVH4_CELL_SHIFT 3u
#define BVH4_MAX_BLOCKS 7u
#define BVH4_NODE_CELLS 8u
#define BVH4_BLOCK_CELLS 10u
#define BVH4_NO_PRIM 0xFFFFFFFFu
// Entries of the private traversal stack: a node visit pushes at most three
// and writes four, so a tree of D inner levels needs 3 (D - 1) + 4; the BVH2
// builder keeps D <= 62 and build_wide_bvh checks it.
#ifndef BVH_STACK_SIZE
#define BVH_STACK_SIZE 192
#endif

// Rays per work-item of the packet traversal (kernels/common/bvh.cl): 8 or
// 16 (bench/rays_bench.cpp builds its probe kernels with 8 too). The
// tofpath intersect stages trace TOF_RAYS_PER_ITEM queue entries per
// work-item: BVH_PACKET, or 1 where the packet traversal cannot serve (alpha
// cut-outs). The host decides it once (render/kernel_program.cpp,
// KernelProgram::rays_per_item), passes it as -DTOF_RAYS_PER_ITEM and
// launches by the same number, so kernels and launches cannot disagree.
#ifndef BVH_PACKET
#define BVH_PACKET 16
#endif

// A primitive reference: kind in the top 3 bits, index in the rest.
#define PRIM_TRIANGLE 0u
#define PRIM_SPHERE 1u
#define PRIM_DISK 2u
#define PRIM_CYLINDER 3u
#define PRIM_KIND_SHIFT 29u
#define PRIM_INDEX_MASK 0x1FFFFFFFu
#define PRIM_MAKE(kind, index) (((kind) << PRIM_KIND_SHIFT) | (index))
#define PRIM_KIND(ref) ((ref) >> PRIM_KIND_SHIFT)
#define PRIM_INDEX(ref) ((ref) & PRIM_INDEX_MASK)

// Triangle: three indices into the vertex arrays and the surface it belongs to.
typedef struct TOF_ALIGN(16) {
  tof_uint v[3];
  tof_uint surface;  // index into SurfaceInfo
} TriIndex;
#define TOF_LAYOUT_TriIndex(S, F)                            \
  S(TriIndex, 16) F(TriIndex, v, 0) F(TriIndex, surface, 12)
TOF_CHECK_LAYOUT(TriIndex)

// Analytic quadric in its object space (pbrt's sphere, disk, cylinder).
// Row-major 3x4 affine transforms.
typedef struct TOF_ALIGN(16) {
  float object_to_world[12];
  float world_to_object[12];
  float radius;        // sphere, disk (outer), cylinder
  float zmin, zmax;    // sphere, cylinder; disk: zmin = height
  float phimax;        // radians
  float inner_radius;  // disk
  tof_uint surface;
  tof_uint pad[2];
} Quadric;
#define TOF_LAYOUT_Quadric(S, F)                                                             \
  S(Quadric, 128) F(Quadric, object_to_world, 0) F(Quadric, world_to_object, 48)             \
  F(Quadric, radius, 96) F(Quadric, zmin, 100) F(Quadric, zmax, 104) F(Quadric, phimax, 108) \
  F(Quadric, inner_radius, 112) F(Quadric, surface, 116) F(Quadric, pad, 120)
TOF_CHECK_LAYOUT(Quadric)

// What a hit needs to know about the surface a primitive belongs to.
// Alpha cut-outs (triangle meshes' "alpha" and pbrt-v3's "shadowalpha", float
// textures; kernels/common/alpha.cl): a hit where the texture is exactly 0 is
// no hit. SURF_ALPHA: every ray tests `alpha`; SURF_SHADOW_ALPHA: shadow rays
// also test "shadowalpha". `alpha` is the root of the one texture tree in
// tex_nodes, or with both flags a TEX_PAIR node whose child[0] is the alpha
// tree and child[1] the shadowalpha tree. Compiled in by TOF_HAS_ALPHA.
#define SURF_REVERSE_ORIENTATION 1u
#define SURF_HAS_NORMALS 2u
#define SURF_HAS_UV 4u
#define SURF_ALPHA 8u
#define SURF_SHADOW_ALPHA 16u
typedef struct TOF_ALIGN(16) {
  tof_uint material;
  tof_int area_light;  // index into lights, -1 if none
  tof_uint flags;
  tof_int alpha;       // texture root (see above); -1 without SURF_ALPHA / SURF_SHADOW_ALPHA
} SurfaceInfo;
#define TOF_LAYOUT_SurfaceInfo(S, F)                                           \
  S(SurfaceInfo, 16) F(SurfaceInfo, material, 0) F(SurfaceInfo, area_light, 4) \
  F(SurfaceInfo, flags, 8) F(SurfaceInfo, alpha, 12)
TOF_CHECK_LAYOUT(SurfaceInfo)

// Closest hit: distance along the (unnormalised) direction and the primitive's
// parametric coordinates (barycentrics b1, b2 for triangles; object-space
// phi and z-fraction for quadrics).
typedef struct {
  float t;
  tof_uint prim;
  float u, v;
} Hit;
#define TOF_LAYOUT_Hit(S, F)                                         \
  S(Hit, 16) F(Hit, t, 0) F(Hit, prim, 4) F(Hit, u, 8) F(Hit, v, 12)
TOF_CHECK_LAYOUT(Hit)
#endif
