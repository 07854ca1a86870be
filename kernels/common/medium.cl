// Participating media (docs/media.md): free-flight sampling, transmittance,
// the Henyey-Greenstein phase function, and the tofpath hooks that use them
// (shade.cl: media_advance before a hit is shaded, medium_vertex where a
// path scatters in a medium; intersect_shadow.cl: shadow_transmittance).
// tofbipath (kernels/bdpt/) uses the pieces that take no path state:
// medium_after, hg_phase, hg_sample, medium_sample, segment_transmittance.
// Compiled in by TOF_HAS_MEDIA; without it only the ray-word macros below
// exist, and they compile to what the kernels computed before media.
//
// A ray's medium travels in the w word of its direction: ray_d.w =
// specular (0/1) + 2 (medium + 1), and shadow_d.w = medium + 1 (a shadow ray
// of a media scene always ends at tmax 1). Without media both are the old
// values (ray_d.w 0/1, shadow_d.w = tmax 1).
#ifndef TOF_MEDIUM_CL
#define TOF_MEDIUM_CL

#ifndef TOF_HAS_MEDIA
#define RAY_W(spec, medium) ((spec) ? 1.0f : 0.0f)
#define RAY_SPECULAR(w) ((w) > 0.5f)
#define SHADOW_W(medium) 1.0f
#define MEDIUM_AFTER(flags, ng, w, medium) 0
#else
#include "common/args.cl"
#include "common/bvh.cl"
#include "common/camera.cl"  // camera_first_hit
#include "common/interaction.cl"
#include "common/light.cl"
#include "common/mis.cl"
#include "common/queue.cl"  // SHADE_*
#include "common/ray_offset.cl"
#include "common/records.cl"
#include "common/sampling.cl"
#include "shared/medium.h"

#define RAY_W(spec, medium) ((float)(((spec) ? 1 : 0) + 2 * ((medium) + 1)))
#define RAY_SPECULAR(w) ((((int)(w)) & 1) != 0)
#define RAY_MEDIUM(w) ((((int)(w)) >> 1) - 1)
#define SHADOW_W(medium) ((float)((medium) + 1))
#define SHADOW_MEDIUM(w) (((int)(w)) - 1)
#define MEDIUM_AFTER(flags, ng, w, medium) medium_after((flags), (ng), (w), (medium))
// Interface surfaces a ray passes in one segment before it gives up (the
// path ends): a bound against a ray caught between coincident interfaces.
#define MEDIA_MAX_CROSSINGS 64u
// The optical path length (--path-length optical, TOF_OPTICAL_LENGTH): a
// segment inside a dielectric of index eta (mis.z, common/mis.cl) counts
// eta times its length, in a medium too.
#ifdef TOF_OPTICAL_LENGTH
#define MEDIA_ETA(i) (mis[i].z)
#else
#define MEDIA_ETA(i) 1.0f
#endif

// The medium on the side of a surface that direction w leaves into, as
// pbrt-v3's SpawnRay: the outside where w is on the side the geometric
// normal points to. A surface without a transition keeps the ray's medium.
inline int medium_after(uint flags, float3 ng, float3 w, int medium) {
  if (!(flags & SURF_MEDIUM_TRANSITION)) return medium;
  uint shift = dot(ng, w) > 0.0f ? SURF_MEDIUM_OUTSIDE_SHIFT : SURF_MEDIUM_INSIDE_SHIFT;
  return (int)((flags >> shift) & SURF_MEDIUM_MASK) - 1;
}

// medium_after for a hit on primitive prim (its surface's flags).
inline int medium_after_prim(const Scene* sc, uint prim, float3 ng, float3 w, int medium) {
  uint surface = PRIM_KIND(prim) == PRIM_TRIANGLE ? sc->tris[PRIM_INDEX(prim)].surface
                                                  : sc->quadrics[PRIM_INDEX(prim)].surface;
  return medium_after(sc->surfaces[surface].flags, ng, w, medium);
}

