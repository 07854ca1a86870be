// Camera "nlos": a relay-wall capture (docs/nlos.md). Compiled only for NLOS
// scenes (TOF_HAS_NLOS); the tables are in light_data (shared/nlos.h,
// written by host/flatten/flatten_nlos.cpp).
//
// The measured quantity of pixel (sensor point s, laser point l) is the
// radiance leaving the wall point S_s towards the sensor, per path-length
// bin, from light that entered through the laser spot X_l. A path starts at
// S_s (its first ray ends there: nlos_path_start) and is a tofpath path from
// then on, with two changes:
// * the light sample of every vertex x is the spot (nlos_spot_sample). The
//   laser delivers `power` W to X_l as a delta beam from direction w_l, so
//   the spot reflects like a point source of intensity
//     I(w) = power f_w(w_l, w) |cos theta_w(w)|
//   (f_w: the wall's BSDF at X_l): with L_o(w) = f_w E and E = power / dA,
//   I = L_o dA |cos theta_w|. The connection adds f_x I(w) |cos theta_x| / d^2.
// * the first bounce (leaving S_s, nlos_leave_wall) combines two strategies
//   by multi-sample MIS with the balance heuristic: a share alpha of a
//   pixel's samples (the camera's "hiddensampling", 0.5 by default,
//   nlos_samples_hidden) take a uniform point on the hidden geometry (every
//   triangle off the relay wall's planes, by area), the others the wall's
//   BSDF (cosine-weighted for Lambert). Either
//   way the next vertex y is the first hit; its weight f_x |cos_x| |cos_y| /
//   d^2 over the combined density (in area measure) of producing y as that
//   first hit,
//     alpha p_A(y) + (1 - alpha) p_bsdf(w) |cos_y| / d^2,
//   is applied when y is known (nlos_arrival): the film's division by spp
//   completes the balance heuristic's sum. An area sample whose ray hits
//   something else first is dropped (its point was not visible). A fixed
//   share, not a random choice per sample: a pixel's estimate then has no
//   binomial noise in how many of its samples reach a small hidden object.
//   The path carries p_bsdf(w) and the sampled triangle's table index from
//   the first bounce to the second in first_hit (the groundtruth film's
//   field: NLOS scenes render histograms only).
#ifndef TOF_NLOS_CL
#define TOF_NLOS_CL
#ifdef TOF_HAS_NLOS
#include "common/interaction.cl"
#include "common/light.cl"
#include "common/material.cl"
#include "common/texture.cl"
#include "shared/nlos.h"

inline __global const float* nlos_header(const Scene* sc) { return sc->light_data + sc->lights[0].data; }

// The first-bounce strategy of a pixel's sample s: the hidden geometry where
// floor((s + 1) k / 1024) > floor(s k / 1024), k = NLOS_ALPHA (the share in
// 1024ths), so that floor(total_spp k / 1024) of the pixel's samples do,
// spread evenly over them (any split of the samples picks the same ones).
inline bool nlos_samples_hidden(__global const float* hd, uint s) {
  ulong k = (ulong)hd[NLOS_ALPHA];
  return ((ulong)(s + 1u) * k) / 1024ul > ((ulong)s * k) / 1024ul;
}

// The 2D point of a pixel's j-th hidden-geometry sample (of n): point j of
// Sobol' (0,2)-sequence, Owen-scrambled per pixel (ld_owen_rev,
// common/sampling.cl), so the pixel's n points stratify the hidden area
// whatever the sampler; uniform each, as any scrambled point.
inline float2 nlos_area_sample2(__constant RenderParams* P, uint pixel, uint j) {
  uint h = ld_hash(P->seed, pixel, 0x4E4C4F53u);
  uint x = ld_owen_rev(j, ld_mix32(h ^ 0x68E31DA4u));
  uint y = ld_owen_rev(sobol2_bits_rev(j), ld_mix32(h ^ 0xB5297A4Du));
  return (float2)(bits_to_float(x), bits_to_float(y));
}

// Their share alpha of the pixel's samples.
inline float nlos_alpha(__global const float* hd, __constant RenderParams* P) {
  ulong k = (ulong)hd[NLOS_ALPHA];
  return (float)(((ulong)P->total_spp * k) / 1024ul) / (float)P->total_spp;
}

// The sensor grid point s and laser grid point l of raster pixel px_id.
inline void nlos_indices(__global const float* hd, uint px_id, uint* s, uint* l) {
  uint n = (uint)hd[NLOS_SX] * (uint)hd[NLOS_SY];
  uint scan = (uint)hd[NLOS_SCAN];
  *s = px_id % n;
  *l = scan == NLOS_SCAN_CONFOCAL ? *s : scan == NLOS_SCAN_SINGLE ? 0u : px_id / n;
}

