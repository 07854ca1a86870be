// BSDFs: a material is a sum of lobes (Lambert/Oren-Nayar, Torrance-Sparrow
// with a Blinn distribution, perfect specular reflection and transmission),
// as pbrt-v2's matte, plastic, uber, mirror, glass, metal and substrate build
// them; for pbrt-v3 files (Material.distribution == MAT_DIST_TR, compiled in
// by TOF_HAS_MICROFACET) the glossy lobe is pbrt-v3's: Trowbridge-Reitz
// microfacet reflection and transmission with Smith's G and visible-normal
// sampling (bsdf_eval_tr, bsdf_sample_tr; docs/materials.md), and pbrt-v3's
// disney (MAT_DIST_DISNEY, TOF_HAS_DISNEY: bsdf_eval_disney,
// bsdf_sample_disney). Directions are
// world space; n is the shading normal.
#ifndef TOF_MATERIAL_CL
#define TOF_MATERIAL_CL
#include "common/sampling.cl"

// Fresnel terms and the Trowbridge-Reitz distribution's functions, one body
// with the lanes kernel's (common/microfacet_lanes.cl at LW = 1).
#undef LW
#define LW 1
#include "common/lanes.h"
#include "common/microfacet_lanes.cl"

inline float fresnel_dielectric(float cos_i, float eta_i, float eta_t) {
  return fresnel_dielectric_1(cos_i, eta_i, eta_t);
}

inline float fresnel_conductor(float cos_i, float eta, float k) { return fresnel_conductor_1(cos_i, eta, k); }

typedef struct {
  float w_d, w_g, w_r, w_t;  // lobe selection probabilities
} LobeWeights;

// The material at one hit: a private copy of its Material, and with
// textures the band values of its textured lobes (bit k of `textured`: lobe
// k = kd, ks, kr, kt reads tex[k] instead of spectra), so untextured
// materials keep reading their folded spectra.
typedef struct {
  Material m;
#ifdef TOF_HAS_TEXTURES
  uint textured;
  float tex[4][TOF_NBANDS];
#endif
#ifdef TOF_HAS_ANISOTROPIC
  float3 tangent;  // dpdu at the hit: the x axis of anisotropic lobes (material_at)
#endif
} ShadeMaterial;
#ifdef TOF_HAS_TEXTURES
#define MAT_SPEC(sm, lobe, off, b) \
  ((((sm)->textured >> (lobe)) & 1u) ? (sm)->tex[lobe][b] : spectra[(sm)->m.off + (b)])
#else
#define MAT_SPEC(sm, lobe, off, b) spectra[(sm)->m.off + (b)]
#endif

// Lobe selection by mean albedo, precomputed per material on the host
// (recomputed at the hit for textured lobes: texture.cl).
inline LobeWeights material_lobes(const ShadeMaterial* m) {
  LobeWeights w;
  w.w_d = m->m.lobe_weight[0];
  w.w_g = m->m.lobe_weight[1];
  w.w_r = m->m.lobe_weight[2];
  w.w_t = m->m.lobe_weight[3];
  return w;
}

inline bool material_is_black(LobeWeights w) { return w.w_d + w.w_g + w.w_r + w.w_t <= 0.0f; }

#ifdef TOF_HAS_MICROFACET
// --- pbrt-v3's microfacet model ------------------------------------------------
// In the shading frame (x = dpdu, z = n). TrowbridgeReitzDistribution with
// sampleVisibleArea (pbrt-v3's default), MicrofacetReflection,
// MicrofacetTransmission (radiance transport), FresnelBlend, FrConductor.

// pbrt-v3 TrowbridgeReitzDistribution::RoughnessToAlpha.
inline float roughness_to_alpha(float r) {
  float x = log(fmax(r, 1e-3f));
  return 1.62142f + x * (0.819955f + x * (0.1734f + x * (0.0171201f + x * 0.000640711f)));
}

// The distribution's functions (common/microfacet_lanes.cl).
inline float tr_D(float3 wh, float ax, float ay) { return tr_D_1(wh, ax, ay); }
inline float tr_lambda(float3 w, float ax, float ay) { return tr_lambda_1(w, ax, ay); }
inline float tr_G1(float3 w, float ax, float ay) { return tr_G1_1(w, ax, ay); }
inline float tr_G(float3 wo, float3 wi, float ax, float ay) { return tr_G_1(wo, wi, ax, ay); }
inline float tr_pdf(float3 wo, float3 wh, float ax, float ay) { return tr_pdf_1(wo, wh, ax, ay); }

