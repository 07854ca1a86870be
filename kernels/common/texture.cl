// Textures at a hit (compiled in by TOF_HAS_TEXTURES): the surface
// parameterisation (u, v, dp/du, dp/dv, dn/du, dn/dv) of triangles and
// quadrics as pbrt-v2 defines it, mix-material selection and bump mapping
// (pbrt-v2 Material::Bump). The trees of kernels/shared/texture_types.h are
// evaluated by kernels/common/texture_eval.cl (pbrt-v2's Perlin noise and
// procedural textures, bilinear image lookups, RGB -> band upsampling).
//
// No ray differentials: mappings return no derivatives, so pbrt's
// antialiasing reduces to point sampling (checkerboard "closedform",
// FBm octave clamping, MIPMap level 0 = bilinear), and bump mapping uses
// pbrt's fallback du = dv = 0.01.
#ifndef TOF_TEXTURE_CL
#define TOF_TEXTURE_CL
// The texture code compiles only with TOF_HAS_TEXTURES; material_at (at
// the end) exists in every build.
#include "shared/texture_types.h"
#include "common/interaction.cl"
#include "common/material.cl"
#include "common/rng.cl"
#include "common/texture_eval.cl"
// The surface parameterisation serves textures and the frame of
// anisotropic lobes (ShadeMaterial.tangent).
#if defined(TOF_HAS_TEXTURES) || defined(TOF_HAS_ANISOTROPIC)

// --- surface parameterisation -------------------------------------------------

// pbrt-v2's (u, v): triangles interpolate the mesh's uv (default (0,0),
// (1,0), (1,1)); quadrics u = phi / phimax, sphere v = (theta - theta_min) /
// (theta_max - theta_min), cylinder v = (z - zmin) / (zmax - zmin), disk
// v = (radius - r) / (radius - inner_radius). With interpolated normals the
// derivatives are pbrt's shading frame: dpdu, dpdv unit and orthogonal to ns.
inline TexSurface tex_surface(const Scene* g, float4 h, const Interaction* it) {
  TexSurface s;
  s.p = it->p;
  s.dndu = (float3)(0.0f);
  s.dndv = (float3)(0.0f);
  uint ref = as_uint(h.y), idx = PRIM_INDEX(ref), kind = PRIM_KIND(ref);
  if (kind == PRIM_TRIANGLE) {
    TriIndex t = g->tris[idx];
    float3 p0 = g->positions[t.v[0]].xyz, p1 = g->positions[t.v[1]].xyz, p2 = g->positions[t.v[2]].xyz;
    uint flags = g->surfaces[t.surface].flags;
    float2 uv0 = (float2)(0.0f, 0.0f), uv1 = (float2)(1.0f, 0.0f), uv2 = (float2)(1.0f, 1.0f);
    if (flags & SURF_HAS_UV) {
      uv0 = g->uvs[t.v[0]];
      uv1 = g->uvs[t.v[1]];
      uv2 = g->uvs[t.v[2]];
    }
    float b1 = h.z, b2 = h.w, b0 = 1.0f - b1 - b2;
    float2 uv = b0 * uv0 + b1 * uv1 + b2 * uv2;
    s.u = uv.x;
    s.v = uv.y;
    float du02 = uv0.x - uv2.x, du12 = uv1.x - uv2.x, dv02 = uv0.y - uv2.y, dv12 = uv1.y - uv2.y;
    float3 dp02 = p0 - p2, dp12 = p1 - p2;
    float det = du02 * dv12 - dv02 * du12;
    if (det == 0.0f) {
      make_frame(it->ng, &s.dpdu, &s.dpdv);
    } else {
      float inv = 1.0f / det;
      s.dpdu = (dv12 * dp02 - dv02 * dp12) * inv;
      s.dpdv = (du02 * dp12 - du12 * dp02) * inv;
    }
    if (flags & SURF_HAS_NORMALS) {  // pbrt-v2 Triangle::GetShadingGeometry
      float3 ss = normalize(s.dpdu);
      float3 ts = cross(ss, it->ns);
      if (dot(ts, ts) > 0.0f) {
        ts = normalize(ts);
        ss = cross(ts, it->ns);
      } else {
        make_frame(it->ns, &ss, &ts);
      }
      s.dpdu = ss;
      s.dpdv = ts;
    }
    return s;
  }
  __global const Quadric* q = &g->quadrics[idx];
  float3 po = xform_point(q->world_to_object, it->p);
  float phi = h.z, pm = q->phimax, r = q->radius;
  float3 dpdu = (float3)(-pm * po.y, pm * po.x, 0.0f), dpdv, dndu = (float3)(0.0f), dndv = (float3)(0.0f);
  s.u = phi / pm;
  if (kind == PRIM_SPHERE) {
    float th = acos(clamp(po.z / r, -1.0f, 1.0f));
    float th0 = acos(clamp(q->zmin / r, -1.0f, 1.0f)), th1 = acos(clamp(q->zmax / r, -1.0f, 1.0f));
    s.v = (th - th0) / (th1 - th0);
    dpdv = (th1 - th0) * (float3)(po.z * cos(phi), po.z * sin(phi), -r * sin(th));
    dndu = dpdu / r;  // n = p / r on a sphere
    dndv = dpdv / r;
  } else if (kind == PRIM_CYLINDER) {
    s.v = (po.z - q->zmin) / (q->zmax - q->zmin);
    dpdv = (float3)(0.0f, 0.0f, q->zmax - q->zmin);
    dndu = dpdu / r;
  } else {  // disk
    float dist = length(po.xy);
    s.v = (r - dist) / (r - q->inner_radius);
    dpdv = dist > 0.0f ? (float3)(po.x, po.y, 0.0f) * ((q->inner_radius - r) / dist) : (float3)(0.0f);
  }
  s.dpdu = xform_vector(q->object_to_world, dpdu);
  s.dpdv = xform_vector(q->object_to_world, dpdv);
  s.dndu = xform_vector(q->object_to_world, dndu);
  s.dndv = xform_vector(q->object_to_world, dndv);
  return s;
}
#endif  // TOF_HAS_TEXTURES || TOF_HAS_ANISOTROPIC
#ifdef TOF_HAS_TEXTURES

