// Light sampling. Every light returns a point to connect to (so the record
// carries a real path length) and the geometric factor of that connection.
// Distant and infinite lights have no finite point: the connection segment is
// not counted in the path length (an unmodulated source at infinity, such as
// sunlight, adds to the bin of the camera-side length). Goniometric and
// projection lights are point lights scaled by an image texel; a mapped
// infinite light is importance-sampled by its texels (flatten_lights.cpp).
#ifndef TOF_LIGHT_CL
#define TOF_LIGHT_CL
#include "common/sampling.cl"
#include "common/scene.cl"
#include "shared/rgb_spectrum.h"
#include "common/xform.cl"
#include "common/ray_offset.cl"
#undef LW
#define LW 1
#include "common/lanes.h"
#include "common/light_lanes.cl"

// A texel's spectrum: scale * the sigmoid polynomial c times D65 (pbrt-v4's
// RGBIlluminantSpectrum; the upsampling block sits at the start of
// light_data, see flatten_lights.cpp and shared/rgb_spectrum.h).
typedef struct {
  float c[3];
  float scale;
} TexelSpec;

typedef struct {
  float3 point;     // where the shadow ray ends
  float3 n, p_err;  // area lights: the point's geometric normal and error bound (else 0: the ray ends at point)
  float3 wi;        // unit direction from p to the light
  float dist;       // |point - p|, the shadow ray's extent
  float seg_len;    // length added to the path (0 for lights at infinity)
  float factor;     // G / pdf (cosines at the light, 1/d^2, 1/pdf(area))
  uint spectrum;
#ifdef TOF_HAS_MIS
  float pdf_sa;     // solid-angle density of this sample with the light's selection (MIS); 0: a delta light
#endif
#ifdef TOF_HAS_LIGHT_MAPS
  bool has_tex;     // the light's spectrum is scaled by an image texel
  TexelSpec tex;
#endif
#ifdef TOF_HAS_NLOS
  float spot[TOF_NBANDS];  // Camera "nlos": the laser spot's f_w |cos| per band (common/nlos.cl)
#endif
} LightSample;

// Index of the first of n CDF entries > u (the last entry is exactly 1): the
// light picked by power (light_sample, tofbipath's light subpaths), an
// environment map's row and column.
inline uint cdf_find(__global const float* cdf, uint n, float u) {
  uint lo = 0, hi = n - 1u;
  while (lo < hi) {
    uint mid = (lo + hi) / 2u;
    if (cdf[mid] > u) hi = mid; else lo = mid + 1u;
  }
  return lo;
}

// The probability that cdf_find picks entry i.
inline float cdf_pick_probability(__global const float* cdf, uint i) {
  return cdf[i] - (i > 0u ? cdf[i - 1u] : 0.0f);
}

inline float3 tri_vertex(__global const float4* positions, uint i) {
  return positions[i].xyz;
}

#ifdef TOF_HAS_LIGHT_MAPS
inline TexelSpec texel_spec(__global const float* light_data, float3 rgb) {
  TexelSpec t;
#ifdef TOF_COLOR_RGB
  t.c[0] = rgb.x;  // --color rgb: the texel is the bands
  t.c[1] = rgb.y;
  t.c[2] = rgb.z;
  t.scale = 1.0f;
#else
  t.scale = rgbs_coeffs(light_data, rgb.x, rgb.y, rgb.z, 1, t.c);
#endif
  return t;
}

inline float texel_band(__global const float* light_data, const TexelSpec* t, int b) {
#ifdef TOF_COLOR_RGB
  return t->c[b];
#else
  return t->scale * rgbs_band(light_data, t->c, b, 1);
#endif
}

inline float3 map_xform(__global const float* m, float3 v) {
  return (float3)(m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
                  m[6] * v.x + m[7] * v.y + m[8] * v.z);
}

inline float3 map_texel(__global const float* hd, uint x, uint y) {
  uint w = (uint)hd[18];
  __global const float* t = hd + LIGHT_MAP_HEADER + 3u * (y * w + x);
  return (float3)(t[0], t[1], t[2]);
}

// Nearest texel at (s, t) in [0,1]^2.
inline float3 map_lookup(__global const float* hd, float s, float t) {
  uint w = (uint)hd[18], h = (uint)hd[19];
  uint x = min((uint)fmax(s * (float)w, 0.0f), w - 1u);
  uint y = min((uint)fmax(t * (float)h, 0.0f), h - 1u);
  return map_texel(hd, x, y);
}