// pbrt-v3 TrowbridgeReitzSample11 / TrowbridgeReitzSample (Heitz and
// d'Eon 2014): a visible normal for wi in the upper hemisphere. Its slope
// in y comes from a rational fit, so its samples do not follow the pdf
// (tr_pdf) exactly: a chi-squared test of rough glass rejects it (p 4e-6,
// tests/bsdf_test.cpp); compiled only with -DTOF_TR_SAMPLE_PBRT3, for that
// comparison. The default is tr_sample_visible_exact, the same
// distribution sampled exactly.
#ifdef TOF_TR_SAMPLE_PBRT3
inline float3 tr_sample_visible(float3 wi, float ax, float ay, float u1, float u2) {
  float3 ws = normalize((float3)(ax * wi.x, ay * wi.y, wi.z));
  float cos_t = ws.z, sx, sy;
  if (cos_t > 0.9999f) {
    float r = sqrt(u1 / (1.0f - u1));
    float2 cs = cos_sin_2pi(u2);
    sx = r * cs.x;
    sy = r * cs.y;
  } else {
    float sin_t = sqrt(fmax(0.0f, 1.0f - cos_t * cos_t));
    float tan_t = sin_t / cos_t;
    float a = 1.0f / tan_t;
    float g1 = 2.0f / (1.0f + sqrt(1.0f + 1.0f / (a * a)));
    float A = 2.0f * u1 / g1 - 1.0f;
    float tmp = fmin(1.0f / (A * A - 1.0f), 1e10f);
    float B = tan_t;
    float D = sqrt(fmax(B * B * tmp * tmp - (A * A - B * B) * tmp, 0.0f));
    float x1 = B * tmp - D, x2 = B * tmp + D;
    sx = (A < 0.0f || x2 > 1.0f / tan_t) ? x1 : x2;
    float S;
    if (u2 > 0.5f) {
      S = 1.0f;
      u2 = 2.0f * (u2 - 0.5f);
    } else {
      S = -1.0f;
      u2 = 2.0f * (0.5f - u2);
    }
    float z = (u2 * (u2 * (u2 * 0.27385f - 0.73369f) + 0.46341f)) /
              (u2 * (u2 * (u2 * 0.093073f + 0.309420f) - 1.0f) + 0.597999f);
    sy = S * z * sqrt(1.0f + sx * sx);
  }
  float sin_s = sqrt(fmax(0.0f, 1.0f - cos_t * cos_t));
  float cp = sin_s == 0.0f ? 1.0f : clamp(ws.x / sin_s, -1.0f, 1.0f);
  float sp = sin_s == 0.0f ? 0.0f : clamp(ws.y / sin_s, -1.0f, 1.0f);
  float tmp = cp * sx - sp * sy;
  sy = sp * sx + cp * sy;
  sx = tmp;
  return normalize((float3)(-ax * sx, -ay * sy, 1.0f));
}
#endif

// The same distribution of visible normals, sampled exactly
// (tr_sample_visible_exact_1, common/microfacet_lanes.cl).
inline float3 tr_sample_visible_exact(float3 wi, float ax, float ay, float u1, float u2) {
  return tr_sample_visible_exact_1(wi, ax, ay, u1, u2);
}

// TrowbridgeReitzDistribution::Sample_wh: wo in either hemisphere.
inline float3 tr_sample_wh(float3 wo, float ax, float ay, float2 u) {
  bool flip = wo.z < 0.0f;
#ifdef TOF_TR_SAMPLE_PBRT3
  float3 wh = tr_sample_visible(flip ? -wo : wo, ax, ay, u.x, u.y);
#else
  float3 wh = tr_sample_visible_exact(flip ? -wo : wo, ax, ay, u.x, u.y);
#endif
  return flip ? -wh : wh;
}

// pbrt-v3 FrConductor (fr_conductor_1, common/microfacet_lanes.cl).
inline float fr_conductor(float cos_i, float eta, float k) { return fr_conductor_1(cos_i, eta, k); }

inline float pow5(float x) {
  float x2 = x * x;
  return x2 * x2 * x;
}

// The shading frame: x along dpdu where the lobe is anisotropic.
inline void tr_frame(const ShadeMaterial* m, float3 n, float3* t, float3* bt) {
#ifdef TOF_HAS_ANISOTROPIC
  float3 s = m->tangent - dot(m->tangent, n) * n;
  float l = dot(s, s);
  if (m->m.alpha_u != m->m.alpha_v && l > 1e-12f) {
    *t = s * rsqrt(l);
    *bt = cross(n, *t);
    return;
  }
#endif
  make_frame(n, t, bt);
}

// A world direction in the shading frame (t, bt, n).
inline float3 tr_local(float3 w, float3 t, float3 bt, float3 n) { return (float3)(dot(w, t), dot(w, bt), dot(w, n)); }

// pbrt-v3 MicrofacetTransmission between o and i (shading frame, opposite
// sides), outside index 1, inside eta, radiance transport, without its
// colour and (1 - F): returns |D G eta^2 (i.wh) (o.wh)| / (eta^2 |cos i|
// |cos o| (o.wh + eta i.wh)^2) with eta = wi's index over wo's (the
// 1/eta^2 of radiance cancels the eta^2); *F the dielectric Fresnel at o.wh,
// *pdf the density of sampling i through a visible normal. G is Smith's
// 1 / (1 + L(o) + L(i)), or G1(o) G1(i) where `separable` (Disney's). Both
// directions must see the microfacet's front (pbrt-v3 omits this test, and
// so transmits through back-facing microfacets): 0 otherwise.
inline float tr_transmission(float3 o, float3 i, float ax, float ay, float eta_in, bool separable, float* F,
                             float* pdf) {
  *F = 1.0f;
  *pdf = 0.0f;
  float eta = o.z > 0.0f ? eta_in : 1.0f / eta_in;  // wi's index over wo's
  float3 wh = normalize(o + i * eta);
  if (wh.z < 0.0f) wh = -wh;
  float oh = dot(o, wh), ih = dot(i, wh);
  float sd = oh + eta * ih;
  if (!(oh * ih < 0.0f && oh * o.z > 0.0f && ih * i.z > 0.0f && sd != 0.0f)) return 0.0f;
  *F = fresnel_dielectric(oh, 1.0f, eta_in);
  float G = separable ? tr_G1(o, ax, ay) * tr_G1(i, ax, ay) : tr_G(o, i, ax, ay);
  *pdf = tr_pdf(o, wh, ax, ay) * fabs(eta * eta * ih / (sd * sd));
  return fabs(tr_D(wh, ax, ay) * G * ih * oh / (i.z * o.z * sd * sd));
}

