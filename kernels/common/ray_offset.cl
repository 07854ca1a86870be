// Spawning rays from surfaces without self-intersection: Wächter and Binder,
// "A Fast and Robust Method for Avoiding Self-Intersection" (Ray Tracing
// Gems, ch. 6). The hit point is moved along the geometric normal by a fixed
// number of float ulps per component (integer arithmetic on the bit
// pattern), so the offset grows with the magnitude of the coordinates, which
// is what the rounding error of the hit point does. Near zero, where ulps
// vanish, a small absolute offset takes over.
//
// Precondition: p is computed the accurate way (barycentric interpolation of
// the vertices, or the object-space projection of quadric_surface), not as
// o + t d, whose error grows with t.
//
// Constants (override with -D): the paper uses origin 1/32, float scale
// 1/65536 and 256 ulps, tuned for scenes of a few metres. toftracer scenes
// range from 1 mm to 10 km, which needs two changes:
//  * the absolute floor is lowered to suit a millimetre object at the
//    origin: below |p_i| = 2^-10 (~1 mm) a component moves by 2^-22 (0.24 um),
//    eight times the 256-ulp offset at 2^-10, so the regimes meet;
//  * the error of a component is set by the size of the vertices, not by the
//    component itself: a hit at p = (5, 0.0001, 3) on a 10 m plane through
//    the origin has an error of ~1e-6 in y, far above 256 ulps of 1e-4. So a
//    component smaller than 1/16 of the largest one, m, counts as near zero
//    too, and moves by m * 2^-16 (8x the 256-ulp offset of m / 16).
// At 10 km, 256 ulps are 0.25 m.
#ifndef TOF_RAY_OFFSET_CL
#define TOF_RAY_OFFSET_CL

#ifndef RAY_OFFSET_ORIGIN
#define RAY_OFFSET_ORIGIN (1.0f / 1024.0f)
#endif
#ifndef RAY_OFFSET_FLOAT_SCALE
#define RAY_OFFSET_FLOAT_SCALE (1.0f / 4194304.0f)
#endif
#ifndef RAY_OFFSET_INT_SCALE
#define RAY_OFFSET_INT_SCALE 256.0f
#endif
#ifndef RAY_OFFSET_REL_ZERO
#define RAY_OFFSET_REL_ZERO (1.0f / 16.0f)
#endif
#ifndef RAY_OFFSET_REL_SCALE
#define RAY_OFFSET_REL_SCALE (1.0f / 65536.0f)
#endif

// p: point on the surface; n_geometric: geometric normal (any length, either
// side); w: direction of the ray to spawn. Returns p moved off the surface to
// the side w points to.
inline float3 offset_ray_origin(float3 p, float3 n_geometric, float3 w) {
  float3 n = normalize(n_geometric);
  if (dot(n, w) < 0.0f) n = -n;
  int3 of_i = convert_int3_rtz(RAY_OFFSET_INT_SCALE * n);
  int3 p_bits = as_int3(p);
  // Negative floats grow in magnitude as their bit pattern grows.
  float3 p_i = as_float3(p_bits + select(of_i, -of_i, p_bits < 0));
  float3 ap = fabs(p);
  float m = fmax(fmax(ap.x, ap.y), ap.z);
  float3 p_small = p + fmax(RAY_OFFSET_FLOAT_SCALE, m * RAY_OFFSET_REL_SCALE) * n;
  return select(p_i, p_small, ap < fmax(RAY_OFFSET_ORIGIN, m * RAY_OFFSET_REL_ZERO));
}

// The far end of a shadow ray: the point on a light (or any target surface
// with geometric normal n) moved off that surface towards the shading point
// `from`. Trace from offset_ray_origin(...) with tmax = 1 along
// (offset_ray_target(...) - origin).
inline float3 offset_ray_target(float3 p_light, float3 n_light, float3 from) {
  return offset_ray_origin(p_light, n_light, from - p_light);
}

#endif
