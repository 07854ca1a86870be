// The tofbipath kernels (see kernels/bdpt/bdpt_common.cl): one work-item per
// path of the batch in each.
#include "bdpt/bdpt_common.cl"
#include "common/queue.cl"  // add_count: the ray count, one atomic per work-item

#define BDPT_WALK_CALL &sc, P, prim_light, quad_light_base, rec_len, rec_val, radiance, i

inline ulong bdpt_global_sample(__constant RenderParams* P, __global const uint* pixel_list, uint i) {
  return (ulong)pixel_list[i / P->spp_batch] * P->total_spp + P->sample_offset + i % P->spp_batch;
}

// Camera subpaths: the camera ray as the generate stage makes it (same pixel
// sample), up to maxdepth + 1 surface vertices (the last one only for the
// emission it may see), and the s = 0 records.
// Path i's part of bdpt_camera; returns the rays it traced.
inline uint bdpt_camera_path(BDPT_PARAMS, uint i) {
  SCENE_INIT(sc);
  float3 o, d;
  float2 film;
  uint pixel, s;
  camera_sample(P, pixel_list, i, &o, &d, &film, &pixel, &s);
  path_start(P, i, film, radiance, rec_val, first_len, first_hit, film_pos);
  const uint D = P->max_depth;
  Rng wr = rng_make(P->seed, (ulong)pixel * P->total_spp + s, 0x10000u);
  float beta[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) beta[b] = 1.0f;
  uint rays = 0;
  uint n = bdpt_walk(BDPT_WALK_CALL, false, cam_v + (ulong)i * (D + 1u), cam_beta + (ulong)i * (D + 1u) * TOF_NBANDS,
                     0u, D + 1u, o, d, o, 0.0f, beta, 0.0f, &wr, &rays, (int)P->camera_medium - 1);
  cam_n[i] = n;
  return rays;
}

#ifndef TOF_BDPT_ONE_KERNEL
__kernel void bdpt_camera(BDPT_PARAMS) {
  uint i = get_global_id(0);
  add_count(&counters[0], i < P->path_capacity ? bdpt_camera_path(BDPT_ARGS, i) : 0u);
}
#endif