// pbrt-v3 Refract(wo, wh, eta_i / eta_t) for the microfacet wh (o.wh > 0),
// outside index 1, inside eta: false at total internal reflection, and
// where the refracted direction stays on wo's side (a steep microfacet;
// pbrt-v3's Pdf is 0 there, so its sample carries nothing).
inline bool tr_refract(float3 o, float3 wh, float eta_in, float3* l) {
  float oh = dot(o, wh);
  float eta = o.z > 0.0f ? 1.0f / eta_in : eta_in;
  float sin2_t = eta * eta * fmax(0.0f, 1.0f - oh * oh);
  if (sin2_t >= 1.0f) return false;
  float cos_t = sqrt(1.0f - sin2_t);
  *l = -eta * o + (eta * oh - cos_t) * wh;
  return l->z * o.z < 0.0f;
}

// bsdf_eval for pbrt-v3 materials. The lobes: kd (Lambert / Oren-Nayar;
// with trans_scale also transmitting, as LambertianTransmission), ks
// (MicrofacetReflection; with MATM_GLOSSY_T also MicrofacetTransmission
// into index eta, of colour kt (MATM_ROUGH_KT) or ks x trans_scale), or
// kd + ks as FresnelBlend (substrate). p_transmit: the probability of
// sampling the other side.
inline float bsdf_eval_tr(const ShadeMaterial* m, __global const float* spectra, LobeWeights lw, float3 n,
                          float3 wo_w, float3 wi_w, float* f) {
  for (int b = 0; b < TOF_NBANDS; ++b) f[b] = 0.0f;
  float3 t, bt;
  tr_frame(m, n, &t, &bt);
  float3 o = tr_local(wo_w, t, bt, n);
  float3 i = tr_local(wi_w, t, bt, n);
  if (o.z == 0.0f || i.z == 0.0f) return 0.0f;
  const bool refl = o.z * i.z > 0.0f;
  const float ax = m->m.alpha_u, ay = m->m.alpha_v;
  const float ci = fabs(i.z), co = fabs(o.z);
  const float p_t = m->m.p_transmit, side_p = refl ? 1.0f - p_t : p_t;
  const uint side = refl ? m->m.refl_scale : m->m.trans_scale;
#define SIDE(b) (side == TOF_NO_SPECTRUM ? 1.0f : spectra[side + (b)])
  float pdf = 0.0f;
  if (m->m.glossy_fresnel == MAT_FRESNEL_BLEND) {  // substrate: pbrt-v3 FresnelBlend
    if (!refl) return 0.0f;
    float3 wh = o + i;
    if (wh.x == 0.0f && wh.y == 0.0f && wh.z == 0.0f) return 0.0f;
    wh = normalize(wh);
    float ih = fabs(dot(i, wh));
    float spec = tr_D(wh, ax, ay) / (4.0f * ih * fmax(ci, co));
    float diff = (28.0f / (23.0f * TOF_PI)) * (1.0f - pow5(1.0f - 0.5f * ci)) * (1.0f - pow5(1.0f - 0.5f * co));
    float s5 = pow5(1.0f - dot(i, wh));
    for (int b = 0; b < TOF_NBANDS; ++b) {
      float rd = m->m.kd != TOF_NO_SPECTRUM ? MAT_SPEC(m, 0, kd, b) : 0.0f;
      float rs = m->m.ks != TOF_NO_SPECTRUM ? MAT_SPEC(m, 1, ks, b) : 0.0f;
      f[b] = diff * rd * (1.0f - rs) + spec * (rs + s5 * (1.0f - rs));
    }
    return lw.w_d * ci * TOF_INV_PI + lw.w_g * tr_pdf(o, wh, ax, ay) / (4.0f * dot(o, wh));
  }
  if (m->m.kd != TOF_NO_SPECTRUM && lw.w_d > 0.0f && (refl || m->m.trans_scale != TOF_NO_SPECTRUM)) {
    float scale = TOF_INV_PI;
    if (m->m.sigma_a != 1.0f || m->m.sigma_b != 0.0f) {  // pbrt-v3 OrenNayar::f
      float si = sqrt(fmax(0.0f, 1.0f - ci * ci)), so = sqrt(fmax(0.0f, 1.0f - co * co));
      float maxcos = 0.0f;
      if (si > 1e-4f && so > 1e-4f) maxcos = fmax(0.0f, (i.x * o.x + i.y * o.y) / (si * so));
      float sin_alpha = ci > co ? so : si, tan_beta = ci > co ? si / ci : so / co;
      scale *= m->m.sigma_a + m->m.sigma_b * maxcos * sin_alpha * tan_beta;
    }
    for (int b = 0; b < TOF_NBANDS; ++b) f[b] += MAT_SPEC(m, 0, kd, b) * scale * SIDE(b);
    pdf += lw.w_d * side_p * ci * TOF_INV_PI;
  }
  if (m->m.ks != TOF_NO_SPECTRUM && lw.w_g > 0.0f) {
    if (refl) {  // MicrofacetReflection (tr_reflection_1, common/microfacet_lanes.cl)
      // pbrt-v3: F at dot(wi, Faceforward(wh, n)), so the side of n decides
      // which index is outside (cf).
      float cf, pdf_g;
      const float common = tr_reflection_1(o, i, ax, ay, lw.w_g * side_p, &cf, &pdf_g);
      float Fd = m->m.glossy_fresnel == MAT_FRESNEL_DIELECTRIC ? fresnel_dielectric(cf, 1.0f, m->m.eta) : 1.0f;
      for (int b = 0; b < TOF_NBANDS; ++b) {
        float F = Fd;
        if (m->m.glossy_fresnel == MAT_FRESNEL_CONDUCTOR)
          F = fr_conductor(fabs(cf), spectra[m->m.eta_spec + b], spectra[m->m.k_spec + b]);
        f[b] += MAT_SPEC(m, 1, ks, b) * F * common * SIDE(b);
      }
      pdf += pdf_g;
    } else if (m->m.mflags & MATM_GLOSSY_T) {  // MicrofacetTransmission, outside index 1, inside eta
      float F, tpdf;
      float v = tr_transmission(o, i, ax, ay, m->m.eta, false, &F, &tpdf);
      if (v > 0.0f) {
        for (int b = 0; b < TOF_NBANDS; ++b) {
          float T = (m->m.mflags & MATM_ROUGH_KT) ? MAT_SPEC(m, 3, kt, b) : MAT_SPEC(m, 1, ks, b) * SIDE(b);
          f[b] += (1.0f - F) * T * v;
        }
        pdf += lw.w_g * side_p * tpdf;
      }
    }
  }
#undef SIDE
  return pdf;
}

