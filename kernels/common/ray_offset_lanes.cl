// offset_ray_origin at the lane width LW (common/lanes.h), in two steps with
// its operations: the unit geometric normal and the offset distance once a
// vertex (offset_frame; ng any length), then the origin of a ray leaving in
// direction w (offset_origin: the shadow ray's, the next bounce's, a light
// point moved towards its shadow ray's origin). common/ray_offset.cl states
// the method. Included once per width (the includer sets LW and includes
// common/lanes.h first).
// Forced inline (TOF_HOT, with offset_ray_origin and offset_ray_target,
// common/ray_offset.cl): the scalar kernels kept them as calls with their
// arguments through memory (8 % of tofbipath's time on the corner each).
#if (LW == 1 && !defined(TOF_RAY_OFFSET_LANES_1)) || (LW != 1 && !defined(TOF_RAY_OFFSET_LANES_PK))
#if LW == 1
#define TOF_RAY_OFFSET_LANES_1
#else
#define TOF_RAY_OFFSET_LANES_PK
#endif

typedef struct {
  lane_f3 n;  // the unit geometric normal
  lane_f d;   // the offset distance; not > 0: none (a point known exactly)
} LN(RayOffset);

TOF_HOT LN(RayOffset) LN(offset_frame)(lane_f3 p_err, lane_f3 n_geometric) {
  LN(RayOffset) f;
  f.n = l3_normalize(n_geometric);
  f.d = RAY_OFFSET_ERROR_SCALE * fmax(fmax(p_err.x, p_err.y), p_err.z);
  return f;
}

// p moved off the surface to the side w points to, rounded one more float
// away from p (so the rounding of p + off cannot undo it).
TOF_HOT lane_f3 LN(offset_origin)(const LN(RayOffset)* f, lane_f3 p, lane_f3 w) {
  const lane_i none = !(f->d > 0.0f);
  const lane_f flip = l_sel((lane_f)(1.0f), (lane_f)(-1.0f), L_DOT3(w, f->n) < 0.0f);
  const lane_f offx = f->d * f->n.x * flip, offy = f->d * f->n.y * flip, offz = f->d * f->n.z * flip;
  lane_f qx = p.x + offx, qy = p.y + offy, qz = p.z + offz;
  qx = l_sel(l_sel(qx, -l_next_up(-qx), offx < 0.0f), l_next_up(qx), offx > 0.0f);
  qy = l_sel(l_sel(qy, -l_next_up(-qy), offy < 0.0f), l_next_up(qy), offy > 0.0f);
  qz = l_sel(l_sel(qz, -l_next_up(-qz), offz < 0.0f), l_next_up(qz), offz > 0.0f);
  return l3(l_sel(qx, p.x, none), l_sel(qy, p.y, none), l_sel(qz, p.z, none));
}

// A triangle's point b0 p0 + b1 p1 + b2 p2 and its error bound
// (gamma(7) (|b0 p0| + |b1 p1| + |b2 p2|), per component).
inline void LN(tri_point)(lane_f b0, lane_f b1, lane_f b2, lane_f3 p0, lane_f3 p1, lane_f3 p2, lane_f3* p,
                          lane_f3* err) {
  *p = l3(b0 * p0.x + b1 * p1.x + b2 * p2.x, b0 * p0.y + b1 * p1.y + b2 * p2.y, b0 * p0.z + b1 * p1.z + b2 * p2.z);
  *err = l3(TOF_GAMMA(7) * (fabs(b0 * p0.x) + fabs(b1 * p1.x) + fabs(b2 * p2.x)),
            TOF_GAMMA(7) * (fabs(b0 * p0.y) + fabs(b1 * p1.y) + fabs(b2 * p2.y)),
            TOF_GAMMA(7) * (fabs(b0 * p0.z) + fabs(b1 * p1.z) + fabs(b2 * p2.z)));
}
#endif