// Spherical (s, t) of a light-frame unit direction: phi / 2pi, theta / pi.
inline float2 map_spherical_st(float3 w) {
  float phi = atan2(w.y, w.x);
  if (phi < 0.0f) phi += 2.0f * TOF_PI;
  float theta = acos(clamp(w.z, -1.0f, 1.0f));
  return (float2)(phi * (0.5f * TOF_INV_PI), theta * TOF_INV_PI);
}

// The environment map's radiance scale (RGB) seen along world direction d.
inline float3 envmap_rgb(__global const float* hd, float3 d) {
  float3 w = normalize(map_xform(hd, d));
  float2 st = map_spherical_st(w);
  return map_lookup(hd, st.x, st.y);
}
#endif

// Delta lights with an image: the texel for the direction light -> p (wl),
// false where the light sends nothing.
#ifdef TOF_HAS_LIGHT_MAPS
inline bool delta_map_texel(__global const Light* L, __global const float* light_data, float3 wl_world,
                            LightSample* ls) {
  __global const float* hd = light_data + L->data;
  float3 w = normalize(map_xform(hd, wl_world));
  float2 st;
  if (L->type == LIGHT_GONIOMETRIC) {
    st = map_spherical_st((float3)(w.x, w.z, w.y));  // pbrt-v2 swaps y and z
  } else {
    if (w.z < 1e-3f) return false;  // pbrt's hither plane
    float inv_tan = hd[22], x0 = hd[20], y0 = hd[21];
    float px = w.x / w.z * inv_tan, py = w.y / w.z * inv_tan;
    if (px < x0 || px > -x0 || py < y0 || py > -y0) return false;
    st = (float2)((px - x0) / (-2.0f * x0), (py - y0) / (-2.0f * y0));
  }
  ls->has_tex = hd[18] > 0.0f;
  if (!ls->has_tex) return true;
  float3 rgb = map_lookup(hd, st.x, st.y);
  if (rgb.x <= 0.0f && rgb.y <= 0.0f && rgb.z <= 0.0f) return false;
  ls->tex = texel_spec(light_data, rgb);
  return true;
}
#endif

// Band b of what a light sample's spectrum is multiplied by (1 without a map).
inline float light_sample_band(const LightSample* ls, __global const float* light_data, int b) {
#ifdef TOF_HAS_NLOS
  return ls->spot[b];
#endif
#ifdef TOF_HAS_LIGHT_MAPS
  if (ls->has_tex) return texel_band(light_data, &ls->tex, b);
#endif
  return 1.0f;
}

// The triangle of area light L (its primitive is one): the vertices and the
// unit normal, oriented as the surface is (area_light_point's, and the lanes
// kernel's once a light for the lanes that pick it).
inline float3 area_light_triangle(const Scene* sc, __global const Light* L, float3* p0, float3* p1, float3* p2) {
  const TriIndex t = sc->tris[PRIM_INDEX(L->prim)];
  *p0 = tri_vertex(sc->positions, t.v[0]);
  *p1 = tri_vertex(sc->positions, t.v[1]);
  *p2 = tri_vertex(sc->positions, t.v[2]);
  const float3 n = normalize(cross(*p1 - *p0, *p2 - *p0));
  return (sc->surfaces[t.surface].flags & SURF_REVERSE_ORIENTATION) ? -n : n;
}