// The non-specular direction of bsdf_sample for pbrt-v3 materials: sel
// (in [0, w_d + w_g)) picks the lobe, its remainder the side.
inline bool bsdf_sample_tr(const ShadeMaterial* m, LobeWeights lw, float3 n, float3 wo_w, float4 u, float sel,
                           float3* wi) {
  float3 t, bt;
  tr_frame(m, n, &t, &bt);
  float3 o = tr_local(wo_w, t, bt, n);
  if (o.z == 0.0f) return false;
  float side_u = sel < lw.w_d ? sel / lw.w_d : (sel - lw.w_d) / fmax(lw.w_g, 1e-30f);
  bool other = side_u < m->m.p_transmit;
  float3 l;
  if (sel < lw.w_d) {
    l = cosine_hemisphere((float2)(u.x, u.y));
    if ((o.z < 0.0f) != other) l.z = -l.z;
  } else {
    const float ax = m->m.alpha_u, ay = m->m.alpha_v;
    float3 wh = tr_sample_wh(o, ax, ay, (float2)(u.x, u.y));
    float oh = dot(o, wh);
    if (!(oh > 0.0f)) return false;
    if (!other) {
      l = 2.0f * oh * wh - o;
      if (l.z * o.z <= 0.0f) return false;
    } else {
      if (!tr_refract(o, wh, m->m.eta, &l)) return false;
    }
  }
  *wi = l.x * t + l.y * bt + l.z * n;
  return true;
}
#ifdef TOF_HAS_DISNEY
// --- pbrt-v3's DisneyMaterial ---------------------------------------------------
// Its BxDFs (pbrt-v3 src/materials/disney.cpp), summed: DisneyDiffuse,
// DisneyFakeSS (thin, by flatness), DisneyRetro, DisneySheen (these four
// weighted by (1 - metallic)(1 - spectrans)), MicrofacetReflection with the
// Disney distribution (Trowbridge-Reitz with the separable G1(o) G1(i)) and
// DisneyFresnel, DisneyClearcoat (GTR1, Schlick 0.04, Smith G at alpha
// 0.25), MicrofacetTransmission of spectrans x sqrt(color) (thin: standard
// Trowbridge-Reitz at roughness x (0.65 eta - 0.35)) and for thin surfaces
// LambertianTransmission of difftrans / 2 x color. The parameters: the
// block at m.eta_spec (DSN_*, shared/render_types.h); color is kd.

inline float schlick_weight(float c) { return pow5(clamp(1.0f - c, 0.0f, 1.0f)); }
inline float gtr1(float c, float a) {
  float a2 = a * a;
  return (a2 - 1.0f) / (TOF_PI * log(a2) * (1.0f + (a2 - 1.0f) * c * c));
}
inline float smith_g_ggx(float c, float a) {  // Disney's G1 / (2 cos)
  float a2 = a * a, c2 = c * c;
  return 1.0f / (c + sqrt(a2 + c2 - a2 * c2));
}

