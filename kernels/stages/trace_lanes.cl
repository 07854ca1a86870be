// The fused kernel in lanes, for every material (the host's test:
// lanes_scene in host/render/kernel_program.cpp, -DTOF_LANES_OK) lit by
// every light kind. Lambertian materials (their Kd maybe a texture:
// material_at lane by lane) and isotropic metal, plastic and uber without
// MIS (pbrt-v3's Trowbridge-Reitz, MATM_LANES_TR, and pbrt-v2's Blinn
// lobes, MATM_LANES_BLINN: common/microfacet_lanes.cl at the packet width)
// in vector types, textured plastic without MIS with its glossy lobe lane
// by lane (TOF_LANES_SCALAR_LOBES),
// and the lanes of every other material (MATM_LANES_SCALAR: specular,
// transmitting, mixed, bumped, textured parameters, glossy under MIS) by
// shade_vertex, the scalar kernels' own surface vertex (common/vertex.cl),
// lane by lane (TOF_LANES_SCALAR_VERTEX). A lone point or spot light and
// emitting triangles are sampled in lanes, the other lights (distant,
// infinite with or without a map, goniometric, projection, area lights on
// quadrics) lane by lane with light_sample itself (a light map's texel
// spectrum in lanes, lanes_texel_bands); escaped specular rays see the
// infinite light. Participating media (TOF_HAS_MEDIA): each lane's medium
// beside its ray; homogeneous free flights, interfaces at flat triangles,
// medium vertices under a lone point or spot light and the shadow rays'
// transmittance in vectors and packets, the rest lane by lane with
// common/medium.cl's functions. A work-item renders a run
// of the batch's paths (lanes_chunk), BVH_PACKET at once, a lane taking the
// next path as its own ends (each lane at its own depth): packets for the
// closest hit and the shadow ray, the interaction gathered lane by lane with the
// scalar interaction_at, and the rest of the vertex (light connection,
// Lambert, cosine-weighted sampling, Russian roulette, the ray offsets, the
// path's Philox numbers) in OpenCL vector types, one path a lane, which
// PoCL cannot get from the scalar kernels: LLVM's loop vectoriser does not
// widen PoCL's work-item loops over code with float3 values
// (BENCHMARKS.md, "Where the lanes kernel's time goes"). With a binned histogram film (and 64 pixels or
// more in the batch: RenderParams.lanes_accumulate) a work-item's run is
// whole pixels and it bins its records into their histograms itself, with
// the reduction's histogram_bin and fixed-point sums, so no records are
// written and no reduction runs (the same bytes: integer sums do not depend
// on the order).
//
// The operations are shade_path's (kernels/stages/shade.cl),
// with the same random numbers: the vertex's arithmetic (Philox, the warps,
// the Lambertian lobe, the light connections, the ray offsets, the records'
// band means) is the scalar kernels' own functions, compiled at the packet
// width (the lane layer, kernels/common/lanes.h, docs/architecture.md); this
// file keeps the packet bookkeeping, gathers and blends around them. The
// results agree with the scalar kernels to rounding (the vector forms of dot
// and normalize round differently from the builtins), which
// tests/schedule_test.cpp checks.
#include "common/args.cl"
#include "common/bvh.cl"
#include "common/alpha.cl"  // cut-outs, compiled in by TOF_HAS_ALPHA
#include "common/camera.cl"
#include "common/interaction.cl"
#include "common/light.cl"
#include "common/material.cl"
#include "common/queue.cl"
#include "common/records.cl"
#include "common/texture.cl"
#include "common/medium.cl"  // participating media, compiled in by TOF_HAS_MEDIA
#include "common/vertex.cl"  // shade_vertex: the lanes of materials not shaded in vectors
#include "reduce/fixed_point.cl"
#include "reduce/histogram_bin.cl"

#if defined(TOF_LANES_OK) && TOF_RAYS_PER_ITEM > 1

// --- the vertex's generic functions at the packet width ----------------------
// One body with the scalar kernels' (common/lanes.h): Philox and the padded
// Sobol' numbers, the camera's pinhole rays, the warps and the Lambertian lobe, the ray offsets and a triangle's point, the light
// connections, the records' band means.
#undef LW
#define LW BVH_PACKET
#include "common/lanes.h"
#include "common/rng_lanes.cl"
#include "common/sampling_lanes.cl"
#include "common/ray_offset_lanes.cl"
#include "common/light_lanes.cl"
#include "common/records_lanes.cl"
#include "common/ld_lanes.cl"
#include "common/camera_lanes.cl"
#ifdef TOF_HAS_MEDIA
#include "common/phase_lanes.cl"
#endif
#ifdef TOF_LANES_SCALAR_LOBES
#include "common/microfacet_lanes.cl"
#endif

// Vector gathers where the target has them (AVX-512 vpgatherdd/vgatherdps):
// element idx[l] (in 32-bit words) of base for the lanes set in bits, 0 in
// the others. The builtins take a flat pointer: on a CPU device the global
// address space is the same memory.
#if defined(__has_builtin) && BVH_PACKET == 16 && defined(__AVX512F__)
#if __has_builtin(__builtin_ia32_gathersiv16si) && __has_builtin(__builtin_ia32_gathersiv16sf)
#define TOF_LANES_GATHER 1
// A struct's size and a field's offset in 32-bit words (the gathers' indices).
#define LANES_WORDS(T) ((int)(sizeof(T) / 4))
#define LANES_FIELD(T, f) ((int)(__builtin_offsetof(T, f) / 4))
#define lanes_gather_i(base, idx, bits) \
  __builtin_ia32_gathersiv16si((int16)(0), (const void*)(ulong)(base), (idx), (ushort)(bits), 4)
#define lanes_gather_f(base, idx, bits) \
  __builtin_ia32_gathersiv16sf((float16)(0.0f), (const void*)(ulong)(base), (idx), (ushort)(bits), 4)
// Whether v holds one value in all the lanes set in bits (not 0); *v0: that value.
inline bool lanes_uniform(pki v, uint bits, int* v0) {
  *v0 = v[31 - clz(bits & (0u - bits))];
  return (pk_bits(v == (pki)(*v0)) & bits) == bits;
}
#endif
#endif

// A packet from lane arrays; lanes outside `valid` repeat the first valid one.
inline void lanes_packet(BvhPacket* r, uint valid, const pkf ox, const pkf oy, const pkf oz, const pkf dx,
                         const pkf dy, const pkf dz, pkf tmax) {
  const int first = 31 - clz(valid & (0u - valid));
  pki in = pk_mask(valid);
  r->ox = select((pkf)(ox[first]), ox, in);
  r->oy = select((pkf)(oy[first]), oy, in);
  r->oz = select((pkf)(oz[first]), oz, in);
  r->dx = select((pkf)(dx[first]), dx, in);
  r->dy = select((pkf)(dy[first]), dy, in);
  r->dz = select((pkf)(dz[first]), dz, in);
  r->tmin = (pkf)(0.0f);
  r->tmax = select((pkf)(tmax[first]), tmax, in);
}

// Whether material mi has textured parameters: its lanes take interaction_at
// and material_at lane by lane (the scalar texture functions; the host lets
// in textured reflectances of Lambertian materials: lanes_scene).
inline bool lanes_textured(const Scene* sc, uint mi) {
#ifdef TOF_HAS_TEXTURES
  return sc->mat_tex[mi].flags != 0u;
#else
  return false;
#endif
}

#ifdef TOF_LANES_SCALAR_LOBES
// The lanes of *todo that have the first one's material (in *m), taken
// out of *todo: a packet's lanes one material at a time, each lane's way
// its material's alone (not the packet's make-up), so any batching gives
// the same bytes.
inline uint lanes_next_material(const int* mat_a, uint* todo, int* m) {
  const int m0 = mat_a[31 - clz(*todo & (0u - *todo))];
  const uint same = *todo & pk_bits(BVH_PK_CAT(vload, BVH_PACKET)(0, mat_a) == (pki)(m0));
  *todo &= ~same;
  *m = m0;
  return same;
}

// Direction w in the shading frame (t, b, n).
inline pkf3 lanes_local(pkf3 w, pkf3 t, pkf3 b, pkf3 n) {
  return pkf3_make(L_DOT3(w, t), L_DOT3(w, b), L_DOT3(w, n));
}

// What both lobe evaluators below share: a MATM_LANES_TR or MATM_LANES_BLINN
// material's f[b] = Kd / pi + Ks F common where refl (0 elsewhere) for the
// lanes in vm (the others unchanged), F the dielectric's (at cosine cf), the
// conductor's (pbrt-v3's FrConductor or pbrt-v2's FresnelConductor at |cf|,
// by the distribution) or none, as bsdf_eval_tr and bsdf_eval sum them;
// returns the mixture density lambert_pdf(w_d, ci) + pdf_w pdf_g where refl
// (pdf_w: w_g, or 1 where pdf_g has w_g's share in it).
TOF_HOT pkf lanes_lobes_f(const Scene* sc, __global const Material* M, pkf cf, pkf common, pkf ci, pkf pdf_w,
                          pkf pdf_g, pki refl, pki vm, pkf* f) {
  const float wd = M->lobe_weight[0], wg = M->lobe_weight[1];
  const bool diffuse = M->kd != TOF_NO_SPECTRUM && wd > 0.0f, glossy = M->ks != TOF_NO_SPECTRUM && wg > 0.0f;
  const bool conductor = M->glossy_fresnel == MAT_FRESNEL_CONDUCTOR, v3 = M->distribution == MAT_DIST_TR;
  pkf F = (pkf)(1.0f);  // the dielectric's (or no) Fresnel term, the same in every band
  if (M->glossy_fresnel == MAT_FRESNEL_DIELECTRIC) F = fresnel_dielectric_pk(cf, (pkf)(1.0f), (pkf)(M->eta));
  for (int k = 0; k < TOF_NBANDS; ++k) {
    pkf v = (pkf)(0.0f);
    if (diffuse) v = (pkf)(sc->spectra[M->kd + k]) * TOF_INV_PI;
    if (glossy) {
      if (conductor) {
        const pkf eta = (pkf)(sc->spectra[M->eta_spec + k]), kk = (pkf)(sc->spectra[M->k_spec + k]);
        F = v3 ? fr_conductor_pk(fabs(cf), eta, kk) : fresnel_conductor_pk(fabs(cf), eta, kk);
      }
      v += (pkf)(sc->spectra[M->ks + k]) * F * common;
    }
    f[k] = select(f[k], select((pkf)(0.0f), v, refl), vm);
  }
  pkf pdf = (pkf)(0.0f);
  if (diffuse) pdf = lambert_pdf_pk((pkf)(wd), ci);
  if (glossy) pdf += pdf_w * pdf_g;
  return select((pkf)(0.0f), pdf, refl);
}

// The lobes of a MATM_LANES_TR material M between wo and wi (world, unit;
// shading normal n) in vectors, as bsdf_eval_tr's Lambert and
// MicrofacetReflection: f[b] for the lanes in vm (the others unchanged);
// returns the lobes' mixture density. Forced inline: as a call (PoCL's
// choice for two callers) its vector arguments went through memory, 15 % of
// the metal corner's time.
TOF_HOT pkf lanes_tr_eval(const Scene* sc, __global const Material* M, pkf3 n, pkf3 wo, pkf3 wi, pki vm, pkf* f) {
  pkf3 t, b;
  make_frame_pk(n, &t, &b);
  const pkf a = (pkf)(M->alpha_u);
  const pkf3 o = lanes_local(wo, t, b, n), i = lanes_local(wi, t, b, n);
  pkf cf, pdf_g;
  const pkf common = tr_reflection_pk(o, i, a, a, (pkf)(1.0f), &cf, &pdf_g);
  const pki refl = (o.z != 0.0f) & (i.z != 0.0f) & (o.z * i.z > 0.0f);
  return lanes_lobes_f(sc, M, cf, common, fabs(i.z), (pkf)(M->lobe_weight[1]), pdf_g, refl, vm, f);
}

// The lobes of a MATM_LANES_BLINN material M in vectors, as bsdf_eval's
// Lambert and Torrance-Sparrow with the Blinn distribution: f[b] for the
// lanes in vm (the others unchanged); returns the lobes' mixture density.
TOF_HOT pkf lanes_blinn_eval(const Scene* sc, __global const Material* M, pkf3 n, pkf3 wo, pkf3 wi, pki vm,
                             pkf* f) {
  pkf co = L_DOT3(n, wo), ci = L_DOT3(n, wi);
  const pki refl = co * ci > 0.0f;
  const pkf sg = select((pkf)(1.0f), (pkf)(-1.0f), co < 0.0f);  // n to wo's side
  n = pkf3_make(sg * n.x, sg * n.y, sg * n.z);
  co = sg * co;
  ci = sg * ci;
  pkf ih = 0.0f, pdf_g = 0.0f, common = 0.0f;
  if (M->ks != TOF_NO_SPECTRUM && M->lobe_weight[1] > 0.0f)
    common = blinn_reflection_pk(n, wo, wi, co, ci, (pkf)(M->exponent), (pkf)(M->lobe_weight[1]), &ih, &pdf_g);
  return lanes_lobes_f(sc, M, ih, common, ci, (pkf)(1.0f), pdf_g, refl, vm, f);
}
#endif

#ifdef TOF_LANES_SCALAR_LOBES
// Lane l's material for the scalar bsdf_eval / bsdf_sample: material mi,
// with what material_at found at a textured hit (tex: its textured bits,
// 0 for none): the textured Kd and Ks (in kd, ks) and tex_apply's lobe
// weights (wd, wg).
inline void lanes_shade_material(const Scene* sc, ShadeMaterial* sm, int mi, uint l, uint tex, const pkf* kd,
                                 const pkf* ks, pkf wd, pkf wg) {
  sm->m = sc->materials[mi];
#ifdef TOF_HAS_ANISOTROPIC
  sm->tangent = (float3)(0.0f);  // isotropic here (lanes_scalar_material): the frame is make_frame's
#endif
#ifdef TOF_HAS_TEXTURES
  sm->textured = tex;
  if (tex != 0u) {
    for (int b = 0; b < TOF_NBANDS; ++b) {
      sm->tex[MT_KD][b] = kd[b][l];
      sm->tex[MT_KS][b] = ks[b][l];
    }
    sm->m.lobe_weight[0] = wd[l];
    sm->m.lobe_weight[1] = wg[l];
  }
#endif
}
#endif

