// The texture evaluator (kernels/shared/texture_types.h trees at a surface
// point): pbrt-v2's Perlin noise and procedural textures, bilinear image
// lookups, RGB -> band upsampling (sigmoid polynomials). It reads only the
// scene's texture buffers (tex_nodes, tex_data, spectra of the Scene,
// common/scene.cl), nothing of the hit, the materials or the BVH, so both the shading (kernels/common/texture.cl:
// parameterisation, materials, bump mapping) and the alpha test inside
// traversal (kernels/common/alpha.cl) use it. Compiled in by
// TOF_HAS_TEXTURES or TOF_HAS_ALPHA; it is included unconditionally (the host's
// include expansion takes each file once, whatever the #if around it).
#ifndef TOF_TEXTURE_EVAL_CL
#define TOF_TEXTURE_EVAL_CL
#include "shared/rgb_spectrum.h"
#include "shared/texture_types.h"
#include "common/scene.cl"
#include "common/xform.cl"
#if defined(TOF_HAS_TEXTURES) || defined(TOF_HAS_ALPHA) || defined(TOF_HAS_ANISOTROPIC)
// --- surface parameterisation -------------------------------------------------

// What textures and bump mapping read at a hit: the point (recentred world),
// (u, v), and the shading-frame derivatives (also the frame of anisotropic
// lobes, common/texture.cl tex_surface).
typedef struct {
  float3 p;
  float u, v;
  float3 dpdu, dpdv, dndu, dndv;
} TexSurface;
#endif
#if defined(TOF_HAS_TEXTURES) || defined(TOF_HAS_ALPHA)

#ifndef TOF_TEX_STACK
#define TOF_TEX_STACK 8
#endif
#define TEX_PI 3.14159265358979323846f
#define TEX_INV_PI 0.31830988618379067154f
#define TEX_INV_TWO_PI 0.15915494309189533577f

// --- Perlin noise (pbrt-v2 core/texture.cpp) ------------------------------------

__constant int tex_noise_perm[256] = {TOF_NOISE_PERM};

// pbrt indexes a doubled table; & 255 reads the same entries.
inline float tex_grad(int x, int y, int z, float dx, float dy, float dz) {
  int h = tex_noise_perm[(tex_noise_perm[(tex_noise_perm[x & 255] + y) & 255] + z) & 255] & 15;
  float u = h < 8 || h == 12 || h == 13 ? dx : dy;
  float v = h < 4 || h == 12 || h == 13 ? dy : dz;
  return ((h & 1) ? -u : u) + ((h & 2) ? -v : v);
}
inline float tex_noise_weight(float t) {
  float t3 = t * t * t, t4 = t3 * t;
  return 6.0f * t4 * t - 15.0f * t4 + 10.0f * t3;
}
inline float tex_lerp(float t, float a, float b) { return (1.0f - t) * a + t * b; }

