// A path's surface vertex, one implementation for the wavefront's shade
// stage and the fused kernel (shade_path, kernels/stages/shade.cl) and for
// the lanes kernel's lanes it does not shade in vector types
// (kernels/stages/trace_lanes.cl): the emission seen (with its MIS weight),
// the material at the hit (mix, textures, bump maps, opacity), the light
// sample and its MIS weight, the next direction from the BSDF, Russian
// roulette, the optical path length. The caller reads and writes the path's
// state and records what it hands back.
#ifndef TOF_VERTEX_CL
#define TOF_VERTEX_CL
#include "common/args.cl"
#include "common/camera.cl"  // camera_first_hit
#include "common/interaction.cl"
#include "common/light.cl"
#include "common/material.cl"
#include "common/mis.cl"
#include "common/ray_offset.cl"
#include "common/records.cl"
#include "common/texture.cl"  // material_at; the texture code only with TOF_HAS_TEXTURES
#include "common/queue.cl"    // SHADE_CONTINUE, SHADE_SHADOW
#include "common/nlos.cl"     // Camera "nlos", compiled in by TOF_HAS_NLOS
#include "common/medium.cl"   // RAY_W, MEDIUM_AFTER

// What a surface vertex (shade_vertex) hands its caller to record or to
// trace: the emission record of an emitter it sees (SHADE_EMISSION) and its
// light sample's shadow ray (SHADE_SHADOW), as the path state holds them.
#define SHADE_EMISSION 4u
typedef struct {
  float em[TOF_NBANDS];  // the path's throughput times the emitter's spectrum (add_emission's c)
  float em_w, em_len;    // its MIS weight (1 without MIS) and total path length
  float4 shadow_o, shadow_d;      // shadow_o, shadow_d of the path state
  float shadow_l[TOF_NBANDS];     // shadow_l: the connection's contribution if unoccluded
} VertexOut;

// The weight of the emission of area light `area_light` (>= 0) at the hit h
// (geometric normal ng) seen along d: 1 after a specular bounce or from the
// camera, the power heuristic's for a glossy vertex's BSDF ray (ms: the MIS
// state, TOF_HAS_MIS); false where it is not counted (its back, or seen by a
// non-specular ray that MIS does not weigh).
inline bool shade_emission_weight(const Scene* sc, int area_light, bool specular, float4 ms, float4 h, float3 ng,
                                  float3 d, float* w) {
  bool see_emitter = specular;
#ifdef TOF_HAS_MIS
  const bool mis_hit = !specular && ms.x > 0.0f;  // a glossy vertex's BSDF ray: emitters count, weighted
  see_emitter = specular || mis_hit;
#endif
  if (!see_emitter) return false;
  __global const Light* L = &sc->lights[area_light];
  float c = dot(ng, -d);
  if (!(c > 0.0f || (L->flags & LIGHT_TWOSIDED))) return false;
  *w = 1.0f;
#ifdef TOF_HAS_MIS
  if (!specular) {  // this point's light_sample density from the glossy vertex, ms.y + h.x away
    uint li = area_light_of_prim(sc, area_light, as_uint(h.y));
    *w = mis_power(ms.x, area_light_pdf(sc, li, normalize(ng), d, ms.y + h.x));
  }
#endif
  return true;
}

