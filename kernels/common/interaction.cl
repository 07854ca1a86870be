// What the shading stage needs at a hit: position, geometric and shading
// normals, the surface record. The point and geometric normal come from
// bvh_hit_surface (barycentric blend, or the quadric re-projected in object
// space: accurate enough for the ray offset); this adds orientation and
// interpolated shading normals.
#ifndef TOF_INTERACTION_CL
#define TOF_INTERACTION_CL
#include "common/bvh.cl"

typedef struct {
  float3 p, ng, ns;
  float3 p_err;  // rounding-error bound of p per component (common/ray_offset.cl)
  uint surface;
} Interaction;

inline Interaction interaction_at(const Scene* g, float3 o, float3 d, float4 h) {
  Interaction it;
  Hit hit;
  hit.t = h.x;
  hit.prim = as_uint(h.y);
  hit.u = h.z;
  hit.v = h.w;
  bvh_hit_surface(g, o, d, &hit, &it.p, &it.ng, &it.p_err);
  uint idx = PRIM_INDEX(hit.prim);
  if (PRIM_KIND(hit.prim) == PRIM_TRIANGLE) {
    TriIndex t = g->tris[idx];
    it.surface = t.surface;
    uint flags = g->surfaces[t.surface].flags;
    if (flags & SURF_HAS_NORMALS) {
      float b1 = h.z, b2 = h.w, b0 = 1.0f - b1 - b2;
      float3 n = b0 * g->normals[t.v[0]].xyz + b1 * g->normals[t.v[1]].xyz + b2 * g->normals[t.v[2]].xyz;
      float l = length(n);
      it.ns = l > 0.0f ? n / l : it.ng;
      // pbrt: the geometric normal follows the shading normal's hemisphere.
      if (dot(it.ng, it.ns) < 0.0f) it.ng = -it.ng;
      return it;
    }
  } else {
    it.surface = g->quadrics[idx].surface;
  }
  if (g->surfaces[it.surface].flags & SURF_REVERSE_ORIENTATION) it.ng = -it.ng;
  it.ns = it.ng;
  return it;
}
#endif