// Light subpaths: a light picked as light_sample picks it, a point and a
// direction on it (area lights: uniform area, cosine-weighted direction;
// point lights: uniform sphere; spots: uniform cone), up to maxdepth
// vertices including the one on the light.
// Path i's part of bdpt_light; returns the rays it traced.
inline uint bdpt_light_path(BDPT_PARAMS, uint i) {
  SCENE_INIT(sc);
  const uint D = P->max_depth;
  light_n[i] = 0u;
  if (P->num_lights == 0u) return 0u;
  Rng rng = rng_make(P->seed, bdpt_global_sample(P, pixel_list, i), 0x20000u);
  float4 u = rng_next4(&rng), u2 = rng_next4(&rng);
  uint li = cdf_find(sc.light_cdf, P->num_lights, u.x);
  float p_sel = cdf_pick_probability(sc.light_cdf, li);
  __global const Light* L = &sc.lights[li];
  if (!(p_sel > 0.0f) || L->type == LIGHT_DISTANT || L->type == LIGHT_INFINITE) return 0u;
  __global BdptVertex* vs = light_v + (ulong)i * D;
  __global float* betas = light_beta + (ulong)i * D * TOF_NBANDS;
  float beta[TOF_NBANDS];
  BdptVertex y0;
  y0.wo = (float4)(0.0f);
  y0.h = (float4)(0.0f);
  y0.mat = 0u;
  y0.surface = 0u;
  y0.light = li;
  y0.ns = (float4)(0.0f);
  float3 lp, ln, w, o, lerr;
  float pdf_dir;
  int medium = LIGHT_MEDIUM(L->flags);  // the medium the light emits into (area lights: below)
  if (bdpt_delta_light(L->type)) {
    lp = (float3)(L->pos[0], L->pos[1], L->pos[2]);
    float scale = 1.0f;
    if (L->type == LIGHT_SPOT) {
      float3 sd = (float3)(L->dir[0], L->dir[1], L->dir[2]);
      float ct = (1.0f - u2.x) + u2.x * L->cos_total;  // pbrt UniformSampleCone
      float st = sqrt(fmax(0.0f, 1.0f - ct * ct));
      float phi = 2.0f * TOF_PI * u2.y;
      float3 tt, bt;
      make_frame(sd, &tt, &bt);
      w = normalize(st * cos(phi) * tt + st * sin(phi) * bt + ct * sd);
      pdf_dir = 1.0f / (2.0f * TOF_PI * (1.0f - L->cos_total));
      float c = dot(w, sd);
      if (c < L->cos_total) return 0u;
      if (c < L->cos_falloff) {
        float delta = (c - L->cos_total) / (L->cos_falloff - L->cos_total);
        scale = delta * delta * delta * delta;
      }
    } else {
      w = uniform_sphere((float2)(u2.x, u2.y));
      pdf_dir = 0.25f * TOF_INV_PI;
    }
    for (int b = 0; b < TOF_NBANDS; ++b) beta[b] = sc.spectra[L->spectrum + b] * scale / (p_sel * pdf_dir);
#ifdef TOF_HAS_LIGHT_MAPS
    if (L->type == LIGHT_GONIOMETRIC || L->type == LIGHT_PROJECTION) {
      LightSample ls;
      if (!delta_map_texel(L, sc.light_data, w, &ls)) return 0u;
      for (int b = 0; b < TOF_NBANDS; ++b) beta[b] *= light_sample_band(&ls, sc.light_data, b);
    }
#endif
    y0.p = (float4)(lp, 0.0f);
    y0.ng = (float4)(0.0f, 0.0f, 0.0f, p_sel);  // pbrt: pdfPos 1 for delta positions
    y0.flags = BDPT_LIGHT | BDPT_DELTA_LIGHT;
    o = lp;
  } else {  // area light
    float pdf_pos;
    bdpt_area_point(&sc, L, (float2)(u.y, u.z), &lp, &ln, &pdf_pos, &lerr);
    float3 l = cosine_hemisphere((float2)(u2.x, u2.y));
    float3 tt, bt;
    float3 nside = ln;
    if ((L->flags & LIGHT_TWOSIDED) && u2.z < 0.5f) nside = -ln;
    make_frame(nside, &tt, &bt);
    w = l.x * tt + l.y * bt + l.z * nside;
    float cl = l.z;
    if (!(cl > 0.0f)) return 0u;
    pdf_dir = bdpt_light_pdf_dir(L, w, dot(ln, w));
    if (!(pdf_dir > 0.0f)) return 0u;
    for (int b = 0; b < TOF_NBANDS; ++b) beta[b] = sc.spectra[L->spectrum + b] * cl / (p_sel * pdf_pos * pdf_dir);
    y0.p = (float4)(lp, 0.0f);
    y0.ng = (float4)(ln, p_sel * pdf_pos);
    y0.flags = BDPT_LIGHT | BDPT_SURFACE;
    o = offset_ray_origin(lp, lerr, ln, w);
#ifdef TOF_HAS_MEDIA
    {  // the side of the emitting shape's interface the ray leaves into
      uint prim = L->prim;
      uint surf = PRIM_KIND(prim) == PRIM_TRIANGLE ? sc.tris[PRIM_INDEX(prim)].surface
                                                   : sc.quadrics[PRIM_INDEX(prim)].surface;
      medium = medium_after(sc.surfaces[surf].flags, ln, w, medium);  // ln oriented as a hit's ng
    }
#endif
  }
  vs[0] = y0;
  for (int b = 0; b < TOF_NBANDS; ++b) betas[b] = beta[b];
  if (D < 2u) {
    light_n[i] = 1u;
    return 0u;
  }
  uint rays = 0;
  uint n = bdpt_walk(BDPT_WALK_CALL, true, vs, betas, 1u, D, o, w, lp, pdf_dir, beta, 0.0f, &rng, &rays, medium);
  light_n[i] = n;
  return rays;
}