// The transmission lobe's alphas: the specular ones, or for thin surfaces
// pbrt-v3's IOR-scaled roughness (Burley 2015, figure 15).
inline float2 disney_trans_alphas(const ShadeMaterial* m, __global const float* P) {
  if (P[DSN_THIN] == 0.0f) return (float2)(m->m.alpha_u, m->m.alpha_v);
  float aspect = sqrt(1.0f - 0.9f * P[DSN_ANISOTROPIC]);
  float r = (0.65f * m->m.eta - 0.35f) * P[DSN_ROUGHNESS];
  r *= r;
  return (float2)(fmax(0.001f, r / aspect), fmax(0.001f, r * aspect));
}

#define DSN_COLOR(b) fmax(MAT_SPEC(m, 0, kd, b), 0.0f)  // pbrt-v3: color->Evaluate().Clamp()

inline float bsdf_eval_disney(const ShadeMaterial* m, __global const float* spectra, LobeWeights lw, float3 n,
                              float3 wo_w, float3 wi_w, float* f) {
  for (int b = 0; b < TOF_NBANDS; ++b) f[b] = 0.0f;
  float3 t, bt;
  tr_frame(m, n, &t, &bt);
  float3 o = tr_local(wo_w, t, bt, n);
  float3 i = tr_local(wi_w, t, bt, n);
  if (o.z == 0.0f || i.z == 0.0f) return 0.0f;
  __global const float* P = spectra + m->m.eta_spec;
  const float metallic = P[DSN_METALLIC], rough = P[DSN_ROUGHNESS], strans = P[DSN_SPECTRANS];
  const float eta = m->m.eta, dw = (1.0f - metallic) * (1.0f - strans);
  const bool thin = P[DSN_THIN] != 0.0f;
  const float ci = fabs(i.z), co = fabs(o.z);
  float lum = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) lum += P[DSN_LUM + b] * DSN_COLOR(b);
  float pdf = 0.0f;
  if (o.z * i.z > 0.0f) {
    const float3 wh = normalize(o + i);  // o.z i.z > 0: o + i is not 0
    const float cd = dot(i, wh), oh = dot(o, wh);
    const float Fo = schlick_weight(co), Fi = schlick_weight(ci);
    float diff = 0.0f, sheen = 0.0f;
    if (dw > 0.0f) {
      float dt = thin ? P[DSN_DIFFTRANS] : 0.0f, flat = thin ? P[DSN_FLATNESS] : 0.0f;
      diff = (1.0f - flat) * (1.0f - dt) * (1.0f - 0.5f * Fo) * (1.0f - 0.5f * Fi);  // DisneyDiffuse
      if (flat > 0.0f) {  // DisneyFakeSS
        float fss90 = cd * cd * rough;
        float fss = mix(1.0f, fss90, Fo) * mix(1.0f, fss90, Fi);
        diff += flat * (1.0f - dt) * 1.25f * (fss * (1.0f / (co + ci) - 0.5f) + 0.5f);
      }
      float rr = 2.0f * rough * cd * cd;  // DisneyRetro
      diff += rr * (Fo + Fi + Fo * Fi * (rr - 1.0f));
      diff *= dw * TOF_INV_PI;
      sheen = dw * P[DSN_SHEEN] * schlick_weight(cd);  // DisneySheen
    }
    const float ax = m->m.alpha_u, ay = m->m.alpha_v;
    const float spec = tr_D(wh, ax, ay) * tr_G1(o, ax, ay) * tr_G1(i, ax, ay) / (4.0f * ci * co);
    // DisneyFresnel at dot(wi, Faceforward(wh, n)), as MicrofacetReflection
    // gives it, negative seen from behind. There the dielectric part sees the
    // inside (total internal reflection) only where the surface refracts
    // (spectrans, not thin): behind an opaque or a thin surface is outside
    // too, and pbrt-v3's inside Fresnel would add a mirror to the diffuse
    // lobes (albedo 1.4 at cos -0.6, tests/bsdf_test.cpp). Schlick's part
    // takes |cos| (pbrt-v3's clamp makes a metal a perfect mirror from behind).
    const float cf = dot(i, wh.z < 0.0f ? -wh : wh);
    const bool refracts = strans > 0.0f && !thin;
    const float Fd = fresnel_dielectric(refracts ? cf : fabs(cf), 1.0f, eta), sw = schlick_weight(fabs(cf));
    const float r0 = (eta - 1.0f) * (eta - 1.0f) / ((eta + 1.0f) * (eta + 1.0f));
    float cc = 0.0f;
    if (P[DSN_CLEARCOAT] > 0.0f) {  // DisneyClearcoat
      float Dr = gtr1(fabs(wh.z), P[DSN_CCGLOSS]);
      float Fr = mix(0.04f, 1.0f, schlick_weight(oh));
      float Gr = smith_g_ggx(co, 0.25f) * smith_g_ggx(ci, 0.25f);
      cc = P[DSN_CLEARCOAT] * Gr * Fr * Dr * 0.25f;
      pdf += P[DSN_P_CLEARCOAT] * Dr * fabs(wh.z) / (4.0f * oh);
    }
    for (int b = 0; b < TOF_NBANDS; ++b) {
      float c = DSN_COLOR(b), tint = lum > 0.0f ? c / lum : 1.0f;
      float cspec0 = mix(r0 * mix(1.0f, tint, P[DSN_SPECTINT]), c, metallic);
      float F = mix(Fd, mix(cspec0, 1.0f, sw), metallic);
      f[b] = c * diff + sheen * mix(1.0f, tint, P[DSN_SHEENTINT]) + spec * F + cc;
    }
    pdf += P[DSN_P_DIFFUSE] * ci * TOF_INV_PI + P[DSN_P_SPEC] * tr_pdf(o, wh, ax, ay) / (4.0f * oh);
  } else {
    if (strans > 0.0f) {  // MicrofacetTransmission(spectrans sqrt(color), 1, eta)
      float2 a = disney_trans_alphas(m, P);
      float F, tpdf;
      float v = tr_transmission(o, i, a.x, a.y, eta, !thin, &F, &tpdf);
      if (v > 0.0f) {
        for (int b = 0; b < TOF_NBANDS; ++b) f[b] += (1.0f - F) * strans * sqrt(DSN_COLOR(b)) * v;
        pdf += P[DSN_P_TRANS] * tpdf;
      }
    }
    if (thin) {  // LambertianTransmission(difftrans / 2 color)
      for (int b = 0; b < TOF_NBANDS; ++b) f[b] += P[DSN_DIFFTRANS] * DSN_COLOR(b) * TOF_INV_PI;
      pdf += P[DSN_P_DTRANS] * ci * TOF_INV_PI;
    }
  }
  return pdf * (lw.w_d + lw.w_g);
}