#ifdef TOF_LANES_SCALAR_VERTEX
// Whether material mi's vertices are shade_vertex's, lane by lane (the
// host's mark: mark_lanes_materials in host/render/kernel_program.cpp).
inline bool lanes_scalar(const Scene* sc, uint mi) { return (sc->materials[mi].mflags & MATM_LANES_SCALAR) != 0u; }
#endif

// The camera rays of paths first .. first + count - 1 of the batch (count
// <= BVH_PACKET; lanes from count on repeat the last), as camera_sample makes
// them: a pinhole perspective camera in lanes (the pixel sample as
// pixel_sample_2d draws it: random: block 0 of the path's stream 0;
// lowdiscrepancy: the (0,2)-sequence XOR the pixel's scramble; the others
// lane by lane, the ray camera_ray's), other cameras path by path with
// camera_sample itself. Also each path's pixel, sample index, global sample
// index (rng_make's, low and high words), film position and pixel in the
// tile (pixel_offset + i / spp_batch). Each goes to the caller's private
// array of BVH_PACKET, lane by lane or by one vector store (writing lane l
// of a vector through a pointer loaded and stored the whole vector).
inline void lanes_camera(const Scene* sc, __constant RenderParams* P, __global const uint* pixel_list, uint first,
                         uint count, float* ox, float* oy, float* oz, float* dx, float* dy, float* dz, float* len0,
                         uint* pixel, uint* sample, uint* gs_lo, uint* gs_hi, float* fx_film, float* fy_film,
                         uint* local_pixel) {
  // Path i is sample i % spp_batch of the batch's pixel i / spp_batch (the
  // tile's pixel_offset + i / spp_batch): the divisions once, then counted on
  // (lanes from count on repeat the last).
  uint lp = P->pixel_offset + first / P->spp_batch, s = first % P->spp_batch;
  uint id = pixel_list[lp], px = id % (uint)P->width, py = id / (uint)P->width;
  for (uint l = 0u; l < BVH_PACKET; ++l) {
    if (l > 0u && l < count && ++s == P->spp_batch) {
      s = 0u;
      id = pixel_list[++lp];
      px = id % (uint)P->width;
      py = id / (uint)P->width;
    }
    local_pixel[l] = lp;
    pixel[l] = id;
    sample[l] = P->sample_offset + s;
    ulong g = (ulong)id * P->total_spp + sample[l];
    gs_lo[l] = (uint)g;
    gs_hi[l] = (uint)(g >> 32);
    fx_film[l] = (float)px;
    fy_film[l] = (float)py;
    len0[l] = 0.0f;
  }
#ifdef TOF_HAS_NLOS
  // Camera "nlos": each path's first ray ends at its sensed wall point and
  // starts with the device legs' length (nlos_path_start, as generate's).
  for (uint l = 0u; l < BVH_PACKET; ++l) {
    float4 o4, d4;
    float2 film;
    nlos_path_start(sc, P, pixel_list + P->pixel_offset, first + min(l, count - 1u), &o4, &d4, &film);
    ox[l] = o4.x; oy[l] = o4.y; oz[l] = o4.z;
    dx[l] = d4.x; dy[l] = d4.y; dz[l] = d4.z;
    len0[l] = o4.w;
    fx_film[l] = film.x;
    fy_film[l] = film.y;
  }
  return;
#endif
  if (P->camera_type != CAM_ORTHOGRAPHIC && !(P->lens_radius > 0.0f)) {
    const pku vpixel = BVH_PK_CAT(vload, BVH_PACKET)(0, pixel), vsample = BVH_PK_CAT(vload, BVH_PACKET)(0, sample), vlo = BVH_PK_CAT(vload, BVH_PACKET)(0, gs_lo), vhi = BVH_PK_CAT(vload, BVH_PACKET)(0, gs_hi);
    pku r0, r1, r2, r3;
    pkf ux, uy;
    if (P->sampler_type == SAMPLER_RANDOM) {
      philox4x32_pk(vlo, vhi, (pku)(0u), (pku)(0u), P->seed, 0x9E3779B9u, &r0, &r1, &r2, &r3);
      ux = u01_pk(r0);
      uy = u01_pk(r1);
    } else if (P->sampler_type == SAMPLER_LOWDISCREPANCY) {
      philox4x32_pk(vpixel, (pku)(0u), (pku)(0xFFFFu), (pku)(0u), P->seed ^ 0x5bd1e995u, 0x9E3779B9u, &r0, &r1, &r2,
                   &r3);
      ux = u01_pk(reverse_bits32_pk(vsample) ^ r0);
      uy = u01_pk(reverse_bits32_pk(sobol2_bits_rev_pk(vsample)) ^ r1);
    } else {
      for (uint l = 0u; l < BVH_PACKET; ++l) {
        Rng rng = rng_make(P->seed, ((ulong)gs_hi[l] << 32) | gs_lo[l], 0u);
        float2 uv = pixel_sample_2d(P, pixel[l], sample[l], &rng);
        ux[l] = uv.x;
        uy[l] = uv.y;
      }
    }
    const pkf fx = BVH_PK_CAT(vload, BVH_PACKET)(0, fx_film) + ux, fy = BVH_PK_CAT(vload, BVH_PACKET)(0, fy_film) + uy;
    BVH_PK_CAT(vstore, BVH_PACKET)(fx, 0, fx_film);
    BVH_PK_CAT(vstore, BVH_PACKET)(fy, 0, fy_film);
    pkf sx, sy;
    camera_screen_pk(P, fx, fy, &sx, &sy);
    const pkf3 w = l3_normalize(camera_vector_to_world_pk(P, camera_pinhole_dir_pk(P, sx, sy)));
    __constant const float* m = P->camera_to_world;
    const float3 eye = xform_point_madd_const(m, (float3)(0.0f));  // the pinhole, as camera_ray's
    BVH_PK_CAT(vstore, BVH_PACKET)((pkf)(eye.x), 0, ox);
    BVH_PK_CAT(vstore, BVH_PACKET)((pkf)(eye.y), 0, oy);
    BVH_PK_CAT(vstore, BVH_PACKET)((pkf)(eye.z), 0, oz);
    BVH_PK_CAT(vstore, BVH_PACKET)(w.x, 0, dx);
    BVH_PK_CAT(vstore, BVH_PACKET)(w.y, 0, dy);
    BVH_PK_CAT(vstore, BVH_PACKET)(w.z, 0, dz);
  } else {
    for (uint l = 0u; l < BVH_PACKET; ++l) {
      float3 o, d;
      float2 film;
      uint px, sm;
      camera_sample(P, pixel_list + P->pixel_offset, first + min(l, count - 1u), &o, &d, &film, &px, &sm);
      ox[l] = o.x; oy[l] = o.y; oz[l] = o.z;
      dx[l] = d.x; dy[l] = d.y; dz[l] = d.z;
      fx_film[l] = film.x;
      fy_film[l] = film.y;
    }
  }
}

// A record (bin, value v: the band mean, record_write's) added to the
// histogram of the tile's pixel lp (histogram_accumulate's sums: the same
// bin, the same fixed-point value); lanes_bin from its total length len.
TOF_HOT void lanes_bin_at(__global ulong* hist, __global ulong* hist_outside, uint nbins, uint lp, uint bin,
                         float v, uint* err) {
  if (v == 0.0f) return;  // as the reduction, which skips empty slots
  const fx_t q = fx_from_float(v, err);
  if (bin < nbins)
    fx_add_global(hist + (ulong)lp * nbins * 2u, bin, q, err);
  else
    fx_add_global(hist_outside, lp, q, err);
}
TOF_HOT void lanes_bin(__constant RenderParams* P, __global ulong* hist, __global ulong* hist_outside, float binsize,
                      uint nbins, uint lp, float len, float v, uint* err) {
  lanes_bin_at(hist, hist_outside, nbins, lp, histogram_bin(P, len, binsize, nbins), v, err);
}
// histogram_bin for a packet (one body, reduce/histogram_bin.cl).
TOF_HISTOGRAM_BIN_OPS(_pk, BVH_PACKET)

#ifdef TOF_EMISSION_RECORDS
// The emission record of lane l (batch path i, tile pixel lp) that sees an
// emitter at path length len: the lane's throughput times the emitter's
// spectrum (spec_off), times texel[b] where an environment map scales it (0:
// none), with weight w, as shade_path's add_emission: binned, or written to
// the path's records.
TOF_HOT void lanes_emission(__constant RenderParams* P, bool accumulate, __global ulong* hist,
                           __global ulong* hist_outside, float binsize, uint nbins, __global float* radiance,
                           __global float* rec_len, __global float* rec_val, __global const float* spectra,
                           const pkf* tp, uint l, uint i, uint lp, uint depth, float len, uint spec_off,
                           const float* texel, float w, uint* err) {
  float c[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) {
    c[b] = tp[b][l] * spectra[spec_off + b];
    if (texel) c[b] *= texel[b];
  }
  if (accumulate)
    lanes_bin(P, hist, hist_outside, binsize, nbins, lp, len, record_value(c, w), err);
  else
    record_write(P, radiance, rec_len, rec_val, i, REC_SLOT_EMISSION(depth), len, c, w);
}
#endif

#ifdef TOF_HAS_LIGHT_MAPS
#ifndef TOF_COLOR_RGB
RGBS_BAND_OPS(_pk, pkf)  // rgbs_band_pk: rgbs_band's body over the lanes
#endif
// light_sample_band for the lanes in `mapped`, whose light sample has a
// light map's texel (texel_spec's coefficients c and scale): texel_band's
// value a band, in lanes (the sigmoid polynomial's band means were half the
// kernel's time lane by lane); the other lanes keep band[b].
inline void lanes_texel_bands(__global const float* light_data, uint mapped, const pkf* c, pkf scale, pkf* band) {
  const pki m = pk_mask(mapped);
  for (int b = 0; b < TOF_NBANDS; ++b) {
#ifdef TOF_COLOR_RGB
    band[b] = select(band[b], c[b], m);
#else
    band[b] = select(band[b], scale * rgbs_band_pk(light_data, c, b, 1), m);
#endif
  }
}
#endif

#if defined(TOF_HAS_AREA_LIGHTS) && defined(TOF_HAS_TRIANGLES)
// light_sample for the lanes whose pick is a triangle of an area light, in
// lanes (the ToF scene lit by an emitting quad: a lane by lane light_sample
// took a quarter of the Cornell box's time, BENCHMARKS.md, "Where the lanes kernel's time goes"): the
// pick by counting the CDF entries at or below u (cdf_find's upper bound,
// for up to LANES_MAX_LIGHTS lights), each picked light read once and
// blended into its lanes, then area_light_point's uniform point and
// light_sample's connection, their generic functions at the packet width
// (tri_uniform_point, area_light_connect: common/light_lanes.cl). Sets the outputs of those lanes; returns the lanes left for
// light_sample (other lights).
#define LANES_MAX_LIGHTS 64u
inline uint lanes_area_light_sample(const Scene* sc, __constant RenderParams* P, uint alive, pkf px, pkf py, pkf pz,
                                    pkf u0, pkf u1, pkf u2, pki* lit, pkf* wix, pkf* wiy, pkf* wiz, pkf* seg,
                                    pkf* factor, pkf* tgx, pkf* tgy, pkf* tgz, pkf* tg_ex, pkf* tg_ey, pkf* tg_ez,
                                    pkf* tg_nx, pkf* tg_ny, pkf* tg_nz, pkf* lsp) {
  pki li = (pki)(0);
  for (uint i = 0u; i + 1u < P->num_lights; ++i) li -= (pki)(sc->light_cdf[i] <= u2);  // true is -1
  pkf q0x = 0.0f, q0y = 0.0f, q0z = 0.0f, q1x = 0.0f, q1y = 0.0f, q1z = 0.0f, q2x = 0.0f, q2y = 0.0f, q2z = 0.0f;
  pkf nx = 0.0f, ny = 0.0f, nz = 1.0f, area = 0.0f, p_select = 0.0f;
  pki twosided = (pki)(0);
  uint lanes = 0u;
  for (uint m = alive; m != 0u;) {
    const int v = li[31 - clz(m & (0u - m))];
    const uint same = m & pk_bits(li == (pki)(v));
    m &= ~same;
    __global const Light* A = &sc->lights[v];
    if (A->type != LIGHT_AREA || PRIM_KIND(A->prim) != PRIM_TRIANGLE) continue;
    lanes |= same;
    const pki sm = pk_mask(same);
    float3 p0, p1, p2;
    const float3 n = area_light_triangle(sc, A, &p0, &p1, &p2);  // area_light_point's, once a light
    q0x = select(q0x, (pkf)(p0.x), sm); q0y = select(q0y, (pkf)(p0.y), sm); q0z = select(q0z, (pkf)(p0.z), sm);
    q1x = select(q1x, (pkf)(p1.x), sm); q1y = select(q1y, (pkf)(p1.y), sm); q1z = select(q1z, (pkf)(p1.z), sm);
    q2x = select(q2x, (pkf)(p2.x), sm); q2y = select(q2y, (pkf)(p2.y), sm); q2z = select(q2z, (pkf)(p2.z), sm);
    nx = select(nx, (pkf)(n.x), sm); ny = select(ny, (pkf)(n.y), sm); nz = select(nz, (pkf)(n.z), sm);
    area = select(area, (pkf)(A->area), sm);
    p_select = select(p_select, (pkf)(cdf_pick_probability(sc->light_cdf, (uint)v)), sm);
    twosided = select(twosided, (pki)((A->flags & LIGHT_TWOSIDED) ? -1 : 0), sm);
    for (int b = 0; b < TOF_NBANDS; ++b) lsp[b] = select(lsp[b], (pkf)(sc->spectra[A->spectrum + b]), sm);
  }
  if (lanes == 0u) return alive;
  const pki in = pk_mask(lanes);
  // area_light_point's uniform point and its error bound, light_sample's connection.
  pkf3 lp, lerr, wi;
  tri_uniform_point_pk(u0, u1, pkf3_make(q0x, q0y, q0z), pkf3_make(q1x, q1y, q1z), pkf3_make(q2x, q2y, q2z), &lp,
                       &lerr);
  pkf dist, d2, cos_l, f;
  const pki ok = in & (p_select > 0.0f) &
                 area_light_connect_pk(pkf3_make(px, py, pz), lp, pkf3_make(nx, ny, nz), twosided, area, (pkf)(1.0f),
                                       p_select, &wi, &dist, &d2, &cos_l, &f);
  *lit = select(*lit, ok, in);
  *wix = select(*wix, wi.x, in); *wiy = select(*wiy, wi.y, in); *wiz = select(*wiz, wi.z, in);
  *seg = select(*seg, dist, in);
  *factor = select(*factor, select((pkf)(0.0f), f, ok), in);
  *tgx = select(*tgx, lp.x, in); *tgy = select(*tgy, lp.y, in); *tgz = select(*tgz, lp.z, in);
  *tg_ex = select(*tg_ex, lerr.x, in); *tg_ey = select(*tg_ey, lerr.y, in); *tg_ez = select(*tg_ez, lerr.z, in);
  *tg_nx = select(*tg_nx, nx, in); *tg_ny = select(*tg_ny, ny, in); *tg_nz = select(*tg_nz, nz, in);
  return alive & ~lanes;
}
#endif