// The lattice repeats every 256 cells, so the cell is reduced modulo 256 in
// float (exact) before it becomes an int: pbrt's (int)floor(x) overflows once
// an FBm octave's lambda * P passes 2^31 (from about 32 octaves on), which
// made such textures NaN (black). Past 2^24 a float has no fraction, the point
// is a lattice point and the noise is 0, so extra octaves add nothing.
inline float tex_noise(float3 P) {
  if (!(fabs(P.x) <= FLT_MAX && fabs(P.y) <= FLT_MAX && fabs(P.z) <= FLT_MAX)) return 0.0f;
  float3 f = floor(P);
  float3 d = P - f;
  f -= 256.0f * floor(f * (1.0f / 256.0f));
  int ix = (int)f.x, iy = (int)f.y, iz = (int)f.z;
  float dx = d.x, dy = d.y, dz = d.z;
  ix &= 255;
  iy &= 255;
  iz &= 255;
  float w000 = tex_grad(ix, iy, iz, dx, dy, dz);
  float w100 = tex_grad(ix + 1, iy, iz, dx - 1, dy, dz);
  float w010 = tex_grad(ix, iy + 1, iz, dx, dy - 1, dz);
  float w110 = tex_grad(ix + 1, iy + 1, iz, dx - 1, dy - 1, dz);
  float w001 = tex_grad(ix, iy, iz + 1, dx, dy, dz - 1);
  float w101 = tex_grad(ix + 1, iy, iz + 1, dx - 1, dy, dz - 1);
  float w011 = tex_grad(ix, iy + 1, iz + 1, dx, dy - 1, dz - 1);
  float w111 = tex_grad(ix + 1, iy + 1, iz + 1, dx - 1, dy - 1, dz - 1);
  float wx = tex_noise_weight(dx), wy = tex_noise_weight(dy), wz = tex_noise_weight(dz);
  float x00 = tex_lerp(wx, w000, w100), x10 = tex_lerp(wx, w010, w110);
  float x01 = tex_lerp(wx, w001, w101), x11 = tex_lerp(wx, w011, w111);
  return tex_lerp(wz, tex_lerp(wy, x00, x10), tex_lerp(wy, x01, x11));
}

// FBm and Turbulence with zero differentials: all octaves, no partial one
// (pbrt's SmoothStep(.3, .7, 0) = 0 and its 0.2 tail term vanish).
inline float tex_fbm(float3 P, float omega, int octaves) {
  float sum = 0.0f, lambda = 1.0f, o = 1.0f;
  for (int i = 0; i < octaves; ++i) {
    sum += o * tex_noise(lambda * P);
    lambda *= 1.99f;
    o *= omega;
  }
  return sum;
}
inline float tex_turbulence(float3 P, float omega, int octaves) {
  float sum = 0.0f, lambda = 1.0f, o = 1.0f;
  for (int i = 0; i < octaves; ++i) {
    sum += o * fabs(tex_noise(lambda * P));
    lambda *= 1.99f;
    o *= omega;
  }
  return sum;
}

// --- RGB -> bands ---------------------------------------------------------------

// RGB reflectance -> bands: pbrt-v4's sigmoid-polynomial upsampling from
// the block at spectra[basis] (shared/rgb_spectrum.h; the host's constant
// colours come from the same code).
inline void tex_rgb_bands(__global const float* spectra, uint basis, float r, float g, float b,
                          float* out) {
#ifdef TOF_COLOR_RGB
  out[0] = r;  // --color rgb: the three bands are R, G, B
  out[1] = g;
  out[2] = b;
  return;
#endif
  __global const float* blk = spectra + basis;
  float c[3];
  float scale = rgbs_coeffs(blk, r, g, b, 0, c);
  for (int i = 0; i < TOF_NBANDS; ++i) out[i] = scale * rgbs_band(blk, c, i, 0);
}

// --- mappings and lookups ---------------------------------------------------------

inline float2 tex_map2d(__global const TexNode* n, const TexSurface* s) {
  if (n->mapping == TMAP_UV) return (float2)(n->map[0] * s->u + n->map[2], n->map[1] * s->v + n->map[3]);
  if (n->mapping == TMAP_PLANAR) {
    float3 vs = (float3)(n->map[0], n->map[1], n->map[2]), vt = (float3)(n->map[4], n->map[5], n->map[6]);
    return (float2)(n->map[3] + dot(s->p, vs), n->map[7] + dot(s->p, vt));
  }
  float3 q = normalize(xform_point(n->xform, s->p));
  if (n->mapping == TMAP_SPHERICAL) {
    float phi = atan2(q.y, q.x);
    if (phi < 0.0f) phi += 2.0f * TEX_PI;
    return (float2)(acos(clamp(q.z, -1.0f, 1.0f)) * TEX_INV_PI, phi * TEX_INV_TWO_PI);
  }
  return (float2)((TEX_PI + atan2(q.y, q.x)) * TEX_INV_TWO_PI, q.z);  // cylindrical
}