// Path i's first ray: it ends at the sensed wall point, from the side of the
// sensor; the path length starts at minus its length (plus the device legs
// with devicelegs), so the wall point is at length 0.
inline void nlos_path_start(const Scene* sc, __constant RenderParams* P, __global const uint* pixel_list, uint i,
                            float4* o, float4* d, float2* film) {
  __global const float* hd = nlos_header(sc);
  uint px_id = pixel_list[i / P->spp_batch];
  uint s, l;
  nlos_indices(hd, px_id, &s, &l);
  __global const float* se = hd + (uint)hd[NLOS_SENSORS] + s * NLOS_SENSOR_FLOATS;
  __global const float* sp = hd + (uint)hd[NLOS_SPOTS] + l * NLOS_SPOT_FLOATS;
  *o = (float4)(se[0], se[1], se[2], se[3] + sp[13]);
  *d = (float4)(se[4], se[5], se[6], 0.0f);
  *film = (float2)((float)(px_id % (uint)P->width) + 0.5f, (float)(px_id / (uint)P->width) + 0.5f);
}

// The light sample of vertex it: the laser spot of the path's pixel, as a
// point source of intensity power f_w(w_l, w) |cos theta_w| (ls->spot holds
// f_w |cos theta_w| per band, the laser's spectrum the power). False where
// the spot is the vertex itself or sends nothing towards it.
inline bool nlos_spot_sample(const Scene* sc, uint pixel_id, const Interaction* it, Rng* rng, LightSample* ls) {
  __global const float* hd = nlos_header(sc);
  uint s, l;
  nlos_indices(hd, pixel_id, &s, &l);
  __global const float* sp = hd + (uint)hd[NLOS_SPOTS] + l * NLOS_SPOT_FLOATS;
  float3 X = (float3)(sp[0], sp[1], sp[2]);
  float3 dv = X - it->p;
  float d2 = dot(dv, dv);
  float eps = hd[NLOS_EPS];
  if (!(d2 > eps * eps)) return false;
  float dist = sqrt(d2);
  float3 wi = dv / dist;
  // The spot's surface as a hit of the ray from sp[4..6] (host-made).
  float3 so = (float3)(sp[4], sp[5], sp[6]);
  float4 h = (float4)(sp[3], sp[7], sp[11], sp[12]);
  Interaction si = interaction_at(sc, so, normalize(X - so), h);
  ShadeMaterial sm;
  bool mixed;
  float mw[TOF_NBANDS];
  material_at(sc, sc->surfaces[si.surface].material, h, &si, rng, &sm, &mixed, mw);
  LobeWeights lw = material_lobes(&sm);
  float3 wl = (float3)(sp[8], sp[9], sp[10]);
  float f[TOF_NBANDS];
  bsdf_eval(&sm, sc->spectra, lw, si.ns, -wi, wl, f);
  float cos_w = fabs(dot(si.ns, wi));
  float sum = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) {
    ls->spot[b] = f[b] * cos_w * (mixed ? mw[b] : 1.0f);
    sum += ls->spot[b];
  }
  if (!(sum > 0.0f)) return false;
  ls->point = X;
  ls->n = si.ng;
  ls->p_err = si.p_err;
  ls->wi = wi;
  ls->dist = dist;
  ls->seg_len = dist;
  ls->factor = 1.0f / d2;
  ls->spectrum = sc->lights[0].spectrum;
#ifdef TOF_HAS_LIGHT_MAPS
  ls->has_tex = false;
#endif
  return true;
}