// The direction of bsdf_sample for disney: sel (in [0, w_d + w_g)) picks
// the strategy by the block's probabilities.
inline bool bsdf_sample_disney(const ShadeMaterial* m, __global const float* spectra, LobeWeights lw, float3 n,
                               float3 wo_w, float4 u, float sel, float3* wi) {
  float3 t, bt;
  tr_frame(m, n, &t, &bt);
  float3 o = tr_local(wo_w, t, bt, n);
  if (o.z == 0.0f) return false;
  __global const float* P = spectra + m->m.eta_spec;
  sel /= fmax(lw.w_d + lw.w_g, 1e-30f);
  float3 l;
  const float p_refl = P[DSN_P_DIFFUSE], p_dt = p_refl + P[DSN_P_DTRANS];
  const float p_spec = p_dt + P[DSN_P_SPEC], p_cc = p_spec + P[DSN_P_CLEARCOAT];
  if (sel < p_dt) {  // the diffuse lobes: cosine-weighted on wo's side or the other
    l = cosine_hemisphere((float2)(u.x, u.y));
    if ((o.z < 0.0f) != (sel >= p_refl)) l.z = -l.z;
  } else if (sel < p_cc) {
    float3 wh;
    if (sel < p_spec) {
      wh = tr_sample_wh(o, m->m.alpha_u, m->m.alpha_v, (float2)(u.x, u.y));
    } else {  // GTR1, sampled exactly (pbrt-v3 DisneyClearcoat::Sample_f)
      float a2 = P[DSN_CCGLOSS] * P[DSN_CCGLOSS];
      float cos_h = sqrt(fmax(0.0f, (1.0f - pow(a2, 1.0f - u.x)) / (1.0f - a2)));
      float sin_h = sqrt(fmax(0.0f, 1.0f - cos_h * cos_h));
      float2 cs = cos_sin_2pi(u.y);
      wh = (float3)(sin_h * cs.x, sin_h * cs.y, o.z < 0.0f ? -cos_h : cos_h);
    }
    float oh = dot(o, wh);
    if (!(oh > 0.0f)) return false;
    l = 2.0f * oh * wh - o;
    if (l.z * o.z <= 0.0f) return false;
  } else {  // MicrofacetTransmission
    float2 a = disney_trans_alphas(m, P);
    float3 wh = tr_sample_wh(o, a.x, a.y, (float2)(u.x, u.y));
    if (!(dot(o, wh) > 0.0f)) return false;
    if (!tr_refract(o, wh, m->m.eta, &l)) return false;
  }
  *wi = l.x * t + l.y * bt + l.z * n;
  return true;
}
#undef DSN_COLOR
#endif  // TOF_HAS_DISNEY
#endif  // TOF_HAS_MICROFACET

