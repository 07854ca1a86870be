// Consumes: the ray queue of this depth with its hits.
// Produces: an emission record (slot 2*depth) when an emitter is seen directly
// or through specular bounces, or by the BSDF-sampled ray of a glossy vertex
// (weighted by MIS, common/mis.cl); one shadow ray per light sample (shadow queue);
// the continued path in the other ray queue. Russian roulette keeps the
// estimate unbiased. A histogram's paths end at the first vertex past the
// range (path_cut_m): every later record would lie past it too. That vertex
// still records its emission and light sample, which the film counts as
// outside, so the out-of-range warning's lower bound is not 0 when paths
// start past the range (a scene in millimetres read as metres).
#include "common/args.cl"
#include "common/camera.cl"  // camera_first_hit
#include "common/interaction.cl"
#include "common/light.cl"
#include "common/material.cl"
#include "common/mis.cl"
#include "common/ray_offset.cl"
#include "common/records.cl"
#include "common/texture.cl"  // material_at; the texture code only with TOF_HAS_TEXTURES
#include "common/queue.cl"
#include "common/nlos.cl"  // Camera "nlos", compiled in by TOF_HAS_NLOS
#include "common/medium.cl"  // participating media, compiled in by TOF_HAS_MEDIA

#ifdef TOF_EMISSION_RECORDS
// The emission record of an emitter seen at this depth: the path's
// throughput times the emitter's spectrum, times texel[b] where an
// environment map scales it (texel 0: none), times the MIS weight w (1
// without MIS).
inline void add_emission(__constant RenderParams* P, __global float* throughput, __global float* radiance,
                         __global float* rec_len, __global float* rec_val, __global const float* spectra,
                         uint spec_off, const float* texel, uint i, uint depth, float length_m, float w) {
  float c[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) {
    c[b] = BAND(throughput, b, i) * spectra[spec_off + b];
    if (texel) c[b] *= texel[b];
  }
  record_write(P, radiance, rec_len, rec_val, i, REC_SLOT_EMISSION(depth), length_m, c, w);
}
#endif

