// Ray/primitive intersection: watertight triangles and pbrt's analytic
// quadrics (sphere, disk, cylinder). Device functions only, no __kernel.
//
// Triangles: Woop, Benthin, Wald 2013, "Watertight Ray/Triangle
// Intersection" (JCGT 2(1)), written once for vectors of lanes in
// common/tri_lanes.cl (tri_intersect4 below; the packet traversal's
// pk_tri_intersect in common/bvh.cl). The ray is mapped to a space where it runs along
// +z from the origin; the three 2D edge functions are then evaluated with the
// same float operations for an edge whichever triangle it belongs to, so a
// ray through a shared edge or vertex hits at least one of the triangles.
// Two things keep that property:
//   * the edge functions are computed without fused multiply-add (a*b - c*d
//     must equal -(c*d - a*b) bit for bit): FP_CONTRACT is off there, and the
//     products are separate statements. Do not build with -cl-mad-enable or
//     -cl-fast-relaxed-math;
//   * an edge function that rounds to exactly 0 is recomputed in double where
//     the device has fp64 (TOF_HAS_FP64, on by default when cl_khr_fp64 is
//     defined; -DTOF_NO_FP64 turns it off).
//
// Quadrics are intersected in object space (world_to_object), with the
// numerically stable quadratic of Haines et al., "Precision Improvements for
// Ray/Sphere Intersection" (Ray Tracing Gems, ch. 7): the discriminant is
// formed from the distance of the line to the centre, and the roots as
// q / a and c / q. Partial shapes follow pbrt-v3: a sphere clipped to
// [zmin, zmax] and phi <= phimax, a disk at z = height (Quadric.zmin) with
// inner_radius <= r <= radius, a cylinder with zmin <= z <= zmax.
//
// Parametric coordinates returned for a hit (Hit.u, Hit.v):
//   triangle: barycentrics b1, b2 (p = (1 - b1 - b2) p0 + b1 p1 + b2 p2)
//   sphere, cylinder: u = phi in [0, phimax] (radians), v = (z - zmin) / (zmax - zmin)
//   disk: u = phi, v = (radius - r) / (radius - inner_radius)  (pbrt's v)
//
// All tests accept tmin < t < tmax (t along the unnormalised direction).
#ifndef TOF_INTERSECT_CL
#define TOF_INTERSECT_CL

#include "shared/geometry.h"
#include "common/ray_offset.cl"
#include "common/xform.cl"

#if defined(cl_khr_fp64) && !defined(TOF_NO_FP64) && !defined(TOF_HAS_FP64)
#define TOF_HAS_FP64 1
#endif
#ifdef TOF_HAS_FP64
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
#endif

#define TOF_TWO_PI 6.283185307179586f

// --- triangles -------------------------------------------------------------

// The ray's set-up for the watertight test. kz is the dominant axis of d;
// the other two axes follow cyclically (kx = kz + 1, ky = kz + 2 mod 3). The
// paper also swaps kx and ky when d[kz] < 0 to keep the winding; this test is
// two-sided, so only the sign of the edge functions changes and we skip it.
typedef struct {
  int kx, ky, kz;
  float ox, oy, oz;  // the origin, permuted
  float sx, sy, sz;  // the shear
} Tri4Ray;

// The cyclic permutation that puts axis kz last.
TOF_HOT float3 tri_permute(float3 v, int kz) {
  return kz == 2 ? v : (kz == 0 ? v.yzx : v.zxy);
}

inline Tri4Ray tri4_ray_setup(float3 o, float3 d) {
  Tri4Ray r;
  float3 ad = fabs(d);
  r.kz = (ad.x > ad.y && ad.x > ad.z) ? 0 : (ad.y > ad.z ? 1 : 2);
  r.kx = r.kz == 2 ? 0 : r.kz + 1;
  r.ky = r.kx == 2 ? 0 : r.kx + 1;
  float3 pd = tri_permute(d, r.kz);
  r.sz = 1.0f / pd.z;
  r.sx = pd.x * r.sz;
  r.sy = pd.y * r.sz;
  float3 po = tri_permute(o, r.kz);
  r.ox = po.x;
  r.oy = po.y;
  r.oz = po.z;
  return r;
}

