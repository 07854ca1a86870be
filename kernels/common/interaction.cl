// What the shading stage needs at a hit: position, geometric and shading
// normals, the surface record.
#ifndef TOF_INTERACTION_CL
#define TOF_INTERACTION_CL
#include "common/sampling.cl"
#include "shared/geometry.h"
#include "common/intersect.cl"

typedef struct {
  float3 p, ng, ns;
  uint surface;
} Interaction;

inline Interaction interaction_at(__global const float4* positions, __global const float4* normals,
                                  __global const TriIndex* tris, __global const Quadric* quadrics,
                                  __global const SurfaceInfo* surfaces, float3 o, float3 d,
                                  float4 h) {
  Interaction it;
  uint ref = as_uint(h.y);
  uint kind = PRIM_KIND(ref), idx = PRIM_INDEX(ref);
  if (kind == PRIM_TRIANGLE) {
    TriIndex t = tris[idx];
    float3 p0 = positions[t.v[0]].xyz, p1 = positions[t.v[1]].xyz, p2 = positions[t.v[2]].xyz;
    float b1 = h.z, b2 = h.w, b0 = 1.0f - b1 - b2;
    it.p = b0 * p0 + b1 * p1 + b2 * p2;  // from barycentrics: more accurate than o + t d
    it.ng = normalize(cross(p1 - p0, p2 - p0));
    it.surface = t.surface;
    uint flags = surfaces[t.surface].flags;
    if (flags & SURF_HAS_NORMALS) {
      float3 n = b0 * normals[t.v[0]].xyz + b1 * normals[t.v[1]].xyz + b2 * normals[t.v[2]].xyz;
      float len = length(n);
      it.ns = len > 0.0f ? n / len : it.ng;
      // pbrt: the geometric normal follows the shading normal's hemisphere.
      if (dot(it.ng, it.ns) < 0.0f) it.ng = -it.ng;
    } else {
      if (flags & SURF_REVERSE_ORIENTATION) it.ng = -it.ng;
      it.ns = it.ng;
    }
  } else {
    __global const Quadric* q = &quadrics[idx];
    // In object space, re-projected onto the surface: an accurate point for
    // the ray offset (kernels/common/intersect.cl).
    quadric_surface(q, kind, o, d, h.x, &it.p, &it.ng);
    it.surface = q->surface;
    if (surfaces[q->surface].flags & SURF_REVERSE_ORIENTATION) it.ng = -it.ng;
    it.ns = it.ng;
  }
  return it;
}
#endif
