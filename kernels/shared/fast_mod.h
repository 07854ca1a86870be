// x % n by multiplications, for a divisor n >= 2 that many numbers share
// (Granlund & Montgomery 1994, the round-up variant of Hacker's Delight
// 10-8, as libdivide's branchfree u32): with l = ceil(log2 n) and the magic
// m = floor(2^32 (2^l - n) / n) + 1 (it fits in 32 bits), for every 32-bit x
//   t = mulhi(m, x),  floor(x / n) = (t + ((x - t) >> 1)) >> (l - 1).
// The host computes m once (tof_mod_magic, RenderParams.ld_mod_magic); the
// kernels' hot modulos use it, because CPUs have no vector integer division
// (PoCL's 16-lane % is 16 scalar divisions) and GPUs' is a long sequence.
// The result equals x % n exactly: tests/fast_mod_test.cpp checks tof_mod
// against % for every n < 5000 and thousands of random n, at the edges of
// the 32-bit range.
#ifndef TOF_FAST_MOD_H
#define TOF_FAST_MOD_H
#include "shared/compat.h"

#ifdef __OPENCL_C_VERSION__
#define tof_mul_hi(a, b) mul_hi(a, b)
#define tof_clz(x) clz(x)
#else
inline tof_uint tof_mul_hi(tof_uint a, tof_uint b) {
  return static_cast<tof_uint>((static_cast<std::uint64_t>(a) * b) >> 32);
}
inline tof_uint tof_clz(tof_uint x) { return x ? static_cast<tof_uint>(__builtin_clz(x)) : 32u; }
inline tof_uint tof_mod_magic(tof_uint n) {
  if (n < 2u) return 0u;
  const tof_uint l = 32u - tof_clz(n - 1u);
  return static_cast<tof_uint>(((std::uint64_t(1) << 32) * ((std::uint64_t(1) << l) - n)) / n + 1u);
}
#endif

// tof_mod##S(x, n, m): x % n for n >= 2 and m = tof_mod_magic(n), on T =
// tof_uint (S empty) or an OpenCL uintN.
#define TOF_MOD_OPS(T, S)                                                    \
  inline T tof_mod##S(T x, tof_uint n, tof_uint m) {                         \
    const tof_uint l = 32u - tof_clz(n - 1u);                                \
    const T t = tof_mul_hi(x, (T)(m));                                       \
    return x - ((t + ((x - t) >> 1)) >> (l - 1u)) * (T)(n);                  \
  }
TOF_MOD_OPS(tof_uint, )

#endif