// One texel channel with the node's wrap mode (pbrt-v2 MIPMap::Texel).
inline float tex_texel(__global const TexNode* n, __global const float* tex_data, int x, int y,
                       int c, int nc) {
  int w = (int)n->width, h = (int)n->height;
  if (n->flags & TEXF_WRAP_BLACK) {
    if (x < 0 || x >= w || y < 0 || y >= h) return 0.0f;
  } else if (n->flags & TEXF_WRAP_CLAMP) {
    x = clamp(x, 0, w - 1);
    y = clamp(y, 0, h - 1);
  } else {
    x %= w;
    y %= h;
    if (x < 0) x += w;
    if (y < 0) y += h;
  }
  return tex_data[n->data + (uint)((y * w + x) * nc + c)];
}

// Bilinear lookup at (s, t), t = 0 at the first stored row (MIPMap::triangle
// at level 0).
inline float tex_bilinear(__global const TexNode* n, __global const float* tex_data, float2 st,
                          int c, int nc) {
  float fs = st.x * (float)n->width - 0.5f, ft = st.y * (float)n->height - 0.5f;
  float s0f = floor(fs), t0f = floor(ft);
  int s0 = (int)s0f, t0 = (int)t0f;
  float ds = fs - s0f, dt = ft - t0f;
  return (1.0f - ds) * (1.0f - dt) * tex_texel(n, tex_data, s0, t0, c, nc) +
         (1.0f - ds) * dt * tex_texel(n, tex_data, s0, t0 + 1, c, nc) +
         ds * (1.0f - dt) * tex_texel(n, tex_data, s0 + 1, t0, c, nc) +
         ds * dt * tex_texel(n, tex_data, s0 + 1, t0 + 1, c, nc);
}

// --- evaluation -------------------------------------------------------------------

inline void tex_fill(float* o, float v) {
  for (int b = 0; b < TOF_NBANDS; ++b) o[b] = v;
}

