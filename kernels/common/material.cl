// BSDFs: a material is a sum of lobes (Lambert/Oren-Nayar, Torrance-Sparrow
// with a Blinn distribution, perfect specular reflection and transmission),
// as pbrt-v2's matte, plastic, uber, mirror, glass, metal and substrate build
// them. Directions are world space; n is the shading normal.
#ifndef TOF_MATERIAL_CL
#define TOF_MATERIAL_CL
#include "common/sampling.cl"

inline float fresnel_dielectric(float cos_i, float eta_i, float eta_t) {
  cos_i = clamp(cos_i, -1.0f, 1.0f);
  if (cos_i < 0.0f) {  // leaving the medium
    float tmp = eta_i;
    eta_i = eta_t;
    eta_t = tmp;
    cos_i = -cos_i;
  }
  float sin_t = eta_i / eta_t * sqrt(fmax(0.0f, 1.0f - cos_i * cos_i));
  if (sin_t >= 1.0f) return 1.0f;
  float cos_t = sqrt(fmax(0.0f, 1.0f - sin_t * sin_t));
  float rpar = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
  float rperp = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
  return 0.5f * (rpar * rpar + rperp * rperp);
}

inline float fresnel_conductor(float cos_i, float eta, float k) {
  float c2 = cos_i * cos_i;
  float t = (eta * eta + k * k);
  float tmp = t * c2;
  float rpar2 = (tmp - (2.0f * eta * cos_i) + 1.0f) / (tmp + (2.0f * eta * cos_i) + 1.0f);
  float tmp_f = t;
  float rperp2 = (tmp_f - (2.0f * eta * cos_i) + c2) / (tmp_f + (2.0f * eta * cos_i) + c2);
  return 0.5f * (rpar2 + rperp2);
}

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

// Non-specular part: f(wo, wi) into f[], returns the mixture pdf of sampling wi.
inline float bsdf_eval(const ShadeMaterial* m, __global const float* spectra, LobeWeights lw,
                       float3 n, float3 wo, float3 wi, float* f) {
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
    pdf += lw.w_d * cos_i * TOF_INV_PI;
  }
  if (m->m.ks != TOF_NO_SPECTRUM && lw.w_g > 0.0f) {
    float3 wh = normalize(wo + wi);
    float cos_h = fmax(dot(n, wh), 0.0f);
    float oh = dot(wo, wh);
    float e = m->m.exponent;
    float D = (e + 2.0f) * (0.5f * TOF_INV_PI) * pow(cos_h, e);
    float G = fmin(1.0f, fmin(2.0f * cos_h * cos_o / oh, 2.0f * cos_h * cos_i / oh));
    float common = D * G / (4.0f * cos_o * cos_i);
    for (int b = 0; b < TOF_NBANDS; ++b) {
      float F = 1.0f;
      if (m->m.glossy_fresnel == MAT_FRESNEL_DIELECTRIC)
        F = fresnel_dielectric(dot(wi, wh), 1.0f, m->m.eta);
      else if (m->m.glossy_fresnel == MAT_FRESNEL_CONDUCTOR)
        F = fresnel_conductor(fabs(dot(wi, wh)), spectra[m->m.eta_spec + b], spectra[m->m.k_spec + b]);
      f[b] += MAT_SPEC(m, 1, ks, b) * F * common * SIDE(b);
    }
    pdf += lw.w_g * ((e + 1.0f) * pow(cos_h, e)) / (2.0f * TOF_PI * 4.0f * oh);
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
  float3 t, bt;
  make_frame(nf, &t, &bt);
#ifdef TOF_HAS_TRANSLUCENT
  // Which side: the rest of the lobe-selection number, uniform and
  // independent of the direction numbers.
  float side_u = sel < lw.w_d ? sel / lw.w_d : (sel - lw.w_d) / fmax(lw.w_g, 1e-30f);
#endif
  if (sel < lw.w_d) {
    float3 l = cosine_hemisphere((float2)(u.x, u.y));
    *wi = l.x * t + l.y * bt + l.z * nf;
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
  if (side_u < m->m.p_transmit) *wi -= 2.0f * dot(nf, *wi) * nf;  // to the other side
#endif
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