// Non-specular part: f(wo, wi) into f[], returns the mixture pdf of sampling wi.
inline float bsdf_eval(const ShadeMaterial* m, __global const float* spectra, LobeWeights lw,
                       float3 n, float3 wo, float3 wi, float* f) {
#ifdef TOF_HAS_MICROFACET
  if (m->m.distribution == MAT_DIST_TR) return bsdf_eval_tr(m, spectra, lw, n, wo, wi, f);
#endif
#ifdef TOF_HAS_DISNEY
  if (m->m.distribution == MAT_DIST_DISNEY) return bsdf_eval_disney(m, spectra, lw, n, wo, wi, f);
#endif
  for (int b = 0; b < TOF_NBANDS; ++b) f[b] = 0.0f;
  float cos_o = dot(n, wo), cos_i = dot(n, wi);
#ifdef TOF_HAS_TRANSLUCENT
  // translucent: wi on the other side is the reflection lobes evaluated at
  // wi mirrored through the tangent plane, scaled by trans_scale.
  bool other_side = cos_o * cos_i < 0.0f;
  if (other_side) {
    if (m->m.trans_scale == TOF_NO_SPECTRUM) return 0.0f;
    wi -= 2.0f * cos_i * n;
    cos_i = -cos_i;
  } else if (cos_o * cos_i == 0.0f) {
    return 0.0f;
  }
  uint side_scale = other_side ? m->m.trans_scale : m->m.refl_scale;
  float side_pdf = other_side ? m->m.p_transmit : 1.0f - m->m.p_transmit;
#define SIDE(b) (side_scale == TOF_NO_SPECTRUM ? 1.0f : spectra[side_scale + (b)])
#else
  if (cos_o * cos_i <= 0.0f) return 0.0f;  // reflection lobes only
  const float side_pdf = 1.0f;
#define SIDE(b) 1.0f
#endif
  if (cos_o < 0.0f) {
    n = -n;
    cos_o = -cos_o;
    cos_i = -cos_i;
  }
  float pdf = 0.0f;
  if (m->m.glossy_fresnel == MAT_FRESNEL_BLEND) {
    // pbrt-v2 FresnelBlend: Rd = kd, Rs = ks, the Blinn distribution (the
    // isotropic case of pbrt's Anisotropic), Schlick's Fresnel.
    float3 wh = normalize(wo + wi);
    float cos_h = fmax(dot(n, wh), 0.0f), ih = fabs(dot(wi, wh));
    float e = m->m.exponent;
    float D = (e + 2.0f) * (0.5f * TOF_INV_PI) * pow(cos_h, e);
    float spec = D / (4.0f * ih * fmax(cos_i, cos_o));
    float a = 1.0f - 0.5f * cos_i, c = 1.0f - 0.5f * cos_o;
    float diff = (28.0f / (23.0f * TOF_PI)) * (1.0f - a * a * a * a * a) * (1.0f - c * c * c * c * c);
    float s5 = pow(1.0f - dot(wi, wh), 5.0f);
    for (int b = 0; b < TOF_NBANDS; ++b) {
      float rd = m->m.kd != TOF_NO_SPECTRUM ? MAT_SPEC(m, 0, kd, b) : 0.0f;
      float rs = m->m.ks != TOF_NO_SPECTRUM ? MAT_SPEC(m, 1, ks, b) : 0.0f;
      f[b] = (diff * rd * (1.0f - rs) + spec * (rs + s5 * (1.0f - rs))) * SIDE(b);
    }
    pdf = lw.w_d * cos_i * TOF_INV_PI +
          lw.w_g * ((e + 1.0f) * pow(cos_h, e)) / (2.0f * TOF_PI * 4.0f * dot(wo, wh));
    return pdf * side_pdf;
  }
  if (m->m.kd != TOF_NO_SPECTRUM && lw.w_d > 0.0f) {
    float scale = TOF_INV_PI;
    if (m->m.sigma_a != 1.0f || m->m.sigma_b != 0.0f) {
      // Oren-Nayar, as pbrt-v2 OrenNayar::f.
      float3 t, bt;
      make_frame(n, &t, &bt);
      float sin_i = sqrt(fmax(0.0f, 1.0f - cos_i * cos_i));
      float sin_o = sqrt(fmax(0.0f, 1.0f - cos_o * cos_o));
      float maxcos = 0.0f;
      if (sin_i > 1e-4f && sin_o > 1e-4f) {
        float2 pi = (float2)(dot(wi, t), dot(wi, bt)) / sin_i;
        float2 po = (float2)(dot(wo, t), dot(wo, bt)) / sin_o;
        maxcos = fmax(0.0f, pi.x * po.x + pi.y * po.y);
      }
      float sin_alpha, tan_beta;
      if (cos_i > cos_o) {
        sin_alpha = sin_o;
        tan_beta = sin_i / cos_i;
      } else {
        sin_alpha = sin_i;
        tan_beta = sin_o / cos_o;
      }
      scale *= m->m.sigma_a + m->m.sigma_b * maxcos * sin_alpha * tan_beta;
    }
    for (int b = 0; b < TOF_NBANDS; ++b) f[b] += MAT_SPEC(m, 0, kd, b) * scale * SIDE(b);
    pdf += lambert_pdf_1(lw.w_d, cos_i);  // pdf is 0 here: the same bits as the product in place
  }
  if (m->m.ks != TOF_NO_SPECTRUM && lw.w_g > 0.0f) {  // blinn_reflection_1 (common/microfacet_lanes.cl)
    float ih, pdf_g;
    const float common = blinn_reflection_1(n, wo, wi, cos_o, cos_i, m->m.exponent, lw.w_g, &ih, &pdf_g);
    for (int b = 0; b < TOF_NBANDS; ++b) {
      float F = 1.0f;
      if (m->m.glossy_fresnel == MAT_FRESNEL_DIELECTRIC)
        F = fresnel_dielectric(ih, 1.0f, m->m.eta);
      else if (m->m.glossy_fresnel == MAT_FRESNEL_CONDUCTOR)
        F = fresnel_conductor(fabs(ih), spectra[m->m.eta_spec + b], spectra[m->m.k_spec + b]);
      f[b] += MAT_SPEC(m, 1, ks, b) * F * common * SIDE(b);
    }
    pdf += pdf_g;
  }
#undef SIDE
  return pdf * side_pdf;
}

