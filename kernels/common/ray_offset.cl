// Spawning rays from surfaces without self-intersection, as pbrt-v3/v4 do
// (Pharr, Jakob, Humphreys, "Physically Based Rendering", 3rd ed., 3.9):
// every surface point carries a conservative bound on the rounding error of
// its computation, per component; a spawned ray starts that far off the
// surface along the geometric normal (dot(|n|, p_err)), rounded one more
// float away. The bound comes from the numbers that made the point, so the
// offset scales with the scene: a scene scaled by 1e-6 or 1e7 offsets by the
// same fraction of its size, and a light 1e-6 of the scene size behind a
// surface is still behind it.
//
// Error bounds (gamma(n) = n eps / (1 - n eps), eps = 2^-24):
//  * triangles: p = b0 p0 + b1 p1 + b2 p2, error gamma(7) (|b0 p0| + |b1 p1| + |b2 p2|);
//  * quadrics, re-projected onto the surface in object space: sphere
//    gamma(5) |p|, cylinder gamma(3) |(x, y, 0)|, disk 0 (z is set exactly),
//    then through the affine object-to-world M with rounding
//    (1 + gamma(3)) |M| e + gamma(3) (|M| |p| + |t|);
//  * a point known only by its value (stored tofbipath vertices):
//    point_error_estimate, 2^8 ulps of its largest component in every component.
// The triangle test (kernels/common/intersect.cl) has no t error check of
// its own (pbrt's deltaT), so the offset is the largest component of the
// bound (not its projection on the normal), doubled (RAY_OFFSET_ERROR_SCALE).
#ifndef TOF_RAY_OFFSET_CL
#define TOF_RAY_OFFSET_CL

#include "shared/compat.h"  // TOF_HOT
#include "common/float_bits.cl"

#define TOF_GAMMA(n) ((float)(n) * 0x1p-24f / (1.0f - (float)(n) * 0x1p-24f))

#ifndef RAY_OFFSET_ERROR_SCALE
#define RAY_OFFSET_ERROR_SCALE 2.0f
#endif

#undef LW
#define LW 1
#include "common/lanes.h"
#include "common/ray_offset_lanes.cl"  // offset_frame_1, offset_origin_1, tri_point_1

// |M| v for the 3x3 part of a row-major 3x4 affine matrix.
inline float3 abs_xform_vector(__global const float* m, float3 v) {
  return (float3)(fabs(m[0]) * v.x + fabs(m[1]) * v.y + fabs(m[2]) * v.z,
                  fabs(m[4]) * v.x + fabs(m[5]) * v.y + fabs(m[6]) * v.z,
                  fabs(m[8]) * v.x + fabs(m[9]) * v.y + fabs(m[10]) * v.z);
}

// World error of M p_obj given the object-space point and its error.
inline float3 xform_point_error(__global const float* m, float3 p_obj, float3 err_obj) {
  float3 at = fabs((float3)(m[3], m[7], m[11]));
  return (1.0f + TOF_GAMMA(3)) * abs_xform_vector(m, err_obj) +
         TOF_GAMMA(3) * (abs_xform_vector(m, fabs(p_obj)) + at);
}

inline float3 point_error_estimate(float3 p) {
  float3 ap = fabs(p);
  float m = fmax(fmax(ap.x, ap.y), ap.z);
  return (float3)(m * 0x1p-16f);
}

// p: point on the surface with error bound p_err; n_geometric: geometric
// normal (any length, either side); w: direction of the ray to spawn.
// Returns p moved off the surface to the side w points to. A zero bound (a
// point light's position) returns p.
TOF_HOT float3 offset_ray_origin(float3 p, float3 p_err, float3 n_geometric, float3 w) {
  const RayOffset_1 f = offset_frame_1(p_err, n_geometric);
  return offset_origin_1(&f, p, w);
}

// The far end of a shadow ray: a point on a light (or any target surface
// with geometric normal n and error p_err) moved off that surface towards
// `from`. Trace from offset_ray_origin(...) with tmax = 1 along
// (offset_ray_target(...) - origin); with p_err = 0 the ray ends at the point.
TOF_HOT float3 offset_ray_target(float3 p_light, float3 p_err, float3 n_light, float3 from) {
  return offset_ray_origin(p_light, p_err, n_light, from - p_light);
}

#endif