// Henyey-Greenstein (common/phase_lanes.cl): the phase function with
// cos_fwd = cos(propagation direction, new direction), and a direction about
// d distributed as it (the sample's weight is 1).
#undef LW
#define LW 1
#include "common/lanes.h"
#include "common/phase_lanes.cl"
inline float hg_phase(float cos_fwd, float g) { return hg_phase_1(cos_fwd, g); }
inline float3 hg_sample(float3 d, float g, float2 u) { return hg_sample_1(d, g, u.x, u.y); }

inline float3 medium_xf_point(__global const Medium* m, float3 p) {
  __global const float* x = m->world_to_medium;
  return (float3)(x[0] * p.x + x[1] * p.y + x[2] * p.z + x[3], x[4] * p.x + x[5] * p.y + x[6] * p.z + x[7],
                  x[8] * p.x + x[9] * p.y + x[10] * p.z + x[11]);
}
inline float3 medium_xf_dir(__global const Medium* m, float3 d) {
  __global const float* x = m->world_to_medium;
  return (float3)(x[0] * d.x + x[1] * d.y + x[2] * d.z, x[4] * d.x + x[5] * d.y + x[6] * d.z,
                  x[8] * d.x + x[9] * d.y + x[10] * d.z);
}

// The ray's overlap [*t0, *t1] with the medium's box (medium-space o, d;
// t in world units along the world ray). False where it misses.
inline bool medium_box_clip(__global const Medium* m, float3 o, float3 d, float tmax, float* t0, float* t1) {
  float a = 0.0f, b = tmax;
  for (int k = 0; k < 3; ++k) {
    float ok = k == 0 ? o.x : k == 1 ? o.y : o.z;
    float dk = k == 0 ? d.x : k == 1 ? d.y : d.z;
    float inv = 1.0f / dk;
    float n = (m->p0[k] - ok) * inv, f = (m->p1[k] - ok) * inv;
    if (n > f) {
      float s = n;
      n = f;
      f = s;
    }
    if (!(n != n)) a = fmax(a, n);  // a zero direction component within the slab gives -inf/+inf
    if (!(f != f)) b = fmin(b, f);
  }
  *t0 = a;
  *t1 = b;
  return a < b;
}

// Density at medium-space point q (non-homogeneous kinds).
inline float medium_grid_at(__global const float* data, __global const Medium* m, int x, int y, int z, bool clamp_v2) {
  if (clamp_v2) {
    x = clamp(x, 0, m->nx - 1);
    y = clamp(y, 0, m->ny - 1);
    z = clamp(z, 0, m->nz - 1);
  } else if (x < 0 || y < 0 || z < 0 || x >= m->nx || y >= m->ny || z >= m->nz) {
    return 0.0f;
  }
  return data[m->data + ((uint)z * (uint)m->ny + (uint)y) * (uint)m->nx + (uint)x];
}