// --- materials ----------------------------------------------------------------------

// Mix materials (pbrt-v2 MixMaterial: amount weights namedmaterial1,
// 1 - amount namedmaterial2): one of the two is chosen with probability
// p = mean band of amount, and the throughput takes amount / p (or
// (1 - amount) / (1 - p)) per band, which is unbiased for spectral amounts.
inline uint tex_resolve_mix(const Scene* sc, uint mi, const TexSurface* s, Rng* rng, float* w) {
  for (int b = 0; b < TOF_NBANDS; ++b) w[b] = 1.0f;
  for (int level = 0; level < TOF_MIX_DEPTH; ++level) {
    __global const MatTex* mt = &sc->mat_tex[mi];
    if (!(mt->flags & MATF_MIX)) break;
    float a[TOF_NBANDS];
    tex_eval(sc, (uint)mt->tex[MT_AMOUNT], s, a);
    float p = 0.0f;
    for (int b = 0; b < TOF_NBANDS; ++b) {
      a[b] = clamp(a[b], 0.0f, 1.0f);
      p += a[b];
    }
    p *= 1.0f / TOF_NBANDS;
    float u = rng_next4(rng).x;
    bool first = u < p;
    for (int b = 0; b < TOF_NBANDS; ++b) w[b] *= first ? a[b] / p : (1.0f - a[b]) / (1.0f - p);
    mi = mt->mix[first ? 0 : 1];
  }
  return mi;
}