// A uniform point on an area light's primitive (light_sample and tofbipath's
// light subpaths draw it the same way), its oriented unit normal, and the
// factor between world and stored area (Light.area holds A_object |det M|
// for quadrics; dA_world = |det M| |M^-T n| dA_object).
inline void area_light_point(const Scene* sc, __global const Light* L, float2 u, float3* lp_out, float3* ln_out,
                             float* area_scale_out, float3* err_out) {
  uint kind = PRIM_KIND(L->prim), idx = PRIM_INDEX(L->prim);
  float3 lp, ln;
  float area_scale = 1.0f;
  if (kind == PRIM_TRIANGLE) {
    float3 p0, p1, p2;
    ln = area_light_triangle(sc, L, &p0, &p1, &p2);
    tri_uniform_point_1(u.x, u.y, p0, p1, p2, &lp, err_out);
  } else {
    // Uniform in object-space area over the partial shape (phi <= phimax,
    // zmin <= z <= zmax, inner_radius <= r); a sphere zone's area is linear
    // in z (Archimedes), so z is uniform on spheres too.
    __global const Quadric* q = &sc->quadrics[idx];
    float3 po, no;
    float phi = u.y * q->phimax;
    if (kind == PRIM_SPHERE) {
      float z = q->zmax - u.x * (q->zmax - q->zmin);
      float rr = sqrt(fmax(0.0f, q->radius * q->radius - z * z));
      po = (float3)(rr * cos(phi), rr * sin(phi), z);
      no = po / q->radius;
    } else if (kind == PRIM_CYLINDER) {
      float z = q->zmin + u.x * (q->zmax - q->zmin);
      no = (float3)(cos(phi), sin(phi), 0.0f);
      po = (float3)(q->radius * no.x, q->radius * no.y, z);
    } else if (q->inner_radius <= 0.0f && q->phimax >= 2.0f * TOF_PI) {  // full disk
      float2 dd = concentric_disk((float2)(u.x, u.y)) * q->radius;
      po = (float3)(dd.x, dd.y, q->zmin);
      no = (float3)(0.0f, 0.0f, 1.0f);
    } else {  // partial disk
      float ri = q->inner_radius;
      float rr = sqrt(ri * ri + u.x * (q->radius * q->radius - ri * ri));
      po = (float3)(rr * cos(phi), rr * sin(phi), q->zmin);
      no = (float3)(0.0f, 0.0f, 1.0f);
    }
    __global const float* m = q->object_to_world;
    // cos/sin and sqrt of the sample: a few ulps of the object-space point.
    *err_out = xform_point_error(m, po, TOF_GAMMA(8) * fabs(po));
    lp = xform_point_madd(m, po);
    ln = xform_normal(q->world_to_object, no);  // normals: the inverse transpose
    // dA_world = |det M| |M^-T n| dA_object: Light.area holds A_object |det M|.
    area_scale = length(ln);
    ln /= area_scale;
    if (sc->surfaces[q->surface].flags & SURF_REVERSE_ORIENTATION) ln = -ln;
  }
  *lp_out = lp;
  *ln_out = ln;
  *area_scale_out = area_scale;
}

// World-space area density of area_light_point's uniform sampling at a point
// of the light with unit geometric normal n (quadrics: the object-space
// density times |M^-T n_object|, which is 1 / |M^T n|).
inline float area_light_pdf_pos(const Scene* sc, __global const Light* L, float3 n) {
  if (PRIM_KIND(L->prim) == PRIM_TRIANGLE) return 1.0f / L->area;
  __global const float* m = sc->quadrics[PRIM_INDEX(L->prim)].object_to_world;
  float3 mt = (float3)(m[0] * n.x + m[4] * n.y + m[8] * n.z, m[1] * n.x + m[5] * n.y + m[9] * n.z,
                       m[2] * n.x + m[6] * n.y + m[10] * n.z);
  return length(mt) / L->area;
}

#ifdef TOF_HAS_MIS
// The light of an emitting primitive hit: a surface's lights are one per
// primitive, in primitive order from SurfaceInfo.area_light (a quadric has
// one; a mesh's triangles are consecutive, flatten_shapes.cpp).
inline uint area_light_of_prim(const Scene* sc, int first_light, uint prim) {
  uint first = (uint)first_light;
  if (PRIM_KIND(prim) != PRIM_TRIANGLE) return first;
  return first + (PRIM_INDEX(prim) - PRIM_INDEX(sc->lights[first].prim));
}

// light_sample's solid-angle density at p of the point x (unit geometric
// normal ng, at distance dist along wi) of area light li, its selection
// included: what MIS weighs a BSDF-sampled ray that hits the light with.
inline float area_light_pdf(const Scene* sc, uint li, float3 ng, float3 wi, float dist) {
  __global const Light* L = &sc->lights[li];
  float cos_l = fabs(dot(ng, wi));
  if (!(cos_l > 0.0f)) return 0.0f;
  return cdf_pick_probability(sc->light_cdf, li) * area_light_pdf_pos(sc, L, ng) * dist * dist / cos_l;
}
#endif