// The first bounce, leaving the sensed point (depth 0): the next direction by
// the mixture above; tp becomes tp f |cos| (the density is divided at the
// next vertex, nlos_arrival). Returns false where the path ends.
inline bool nlos_leave_wall(const Scene* sc, __constant RenderParams* P, uint pixel_id, uint sample_id,
                            const ShadeMaterial* m, LobeWeights lw, const Interaction* it, float3 wo, float4 ub,
                            float* tp, float3* wi, bool* spec, float2* carry) {
  __global const float* hd = nlos_header(sc);
  float pdf = 0.0f;
  float fc[TOF_NBANDS];
  uint k = 0u;  // the hidden triangle's table index + 1; 0: the BSDF's sample
  *spec = false;
  if (nlos_samples_hidden(hd, sample_id)) {
    uint n = (uint)hd[NLOS_HIDDEN_N];
    __global const float* cdf = hd + (uint)hd[NLOS_HIDDEN_CDF];
    // This sample's rank among the pixel's hidden-geometry samples; its
    // point: a triangle by the CDF with u.x, u.x rescaled within the
    // triangle's step and u.y placing the point (area-preserving, so the
    // stratification carries over to the hidden area).
    uint rank = (uint)(((ulong)sample_id * (ulong)hd[NLOS_ALPHA]) / 1024ul);
    float2 u = nlos_area_sample2(P, pixel_id, rank);
    uint j = cdf_find(cdf, n, u.x);
    float c0 = j > 0u ? cdf[j - 1u] : 0.0f, pj = cdf[j] - c0;
    float ux = pj > 0.0f ? clamp((u.x - c0) / pj, 0.0f, 1.0f) : u.x;
    TriIndex t = sc->tris[PRIM_INDEX(as_uint(cdf[n + j]))];
    float3 p0 = sc->positions[t.v[0]].xyz, p1 = sc->positions[t.v[1]].xyz, p2 = sc->positions[t.v[2]].xyz;
    float su = sqrt(ux);
    float b0 = 1.0f - su, b1 = u.y * su;
    float3 y = b0 * p0 + b1 * p1 + (1.0f - b0 - b1) * p2;
    float3 dv = y - it->p;
    float l2 = dot(dv, dv);
    if (!(l2 > 0.0f)) return false;
    *wi = dv * rsqrt(l2);
    float f[TOF_NBANDS];
    pdf = bsdf_eval(m, sc->spectra, lw, it->ns, wo, *wi, f);
    float c = fabs(dot(it->ns, *wi));
    for (int b = 0; b < TOF_NBANDS; ++b) fc[b] = f[b] * c;
    k = j + 1u;
  } else {
    float weight[TOF_NBANDS];
    if (!bsdf_sample(m, sc->spectra, lw, it->ns, wo, ub, wi, weight, spec, &pdf)) return false;
    if (*spec) {  // a specular wall: no density to mix with, the weight is final
      for (int b = 0; b < TOF_NBANDS; ++b) tp[b] *= weight[b];
      *carry = (float2)(-1.0f, 0.0f);
      return true;
    }
    for (int b = 0; b < TOF_NBANDS; ++b) fc[b] = weight[b] * pdf;
  }
  float tmax = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) {
    tp[b] *= fc[b];
    tmax = fmax(tmax, tp[b]);
  }
  if (!(tmax > 0.0f)) return false;
  *carry = (float2)(pdf, (float)k);
  return true;
}

// The second vertex (depth 1, hit h along unit d): divides tp by the first
// bounce's mixture density; false where an area sample was occluded (the
// path ends) or the density is 0.
inline bool nlos_arrival(const Scene* sc, __constant RenderParams* P, float2 carry, float4 h, const Interaction* it,
                         float3 d, float* tp) {
  if (carry.x < 0.0f) return true;
  __global const float* hd = nlos_header(sc);
  uint prim = as_uint(h.y);
  uint k = (uint)carry.y;
  uint n = (uint)hd[NLOS_HIDDEN_N];
  __global const float* cdf = hd + (uint)hd[NLOS_HIDDEN_CDF];
  if (k > 0u && prim != as_uint(cdf[n + k - 1u])) return false;
  float cos_y = fabs(dot(it->ng, d));
  if (!(cos_y > 0.0f)) return false;
  bool hidden = false;
  if (PRIM_KIND(prim) == PRIM_TRIANGLE) {
    float sh = hd[(uint)hd[NLOS_SURF_HIDDEN] + it->surface];
    if (sh == 1.0f) {
      hidden = true;
    } else if (sh == 2.0f && n > 0u) {  // a shape with wall and hidden triangles: is prim in the list?
      __global const float* refs = cdf + n;
      uint lo = 0u, hi = n - 1u;
      while (lo < hi) {
        uint mid = (lo + hi) / 2u;
        if (as_uint(refs[mid]) < prim) lo = mid + 1u; else hi = mid;
      }
      hidden = as_uint(refs[lo]) == prim;
    }
  }
  float alpha = nlos_alpha(hd, P);
  float pa = hidden ? alpha / hd[NLOS_HIDDEN_AREA] : 0.0f;
  float denom = pa * (h.x * h.x) / cos_y + (1.0f - alpha) * carry.x;
  if (!(denom > 0.0f)) return false;
  float inv = 1.0f / denom;
  for (int b = 0; b < TOF_NBANDS; ++b) tp[b] *= inv;
  return true;
}
#endif  // TOF_HAS_NLOS
#endif