// Substitutes the material's textured parameters at the hit, then bumps the
// shading normal (pbrt-v2 Material::Bump, du = dv = 0.01).
inline void tex_apply(const Scene* sc, ShadeMaterial* sm, __global const MatTex* mt, const TexSurface* s,
                      Interaction* it) {
  __global const float* spectra = sc->spectra;
  for (int k = 0; k < 4; ++k)
    if (mt->tex[k] >= 0) {
      tex_eval(sc, (uint)mt->tex[k], s, sm->tex[k]);
      sm->textured |= 1u << k;
    }
  if (mt->tex[MT_SIGMA] >= 0) {  // Oren-Nayar A, B from sigma in degrees
    float sg = tex_eval_float(sc, (uint)mt->tex[MT_SIGMA], s) * (TEX_PI / 180.0f);
    float s2 = sg * sg;
    sm->m.sigma_a = 1.0f - s2 / (2.0f * (s2 + 0.33f));
    sm->m.sigma_b = 0.45f * s2 / (s2 + 0.09f);
  }
#ifdef TOF_HAS_MICROFACET
  if (sm->m.distribution == MAT_DIST_TR) {  // pbrt-v3: uroughness / vroughness override roughness
    bool remap = (sm->m.mflags & MATM_REMAP) != 0u;
    if (mt->tex[MT_ROUGH] >= 0) {
      float r = fmax(tex_eval_float(sc, (uint)mt->tex[MT_ROUGH], s), 0.0f);
      sm->m.alpha_u = sm->m.alpha_v = remap ? roughness_to_alpha(r) : r;
    }
    if (mt->tex[MT_UROUGH] >= 0) {
      float r = fmax(tex_eval_float(sc, (uint)mt->tex[MT_UROUGH], s), 0.0f);
      sm->m.alpha_u = remap ? roughness_to_alpha(r) : r;
    }
    if (mt->tex[MT_VROUGH] >= 0) {
      float r = fmax(tex_eval_float(sc, (uint)mt->tex[MT_VROUGH], s), 0.0f);
      sm->m.alpha_v = remap ? roughness_to_alpha(r) : r;
    }
    sm->m.alpha_u = fmax(sm->m.alpha_u, 1e-4f);
    sm->m.alpha_v = fmax(sm->m.alpha_v, 1e-4f);
  } else
#endif
  {
    float rough = -1.0f;
    if (mt->tex[MT_ROUGH] >= 0) rough = tex_eval_float(sc, (uint)mt->tex[MT_ROUGH], s);
    if (mt->tex[MT_UROUGH] >= 0 && mt->tex[MT_VROUGH] >= 0)
      rough = 0.5f * (tex_eval_float(sc, (uint)mt->tex[MT_UROUGH], s) +
                      tex_eval_float(sc, (uint)mt->tex[MT_VROUGH], s));
    if (rough != -1.0f) sm->m.exponent = 1.0f / (rough > 0.0f ? rough : 1e-4f);
  }
  if (mt->tex[MT_ETA] >= 0) sm->m.eta = tex_eval_float(sc, (uint)mt->tex[MT_ETA], s);
  if (mt->tex[MT_OPACITY] >= 0) {
    float v[TOF_NBANDS], mean = 0.0f;
    tex_eval(sc, (uint)mt->tex[MT_OPACITY], s, v);
    for (int b = 0; b < TOF_NBANDS; ++b) mean += v[b];
    sm->m.opacity = clamp(mean * (1.0f / TOF_NBANDS), 0.0f, 1.0f);
  }
  // Lobe selection by mean albedo, as the host does for folded lobes
  // (disney keeps its own strategy weights: its colour is not a lobe's albedo).
#ifdef TOF_HAS_DISNEY
  if (sm->textured && sm->m.distribution != MAT_DIST_DISNEY) {
#else
  if (sm->textured) {
#endif
    uint offs[4] = {sm->m.kd, sm->m.ks, sm->m.kr, sm->m.kt};
    float w[4], sum = 0.0f;
    for (int k = 0; k < 4; ++k) {
      w[k] = 0.0f;
      if (offs[k] == TOF_NO_SPECTRUM) continue;
      for (int b = 0; b < TOF_NBANDS; ++b)
        w[k] += ((sm->textured >> k) & 1u) ? sm->tex[k][b] : spectra[offs[k] + b];
      w[k] = fmax(w[k], 0.0f);  // a negative texture value turns its lobe off
      sum += w[k];
    }
#ifdef TOF_HAS_MICROFACET
    if (sm->m.mflags & MATM_ROUGH_KT) {  // rough glass: kt is the glossy lobe's transmission
      sm->m.p_transmit = w[1] + w[3] > 0.0f ? w[3] / (w[1] + w[3]) : 0.0f;
      w[1] += w[3];
      w[3] = 0.0f;
    }
#endif
    for (int k = 0; k < 4; ++k) sm->m.lobe_weight[k] = sum > 0.0f ? w[k] / sum : 0.0f;
  }
  if (mt->tex[MT_BUMP] >= 0) {
    uint root = (uint)mt->tex[MT_BUMP];
    const float du = 0.01f, dv = 0.01f;
    TexSurface e = *s;
    e.p = s->p + du * s->dpdu;
    e.u = s->u + du;
    float u_disp = tex_eval_float(sc, root, &e);
    e.p = s->p + dv * s->dpdv;
    e.u = s->u;
    e.v = s->v + dv;
    float v_disp = tex_eval_float(sc, root, &e);
    float disp = tex_eval_float(sc, root, s);
    float3 n = it->ns;
    float3 dpdu = s->dpdu + (u_disp - disp) / du * n + disp * s->dndu;
    float3 dpdv = s->dpdv + (v_disp - disp) / dv * n + disp * s->dndv;
    float3 nb = cross(dpdu, dpdv);
    float l = length(nb);
    if (l > 0.0f) {
      nb /= l;
      // Displacement is along n, so the bumped normal lies on n's side
      // whichever way (u, v) winds; then pbrt faces it to the geometric normal.
      if (dot(nb, n) < 0.0f) nb = -nb;
      if (dot(nb, it->ng) < 0.0f) nb = -nb;
      it->ns = nb;
    }
  }
}
#endif  // TOF_HAS_TEXTURES

// The material at a hit, as tofpath's shade stage and tofbipath's subpath
// walk both take it: a mix material picks one of its two (*mixed set, the
// pick's per-band weight in mix_w, for the caller's throughput); textured
// parameters are evaluated at the hit and bump maps tilt it->ns. Without
// textures it is the material as flattened. Returns the index used.
inline uint material_at(const Scene* sc, uint mat_index, float4 h, Interaction* it, Rng* rng, ShadeMaterial* sm,
                        bool* mixed, float* mix_w) {
  *mixed = false;
#ifdef TOF_HAS_ANISOTROPIC
  sm->tangent = tex_surface(sc, h, it).dpdu;
#endif
#ifdef TOF_HAS_TEXTURES
  sm->textured = 0u;
  __global const MatTex* mt = &sc->mat_tex[mat_index];
  if (mt->flags != 0u) {
    TexSurface ts = tex_surface(sc, h, it);
    if (mt->flags & MATF_MIX) {
      mat_index = tex_resolve_mix(sc, mat_index, &ts, rng, mix_w);
      *mixed = true;
      mt = &sc->mat_tex[mat_index];
    }
    sm->m = sc->materials[mat_index];
    if (mt->flags & MATF_TEXTURED) tex_apply(sc, sm, mt, &ts, it);
    return mat_index;
  }
#endif
  sm->m = sc->materials[mat_index];
  return mat_index;
}
#endif  // TOF_TEXTURE_CL