// sampler_next4 for the lanes: the padded low-discrepancy sequence's 2D
// dimensions dim and dim + 1 (ld), or block `block` of the path's stream
// 1 + 4 depth (rng_make(seed, sample, 1 + 4 depth): the light's numbers
// block 0, the BSDF's block 1).
inline void lanes_sampler_next4(__constant RenderParams* P, bool ld, pku pixel, pku sample, pku gs_lo, pku gs_hi,
                                pku depth, pku dim, uint block, pkf* u0, pkf* u1, pkf* u2, pkf* u3) {
  if (ld) {
    ld_sample2_pk(P, pixel, sample, dim, u0, u1);
    ld_sample2_pk(P, pixel, sample, dim + 1u, u2, u3);
  } else {
    pku r0, r1, r2, r3;
    philox4x32_pk(gs_lo, gs_hi, 1u + depth * 4u, (pku)(block), P->seed, 0x9E3779B9u, &r0, &r1, &r2, &r3);
    *u0 = u01_pk(r0); *u1 = u01_pk(r1); *u2 = u01_pk(r2); *u3 = u01_pk(r3);
  }
}

// bvh_hit_surface and interaction_at at flat triangles (no shading
// normals), in vectors: the barycentric point *p and its error bound *p_err
// (tri_point) from the vertices the packet traversal blended into tv, and
// the unit geometric normal *ng, times flip (-1 where the surface's
// orientation is reversed).
inline void lanes_flat_hit(const pkf* tv, pkf hu, pkf hv, pkf flip, pkf3* p, pkf3* p_err, pkf3* ng) {
  tri_point_pk(1.0f - hu - hv, hu, hv, pkf3_make(tv[0], tv[1], tv[2]), pkf3_make(tv[3], tv[4], tv[5]),
               pkf3_make(tv[6], tv[7], tv[8]), p, p_err);
  const pkf e1x = tv[3] - tv[0], e1y = tv[4] - tv[1], e1z = tv[5] - tv[2], e2x = tv[6] - tv[0],
            e2y = tv[7] - tv[1], e2z = tv[8] - tv[2];
  const pkf cx = e1y * e2z - e1z * e2y, cy = e1z * e2x - e1x * e2z, cz = e1x * e2y - e1y * e2x;
  const pkf inv = flip / sqrt(cx * cx + cy * cy + cz * cz);
  *ng = pkf3_make(cx * inv, cy * inv, cz * inv);
}


#ifdef TOF_HAS_MEDIA
// medium_sample (common/medium.cl) in vectors for the lanes in `lanes`, each
// in a pbrt-v3 homogeneous medium med[l] (no box: the flight runs from 0 to
// tmax, INFINITY where the ray meets nothing), with the lane's numbers: the
// Philox block ctr of its free flight's stream (media_rng's) and the same
// operations: one band picked uniformly, the distance by its sigma_t, the
// weight divided by the band-averaged density (the bands' sigmas gathered
// lane by lane, or broadcast where the lanes share a medium). Multiplies the
// weights into tp; *scat: the lanes that scatter (at *ts), *ended: those
// whose throughput went to 0 (media_segment's MEDIA_END).
inline void lanes_homogeneous_flight(const Scene* sc, __constant RenderParams* P, uint lanes, pki med, pku gs_lo,
                                     pku gs_hi, pku depth, pku ctr, pkf tmax, pkf* tp, uint* scat, uint* ended,
                                     pkf* ts) {
  pkf sa[TOF_NBANDS], ss[TOF_NBANDS];
  const int m0 = med[31 - clz(lanes & (0u - lanes))];
  if ((pk_bits(med == (pki)(m0)) & lanes) == lanes) {
    __global const Medium* M = &sc->media[m0];
    for (int b = 0; b < TOF_NBANDS; ++b) {
      sa[b] = (pkf)(sc->spectra[M->sigma_a + b]);
      ss[b] = (pkf)(sc->spectra[M->sigma_s + b]);
    }
  } else {
    for (int b = 0; b < TOF_NBANDS; ++b) sa[b] = ss[b] = (pkf)(0.0f);
    for (uint lm = lanes; lm != 0u; lm &= lm - 1u) {
      const uint l = 31 - clz(lm & (0u - lm));
      __global const Medium* M = &sc->media[med[l]];
      for (int b = 0; b < TOF_NBANDS; ++b) {
        sa[b][l] = sc->spectra[M->sigma_a + b];
        ss[b][l] = sc->spectra[M->sigma_s + b];
      }
    }
  }
  pku r0, r1, r2, r3;
  philox4x32_pk(gs_lo, gs_hi, 2u + depth * 4u, ctr, P->seed, 0x9E3779B9u, &r0, &r1, &r2, &r3);
  const pkf ux = u01_pk(r0), uy = u01_pk(r1);
  const pki c = min(BVH_PK_CAT(convert_int, BVH_PACKET)(ux * TOF_NBANDS), (pki)(TOF_NBANDS - 1));
  pkf st_c = sa[0] + ss[0];
  for (int b = 1; b < TOF_NBANDS; ++b) st_c = select(st_c, sa[b] + ss[b], c == (pki)(b));
  const pkf dist = select((pkf)(INFINITY), -log(1.0f - uy) / st_c, st_c > 0.0f);
  const pki scatter = dist < tmax;
  const pkf len = select(tmax, dist, scatter);
  // An unbounded segment passed (the band drawn has sigma_t 0): only such
  // bands pass, each weighted by 1 / P(pass).
  const pki unbounded = ~(len < INFINITY);
  pkf clear = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) clear += select((pkf)(1.0f), (pkf)(0.0f), sa[b] + ss[b] > 0.0f);
  pkf tr[TOF_NBANDS];
  pkf pdf = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) {
    const pkf st = sa[b] + ss[b];
    tr[b] = exp(-st * len);
    pdf += select(tr[b], st * tr[b], scatter);
  }
  pdf *= 1.0f / TOF_NBANDS;
  const pki in = pk_mask(lanes);
  pkf mx = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) {
    const pkf w = select((pkf)(0.0f), select((pkf)(1.0f), ss[b], scatter) * tr[b] / pdf, pdf > 0.0f);
    const pkf wu = select((float)TOF_NBANDS / clear, (pkf)(0.0f), sa[b] + ss[b] > 0.0f);
    tp[b] = select(tp[b], tp[b] * select(w, wu, unbounded), in);
    mx = fmax(mx, tp[b]);
  }
  *ended = lanes & ~pk_bits(mx > 0.0f);
  *scat = lanes & pk_bits(scatter & ~unbounded) & ~*ended;
  *ts = len;
}
#endif

#ifdef TOF_HAS_MEDIA
// medium_after in vectors: the medium on the side of surfaces (flags) that
// direction w leaves into, for the lanes in m.
inline pki lanes_medium_after(pki flags, pkf3 ng, pkf3 w, pki medium, pki m) {
  const pku fl = BVH_PK_CAT(as_uint, BVH_PACKET)(flags);
  const pki outside = BVH_PK_CAT(as_int, BVH_PACKET)((fl >> SURF_MEDIUM_OUTSIDE_SHIFT) & SURF_MEDIUM_MASK) - 1;
  const pki inside = BVH_PK_CAT(as_int, BVH_PACKET)((fl >> SURF_MEDIUM_INSIDE_SHIFT) & SURF_MEDIUM_MASK) - 1;
  const pki after = select(inside, outside, ng.x * w.x + ng.y * w.y + ng.z * w.z > 0.0f);
  return select(medium, after, m & ((fl & SURF_MEDIUM_TRANSITION) != (pku)(0u)));
}

// An interface surface passed at flat triangles in vectors (media_cross's
// operations, interaction_at's at the hit): for the lanes in m, the medium
// beyond it for direction w into *medium; returns the next segment's origin.
inline pkf3 lanes_flat_cross(const pkf* tv, pkf hu, pkf hv, pkf flip, pki flags, pkf3 w, pki* medium, pki m) {
  pkf3 h, he, g;
  lanes_flat_hit(tv, hu, hv, flip, &h, &he, &g);
  *medium = lanes_medium_after(flags, g, w, *medium, m);
  const RayOffset_pk off = offset_frame_pk(he, g);
  return offset_origin_pk(&off, h, w);
}
#endif

#ifdef TOF_HAS_MEDIA
// Shadow rays through media and interface surfaces in packets: the lanes in
// `bits`, from (sx, sy, sz) to (sx + sdx, ...), each starting in its medium
// smed, as segment_transmittance (common/medium.cl) traces one: a
// closest-hit packet over the lanes still going (the packet traversal's hits
// are bvh_traverse_stack's bit for bit), the transmittance up to the hit
// (vectors for vacuum and pbrt-v3 homogeneous media; medium_transmittance
// lane by lane for the others, ratio tracking drawing from the lane's
// stream, shadow_transmittance_gs's), and at an interface the medium beyond
// it and the next segment's origin (in vectors at flat triangles, as the
// hits' interactions below; interaction_at lane by lane at the others).
// Multiplies each unblocked lane's whole transmittance into c[b]; returns
// the blocked lanes.
inline uint lanes_shadow_media(const Scene* sc, __constant RenderParams* P, uint bits, pkf sx, pkf sy, pkf sz,
                               pkf sdx, pkf sdy, pkf sdz, pki smed, pku gs_lo, pku gs_hi, pku depth, pkf* c,
                               uint* stack_node, float* stack_t) {
  Rng rng[BVH_PACKET];
  uint made = 0u;  // the lanes whose stream exists (only ratio tracking draws)
  const pkf tx = sx + sdx, ty = sy + sdy, tz = sz + sdz;  // the targets (segment_transmittance's o + to)
  pkf trb[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) trb[b] = (pkf)(1.0f);
  uint active = bits, occ = 0u;
  for (uint k = 0u; k < MEDIA_MAX_CROSSINGS && active != 0u; ++k) {
    BvhPacket r;
    pkf t, hu, hv;
    pku ref;
    pkf tv[9];
    for (int j = 0; j < 9; ++j) tv[j] = (pkf)(0.0f);
    lanes_packet(&r, active, sx, sy, sz, sdx, sdy, sdz, (pkf)(1.0f));
    bvh_traverse_packet(sc, &r, active, false, &t, &ref, &hu, &hv, tv, stack_node, stack_t);
    const uint hit = active & ~pk_bits(BVH_PK_CAT(as_int, BVH_PACKET)(ref) == (pki)(-1));
    const pkf len = sqrt(sdx * sdx + sdy * sdy + sdz * sdz);
    const pkf ux = sdx / len, uy = sdy / len, uz = sdz / len;
    const pkf seg = select((pkf)(1.0f), t, pk_mask(hit)) * len;
    // The segment's medium: sigma_t of homogeneous ones in vectors, the others lane by lane.
    uint hom = 0u;
    pkf st[TOF_NBANDS];
    for (int b = 0; b < TOF_NBANDS; ++b) st[b] = (pkf)(0.0f);
    for (uint lm = active & pk_bits(smed >= (pki)(0)); lm != 0u; lm &= lm - 1u) {
      const uint l = 31 - clz(lm & (0u - lm)), bit = 1u << l;
      __global const Medium* M = &sc->media[smed[l]];
      if (M->type == MEDIUM_HOMOGENEOUS) {
        hom |= bit;
        for (int b = 0; b < TOF_NBANDS; ++b) st[b][l] = sc->spectra[M->sigma_a + b] + sc->spectra[M->sigma_s + b];
        continue;
      }
      if (!(made & bit)) {
        rng[l] = rng_make(P->seed, ((ulong)gs_hi[l] << 32) | gs_lo[l], 3u + depth[l] * 4u);
        made |= bit;
      }
      float tr[TOF_NBANDS];
      for (int b = 0; b < TOF_NBANDS; ++b) tr[b] = trb[b][l];
      medium_transmittance(sc, smed[l], (float3)(sx[l], sy[l], sz[l]), (float3)(ux[l], uy[l], uz[l]), seg[l], &rng[l],
                           tr);
      for (int b = 0; b < TOF_NBANDS; ++b) trb[b][l] = tr[b];
    }
    if (hom != 0u) {
      const pki hm = pk_mask(hom);
      for (int b = 0; b < TOF_NBANDS; ++b) trb[b] = select(trb[b], trb[b] * exp(-st[b] * seg), hm);
    }
    // The surfaces met: opaque ones block; interfaces are passed.
    uint iface = 0u, flat = 0u;
    pki sflags = (pki)(0);
    pkf flip = 1.0f;  // SURF_REVERSE_ORIENTATION
    for (uint lm = hit; lm != 0u; lm &= lm - 1u) {
      const uint l = 31 - clz(lm & (0u - lm)), bit = 1u << l;
      const uint idx = PRIM_INDEX(ref[l]);
      const bool tri = PRIM_KIND(ref[l]) == PRIM_TRIANGLE;
      const uint flags = sc->surfaces[tri ? sc->tris[idx].surface : sc->quadrics[idx].surface].flags;
      if (!(flags & SURF_INTERFACE)) {
        occ |= bit;
        continue;
      }
      iface |= bit;
      if (tri && !(flags & SURF_HAS_NORMALS)) {
        flat |= bit;
        sflags[l] = (int)flags;
        if (flags & SURF_REVERSE_ORIENTATION) flip[l] = -1.0f;
        continue;
      }
      const float3 o = (float3)(sx[l], sy[l], sz[l]), dir = (float3)(ux[l], uy[l], uz[l]);
      const Interaction it =
          interaction_at(sc, o, (float3)(sdx[l], sdy[l], sdz[l]), (float4)(t[l], as_float(ref[l]), hu[l], hv[l]));
      smed[l] = medium_after(flags, it.ng, dir, smed[l]);
      const float3 no = offset_ray_origin(it.p, it.p_err, it.ng, dir);
      sx[l] = no.x; sy[l] = no.y; sz[l] = no.z;
      sdx[l] = tx[l] - no.x; sdy[l] = ty[l] - no.y; sdz[l] = tz[l] - no.z;
    }
    if (flat != 0u) {
      const pki fm = pk_mask(flat);
      const pkf3 no = lanes_flat_cross(tv, hu, hv, flip, sflags, pkf3_make(ux, uy, uz), &smed, fm);
      sx = select(sx, no.x, fm); sy = select(sy, no.y, fm); sz = select(sz, no.z, fm);
      sdx = select(sdx, tx - no.x, fm); sdy = select(sdy, ty - no.y, fm); sdz = select(sdz, tz - no.z, fm);
    }
    active = iface;
  }
  occ |= active;  // MEDIA_MAX_CROSSINGS interfaces and still going: blocked, as segment_transmittance
  const pki seen = pk_mask(bits & ~occ);
  for (int b = 0; b < TOF_NBANDS; ++b) c[b] = select(c[b], c[b] * trb[b], seen);
  return occ;
}
#endif

