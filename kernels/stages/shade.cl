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
#include "common/vertex.cl"  // shade_vertex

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
  int medium = 0;
#ifdef TOF_HAS_MEDIA
  // Free flight and interface surfaces first: the path may scatter in a
  // medium (a medium vertex) before it reaches a surface it shades.
  medium = RAY_MEDIUM(d4.w);
  if (media_advance(STAGE_ARGS, i, depth, &o4, d4.xyz, &h, &medium, &push)) return push;
#endif
  float4 ms = (float4)(0.0f, 0.0f, 1.0f, 0.0f);
#ifdef TOF_MIS_STATE
  ms = mis[i];
#endif

  if (h.x < 0.0f) {  // escaped: only an infinite light is left to see
#ifdef TOF_HAS_INFINITE_LIGHT
    float3 d = d4.xyz;
    float path_len = o4.w;
    bool see_sky = RAY_SPECULAR(d4.w);
    float w_sky = 1.0f;
#ifdef TOF_HAS_MIS
    if (!RAY_SPECULAR(d4.w) && ms.x > 0.0f && P->infinite_light != TOF_NO_SPECTRUM) {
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
  // The path's throughput: read once, written back once where the path goes on.
  float tp[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) tp[b] = BAND(throughput, b, i);
  uint pixel_id = pixel_list[i / P->spp_batch], sample_id = P->sample_offset + i % P->spp_batch;
  VertexOut out;
  const uint v = shade_vertex(&sc, P, i, pixel_id, sample_id, depth, h, &o4, &d4, tp, &ms, medium, first_len,
                              first_hit, &out);
#ifdef TOF_EMISSION_RECORDS
  if (v & SHADE_EMISSION)
    record_write(P, radiance, rec_len, rec_val, i, REC_SLOT_EMISSION(depth), out.em_len, out.em, out.em_w);
#endif
  if (v & SHADE_SHADOW) {
    shadow_o[i] = out.shadow_o;
    shadow_d[i] = out.shadow_d;
    for (int b = 0; b < TOF_NBANDS; ++b) BAND(shadow_l, b, i) = out.shadow_l[b];
  }
  if (v & SHADE_CONTINUE) {
    for (int b = 0; b < TOF_NBANDS; ++b) BAND(throughput, b, i) = tp[b];
    ray_o[i] = o4;
    ray_d[i] = d4;
#ifdef TOF_MIS_STATE
    mis[i] = ms;
#endif
  }
  return push | (v & (SHADE_SHADOW | SHADE_CONTINUE));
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