#ifdef TOF_HAS_INFINITE_LIGHT
// What a ray escaping along d sees of the infinite light IL: its spectrum,
// times texel[b] where an environment map scales it (then true; false
// leaves texel unset). Escaped rays in shade_path and the lanes kernel.
inline bool infinite_light_texel(const Scene* sc, __global const Light* IL, float3 d, float* texel) {
#ifdef TOF_HAS_ENVMAP
  if (IL->data != 0u) {
    TexelSpec ts = texel_spec(sc->light_data, envmap_rgb(sc->light_data + IL->data, d));
    for (int b = 0; b < TOF_NBANDS; ++b) texel[b] = texel_band(sc->light_data, &ts, b);
    return true;
  }
#endif
  return false;
}
#endif

// Whether light_sample reads its numbers u: not when the scene's only light
// is a delta light (point, spot, goniometric, projection, distant), the
// usual ToF set-up of one illuminator at the camera.
inline bool light_sample_uses_numbers(const Scene* sc, __constant RenderParams* P) {
  if (P->num_lights != 1u) return true;
  uint t = sc->lights[0].type;
  return !(t == LIGHT_POINT || t == LIGHT_SPOT || t == LIGHT_GONIOMETRIC || t == LIGHT_PROJECTION ||
           t == LIGHT_DISTANT);
}

