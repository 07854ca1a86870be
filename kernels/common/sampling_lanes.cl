// The warps of a path vertex at the lane width LW (common/lanes.h), one body
// for the scalar kernels (LW 1: concentric_disk, cosine_hemisphere,
// make_frame in common/sampling.cl call these) and the lanes kernel.
// Included once per width (the includer sets LW and includes
// common/lanes.h first); needs TOF_PI, TOF_INV_PI.
#if (LW == 1 && !defined(TOF_SAMPLING_LANES_1)) || (LW != 1 && !defined(TOF_SAMPLING_LANES_PK))
#if LW == 1
#define TOF_SAMPLING_LANES_1
#else
#define TOF_SAMPLING_LANES_PK
#endif

// (cos x, sin x) for |x| <= pi/4 without argument reduction: Cephes'
// single-precision minimax polynomials (within 1-2 ulp of sin/cos there).
// PoCL's sin and cos reduce the argument in general, which cost a
// measurable share of the shade stage.
inline void LN(cos_sin_quarter)(lane_f x, lane_f* c, lane_f* s) {
  const lane_f z = x * x;
  *s = x + x * z * (-1.6666654611e-1f + z * (8.3321608736e-3f + z * -1.9515295891e-4f));
  *c = 1.0f - 0.5f * z + z * z * (4.166664568298827e-2f + z * (-1.388731625493765e-3f + z * 2.443315711809948e-5f));
}

// (cos, sin) of 2 pi u for u in [0, 1): the quadrant from 4u exactly, the
// rest by cos_sin_quarter.
inline void LN(cos_sin_2pi)(lane_f u, lane_f* c, lane_f* s) {
  const lane_f q = rint(4.0f * u);
  lane_f cq, sq;
  LN(cos_sin_quarter)((4.0f * u - q) * (TOF_PI / 2.0f), &cq, &sq);
  const lane_i k = l_to_int(q) & 3;
  *c = l_sel(l_sel(l_sel(sq, -cq, k == 2), -sq, k == 1), cq, k == 0);
  *s = l_sel(l_sel(l_sel(-cq, -sq, k == 2), cq, k == 1), sq, k == 0);
}

// Shirley-Chiu's concentric map of [0,1)^2 onto the unit disk: theta = pi/4
// (o.y / o.x), or pi/2 - pi/4 (o.x / o.y), where cos and sin swap.
inline void LN(concentric_disk)(lane_f u0, lane_f u1, lane_f* x, lane_f* y) {
  const lane_f ox = 2.0f * u0 - 1.0f, oy = 2.0f * u1 - 1.0f;
  const lane_i big = fabs(ox) > fabs(oy);
  const lane_f num = l_sel(ox, oy, big), den = l_sel(oy, ox, big);
  lane_f c, s;
  LN(cos_sin_quarter)((TOF_PI / 4.0f) * (num / den), &c, &s);
  const lane_f dx = den * l_sel(s, c, big), dy = den * l_sel(c, s, big);
  const lane_i zero = (ox == 0.0f) & (oy == 0.0f);
  *x = l_sel(dx, (lane_f)(0.0f), zero);
  *y = l_sel(dy, (lane_f)(0.0f), zero);
}

// A cosine-weighted direction about +z (Malley: the disk lifted).
inline lane_f3 LN(cosine_hemisphere)(lane_f u0, lane_f u1) {
  lane_f dx, dy;
  LN(concentric_disk)(u0, u1, &dx, &dy);
  return l3(dx, dy, sqrt(fmax((lane_f)(0.0f), 1.0f - dx * dx - dy * dy)));
}

// Orthonormal basis (t, b) around the unit n (Duff et al. 2017).
inline void LN(make_frame)(lane_f3 n, lane_f3* t, lane_f3* b) {
  const lane_f sign = l_sel((lane_f)(-1.0f), (lane_f)(1.0f), n.z >= 0.0f);
  const lane_f a = -1.0f / (sign + n.z);
  const lane_f bb = n.x * n.y * a;
  *t = l3(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
  *b = l3(bb, sign + n.y * n.y * a, -n.y);
}

// The local direction l in the frame (t, b, n).
inline lane_f3 LN(frame_to_world)(lane_f3 l, lane_f3 t, lane_f3 b, lane_f3 n) {
  return l3(l.x * t.x + l.y * b.x + l.z * n.x, l.x * t.y + l.y * b.y + l.z * n.y, l.x * t.z + l.y * b.z + l.z * n.z);
}

// The Lambertian lobe: its direction for the numbers (u0, u1) about nf (the
// normal on the side of wo), and the density of sampling a direction at
// |cos| = cos_i with the lobe picked with probability w_d (bsdf_eval's
// mixture term; f is kd / pi on the side of wo).
inline lane_f3 LN(lambert_sample)(lane_f3 nf, lane_f u0, lane_f u1) {
  lane_f3 t, b;
  LN(make_frame)(nf, &t, &b);
  return LN(frame_to_world)(LN(cosine_hemisphere)(u0, u1), t, b, nf);
}
inline lane_f LN(lambert_pdf)(lane_f w_d, lane_f cos_i) { return w_d * cos_i * TOF_INV_PI; }
#endif
