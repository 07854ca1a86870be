// Pixel-sample patterns (the first two dimensions) and warps.
#ifndef TOF_SAMPLING_CL
#define TOF_SAMPLING_CL
#include "shared/render_types.h"
#include "shared/fast_mod.h"
#include "common/rng.cl"

#define TOF_PI 3.14159265358979323846f
#define TOF_INV_PI 0.31830988618379067154f
#undef LW
#define LW 1
#include "common/lanes.h"
#include "common/sampling_lanes.cl"

// Russian roulette after a path's vertex number `vertices` (1 for the first
// hit), tmax the largest band of its throughput tp: from rr_start_depth
// vertices on the path goes on with probability min(1, tmax), the survivors'
// throughput divided by it. False: the path ends. The scalar kernels' surface
// and medium vertices and tofbipath's subpaths share it (the lanes kernel has
// its packet form).
inline bool russian_roulette(__constant RenderParams* P, uint vertices, float u, float tmax, float* tp) {
  if (vertices < P->rr_start_depth) return true;
  float q = fmin(1.0f, tmax);
  if (u >= q) return false;
  for (int b = 0; b < TOF_NBANDS; ++b) tp[b] /= q;
  return true;
}

// The padded sequence's integer steps for one number (T = uint) and for a
// packet of them (the lanes kernel, kernels/stages/trace_lanes.cl, T =
// uint16): the same operations, so the same bits. TOF_LD_OPS(T, suffix):
//   reverse_bits32 — the bits of n in reverse order;
//   sobol2_bits_rev — Sobol' dimension 1 of n, bit-reversed: the XOR of the
//     generator vectors v_k = (1 + x)^k over GF(2) (v = 1, v ^= v << 1) for
//     the set bits k of n. Bit j of (1 + x)^k is binom(k, j) mod 2, 1
//     exactly where j's bits are a subset of k's (Lucas), so bit j of the
//     result is the parity of n's bits at the supersets of j: a superset-sum
//     transform in five masked steps, without the loop over n's bits (the
//     same value for every n; checked against the loop for every n < 2^16
//     and 2^18 random n);
//   ld_mix32 — a 32-bit finaliser (murmur3's);
//   ld_hash — the per-pixel, per-dimension seed;
//   ld_permute_round — one round of Kensler's permutation (ld_permute);
//   ld_owen_rev — pbrt-v4's FastOwenScrambler on bit-reversed input:
//     owen(v) = reverse(ld_owen_rev(reverse(v))), so a value that is already
//     reversed (the Sobol' dimensions below) needs one reversal, not three.
#define TOF_LD_OPS(T, S)                                                                  \
  inline T reverse_bits32##S(T n) {                                                       \
    n = (n << 16) | (n >> 16);                                                            \
    n = ((n & 0x00ff00ffu) << 8) | ((n & 0xff00ff00u) >> 8);                              \
    n = ((n & 0x0f0f0f0fu) << 4) | ((n & 0xf0f0f0f0u) >> 4);                              \
    n = ((n & 0x33333333u) << 2) | ((n & 0xccccccccu) >> 2);                              \
    n = ((n & 0x55555555u) << 1) | ((n & 0xaaaaaaaau) >> 1);                              \
    return n;                                                                             \
  }                                                                                       \
  inline T sobol2_bits_rev##S(T n) {                                                      \
    n ^= (n >> 1) & 0x55555555u;                                                          \
    n ^= (n >> 2) & 0x33333333u;                                                          \
    n ^= (n >> 4) & 0x0F0F0F0Fu;                                                          \
    n ^= (n >> 8) & 0x00FF00FFu;                                                          \
    n ^= (n >> 16) & 0x0000FFFFu;                                                         \
    return n;                                                                             \
  }                                                                                       \
  inline T ld_mix32##S(T h) {                                                             \
    h ^= h >> 16;                                                                         \
    h *= 0x85EBCA6Bu;                                                                     \
    h ^= h >> 13;                                                                         \
    h *= 0xC2B2AE35u;                                                                     \
    h ^= h >> 16;                                                                         \
    return h;                                                                             \
  }                                                                                       \
  inline T ld_hash##S(uint seed, T pixel, T dim) {                                        \
    return ld_mix32##S((T)(ld_mix32##S((T)(seed * 0x9E3779B1u + 0x7F4A7C15u))) ^          \
                       (pixel * 0x85EBCA77u) ^ ld_mix32##S((T)(dim + 0x165667B1u)));      \
  }                                                                                       \
  inline T ld_permute_round##S(T i, T p, uint w) {                                        \
    i ^= p;                                                                               \
    i *= 0xe170893du;                                                                     \
    i ^= p >> 16;                                                                         \
    i ^= (i & w) >> 4;                                                                    \
    i ^= p >> 8;                                                                          \
    i *= 0x0929eb3fu;                                                                     \
    i ^= p >> 23;                                                                         \
    i ^= (i & w) >> 1;                                                                    \
    i *= 1u | p >> 27;                                                                    \
    i *= 0x6935fa69u;                                                                     \
    i ^= (i & w) >> 11;                                                                   \
    i *= 0x74dcb303u;                                                                     \
    i ^= (i & w) >> 2;                                                                    \
    i *= 0x9e501cc3u;                                                                     \
    i ^= (i & w) >> 2;                                                                    \
    i *= 0xc860a3dfu;                                                                     \
    i &= w;                                                                               \
    i ^= i >> 5;                                                                          \
    return i;                                                                             \
  }                                                                                       \
  inline T ld_owen_rev##S(T v, T seed) {                                                  \
    v ^= v * 0x3d20adeau;                                                                 \
    v += seed;                                                                            \
    v *= (seed >> 16) | 1u;                                                               \
    v ^= v * 0x05526c56u;                                                                 \
    v ^= v * 0x53a22864u;                                                                 \
    return reverse_bits32##S(v);                                                          \
  }
