// Bidirectional path tracing with time-of-flight records (tofbipath /
// bdpttof): what the three kernels of kernels/bdpt/ share. The host loop is
// host/render/bdpt.cpp; a batch runs
//   bdpt_camera (camera subpaths, and the s = 0 records: emitters they hit)
//   bdpt_light  (light subpaths)
//   bdpt_connect (s = 1: a light sampled from each camera vertex; s >= 2: a
//                 camera vertex joined to a light-subpath vertex)
//   -> <film>_accumulate (kernels/reduce/film_accumulate.cl, unchanged)
// one work-item per path in each, no queues; on CPUs the first three run as
// one kernel, bdpt_paths (the same functions in the same order per path).
//
// Notation (pbrt-v3's BDPT with one difference): t counts the camera
// subpath's surface vertices x_1..x_t (the camera itself is x_0), s the light
// subpath's vertices y_0..y_{s-1} (y_0 on the light). A path of k surface
// vertices besides the light point is made by every (s, t) with
// s + t = k + 1, t >= 1, and k <= maxdepth (tofpath's meaning of maxdepth).
// The t = 0 strategies (light vertices joined to the lens) would splat into
// other pixels and are left out; the MIS weights (balance heuristic, pbrt's
// MISWeight recipe) run over the remaining strategies, so the estimate stays
// unbiased. Each (s, t) has its own record slot (bdpt_slot), so every
// connection keeps its own path length.
//
// Participating media (TOF_HAS_MEDIA, docs/media.md) as pbrt-v3's BDPT
// does them: both walks sample free flights (medium_sample) and store the
// scattering events as medium vertices (BDPT_MEDIUM; the Henyey-Greenstein
// phase function is their BSDF, they count as bounces); interface surfaces
// (SURF_INTERFACE) are no vertices; connections multiply in the ratio-tracked
// transmittance (segment_transmittance). The MIS densities are the phase and
// BSDF densities converted to area (no cosine at a medium vertex); the
// transmittance and the distance sampling's densities do not enter them.
//
// Distant and infinite lights have no light subpaths (a light subpath that
// picks one is empty): they are reached by s = 1 from non-specular vertices
// and by escaped rays after the camera or a specular vertex (s = 0), each
// with weight 1, as tofpath does; these two sets of paths are disjoint.
#ifndef TOF_BDPT_COMMON_CL
#define TOF_BDPT_COMMON_CL
#include "common/args.cl"
#include "common/camera.cl"
#include "common/bvh.cl"
#include "common/alpha.cl"  // cut-outs, compiled in by TOF_HAS_ALPHA
#include "common/texture_eval.cl"
#include "common/interaction.cl"
#include "common/light.cl"
#include "common/material.cl"
#include "common/ray_offset.cl"
#include "common/records.cl"
#include "common/texture.cl"  // compiled in by TOF_HAS_TEXTURES
#include "shared/bdpt_types.h"
#include "common/mis.cl"  // material_refracts
#include "common/medium.cl"  // free flight, phase function, transmittance (TOF_HAS_MEDIA)

// The tofbipath kernels' arguments (host/render/bdpt.cpp, BdptBackend::bind):
// the scene buffers (kernels/shared/scene_buffers.h), the render parameters,
// the batch's pixels and counters, the light of each emitting primitive
// (triangles, then quadrics from quad_light_base) and the per-path state
// (TOF_BDPT_STATE, kernels/shared/bdpt_types.h).
#define TOF_BDPT_PARAM(type, name, count) , __global type *name
#define BDPT_PARAMS                                                                           \
  BATCH_PARAMS, __global const uint *prim_light, uint quad_light_base TOF_BDPT_STATE(TOF_BDPT_PARAM)
#define TOF_BDPT_ARG(type, name, count) , name
#define BDPT_ARGS BATCH_ARGS, prim_light, quad_light_base TOF_BDPT_STATE(TOF_BDPT_ARG)

// Record slot of strategy (s, t): t = 1..D+1, s = 0..D+1-t, packed by t.
inline uint bdpt_slot(uint D, uint t, uint s) {
  return (t - 1u) * (D + 2u) - (t * (t - 1u)) / 2u + s;
}

inline float bdpt_remap0(float f) { return f != 0.0f ? f : 1.0f; }