inline float medium_density(const Scene* sc, __global const Medium* m, float3 q) {
  if (q.x < m->p0[0] || q.y < m->p0[1] || q.z < m->p0[2] || q.x > m->p1[0] || q.y > m->p1[1] || q.z > m->p1[2])
    return 0.0f;
  if (m->type == MEDIUM_BOX) return 1.0f;
  if (m->type == MEDIUM_EXPONENTIAL) {
    float h = (q.x - m->p0[0]) * m->up[0] + (q.y - m->p0[1]) * m->up[1] + (q.z - m->p0[2]) * m->up[2];
    return m->exp_a * exp(-m->exp_b * h);
  }
  // Grids: pbrt-v3 GridDensityMedium::Density (0 outside the samples) or
  // pbrt-v2 VolumeGridDensity::Density (clamped to the edge samples).
  float3 u = (float3)((q.x - m->p0[0]) / (m->p1[0] - m->p0[0]), (q.y - m->p0[1]) / (m->p1[1] - m->p0[1]),
                      (q.z - m->p0[2]) / (m->p1[2] - m->p0[2]));
  float3 s = (float3)(u.x * m->nx - 0.5f, u.y * m->ny - 0.5f, u.z * m->nz - 0.5f);
  float3 f = floor(s);
  int x = (int)f.x, y = (int)f.y, z = (int)f.z;
  float3 w = s - f;
  bool v2 = m->type == MEDIUM_GRID_V2;
  __global const float* D = sc->medium_data;
  float d00 = mix(medium_grid_at(D, m, x, y, z, v2), medium_grid_at(D, m, x + 1, y, z, v2), w.x);
  float d10 = mix(medium_grid_at(D, m, x, y + 1, z, v2), medium_grid_at(D, m, x + 1, y + 1, z, v2), w.x);
  float d01 = mix(medium_grid_at(D, m, x, y, z + 1, v2), medium_grid_at(D, m, x + 1, y, z + 1, v2), w.x);
  float d11 = mix(medium_grid_at(D, m, x, y + 1, z + 1, v2), medium_grid_at(D, m, x + 1, y + 1, z + 1, v2), w.x);
  return mix(mix(d00, d10, w.y), mix(d01, d11, w.y), w.z);
}

// Tracking through a non-homogeneous medium over [t0, t1] of the world ray
// (o, unit d): tentative collisions at the rate of the majorant grid's cell
// (or the medium's one majorant), restarted at each cell's exit (the
// exponential distribution has no memory), empty cells skipped.
// ratio: ratio tracking, w[b] *= 1 - sigma_t,b / mu at each collision
// (the transmittance); else delta tracking, spectral: scatter with
// probability mean sigma_s / (mean sigma_s + mean sigma_n), each band weighted
// by its own sigma_s or sigma_n (sigma_n = mu - sigma_t); returns true with
// *t_out where it scatters.
inline bool medium_track(const Scene* sc, __global const Medium* m, float3 o, float3 d, float t0, float t1, Rng* rng,
                         float* w, float* t_out, bool ratio) {
  __global const float* sa = sc->spectra + m->sigma_a;
  __global const float* ss = sc->spectra + m->sigma_s;
  const float3 om = medium_xf_point(m, o), dm = medium_xf_dir(m, d);
  // The unit-box coordinates of the ray, and the DDA over the majorant grid.
  const float3 p0 = (float3)(m->p0[0], m->p0[1], m->p0[2]), ext = (float3)(m->p1[0], m->p1[1], m->p1[2]) - p0;
  const float3 ou = (om - p0) / ext, du = dm / ext;
  const bool grid = m->mx > 0;
  const int3 cells = grid ? (int3)(m->mx, m->my, m->mz) : (int3)(1, 1, 1);
  const float3 cf = convert_float3(cells);
  float3 u0 = ou + t0 * du;
  int3 c = clamp(convert_int3(floor(u0 * cf)), (int3)(0), cells - 1);
  const int3 step = (int3)(du.x > 0.0f ? 1 : -1, du.y > 0.0f ? 1 : -1, du.z > 0.0f ? 1 : -1);
  float t = t0;
  for (uint guard = 0u; guard < 1000000u; ++guard) {
    // This cell's exit along the ray.
    float3 nb = convert_float3(c + (int3)(step.x > 0 ? 1 : 0, step.y > 0 ? 1 : 0, step.z > 0 ? 1 : 0)) / cf;
    float3 tn = (nb - ou) / du;
    tn = select(tn, (float3)(INFINITY), du == (float3)(0.0f));
    float t_exit = fmin(t1, fmin(tn.x, fmin(tn.y, tn.z)));
    float mu = grid ? sc->medium_data[m->maj_data + ((uint)c.z * (uint)cells.y + (uint)c.y) * (uint)cells.x + (uint)c.x]
                    : m->majorant;
    if (mu > 0.0f) {
      for (;;) {
        float4 u = rng_next4(rng);
        t -= log(1.0f - u.x) / mu;
        if (!(t < t_exit)) break;
        float dens = medium_density(sc, m, om + t * dm);
        float mx = 0.0f;
        if (ratio) {
          for (int b = 0; b < TOF_NBANDS; ++b) {
            w[b] *= fmax(0.0f, 1.0f - dens * (sa[b] + ss[b]) / mu);
            mx = fmax(mx, w[b]);
          }
          if (!(mx > 0.0f)) return false;
          continue;
        }
        if (dens <= 0.0f) continue;
        float S = 0.0f, N = 0.0f;
        for (int b = 0; b < TOF_NBANDS; ++b) {
          S += dens * ss[b];
          N += fmax(0.0f, mu - dens * (sa[b] + ss[b]));
        }
        float ps = S + N > 0.0f ? S / (S + N) : 0.0f;
        if (u.y < ps) {
          for (int b = 0; b < TOF_NBANDS; ++b) w[b] *= dens * ss[b] / (mu * ps);
          *t_out = t;
          return true;
        }
        for (int b = 0; b < TOF_NBANDS; ++b) {
          w[b] *= fmax(0.0f, mu - dens * (sa[b] + ss[b])) / (mu * (1.0f - ps));
          mx = fmax(mx, w[b]);
        }
        if (!(mx > 0.0f)) return false;
      }
    }
    if (!(t_exit < t1) || !grid) return false;
    t = t_exit;
    // Step across the face the ray leaves by.
    if (tn.x <= tn.y && tn.x <= tn.z) c.x += step.x;
    else if (tn.y <= tn.z) c.y += step.y;
    else c.z += step.z;
    if (c.x < 0 || c.y < 0 || c.z < 0 || c.x >= cells.x || c.y >= cells.y || c.z >= cells.z) return false;
  }
  return false;
}