// The tree rooted at `root` at surface point s; band values into out.
inline void tex_eval(const Scene* sc, uint root, const TexSurface* s, float* out) {
  __global const TexNode* nodes = sc->tex_nodes;
  __global const float* tex_data = sc->tex_data;
  __global const float* spectra = sc->spectra;
  float val[TOF_TEX_STACK][TOF_NBANDS];
  uint first = nodes[root].first;
  for (uint k = first; k <= root; ++k) {
    __global const TexNode* n = &nodes[k];
    float* o = k == root ? out : val[k - first];
    const float* c0 = n->child[0] >= 0 ? val[(uint)n->child[0] - first] : val[0];
    const float* c1 = n->child[1] >= 0 ? val[(uint)n->child[1] - first] : val[0];
    const float* c2 = n->child[2] >= 0 ? val[(uint)n->child[2] - first] : val[0];
    const float* c3 = n->child[3] >= 0 ? val[(uint)n->child[3] - first] : val[0];
    uint type = n->type;
    if (type == TEX_CONST) {
      for (int b = 0; b < TOF_NBANDS; ++b) o[b] = spectra[n->data + b];
    } else if (type == TEX_SCALE) {
      for (int b = 0; b < TOF_NBANDS; ++b) o[b] = c0[b] * c1[b];
    } else if (type == TEX_MIX) {
      float a = c2[0];
      for (int b = 0; b < TOF_NBANDS; ++b) o[b] = (1.0f - a) * c0[b] + a * c1[b];
    } else if (type == TEX_BILERP) {
      float2 st = tex_map2d(n, s);
      float w00 = (1.0f - st.x) * (1.0f - st.y), w01 = (1.0f - st.x) * st.y;
      float w10 = st.x * (1.0f - st.y), w11 = st.x * st.y;
      for (int b = 0; b < TOF_NBANDS; ++b) o[b] = w00 * c0[b] + w01 * c1[b] + w10 * c2[b] + w11 * c3[b];
    } else if (type == TEX_CHECKER2D || type == TEX_CHECKER3D) {
      int sum;
      if (type == TEX_CHECKER2D) {
        float2 st = tex_map2d(n, s);
        sum = (int)floor(st.x) + (int)floor(st.y);
      } else {
        float3 P = xform_point(n->xform, s->p);
        sum = (int)floor(P.x) + (int)floor(P.y) + (int)floor(P.z);
      }
      const float* c = (sum & 1) == 0 ? c0 : c1;
      for (int b = 0; b < TOF_NBANDS; ++b) o[b] = c[b];
    } else if (type == TEX_IMAGE) {
      float2 st = tex_map2d(n, s);
      if (n->flags & TEXF_FLOAT) {
        tex_fill(o, tex_bilinear(n, tex_data, st, 0, 1));
      } else {
        tex_rgb_bands(spectra, n->basis, tex_bilinear(n, tex_data, st, 0, 3),
                      tex_bilinear(n, tex_data, st, 1, 3), tex_bilinear(n, tex_data, st, 2, 3), o);
      }
    } else if (type == TEX_UV) {
      float2 st = tex_map2d(n, s);
      tex_rgb_bands(spectra, n->basis, st.x - floor(st.x), st.y - floor(st.y), 0.0f, o);
    } else if (type == TEX_DOTS) {  // pbrt-v2 DotsTexture
      float2 st = tex_map2d(n, s);
      float sc = floor(st.x + 0.5f), tc = floor(st.y + 0.5f);
      const float* c = c1;
      if (tex_noise((float3)(sc + 0.5f, tc + 0.5f, 0.5f)) > 0.0f) {
        const float radius = 0.35f, max_shift = 0.5f - radius;
        float scen = sc + max_shift * tex_noise((float3)(sc + 1.5f, tc + 2.8f, 0.5f));
        float tcen = tc + max_shift * tex_noise((float3)(sc + 4.5f, tc + 9.8f, 0.5f));
        float ds = st.x - scen, dt = st.y - tcen;
        if (ds * ds + dt * dt < radius * radius) c = c0;
      }
      for (int b = 0; b < TOF_NBANDS; ++b) o[b] = c[b];
    } else if (type == TEX_FBM || type == TEX_WRINKLED || type == TEX_WINDY) {
      float3 P = xform_point(n->xform, s->p);
      float v;
      if (type == TEX_FBM) v = tex_fbm(P, n->p[0], (int)n->p[1]);
      else if (type == TEX_WRINKLED) v = tex_turbulence(P, n->p[0], (int)n->p[1]);
      else v = fabs(tex_fbm(0.1f * P, 0.5f, 3)) * tex_fbm(P, 0.5f, 6);
      tex_fill(o, v);
    } else if (type == TEX_MARBLE) {  // pbrt-v2 MarbleTexture: a Bezier spline through 9 colours
      float3 P = n->p[2] * xform_point(n->xform, s->p);
      float marble = P.y + n->p[3] * tex_fbm(P, n->p[0], (int)n->p[1]);
      float t = 0.5f + 0.5f * sin(marble);
      int seg = clamp((int)floor(t * 6.0f), 0, 5);
      t = t * 6.0f - (float)seg;
      __global const float* c = spectra + n->data + (uint)seg * TOF_NBANDS;
      float u = 1.0f - t;
      float w0 = u * u * u, w1 = 3.0f * u * u * t, w2 = 3.0f * u * t * t, w3 = t * t * t;
      for (int b = 0; b < TOF_NBANDS; ++b)
        o[b] = 1.5f * (w0 * c[b] + w1 * c[TOF_NBANDS + b] + w2 * c[2 * TOF_NBANDS + b] +
                       w3 * c[3 * TOF_NBANDS + b]);
    } else {
      tex_fill(o, 0.0f);
    }
  }
}

inline float tex_eval_float(const Scene* sc, uint root, const TexSurface* s) {
  float v[TOF_NBANDS];
  tex_eval(sc, root, s, v);
  return v[0];
}

#endif
#endif
