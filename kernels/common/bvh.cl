// BVH traversal over the flattened scene: closest hit and any hit, one ray per
// work-item, device functions only. The tree is the 4-wide BvhCell array of
// kernels/shared/geometry.h (host/flatten/bvh.h, build_wide_bvh, writes it).
//
// PoCL does not vectorise a branchy per-ray loop across work-items, so the
// SIMD is written out within the ray (BENCHMARKS.md, "Ray throughput"): one
// float4 slab test covers a node's four children, one float4 watertight test
// (tri_intersect4) a leaf block's four triangles.
//
// Order: when a ray enters one child, it goes there directly; when it enters
// several, they are sorted by entry distance with a four-lane sorting network
// and written to the stack in one go, farthest first, and the nearest is
// visited next. A popped node that lies beyond the
// closest hit so far is skipped without touching its box again (MEASURED.md:
// distance ordering doubled the any-hit rate on PoCL).
//
// Box test: slabs with a precomputed inverse direction. Direction components
// below 1e-30 in magnitude are replaced by +-1e-30 before inverting, so the
// inverse stays finite and (lo - o) * inv never forms 0 * inf = NaN. The far
// distance is widened by 1 + 2 gamma(3) (pbrt's robust slab test), so
// rounding never culls a box that the ray grazes or that is flat. An empty
// child slot has NaN corners: every min/max below is (a < b ? a : b) or
// (a > b ? a : b), which returns b when either is NaN, and the NaN-carrying
// operand is always b, so the slot's entry distance is NaN and `tn <= tf`
// rejects it.
//
// Stack: BVH_STACK_SIZE entries (kernels/shared/geometry.h); build_wide_bvh
// refuses a tree deep enough to overflow it.
//
// Primitive kinds are compiled in by TOF_HAS_TRIANGLES, TOF_HAS_SPHERES,
// TOF_HAS_DISKS, TOF_HAS_CYLINDERS; alpha cut-outs on triangles by
// TOF_HAS_ALPHA (a rejected candidate is skipped and traversal goes on).
#ifndef TOF_BVH_CL
#define TOF_BVH_CL

#include "shared/geometry.h"
#include "common/intersect.cl"
#include "shared/texture_types.h"  // TexNode, for the alpha test

#define BVH_BOX_FAR_SCALE 1.00000036f  // 1 + 2 gamma(3), gamma(n) = n eps / (1 - n eps)
#define BVH4_BLOCKS_MASK ((1u << BVH4_CELL_SHIFT) - 1u)

#if defined(TOF_HAS_SPHERES) || defined(TOF_HAS_DISKS) || defined(TOF_HAS_CYLINDERS)
#define BVH_HAS_QUADRICS 1
#endif

typedef struct {
  __global const float4* nodes;      // BvhCell array: 4-wide nodes and triangle blocks
  __global const uint* prims;        // primitive references in BVH2 leaf order (host side)
  __global const float4* positions;  // triangle vertices, world space (w unused)
  __global const TriIndex* tris;
  __global const Quadric* quadrics;  // spheres, disks and cylinders share one array
#ifdef TOF_HAS_ALPHA
  // What the alpha test (kernels/common/alpha.cl) reads.
  __global const SurfaceInfo* surfaces;
  __global const float2* uvs;
  __global const TexNode* tex_nodes;
  __global const float* tex_data;
  __global const float* spectra;
#endif
} SceneGeom;

#ifdef TOF_HAS_ALPHA
// Defined in kernels/common/alpha.cl, which every kernel that traverses
// includes: true when the triangle `ref`'s alpha texture (shadow: or its
// shadowalpha texture) is exactly 0 at barycentrics (b1, b2).
bool alpha_rejects(const SceneGeom* g, uint ref, float b1, float b2, bool shadow);
#endif

inline float3 bvh_safe_inverse(float3 d) {
  float3 tiny = copysign((float3)(1e-30f), d);
  return 1.0f / select(d, tiny, fabs(d) < 1e-30f);
}

// min/max as plain compare-and-select (one vminps/vmaxps each): OpenCL's
// fmin/fmax add NaN handling that doubled the instruction count of the box
// test. Both return b when a or b is NaN (the empty-slot rule above).
TOF_HOT float4 bvh_min4(float4 a, float4 b) { return select(b, a, a < b); }
TOF_HOT float4 bvh_max4(float4 a, float4 b) { return select(b, a, a > b); }
TOF_HOT float bvh_minf(float a, float b) { return a < b ? a : b; }