TOF_LD_OPS(uint, )

// The mask of the bits below n's top bit, n - 1 rounded up to 2^k - 1.
inline uint ld_permute_mask(uint n) {
  uint w = n - 1u;
  w |= w >> 1;
  w |= w >> 2;
  w |= w >> 4;
  w |= w >> 8;
  w |= w >> 16;
  return w;
}

// Sobol' second dimension (the (0,2)-sequence's y), as in pbrt-v2 Sobol2:
// Sobol' dimension 1 of n (generator vectors v = 2^31, v ^= v >> 1).
inline uint sobol2_bits(uint n) { return reverse_bits32(sobol2_bits_rev(n)); }

inline float bits_to_float(uint x) { return u01_1(x); }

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
  uint kind = P->sampler_type;
  if (kind == SAMPLER_STRATIFIED) {
    float4 u = rng_next4(rng);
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
  float4 u = rng_next4(rng);
  return (float2)(u.x, u.y);
}

// --- Padded, Owen-scrambled Sobol' (pbrt-v4 PaddedSobolSampler) -------------
// The low-discrepancy samplers (lowdiscrepancy, 02sequence, sobol, halton)
// draw every bounce dimension from the first two Sobol' dimensions (the
// (0,2)-sequence) of a per-pixel, per-dimension randomly permuted sample
// index, Owen-scrambled with a per-dimension seed (Laine-Karras style hash,
// pbrt-v4's FastOwenScrambler): each 2D pair of numbers is stratified over
// the pixel's samples, pairs are independent of one another, and the
// sequence depends only on (seed, pixel, sample, dimension), so renders stay
// bit-reproducible per seed. The integer steps: TOF_LD_OPS above.

// ld_sample2 (and its permutation ld_permute_1): common/ld_lanes.cl, one
// body with the lanes kernel's.
#undef LW
#define LW 1
#include "common/lanes.h"
#include "common/ld_lanes.cl"
inline float2 ld_sample2(__constant RenderParams* P, uint pixel, uint s, uint dim) {
  float x, y;
  ld_sample2_1(P, pixel, s, dim, &x, &y);
  return (float2)(x, y);
}
// The four numbers a bounce uses for one purpose (2D dimensions dim and
// dim + 1): padded Sobol' for the low-discrepancy samplers, else the path's
// Philox stream (random, stratified: pbrt stratifies only the pixel).
inline float4 sampler_next4(__constant RenderParams* P, Rng* rng, uint pixel, uint s, uint dim) {
  if (P->sampler_type == SAMPLER_LOWDISCREPANCY || P->sampler_type == SAMPLER_HALTON)
    return (float4)(ld_sample2(P, pixel, s, dim), ld_sample2(P, pixel, s, dim + 1u));
  return rng_next4(rng);
}
// The same numbers skipped, not computed: the path's stream advances as if
// they were drawn (the padded sequence has no state), so every later number
// is unchanged.
inline float4 sampler_skip4(__constant RenderParams* P, Rng* rng) {
  if (!(P->sampler_type == SAMPLER_LOWDISCREPANCY || P->sampler_type == SAMPLER_HALTON)) rng_skip4(rng);
  return (float4)(0.0f);
}
// 2D dimensions: 0 pixel, 1 lens (the camera), then four per depth.
#define LD_DIM_LIGHT(depth) (2u + 4u * (depth))
#define LD_DIM_BSDF(depth) (4u + 4u * (depth))

// (cos x, sin x) for |x| <= pi/4 (cos_sin_quarter_1, common/sampling_lanes.cl).
inline float2 cos_sin_quarter(float x) {
  float c, s;
  cos_sin_quarter_1(x, &c, &s);
  return (float2)(c, s);
}
// (cos, sin) of 2 pi u for u in [0, 1) (cos_sin_2pi_1, common/sampling_lanes.cl).
inline float2 cos_sin_2pi(float u) {
  float c, s;
  cos_sin_2pi_1(u, &c, &s);
  return (float2)(c, s);
}

inline float2 concentric_disk(float2 u) {
  float x, y;
  concentric_disk_1(u.x, u.y, &x, &y);
  return (float2)(x, y);
}

inline float3 cosine_hemisphere(float2 u) { return cosine_hemisphere_1(u.x, u.y); }

inline float3 uniform_sphere(float2 u) {
  float z = 1.0f - 2.0f * u.x;
  float r = sqrt(fmax(0.0f, 1.0f - z * z));
  float2 cs = cos_sin_2pi(u.y);
  return (float3)(r * cs.x, r * cs.y, z);
}

// Orthonormal basis around n (make_frame_1, common/sampling_lanes.cl).
inline void make_frame(float3 n, float3* t, float3* b) { make_frame_1(n, t, b); }

#endif
