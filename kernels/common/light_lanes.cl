// light_sample's connections at the lane width LW (common/lanes.h): from
// the points p of a vertex to a point or spot light, and to a point on an
// area light (area_light_point's). light_sample (LW 1) and the lanes
// kernel's light sampling call these. Included once per width (the includer
// sets LW and includes common/lanes.h first).
#if (LW == 1 && !defined(TOF_LIGHT_LANES_1)) || (LW != 1 && !defined(TOF_LIGHT_LANES_PK))
#if LW == 1
#define TOF_LIGHT_LANES_1
#else
#define TOF_LIGHT_LANES_PK
#endif

// A uniform point on the triangle (p0, p1, p2) for the numbers (u0, u1)
// (the square-root warp to barycentrics), and its error bound.
inline void LN(tri_uniform_point)(lane_f u0, lane_f u1, lane_f3 p0, lane_f3 p1, lane_f3 p2, lane_f3* p,
                                  lane_f3* err) {
  const lane_f su = sqrt(u0);
  const lane_f b0 = 1.0f - su, b1 = u1 * su;
  LN(tri_point)(b0, b1, 1.0f - b0 - b1, p0, p1, p2, p, err);
}

// The segment from p to a light's point q: the unit direction wi, the
// length; returns its square.
inline lane_f LN(light_segment)(lane_f3 p, lane_f3 q, lane_f3* wi, lane_f* dist) {
  const lane_f3 d = l3(q.x - p.x, q.y - p.y, q.z - p.z);
  const lane_f d2 = L_DOT3(d, d);
  const lane_f di = sqrt(d2);
  *wi = l3(d.x / di, d.y / di, d.z / di);
  *dist = di;
  return d2;
}

// The cosine at an area light's point (unit normal ln) towards the point
// it is seen from along wi; |cos| where the light is two-sided.
inline lane_f LN(area_light_cos)(lane_f3 ln, lane_f3 wi, lane_i twosided) {
  const lane_f c = L_DOT3(ln, l3_neg(wi));
  return l_sel(c, fabs(c), twosided);
}

// A light at a point (point, spot, goniometric, projection), picked with
// probability p_select, seen from p: the unit direction wi to it, the
// distance and G / pdf (a spot's cone and falloff; the maps' texels are the
// caller's). The lanes where it reaches p.
inline lane_i LN(delta_light_connect)(__global const Light* L, lane_f3 p, float p_select, lane_f3* wi,
                                      lane_f* dist, lane_f* factor) {
  const lane_f3 lp = l3((lane_f)(L->pos[0]), (lane_f)(L->pos[1]), (lane_f)(L->pos[2]));
  const lane_f d2 = LN(light_segment)(p, lp, wi, dist);
  lane_i ok = d2 > 0.0f;
  lane_f falloff = 1.0f;
  if (L->type == LIGHT_SPOT) {  // the cone and its falloff
    const lane_f3 sd = l3((lane_f)(L->dir[0]), (lane_f)(L->dir[1]), (lane_f)(L->dir[2]));
    const lane_f c = L_DOT3(l3_neg(*wi), sd);
    ok &= c >= L->cos_total;
    const lane_f delta = (c - L->cos_total) / (L->cos_falloff - L->cos_total);
    falloff = l_sel(falloff, delta * delta * delta * delta, c < L->cos_falloff);
  }
  *factor = falloff / d2 / p_select;
  return ok;
}

// A point lp on an area light (unit normal ln, two-sided where twosided;
// area: Light.area, area_scale: area_light_point's factor between world and
// stored area) picked with probability p_select, seen from p: the unit
// direction wi to it, the distance, its square and the cosine at the light,
// and G / pdf. The lanes where it faces p.
inline lane_i LN(area_light_connect)(lane_f3 p, lane_f3 lp, lane_f3 ln, lane_i twosided, lane_f area,
                                     lane_f area_scale, lane_f p_select, lane_f3* wi, lane_f* dist, lane_f* d2_out,
                                     lane_f* cos_out, lane_f* factor) {
  const lane_f d2 = LN(light_segment)(p, lp, wi, dist);
  const lane_f cos_l = LN(area_light_cos)(ln, *wi, twosided);
  *d2_out = d2;
  *cos_out = cos_l;
  *factor = cos_l * area * area_scale / d2 / p_select;
  return (d2 > 0.0f) & (cos_l > 0.0f);
}
#endif