// The test on vectors of lanes (common/tri_lanes.cl), four lanes here.
#define TRI_N 4
#define TRI_NAME tri_lanes4
#include "common/tri_lanes.cl"

// One ray against the four triangles of a BVH leaf block (kernels/shared/geometry.h):
// the block holds vertex k's axis a for the four lanes at blk[3 k + a]; the
// permutation is per ray, so it only chooses which cells to load. Returns the
// lanes that hit (-1) with tmin < t < tmax, and t and the barycentrics of p1
// and p2 per lane.
TOF_HOT int4 tri_intersect4(const Tri4Ray* r, __global const float4* blk, float tmin, float tmax,
                            float4* t, float4* b1, float4* b2) {
  float4 a_x = blk[r->kx] - r->ox, a_y = blk[r->ky] - r->oy, a_z = blk[r->kz] - r->oz;
  float4 b_x = blk[3 + r->kx] - r->ox, b_y = blk[3 + r->ky] - r->oy, b_z = blk[3 + r->kz] - r->oz;
  float4 c_x = blk[6 + r->kx] - r->ox, c_y = blk[6 + r->ky] - r->oy, c_z = blk[6 + r->kz] - r->oz;
  return tri_lanes4(a_x, a_y, a_z, b_x, b_y, b_z, c_x, c_y, c_z, (float4)(r->sx), (float4)(r->sy),
                    (float4)(r->sz), (float4)(tmin), (float4)(tmax), t, b1, b2);
}

// --- quadrics --------------------------------------------------------------

inline float quadric_phi(float x, float y) {
  float phi = atan2(y, x);
  return phi < 0.0f ? phi + TOF_TWO_PI : phi;
}

// Roots of a t^2 + 2 hb t + c = 0 where the reduced discriminant hb^2 - a c
// is given as `disc` (computed stably by the caller). t0 <= t1.
inline bool quadric_roots(float a, float hb, float c, float disc, float* t0, float* t1) {
  if (!(disc >= 0.0f) || a == 0.0f) return false;
  float root = sqrt(disc);
  float q = -(hb + copysign(root, hb));
  float r0 = q / a;
  float r1 = q != 0.0f ? c / q : r0;
  *t0 = fmin(r0, r1);
  *t1 = fmax(r0, r1);
  return true;
}

#ifdef TOF_HAS_SPHERES
inline bool sphere_intersect(__global const Quadric* q, float3 o, float3 d, float tmin, float tmax,
                             float* t, float* u, float* v) {
  float r = q->radius;
  float a = dot(d, d), hb = dot(o, d), c = dot(o, o) - r * r;
  // hb^2 - a c = a (r^2 - |o - (hb/a) d|^2): no cancellation between hb^2 and a c.
  float3 f = o - (hb / a) * d;
  float lf = length(f);
  float disc = a * (r - lf) * (r + lf);
  float t0, t1;
  if (!quadric_roots(a, hb, c, disc, &t0, &t1)) return false;
  if (t0 >= tmax || t1 <= tmin) return false;
  for (int i = 0; i < 2; ++i) {
    float th = i == 0 ? t0 : t1;
    if (!(th > tmin && th < tmax)) continue;
    float3 p = o + th * d;
    p *= r / length(p);  // back onto the surface
    if (p.x == 0.0f && p.y == 0.0f) p.x = 1e-5f * r;
    float phi = quadric_phi(p.x, p.y);
    if ((q->zmin > -r && p.z < q->zmin) || (q->zmax < r && p.z > q->zmax) || phi > q->phimax)
      continue;
    *t = th;
    *u = phi;
    *v = (p.z - q->zmin) / (q->zmax - q->zmin);
    return true;
  }
  return false;
}
#endif

#ifdef TOF_HAS_DISKS
inline bool disk_intersect(__global const Quadric* q, float3 o, float3 d, float tmin, float tmax,
                           float* t, float* u, float* v) {
  float h = q->zmin;
  if (d.z == 0.0f) return false;
  float th = (h - o.z) / d.z;
  if (!(th > tmin && th < tmax)) return false;
  float px = o.x + th * d.x, py = o.y + th * d.y;
  float r2 = px * px + py * py;
  float ri = q->inner_radius;
  if (r2 > q->radius * q->radius || r2 < ri * ri) return false;
  float phi = quadric_phi(px, py);
  if (phi > q->phimax) return false;
  *t = th;
  *u = phi;
  *v = (q->radius - sqrt(r2)) / (q->radius - ri);
  return true;
}
#endif