// Samples wi. weight[] receives f * |cos| / pdf. Returns false if the path
// ends. *specular is set for the discrete lobes.
inline bool bsdf_sample(const ShadeMaterial* m, __global const float* spectra, LobeWeights lw,
                        float3 n, float3 wo, float4 u, float3* wi, float* weight, bool* specular,
                        float* pdf_out) {
  float3 nf = dot(n, wo) < 0.0f ? -n : n;  // normal on the side of wo
  float cos_o = dot(nf, wo);
  *specular = false;
  float sel = u.z;
  if (sel < lw.w_r) {  // perfect specular reflection
    *wi = 2.0f * cos_o * nf - wo;
    *specular = true;
    float F = 1.0f;
    if (m->m.specular_fresnel == MAT_FRESNEL_DIELECTRIC)
      F = fresnel_dielectric(dot(n, wo), 1.0f, m->m.eta);
    for (int b = 0; b < TOF_NBANDS; ++b) weight[b] = MAT_SPEC(m, 2, kr, b) * F / lw.w_r;
    *pdf_out = 1.0f;
    return true;
  }
  sel -= lw.w_r;
  if (sel < lw.w_t) {  // perfect specular transmission
    bool entering = dot(n, wo) > 0.0f;
    float ei = entering ? 1.0f : m->m.eta, et = entering ? m->m.eta : 1.0f;
    float F = 0.0f;
    if (m->m.specular_fresnel == MAT_FRESNEL_DIELECTRIC) F = fresnel_dielectric(dot(n, wo), 1.0f, m->m.eta);
    float eta = ei / et;
    float sin2_t = eta * eta * fmax(0.0f, 1.0f - cos_o * cos_o);
    if (sin2_t >= 1.0f) return false;  // total internal reflection: the Kr lobe covers it
    float cos_t = sqrt(1.0f - sin2_t);
    *wi = -eta * wo + (eta * cos_o - cos_t) * nf;
    *specular = true;
    for (int b = 0; b < TOF_NBANDS; ++b)
      weight[b] = MAT_SPEC(m, 3, kt, b) * (1.0f - F) * (eta * eta) / lw.w_t;
    *pdf_out = 1.0f;
    return true;
  }
  sel -= lw.w_t;
#ifdef TOF_HAS_DISNEY
  if (m->m.distribution == MAT_DIST_DISNEY) {
    if (!bsdf_sample_disney(m, spectra, lw, n, wo, u, sel, wi)) return false;
  } else
#endif
#ifdef TOF_HAS_MICROFACET
  if (m->m.distribution == MAT_DIST_TR) {
    if (!bsdf_sample_tr(m, lw, n, wo, u, sel, wi)) return false;
  } else
#endif
  {
    float3 t, bt;
    make_frame(nf, &t, &bt);
#ifdef TOF_HAS_TRANSLUCENT
    // Which side: the rest of the lobe-selection number, uniform and
    // independent of the direction numbers.
    float side_u = sel < lw.w_d ? sel / lw.w_d : (sel - lw.w_d) / fmax(lw.w_g, 1e-30f);
#endif
    if (sel < lw.w_d) {
      *wi = frame_to_world_1(cosine_hemisphere_1(u.x, u.y), t, bt, nf);  // lambert_sample_1, the frame shared
    } else {
      float e = m->m.exponent;
      float cos_h = pow(u.x, 1.0f / (e + 1.0f));
      float sin_h = sqrt(fmax(0.0f, 1.0f - cos_h * cos_h));
      float2 cs = cos_sin_2pi(u.y);  // phi = 2 pi u.y
      float3 wh = sin_h * cs.x * t + sin_h * cs.y * bt + cos_h * nf;
      if (dot(wo, wh) < 0.0f) wh = -wh;
      *wi = 2.0f * dot(wo, wh) * wh - wo;
    }
#ifdef TOF_HAS_TRANSLUCENT
    // A reflection below the horizon is no sample: mirrored (or not) it
    // would be taken for the other side's, whose pdf does not hold it.
    if (dot(nf, *wi) <= 0.0f) return false;
    if (side_u < m->m.p_transmit) *wi -= 2.0f * dot(nf, *wi) * nf;  // to the other side
#endif
  }
  float f[TOF_NBANDS];
  // Mixture pdf over the non-specular lobes, scaled by their share.
  float pdf = bsdf_eval(m, spectra, lw, n, wo, *wi, f);
  if (pdf <= 0.0f) return false;
  float cos_i = fabs(dot(n, *wi));
  for (int b = 0; b < TOF_NBANDS; ++b) weight[b] = f[b] * cos_i / pdf;
  *pdf_out = pdf;
  return true;
}
#endif