// Free flight along the world ray (o, unit d) up to tmax (INFINITY: no
// surface) in medium `mi`. Multiplies tp[b] by the estimator's weight and
// returns true with *t where the path scatters before tmax.
//
// Homogeneous and box media: exact. One band is picked uniformly, the
// distance sampled by its sigma_t, and the weight divides by the density
// averaged over the bands (pbrt-v3's HomogeneousMedium::Sample): scatter
// sigma_s Tr(t) / mean(sigma_t Tr(t)), pass Tr(L) / mean(Tr(L)).
// Others: delta tracking against the majorant grid (medium_track).
inline bool medium_sample(const Scene* sc, int mi, float3 o, float3 d, float tmax, Rng* rng, float* tp, float* t_out) {
  __global const Medium* m = &sc->media[mi];
  __global const float* sa = sc->spectra + m->sigma_a;
  __global const float* ss = sc->spectra + m->sigma_s;
  float t0 = 0.0f, t1 = tmax;
  if (m->type != MEDIUM_HOMOGENEOUS) {
    if (!medium_box_clip(m, medium_xf_point(m, o), medium_xf_dir(m, d), tmax, &t0, &t1)) return false;
  }
  if (m->type == MEDIUM_HOMOGENEOUS || m->type == MEDIUM_BOX) {
    float4 u = rng_next4(rng);
    int c = min((int)(u.x * TOF_NBANDS), TOF_NBANDS - 1);
    float st_c = sa[c] + ss[c];
    float dist = st_c > 0.0f ? -log(1.0f - u.y) / st_c : INFINITY;
    float len = t1 - t0;
    bool scatter = dist < len;
    float l = scatter ? dist : len;
    if (!(l < INFINITY)) {
      // An unbounded segment passed (the band drawn has sigma_t 0): only such
      // bands pass, each weighted by 1 / P(pass), P = their share of the bands.
      int clear = 0;
      for (int b = 0; b < TOF_NBANDS; ++b) clear += sa[b] + ss[b] > 0.0f ? 0 : 1;
      for (int b = 0; b < TOF_NBANDS; ++b) tp[b] *= sa[b] + ss[b] > 0.0f ? 0.0f : (float)TOF_NBANDS / (float)clear;
      return false;
    }
    float tr[TOF_NBANDS];
    float pdf = 0.0f;
    for (int b = 0; b < TOF_NBANDS; ++b) {
      float st = sa[b] + ss[b];
      tr[b] = exp(-st * l);
      pdf += scatter ? st * tr[b] : tr[b];
    }
    pdf *= 1.0f / TOF_NBANDS;
    for (int b = 0; b < TOF_NBANDS; ++b) tp[b] *= pdf > 0.0f ? (scatter ? ss[b] : 1.0f) * tr[b] / pdf : 0.0f;
    *t_out = t0 + l;
    return scatter;
  }
  return medium_track(sc, m, o, d, t0, t1, rng, tp, t_out, false);
}

