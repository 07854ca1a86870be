// Light sampling. Every light returns a point to connect to (so the record
// carries a real path length) and the geometric factor of that connection.
// Distant and infinite lights have no finite point: the connection segment is
// not counted in the path length (an unmodulated source at infinity, such as
// sunlight, adds to the bin of the camera-side length).
#ifndef TOF_LIGHT_CL
#define TOF_LIGHT_CL
#include "common/sampling.cl"

typedef struct {
  float3 point;     // where the shadow ray ends
  float3 wi;        // unit direction from p to the light
  float dist;       // |point - p|, the shadow ray's extent
  float seg_len;    // length added to the path (0 for lights at infinity)
  float factor;     // G / pdf (cosines at the light, 1/d^2, 1/pdf(area))
  uint spectrum;
} LightSample;

inline float3 tri_vertex(__global const float4* positions, uint i) {
  return positions[i].xyz;
}

// Picks a light by power with u.z and samples it; false when it cannot reach p.
inline bool light_sample(__global const Light* lights, __global const float* light_cdf,
                         uint num_lights, __global const float4* positions,
                         __global const TriIndex* tris, __global const Quadric* quadrics,
                         __global const SurfaceInfo* surfaces, float scene_radius, float3 p,
                         float4 u, LightSample* ls) {
  if (num_lights == 0) return false;
  uint lo = 0, hi = num_lights - 1;
  while (lo < hi) {  // first cdf entry > u.z
    uint mid = (lo + hi) / 2;
    if (light_cdf[mid] > u.z) hi = mid; else lo = mid + 1;
  }
  uint li = lo;
  float prev = li > 0 ? light_cdf[li - 1] : 0.0f;
  float p_select = light_cdf[li] - prev;
  if (p_select <= 0.0f) return false;
  __global const Light* L = &lights[li];
  ls->spectrum = L->spectrum;
  if (L->type == LIGHT_POINT || L->type == LIGHT_SPOT) {
    float3 lp = (float3)(L->pos[0], L->pos[1], L->pos[2]);
    float3 d = lp - p;
    float d2 = dot(d, d);
    if (d2 <= 0.0f) return false;
    float dist = sqrt(d2);
    ls->point = lp;
    ls->wi = d / dist;
    ls->dist = dist;
    ls->seg_len = dist;
    float falloff = 1.0f;
    if (L->type == LIGHT_SPOT) {
      float3 sd = (float3)(L->dir[0], L->dir[1], L->dir[2]);
      float c = dot(-ls->wi, sd);
      if (c < L->cos_total) return false;
      if (c < L->cos_falloff) {
        float delta = (c - L->cos_total) / (L->cos_falloff - L->cos_total);
        falloff = delta * delta * delta * delta;
      }
    }
    ls->factor = falloff / d2 / p_select;
    return true;
  }
  if (L->type == LIGHT_DISTANT) {
    float3 dir = (float3)(L->dir[0], L->dir[1], L->dir[2]);
    ls->wi = -dir;
    ls->dist = 2.0f * scene_radius;
    ls->point = p + ls->wi * ls->dist;
    ls->seg_len = 0.0f;
    ls->factor = 1.0f / p_select;
    return true;
  }
  if (L->type == LIGHT_INFINITE) {
    float3 w = uniform_sphere((float2)(u.x, u.y));
    ls->wi = w;
    ls->dist = 2.0f * scene_radius;
    ls->point = p + w * ls->dist;
    ls->seg_len = 0.0f;
    ls->factor = 4.0f * TOF_PI / p_select;
    return true;
  }
  // Area light: a uniform point on the primitive.
  uint kind = PRIM_KIND(L->prim), idx = PRIM_INDEX(L->prim);
  float3 lp, ln;
  uint surface;
  if (kind == PRIM_TRIANGLE) {
    TriIndex t = tris[idx];
    float3 p0 = tri_vertex(positions, t.v[0]), p1 = tri_vertex(positions, t.v[1]),
           p2 = tri_vertex(positions, t.v[2]);
    float su = sqrt(u.x);
    float b0 = 1.0f - su, b1 = u.y * su;
    lp = b0 * p0 + b1 * p1 + (1.0f - b0 - b1) * p2;
    ln = normalize(cross(p1 - p0, p2 - p0));
    surface = t.surface;
  } else {
    __global const Quadric* q = &quadrics[idx];
    float3 po, no;
    if (kind == PRIM_SPHERE) {
      no = uniform_sphere((float2)(u.x, u.y));
      po = q->radius * no;
    } else {  // disk
      float2 dd = concentric_disk((float2)(u.x, u.y)) * q->radius;
      po = (float3)(dd.x, dd.y, q->zmin);
      no = (float3)(0.0f, 0.0f, 1.0f);
    }
    __global const float* m = q->object_to_world;
    lp = (float3)(m[0] * po.x + m[1] * po.y + m[2] * po.z + m[3],
                  m[4] * po.x + m[5] * po.y + m[6] * po.z + m[7],
                  m[8] * po.x + m[9] * po.y + m[10] * po.z + m[11]);
    // Normals transform with the inverse transpose.
    __global const float* w = q->world_to_object;
    ln = normalize((float3)(w[0] * no.x + w[4] * no.y + w[8] * no.z,
                            w[1] * no.x + w[5] * no.y + w[9] * no.z,
                            w[2] * no.x + w[6] * no.y + w[10] * no.z));
    surface = q->surface;
  }
  if (surfaces[surface].flags & SURF_REVERSE_ORIENTATION) ln = -ln;
  float3 d = lp - p;
  float d2 = dot(d, d);
  if (d2 <= 0.0f) return false;
  float dist = sqrt(d2);
  float3 wi = d / dist;
  float cos_l = dot(ln, -wi);
  if (L->flags & LIGHT_TWOSIDED) cos_l = fabs(cos_l);
  if (cos_l <= 0.0f) return false;
  ls->point = lp;
  ls->wi = wi;
  ls->dist = dist;
  ls->seg_len = dist;
  ls->factor = cos_l * L->area / d2 / p_select;
  return true;
}
#endif