// The cosine at vertex v that a density conversion or a connection's
// geometry term takes for unit w: 1 off surfaces (medium vertices, point lights).
inline float bdpt_cos(const BdptVertex* v, float3 w) {
  return (v->flags & BDPT_SURFACE) ? fabs(dot(v->ng.xyz, w)) : 1.0f;
}

// A solid-angle density at `from` turned into an area density at `to`.
inline float bdpt_to_area(float pdf_dir, float3 from, float3 to, float3 n_to, bool on_surface) {
  float3 w = to - from;
  float d2 = dot(w, w);
  if (!(d2 > 0.0f)) return 0.0f;
  if (on_surface) pdf_dir *= fabs(dot(n_to, w)) / sqrt(d2);
  return pdf_dir / d2;
}

inline bool bdpt_delta_light(uint type) {
  return type == LIGHT_POINT || type == LIGHT_SPOT || type == LIGHT_GONIOMETRIC || type == LIGHT_PROJECTION;
}

// Directional density (solid angle) of a light emitting along unit w; for
// area lights cos_l is the cosine between w and the light's normal.
inline float bdpt_light_pdf_dir(__global const Light* L, float3 w, float cos_l) {
  if (L->type == LIGHT_AREA) {
    if (L->flags & LIGHT_TWOSIDED) return 0.5f * fabs(cos_l) * TOF_INV_PI;
    return cos_l > 0.0f ? cos_l * TOF_INV_PI : 0.0f;
  }
  if (L->type == LIGHT_SPOT) {
    float3 sd = (float3)(L->dir[0], L->dir[1], L->dir[2]);
    if (dot(w, sd) < L->cos_total) return 0.0f;
    return 1.0f / (2.0f * TOF_PI * (1.0f - L->cos_total));
  }
  return 0.25f * TOF_INV_PI;
}

// The length a connection segment of geometric length len from vertex v
// adds: its optical length in v's medium (wo.w, set by bdpt_walk) with
// TOF_OPTICAL_LENGTH, else len.
#ifdef TOF_OPTICAL_LENGTH
#define BDPT_SEG(v, len) ((v)->wo.w * (len))
#else
#define BDPT_SEG(v, len) (len)
#endif

// A uniform point on an area light (as light_sample draws it), its oriented
// unit normal and the world-space area density.
inline void bdpt_area_point(const Scene* sc, __global const Light* L, float2 u, float3* lp_out, float3* ln_out,
                            float* pdf_pos, float3* err_out) {
  float area_scale;
  area_light_point(sc, L, u, lp_out, ln_out, &area_scale, err_out);
  *pdf_pos = 1.0f / (L->area * area_scale);
}

// pdf of sampling wi at a vertex given wo (the non-specular lobes' mixture).
inline float bdpt_bsdf_pdf(const ShadeMaterial* m, __global const float* spectra, LobeWeights lw,
                           float3 n, float3 wo, float3 wi) {
  float f[TOF_NBANDS];
  return bsdf_eval(m, spectra, lw, n, wo, wi, f);
}

// pbrt's correction of shading normals for light (importance) transport.
inline float bdpt_shading_correction(float3 ns, float3 ng, float3 wo, float3 wi) {
  float den = fabs(dot(wo, ng)) * fabs(dot(wi, ns));
  if (!(den > 0.0f)) return 0.0f;
  return fabs(dot(wo, ns)) * fabs(dot(wi, ng)) / den;
}

// The balance-heuristic weight of strategy (s, t) (pbrt-v3 MISWeight): the
// connection's endpoint densities are passed in (pt = x_t, ptm = x_{t-1},
// qs = y_{s-1}, qsm = y_{s-2}); s = 1 passes the sampled light vertex's
// forward density and kind. The camera loop stops at x_2: the strategies
// that join x_1's light path to the lens are not used.
inline float bdpt_mis(__global const BdptVertex* cv, __global const BdptVertex* lv, int s, int t,
                      float pt_rev, float ptm_rev, float qs_rev, float qsm_rev, float sampled_fwd,
                      bool sampled_delta_light) {
  float sum = 0.0f, ri = 1.0f;
  for (int j = t; j >= 2; --j) {
    float rev = j == t ? pt_rev : (j == t - 1 ? ptm_rev : cv[j - 1].ns.w);
    ri *= bdpt_remap0(rev) / bdpt_remap0(cv[j - 1].ng.w);
    bool dj = j != t && (cv[j - 1].flags & BDPT_DELTA) != 0u;
    bool djm = (cv[j - 2].flags & BDPT_DELTA) != 0u;
    if (!dj && !djm) sum += ri;
  }
  ri = 1.0f;
  for (int k = s - 1; k >= 0; --k) {
    float rev = k == s - 1 ? qs_rev : (k == s - 2 ? qsm_rev : lv[k].ns.w);
    float fwd = s == 1 ? sampled_fwd : lv[k].ng.w;
    ri *= bdpt_remap0(rev) / bdpt_remap0(fwd);
    bool dk = k != s - 1 && (lv[k].flags & BDPT_DELTA) != 0u;
    bool dl = k > 0 ? (lv[k - 1].flags & BDPT_DELTA) != 0u
                    : (s == 1 ? sampled_delta_light : (lv[0].flags & BDPT_DELTA_LIGHT) != 0u);
    if (!dk && !dl) sum += ri;
  }
  return 1.0f / (1.0f + sum);
}

