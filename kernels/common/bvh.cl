// BVH2 traversal over the flattened scene (host/flatten/bvh.h builds it):
// closest hit and any hit, one ray per work-item, device functions only.
//
// Both traversals visit the nearer child first and keep the farther one on a
// private stack together with its entry distance, so a popped node that lies
// beyond the closest hit so far is skipped without touching its box again
// (MEASURED.md: distance ordering doubled the any-hit rate on PoCL).
//
// Box test: slabs with a precomputed inverse direction. Direction components
// below 1e-30 in magnitude are replaced by +-1e-30 before inverting, so the
// inverse stays finite and (lo - o) * inv never forms 0 * inf = NaN. The far
// distance is widened by 1 + 2 gamma(3) (pbrt's robust slab test), so
// rounding never culls a box that the ray grazes or that is flat.
//
// Stack: BVH_STACK_SIZE entries (64). The builder bounds the tree depth so
// that it cannot overflow; a push into a full stack is dropped rather than
// written out of bounds.
//
// Primitive kinds are compiled in by TOF_HAS_TRIANGLES, TOF_HAS_SPHERES,
// TOF_HAS_DISKS, TOF_HAS_CYLINDERS.
#ifndef TOF_BVH_CL
#define TOF_BVH_CL

#include "shared/geometry.h"
#include "common/intersect.cl"

#ifndef BVH_STACK_SIZE
#define BVH_STACK_SIZE 64
#endif
#define BVH_BOX_FAR_SCALE 1.00000036f  // 1 + 2 gamma(3), gamma(n) = n eps / (1 - n eps)

typedef struct {
  __global const BvhNode* nodes;
  __global const uint* prims;      // primitive references in leaf order
  __global const float4* positions;  // triangle vertices, world space (w unused)
  __global const TriIndex* tris;
  __global const Quadric* quadrics;  // spheres, disks and cylinders share one array
#ifdef TOF_TRI_VERTS
  // Optional (-DTOF_TRI_VERTS): the three vertices of the triangle in prims
  // slot i at tri_verts[3 i .. 3 i + 2], in leaf order (host:
  // leaf_order_triangles in host/flatten/bvh.h). Saves the TriIndex
  // indirection and keeps a leaf's triangles in adjacent cache lines.
  __global const float4* tri_verts;
#endif
} SceneGeom;

inline float3 bvh_safe_inverse(float3 d) {
  float3 tiny = copysign((float3)(1e-30f), d);
  return 1.0f / select(d, tiny, fabs(d) < 1e-30f);
}

// min/max as plain compare-and-select (one vminps/vmaxps each): OpenCL's
// fmin/fmax, and PoCL's min/max on floats, add NaN handling that doubled
// the instruction count of the box test. No NaN can arise here (the inverse
// direction is finite).
TOF_HOT float3 bvh_min3(float3 a, float3 b) { return select(b, a, a < b); }
TOF_HOT float3 bvh_max3(float3 a, float3 b) { return select(b, a, a > b); }
TOF_HOT float bvh_minf(float a, float b) { return a < b ? a : b; }
TOF_HOT float bvh_maxf(float a, float b) { return a > b ? a : b; }

// Entry distance of the ray into the node's box, or INFINITY when it misses
// the box within [tmin, tmax]. The box corners are read as two aligned float4
// (the w lanes hold left_first and count, unused here).
TOF_HOT float bvh_box_enter(__global const BvhNode* n, float3 o, float3 inv, float tmin, float tmax) {
  __global const float4* p = (__global const float4*)n;
  float3 lo = p[0].xyz, hi = p[1].xyz;
  float3 t0 = (lo - o) * inv, t1 = (hi - o) * inv;
  float3 tn = bvh_min3(t0, t1), tf = bvh_max3(t0, t1);
  float tnear = bvh_maxf(bvh_maxf(tn.x, tn.y), bvh_maxf(tn.z, tmin));
  float tfar = bvh_minf(bvh_minf(tf.x, tf.y), bvh_minf(tf.z, tmax)) * BVH_BOX_FAR_SCALE;
  return tnear <= tfar ? tnear : INFINITY;
}