#ifdef TOF_HAS_CYLINDERS
inline bool cylinder_intersect(__global const Quadric* q, float3 o, float3 d, float tmin,
                               float tmax, float* t, float* u, float* v) {
  float r = q->radius;
  float2 o2 = o.xy, d2 = d.xy;
  float a = dot(d2, d2);
  if (a == 0.0f) return false;
  float hb = dot(o2, d2), c = dot(o2, o2) - r * r;
  float2 f = o2 - (hb / a) * d2;
  float lf = length(f);
  float disc = a * (r - lf) * (r + lf);
  float t0, t1;
  if (!quadric_roots(a, hb, c, disc, &t0, &t1)) return false;
  if (t0 >= tmax || t1 <= tmin) return false;
  for (int i = 0; i < 2; ++i) {
    float th = i == 0 ? t0 : t1;
    if (!(th > tmin && th < tmax)) continue;
    float3 p = o + th * d;
    float rh = length(p.xy);
    if (rh > 0.0f) p.xy *= r / rh;
    float phi = quadric_phi(p.x, p.y);
    if (p.z < q->zmin || p.z > q->zmax || phi > q->phimax) continue;
    *t = th;
    *u = phi;
    *v = (p.z - q->zmin) / (q->zmax - q->zmin);
    return true;
  }
  return false;
}
#endif

// Any quadric kind; o and d in world space. Kinds not compiled in never hit.
inline bool quadric_intersect_range(__global const Quadric* q, uint kind, float3 o, float3 d,
                                    float tmin, float tmax, float* t, float* u, float* v) {
  float3 oo = xform_point(q->world_to_object, o);
  float3 od = xform_vector(q->world_to_object, d);
#ifdef TOF_HAS_SPHERES
  if (kind == PRIM_SPHERE) return sphere_intersect(q, oo, od, tmin, tmax, t, u, v);
#endif
#ifdef TOF_HAS_DISKS
  if (kind == PRIM_DISK) return disk_intersect(q, oo, od, tmin, tmax, t, u, v);
#endif
#ifdef TOF_HAS_CYLINDERS
  if (kind == PRIM_CYLINDER) return cylinder_intersect(q, oo, od, tmin, tmax, t, u, v);
#endif
  return false;
}
inline bool quadric_intersect(__global const Quadric* q, uint kind, float3 o, float3 d, float tmax,
                              float* t, float* u, float* v) {
  return quadric_intersect_range(q, kind, o, d, 0.0f, tmax, t, u, v);
}

// Surface point and geometric normal (world space, unit length, pointing out
// of the object as pbrt defines it before ReverseOrientation) of a quadric
// hit at distance t. The point is recomputed in object space and projected
// back onto the surface, which is more accurate than o + t d.
inline void quadric_surface(__global const Quadric* q, uint kind, float3 o, float3 d, float t,
                            float3* p_world, float3* n_world, float3* p_err) {
  float3 oo = xform_point(q->world_to_object, o);
  float3 od = xform_vector(q->world_to_object, d);
  float3 p = oo + t * od;
  float3 n, e;
  if (kind == PRIM_DISK) {
    p.z = q->zmin;
    n = (float3)(0.0f, 0.0f, 1.0f);
    e = (float3)(0.0f);
  } else if (kind == PRIM_CYLINDER) {
    float rh = length(p.xy);
    if (rh > 0.0f) p.xy *= q->radius / rh;
    n = (float3)(p.x, p.y, 0.0f);
    e = TOF_GAMMA(3) * fabs((float3)(p.x, p.y, 0.0f));
  } else {
    p *= q->radius / length(p);
    n = p;
    e = TOF_GAMMA(5) * fabs(p);
  }
  *p_world = xform_point(q->object_to_world, p);
  *p_err = xform_point_error(q->object_to_world, p, e);
  *n_world = normalize(xform_normal(q->world_to_object, n));
}

#endif
