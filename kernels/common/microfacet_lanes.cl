// Fresnel terms, pbrt-v2's Blinn lobe and pbrt-v3's Trowbridge-Reitz
// microfacet model at the lane width LW (common/lanes.h): one body for the
// scalar kernels (common/material.cl's fresnel_dielectric,
// fresnel_conductor, bsdf_eval's Blinn lobe, tr_D, tr_lambda, tr_G1, tr_G,
// tr_pdf, tr_sample_visible_exact and fr_conductor call these) and the lanes
// kernel's metal and plastic lobes (MATM_LANES_TR, MATM_LANES_BLINN,
// kernels/stages/trace_lanes.cl). Directions are in the
// shading frame (z = n). Included once per width (the includer sets LW and
// includes common/lanes.h and common/sampling_lanes.cl first).
#if (LW == 1 && !defined(TOF_MICROFACET_LANES_1)) || (LW != 1 && !defined(TOF_MICROFACET_LANES_PK))
#if LW == 1
#define TOF_MICROFACET_LANES_1
#else
#define TOF_MICROFACET_LANES_PK
#endif

// The dielectric Fresnel reflectance for unpolarised light (cos_i < 0:
// leaving the medium of index eta_t).
inline lane_f LN(fresnel_dielectric)(lane_f cos_i, lane_f eta_i, lane_f eta_t) {
  cos_i = clamp(cos_i, -1.0f, 1.0f);
  const lane_i leaving = cos_i < 0.0f;
  const lane_f ei = l_sel(eta_i, eta_t, leaving), et = l_sel(eta_t, eta_i, leaving);
  cos_i = l_sel(cos_i, -cos_i, leaving);
  const lane_f sin_t = ei / et * sqrt(fmax((lane_f)(0.0f), 1.0f - cos_i * cos_i));
  const lane_f cos_t = sqrt(fmax((lane_f)(0.0f), 1.0f - sin_t * sin_t));
  const lane_f rpar = (et * cos_i - ei * cos_t) / (et * cos_i + ei * cos_t);
  const lane_f rperp = (ei * cos_i - et * cos_t) / (ei * cos_i + et * cos_t);
  return l_sel(0.5f * (rpar * rpar + rperp * rperp), (lane_f)(1.0f), sin_t >= 1.0f);
}

// pbrt-v2's FresnelConductor (the approximation of its reflect.cpp).
inline lane_f LN(fresnel_conductor)(lane_f cos_i, lane_f eta, lane_f k) {
  const lane_f c2 = cos_i * cos_i;
  const lane_f t = (eta * eta + k * k);
  const lane_f tmp = t * c2;
  const lane_f rpar2 = (tmp - (2.0f * eta * cos_i) + 1.0f) / (tmp + (2.0f * eta * cos_i) + 1.0f);
  const lane_f rperp2 = (t - (2.0f * eta * cos_i) + c2) / (t + (2.0f * eta * cos_i) + c2);
  return 0.5f * (rpar2 + rperp2);
}

// pbrt-v2's Torrance-Sparrow lobe with the Blinn distribution of exponent e,
// without its colour and Fresnel term, for wo and wi on the side of the unit
// normal n (cos_o = n.wo > 0, cos_i = n.wi > 0): returns D G / (4 cos_o
// cos_i); *ih gets wi.wh (the Fresnel term's cosine), *pdf w_g times the
// density of sampling wi (cos_h^e about n, reflected).
inline lane_f LN(blinn_reflection)(lane_f3 n, lane_f3 wo, lane_f3 wi, lane_f cos_o, lane_f cos_i, lane_f e,
                                   lane_f w_g, lane_f* ih, lane_f* pdf) {
  const lane_f3 wh = l3_normalize(l3(wo.x + wi.x, wo.y + wi.y, wo.z + wi.z));
  const lane_f cos_h = fmax(L_DOT3(n, wh), (lane_f)(0.0f));
  const lane_f oh = L_DOT3(wo, wh);
  const lane_f pc = pow(cos_h, e);
  const lane_f D = (e + 2.0f) * (0.5f * TOF_INV_PI) * pc;
  const lane_f G = fmin((lane_f)(1.0f), fmin(2.0f * cos_h * cos_o / oh, 2.0f * cos_h * cos_i / oh));
  *ih = L_DOT3(wi, wh);
  *pdf = w_g * ((e + 1.0f) * pc) / (2.0f * TOF_PI * 4.0f * oh);
  return D * G / (4.0f * cos_o * cos_i);
}

// D(wh) = 1 / (pi ax ay cos^4 (1 + tan^2 (cos^2 phi / ax^2 + sin^2 phi / ay^2))^2),
// written as 1 / (pi ax ay (x^2 / ax^2 + y^2 / ay^2 + z^2)^2).
inline lane_f LN(tr_D)(lane_f3 wh, lane_f ax, lane_f ay) {
  const lane_f x = wh.x / ax, y = wh.y / ay;
  const lane_f d = x * x + y * y + wh.z * wh.z;
  return l_sel(1.0f / (TOF_PI * ax * ay * d * d), (lane_f)(0.0f), wh.z == 0.0f);
}

