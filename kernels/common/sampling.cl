// Pixel-sample patterns (the first two dimensions) and warps.
#ifndef TOF_SAMPLING_CL
#define TOF_SAMPLING_CL
#include "shared/render_types.h"
#include "common/rng.cl"

#define TOF_PI 3.14159265358979323846f
#define TOF_INV_PI 0.31830988618379067154f

inline uint reverse_bits32(uint n) {
  n = (n << 16) | (n >> 16);
  n = ((n & 0x00ff00ffu) << 8) | ((n & 0xff00ff00u) >> 8);
  n = ((n & 0x0f0f0f0fu) << 4) | ((n & 0xf0f0f0f0u) >> 4);
  n = ((n & 0x33333333u) << 2) | ((n & 0xccccccccu) >> 2);
  n = ((n & 0x55555555u) << 1) | ((n & 0xaaaaaaaau) >> 1);
  return n;
}

// Sobol' second dimension (the (0,2)-sequence's y), as in pbrt-v2 Sobol2.
inline uint sobol2_bits(uint n) {
  uint r = 0;
  for (uint v = 1u << 31; n != 0; n >>= 1, v ^= v >> 1)
    if (n & 1u) r ^= v;
  return r;
}

inline float bits_to_float(uint x) { return (float)(x >> 8) * (1.0f / 16777216.0f); }

inline float radical_inverse3(uint n) {
  float inv = 1.0f / 3.0f, f = inv, r = 0.0f;
  while (n > 0) {
    r += (float)(n % 3u) * f;
    n /= 3u;
    f *= inv;
  }
  return r;
}

// Position within the pixel, in [0,1)^2, of sample `s` of `pixel`.
inline float2 pixel_sample_2d(__constant RenderParams* P, uint pixel_id, uint s, Rng* rng) {
  float4 u = rng_next4(rng);
  uint kind = P->sampler_type;
  if (kind == SAMPLER_STRATIFIED) {
    uint nx = max(P->strata_x, 1u), ny = max(P->strata_y, 1u);
    uint cell = s % (nx * ny);
    return (float2)(((float)(cell % nx) + u.x) / (float)nx, ((float)(cell / nx) + u.y) / (float)ny);
  }
  if (kind == SAMPLER_LOWDISCREPANCY) {
    // Scrambled (0,2)-sequence: XOR scrambles fixed per pixel (pbrt-v2 LDPixelSample).
    Rng sr = rng_make(P->seed ^ 0x5bd1e995u, (ulong)pixel_id, 0xFFFFu);
    uint4 scr = rng_next_u4(&sr);
    return (float2)(bits_to_float(reverse_bits32(s) ^ scr.x), bits_to_float(sobol2_bits(s) ^ scr.y));
  }
  if (kind == SAMPLER_HALTON) {
    // Halton bases 2 and 3 with a per-pixel Cranley-Patterson rotation.
    Rng sr = rng_make(P->seed ^ 0x5bd1e995u, (ulong)pixel_id, 0xFFFEu);
    float4 rot = rng_next4(&sr);
    float x = bits_to_float(reverse_bits32(s)) + rot.x;
    float y = radical_inverse3(s) + rot.y;
    return (float2)(x - floor(x), y - floor(y));
  }
  return (float2)(u.x, u.y);
}

inline float2 concentric_disk(float2 u) {
  float2 o = 2.0f * u - (float2)(1.0f, 1.0f);
  if (o.x == 0.0f && o.y == 0.0f) return (float2)(0.0f, 0.0f);
  float r, theta;
  if (fabs(o.x) > fabs(o.y)) {
    r = o.x;
    theta = (TOF_PI / 4.0f) * (o.y / o.x);
  } else {
    r = o.y;
    theta = (TOF_PI / 2.0f) - (TOF_PI / 4.0f) * (o.x / o.y);
  }
  return r * (float2)(cos(theta), sin(theta));
}

inline float3 cosine_hemisphere(float2 u) {
  float2 d = concentric_disk(u);
  float z = sqrt(fmax(0.0f, 1.0f - d.x * d.x - d.y * d.y));
  return (float3)(d.x, d.y, z);
}

inline float3 uniform_sphere(float2 u) {
  float z = 1.0f - 2.0f * u.x;
  float r = sqrt(fmax(0.0f, 1.0f - z * z));
  float phi = 2.0f * TOF_PI * u.y;
  return (float3)(r * cos(phi), r * sin(phi), z);
}

// Orthonormal basis around n (Duff et al. 2017).
inline void make_frame(float3 n, float3* t, float3* b) {
  float sign = n.z >= 0.0f ? 1.0f : -1.0f;
  float a = -1.0f / (sign + n.z);
  float bb = n.x * n.y * a;
  *t = (float3)(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
  *b = (float3)(bb, sign + n.y * n.y * a, -n.y);
}

inline float3 cam_xform_point(__constant const float* m, float3 p) {
  return (float3)(m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3],
                  m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
                  m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]);
}
inline float3 cam_xform_vector(__constant const float* m, float3 v) {
  return (float3)(m[0] * v.x + m[1] * v.y + m[2] * v.z, m[4] * v.x + m[5] * v.y + m[6] * v.z,
                  m[8] * v.x + m[9] * v.y + m[10] * v.z);
}
#endif