// Multiplies tr[b] by the transmittance of [0, len] along (o, unit d) in
// medium mi: exact for homogeneous and box media, ratio tracking against
// the majorant grid otherwise.
inline void medium_transmittance(const Scene* sc, int mi, float3 o, float3 d, float len, Rng* rng, float* tr) {
  __global const Medium* m = &sc->media[mi];
  __global const float* sa = sc->spectra + m->sigma_a;
  __global const float* ss = sc->spectra + m->sigma_s;
  float t0 = 0.0f, t1 = len;
  if (m->type != MEDIUM_HOMOGENEOUS) {
    if (!medium_box_clip(m, medium_xf_point(m, o), medium_xf_dir(m, d), len, &t0, &t1)) return;
  }
  if (m->type == MEDIUM_HOMOGENEOUS || m->type == MEDIUM_BOX) {
    for (int b = 0; b < TOF_NBANDS; ++b) tr[b] *= exp(-(sa[b] + ss[b]) * (t1 - t0));
    return;
  }
  float unused;
  medium_track(sc, m, o, d, t0, t1, rng, tr, &unused, true);
}

// A medium vertex at depth `depth` (counted as a bounce, as in pbrt-v3's
// volpath) without path state, for tofpath's kernels (medium_vertex) and
// trace_lanes alike: its light sample weighted by the phase function and,
// for tofpath, the next direction by Henyey-Greenstein sampling, with
// Russian roulette as on surfaces. Its path length is path_len (the
// segment included); eta: MEDIA_ETA. Draws from the path's stream
// 1 + 4 depth (global_sample: rng_make's). tp: the throughput, the
// continued path's where it returns SHADE_CONTINUE (*wi its direction,
// *next_pdf its MIS density). SHADE_SHADOW: the light sample's value c[b],
// its shadow ray's origin (w: total length) in *so and the vector to its
// end (w: SHADOW_W) in *sto. *first_len: the length the groundtruth film
// takes at depth 0.
inline uint medium_scatter(const Scene* sc, __constant RenderParams* P, uint pixel_id, uint sample_id,
                           ulong global_sample, uint depth, float3 p, float3 d, float path_len, int mi, float eta,
                           float* tp, float* c, float4* so, float4* sto, float3* wi, float* next_pdf,
                           float* first_len) {
  uint push = 0u;
  const float g = sc->media[mi].g;
  const bool past_cut = path_len >= P->path_cut_m;
  Rng rng = rng_make(P->seed, global_sample, 1u + depth * 4u);
  float4 ul = light_sample_uses_numbers(sc, P) ? sampler_next4(P, &rng, pixel_id, sample_id, LD_DIM_LIGHT(depth))
                                                : sampler_skip4(P, &rng);
  const bool sample_lights = P->integrator == INTEGRATOR_PATH || depth == 0u;
#ifdef TOF_HAS_MIS
  // With emitters a ray can hit, the light sample and the phase-sampled ray
  // are combined by the power heuristic (pbrt-v3's volpath); the last vertex
  // traces no ray, so its light sample counts whole (as a glossy vertex's).
  const bool mis_vertex = sample_lights && depth + 1u < P->max_depth && !past_cut;
  const bool go_on = P->integrator == INTEGRATOR_PATH || mis_vertex;
#else
  const bool go_on = P->integrator == INTEGRATOR_PATH;
#endif
  *first_len = path_len;
  LightSample ls;
  if (sample_lights && light_sample(sc, P, p, ul, &ls)) {
    float total_len = path_len + eta * ls.seg_len;
    *first_len = total_len;
    float ph = hg_phase(dot(d, ls.wi), g);
    float w = ph * ls.factor;
#ifdef TOF_HAS_MIS
    if (mis_vertex && ls.pdf_sa > 0.0f) w *= mis_power(ls.pdf_sa, ph);  // delta lights: 0, weight 1
#endif
    float sum = 0.0f;
    for (int b = 0; b < TOF_NBANDS; ++b) {
      c[b] = tp[b] * sc->spectra[ls.spectrum + b] * light_sample_band(&ls, sc->light_data, b) * w;
      sum += c[b];
    }
    if (sum > 0.0f) {
      float3 to = offset_ray_target(ls.point, ls.p_err, ls.n, p) - p;
      *so = (float4)(p, total_len);
      *sto = (float4)(to, SHADOW_W(mi));
      push |= SHADE_SHADOW;
    }
  }
  // tofdirect traces the phase-sampled ray only to find emitters (MIS).
  if (depth + 1u >= P->max_depth || past_cut || !go_on) return push;
  float4 ub = sampler_next4(P, &rng, pixel_id, sample_id, LD_DIM_BSDF(depth));
  *wi = hg_sample(d, g, ub.xy);
  float tmax = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) tmax = fmax(tmax, tp[b]);
  if (!(tmax > 0.0f)) return push;
  if (!russian_roulette(P, depth + 1u, ub.w, tmax, tp)) return push;
  // The phase density of the ray for the emitter it may hit (MIS); 0: the
  // light sample alone finds emitters.
