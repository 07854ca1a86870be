// What the shading stage needs at a hit: position, geometric and shading
// normals, the surface record.
#ifndef TOF_INTERACTION_CL
#define TOF_INTERACTION_CL
#include "common/sampling.cl"
#include "shared/geometry.h"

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
    it.p = o + h.x * d;
    __global const float* w = q->world_to_object;
    float3 po = (float3)(w[0] * it.p.x + w[1] * it.p.y + w[2] * it.p.z + w[3],
                         w[4] * it.p.x + w[5] * it.p.y + w[6] * it.p.z + w[7],
                         w[8] * it.p.x + w[9] * it.p.y + w[10] * it.p.z + w[11]);
    float3 no;
    if (kind == PRIM_SPHERE) no = po;
    else if (kind == PRIM_DISK) no = (float3)(0.0f, 0.0f, 1.0f);
    else no = (float3)(po.x, po.y, 0.0f);
    it.ng = normalize((float3)(w[0] * no.x + w[4] * no.y + w[8] * no.z,
                               w[1] * no.x + w[5] * no.y + w[9] * no.z,
                               w[2] * no.x + w[6] * no.y + w[10] * no.z));
    it.surface = q->surface;
    if (surfaces[q->surface].flags & SURF_REVERSE_ORIENTATION) it.ng = -it.ng;
    it.ns = it.ng;
  }
  return it;
}
#endif
