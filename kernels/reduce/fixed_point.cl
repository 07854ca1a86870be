// Exact film accumulators (kernels/shared/fixed_point.h): a value as a signed
// 128-bit fixed-point number with 64 fractional bits, two 64-bit words.
// Conversions work on the bits of the float or double (no rounding mode is
// involved), so every device rounds a contribution alike.
#ifndef TOF_FIXED_POINT_CL
#define TOF_FIXED_POINT_CL
#include "shared/fixed_point.h"

typedef struct {
  ulong lo, hi;  // two's complement, value = (hi * 2^64 + lo) * 2^-64
} fx_t;

inline fx_t fx_zero(void) {
  fx_t r = {0, 0};
  return r;
}

// m * 2^sh rounded to nearest (ties away from zero), negated if neg, for
// m < 2^53; the callers keep m * 2^sh below 2^126 (|x| < 2^62). OpenCL takes
// shift counts modulo 64, so each range of sh is its own case.
inline fx_t fx_scaled(ulong m, int sh, uint neg) {
  fx_t r;
  if (sh >= 64) {
    r.hi = m << (sh - 64);
    r.lo = 0;
  } else if (sh > 0) {
    r.lo = m << sh;
    r.hi = m >> (64 - sh);
  } else if (sh == 0) {
    r.lo = m;
    r.hi = 0;
  } else {
    int k = -sh;  // m < 2^53: m * 2^-k < 1/2 from k = 54 on
    r.lo = k >= 54 ? 0 : (m + (1UL << (k - 1))) >> k;
    r.hi = 0;
  }
  if (neg) {
    r.lo = ~r.lo + 1;
    r.hi = ~r.hi + (r.lo == 0 ? 1UL : 0UL);
  }
  return r;
}

inline fx_t fx_from_float(float x, uint* err) {
  uint b = as_uint(x);
  int e = (int)((b >> 23) & 0xffu);
  ulong m = b & 0x7fffffu;
  if (e == 255) {
    *err |= TOF_FX_ERR_NONFINITE;
    return fx_zero();
  }
  if (e == 0) {
    if (m == 0) return fx_zero();
    e = 1;  // subnormal
  } else {
    m |= 0x800000u;
  }
  // x = m * 2^(e - 150), so x * 2^64 = m * 2^(e - 86); |x| >= 2^62 from e = 189.
  if (e - 127 >= TOF_FX_MAX_EXP) {
    *err |= TOF_FX_ERR_RANGE;
    return fx_zero();
  }
  return fx_scaled(m, e - 150 + TOF_FX_FRAC_BITS, b >> 31);
}

#ifdef TOF_HAS_FP64
inline fx_t fx_from_double(double x, uint* err) {
  ulong b = as_ulong(x);
  int e = (int)((b >> 52) & 0x7ffUL);
  ulong m = b & 0xfffffffffffffUL;
  if (e == 2047) {
    *err |= TOF_FX_ERR_NONFINITE;
    return fx_zero();
  }
  if (e == 0) {
    if (m == 0) return fx_zero();
    e = 1;
  } else {
    m |= 0x10000000000000UL;
  }
  if (e - 1023 >= TOF_FX_MAX_EXP) {
    *err |= TOF_FX_ERR_RANGE;
    return fx_zero();
  }
  return fx_scaled(m, e - 1075 + TOF_FX_FRAC_BITS, (uint)(b >> 63));
}
#define fx_from_acc fx_from_double
#else
#define fx_from_acc fx_from_float
#endif

// A count n (hits) as n * 2^64.
inline fx_t fx_from_count(uint n) {
  fx_t r = {0, (ulong)n};
  return r;
}

// *a += b; a signed overflow (both of one sign, the sum of the other) sets
// TOF_FX_ERR_RANGE.
inline void fx_add(fx_t* a, fx_t b, uint* err) {
  ulong lo = a->lo + b.lo;
  ulong hi = a->hi + b.hi + (lo < a->lo ? 1UL : 0UL);
  if (((~(a->hi ^ b.hi)) & (a->hi ^ hi)) >> 63) *err |= TOF_FX_ERR_RANGE;
  a->lo = lo;
  a->hi = hi;
}

// Accumulator i of a buffer of them: the words acc[2 i] (low) and
// acc[2 i + 1] (high).
inline void fx_set_global(__global ulong* acc, ulong i, fx_t v) {
  acc[2 * i] = v.lo;
  acc[2 * i + 1] = v.hi;
}

// Accumulator i += b (the pixel's own work-item owns the words).
inline void fx_add_global(__global ulong* acc, ulong i, fx_t b, uint* err) {
  fx_t a;
  a.lo = acc[2 * i];
  a.hi = acc[2 * i + 1];
  fx_add(&a, b, err);
  fx_set_global(acc, i, a);
}

// Reports a work-item's error flags (rare: one atomic per failing item).
inline void fx_report(__global uint* err_flags, uint err) {
  if (err) atomic_or(err_flags, err);
}
#endif