#ifdef TOF_HAS_MIS
  *next_pdf = mis_vertex ? hg_phase(dot(d, *wi), g) : 0.0f;
#else
  *next_pdf = 0.0f;
#endif
  return push | SHADE_CONTINUE;
}

// Path i's medium vertex (medium_scatter) with the path state buffers.
inline uint medium_vertex(STAGE_PARAMS, uint i, uint depth, float3 p, float3 d, float path_len, int mi) {
  SCENE_INIT(sc);
  float tp[TOF_NBANDS], c[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) tp[b] = BAND(throughput, b, i);
  if (depth == 0u) first_hit[i] = camera_first_hit(P, path_len, d);
  uint pixel_id = pixel_list[i / P->spp_batch], sample_id = P->sample_offset + i % P->spp_batch;
  ulong global_sample = (ulong)pixel_id * P->total_spp + sample_id;
  float4 so, sto;
  float3 wi;
  float next_pdf, fl;
  uint push = medium_scatter(&sc, P, pixel_id, sample_id, global_sample, depth, p, d, path_len, mi, MEDIA_ETA(i), tp,
                             c, &so, &sto, &wi, &next_pdf, &fl);
  if (depth == 0u) first_len[i] = fl;
  if (push & SHADE_SHADOW) {
    for (int b = 0; b < TOF_NBANDS; ++b) BAND(shadow_l, b, i) = c[b];
    shadow_o[i] = so;
    shadow_d[i] = sto;
  }
  if (!(push & SHADE_CONTINUE)) return push;
  for (int b = 0; b < TOF_NBANDS; ++b) BAND(throughput, b, i) = tp[b];
  ray_o[i] = (float4)(p, path_len);
  ray_d[i] = (float4)(wi, RAY_W(false, mi));
#ifdef TOF_MIS_STATE
  mis[i] = (float4)(next_pdf, 0.0f, mis[i].z, 0.0f);
#else
  (void)next_pdf;
#endif
  return push;
}