// The material at a stored vertex: *it gets the point and normals (the
// shading normal bumped, with textures), *sm the material with its textures
// evaluated, exactly as when the vertex was made.
inline void bdpt_vertex_material(const Scene* sc, const BdptVertex* v, Interaction* it, ShadeMaterial* sm) {
  it->p = v->p.xyz;
  it->p_err = point_error_estimate(it->p);  // the hit that made the vertex is gone
  it->ng = v->ng.xyz;
  it->ns = v->ns.xyz;
  it->surface = v->surface;
  sm->m = sc->materials[v->mat];
#ifdef TOF_HAS_TEXTURES
  sm->textured = 0u;
  __global const MatTex* mt = &sc->mat_tex[v->mat];
  if (mt->flags & MATF_TEXTURED) {
    TexSurface ts = tex_surface(sc, v->h, it);
    tex_apply(sc, sm, mt, &ts, it);
  }
#endif
}

// Scattering from wo into wi at stored vertex v: f (bands) and the
// solid-angle density; its BSDF (sm, lw, shading normal ns) on a surface,
// the Henyey-Greenstein phase function at a medium vertex.
inline float bdpt_vertex_f(const Scene* sc, const BdptVertex* v, const ShadeMaterial* sm, LobeWeights lw, float3 ns,
                           float3 wo, float3 wi, float* f) {
#ifdef TOF_HAS_MEDIA
  if (v->flags & BDPT_MEDIUM) {
    float ph = hg_phase(dot(-wo, wi), sc->media[BDPT_VERTEX_MEDIUM(v->flags)].g);
    for (int b = 0; b < TOF_NBANDS; ++b) f[b] = ph;
    return ph;
  }
#endif
  return bsdf_eval(sm, sc->spectra, lw, ns, wo, wi, f);
}

// Whether the connection org -> org + to (leaving vertex v along unit w) is
// unblocked; tr (bands) gets its transmittance: 1 without media, else the
// ratio-tracked transmittance through media and interface surfaces from the
// medium on w's side of v (drawing from rng).
inline bool bdpt_connect_visible(const Scene* sc, const BdptVertex* v, float3 w, float3 org, float3 to, Rng* rng,
                                 float* tr, uint* stack_node, float* stack_t) {
  for (int b = 0; b < TOF_NBANDS; ++b) tr[b] = 1.0f;
#ifdef TOF_HAS_MEDIA
  int medium = BDPT_VERTEX_MEDIUM(v->flags);
  if (v->flags & BDPT_SURFACE) medium = medium_after(sc->surfaces[v->surface].flags, v->ng.xyz, w, medium);
  return segment_transmittance(sc, org, to, medium, rng, tr, stack_node, stack_t);
#else
  Hit unused;
  return !bvh_traverse_stack(sc, org, to, 0.0f, 1.0f, true, &unused, stack_node, stack_t);
#endif
}

// Writes a record of strategy slot slot_ (common/records.cl).
#define BDPT_RECORD(slot_, len_, c_, w_) record_write(P, radiance, rec_len, rec_val, i, (slot_), (len_), (c_), (w_))