#ifndef TOF_BDPT_ONE_KERNEL
__kernel void bdpt_light(BDPT_PARAMS) {
  uint i = get_global_id(0);
  add_count(&counters[0], i < P->path_capacity ? bdpt_light_path(BDPT_ARGS, i) : 0u);
}
#endif

// Next-event sample for s = 1: light_sample's choice of light and point,
// with the light index, its selection probability, the light's normal and
// area density (area lights) that the MIS weight needs.
inline bool bdpt_nee(const Scene* sc, __constant RenderParams* P, float3 p, float4 u, LightSample* ls, uint* li_out,
                     float* p_sel_out, float3* ln_out, float* pdf_pos_out) {
  if (P->num_lights == 0u) return false;
  uint li = cdf_find(sc->light_cdf, P->num_lights, u.z);
  float p_sel = cdf_pick_probability(sc->light_cdf, li);
  if (!(p_sel > 0.0f)) return false;
  *li_out = li;
  *p_sel_out = p_sel;
  __global const Light* L = &sc->lights[li];
  if (L->type != LIGHT_AREA) {
    *ln_out = (float3)(0.0f);
    *pdf_pos_out = 0.0f;
    return light_sample(sc, P, p, u, ls);
  }
  float3 lp, ln, lerr;
  float pdf_pos;
  bdpt_area_point(sc, L, (float2)(u.x, u.y), &lp, &ln, &pdf_pos, &lerr);
  float dist;
  const float d2 = light_segment_1(p, lp, &ls->wi, &dist);  // light_sample's connection (common/light_lanes.cl)
  if (!(d2 > 0.0f)) return false;
  const float cos_l = area_light_cos_1(ln, ls->wi, (L->flags & LIGHT_TWOSIDED) != 0u);
  if (cos_l <= 0.0f) return false;
  ls->point = lp;
  ls->n = ln;
  ls->p_err = lerr;
  ls->dist = dist;
  ls->seg_len = dist;
  ls->factor = cos_l / (d2 * pdf_pos * p_sel);
  ls->spectrum = L->spectrum;
#ifdef TOF_HAS_LIGHT_MAPS
  ls->has_tex = false;
#endif
  *ln_out = ln;
  *pdf_pos_out = pdf_pos;
  return true;
}