// Picks one of P->num_lights lights by power with u.z and samples it; false
// when it cannot reach p.
inline bool light_sample(const Scene* sc, __constant RenderParams* P, float3 p, float4 u, LightSample* ls) {
  __global const float* light_cdf = sc->light_cdf;
  __global const float* light_data = sc->light_data;
  const uint num_lights = P->num_lights;
  const float scene_radius = P->scene_radius;
  if (num_lights == 0) return false;
  uint li = cdf_find(light_cdf, num_lights, u.z);
  float p_select = cdf_pick_probability(light_cdf, li);
  if (p_select <= 0.0f) return false;
  __global const Light* L = &sc->lights[li];
  ls->spectrum = L->spectrum;
  ls->n = ls->p_err = (float3)(0.0f);
#ifdef TOF_HAS_LIGHT_MAPS
  ls->has_tex = false;
#endif
#ifdef TOF_HAS_MIS
  ls->pdf_sa = 0.0f;
#endif
  if (L->type == LIGHT_POINT || L->type == LIGHT_SPOT || L->type == LIGHT_GONIOMETRIC ||
      L->type == LIGHT_PROJECTION) {
    float dist, factor;
    if (!delta_light_connect_1(L, p, p_select, &ls->wi, &dist, &factor)) return false;
    ls->point = (float3)(L->pos[0], L->pos[1], L->pos[2]);
    ls->dist = dist;
    ls->seg_len = dist;
#ifdef TOF_HAS_LIGHT_MAPS
    if ((L->type == LIGHT_GONIOMETRIC || L->type == LIGHT_PROJECTION) &&
        !delta_map_texel(L, light_data, -ls->wi, ls))
      return false;
#endif
    ls->factor = factor;
    return true;
  }
  if (L->type == LIGHT_DISTANT) {
    float3 dir = (float3)(L->dir[0], L->dir[1], L->dir[2]);
    ls->wi = -dir;
    ls->dist = 2.0f * scene_radius;
    ls->point = p + ls->wi * ls->dist;
    ls->seg_len = 0.0f;
    ls->factor = 1.0f / p_select;
    return true;
  }
#ifdef TOF_HAS_INFINITE_LIGHT
  if (L->type == LIGHT_INFINITE) {
    float3 w;
    float inv_pdf = 4.0f * TOF_PI;
#ifdef TOF_HAS_ENVMAP
    if (L->data != 0u) {
      // pbrt's Distribution2D: a row by the marginal CDF, a column by the
      // row's CDF, uniform inside the texel; pdf(w) = pdf(s,t) / (2 pi^2 sin theta).
      __global const float* hd = light_data + L->data;
      uint mw = (uint)hd[18], mh = (uint)hd[19];
      __global const float* marg = hd + LIGHT_MAP_HEADER + 3u * mw * mh;
      uint y = cdf_find(marg, mh, u.y);
      float c0 = y > 0u ? marg[y - 1u] : 0.0f, py = marg[y] - c0;
      __global const float* cond = marg + mh + y * mw;
      uint x = cdf_find(cond, mw, u.x);
      float d0 = x > 0u ? cond[x - 1u] : 0.0f, px = cond[x] - d0;
      if (!(py > 0.0f) || !(px > 0.0f)) return false;
      float s = ((float)x + clamp((u.x - d0) / px, 0.0f, 1.0f)) / (float)mw;
      float t = ((float)y + clamp((u.y - c0) / py, 0.0f, 1.0f)) / (float)mh;
      float theta = t * TOF_PI, phi = s * 2.0f * TOF_PI;
      float st = sin(theta);
      if (!(st > 0.0f)) return false;
      float3 wl = (float3)(st * cos(phi), st * sin(phi), cos(theta));
      w = normalize(map_xform(hd + 9, wl));
      float pdf = px * py * (float)(mw * mh) / (2.0f * TOF_PI * TOF_PI * st);
      inv_pdf = 1.0f / pdf;
      float3 rgb = map_texel(hd, x, y);
      if (rgb.x <= 0.0f && rgb.y <= 0.0f && rgb.z <= 0.0f) return false;
      ls->has_tex = true;
      ls->tex = texel_spec(light_data, rgb);
    } else
#endif
    {
      w = uniform_sphere((float2)(u.x, u.y));
    }
    ls->wi = w;
    ls->dist = 2.0f * scene_radius;
    ls->point = p + w * ls->dist;
    ls->seg_len = 0.0f;
    ls->factor = inv_pdf / p_select;
#ifdef TOF_HAS_MIS
    ls->pdf_sa = p_select / inv_pdf;  // infinite_light_pdf's value for w
#endif
    return true;
  }
#endif
#ifdef TOF_HAS_AREA_LIGHTS
  // Area light: a uniform point on the primitive.
  float3 lp, ln, lerr;
  float area_scale;
  area_light_point(sc, L, (float2)(u.x, u.y), &lp, &ln, &area_scale, &lerr);
  float dist, d2, cos_l, factor;
  if (!area_light_connect_1(p, lp, ln, (L->flags & LIGHT_TWOSIDED) != 0u, L->area, area_scale, p_select, &ls->wi,
                            &dist, &d2, &cos_l, &factor))
    return false;
  ls->point = lp;
  ls->n = ln;
  ls->p_err = lerr;
  ls->dist = dist;
  ls->seg_len = dist;
  ls->factor = factor;
#ifdef TOF_HAS_MIS
  ls->pdf_sa = p_select * d2 / (cos_l * L->area * area_scale);  // area_light_pdf's value for this point
#endif
  return true;
#else
  return false;
#endif
}
#if defined(TOF_HAS_MIS) && defined(TOF_HAS_INFINITE_LIGHT)
// light_sample's solid-angle density of direction w for the infinite light
// li, its selection included (a mapped one: pbrt's Distribution2D pdf of the
// texel w falls in, over 2 pi^2 sin theta).
inline float infinite_light_pdf(const Scene* sc, uint li, float3 w) {
  __global const Light* L = &sc->lights[li];
  float p_select = cdf_pick_probability(sc->light_cdf, li);
#ifdef TOF_HAS_ENVMAP
  if (L->data != 0u) {
    __global const float* hd = sc->light_data + L->data;
    uint mw = (uint)hd[18], mh = (uint)hd[19];
    float3 wl = normalize(map_xform(hd, w));
    float sin_t = sqrt(fmax(0.0f, 1.0f - wl.z * wl.z));
    if (!(sin_t > 0.0f)) return 0.0f;
    float2 st = map_spherical_st(wl);
    uint x = min((uint)fmax(st.x * (float)mw, 0.0f), mw - 1u);
    uint y = min((uint)fmax(st.y * (float)mh, 0.0f), mh - 1u);
    __global const float* marg = hd + LIGHT_MAP_HEADER + 3u * mw * mh;
    float py = marg[y] - (y > 0u ? marg[y - 1u] : 0.0f);
    __global const float* cond = marg + mh + y * mw;
    float px = cond[x] - (x > 0u ? cond[x - 1u] : 0.0f);
    return p_select * px * py * (float)(mw * mh) / (2.0f * TOF_PI * TOF_PI * sin_t);
  }
#endif
  return p_select * 0.25f * TOF_INV_PI;
}
#endif
#endif
