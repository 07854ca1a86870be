// RGB -> band spectra, one definition for the host (host/flatten/spectrum.cpp)
// and the kernels (texture_eval.cl, light.cl): Jakob and Hanika's sigmoid
// polynomials (2019) looked up in the table that host/tools/rgb2spec_opt.cpp
// computes at build time, as pbrt-v4's RGBToSpectrumTable does.
//
//   s(lambda) = S(c0 t^2 + c1 t + c2), S(x) = 1/2 + x / (2 sqrt(1 + x^2)),
//   t = (lambda - 360) / 470 clamped to [0, 1] (held constant outside
//   360..830 nm: the fit is defined on the CIE range only).
//
// An RGB reflectance with max(r, g, b) <= 1 is s(rgb); above 1 it is
// 2m s(rgb / 2m), m = max (pbrt-v4's RGBUnboundedSpectrum). An RGB
// illuminant is 2m s(rgb / 2m) D65(lambda) / Y(D65) (pbrt-v4's
// RGBIlluminantSpectrum), so rgb (1, 1, 1) is D65 white of luminance 1.
//
// The block (floats, at some offset of a buffer; built by
// rgb_spectrum_block() on the host for one [lambdamin, lambdamax] and band
// count) holds band quadrature nodes and the table:
//   [RGBS_RES] res   [RGBS_ZNODES] offset of zNodes   [RGBS_COEFFS] offset of the
//   coefficients   [RGBS_BANDS + b], b = 0..nbands: offset of band b's nodes (the
//   last entry ends them). A node is (t, w, w * D65(lambda) / Y(D65)); a band's
//   mean is sum w S(x(t)) (times the D65 factor for illuminants). Nodes are
//   two-point Gauss-Legendre on pieces cut at every 5 nm (D65's knots), so the
//   mean is exact to ~1e-6 for these smooth spectra.
#ifndef TOF_RGB_SPECTRUM_H
#define TOF_RGB_SPECTRUM_H
#include "shared/compat.h"

#define RGBS_RES 0
#define RGBS_ZNODES 1
#define RGBS_COEFFS 2
#define RGBS_BANDS 3
#define RGBS_LAMBDA_MIN 360.0f
#define RGBS_LAMBDA_MAX 830.0f

#ifdef __OPENCL_C_VERSION__
#define RGBS_GLOBAL __global
#define RGBS_SQRT sqrt
#else
#include <cmath>
#define RGBS_GLOBAL
#define RGBS_SQRT std::sqrt
#endif

// S(x), safe for |x| up to float's range (rgbs_sigmoid), and s's mean over
// band `band` without the scale, of s D65 / Y(D65) for an illuminant
// (rgbs_band), for values of type T, the names with suffix S: one body for
// the scalars (RGBS_BAND_OPS(, float): the host's spectra, textures, light
// maps) and the lanes kernel's packets (RGBS_BAND_OPS(_pk, pkf) in
// kernels/stages/trace_lanes.cl: a light map's texels, a lane each; OpenCL's
// ?: selects per lane on vectors).
#define RGBS_BAND_OPS(S, T) RGBS_BAND_OPS_(S, T)
#define RGBS_BAND_OPS_(S, T)                                                                    \
  inline T rgbs_sigmoid##S(T x) {                                                               \
    x = x > 1e6f ? 1e6f : (x < -1e6f ? -1e6f : x);                                              \
    return 0.5f + 0.5f * x / RGBS_SQRT(1.0f + x * x);                                           \
  }                                                                                             \
  inline T rgbs_band##S(RGBS_GLOBAL const float* blk, const T* c, int band, int illuminant) {   \
    const int a = (int)blk[RGBS_BANDS + band], e = (int)blk[RGBS_BANDS + band + 1];             \
    T sum = 0.0f;                                                                               \
    for (int k = a; k < e; k += 3) {                                                            \
      const float t = blk[k];                                                                   \
      sum += blk[k + 1 + illuminant] * rgbs_sigmoid##S((c[0] * t + c[1]) * t + c[2]);           \
    }                                                                                           \
    return sum;                                                                                 \
  }
RGBS_BAND_OPS(, float)

// The coefficients (c[0..2]) and scale of an RGB colour: the spectrum is
// scale * s(lambda) (times D65 / Y(D65) for an illuminant). Negative
// components count as 0.
inline float rgbs_coeffs(RGBS_GLOBAL const float* blk, float r, float g, float b, int illuminant, float* c) {
  r = r > 0.0f ? r : 0.0f;
  g = g > 0.0f ? g : 0.0f;
  b = b > 0.0f ? b : 0.0f;
  float m = r > g ? (r > b ? r : b) : (g > b ? g : b);
  c[0] = 0.0f;
  c[1] = 0.0f;
  c[2] = -1e6f;
  if (!(m > 0.0f)) return 0.0f;
  float scale = 1.0f;
  if (illuminant || m > 1.0f) {
    scale = 2.0f * m;
    r /= scale;
    g /= scale;
    b /= scale;
    m = 0.5f;
  }
  if (r == g && g == b) {  // grey: the constant s = r exactly
    c[2] = r >= 1.0f ? 1e6f : (r - 0.5f) / RGBS_SQRT(r * (1.0f - r));
    return scale;
  }
  const int res = (int)blk[RGBS_RES];
  RGBS_GLOBAL const float* zn = blk + (int)blk[RGBS_ZNODES];
  RGBS_GLOBAL const float* co = blk + (int)blk[RGBS_COEFFS];
  const int mc = r > g ? (r > b ? 0 : 2) : (g > b ? 1 : 2);
  const float v[3] = {r, g, b};
  const float z = v[mc];
  const float x = v[(mc + 1) % 3] * (float)(res - 1) / z;
  const float y = v[(mc + 2) % 3] * (float)(res - 1) / z;
  int xi = (int)x, yi = (int)y;
  xi = xi < res - 2 ? xi : res - 2;
  yi = yi < res - 2 ? yi : res - 2;
  int lo = 0, hi = res - 2;  // the last zi with zn[zi] <= z
  while (lo < hi) {
    int mid = (lo + hi + 1) / 2;
    if (zn[mid] <= z) lo = mid;
    else hi = mid - 1;
  }
  const int zi = lo;
  const float dx = x - (float)xi, dy = y - (float)yi, dz = (z - zn[zi]) / (zn[zi + 1] - zn[zi]);
  for (int q = 0; q < 3; ++q) {
#define RGBS_AT(k, j, i) co[((((mc * res + (k)) * res + (j)) * res) + (i)) * 3 + q]
    float c00 = RGBS_AT(zi, yi, xi) * (1.0f - dx) + RGBS_AT(zi, yi, xi + 1) * dx;
    float c01 = RGBS_AT(zi, yi + 1, xi) * (1.0f - dx) + RGBS_AT(zi, yi + 1, xi + 1) * dx;
    float c10 = RGBS_AT(zi + 1, yi, xi) * (1.0f - dx) + RGBS_AT(zi + 1, yi, xi + 1) * dx;
    float c11 = RGBS_AT(zi + 1, yi + 1, xi) * (1.0f - dx) + RGBS_AT(zi + 1, yi + 1, xi + 1) * dx;
#undef RGBS_AT
    float c0 = c00 * (1.0f - dy) + c01 * dy, c1 = c10 * (1.0f - dy) + c11 * dy;
    c[q] = c0 * (1.0f - dz) + c1 * dz;
  }
  return scale;
}

#endif