// How a segment of a free flight ends (media_segment).
#define MEDIA_SURFACE 0
#define MEDIA_SCATTER 1
#define MEDIA_END 2
#define MEDIA_CROSS 3
// media_segment's end, after the free flight: MEDIA_SURFACE where the ray
// reaches a surface to shade (or escapes: h.x < 0), MEDIA_CROSS where it
// passes an interface surface (*o4 and *medium then the next segment's).
// trace_lanes calls it itself for the lanes whose flight it samples in vectors.
inline int media_cross(const Scene* sc, float4* o4, float3 d, float4 h, int* medium, float eta) {
  if (h.x < 0.0f) return MEDIA_SURFACE;
  // The surface's flags first: only an interface needs its point and normal here.
  uint prim = as_uint(h.y);
  uint surface = PRIM_KIND(prim) == PRIM_TRIANGLE ? sc->tris[PRIM_INDEX(prim)].surface
                                                  : sc->quadrics[PRIM_INDEX(prim)].surface;
  if (!(sc->surfaces[surface].flags & SURF_INTERFACE)) return MEDIA_SURFACE;
  Interaction it = interaction_at(sc, o4->xyz, d, h);
  uint flags = sc->surfaces[it.surface].flags;
  *medium = medium_after(flags, it.ng, d, *medium);
  float3 org = offset_ray_origin(it.p, it.p_err, it.ng, d);
  *o4 = (float4)(org, o4->w + eta * h.x);
  return MEDIA_CROSS;
}

// One segment of a ray's free flight, for media_advance and trace_lanes:
// the ray from o4 (w: path length) along d with hit h (x < 0: escaped) in
// *medium. MEDIA_SCATTER: it scatters at *t_s; MEDIA_END: its throughput
// tp went to 0; MEDIA_SURFACE: it reaches a surface to shade (or escapes);
// MEDIA_CROSS: it passes an interface surface (SURF_INTERFACE, no vertex,
// no depth), *o4 and *medium being the next segment's, whose hit the
// caller finds. tp carries the transmittance weights.
inline int media_segment(const Scene* sc, Rng* rng, float4* o4, float3 d, float4 h, int* medium, float eta, float* tp,
                         float* t_s) {
  if (*medium >= 0) {
    float t = 0.0f;
    bool scattered = medium_sample(sc, *medium, o4->xyz, d, h.x < 0.0f ? INFINITY : h.x, rng, tp, &t);
    float mx = 0.0f;
    for (int b = 0; b < TOF_NBANDS; ++b) mx = fmax(mx, tp[b]);
    if (!(mx > 0.0f)) return MEDIA_END;
    if (scattered) {
      *t_s = t;
      return MEDIA_SCATTER;
    }
  }
  return media_cross(sc, o4, d, h, medium, eta);
}

// The random numbers of a ray's free flight at this depth: the path's stream 2 + 4 depth.
inline Rng media_rng(__constant RenderParams* P, ulong global_sample, uint depth) {
  return rng_make(P->seed, global_sample, 2u + depth * 4u);
}