// Shades the hit of path i at this depth; returns the SHADE_* queues the
// path goes to (the kernel appends it, aggregated per work-group).
inline uint shade_path(STAGE_PARAMS, uint i, uint depth) {
  SCENE_INIT(sc);
  uint push = 0u;

  float4 h = hit[i];
  float4 o4 = ray_o[i], d4 = ray_d[i];
#ifdef TOF_HAS_MEDIA
  // Free flight and interface surfaces first: the path may scatter in a
  // medium (a medium vertex) before it reaches a surface it shades.
  int medium = RAY_MEDIUM(d4.w);
  if (media_advance(STAGE_ARGS, i, depth, &o4, d4.xyz, &h, &medium, &push)) return push;
#endif
  float3 d = d4.xyz;
  float path_len = o4.w;
  bool specular = RAY_SPECULAR(d4.w);
#ifdef TOF_MIS_STATE
  const float4 ms = mis[i];
#endif
#ifdef TOF_HAS_MIS
  const bool mis_hit = !specular && ms.x > 0.0f;  // a glossy vertex's BSDF ray: emitters count, weighted
#endif

  if (h.x < 0.0f) {  // escaped: only an infinite light is left to see
#ifdef TOF_HAS_INFINITE_LIGHT
    bool see_sky = specular;
    float w_sky = 1.0f;
#ifdef TOF_HAS_MIS
    if (mis_hit && P->infinite_light != TOF_NO_SPECTRUM) {
      see_sky = true;
      w_sky = mis_power(ms.x, infinite_light_pdf(&sc, P->infinite_light, d));
    }
#endif
    if (P->infinite_light != TOF_NO_SPECTRUM && see_sky) {
      __global const Light* IL = &sc.lights[P->infinite_light];
      float texel[TOF_NBANDS];
      const bool mapped = infinite_light_texel(&sc, IL, d, texel);
      add_emission(P, throughput, radiance, rec_len, rec_val, sc.spectra, IL->spectrum, mapped ? texel : 0, i, depth,
                   path_len, w_sky);
    }
#endif
    return push;
  }
  Interaction it = interaction_at(&sc, o4.xyz, d, h);
#ifdef TOF_OPTICAL_LENGTH
  const float eta_here = ms.z;  // the medium the segment crossed: its optical length
  path_len += eta_here * h.x;
#else
  path_len += h.x;
#endif
  const bool past_cut = path_len >= P->path_cut_m;  // the first vertex past the range: its records count as outside
  // The path's throughput: read once, written back once where the path goes on.
  float tp[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) tp[b] = BAND(throughput, b, i);
  SurfaceInfo sf = sc.surfaces[it.surface];
  float3 wo = -d;
#ifdef TOF_HAS_NLOS
  if (depth == 1u && !nlos_arrival(&sc, P, first_hit[i], h, &it, d, tp)) return push;
#endif

#ifdef TOF_HAS_AREA_LIGHTS
  bool see_emitter = specular;
#ifdef TOF_HAS_MIS
  see_emitter = specular || mis_hit;
#endif
  if (sf.area_light >= 0 && see_emitter) {
    __global const Light* L = &sc.lights[sf.area_light];
    float c = dot(it.ng, wo);
    if (c > 0.0f || (L->flags & LIGHT_TWOSIDED)) {
      float w_em = 1.0f;
#ifdef TOF_HAS_MIS
      if (!specular) {  // this point's light_sample density from the glossy vertex, ms.y + h.x away
        uint li = area_light_of_prim(&sc, sf.area_light, as_uint(h.y));
        w_em = mis_power(ms.x, area_light_pdf(&sc, li, normalize(it.ng), d, ms.y + h.x));
      }
#endif
      add_emission(P, throughput, radiance, rec_len, rec_val, sc.spectra, L->spectrum, 0, i, depth, path_len, w_em);
    }
  }
#endif

  uint pixel_id = pixel_list[i / P->spp_batch], sample_id = P->sample_offset + i % P->spp_batch;
  ulong global_sample = (ulong)pixel_id * P->total_spp + sample_id;
  Rng rng = rng_make(P->seed, global_sample, 1u + depth * 4u);
  // Mix materials pick one of theirs, textured parameters are evaluated at
  // the hit and bump maps tilt it.ns (common/texture.cl).
  ShadeMaterial sm;
  bool mixed;
  float mw[TOF_NBANDS];
  material_at(&sc, sf.material, h, &it, &rng, &sm, &mixed, mw);
  if (mixed)
    for (int b = 0; b < TOF_NBANDS; ++b) tp[b] *= mw[b];
  const ShadeMaterial* m = &sm;

  // uber's opacity: with probability 1 - opacity the surface is not there.
  if (m->m.opacity < 1.0f) {
    float4 uo = rng_next4(&rng);
    if (uo.x >= m->m.opacity) {
      if (depth + 1u >= P->max_depth || past_cut) return push;
      for (int b = 0; b < TOF_NBANDS; ++b) BAND(throughput, b, i) = tp[b];
      float3 org = offset_ray_origin(it.p, it.p_err, it.ng, d);
      ray_o[i] = (float4)(org, path_len);
      ray_d[i] = (float4)(d, RAY_W(specular, MEDIUM_AFTER(sf.flags, it.ng, d, medium)));
#ifdef TOF_MIS_STATE
      mis[i] = (float4)(ms.x, ms.y + h.x, ms.z, 0.0f);  // the emitter MIS may find is still the glossy vertex's
#endif
      return SHADE_CONTINUE;
    }
  }
#ifdef TOF_HAS_MIS
  // tofdirect, directlighting: a glossy vertex's BSDF ray looks for emitters only.
  if (P->integrator != INTEGRATOR_PATH && mis_hit) return push;
#endif

  LobeWeights lw = material_lobes(m);
  if (material_is_black(lw)) return push;
  // The groundtruth film's first hit (first_len is set below, on the same paths).
  if (depth == 0u) first_hit[i] = camera_first_hit(P, path_len, d);
  bool sample_lights = P->integrator == INTEGRATOR_PATH || depth == 0u ||
                       (P->integrator == INTEGRATOR_DIRECT_SPECULAR && specular);
#ifdef TOF_HAS_MIS
  // A glossy vertex weighs its light sample against the BSDF ray it traces
  // next (the last vertex traces none, so its light sample counts whole).
  const bool mis_vertex = sample_lights && bsdf_glossy(m, lw) && depth + 1u < P->max_depth && !past_cut;
#endif

  // A lone delta light needs no numbers: they are skipped, not drawn
  // (Philox, or four Owen-scrambled Sobol' numbers, a vertex saved).
  float4 ul = light_sample_uses_numbers(&sc, P) ? sampler_next4(P, &rng, pixel_id, sample_id, LD_DIM_LIGHT(depth))
                                                 : sampler_skip4(P, &rng);
  if (sample_lights && lw.w_d + lw.w_g > 0.0f) {
    LightSample ls;
#ifdef TOF_HAS_NLOS
    if (nlos_spot_sample(&sc, pixel_id, &it, &rng, &ls)) {
#else
    if (light_sample(&sc, P, it.p, ul, &ls)) {
#endif
#ifdef TOF_OPTICAL_LENGTH
      float total_len = path_len + eta_here * ls.seg_len;  // the connection lies in the vertex's medium
#else
      float total_len = path_len + ls.seg_len;
#endif
      if (depth == 0u) first_len[i] = total_len;
      float f[TOF_NBANDS];
      float pdf_bsdf = bsdf_eval(m, sc.spectra, lw, it.ns, wo, ls.wi, f);
      float cos_i = fabs(dot(it.ns, ls.wi));
      float w = cos_i * ls.factor;
#ifdef TOF_HAS_MIS
      if (mis_vertex && ls.pdf_sa > 0.0f) w *= mis_power(ls.pdf_sa, pdf_bsdf);  // delta lights: 0, weight 1
#else
      (void)pdf_bsdf;
#endif
      float sum = 0.0f;
      for (int b = 0; b < TOF_NBANDS; ++b) {
        float c = tp[b] * f[b] * sc.spectra[ls.spectrum + b] *
                  light_sample_band(&ls, sc.light_data, b) * w;
        BAND(shadow_l, b, i) = c;
        sum += c;
      }
      if (sum > 0.0f) {  // a connection past the range is traced and counted as outside
        // Both ends off their surfaces by their error bounds; a point light's
        // ray ends at the light (a relative 1e-4 short of it let a light
        // just behind a surface shine through).
        float3 org = offset_ray_origin(it.p, it.p_err, it.ng, ls.wi);
        float3 to = offset_ray_target(ls.point, ls.p_err, ls.n, org) - org;
        shadow_o[i] = (float4)(org, total_len);
        shadow_d[i] = (float4)(to, SHADOW_W(MEDIUM_AFTER(sf.flags, it.ng, ls.wi, medium)));
        push |= SHADE_SHADOW;
      }
    } else if (depth == 0u) {
      first_len[i] = path_len;
    }
  } else if (depth == 0u) {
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
    if (!nlos_leave_wall(&sc, P, pixel_id, sample_id, m, lw, &it, wo, ub, tp, &wi, &spec, &carry)) return push;
    first_hit[i] = carry;
    for (int b = 0; b < TOF_NBANDS; ++b) BAND(throughput, b, i) = tp[b];
    float3 org = offset_ray_origin(it.p, it.p_err, it.ng, wi);
    ray_o[i] = (float4)(org, path_len);
    ray_d[i] = (float4)(wi, spec ? 1.0f : 0.0f);
    return push | SHADE_CONTINUE;
  }
#endif
  if (!bsdf_sample(m, sc.spectra, lw, it.ns, wo, ub, &wi, weight, &spec, &pdf)) return push;
  float tmax = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) {
    float t = tp[b] * weight[b];
    tp[b] = t;
    tmax = fmax(tmax, t);
  }
  if (!(tmax > 0.0f)) return push;
  if (!russian_roulette(P, depth + 1u, ub.w, tmax, tp)) return push;
  for (int b = 0; b < TOF_NBANDS; ++b) BAND(throughput, b, i) = tp[b];
  float3 org = offset_ray_origin(it.p, it.p_err, it.ng, wi);
  ray_o[i] = (float4)(org, path_len);
  ray_d[i] = (float4)(wi, RAY_W(spec, MEDIUM_AFTER(sf.flags, it.ng, wi, medium)));
#ifdef TOF_MIS_STATE
  float next_pdf = 0.0f, eta_next = ms.z;
#ifdef TOF_HAS_MIS
  if (mis_vertex && !spec) next_pdf = pdf;
#endif
#ifdef TOF_OPTICAL_LENGTH
  // A transmission through a dielectric enters it (wo on the side the normal
  // points to, bsdf_sample's convention) or leaves it, back into air.
  if (material_refracts(m) && dot(it.ns, wo) * dot(it.ns, wi) < 0.0f) eta_next = dot(it.ns, wo) > 0.0f ? m->m.eta : 1.0f;
#endif
  mis[i] = (float4)(next_pdf, 0.0f, eta_next, 0.0f);
#endif
  return push | SHADE_CONTINUE;
}

__kernel void shade(STAGE_PARAMS) {
  __local uint wg_queue[WG_QUEUE_WORDS(2)];
  uint depth = counters[Q_DEPTH];
  bool odd = (depth & 1u) != 0;
  uint n = counters[odd ? Q_RAYS_B : Q_RAYS_A];
  uint j = get_global_id(0);
  uint i = 0u, push = 0u;
  if (j < n) {
    i = (odd ? queue_b : queue_a)[j];
    push = shade_path(STAGE_ARGS, i, depth);
  }
  // Every work-item gets here: the appends are a work-group's collective.
  wg_append2(wg_queue, counters, i, (push & SHADE_CONTINUE) != 0u, odd ? Q_RAYS_A : Q_RAYS_B, odd ? queue_a : queue_b,
             (push & SHADE_SHADOW) != 0u, Q_SHADOW, shadow_queue);
}