// One compare-exchange stage of the descending sort: lanes in `low` keep the
// larger of (key, partner key), the others the smaller; the payload follows.
TOF_HOT void bvh_sort_stage(float4* key, uint4* ref, float4 pkey, uint4 pref, int4 low) {
  int4 take = select(pkey < *key, pkey > *key, low);
  *key = select(*key, pkey, take);
  *ref = select(*ref, pref, take);
}
// Sorts the four (key, ref) lanes by descending key (network (0,1)(2,3),
// (0,2)(1,3), (1,2)).
TOF_HOT void bvh_sort4_desc(float4* key, uint4* ref) {
  bvh_sort_stage(key, ref, (*key).yxwz, (*ref).yxwz, (int4)(-1, 0, -1, 0));
  bvh_sort_stage(key, ref, (*key).zwxy, (*ref).zwxy, (int4)(-1, -1, 0, 0));
  bvh_sort_stage(key, ref, (*key).xzyw, (*ref).xzyw, (int4)(0, -1, 0, 0));
}

// The ray as the traversal needs it: origin and inverse direction for the
// slab tests, the watertight set-up for the triangle blocks.
typedef struct {
  float3 o, d, inv;
  Tri4Ray tr;
} BvhRay;

// Traversal shared by both queries; any_hit is a constant at each call site,
// so the compiler keeps one specialised loop per query. Closest: fills *hit on
// every closer hit and returns whether there was one. Any hit: returns true
// at the first hit, *hit untouched.
TOF_HOT bool bvh_traverse(const SceneGeom* g, float3 o, float3 d, float tmin, float tmax,
                          const bool any_hit, Hit* hit) {
  BvhRay r;
  r.o = o;
  r.d = d;
  r.inv = bvh_safe_inverse(d);
  r.tr = tri4_ray_setup(o, d);
  uint stack_node[BVH_STACK_SIZE];
  float stack_t[BVH_STACK_SIZE];
  int sp = 0;
  bool found = false;
  uint node = 0u;  // the root: the inner node at cell 0
  while (true) {
    if ((node & BVH4_BLOCKS_MASK) == 0u) {
      __global const float4* n = g->nodes + (node >> BVH4_CELL_SHIFT);
      float4 t0 = (n[0] - r.o.x) * r.inv.x, t1 = (n[1] - r.o.x) * r.inv.x;
      float4 tnx = bvh_min4(t0, t1), tfx = bvh_max4(t0, t1);
      t0 = (n[2] - r.o.y) * r.inv.y;
      t1 = (n[3] - r.o.y) * r.inv.y;
      float4 tny = bvh_min4(t0, t1), tfy = bvh_max4(t0, t1);
      t0 = (n[4] - r.o.z) * r.inv.z;
      t1 = (n[5] - r.o.z) * r.inv.z;
      float4 tnz = bvh_min4(t0, t1), tfz = bvh_max4(t0, t1);
      float4 tn = bvh_max4((float4)(tmin), bvh_max4(tnx, bvh_max4(tny, tnz)));
      float4 tf = bvh_min4((float4)(tmax), bvh_min4(tfx, bvh_min4(tfy, tfz))) * BVH_BOX_FAR_SCALE;
      int4 entered = tn <= tf;
      int count = -(entered.x + entered.y + entered.z + entered.w);
      if (count == 1) {  // one child entered (the common case): no sort, no stack
        uint4 only = as_uint4(n[6]) & as_uint4(entered);
        node = only.x | only.y | only.z | only.w;
        continue;
      }
      if (count > 1) {
        // Write all four lanes, farthest first (missed lanes sort last and
        // lie above the new top), then visit the nearest.
        float4 key = select((float4)(-INFINITY), tn, entered);
        uint4 ref = as_uint4(n[6]);
        bvh_sort4_desc(&key, &ref);
        vstore4(key, 0, stack_t + sp);
        vstore4(ref, 0, stack_node + sp);
        sp += count - 1;
        node = stack_node[sp];
        continue;
      }
    } else {
      __global const float4* blk = g->nodes + (node >> BVH4_CELL_SHIFT);
      uint blocks = node & BVH4_BLOCKS_MASK;
      for (uint b = 0; b < blocks; ++b, blk += BVH4_BLOCK_CELLS) {
#ifdef TOF_HAS_TRIANGLES
        float4 t4, u4, v4;
        int4 ok = tri_intersect4(&r.tr, blk, tmin, tmax, &t4, &u4, &v4);
#ifdef TOF_HAS_ALPHA
        // Cut-outs: candidates nearest first; one the alpha texture rejects
        // is dropped and the next one tried, as if its triangle were absent.
        while (any(ok)) {
          float4 tc = select((float4)(INFINITY), t4, ok);
          float m = bvh_minf(bvh_minf(tc.x, tc.y), bvh_minf(tc.z, tc.w));
          int lane = tc.x == m ? 0 : (tc.y == m ? 1 : (tc.z == m ? 2 : 3));
          uint4 refs = as_uint4(blk[9]);
          if (alpha_rejects(g, refs[lane], u4[lane], v4[lane], any_hit)) {
            ok = select(ok, (int4)(0), (int4)(0, 1, 2, 3) == (int4)(lane));
            continue;
          }
          if (any_hit) return true;
          tmax = m;
          hit->t = m;
          hit->prim = refs[lane];
          hit->u = u4[lane];
          hit->v = v4[lane];
          found = true;
          break;
        }
#else
        if (any(ok)) {
          if (any_hit) return true;
          // The nearest lane; on a tie the first, as a sequential loop would.
          float4 tc = select((float4)(INFINITY), t4, ok);
          float m = bvh_minf(bvh_minf(tc.x, tc.y), bvh_minf(tc.z, tc.w));
          int lane = tc.x == m ? 0 : (tc.y == m ? 1 : (tc.z == m ? 2 : 3));
          uint4 refs = as_uint4(blk[9]);
          tmax = m;
          hit->t = m;
          hit->prim = refs[lane];
          hit->u = u4[lane];
          hit->v = v4[lane];
          found = true;
        }
#endif
#endif
#ifdef BVH_HAS_QUADRICS
        uint4 refs = as_uint4(blk[9]);
        uint4 kind = refs >> PRIM_KIND_SHIFT;
        int4 quadric = (kind >= PRIM_SPHERE) & (kind <= PRIM_CYLINDER);
        if (any(quadric)) {
          for (int lane = 0; lane < 4; ++lane) {
            if (!quadric[lane]) continue;
            uint ref = refs[lane];
            float t, u, v;
            if (quadric_intersect_range(&g->quadrics[PRIM_INDEX(ref)], PRIM_KIND(ref), o, d, tmin,
                                        tmax, &t, &u, &v)) {
              if (any_hit) return true;
              tmax = t;
              hit->t = t;
              hit->prim = ref;
              hit->u = u;
              hit->v = v;
              found = true;
            }
          }
        }
#endif
      }
    }
    // Pop the nearest pending node that can still hold a closer hit.
    while (true) {
      if (sp == 0) return found;
      --sp;
      if (stack_t[sp] < tmax) break;
    }
    node = stack_node[sp];
  }
}