// Before path i's hit is shaded: free flight through the ray's medium and
// the interface surfaces it passes (media_segment). Returns true where the
// path is done here (it scattered in a medium, *push saying what
// medium_vertex asked for, or its throughput went to 0); otherwise *o4 and
// *h are the last segment's origin (w: path length) and hit, the
// throughput carries the transmittance weights, and *medium is the medium
// the ray is in.
inline bool media_advance(STAGE_PARAMS, uint i, uint depth, float4* o4, float3 d, float4* h, int* medium,
                          uint* push) {
  SCENE_INIT(sc);
  *push = 0u;
  uint pixel_id = pixel_list[i / P->spp_batch], sample_id = P->sample_offset + i % P->spp_batch;
  Rng rng = media_rng(P, (ulong)pixel_id * P->total_spp + sample_id, depth);
  uint stack_node[BVH_STACK_SIZE];
  float stack_t[BVH_STACK_SIZE];
  float tp[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) tp[b] = BAND(throughput, b, i);
  for (uint k = 0u; k < MEDIA_MAX_CROSSINGS; ++k) {
    float t = 0.0f;
    const int r = media_segment(&sc, &rng, o4, d, *h, medium, MEDIA_ETA(i), tp, &t);
    for (int b = 0; b < TOF_NBANDS; ++b) BAND(throughput, b, i) = tp[b];
    if (r == MEDIA_END) return true;
    if (r == MEDIA_SCATTER) {
      *push = medium_vertex(STAGE_ARGS, i, depth, o4->xyz + t * d, d, o4->w + MEDIA_ETA(i) * t, *medium);
      return true;
    }
    if (r == MEDIA_SURFACE) return false;
#ifdef TOF_MIS_STATE
    mis[i].y += h->x;  // the distance MIS converts an emitter's area density by
#endif
    Hit hh;
    *h = bvh_traverse_stack(&sc, o4->xyz, d, 0.0f, INFINITY, false, &hh, stack_node, stack_t)
             ? (float4)(hh.t, as_float(hh.prim), hh.u, hh.v)
             : (float4)(-1.0f, 0.0f, 0.0f, 0.0f);
  }
  return true;
}

// The transmittance tr[b] (multiplied in) of the segment from o to o + to,
// starting in `medium`, through media and interface surfaces; false where an
// opaque surface blocks it. Ratio tracking draws from rng. tofpath's shadow
// rays (shadow_transmittance) and tofbipath's connections use it.
inline bool segment_transmittance(const Scene* sc, float3 o, float3 to, int medium, Rng* rng, float* tr,
                                  uint* stack_node, float* stack_t) {
  const float3 target = o + to;
  for (uint k = 0u; k < MEDIA_MAX_CROSSINGS; ++k) {
    Hit hh;
    bool hit = bvh_traverse_stack(sc, o, to, 0.0f, 1.0f, false, &hh, stack_node, stack_t);
    float len = length(to);
    float3 dir = to / len;
    if (medium >= 0) medium_transmittance(sc, medium, o, dir, (hit ? hh.t : 1.0f) * len, rng, tr);
    if (!hit) return true;
    Interaction it = interaction_at(sc, o, to, (float4)(hh.t, as_float(hh.prim), hh.u, hh.v));
    uint flags = sc->surfaces[it.surface].flags;
    if (!(flags & SURF_INTERFACE)) return false;
    medium = medium_after(flags, it.ng, dir, medium);
    o = offset_ray_origin(it.p, it.p_err, it.ng, dir);
    to = target - o;
  }
  return false;
}

// The transmittance tr[b] of a shadow ray of the path of global sample gs
// at this depth (origin o, to = the vector to its end, starting in
// `medium`): segment_transmittance drawing from the path's stream 3 + 4 depth.
inline bool shadow_transmittance_gs(const Scene* sc, __constant RenderParams* P, ulong gs, uint depth, float3 o,
                                    float3 to, int medium, float* tr, uint* stack_node, float* stack_t) {
  for (int b = 0; b < TOF_NBANDS; ++b) tr[b] = 1.0f;
  Rng rng = rng_make(P->seed, gs, 3u + depth * 4u);
  return segment_transmittance(sc, o, to, medium, &rng, tr, stack_node, stack_t);
}

// Path i's shadow ray (shadow_transmittance_gs).
inline bool shadow_transmittance(const Scene* sc, __constant RenderParams* P, __global const uint* pixel_list,
                                 uint i, uint depth, float3 o, float3 to, int medium, float* tr,
                                 uint* stack_node, float* stack_t) {
  uint pixel_id = pixel_list[i / P->spp_batch], sample_id = P->sample_offset + i % P->spp_batch;
  return shadow_transmittance_gs(sc, P, (ulong)pixel_id * P->total_spp + sample_id, depth, o, to, medium, tr,
                                 stack_node, stack_t);
}
#endif
#endif