// The surface vertex of path i at this depth (pixel_id, sample_id: its
// pixel and sample), where its ray (*o4: origin and path length so far,
// *d4: direction and RAY_W) found the hit h; tp: its throughput, *ms its
// MIS state (common/mis.cl; (0, 0, 1, 0) without TOF_MIS_STATE), medium the
// medium the ray crossed (TOF_HAS_MEDIA). Returns the SHADE_* bits: the
// emission and shadow ray in *out, and with SHADE_CONTINUE the next ray in
// *o4, *d4, the throughput in tp and the MIS state in *ms. Writes the
// groundtruth film's first_hit[i] and first_len[i] at depth 0 (none where
// first_len is 0: trace_lanes binning its records itself, whose batches may
// hold more paths than the path state). One
// implementation for shade_path (the wavefront and the fused kernel) and for
// the lanes trace_lanes does not shade in vectors (kernels/stages/trace_lanes.cl).
inline uint shade_vertex(const Scene* sc, __constant RenderParams* P, uint i, uint pixel_id, uint sample_id,
                         uint depth, float4 h, float4* o4, float4* d4, float* tp, float4* ms, int medium,
                         __global float* first_len, __global float2* first_hit, VertexOut* out) {
  (void)medium;
  uint push = 0u;
  float3 d = d4->xyz;
  float path_len = o4->w;
  const bool specular = RAY_SPECULAR(d4->w);
  Interaction it = interaction_at(sc, o4->xyz, d, h);
#ifdef TOF_OPTICAL_LENGTH
  const float eta_here = ms->z;  // the medium the segment crossed: its optical length
  path_len += eta_here * h.x;
#else
  path_len += h.x;
#endif
  const bool past_cut = path_len >= P->path_cut_m;  // the first vertex past the range: its records count as outside
  SurfaceInfo sf = sc->surfaces[it.surface];
  float3 wo = -d;
#ifdef TOF_HAS_NLOS
  if (depth == 1u && !nlos_arrival(sc, P, first_hit[i], h, &it, d, tp)) return push;
#endif

#ifdef TOF_HAS_AREA_LIGHTS
  if (sf.area_light >= 0 && shade_emission_weight(sc, sf.area_light, specular, *ms, h, it.ng, d, &out->em_w)) {
    for (int b = 0; b < TOF_NBANDS; ++b) out->em[b] = tp[b] * sc->spectra[sc->lights[sf.area_light].spectrum + b];
    out->em_len = path_len;
    push |= SHADE_EMISSION;
  }
#endif

  ulong global_sample = (ulong)pixel_id * P->total_spp + sample_id;
  Rng rng = rng_make(P->seed, global_sample, 1u + depth * 4u);
  // Mix materials pick one of theirs, textured parameters are evaluated at
  // the hit and bump maps tilt it.ns (common/texture.cl).
  ShadeMaterial sm;
  bool mixed;
  float mw[TOF_NBANDS];
  material_at(sc, sf.material, h, &it, &rng, &sm, &mixed, mw);
  if (mixed)
    for (int b = 0; b < TOF_NBANDS; ++b) tp[b] *= mw[b];
  const ShadeMaterial* m = &sm;

  // uber's opacity: with probability 1 - opacity the surface is not there.
  if (m->m.opacity < 1.0f) {
    float4 uo = rng_next4(&rng);
    if (uo.x >= m->m.opacity) {
      if (depth + 1u >= P->max_depth || past_cut) return push;
      float3 org = offset_ray_origin(it.p, it.p_err, it.ng, d);
      *o4 = (float4)(org, path_len);
      *d4 = (float4)(d, RAY_W(specular, MEDIUM_AFTER(sf.flags, it.ng, d, medium)));
      // The emitter MIS may find is still the glossy vertex's.
      *ms = (float4)(ms->x, ms->y + h.x, ms->z, 0.0f);
      return (push & SHADE_EMISSION) | SHADE_CONTINUE;
    }
  }
#ifdef TOF_HAS_MIS
  // tofdirect, directlighting: a glossy vertex's BSDF ray looks for emitters only.
  if (P->integrator != INTEGRATOR_PATH && !specular && ms->x > 0.0f) return push;
#endif

  LobeWeights lw = material_lobes(m);
  if (material_is_black(lw)) return push;
  // The groundtruth film's first hit (first_len is set below, on the same paths).
  const bool first = depth == 0u && first_len != 0;  // the groundtruth film's outputs
  if (first) first_hit[i] = camera_first_hit(P, path_len, d);
  bool sample_lights = P->integrator == INTEGRATOR_PATH || depth == 0u ||
                       (P->integrator == INTEGRATOR_DIRECT_SPECULAR && specular);
#ifdef TOF_HAS_MIS
  // A glossy vertex weighs its light sample against the BSDF ray it traces
  // next (the last vertex traces none, so its light sample counts whole).
  const bool mis_vertex = sample_lights && bsdf_glossy(m, lw) && depth + 1u < P->max_depth && !past_cut;
#endif

  // A lone delta light needs no numbers: they are skipped, not drawn
  // (Philox, or four Owen-scrambled Sobol' numbers, a vertex saved).
  float4 ul = light_sample_uses_numbers(sc, P) ? sampler_next4(P, &rng, pixel_id, sample_id, LD_DIM_LIGHT(depth))
                                                : sampler_skip4(P, &rng);
  if (sample_lights && lw.w_d + lw.w_g > 0.0f) {
    LightSample ls;
#ifdef TOF_HAS_NLOS
    if (nlos_spot_sample(sc, pixel_id, &it, &rng, &ls)) {
#else
    if (light_sample(sc, P, it.p, ul, &ls)) {
#endif
#ifdef TOF_OPTICAL_LENGTH
      float total_len = path_len + eta_here * ls.seg_len;  // the connection lies in the vertex's medium
#else
      float total_len = path_len + ls.seg_len;
#endif
      if (first) first_len[i] = total_len;
      float f[TOF_NBANDS];
      float pdf_bsdf = bsdf_eval(m, sc->spectra, lw, it.ns, wo, ls.wi, f);
      float cos_i = fabs(dot(it.ns, ls.wi));
      float w = cos_i * ls.factor;
#ifdef TOF_HAS_MIS
      if (mis_vertex && ls.pdf_sa > 0.0f) w *= mis_power(ls.pdf_sa, pdf_bsdf);  // delta lights: 0, weight 1
#else
      (void)pdf_bsdf;
#endif
      float sum = 0.0f;
      for (int b = 0; b < TOF_NBANDS; ++b) {
        float c = tp[b] * f[b] * sc->spectra[ls.spectrum + b] *
                  light_sample_band(&ls, sc->light_data, b) * w;
        out->shadow_l[b] = c;
        sum += c;
      }
      if (sum > 0.0f) {  // a connection past the range is traced and counted as outside
        // Both ends off their surfaces by their error bounds; a point light's
        // ray ends at the light (a relative 1e-4 short of it let a light
        // just behind a surface shine through).
        float3 org = offset_ray_origin(it.p, it.p_err, it.ng, ls.wi);
        float3 to = offset_ray_target(ls.point, ls.p_err, ls.n, org) - org;
        out->shadow_o = (float4)(org, total_len);
        out->shadow_d = (float4)(to, SHADOW_W(MEDIUM_AFTER(sf.flags, it.ng, ls.wi, medium)));
        push |= SHADE_SHADOW;
      }
    } else if (first) {
      first_len[i] = path_len;
    }
  } else if (first) {
    first_len[i] = path_len;
  }

  // Continue the path.
  if (depth + 1u >= P->max_depth || past_cut) return push;
  float4 ub = sampler_next4(P, &rng, pixel_id, sample_id, LD_DIM_BSDF(depth));
  float3 wi;
  float weight[TOF_NBANDS];
  bool spec = false;
  float pdf = 0.0f;
  bool specular_only = P->integrator != INTEGRATOR_PATH;
#ifdef TOF_HAS_MIS
  if (mis_vertex) specular_only = false;  // its non-specular ray looks for emitters (above), then ends
#endif
  if (specular_only) {
    // Direct lighting follows only the specular lobes (pbrt-v2 directlighting).
    if (lw.w_r + lw.w_t <= 0.0f) return push;
    float s = lw.w_r + lw.w_t;
    lw.w_r /= s;
    lw.w_t /= s;
    lw.w_d = 0.0f;
    lw.w_g = 0.0f;
  }
#ifdef TOF_HAS_NLOS
  if (depth == 0u) {  // leaving the sensed wall point: the hidden geometry or the BSDF (common/nlos.cl)
    float2 carry;
    if (!nlos_leave_wall(sc, P, pixel_id, sample_id, m, lw, &it, wo, ub, tp, &wi, &spec, &carry)) return push;
    first_hit[i] = carry;
    float3 org = offset_ray_origin(it.p, it.p_err, it.ng, wi);
    *o4 = (float4)(org, path_len);
    *d4 = (float4)(wi, spec ? 1.0f : 0.0f);  // the MIS state stays
    return push | SHADE_CONTINUE;
  }
#endif
  if (!bsdf_sample(m, sc->spectra, lw, it.ns, wo, ub, &wi, weight, &spec, &pdf)) return push;
  float tmax = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) {
    float t = tp[b] * weight[b];
    tp[b] = t;
    tmax = fmax(tmax, t);
  }
  if (!(tmax > 0.0f)) return push;
  if (!russian_roulette(P, depth + 1u, ub.w, tmax, tp)) return push;
  float3 org = offset_ray_origin(it.p, it.p_err, it.ng, wi);
  *o4 = (float4)(org, path_len);
  *d4 = (float4)(wi, RAY_W(spec, MEDIUM_AFTER(sf.flags, it.ng, wi, medium)));
  float next_pdf = 0.0f, eta_next = ms->z;
#ifdef TOF_HAS_MIS
  if (mis_vertex && !spec) next_pdf = pdf;
#endif
#ifdef TOF_OPTICAL_LENGTH
  // A transmission through a dielectric enters it (wo on the side the normal
  // points to, bsdf_sample's convention) or leaves it, back into air.
  if (material_refracts(m) && dot(it.ns, wo) * dot(it.ns, wi) < 0.0f) eta_next = dot(it.ns, wo) > 0.0f ? m->m.eta : 1.0f;
#endif
  *ms = (float4)(next_pdf, 0.0f, eta_next, 0.0f);
  return push | SHADE_CONTINUE;
}
#endif