// Closest hit with tmin < t < tmax. On a hit fills *hit (t, prim reference,
// u, v) and returns true; *hit is untouched otherwise.
inline bool bvh_intersect_closest(const SceneGeom* g, float3 o, float3 d, float tmin, float tmax,
                                  Hit* hit) {
  return bvh_traverse(g, o, d, tmin, tmax, false, hit);
}

// Any hit with tmin < t < tmax (shadow rays).
inline bool bvh_occluded(const SceneGeom* g, float3 o, float3 d, float tmin, float tmax) {
  Hit unused;
  return bvh_traverse(g, o, d, tmin, tmax, true, &unused);
}

// World-space surface point and unit geometric normal of a hit found with
// origin o and direction d. Triangles: the point is the barycentric blend of
// the vertices (accurate enough for offset_ray_origin), the normal is
// cross(p1 - p0, p2 - p0) (the winding's side; flip by SurfaceInfo as needed).
// Quadrics: see quadric_surface.
inline void bvh_hit_surface(const SceneGeom* g, float3 o, float3 d, const Hit* hit, float3* p,
                            float3* n_geometric) {
  uint kind = PRIM_KIND(hit->prim);
  uint index = PRIM_INDEX(hit->prim);
#ifdef TOF_HAS_TRIANGLES
  if (kind == PRIM_TRIANGLE) {
    TriIndex ti = g->tris[index];
    float3 p0 = g->positions[ti.v[0]].xyz, p1 = g->positions[ti.v[1]].xyz,
           p2 = g->positions[ti.v[2]].xyz;
    *p = (1.0f - hit->u - hit->v) * p0 + hit->u * p1 + hit->v * p2;
    *n_geometric = normalize(cross(p1 - p0, p2 - p0));
    return;
  }
#endif
#ifdef BVH_HAS_QUADRICS
  quadric_surface(&g->quadrics[index], kind, o, d, hit->t, p, n_geometric);
#else
  *p = o + hit->t * d;
  *n_geometric = -normalize(d);
#endif
}

#endif