// One primitive (reference `ref`, in prims slot `slot`): tmin < t < tmax.
TOF_HOT bool bvh_prim_intersect(const SceneGeom* g, const TriRay* tr, float3 o, float3 d, uint slot,
                               uint ref, float tmin, float tmax, float* t, float* u, float* v) {
  uint kind = PRIM_KIND(ref);
  uint index = PRIM_INDEX(ref);
#ifdef TOF_HAS_TRIANGLES
  if (kind == PRIM_TRIANGLE) {
#ifdef TOF_TRI_VERTS
    __global const float4* tv = g->tri_verts + 3 * slot;
    return tri_intersect_setup(tr, tv[0].xyz, tv[1].xyz, tv[2].xyz, tmin, tmax, t, u, v);
#endif
    TriIndex ti = g->tris[index];
    return tri_intersect_setup(tr, g->positions[ti.v[0]].xyz, g->positions[ti.v[1]].xyz,
                               g->positions[ti.v[2]].xyz, tmin, tmax, t, u, v);
  }
#endif
#if defined(TOF_HAS_SPHERES) || defined(TOF_HAS_DISKS) || defined(TOF_HAS_CYLINDERS)
  return quadric_intersect_range(&g->quadrics[index], kind, o, d, tmin, tmax, t, u, v);
#else
  return false;
#endif
}

inline bool bvh_is_empty(const SceneGeom* g) {
  return g->nodes[0].count == 0 && g->nodes[0].left_first == 0;
}

// Closest hit with tmin < t < tmax. On a hit fills *hit (t, prim reference,
// u, v) and returns true; *hit is untouched otherwise.
inline bool bvh_intersect_closest(const SceneGeom* g, float3 o, float3 d, float tmin, float tmax,
                                  Hit* hit) {
  if (bvh_is_empty(g)) return false;
  const float3 inv = bvh_safe_inverse(d);
  const TriRay tr = tri_ray_setup(o, d);
  uint stack_node[BVH_STACK_SIZE];
  float stack_t[BVH_STACK_SIZE];
  int sp = 0;
  bool found = false;
  uint node = 0;
  while (true) {
    __global const BvhNode* n = &g->nodes[node];
    if (n->count > 0) {
      uint first = (uint)n->left_first, end = first + (uint)n->count;
      for (uint i = first; i < end; ++i) {
        uint ref = g->prims[i];
        float t, u, v;
        if (bvh_prim_intersect(g, &tr, o, d, i, ref, tmin, tmax, &t, &u, &v)) {
          tmax = t;
          hit->t = t;
          hit->prim = ref;
          hit->u = u;
          hit->v = v;
          found = true;
        }
      }
    } else {
      uint left = (uint)n->left_first;
      float tl = bvh_box_enter(&g->nodes[left], o, inv, tmin, tmax);
      float tr_ = bvh_box_enter(&g->nodes[left + 1], o, inv, tmin, tmax);
      uint near_node = left, far_node = left + 1;
      if (tr_ < tl) {
        float s = tl;
        tl = tr_;
        tr_ = s;
        near_node = left + 1;
        far_node = left;
      }
      if (tl != INFINITY) {
        if (tr_ != INFINITY && sp < BVH_STACK_SIZE) {
          stack_node[sp] = far_node;
          stack_t[sp] = tr_;
          ++sp;
        }
        node = near_node;
        continue;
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

// Any hit with tmin < t < tmax (shadow rays).
inline bool bvh_occluded(const SceneGeom* g, float3 o, float3 d, float tmin, float tmax) {
  if (bvh_is_empty(g)) return false;
  const float3 inv = bvh_safe_inverse(d);
  const TriRay tr = tri_ray_setup(o, d);
  uint stack_node[BVH_STACK_SIZE];
  int sp = 0;
  uint node = 0;
  while (true) {
    __global const BvhNode* n = &g->nodes[node];
    if (n->count > 0) {
      uint first = (uint)n->left_first, end = first + (uint)n->count;
      for (uint i = first; i < end; ++i) {
        float t, u, v;
        if (bvh_prim_intersect(g, &tr, o, d, i, g->prims[i], tmin, tmax, &t, &u, &v)) return true;
      }
    } else {
      uint left = (uint)n->left_first;
      float tl = bvh_box_enter(&g->nodes[left], o, inv, tmin, tmax);
      float tr_ = bvh_box_enter(&g->nodes[left + 1], o, inv, tmin, tmax);
      uint near_node = left, far_node = left + 1;
      if (tr_ < tl) {
        float s = tl;
        tl = tr_;
        tr_ = s;
        near_node = left + 1;
        far_node = left;
      }
      if (tl != INFINITY) {
        if (tr_ != INFINITY && sp < BVH_STACK_SIZE) stack_node[sp++] = far_node;
        node = near_node;
        continue;
      }
    }
    if (sp == 0) return false;
    node = stack_node[--sp];
  }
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
#if defined(TOF_HAS_SPHERES) || defined(TOF_HAS_DISKS) || defined(TOF_HAS_CYLINDERS)
  quadric_surface(&g->quadrics[index], kind, o, d, hit->t, p, n_geometric);
#else
  *p = o + hit->t * d;
  *n_geometric = -normalize(d);
#endif
}

#endif
