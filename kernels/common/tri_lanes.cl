// The watertight triangle test (Woop, Benthin, Wald 2013; see
// common/intersect.cl for the method and its two rules) written once for
// vectors of lanes, and instantiated twice by including this file:
//   common/intersect.cl: tri_lanes4 (float4), tri_intersect4: one ray
//     against the four triangles of a BVH leaf block;
//   common/bvh.cl: tri_lanes_pk (BVH_PACKET lanes), pk_tri_intersect: one
//     triangle against a packet of rays.
// Each lane runs the same operations in the same order in both, so a ray's
// candidates are bit for bit the same whichever traversal tests it.
//
// Before including: TRI_N (4, 8 or 16: the lane count) and TRI_NAME (the
// function's name). The inputs are per lane: the vertices relative to the
// ray origin and permuted so the ray's dominant axis is last (a_*, b_*,
// c_*), the shear (sx, sy, sz) and the interval (tmin, tmax). Returns the
// lanes that hit (-1) with tmin < t < tmax and their t and barycentrics of
// p1 and p2. Lanes with NaN vertices (unused lanes, quadric lanes) never hit.
#define TRI_CAT_(a, b) a##b
#define TRI_CAT(a, b) TRI_CAT_(a, b)
#define TRI_F TRI_CAT(float, TRI_N)
#define TRI_I TRI_CAT(int, TRI_N)
#ifndef TRI_ANY
#define TRI_ANY any  // the includer may give its own any() of a lane mask
#endif

// a * d - b * c without contraction, so that swapping the two products
// negates the result exactly.
TOF_HOT TRI_F TRI_CAT(TRI_NAME, _edge)(TRI_F ax, TRI_F by, TRI_F ay, TRI_F bx) {
#pragma OPENCL FP_CONTRACT OFF
  TRI_F p = ax * by;
  TRI_F q = ay * bx;
  return p - q;
}

#ifdef TOF_HAS_FP64
// The same in double, for edge functions that round to exactly 0.
TOF_HOT TRI_F TRI_CAT(TRI_NAME, _edge_double)(TRI_F ax, TRI_F by, TRI_F ay, TRI_F bx) {
  return TRI_CAT(convert_float, TRI_N)(
      TRI_CAT(convert_double, TRI_N)(ax) * TRI_CAT(convert_double, TRI_N)(by) -
      TRI_CAT(convert_double, TRI_N)(ay) * TRI_CAT(convert_double, TRI_N)(bx));
}
#endif

TOF_HOT TRI_I TRI_NAME(TRI_F a_x, TRI_F a_y, TRI_F a_z, TRI_F b_x, TRI_F b_y, TRI_F b_z, TRI_F c_x, TRI_F c_y,
                       TRI_F c_z, TRI_F sx, TRI_F sy, TRI_F sz, TRI_F tmin, TRI_F tmax, TRI_F* t, TRI_F* b1,
                       TRI_F* b2) {
  // Sheared onto the ray.
  TRI_F ax = a_x - sx * a_z, ay = a_y - sy * a_z;
  TRI_F bx = b_x - sx * b_z, by = b_y - sy * b_z;
  TRI_F cx = c_x - sx * c_z, cy = c_y - sy * c_z;

  TRI_F u = TRI_CAT(TRI_NAME, _edge)(cx, by, cy, bx);
  TRI_F v = TRI_CAT(TRI_NAME, _edge)(ax, cy, ay, cx);
  TRI_F w = TRI_CAT(TRI_NAME, _edge)(bx, ay, by, ax);
#ifdef TOF_HAS_FP64
  TRI_I zero = (u == 0.0f) | (v == 0.0f) | (w == 0.0f);
  if (TRI_ANY(zero)) {
    u = select(u, TRI_CAT(TRI_NAME, _edge_double)(cx, by, cy, bx), zero);
    v = select(v, TRI_CAT(TRI_NAME, _edge_double)(ax, cy, ay, cx), zero);
    w = select(w, TRI_CAT(TRI_NAME, _edge_double)(bx, ay, by, ax), zero);
  }
#endif
  TRI_I ok = ~(((u < 0.0f) | (v < 0.0f) | (w < 0.0f)) & ((u > 0.0f) | (v > 0.0f) | (w > 0.0f)));
  TRI_F det = u + v + w;
  ok &= det != 0.0f;

  // Scaled distance; compared against the scaled interval before dividing.
  TRI_F az = sz * a_z, bz = sz * b_z, cz = sz * c_z;
  TRI_F tt = u * az + v * bz + w * cz;
  TRI_F adet = fabs(det);
  TRI_F st = select(tt, -tt, det < 0.0f);
  ok &= (st > tmin * adet) & (st < tmax * adet);
  TRI_F inv = 1.0f / det;
  *t = tt * inv;
  *b1 = v * inv;
  *b2 = w * inv;
  return ok & (*t > tmin) & (*t < tmax);  // the division may round across an end
}

#undef TRI_ANY
#undef TRI_I
#undef TRI_F
#undef TRI_CAT
#undef TRI_CAT_
#undef TRI_NAME
#undef TRI_N