// Smith's Lambda: (-1 + sqrt(1 + alpha^2 tan^2)) / 2 with alpha^2 tan^2 =
// (ax^2 x^2 + ay^2 y^2) / z^2; 0 where tan is infinite (pbrt-v3).
inline lane_f LN(tr_lambda)(lane_f3 w, lane_f ax, lane_f ay) {
  const lane_f a2t2 = (ax * ax * w.x * w.x + ay * ay * w.y * w.y) / (w.z * w.z);
  return l_sel(0.5f * (-1.0f + sqrt(1.0f + a2t2)), (lane_f)(0.0f), w.z == 0.0f);
}
inline lane_f LN(tr_G1)(lane_f3 w, lane_f ax, lane_f ay) { return 1.0f / (1.0f + LN(tr_lambda)(w, ax, ay)); }
inline lane_f LN(tr_G)(lane_f3 wo, lane_f3 wi, lane_f ax, lane_f ay) {
  return 1.0f / (1.0f + LN(tr_lambda)(wo, ax, ay) + LN(tr_lambda)(wi, ax, ay));
}

// The density of visible normals: D(wh) G1(wo) |wo.wh| / |cos wo|.
inline lane_f LN(tr_pdf)(lane_f3 wo, lane_f3 wh, lane_f ax, lane_f ay) {
  return LN(tr_D)(wh, ax, ay) * LN(tr_G1)(wo, ax, ay) * fabs(L_DOT3(wo, wh)) / fabs(wo.z);
}

// The distribution of visible normals sampled exactly (Heitz 2018,
// "Sampling the GGX Distribution of Visible Normals"; pbrt-v4's
// Sample_wm): for wi in the upper hemisphere.
inline lane_f3 LN(tr_sample_visible_exact)(lane_f3 wi, lane_f ax, lane_f ay, lane_f u1, lane_f u2) {
  const lane_f3 vh = l3_normalize(l3(ax * wi.x, ay * wi.y, wi.z));
  const lane_f lensq = vh.x * vh.x + vh.y * vh.y;
  const lane_i tilted = lensq > 0.0f;
  const lane_f inv = rsqrt(l_sel((lane_f)(1.0f), lensq, tilted));
  const lane_f3 t1 = l3(l_sel((lane_f)(1.0f), -vh.y * inv, tilted), l_sel((lane_f)(0.0f), vh.x * inv, tilted),
                        (lane_f)(0.0f));
  const lane_f3 t2 = l3_cross(vh, t1);
  const lane_f r = sqrt(u1);
  lane_f c, s;
  LN(cos_sin_2pi)(u2, &c, &s);
  const lane_f p1 = r * c;
  lane_f p2 = r * s;
  const lane_f h = 0.5f * (1.0f + vh.z);
  p2 = (1.0f - h) * sqrt(fmax((lane_f)(0.0f), 1.0f - p1 * p1)) + h * p2;
  const lane_f3 nh = l3_lin3(p1, t1, p2, t2, sqrt(fmax((lane_f)(0.0f), 1.0f - p1 * p1 - p2 * p2)), vh);
  return l3_normalize(l3(ax * nh.x, ay * nh.y, fmax((lane_f)(1e-6f), nh.z)));
}

// pbrt-v3 FrConductor (exact, unpolarised), outside index 1.
inline lane_f LN(fr_conductor)(lane_f cos_i, lane_f eta, lane_f k) {
  cos_i = clamp(cos_i, -1.0f, 1.0f);
  const lane_f c2 = cos_i * cos_i, s2 = 1.0f - c2;
  const lane_f eta2 = eta * eta, k2 = k * k;
  const lane_f t0 = eta2 - k2 - s2;
  const lane_f a2b2 = sqrt(t0 * t0 + 4.0f * eta2 * k2);
  const lane_f t1 = a2b2 + c2;
  const lane_f a = sqrt(fmax((lane_f)(0.0f), 0.5f * (a2b2 + t0)));
  const lane_f t2 = 2.0f * cos_i * a;
  const lane_f rs = (t1 - t2) / (t1 + t2);
  const lane_f t3 = c2 * a2b2 + s2 * s2;
  const lane_f t4 = t2 * s2;
  const lane_f rp = rs * (t3 - t4) / (t3 + t4);
  return 0.5f * (rp + rs);
}

// MicrofacetReflection between o and i (shading frame) without its colour
// and Fresnel term: returns D G / (4 |cos i| |cos o|), 0 where o and i lie on
// opposite sides, either is grazing or o + i = 0; *cf gets the cosine the
// Fresnel term takes (i against wh turned to n's side), *pdf w times the
// density of sampling i through a visible normal (w: the lobe's share).
inline lane_f LN(tr_reflection)(lane_f3 o, lane_f3 i, lane_f ax, lane_f ay, lane_f w, lane_f* cf, lane_f* pdf) {
  const lane_f hx = o.x + i.x, hy = o.y + i.y, hz = o.z + i.z;
  const lane_i ok = (o.z != 0.0f) & (i.z != 0.0f) & (o.z * i.z > 0.0f) & ((hx != 0.0f) | (hy != 0.0f) | (hz != 0.0f));
  const lane_f3 wh = l3_normalize(l3(l_sel((lane_f)(0.0f), hx, ok), l_sel((lane_f)(0.0f), hy, ok),
                                     l_sel((lane_f)(1.0f), hz, ok)));
  const lane_f ci = fabs(i.z), co = fabs(o.z);
  const lane_f common = LN(tr_D)(wh, ax, ay) * LN(tr_G)(o, i, ax, ay) / (4.0f * ci * co);
  const lane_f side = l_sel((lane_f)(1.0f), (lane_f)(-1.0f), wh.z < 0.0f);
  *cf = l_sel((lane_f)(1.0f), side * L_DOT3(i, wh), ok);
  *pdf = l_sel((lane_f)(0.0f), w * LN(tr_pdf)(o, wh, ax, ay) / (4.0f * L_DOT3(o, wh)), ok);
  return l_sel((lane_f)(0.0f), common, ok);
}
#endif