// One random walk (pbrt-v3 RandomWalk): from o along unit d, whose
// direction was sampled with solid-angle density pdf_dir at prev_p (0: not
// used, or a delta), storing vertices vs[n0 ..] up to nmax and their
// throughputs; returns the vertex count. importance: a light subpath (BSDFs
// for importance transport: no eta^2 on refraction, shading-normal
// correction). Camera subpaths (!importance) write the s = 0 records of the
// emitters they hit. Russian roulette from tofpath's vertex, unbiased.
// `medium`: the medium the walk starts in (-1: vacuum; used with TOF_HAS_MEDIA).
#define BDPT_WALK_ARGS                                                                          \
  const Scene *sc, __constant RenderParams *P, __global const uint *prim_light, uint quad_light_base, \
      __global float *rec_len, __global float *rec_val, __global float *radiance, uint i
inline uint bdpt_walk(BDPT_WALK_ARGS, bool importance, __global BdptVertex* vs, __global float* betas,
                      uint n0, uint nmax, float3 o, float3 d, float3 prev_p, float pdf_dir,
                      float* beta, float len, Rng* rng, uint* rays, int medium) {
  uint n = n0;
  bool prev_spec = true;  // camera rays see emitters as specular bounces do
#ifdef TOF_OPTICAL_LENGTH
  float eta_cur = 1.0f;  // the medium's index (subpaths start in air): segments add their optical length
#endif
  uint stack_node[BVH_STACK_SIZE];
  float stack_t[BVH_STACK_SIZE];
  const uint D = P->max_depth;
#ifdef TOF_HAS_MEDIA
  uint crossings = 0u;
#endif
  while (n < nmax) {
    Hit hh;
    *rays += 1u;
    const bool hit = bvh_traverse_stack(sc, o, d, 0.0f, INFINITY, false, &hh, stack_node, stack_t);
#ifdef TOF_HAS_MEDIA
    if (medium >= 0) {
      float tm = 0.0f;
      const bool scattered = medium_sample(sc, medium, o, d, hit ? hh.t : INFINITY, rng, beta, &tm);
      float bmax = 0.0f;
      for (int b = 0; b < TOF_NBANDS; ++b) bmax = fmax(bmax, beta[b]);
      if (!(bmax > 0.0f)) break;
      if (scattered) {  // a medium vertex (pbrt-v3 Vertex::CreateMedium)
        const float3 pm = o + tm * d;
#ifdef TOF_OPTICAL_LENGTH
        len += eta_cur * tm;
#else
        len += tm;
#endif
        const bool past_cut_m = len >= P->path_cut_m;
        if (past_cut_m && (importance || n > n0)) break;
        BdptVertex v;
        v.p = (float4)(pm, len);
        v.ng = (float4)(0.0f, 0.0f, 0.0f, bdpt_to_area(pdf_dir, prev_p, pm, (float3)(0.0f), false));
        v.ns = (float4)(0.0f);
#ifdef TOF_OPTICAL_LENGTH
        v.wo = (float4)(-d, eta_cur);
#else
        v.wo = (float4)(-d, 0.0f);
#endif
        v.h = (float4)(0.0f);
        v.flags = BDPT_MEDIUM | BDPT_MEDIUM_BITS(medium);
        v.light = BDPT_NONE;
        v.surface = 0u;
        v.mat = 0u;
        vs[n] = v;
        for (int b = 0; b < TOF_NBANDS; ++b) betas[n * TOF_NBANDS + b] = beta[b];
        n += 1u;
        if (n >= nmax || past_cut_m) break;
        const float g = sc->media[medium].g;
        float4 ub = rng_next4(rng);
        const float3 wi = hg_sample(d, g, ub.xy);
        const float ph = hg_phase(dot(d, wi), g);  // the sample's weight is 1; HG is symmetric: pdf_rev = pdf
        if (n >= 2u) {
          BdptVertex pv = vs[n - 2u];
          vs[n - 2u].ns.w = bdpt_to_area(ph, pm, pv.p.xyz, pv.ng.xyz, (pv.flags & BDPT_SURFACE) != 0u);
        }
        uint depth1 = importance ? n - 1u : n;
        if (!russian_roulette(P, depth1, ub.w, bmax, beta)) break;
        o = pm;
        d = wi;
        prev_p = pm;
        pdf_dir = ph;
        prev_spec = false;
        crossings = 0u;
        continue;
      }
    }
    if (hit) {
      // An interface surface (Material "" / "none") is no vertex: the ray
      // passes into the medium on its other side (pbrt-v3's RandomWalk).
      uint prim = hh.prim;
      uint surf = PRIM_KIND(prim) == PRIM_TRIANGLE ? sc->tris[PRIM_INDEX(prim)].surface
                                                   : sc->quadrics[PRIM_INDEX(prim)].surface;
      if (sc->surfaces[surf].flags & SURF_INTERFACE) {
        if (++crossings >= MEDIA_MAX_CROSSINGS) break;
        Interaction iti = interaction_at(sc, o, d, (float4)(hh.t, as_float(hh.prim), hh.u, hh.v));
        medium = medium_after(sc->surfaces[iti.surface].flags, iti.ng, d, medium);
#ifdef TOF_OPTICAL_LENGTH
        len += eta_cur * hh.t;
#else
        len += hh.t;
#endif
        o = offset_ray_origin(iti.p, iti.p_err, iti.ng, d);
        continue;
      }
    }
    crossings = 0u;
#endif
    if (!hit) {
      if (!importance && P->infinite_light != TOF_NO_SPECTRUM && prev_spec) {
        __global const Light* IL = &sc->lights[P->infinite_light];
        float c[TOF_NBANDS];
        for (int b = 0; b < TOF_NBANDS; ++b) c[b] = beta[b] * sc->spectra[IL->spectrum + b];
#ifdef TOF_HAS_ENVMAP
        if (IL->data != 0u) {
          TexelSpec ts = texel_spec(sc->light_data, envmap_rgb(sc->light_data + IL->data, d));
          for (int b = 0; b < TOF_NBANDS; ++b) c[b] *= texel_band(sc->light_data, &ts, b);
        }
#endif
        BDPT_RECORD(bdpt_slot(D, n + 1u, 0u), len, c, 1.0f);
      }
      break;
    }
    float4 h4 = (float4)(hh.t, as_float(hh.prim), hh.u, hh.v);
    Interaction it = interaction_at(sc, o, d, h4);
    it.ng = normalize(it.ng);  // the densities and cosines below want a unit normal
#ifdef TOF_OPTICAL_LENGTH
    len += eta_cur * hh.t;
#else
    len += hh.t;
#endif
    // Past the range nothing can land in a bin. The camera subpath still keeps
    // its first vertex there (then ends): every record through it lies past the
    // range and counts as outside, so the out-of-range warning has a lower bound
    // even when every path starts past the range.
    const bool past_cut = len >= P->path_cut_m;
    if (past_cut && (importance || n > n0)) break;
    SurfaceInfo sf = sc->surfaces[it.surface];
    float3 wo = -d;
    BdptVertex v;
    v.p = (float4)(it.p, len);
    v.ng = (float4)(it.ng, bdpt_to_area(pdf_dir, prev_p, it.p, it.ng, true));
    v.ns = (float4)(it.ns, 0.0f);
#ifdef TOF_OPTICAL_LENGTH
    v.wo = (float4)(wo, eta_cur);  // w: the medium on wo's side (BDPT_SEG)
#else
    v.wo = (float4)(wo, 0.0f);
#endif
    v.h = h4;
    v.flags = BDPT_SURFACE;
#ifdef TOF_HAS_MEDIA
    v.flags |= BDPT_MEDIUM_BITS(medium);
#endif
    v.light = BDPT_NONE;
    v.surface = it.surface;
    v.mat = sf.material;
    vs[n] = v;

    if (!importance && sf.area_light >= 0) {  // s = 0: the camera subpath hits an emitter
      uint li = PRIM_KIND(as_uint(h4.y)) == PRIM_TRIANGLE ? prim_light[PRIM_INDEX(as_uint(h4.y))]
                                                          : prim_light[quad_light_base + PRIM_INDEX(as_uint(h4.y))];
      if (li != BDPT_NONE) {
        __global const Light* L = &sc->lights[li];
        float cl = dot(it.ng, wo);
        if (cl > 0.0f || (L->flags & LIGHT_TWOSIDED)) {
          uint t = n + 1u;
          float w = 1.0f;
          if (t >= 2u) {
            float3 ng_unit = normalize(it.ng);
            float pt_rev = cdf_pick_probability(sc->light_cdf, li) * area_light_pdf_pos(sc, L, ng_unit);
            BdptVertex pv = vs[n - 1u];
            float3 to_prev = pv.p.xyz - it.p;
            float dl = length(to_prev);
            float ptm_rev = bdpt_to_area(bdpt_light_pdf_dir(L, to_prev / dl, fabs(dot(ng_unit, wo))),
                                         it.p, pv.p.xyz, pv.ng.xyz, (pv.flags & BDPT_SURFACE) != 0u);
            w = bdpt_mis(vs, vs, 0, (int)t, pt_rev, ptm_rev, 0.0f, 0.0f, 0.0f, false);
          }
          float c[TOF_NBANDS];
          for (int b = 0; b < TOF_NBANDS; ++b) c[b] = beta[b] * sc->spectra[L->spectrum + b];
          BDPT_RECORD(bdpt_slot(D, t, 0u), len, c, w);
        }
      }
    }

    // The material (tofpath's shade stage: mix selection, textures, bump).
    ShadeMaterial sm;
    bool mixed;
    float mw[TOF_NBANDS];
    uint mat_index = material_at(sc, sf.material, h4, &it, rng, &sm, &mixed, mw);
    if (mixed) {
      for (int b = 0; b < TOF_NBANDS; ++b) beta[b] *= mw[b];
      vs[n].mat = mat_index;
    }
    for (int b = 0; b < TOF_NBANDS; ++b) betas[n * TOF_NBANDS + b] = beta[b];
    n += 1u;

    // uber's opacity: with probability 1 - opacity the surface is not there
    // (a delta vertex that passes the ray on, counted as a vertex as tofpath does).
    if (sm.m.opacity < 1.0f) {
      float4 uo = rng_next4(rng);
      if (uo.x >= sm.m.opacity) {
        vs[n - 1u].flags |= BDPT_DELTA;
        if (n >= 2u) vs[n - 2u].ns.w = 0.0f;
#ifdef TOF_HAS_MEDIA
        medium = medium_after(sf.flags, it.ng, d, medium);
#endif
        o = offset_ray_origin(it.p, it.p_err, it.ng, d);
        prev_p = it.p;
        pdf_dir = 0.0f;
        if (past_cut) break;
        continue;
      }
    }
    if (n >= nmax || past_cut) break;
    LobeWeights lw = material_lobes(&sm);
    if (material_is_black(lw)) break;
    float4 ub = rng_next4(rng);
    float3 wi;
    float weight[TOF_NBANDS];
    bool spec = false;
    float pdf = 0.0f;
    if (!bsdf_sample(&sm, sc->spectra, lw, it.ns, wo, ub, &wi, weight, &spec, &pdf)) break;
#ifdef TOF_OPTICAL_LENGTH
    if (material_refracts(&sm) && dot(it.ns, wo) * dot(it.ns, wi) < 0.0f) eta_cur = dot(it.ns, wo) > 0.0f ? sm.m.eta : 1.0f;
#endif
    float corr = 1.0f;
    if (importance) {
      corr = bdpt_shading_correction(it.ns, it.ng, wo, wi);
      if (spec && dot(it.ns, wo) * dot(it.ns, wi) < 0.0f) {  // refraction: no eta^2 for importance
        bool entering = dot(it.ns, wo) > 0.0f;
        float eta = entering ? 1.0f / sm.m.eta : sm.m.eta;
        corr /= eta * eta;
      }
    }
    float pdf_rev_dir = 0.0f;
    if (spec) {
      vs[n - 1u].flags |= BDPT_DELTA;
      pdf_dir = 0.0f;
    } else {
      pdf_dir = pdf;
      pdf_rev_dir = bdpt_bsdf_pdf(&sm, sc->spectra, lw, it.ns, wi, wo);
    }
    if (n >= 2u) {  // the previous vertex's reverse density (the camera's is not needed)
      BdptVertex pv = vs[n - 2u];
      vs[n - 2u].ns.w = bdpt_to_area(pdf_rev_dir, it.p, pv.p.xyz, pv.ng.xyz, (pv.flags & BDPT_SURFACE) != 0u);
    }
    float tmax = 0.0f;
    for (int b = 0; b < TOF_NBANDS; ++b) {
      beta[b] *= weight[b] * corr;
      tmax = fmax(tmax, beta[b]);
    }
    if (!(tmax > 0.0f)) break;
    uint depth1 = importance ? n - 1u : n;  // surface vertices so far
    if (!russian_roulette(P, depth1, ub.w, tmax, beta)) break;
#ifdef TOF_HAS_MEDIA
    medium = medium_after(sf.flags, it.ng, wi, medium);
#endif
    o = offset_ray_origin(it.p, it.p_err, it.ng, wi);
    d = wi;
    prev_p = it.p;
    prev_spec = spec;
  }
  return n;
}
#endif