// The connections: for every camera vertex x_t (t <= maxdepth) that is not
// specular, s = 1 (a light sample) and s = 2 .. maxdepth + 1 - t (the light
// subpath's vertex y_{s-1}); a shadow ray each (with media: through the
// interfaces, multiplying in the transmittance). Either end may be a medium
// vertex: its phase function stands for the BSDF and it takes no cosine.
// Path i's part of bdpt_connect; returns the rays it traced.
inline uint bdpt_connect_path(BDPT_PARAMS, uint i) {
  SCENE_INIT(sc);
  const uint D = P->max_depth;
  __global const BdptVertex* cv = cam_v + (ulong)i * (D + 1u);
  __global const BdptVertex* lv = light_v + (ulong)i * D;
  __global const float* cb = cam_beta + (ulong)i * (D + 1u) * TOF_NBANDS;
  __global const float* lb = light_beta + (ulong)i * D * TOF_NBANDS;
  uint nc = min(cam_n[i], D), nl = light_n[i];
  uint stack_node[BVH_STACK_SIZE];
  float stack_t[BVH_STACK_SIZE];
  Rng rng = rng_make(P->seed, bdpt_global_sample(P, pixel_list, i), 0x30000u);
  uint rays = 0;
  for (uint t = 1u; t <= nc; ++t) {
    float4 ul = rng_next4(&rng);
    BdptVertex xt = cv[t - 1u];
    if (t == 1u) {
      first_len[i] = xt.p.w;
      first_hit[i] = camera_first_hit(P, xt.p.w, -xt.wo.xyz);  // wo: back along the camera ray
    }
    if (xt.flags & BDPT_DELTA) continue;
    const bool xt_surf = (xt.flags & BDPT_SURFACE) != 0u;
    Interaction it;
    ShadeMaterial sm;
    LobeWeights lw;
    if (xt_surf) {
      bdpt_vertex_material(&sc, &xt, &it, &sm);
      lw = material_lobes(&sm);
      if (lw.w_d + lw.w_g <= 0.0f) continue;
    } else {  // a medium vertex
      it.p = xt.p.xyz;
      it.p_err = (float3)(0.0f);
      it.ng = it.ns = (float3)(0.0f);
    }
    float3 wo = xt.wo.xyz;
    float c[TOF_NBANDS], f[TOF_NBANDS], tr[TOF_NBANDS];

    // s = 1: next-event estimation.
    LightSample ls;
    uint li;
    float p_sel, pdf_pos;
    float3 ln;
    if (bdpt_nee(&sc, P, it.p, ul, &ls, &li, &p_sel, &ln, &pdf_pos)) {
      if (t == 1u) first_len[i] = xt.p.w + BDPT_SEG(&xt, ls.seg_len);
      float pdf_t = bdpt_vertex_f(&sc, &xt, &sm, lw, it.ns, wo, ls.wi, f);
      float w = (xt_surf ? fabs(dot(it.ns, ls.wi)) : 1.0f) * ls.factor;
      float sum = 0.0f;
      for (int b = 0; b < TOF_NBANDS; ++b) {
        c[b] = cb[(t - 1u) * TOF_NBANDS + b] * f[b] * sc.spectra[ls.spectrum + b] *
               light_sample_band(&ls, sc.light_data, b) * w;
        sum += c[b];
      }
      if (sum > 0.0f) {
        float3 org = xt_surf ? offset_ray_origin(it.p, it.p_err, it.ng, ls.wi) : it.p;
        float3 to = offset_ray_target(ls.point, ls.p_err, ls.n, org) - org;
        rays += 1u;
        if (bdpt_connect_visible(&sc, &xt, ls.wi, org, to, &rng, tr, stack_node, stack_t)) {
          for (int b = 0; b < TOF_NBANDS; ++b) c[b] *= tr[b];
          __global const Light* L = &sc.lights[li];
          float mis = 1.0f;
          if (L->type != LIGHT_DISTANT && L->type != LIGHT_INFINITE) {
            bool area = L->type == LIGHT_AREA;
            float d2 = ls.dist * ls.dist;
            float cos_l = area ? dot(ln, -ls.wi) : 0.0f;
            float pt_rev = bdpt_light_pdf_dir(L, -ls.wi, cos_l) * bdpt_cos(&xt, ls.wi) / d2;
            float qs_rev = pdf_t * (area ? fabs(cos_l) : 1.0f) / d2;
            float ptm_rev = 0.0f;
            if (t >= 2u) {
              BdptVertex pv = cv[t - 2u];
              ptm_rev = bdpt_to_area(bdpt_vertex_f(&sc, &xt, &sm, lw, it.ns, ls.wi, wo, f), it.p, pv.p.xyz,
                                     pv.ng.xyz, (pv.flags & BDPT_SURFACE) != 0u);
            }
            mis = bdpt_mis(cv, lv, 1, (int)t, pt_rev, ptm_rev, qs_rev, 0.0f, area ? p_sel * pdf_pos : 0.0f,
                           !area);
          }
          BDPT_RECORD(bdpt_slot(D, t, 1u), xt.p.w + BDPT_SEG(&xt, ls.seg_len), c, mis);
        }
      }
    }

    // s >= 2: join x_t and y_{s-1}.
    uint smax = min(nl, D + 1u - t);
    for (uint s = 2u; s <= smax; ++s) {
      BdptVertex ys = lv[s - 1u];
      if (ys.flags & BDPT_DELTA) continue;
      const bool ys_surf = (ys.flags & BDPT_SURFACE) != 0u;
      Interaction its;
      ShadeMaterial sms;
      LobeWeights lws;
      if (ys_surf) {
        bdpt_vertex_material(&sc, &ys, &its, &sms);
        lws = material_lobes(&sms);
        if (lws.w_d + lws.w_g <= 0.0f) continue;
      } else {
        its.p = ys.p.xyz;
        its.p_err = (float3)(0.0f);
        its.ng = its.ns = (float3)(0.0f);
      }
      float3 dv = its.p - it.p;
      float d2 = dot(dv, dv);
      if (!(d2 > 0.0f)) continue;
      float dist = sqrt(d2);
      float3 w = dv / dist;
      float fs[TOF_NBANDS];
      float pdf_t = bdpt_vertex_f(&sc, &xt, &sm, lw, it.ns, wo, w, f);
      float pdf_s = bdpt_vertex_f(&sc, &ys, &sms, lws, its.ns, ys.wo.xyz, -w, fs);
      float gsc = (xt_surf ? fabs(dot(it.ns, w)) : 1.0f) * (ys_surf ? fabs(dot(its.ns, w)) : 1.0f) / d2 *
                  (ys_surf ? bdpt_shading_correction(its.ns, its.ng, ys.wo.xyz, -w) : 1.0f);
      float sum = 0.0f;
      for (int b = 0; b < TOF_NBANDS; ++b) {
        c[b] = cb[(t - 1u) * TOF_NBANDS + b] * f[b] * fs[b] * lb[(s - 1u) * TOF_NBANDS + b] * gsc;
        sum += c[b];
      }
      if (!(sum > 0.0f)) continue;
      float3 org = xt_surf ? offset_ray_origin(it.p, it.p_err, it.ng, w) : it.p;
      float3 target = ys_surf ? offset_ray_target(its.p, its.p_err, its.ng, it.p) : its.p;
      rays += 1u;
      if (!bdpt_connect_visible(&sc, &xt, w, org, target - org, &rng, tr, stack_node, stack_t)) continue;
      for (int b = 0; b < TOF_NBANDS; ++b) c[b] *= tr[b];
      float pt_rev = pdf_s * bdpt_cos(&xt, w) / d2;
      float qs_rev = pdf_t * bdpt_cos(&ys, w) / d2;
      float ptm_rev = 0.0f, qsm_rev;
      if (t >= 2u) {
        BdptVertex pv = cv[t - 2u];
        ptm_rev = bdpt_to_area(bdpt_vertex_f(&sc, &xt, &sm, lw, it.ns, w, wo, f), it.p, pv.p.xyz, pv.ng.xyz,
                               (pv.flags & BDPT_SURFACE) != 0u);
      }
      {
        BdptVertex qv = lv[s - 2u];
        qsm_rev = bdpt_to_area(bdpt_vertex_f(&sc, &ys, &sms, lws, its.ns, -w, ys.wo.xyz, fs), its.p, qv.p.xyz,
                               qv.ng.xyz, (qv.flags & BDPT_SURFACE) != 0u);
      }
      float mis = bdpt_mis(cv, lv, (int)s, (int)t, pt_rev, ptm_rev, qs_rev, qsm_rev, 0.0f, false);
      BDPT_RECORD(bdpt_slot(D, t, s), xt.p.w + BDPT_SEG(&xt, dist) + ys.p.w, c, mis);
    }
  }
  return rays;
}

#ifndef TOF_BDPT_ONE_KERNEL
__kernel void bdpt_connect(BDPT_PARAMS) {
  uint i = get_global_id(0);
  add_count(&counters[0], i < P->path_capacity ? bdpt_connect_path(BDPT_ARGS, i) : 0u);
}
#else
// The three in one work-item (CPUs, host/render/bdpt.cpp bdpt_one_kernel):
// path i's subpaths are still in the core's cache when its connections read
// them back.
__kernel void bdpt_paths(BDPT_PARAMS) {
  uint i = get_global_id(0);
  uint rays = 0u;
  if (i < P->path_capacity) {
    rays = bdpt_camera_path(BDPT_ARGS, i);
    rays += bdpt_light_path(BDPT_ARGS, i);
    rays += bdpt_connect_path(BDPT_ARGS, i);
  }
  add_count(&counters[0], rays);
}
#endif