// A work-item renders the batch's paths [lanes_chunk(n) g, lanes_chunk(n)
// (g + 1)), BVH_PACKET at a time: a lane whose path ends takes the next
// (path regeneration), so the packets stay full while paths end at different
// depths (escaped, Russian roulette, the range). Each lane keeps its path's
// own depth; the camera rays are made BVH_PACKET at a time in lanes
// (lanes_camera) and handed out as lanes free up.
// Film arguments (after the stages' own): the histogram film's accumulators,
// its out-of-range energy per pixel, bin size, bin count and error flags,
// used where P->lanes_accumulate is set (PathBackend binds them, or
// placeholders for other films).
__kernel void trace_lanes(STAGE_PARAMS, __global ulong* hist, __global ulong* hist_outside, float binsize,
                          uint nbins, __global uint* fx_err) {
  SCENE_INIT(sc);
  uint stack_node[BVH_STACK_SIZE];
  float stack_t[BVH_STACK_SIZE];
  const uint n = P->path_capacity;
  const bool accumulate = P->lanes_accumulate != 0u;
  const uint chunk = lanes_chunk(P->pixel_count, P->spp_batch, P->lanes_accumulate);
  uint fx_errors = 0u;
  uint next = (uint)min((ulong)get_global_id(0) * chunk, (ulong)n);  // the chunk's next path
  const uint end = P->max_depth == 0u ? next : min(next + chunk, n);
  // Binning itself, the work-item owns whole pixels (its chunk's) and zeroes
  // their accumulators before it adds to them: the host no longer clears the
  // tile's accumulators before the launch (3.9 MB, 1.4 ms a tile on the
  // corner frame, the cores idle), and the lines are warm for the adds.
  if (accumulate) {
    const uint zend = min(next + chunk, n);
    if (next < zend) {
      const uint lp1 = P->pixel_offset + (zend - 1u) / P->spp_batch;
      for (uint lp = P->pixel_offset + next / P->spp_batch; lp <= lp1; ++lp) {
        __global ulong* h = hist + (ulong)lp * nbins * 2u;  // lanes_bin_at's row
        for (uint b = 0u; b < nbins; ++b) fx_set_global(h, b, fx_zero());
        fx_set_global(hist_outside, lp, fx_zero());
      }
    }
  }
  // A lone point or spot light is connected in lanes (light_sample with
  // num_lights 1 picks it whatever u); other lights lane by lane with
  // light_sample itself (a light map's texel's bands then in lanes:
  // lanes_texel_bands).
  __global const Light* L = &sc.lights[0];
  const bool lone = P->num_lights == 1u && (L->type == LIGHT_POINT || L->type == LIGHT_SPOT);
  const bool light_numbers = light_sample_uses_numbers(&sc, P);
  const float lpx = lone ? L->pos[0] : 0.0f, lpy = lone ? L->pos[1] : 0.0f, lpz = lone ? L->pos[2] : 0.0f;
  const float p_select = lone ? cdf_pick_probability(sc.light_cdf, 0u) : 1.0f;
  const bool ld = P->sampler_type == SAMPLER_LOWDISCREPANCY || P->sampler_type == SAMPLER_HALTON;

  // The lanes' paths: ray, length so far, throughput, depth, batch index,
  // pixel, sample, global sample index (rng_make) and pixel in the tile.
  pkf ox = 0.0f, oy = 0.0f, oz = 0.0f, dx = 0.0f, dy = 0.0f, dz = 1.0f, plen = (pkf)(0.0f);
  pkf tp[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) tp[b] = (pkf)(1.0f);
  pku depth = (pku)(0u), pid = (pku)(0u), pixel = (pku)(0u), sample = (pku)(0u), gs_lo = (pku)(0u),
      gs_hi = (pku)(0u), plp = (pku)(0u);
  // The camera rays made ahead: qn of them, from path qfirst on; qk handed out.
  float q_ox[BVH_PACKET], q_oy[BVH_PACKET], q_oz[BVH_PACKET], q_dx[BVH_PACKET], q_dy[BVH_PACKET], q_dz[BVH_PACKET],
      q_len[BVH_PACKET], q_fx[BVH_PACKET], q_fy[BVH_PACKET];
  uint q_pixel[BVH_PACKET], q_sample[BVH_PACKET], q_lo[BVH_PACKET], q_hi[BVH_PACKET], q_lp[BVH_PACKET];
  uint qfirst = next, qn = 0u, qk = 0u;
  uint alive = 0u, rays = 0u;
  // The lanes whose ray is specular (RAY_SPECULAR: camera rays, specular
  // bounces), which see emitters; with MIS or the optical path length the
  // path state's `mis` (common/mis.cl) by components.
  uint specl = 0u;
#ifdef TOF_MIS_STATE
  pkf msx = 0.0f, msy = 0.0f, msz = 1.0f;
#endif
#ifdef TOF_HAS_MEDIA
  // Media (common/medium.cl): each lane's medium (-1: vacuum), and the
  // lanes that scattered in a medium, mpend, waiting with their next ray
  // (m_*; with MIS its phase density, m_msx) for the next packet.
  pki med = (pki)(-1);
  uint mpend = 0u;
  pkf m_ox = 0.0f, m_oy = 0.0f, m_oz = 0.0f, m_dx = 0.0f, m_dy = 0.0f, m_dz = 1.0f, m_len = 0.0f;
  pkf m_tp[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) m_tp[b] = (pkf)(0.0f);
  pku m_depth = (pku)(0u);
#ifdef TOF_MIS_STATE
  pkf m_msx = 0.0f;
#endif
#endif

  while (true) {
#ifdef TOF_HAS_MEDIA
    if (mpend != 0u) {  // the medium vertices' next rays
      const pki pm = pk_mask(mpend);
      ox = select(ox, m_ox, pm); oy = select(oy, m_oy, pm); oz = select(oz, m_oz, pm);
      dx = select(dx, m_dx, pm); dy = select(dy, m_dy, pm); dz = select(dz, m_dz, pm);
      plen = select(plen, m_len, pm);
      for (int b = 0; b < TOF_NBANDS; ++b) tp[b] = select(tp[b], m_tp[b], pm);
      depth = select(depth, m_depth, BVH_PK_CAT(as_uint, BVH_PACKET)(pm));
      specl &= ~mpend;  // a phase-sampled ray is not specular (medium_vertex's RAY_W(false, ...))
#ifdef TOF_MIS_STATE
      msx = select(msx, m_msx, pm);  // medium_vertex's MIS state; msz stays
      msy = select(msy, (pkf)(0.0f), pm);
#endif
      alive |= mpend;
      mpend = 0u;
    }
#endif
    // Free lanes take the chunk's next paths, in lane order. The camera rays
    // made ahead wait in private arrays (read by a variable index: scalar
    // loads) and go into a lane by a broadcast and a masked blend.
    uint fresh = 0u;
    for (uint freel = ~alive & ((1u << BVH_PACKET) - 1u); freel != 0u; freel &= freel - 1u) {
      if (qk == qn) {  // the next BVH_PACKET camera rays
        if (next >= end) break;
        qfirst = next;
        qn = min((uint)BVH_PACKET, end - next);
        qk = 0u;
        next += qn;
        lanes_camera(&sc, P, pixel_list, qfirst, qn, q_ox, q_oy, q_oz, q_dx, q_dy, q_dz, q_len, q_pixel, q_sample, q_lo,
                     q_hi, q_fx, q_fy, q_lp);
      }
      const uint l = 31 - clz(freel & (0u - freel));
      const pki lm = pk_mask(1u << l);
      const pku lmu = BVH_PK_CAT(as_uint, BVH_PACKET)(lm);
      fresh |= 1u << l;
      pid = select(pid, (pku)(qfirst + qk), lmu);
      ox = select(ox, (pkf)(q_ox[qk]), lm); oy = select(oy, (pkf)(q_oy[qk]), lm); oz = select(oz, (pkf)(q_oz[qk]), lm);
      dx = select(dx, (pkf)(q_dx[qk]), lm); dy = select(dy, (pkf)(q_dy[qk]), lm); dz = select(dz, (pkf)(q_dz[qk]), lm);
      plen = select(plen, (pkf)(q_len[qk]), lm);
      pixel = select(pixel, (pku)(q_pixel[qk]), lmu);
      sample = select(sample, (pku)(q_sample[qk]), lmu);
      gs_lo = select(gs_lo, (pku)(q_lo[qk]), lmu);
      gs_hi = select(gs_hi, (pku)(q_hi[qk]), lmu);
      plp = select(plp, (pku)(q_lp[qk]), lmu);
      if (!accumulate)
        path_start(P, qfirst + qk, (float2)(q_fx[qk], q_fy[qk]), radiance, rec_val, first_len, first_hit, film_pos);
      ++qk;
    }
    if (fresh != 0u) {
      const pki fm = pk_mask(fresh);
      for (int b = 0; b < TOF_NBANDS; ++b) tp[b] = select(tp[b], (pkf)(1.0f), fm);
      depth = select(depth, (pku)(0u), BVH_PK_CAT(as_uint, BVH_PACKET)(fm));
#ifdef TOF_HAS_MEDIA
      med = select(med, (pki)((int)P->camera_medium - 1), fm);
#endif
      alive |= fresh;
#ifndef TOF_HAS_NLOS
      specl |= fresh;  // camera rays see emitters like specular bounces do
#else
      specl &= ~fresh;  // an NLOS path's first ray (to its wall point) is not specular (nlos_path_start's)
#endif
#ifdef TOF_MIS_STATE
      msx = select(msx, (pkf)(0.0f), fm);  // no glossy vertex yet; in air (index 1)
      msy = select(msy, (pkf)(0.0f), fm);
      msz = select(msz, (pkf)(1.0f), fm);
#endif
    }
    if (alive == 0u) break;
    const pki first_vertex = depth == (pku)(0u);

    // Closest hits of the live paths.
    BvhPacket r;
    pkf t, hu, hv;
    pku ref;
    // The hit triangle's vertices p0, p1, p2 (xyz each), blended in by the
    // traversal from the leaf it tested (lanes without a triangle keep 0).
    pkf tv[9];
    for (int k = 0; k < 9; ++k) tv[k] = (pkf)(0.0f);
    lanes_packet(&r, alive, ox, oy, oz, dx, dy, dz, (pkf)(INFINITY));
    bvh_traverse_packet(&sc, &r, alive, false, &t, &ref, &hu, &hv, tv, stack_node, stack_t);
    rays += popcount(alive);
#ifdef TOF_HAS_MEDIA
    // Free flight, as shade_path's media_advance: each lane's segments with
    // its path's numbers (media_segment's steps, in vectors where the
    // medium is homogeneous and the interface a flat triangle), the lanes
    // that pass an interface surface traced on in a packet; a lane that
    // scattered takes its medium vertex (in vectors, or medium_scatter; its
    // shadow ray goes with the other lanes' after the flights:
    // lanes_shadow_media, then its record) and waits for the next packet
    // with its next ray; the others reach the surface their hit now names
    // (t, ref, hu, hv, tv: the last segment's, from ox, plen).
    {
      Rng mrng[BVH_PACKET];
      // The medium vertices' shadow rays (medium_scatter's), traced together
      // after the flights (lanes_shadow_media): origin (ms_len: the total
      // length), vector to the light, medium and value.
      uint ms_bits = 0u;
      pkf ms_ox = 0.0f, ms_oy = 0.0f, ms_oz = 0.0f, ms_dx = 0.0f, ms_dy = 0.0f, ms_dz = 1.0f, ms_len = 0.0f;
      pki ms_med = (pki)(-1);
      pkf ms_c[TOF_NBANDS];
      for (int b = 0; b < TOF_NBANDS; ++b) ms_c[b] = (pkf)(0.0f);
      uint todo = alive;
      for (uint k = 0u; todo != 0u; ++k) {
        uint crossed = 0u;
        // The lanes in a pbrt-v3 homogeneous medium sample their flight in
        // vectors (lanes_homogeneous_flight: medium_sample's operations with
        // the lane's numbers), the lanes in vacuum have none; of both only
        // those that scatter or pass an interface surface take the loop below.
        uint scat = 0u, lane_loop = todo;
        uint flown = 0u;  // the lanes whose flight is done here (homogeneous medium or vacuum)
        pkf ts_v = 0.0f;
        {
          uint hom = 0u, vac = 0u;
          pku ctr = (pku)(0u);
          for (uint lm = todo; lm != 0u; lm &= lm - 1u) {
            const uint l = 31 - clz(lm & (0u - lm)), bit = 1u << l;
            if (k == 0u) mrng[l] = media_rng(P, ((ulong)gs_hi[l] << 32) | gs_lo[l], depth[l]);
            if (med[l] < 0) {
              vac |= bit;
            } else if (sc.media[med[l]].type == MEDIUM_HOMOGENEOUS) {
              hom |= bit;
              ctr[l] = mrng[l].ctr.v[3];
              rng_skip4(&mrng[l]);  // the block the vectors draw
            }
          }
          uint ended = 0u;
          if (hom != 0u)
            lanes_homogeneous_flight(&sc, P, hom, med, gs_lo, gs_hi, depth, ctr,
                                     select(t, (pkf)(INFINITY), BVH_PK_CAT(as_int, BVH_PACKET)(ref) == (pki)(-1)), tp,
                                     &scat, &ended, &ts_v);
          alive &= ~ended;
          // Reaching a surface to shade (or escaping) needs nothing more here;
          // an interface surface is passed in the loop (media_cross).
          flown = hom | vac;
          const uint to_surface = flown & ~scat & ~ended;
          lane_loop = (todo & ~flown) | scat;
          // Those at an interface pass it: at flat triangles in vectors
          // (media_cross's operations), at other surfaces in the loop.
          uint flat_x = 0u;
          pki xflags = (pki)(0);
          pkf xflip = 1.0f;
          for (uint lm = to_surface & ~pk_bits(BVH_PK_CAT(as_int, BVH_PACKET)(ref) == (pki)(-1)); lm != 0u;
               lm &= lm - 1u) {
            const uint l = 31 - clz(lm & (0u - lm)), bit = 1u << l;
            const uint idx = PRIM_INDEX(ref[l]);
            const bool tri = PRIM_KIND(ref[l]) == PRIM_TRIANGLE;
            const uint flags = sc.surfaces[tri ? sc.tris[idx].surface : sc.quadrics[idx].surface].flags;
            if (!(flags & SURF_INTERFACE)) continue;
            if (tri && !(flags & SURF_HAS_NORMALS)) {
              flat_x |= bit;
              xflags[l] = (int)flags;
              if (flags & SURF_REVERSE_ORIENTATION) xflip[l] = -1.0f;
            } else {
              lane_loop |= bit;
            }
          }
#ifndef TOF_HAS_MIS
          // The medium vertices of the lanes that scattered, in vectors where a
          // lone point or spot light is sampled and the film bins in the
          // kernel: medium_scatter's operations (the light sample weighted by
          // the phase function, the phase-sampled next ray, Russian roulette)
          // with the lane's numbers; their shadow rays go with the others'.
          if (lone && accumulate && scat != 0u) {
            const pki sm = pk_mask(scat);
            lane_loop &= ~scat;
            alive &= ~scat;
            pkf g = 0.0f;
            for (uint lm = scat; lm != 0u; lm &= lm - 1u) {
              const uint l = 31 - clz(lm & (0u - lm));
              g[l] = sc.media[med[l]].g;
            }
#ifdef TOF_OPTICAL_LENGTH
            const pkf eta = msz;  // MEDIA_ETA
#else
            const pkf eta = 1.0f;
#endif
            const pkf3 d = pkf3_make(dx, dy, dz);
            const pkf3 p = pkf3_make(ox + ts_v * dx, oy + ts_v * dy, oz + ts_v * dz);
            const pkf pl = plen + eta * ts_v;
            const pki past_cut = pl >= P->path_cut_m;
            pkf3 wi;
            pkf dist, factor;
            pki lit = sm & delta_light_connect_pk(L, p, p_select, &wi, &dist, &factor);
            if (P->integrator != INTEGRATOR_PATH) lit &= depth == (pku)(0u);  // tofdirect: the first vertex's
            const pkf w = hg_phase_pk(d.x * wi.x + d.y * wi.y + d.z * wi.z, g) * factor;
            pkf cv[TOF_NBANDS];
            pkf sum = 0.0f;
            for (int b = 0; b < TOF_NBANDS; ++b) {
              cv[b] = tp[b] * sc.spectra[L->spectrum + b] * w;  // light_sample_band is 1 without maps
              sum += cv[b];
            }
            const uint shadow = pk_bits(lit & (sum > 0.0f));
            if (shadow != 0u) {
              const pki shm = pk_mask(shadow);
              ms_bits |= shadow;
              rays += popcount(shadow);
              ms_ox = select(ms_ox, p.x, shm); ms_oy = select(ms_oy, p.y, shm); ms_oz = select(ms_oz, p.z, shm);
              ms_len = select(ms_len, pl + eta * dist, shm);
              ms_dx = select(ms_dx, (pkf)(lpx) - p.x, shm);
              ms_dy = select(ms_dy, (pkf)(lpy) - p.y, shm);
              ms_dz = select(ms_dz, (pkf)(lpz) - p.z, shm);
              ms_med = select(ms_med, med, shm);
              for (int b = 0; b < TOF_NBANDS; ++b) ms_c[b] = select(ms_c[b], cv[b], shm);
            }
            // The next ray: sampler_next4 at LD_DIM_BSDF(depth), or block 1 of
            // the path's stream 1 + 4 depth (block 0, the light's, skipped).
            pki cont = sm & ~past_cut & (depth + 1u < (pku)(P->max_depth));
            if (P->integrator != INTEGRATOR_PATH) cont = (pki)(0);
            if (pk_any(cont)) {
              pkf u0, u1, u2, u3;
              lanes_sampler_next4(P, ld, pixel, sample, gs_lo, gs_hi, depth, LD_DIM_BSDF(depth), 1u, &u0, &u1, &u2,
                                  &u3);
              (void)u2;
              const pkf3 nwi = hg_sample_pk(d, g, u0, u1);
              pkf tmax = 0.0f;
              for (int b = 0; b < TOF_NBANDS; ++b) tmax = fmax(tmax, tp[b]);
              cont &= tmax > 0.0f;
              // russian_roulette at depth + 1 vertices
              const pkf q = fmin((pkf)(1.0f), tmax);
              const pki rr = depth + 1u >= (pku)(P->rr_start_depth);
              cont &= ~rr | (u3 < q);
              const pki cm = cont;
              for (int b = 0; b < TOF_NBANDS; ++b) m_tp[b] = select(m_tp[b], select(tp[b], tp[b] / q, rr), cm);
              m_ox = select(m_ox, p.x, cm); m_oy = select(m_oy, p.y, cm); m_oz = select(m_oz, p.z, cm);
              m_dx = select(m_dx, nwi.x, cm); m_dy = select(m_dy, nwi.y, cm); m_dz = select(m_dz, nwi.z, cm);
              m_len = select(m_len, pl, cm);
              m_depth = select(m_depth, depth + 1u, BVH_PK_CAT(as_uint, BVH_PACKET)(cm));
#ifdef TOF_MIS_STATE
              m_msx = select(m_msx, (pkf)(0.0f), cm);  // no MIS here: the light sample alone finds emitters
#endif
              mpend |= pk_bits(cont);
            }
          }
#endif
          if (flat_x != 0u) {
            const pki xm = pk_mask(flat_x);
            const pkf3 org = lanes_flat_cross(tv, hu, hv, xflip, xflags, pkf3_make(dx, dy, dz), &med, xm);
            ox = select(ox, org.x, xm); oy = select(oy, org.y, xm); oz = select(oz, org.z, xm);
#ifdef TOF_OPTICAL_LENGTH
            plen = select(plen, plen + msz * t, xm);  // MEDIA_ETA: the dielectric the segment lies in
#else
            plen = select(plen, plen + t, xm);
#endif
#ifdef TOF_MIS_STATE
            msy = select(msy, msy + t, xm);  // the distance MIS converts an emitter's area density by
#endif
            if (k + 1u < MEDIA_MAX_CROSSINGS) crossed |= flat_x;
            else alive &= ~flat_x;
          }
        }
        for (uint lm = lane_loop; lm != 0u; lm &= lm - 1u) {
          const uint l = 31 - clz(lm & (0u - lm)), bit = 1u << l;
          const ulong gs = ((ulong)gs_hi[l] << 32) | gs_lo[l];
          float4 o4 = (float4)(ox[l], oy[l], oz[l], plen[l]);
          const float3 d = (float3)(dx[l], dy[l], dz[l]);
          const float4 h = ref[l] == 0xFFFFFFFFu ? (float4)(-1.0f, 0.0f, 0.0f, 0.0f)
                                                 : (float4)(t[l], as_float(ref[l]), hu[l], hv[l]);
          int mm = med[l];
          float tpl[TOF_NBANDS];
          for (int b = 0; b < TOF_NBANDS; ++b) tpl[b] = tp[b][l];
          float ts = 0.0f;
#ifdef TOF_OPTICAL_LENGTH
          const float eta = msz[l];  // MEDIA_ETA: the dielectric the segment lies in
#else
          const float eta = 1.0f;
#endif
          int mr;
          if ((scat >> l) & 1u) {  // its flight sampled in vectors scattered
            mr = MEDIA_SCATTER;
            ts = ts_v[l];
          } else if ((flown >> l) & 1u) {  // ... or passed on to an interface
            mr = media_cross(&sc, &o4, d, h, &mm, eta);
          } else {
            mr = media_segment(&sc, &mrng[l], &o4, d, h, &mm, eta, tpl, &ts);
            for (int b = 0; b < TOF_NBANDS; ++b) tp[b][l] = tpl[b];
          }
          med[l] = mm;
          if (mr == MEDIA_SURFACE) continue;
          if (mr == MEDIA_CROSS) {
            ox[l] = o4.x; oy[l] = o4.y; oz[l] = o4.z;
            plen[l] = o4.w;
#ifdef TOF_MIS_STATE
            msy[l] += t[l];  // the distance MIS converts an emitter's area density by (media_advance's)
#endif
            if (k + 1u < MEDIA_MAX_CROSSINGS) crossed |= bit;
            else alive &= ~bit;
            continue;
          }
          alive &= ~bit;
          if (mr == MEDIA_END) continue;
          const float3 p = o4.xyz + ts * d;
          const float pl = o4.w + eta * ts;
          if (depth[l] == 0u && !accumulate) first_hit[pid[l]] = camera_first_hit(P, pl, d);
          float c[TOF_NBANDS];
          float4 so, sto;
          float3 wi;
          float npdf, fl;
          const uint push = medium_scatter(&sc, P, pixel[l], sample[l], gs, depth[l], p, d, pl, mm, eta, tpl, c, &so,
                                           &sto, &wi, &npdf, &fl);
          if (depth[l] == 0u && !accumulate) first_len[pid[l]] = fl;
          if (push & SHADE_SHADOW) {  // traced after the flights, in packets
            ++rays;
            ms_bits |= bit;
            ms_ox[l] = so.x; ms_oy[l] = so.y; ms_oz[l] = so.z; ms_len[l] = so.w;
            ms_dx[l] = sto.x; ms_dy[l] = sto.y; ms_dz[l] = sto.z;
            ms_med[l] = SHADOW_MEDIUM(sto.w);
            for (int b = 0; b < TOF_NBANDS; ++b) ms_c[b][l] = c[b];
          }
          if (push & SHADE_CONTINUE) {
            mpend |= bit;
            m_ox[l] = p.x; m_oy[l] = p.y; m_oz[l] = p.z;
            m_dx[l] = wi.x; m_dy[l] = wi.y; m_dz[l] = wi.z;
            m_len[l] = pl;
            for (int b = 0; b < TOF_NBANDS; ++b) m_tp[b][l] = tpl[b];
            m_depth[l] = depth[l] + 1u;
#ifdef TOF_MIS_STATE
            m_msx[l] = npdf;
#endif
          }
        }
        todo = crossed;
        if (crossed != 0u) {
          pkf ct, cu, cv;
          pku cref;
          lanes_packet(&r, crossed, ox, oy, oz, dx, dy, dz, (pkf)(INFINITY));
          bvh_traverse_packet(&sc, &r, crossed, false, &ct, &cref, &cu, &cv, tv, stack_node, stack_t);
          const pki cm = pk_mask(crossed);
          t = select(t, ct, cm); hu = select(hu, cu, cm); hv = select(hv, cv, cm);
          ref = select(ref, cref, BVH_PK_CAT(as_uint, BVH_PACKET)(cm));
        }
      }
      if (ms_bits != 0u) {
        const uint seen = ms_bits & ~lanes_shadow_media(&sc, P, ms_bits, ms_ox, ms_oy, ms_oz, ms_dx, ms_dy, ms_dz,
                                                         ms_med, gs_lo, gs_hi, depth, ms_c, stack_node, stack_t);
        for (uint lm = seen; lm != 0u; lm &= lm - 1u) {
          const uint l = 31 - clz(lm & (0u - lm));
          float c[TOF_NBANDS];
          for (int b = 0; b < TOF_NBANDS; ++b) c[b] = ms_c[b][l];
          if (accumulate)
            lanes_bin(P, hist, hist_outside, binsize, nbins, plp[l], ms_len[l], record_value(c, 1.0f), &fx_errors);
          else
            record_write(P, radiance, rec_len, rec_val, pid[l], REC_SLOT_LIGHT(depth[l]), ms_len[l], c, 1.0f);
        }
      }
    }
#endif
    // The interactions, lane by lane (gathers): point, its error bound,
    // geometric and shading normals, the material's reflectance.
    pkf px = 0.0f, py = 0.0f, pz = 0.0f, ex = 0.0f, ey = 0.0f, ez = 0.0f, gx = 0.0f, gy = 0.0f, gz = 1.0f;
    pkf nx = 0.0f, ny = 0.0f, nz = 1.0f, wd = 0.0f;  // lanes without a hit keep these (masked off)
#ifdef TOF_LANES_SCALAR_LOBES
    // The glossy lobe's weight (lanes with one take the scalar evaluators)
    // and each lane's material.
    pkf wg = 0.0f;
    int mat_a[BVH_PACKET];
    // Textured lanes (bit l): their textured bits (material_at's) and Ks.
    uint tex_lanes = 0u, tex_a[BVH_PACKET];
    pkf ks[TOF_NBANDS];
#endif
    pkf kd[TOF_NBANDS];
    for (int b = 0; b < TOF_NBANDS; ++b) kd[b] = (pkf)(0.0f);
    // Flat triangles (no shading normals) are interpolated below in lanes
    // from the traversal's vertices (lanes_flat_hit); other hits take interaction_at.
    pkf flip = 1.0f;  // SURF_REVERSE_ORIENTATION
    int area[BVH_PACKET];  // the surface's area light, -1 for none
    // Over the set bits of the lanes with a hit (escaped paths end, below):
    // a test of each lane's bits and ref mispredicted as often as the lanes'
    // fates vary.
    const uint live = alive & ~pk_bits(BVH_PK_CAT(as_int, BVH_PACKET)(ref) == (pki)(-1));
    uint flat = 0u, black = 0u, scalar = live;
    uint full = 0u;  // the lanes shade_vertex shades (MATM_LANES_SCALAR)
#if defined(TOF_LANES_GATHER) && defined(TOF_HAS_TRIANGLES)
    // Flat triangles by vector gathers where the target has them (AVX-512):
    // the loop below's loads for those lanes (the triangle's surface, the
    // surface's flags, area light and material, the material's Lambert
    // weight and reflectance), the same values, 16 lanes at a time. A
    // gather costs about 18 ns on this project's Xeon, so values the lanes
    // share (one surface, one material: a packet's camera rays, most ToF
    // scenes' walls) are read once and broadcast instead.
    {
      const uint tri = live & pk_bits(BVH_PK_CAT(as_int, BVH_PACKET)(ref >> PRIM_KIND_SHIFT) == (pki)(PRIM_TRIANGLE));
      if (tri != 0u) {
        const pki tw = BVH_PK_CAT(as_int, BVH_PACKET)(ref & PRIM_INDEX_MASK) * LANES_WORDS(TriIndex);
        const pki si = lanes_gather_i(sc.tris, tw + LANES_FIELD(TriIndex, surface), tri);
        int s0;
        const bool one_surface = lanes_uniform(si, tri, &s0);
        pki sflags, sarea, smat;
        if (one_surface) {
          __global const SurfaceInfo* S = &sc.surfaces[s0];
          sflags = (pki)((int)S->flags);
          sarea = (pki)(S->area_light);
          smat = (pki)((int)S->material);
        } else {
          const pki sw = si * LANES_WORDS(SurfaceInfo);
          sflags = lanes_gather_i(sc.surfaces, sw + LANES_FIELD(SurfaceInfo, flags), tri);
          sarea = lanes_gather_i(sc.surfaces, sw + LANES_FIELD(SurfaceInfo, area_light), tri);
          smat = lanes_gather_i(sc.surfaces, sw + LANES_FIELD(SurfaceInfo, material), tri);
        }
        flat = tri & pk_bits((sflags & (pki)(SURF_HAS_NORMALS)) == (pki)(0));
#ifdef TOF_HAS_TEXTURES
        // Textured materials take the loop below (their shading point's uv).
        for (uint lm = flat; lm != 0u; lm &= lm - 1u) {
          const uint l = 31 - clz(lm & (0u - lm));
          if (lanes_textured(&sc, (uint)smat[l])) flat &= ~(1u << l);
        }
#endif
#ifdef TOF_LANES_SCALAR_VERTEX
        // So do shade_vertex's lanes (classified there).
        for (uint lm = flat; lm != 0u; lm &= lm - 1u) {
          const uint l = 31 - clz(lm & (0u - lm));
          if (lanes_scalar(&sc, (uint)smat[l])) flat &= ~(1u << l);
        }
#endif
        if (flat != 0u) {
          const pki fm = pk_mask(flat);
          flip = select(flip, (pkf)(-1.0f), fm & ((sflags & (pki)(SURF_REVERSE_ORIENTATION)) != (pki)(0)));
          BVH_PK_CAT(vstore, BVH_PACKET)(sarea, 0, area);
          int m0 = (int)smat[0];
          if (one_surface || lanes_uniform(smat, flat, &m0)) {
            __global const Material* M = &sc.materials[m0];
            wd = (pkf)(M->lobe_weight[0]);
#ifdef TOF_LANES_SCALAR_LOBES
            wg = (pkf)(M->lobe_weight[1]);
#endif
            if (M->kd != TOF_NO_SPECTRUM)
              for (int b = 0; b < TOF_NBANDS; ++b) kd[b] = (pkf)(sc.spectra[M->kd + b]);
          } else {
            const pki mw = smat * LANES_WORDS(Material);
            wd = lanes_gather_f(sc.materials, mw + LANES_FIELD(Material, lobe_weight), flat);
#ifdef TOF_LANES_SCALAR_LOBES
            wg = lanes_gather_f(sc.materials, mw + (LANES_FIELD(Material, lobe_weight) + 1), flat);
#endif
            const pki kdi = lanes_gather_i(sc.materials, mw + LANES_FIELD(Material, kd), flat);
            const uint with_kd = flat & pk_bits(kdi != (pki)(TOF_NO_SPECTRUM));
            if (with_kd != 0u)
              for (int b = 0; b < TOF_NBANDS; ++b) kd[b] = lanes_gather_f(sc.spectra, kdi + b, with_kd);
          }
          // A black material (no lobes) ends the path after its emission, as below.
#ifdef TOF_LANES_SCALAR_LOBES
          BVH_PK_CAT(vstore, BVH_PACKET)(smat, 0, mat_a);
          const uint lit_m = pk_bits((wd > 0.0f) | (wg > 0.0f));
#else
          const uint lit_m = pk_bits(wd > 0.0f);
#endif
          black |= flat & ~lit_m;
          if (!accumulate)
            for (uint lm = flat & lit_m & pk_bits(first_vertex); lm != 0u; lm &= lm - 1u) {
              const uint l = 31 - clz(lm & (0u - lm));
              first_hit[pid[l]] = camera_first_hit(P, plen[l] + t[l], (float3)(dx[l], dy[l], dz[l]));
            }
          scalar &= ~flat;
        }
      }
    }
#endif
    for (uint lm = scalar; lm != 0u; lm &= lm - 1u) {
      const uint l = 31 - clz(lm & (0u - lm));
#ifdef TOF_LANES_SCALAR_VERTEX
      {
        const uint idx = PRIM_INDEX(ref[l]);
        const uint s = PRIM_KIND(ref[l]) == PRIM_TRIANGLE ? sc.tris[idx].surface : sc.quadrics[idx].surface;
        if (lanes_scalar(&sc, sc.surfaces[s].material)) {
          full |= 1u << l;
          continue;
        }
      }
#endif
      float3 d = (float3)(dx[l], dy[l], dz[l]);
      uint surface = 0u;
      bool done = false;
#ifdef TOF_HAS_TRIANGLES
      if (PRIM_KIND(ref[l]) == PRIM_TRIANGLE) {
        TriIndex ti = sc.tris[PRIM_INDEX(ref[l])];
        uint flags = sc.surfaces[ti.surface].flags;
        if (!(flags & SURF_HAS_NORMALS) && !lanes_textured(&sc, sc.surfaces[ti.surface].material)) {  // its vertices: the traversal's
          if (flags & SURF_REVERSE_ORIENTATION) flip[l] = -1.0f;
          flat |= 1u << l;
          surface = ti.surface;
          done = true;
        }
      }
#endif
      Interaction it;  // set where !done (the lanes of textured materials among them)
      if (!done) {
        float3 o = (float3)(ox[l], oy[l], oz[l]);
        it = interaction_at(&sc, o, d, (float4)(t[l], as_float(ref[l]), hu[l], hv[l]));
        px[l] = it.p.x; py[l] = it.p.y; pz[l] = it.p.z;
        ex[l] = it.p_err.x; ey[l] = it.p_err.y; ez[l] = it.p_err.z;
        gx[l] = it.ng.x; gy[l] = it.ng.y; gz[l] = it.ng.z;
        nx[l] = it.ns.x; ny[l] = it.ns.y; nz[l] = it.ns.z;
        surface = it.surface;
      }
      area[l] = sc.surfaces[surface].area_light;
      const uint mi = sc.surfaces[surface].material;
      __global const Material* m = &sc.materials[mi];
      wd[l] = m->lobe_weight[0];
      if (m->kd != TOF_NO_SPECTRUM)
        for (int b = 0; b < TOF_NBANDS; ++b) kd[b][l] = sc.spectra[m->kd + b];
#ifdef TOF_LANES_SCALAR_LOBES
      wg[l] = m->lobe_weight[1];
      mat_a[l] = (int)mi;
#endif
#ifdef TOF_HAS_TEXTURES
      // A textured material (it is set: such lanes skip the flat triangles'
      // shortcut): material_at's reflectances and lobe weights at the hit
      // (the textured Kd and Ks, tex_apply's weights), as shade_path's.
      if (lanes_textured(&sc, mi)) {
        Rng rng = rng_make(P->seed, ((ulong)gs_hi[l] << 32) | gs_lo[l], 1u + depth[l] * 4u);
        ShadeMaterial sm;
        bool mixed;
        float mw[TOF_NBANDS];
        material_at(&sc, mi, (float4)(t[l], as_float(ref[l]), hu[l], hv[l]), &it, &rng, &sm, &mixed, mw);
        __global const float* spectra = sc.spectra;  // MAT_SPEC's
        wd[l] = sm.m.lobe_weight[0];
        if (sm.m.kd != TOF_NO_SPECTRUM)
          for (int b = 0; b < TOF_NBANDS; ++b) kd[b][l] = MAT_SPEC(&sm, MT_KD, kd, b);
#ifdef TOF_LANES_SCALAR_LOBES
        wg[l] = sm.m.lobe_weight[1];
        tex_lanes |= 1u << l;
        tex_a[l] = sm.textured;
        if (sm.m.ks != TOF_NO_SPECTRUM)
          for (int b = 0; b < TOF_NBANDS; ++b) ks[b][l] = MAT_SPEC(&sm, MT_KS, ks, b);
#endif
      }
#endif
      // A black material (no lobes) ends the path after its emission, as
      // shade_path's material_is_black, before the first hit is recorded.
#ifdef TOF_LANES_SCALAR_LOBES
      if (!(wd[l] > 0.0f) && !(wg[l] > 0.0f))
#else
      if (!(wd[l] > 0.0f))
#endif
        black |= 1u << l;
      else if (depth[l] == 0u && !accumulate)
        first_hit[pid[l]] = camera_first_hit(P, plen[l] + t[l], d);
    }
#ifdef TOF_HAS_INFINITE_LIGHT
    // An escaped specular ray (the camera's, or after a specular bounce)
    // sees the infinite light, as shade_path's escaped rays; with MIS so
    // does a ray a glossy or medium vertex sampled (its density in msx),
    // weighted against the light sample's density for that direction; other
    // escaped bounces see nothing (the light samples count the sky).
    if (P->infinite_light != TOF_NO_SPECTRUM) {
      uint sky = specl;
#ifdef TOF_HAS_MIS
      sky |= pk_bits(msx > 0.0f);
#endif
      for (uint lm = alive & ~live & sky; lm != 0u; lm &= lm - 1u) {
        const uint l = 31 - clz(lm & (0u - lm));
        __global const Light* IL = &sc.lights[P->infinite_light];
        const float3 w = (float3)(dx[l], dy[l], dz[l]);
        float w_sky = 1.0f;
#ifdef TOF_HAS_MIS
        if (!((specl >> l) & 1u)) w_sky = mis_power(msx[l], infinite_light_pdf(&sc, P->infinite_light, w));
#endif
        float texel[TOF_NBANDS];
        const bool mapped = infinite_light_texel(&sc, IL, w, texel);
        lanes_emission(P, accumulate, hist, hist_outside, binsize, nbins, radiance, rec_len, rec_val, sc.spectra, tp,
                       l, pid[l], plp[l], depth[l], plen[l], IL->spectrum, mapped ? texel : 0, w_sky, &fx_errors);
      }
    }
#endif
    alive = live & ~full;
    uint fpend = 0u, fcont = 0u;  // shade_vertex's lanes with a shadow ray or a next ray; with a next ray
#ifdef TOF_LANES_SCALAR_VERTEX
    // The lanes of other materials: shade_vertex lane by lane, the path's
    // state handed in and out (shade_path's vertex, with the same numbers);
    // its emission recorded here, its shadow ray traced in the packet below
    // and its next ray blended in at the end.
    uint f_shadow = 0u, f_cont = 0u, f_spec = 0u;
    pkf f_ox = 0.0f, f_oy = 0.0f, f_oz = 0.0f, f_dx = 0.0f, f_dy = 0.0f, f_dz = 1.0f, f_len = 0.0f;
    pkf f_sox = 0.0f, f_soy = 0.0f, f_soz = 0.0f, f_sdx = 0.0f, f_sdy = 0.0f, f_sdz = 0.0f, f_slen = 0.0f;
    pkf f_tp[TOF_NBANDS], f_c[TOF_NBANDS];
    for (int b = 0; b < TOF_NBANDS; ++b) f_tp[b] = f_c[b] = (pkf)(0.0f);
#ifdef TOF_MIS_STATE
    pkf f_msx = 0.0f, f_msy = 0.0f, f_msz = 1.0f;
#endif
#ifdef TOF_HAS_MEDIA
    pki f_med = (pki)(-1), f_smed = (pki)(-1);  // the next ray's and the shadow ray's media
#endif
    for (uint lm = full; lm != 0u; lm &= lm - 1u) {
      const uint l = 31 - clz(lm & (0u - lm));
      const uint bit = 1u << l;
      int ml = 0;  // the medium the ray crossed (TOF_HAS_MEDIA)
#ifdef TOF_HAS_MEDIA
      ml = med[l];
#endif
      float4 o4 = (float4)(ox[l], oy[l], oz[l], plen[l]);
      float4 d4 = (float4)(dx[l], dy[l], dz[l], RAY_W((specl & bit) != 0u, ml));
      float4 ms = (float4)(0.0f, 0.0f, 1.0f, 0.0f);
#ifdef TOF_MIS_STATE
      ms = (float4)(msx[l], msy[l], msz[l], 0.0f);
#endif
      float tpl[TOF_NBANDS];
      for (int b = 0; b < TOF_NBANDS; ++b) tpl[b] = tp[b][l];
      VertexOut vo;
      const uint v = shade_vertex(&sc, P, pid[l], pixel[l], sample[l], depth[l],
                                  (float4)(t[l], as_float(ref[l]), hu[l], hv[l]), &o4, &d4, tpl, &ms, ml,
                                  accumulate ? (__global float*)0 : first_len, first_hit, &vo);
#ifdef TOF_EMISSION_RECORDS
      if (v & SHADE_EMISSION) {
        if (accumulate)
          lanes_bin(P, hist, hist_outside, binsize, nbins, plp[l], vo.em_len, record_value(vo.em, vo.em_w), &fx_errors);
        else
          record_write(P, radiance, rec_len, rec_val, pid[l], REC_SLOT_EMISSION(depth[l]), vo.em_len, vo.em, vo.em_w);
      }
#endif
      if (v & SHADE_SHADOW) {
        f_shadow |= bit;
        f_sox[l] = vo.shadow_o.x; f_soy[l] = vo.shadow_o.y; f_soz[l] = vo.shadow_o.z;
        f_sdx[l] = vo.shadow_d.x; f_sdy[l] = vo.shadow_d.y; f_sdz[l] = vo.shadow_d.z;
        f_slen[l] = vo.shadow_o.w;
        for (int b = 0; b < TOF_NBANDS; ++b) f_c[b][l] = vo.shadow_l[b];
#ifdef TOF_HAS_MEDIA
        f_smed[l] = SHADOW_MEDIUM(vo.shadow_d.w);
#endif
      }
      if (v & SHADE_CONTINUE) {
        f_cont |= bit;
        if (RAY_SPECULAR(d4.w)) f_spec |= bit;
        f_ox[l] = o4.x; f_oy[l] = o4.y; f_oz[l] = o4.z; f_len[l] = o4.w;
        f_dx[l] = d4.x; f_dy[l] = d4.y; f_dz[l] = d4.z;
        for (int b = 0; b < TOF_NBANDS; ++b) f_tp[b][l] = tpl[b];
#ifdef TOF_MIS_STATE
        f_msx[l] = ms.x; f_msy[l] = ms.y; f_msz[l] = ms.z;
#endif
#ifdef TOF_HAS_MEDIA
        f_med[l] = RAY_MEDIUM(d4.w);
#endif
      }
    }
    fpend = f_shadow | f_cont;
    fcont = f_cont;
#endif
    if ((alive | fpend) == 0u) continue;
    if (flat != 0u) {
      // bvh_hit_surface and interaction_at for flat triangles: the
      // barycentric point and its error bound (tri_point), the unit
      // geometric normal, oriented, as the shading normal.
      const pki fm = pk_mask(flat);
      pkf3 h, he, g;
      lanes_flat_hit(tv, hu, hv, flip, &h, &he, &g);
      px = select(px, h.x, fm); py = select(py, h.y, fm); pz = select(pz, h.z, fm);
      ex = select(ex, he.x, fm); ey = select(ey, he.y, fm); ez = select(ez, he.z, fm);
      gx = select(gx, g.x, fm);
      gy = select(gy, g.y, fm);
      gz = select(gz, g.z, fm);
      nx = select(nx, gx, fm);
      ny = select(ny, gy, fm);
      nz = select(nz, gz, fm);
    }
#ifdef TOF_OPTICAL_LENGTH
    const pkf path_len = plen + msz * t;  // the medium the segment crossed: its optical length
#else
    const pkf path_len = plen + t;
#endif
    const pki past_cut = path_len >= P->path_cut_m;
    const pkf wox = -dx, woy = -dy, woz = -dz;

#ifdef TOF_EMISSION_RECORDS
    // An area light seen by a specular ray (the camera's, or after a
    // specular bounce) or, weighted, by a glossy vertex's BSDF ray (MIS): its
    // emission record, as shade_vertex's.
    uint see = alive & specl;
#ifdef TOF_HAS_MIS
    see |= alive & pk_bits(msx > 0.0f);
#endif
    for (uint lm = see; lm != 0u; lm &= lm - 1u) {
      const uint l = 31 - clz(lm & (0u - lm));
      if (area[l] < 0) continue;
      float4 ms = (float4)(0.0f, 0.0f, 1.0f, 0.0f);
#ifdef TOF_MIS_STATE
      ms = (float4)(msx[l], msy[l], msz[l], 0.0f);
#endif
      float w_em;
      if (!shade_emission_weight(&sc, area[l], ((specl >> l) & 1u) != 0u, ms,
                                 (float4)(t[l], as_float(ref[l]), hu[l], hv[l]), (float3)(gx[l], gy[l], gz[l]),
                                 (float3)(dx[l], dy[l], dz[l]), &w_em))
        continue;
      lanes_emission(P, accumulate, hist, hist_outside, binsize, nbins, radiance, rec_len, rec_val, sc.spectra, tp,
                     l, pid[l], plp[l], depth[l], path_len[l], sc.lights[area[l]].spectrum, 0, w_em, &fx_errors);
    }
#endif
    alive &= ~black;
    if ((alive | fpend) == 0u) continue;
    const pki in = pk_mask(alive);
    // The light sample (light_sample) and its value (bsdf_eval: Lambert on
    // the side of wo).
    pkf wix, wiy, wiz, seg, factor;  // direction, length added, G / pdf
    pkf tgx, tgy, tgz;               // the shadow ray's far end (lone light: its position)
    pki lit;
    pkf lsp[TOF_NBANDS];             // the light's spectrum
    pkf lband[TOF_NBANDS];           // light_sample_band: a light map's texel (1 without)
    for (int b = 0; b < TOF_NBANDS; ++b) lband[b] = (pkf)(1.0f);
    pkf tg_ex = 0.0f, tg_ey = 0.0f, tg_ez = 0.0f, tg_nx = 0.0f, tg_ny = 0.0f, tg_nz = 1.0f;  // offset_ray_target's
    if (lone) {
      pkf3 wi;
      pkf dist;
      lit = in & delta_light_connect_pk(L, pkf3_make(px, py, pz), p_select, &wi, &dist, &factor);
      wix = wi.x;
      wiy = wi.y;
      wiz = wi.z;
      seg = dist;
      tgx = (pkf)(lpx);
      tgy = (pkf)(lpy);
      tgz = (pkf)(lpz);
      for (int b = 0; b < TOF_NBANDS; ++b) lsp[b] = (pkf)(sc.spectra[L->spectrum + b]);
    } else {
      // sampler_next4 at LD_DIM_LIGHT(depth), or block 0 of the path's
      // stream 1 + 4 depth; none for a lone delta light (skipped).
      pkf ul0 = 0.0f, ul1 = 0.0f, ul2 = 0.0f, ul3 = 0.0f;
      if (light_numbers)
        lanes_sampler_next4(P, ld, pixel, sample, gs_lo, gs_hi, depth, LD_DIM_LIGHT(depth), 0u, &ul0, &ul1, &ul2,
                            &ul3);
      lit = (pki)(0);
      wix = wiy = wiz = seg = factor = tgx = tgy = tgz = 0.0f;
      for (int b = 0; b < TOF_NBANDS; ++b) lsp[b] = (pkf)(0.0f);
      uint rest = alive;  // the lanes for light_sample itself, lane by lane
#ifdef TOF_HAS_LIGHT_MAPS
      uint mapped = 0u;  // of those, the lanes whose sample has a light map's texel: its coefficients
      pkf tc[3] = {(pkf)(0.0f), (pkf)(0.0f), (pkf)(0.0f)}, tscale = (pkf)(0.0f);
#endif
#if defined(TOF_HAS_AREA_LIGHTS) && defined(TOF_HAS_TRIANGLES)
      if (P->num_lights >= 1u && P->num_lights <= LANES_MAX_LIGHTS)
        rest = lanes_area_light_sample(&sc, P, alive, px, py, pz, ul0, ul1, ul2, &lit, &wix, &wiy, &wiz, &seg,
                                       &factor, &tgx, &tgy, &tgz, &tg_ex, &tg_ey, &tg_ez, &tg_nx, &tg_ny, &tg_nz, lsp);
#endif
      for (uint lm = rest; lm != 0u; lm &= lm - 1u) {  // the set bits, as the gathers
        const uint l = 31 - clz(lm & (0u - lm));
        LightSample ls;
        if (!light_sample(&sc, P, (float3)(px[l], py[l], pz[l]), (float4)(ul0[l], ul1[l], ul2[l], ul3[l]), &ls))
          continue;
        lit[l] = -1;
        wix[l] = ls.wi.x; wiy[l] = ls.wi.y; wiz[l] = ls.wi.z;
        seg[l] = ls.seg_len;
        factor[l] = ls.factor;
        tgx[l] = ls.point.x; tgy[l] = ls.point.y; tgz[l] = ls.point.z;
        tg_ex[l] = ls.p_err.x; tg_ey[l] = ls.p_err.y; tg_ez[l] = ls.p_err.z;
        tg_nx[l] = ls.n.x; tg_ny[l] = ls.n.y; tg_nz[l] = ls.n.z;
        for (int b = 0; b < TOF_NBANDS; ++b) lsp[b][l] = sc.spectra[ls.spectrum + b];
#ifdef TOF_HAS_LIGHT_MAPS
        if (ls.has_tex) {
          mapped |= 1u << l;
          for (int k = 0; k < 3; ++k) tc[k][l] = ls.tex.c[k];
          tscale[l] = ls.tex.scale;
        }
#endif
      }
#ifdef TOF_HAS_LIGHT_MAPS
      if (mapped != 0u) lanes_texel_bands(sc.light_data, mapped, tc, tscale, lband);
#endif
    }
    pkf cos_o = nx * wox + ny * woy + nz * woz, cos_i = nx * wix + ny * wiy + nz * wiz;
    pki same_side = cos_o * cos_i > 0.0f;
    pkf w = fabs(cos_i) * factor;
#ifdef TOF_LANES_SCALAR_LOBES
    // Lanes with a glossy lobe: bsdf_eval itself, lane by lane (the
    // material's every lobe; no MIS here: with MIS such materials are
    // shade_vertex's, MATM_LANES_SCALAR).
    const uint glossy = alive & pk_bits(wg > 0.0f);
    const pki gm = pk_mask(glossy);
    pkf fg[TOF_NBANDS];
    for (int b = 0; b < TOF_NBANDS; ++b) fg[b] = (pkf)(0.0f);
    uint glossy_1 = glossy & pk_bits(lit);  // the lanes bsdf_eval takes
    // Metal and plastic lanes (MATM_LANES_TR, MATM_LANES_BLINN; untextured)
    // in vectors, a material at a time.
    for (uint todo = glossy_1 & ~tex_lanes; todo != 0u;) {
      int m0;
      const uint vm = lanes_next_material(mat_a, &todo, &m0);
      const uint mf = sc.materials[m0].mflags;
      if (!(mf & (MATM_LANES_TR | MATM_LANES_BLINN))) continue;
#ifdef TOF_HAS_MICROFACET
      if (mf & MATM_LANES_TR)
        lanes_tr_eval(&sc, &sc.materials[m0], pkf3_make(nx, ny, nz), pkf3_make(wox, woy, woz),
                      pkf3_make(wix, wiy, wiz), pk_mask(vm), fg);
      else
#endif
        lanes_blinn_eval(&sc, &sc.materials[m0], pkf3_make(nx, ny, nz), pkf3_make(wox, woy, woz),
                         pkf3_make(wix, wiy, wiz), pk_mask(vm), fg);
      glossy_1 &= ~vm;
    }
    for (uint lm = glossy_1; lm != 0u; lm &= lm - 1u) {
      const uint l = 31 - clz(lm & (0u - lm));
      ShadeMaterial sm;
      lanes_shade_material(&sc, &sm, mat_a[l], l, ((tex_lanes >> l) & 1u) ? tex_a[l] : 0u, kd, ks, wd, wg);
      float f[TOF_NBANDS];
      bsdf_eval(&sm, sc.spectra, material_lobes(&sm), (float3)(nx[l], ny[l], nz[l]), (float3)(wox[l], woy[l], woz[l]),
                (float3)(wix[l], wiy[l], wiz[l]), f);
      for (int b = 0; b < TOF_NBANDS; ++b) fg[b][l] = f[b];
    }
#endif
    pkf c[TOF_NBANDS];
    pkf sum = (pkf)(0.0f);
    for (int b = 0; b < TOF_NBANDS; ++b) {
      pkf f = select((pkf)(0.0f), kd[b] * TOF_INV_PI, same_side);
#ifdef TOF_LANES_SCALAR_LOBES
      f = select(f, fg[b], gm);
#endif
      c[b] = tp[b] * f * lsp[b] * lband[b] * w;
      sum += c[b];
    }
#ifdef TOF_OPTICAL_LENGTH
    const pkf light_len = path_len + msz * seg;  // the connection lies in the vertex's medium
#else
    const pkf light_len = path_len + seg;
#endif
    if (pk_any(first_vertex) && !accumulate)
      for (uint l = 0u; l < BVH_PACKET; ++l)
        if (((alive >> l) & 1u) && depth[l] == 0u) first_len[pid[l]] = lit[l] ? light_len[l] : path_len[l];
    uint shadow = pk_bits(lit & (sum > 0.0f));
    pkf shadow_len = light_len;
#ifdef TOF_LANES_SCALAR_VERTEX
    shadow |= f_shadow;
#endif
    const RayOffset_pk off = offset_frame_pk(pkf3_make(ex, ey, ez), pkf3_make(gx, gy, gz));  // both rays' origins
    const pkf3 pv = pkf3_make(px, py, pz);
    if (shadow != 0u) {
      const pkf3 so = offset_origin_pk(&off, pv, pkf3_make(wix, wiy, wiz));
      pkf sx = so.x, sy = so.y, sz = so.z;
      if (!lone) {  // offset_ray_target: an area light's point moved off its surface (none for p_err 0)
        const RayOffset_pk to = offset_frame_pk(pkf3_make(tg_ex, tg_ey, tg_ez), pkf3_make(tg_nx, tg_ny, tg_nz));
        const pkf3 tg = offset_origin_pk(&to, pkf3_make(tgx, tgy, tgz), pkf3_make(sx - tgx, sy - tgy, sz - tgz));
        tgx = tg.x;
        tgy = tg.y;
        tgz = tg.z;
      }
      pkf sdx = tgx - sx, sdy = tgy - sy, sdz = tgz - sz;
#ifdef TOF_LANES_SCALAR_VERTEX
      if (f_shadow != 0u) {  // shade_vertex's shadow rays and contributions
        const pki fm = pk_mask(f_shadow);
        sx = select(sx, f_sox, fm); sy = select(sy, f_soy, fm); sz = select(sz, f_soz, fm);
        sdx = select(sdx, f_sdx, fm); sdy = select(sdy, f_sdy, fm); sdz = select(sdz, f_sdz, fm);
        shadow_len = select(shadow_len, f_slen, fm);
        for (int b = 0; b < TOF_NBANDS; ++b) c[b] = select(c[b], f_c[b], fm);
      }
#endif
#ifdef TOF_HAS_MEDIA
      // Through media and interface surfaces in packets (lanes_shadow_media),
      // each lane from the medium on its shadow ray's side of the surface:
      // the transmittance multiplied into the lane's value.
      pki smed = med;
      for (uint lm = shadow; lm != 0u; lm &= lm - 1u) {
        const uint l = 31 - clz(lm & (0u - lm));
        smed[l] = medium_after_prim(&sc, ref[l], (float3)(gx[l], gy[l], gz[l]), (float3)(wix[l], wiy[l], wiz[l]), med[l]);
#ifdef TOF_LANES_SCALAR_VERTEX
        if ((f_shadow >> l) & 1u) smed[l] = f_smed[l];
#endif
      }
      const uint occ = lanes_shadow_media(&sc, P, shadow, sx, sy, sz, sdx, sdy, sdz, smed, gs_lo, gs_hi, depth, c,
                                          stack_node, stack_t);
#else
      lanes_packet(&r, shadow, sx, sy, sz, sdx, sdy, sdz, (pkf)(1.0f));
      uint occ = bvh_traverse_packet(&sc, &r, shadow, true, &t, &ref, &hu, &hv, 0, stack_node, stack_t);
#endif
      rays += popcount(shadow);
      const uint seen = shadow & ~occ;
      if (accumulate) {
        // The seen lanes' pixel, length and value stored once, then read
        // lane by lane over the set bits (picking lane l out of a vector
        // register stored it to the stack again for every lane).
        // The bins in lanes (histogram_bin_pk: the divisions in vector registers).
        uint lp_a[BVH_PACKET], bin_a[BVH_PACKET];
        float v_a[BVH_PACKET];
        BVH_PK_CAT(vstore, BVH_PACKET)(plp, 0, lp_a);
        BVH_PK_CAT(vstore, BVH_PACKET)(histogram_bin_pk(P, shadow_len, binsize, nbins), 0, bin_a);
        BVH_PK_CAT(vstore, BVH_PACKET)(record_value_pk(c, 1.0f), 0, v_a);
        for (uint m = seen; m != 0u; m &= m - 1u) {
          const uint l = 31 - clz(m & (0u - m));
          lanes_bin_at(hist, hist_outside, nbins, lp_a[l], bin_a[l], v_a[l], &fx_errors);
        }
      } else {
        for (uint l = 0u; l < BVH_PACKET; ++l) {
          if (!((seen >> l) & 1u)) continue;
          float cl[TOF_NBANDS];
          for (int b = 0; b < TOF_NBANDS; ++b) cl[b] = c[b][l];
          record_write(P, radiance, rec_len, rec_val, pid[l], REC_SLOT_LIGHT(depth[l]), shadow_len[l], cl, 1.0f);
        }
      }
    }

    // The next bounce (bsdf_sample, the Lambertian lobe).
    alive &= ~pk_bits(past_cut | (depth + 1u >= (pku)(P->max_depth)));
    if ((alive | fcont) == 0u) continue;
    pkf u0, u1, u2, u3;
    lanes_sampler_next4(P, ld, pixel, sample, gs_lo, gs_hi, depth, LD_DIM_BSDF(depth), 1u, &u0, &u1, &u2, &u3);
    pki flipn = cos_o < 0.0f;  // dot(n, wo) < 0: nf = -n
    const pkf3 nf = pkf3_make(select(nx, -nx, flipn), select(ny, -ny, flipn), select(nz, -nz, flipn));
    pkf3 nw = lambert_sample_pk(nf, u0, u1);
    pkf nwx = nw.x, nwy = nw.y, nwz = nw.z;
    // bsdf_eval at the new direction: Lambert's f and the lobe's pdf.
    pkf co = nx * wox + ny * woy + nz * woz, ci = nx * nwx + ny * nwy + nz * nwz;
    pki ok = (co * ci > 0.0f) & (u2 < wd);
    pkf pdf = lambert_pdf_pk(wd, fabs(ci));
    ok &= pdf > 0.0f;
    pkf cabs = fabs(ci);
    pkf weight[TOF_NBANDS];
    for (int b = 0; b < TOF_NBANDS; ++b) weight[b] = kd[b] * TOF_INV_PI * cabs / pdf;
#ifdef TOF_LANES_SCALAR_LOBES
    // Lanes with a glossy lobe: bsdf_sample itself, lane by lane, with the
    // same numbers (its lobe choice by u2, Russian roulette below by u3).
    {
      const uint gl = alive & pk_bits(wg > 0.0f);
      uint gok = 0u, gl_1 = gl;  // gl_1: the lanes bsdf_sample takes
      // Metal and plastic lanes: bsdf_sample's Lambert or glossy direction
      // (the lobe chosen by u2), then bsdf_eval at it, in vectors, a
      // material at a time.
      for (uint todo = gl & ~tex_lanes; todo != 0u;) {
        int m0;
        const uint vm = lanes_next_material(mat_a, &todo, &m0);
        const uint mf = sc.materials[m0].mflags;
        if (!(mf & (MATM_LANES_TR | MATM_LANES_BLINN))) continue;
        __global const Material* M = &sc.materials[m0];
        const pkf3 n = pkf3_make(nx, ny, nz), wo = pkf3_make(wox, woy, woz);
        pkf3 wi;
        pkf f[TOF_NBANDS], pdf_m;
        pki okm;
        if (mf & MATM_LANES_BLINN) {  // bsdf_sample's pbrt-v2 lobes
          const pkf sg = select((pkf)(1.0f), (pkf)(-1.0f), L_DOT3(n, wo) < 0.0f);
          const pkf3 nf = pkf3_make(sg * n.x, sg * n.y, sg * n.z);
          pkf3 t, b;
          make_frame_pk(nf, &t, &b);
          // The Blinn half vector: cos_h = u0^(1 / (e + 1)), phi = 2 pi u1.
          const float e = M->exponent;
          const pkf cos_h = pow(u0, (pkf)(1.0f / (e + 1.0f)));
          const pkf sin_h = sqrt(fmax((pkf)(0.0f), 1.0f - cos_h * cos_h));
          pkf cp, sp;
          cos_sin_2pi_pk(u1, &cp, &sp);
          pkf3 wh = pkf3_make(sin_h * cp * t.x + sin_h * sp * b.x + cos_h * nf.x,
                              sin_h * cp * t.y + sin_h * sp * b.y + cos_h * nf.y,
                              sin_h * cp * t.z + sin_h * sp * b.z + cos_h * nf.z);
          const pkf hs = select((pkf)(1.0f), (pkf)(-1.0f), L_DOT3(wo, wh) < 0.0f);
          wh = pkf3_make(hs * wh.x, hs * wh.y, hs * wh.z);
          const pkf oh = L_DOT3(wo, wh);
          wi = pkf3_make(2.0f * oh * wh.x - wo.x, 2.0f * oh * wh.y - wo.y, 2.0f * oh * wh.z - wo.z);
          if (M->lobe_weight[0] > 0.0f) {  // plastic, uber: some lanes take the Lambertian lobe
            const pki diffuse = u2 < (pkf)(M->lobe_weight[0]);
            const pkf3 ld = frame_to_world_pk(cosine_hemisphere_pk(u0, u1), t, b, nf);
            wi = pkf3_make(select(wi.x, ld.x, diffuse), select(wi.y, ld.y, diffuse), select(wi.z, ld.z, diffuse));
          }
          pdf_m = lanes_blinn_eval(&sc, M, n, wo, wi, pk_mask(vm), f);
          okm = pdf_m > 0.0f;
        } else {  // bsdf_sample_tr's
          pkf3 t, b;
          make_frame_pk(n, &t, &b);
          const pkf3 o = lanes_local(wo, t, b, n);
          const pkf sg = select((pkf)(1.0f), (pkf)(-1.0f), o.z < 0.0f);
          const pkf a = (pkf)(M->alpha_u);
          pkf3 wh = tr_sample_visible_exact_pk(pkf3_make(sg * o.x, sg * o.y, sg * o.z), a, a, u0, u1);
          wh = pkf3_make(sg * wh.x, sg * wh.y, sg * wh.z);
          const pkf oh = L_DOT3(o, wh);
          pki diffuse = (pki)(0);
          pkf3 ld = pkf3_make((pkf)(0.0f), (pkf)(0.0f), (pkf)(1.0f));
          if (M->lobe_weight[0] > 0.0f) {  // plastic: some lanes take the Lambertian lobe
            diffuse = u2 < (pkf)(M->lobe_weight[0]);
            ld = cosine_hemisphere_pk(u0, u1);
          }
          const pkf lx = select(2.0f * oh * wh.x - o.x, ld.x, diffuse), ly = select(2.0f * oh * wh.y - o.y, ld.y, diffuse),
                    lz = select(2.0f * oh * wh.z - o.z, sg * ld.z, diffuse);
          wi = pkf3_make(lx * t.x + ly * b.x + lz * n.x, lx * t.y + ly * b.y + lz * n.y, lx * t.z + ly * b.z + lz * n.z);
          pdf_m = lanes_tr_eval(&sc, M, n, wo, wi, pk_mask(vm), f);
          okm = (o.z != 0.0f) & (diffuse | ((oh > 0.0f) & (lz * o.z > 0.0f))) & (pdf_m > 0.0f);
        }
        const pkf ci = fabs(L_DOT3(n, wi));
        const pki sel = pk_mask(vm);
        for (int k = 0; k < TOF_NBANDS; ++k) weight[k] = select(weight[k], f[k] * ci / pdf_m, sel);
        nwx = select(nwx, wi.x, sel);
        nwy = select(nwy, wi.y, sel);
        nwz = select(nwz, wi.z, sel);
        gok |= vm & pk_bits(okm);
        gl_1 &= ~vm;
      }
      for (uint lm = gl_1; lm != 0u; lm &= lm - 1u) {
        const uint l = 31 - clz(lm & (0u - lm));
        ShadeMaterial sm;
        lanes_shade_material(&sc, &sm, mat_a[l], l, ((tex_lanes >> l) & 1u) ? tex_a[l] : 0u, kd, ks, wd, wg);
        float3 wi;
        float wl[TOF_NBANDS];
        bool spec;
        float pdf_l;
        if (!bsdf_sample(&sm, sc.spectra, material_lobes(&sm), (float3)(nx[l], ny[l], nz[l]),
                         (float3)(wox[l], woy[l], woz[l]), (float4)(u0[l], u1[l], u2[l], u3[l]), &wi, wl, &spec,
                         &pdf_l))
          continue;
        gok |= 1u << l;
        nwx[l] = wi.x;
        nwy[l] = wi.y;
        nwz[l] = wi.z;
        for (int b = 0; b < TOF_NBANDS; ++b) weight[b][l] = wl[b];
      }
      ok = select(ok, pk_mask(gok), pk_mask(gl));
      nw = pkf3_make(nwx, nwy, nwz);
    }
#endif
    pkf tmax = (pkf)(0.0f);
    for (int b = 0; b < TOF_NBANDS; ++b) {
      tp[b] = tp[b] * weight[b];
      tmax = fmax(tmax, tp[b]);
    }
    ok &= tmax > 0.0f;
    const pki rr = depth + 1u >= (pku)(P->rr_start_depth);
    if (pk_any(rr)) {
      pkf q = fmin((pkf)(1.0f), tmax);
      ok &= !(rr & (u3 >= q));
      for (int b = 0; b < TOF_NBANDS; ++b) tp[b] = select(tp[b], tp[b] / q, ok & rr);
    }
    alive &= pk_bits(ok);
#ifdef TOF_HAS_MEDIA
    for (uint lm = alive; lm != 0u; lm &= lm - 1u) {  // the next ray's medium
      const uint l = 31 - clz(lm & (0u - lm));
      med[l] = medium_after_prim(&sc, ref[l], (float3)(gx[l], gy[l], gz[l]), (float3)(nwx[l], nwy[l], nwz[l]), med[l]);
    }
#endif
    const pkf3 no = offset_origin_pk(&off, pv, nw);
    ox = no.x;
    oy = no.y;
    oz = no.z;
    dx = nwx;
    dy = nwy;
    dz = nwz;
    plen = path_len;
    depth += 1u;
    specl = 0u;  // a Lambertian or glossy bounce is not specular
#ifdef TOF_MIS_STATE
    msx = (pkf)(0.0f);  // nor, here, a glossy vertex's (MIS marks those materials MATM_LANES_SCALAR)
    msy = (pkf)(0.0f);  // msz stays: these vertices do not refract
#endif
#ifdef TOF_LANES_SCALAR_VERTEX
    if (f_cont != 0u) {  // shade_vertex's next rays
      const pki fm = pk_mask(f_cont);
      ox = select(ox, f_ox, fm); oy = select(oy, f_oy, fm); oz = select(oz, f_oz, fm);
      dx = select(dx, f_dx, fm); dy = select(dy, f_dy, fm); dz = select(dz, f_dz, fm);
      plen = select(plen, f_len, fm);
      for (int b = 0; b < TOF_NBANDS; ++b) tp[b] = select(tp[b], f_tp[b], fm);
#ifdef TOF_MIS_STATE
      msx = select(msx, f_msx, fm); msy = select(msy, f_msy, fm); msz = select(msz, f_msz, fm);
#endif
      specl = f_spec;
#ifdef TOF_HAS_MEDIA
      med = select(med, f_med, fm);
#endif
      alive |= f_cont;
    }
#endif
  }
  count_rays(counters, rays);
  fx_report(fx_err, fx_errors);
}
#endif
