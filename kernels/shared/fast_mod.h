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
// The high halves of N lanes' 64-bit products (tof_mul_hiN): the products
// taken whole in 64-bit lanes (AVX-512: vpmuludq), as PoCL's mul_hi of
// uintN splits the factors into 16-bit halves, four 32-bit multiplies and
// their shifts and adds (BENCHMARKS.md, "Where the lanes kernel's time goes").
#define TOF_MUL_HI_OPS(N)                                                      \
  inline uint##N tof_mul_hi##N(uint##N a, uint##N b) {                        \
    return convert_uint##N((convert_ulong##N(a) * convert_ulong##N(b)) >> 32); \
  }
TOF_MUL_HI_OPS(8)
// Both halves of 16 lanes' products (Philox's rounds take both). AVX-512:
// two vpmuludq of 8 (the even lanes, and the odd lanes shifted down) and two
// blends that put the halves back in place; the generic form widens every
// factor to 64 bits and narrows each half back, about twice the work
// (BENCHMARKS.md, "Where the lanes kernel's time goes").
#if defined(__has_builtin) && defined(__AVX512F__)
#if __has_builtin(__builtin_ia32_pmuludq512)
#define TOF_MUL_HILO16_AVX512 1
#endif
#endif
inline void tof_mul_hilo16(uint16 a, uint16 b, uint16* hi, uint16* lo) {
#ifdef TOF_MUL_HILO16_AVX512
  const ulong8 ae = as_ulong8(a), be = as_ulong8(b);
  const ulong8 pe = as_ulong8(__builtin_ia32_pmuludq512(as_int16(ae), as_int16(be)));
  const ulong8 po = as_ulong8(__builtin_ia32_pmuludq512(as_int16(ae >> 32), as_int16(be >> 32)));
  const int16 odd = (int16)(0, -1, 0, -1, 0, -1, 0, -1, 0, -1, 0, -1, 0, -1, 0, -1);
  // The halves moved by swapping each pair of 32-bit words (vpshufd), not by
  // 64-bit shifts: LLVM folded (x * c) << 32 into x * (c << 32), a vpmullq
  // (three uops, 15 cycles) in every round where b is a constant, as in
  // Philox (perf annotate of lanes_camera, BENCHMARKS.md, "Where the lanes kernel's time goes").
  const uint16 pe32 = as_uint16(pe), po32 = as_uint16(po);
  const uint16 pe_sw = __builtin_shufflevector(pe32, pe32, 1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10, 13, 12, 15, 14);
  const uint16 po_sw = __builtin_shufflevector(po32, po32, 1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10, 13, 12, 15, 14);
  *lo = select(pe32, po_sw, odd);
  *hi = select(pe_sw, po32, odd);
#else
  const ulong16 p = convert_ulong16(a) * convert_ulong16(b);
  *hi = convert_uint16(p >> 32);
  *lo = convert_uint16(p);
#endif
}
inline uint16 tof_mul_hi16(uint16 a, uint16 b) {
  uint16 hi, lo;
  tof_mul_hilo16(a, b, &hi, &lo);
  return hi;
}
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
// tof_uint (S empty) or an OpenCL uintN, with MULHI the high half of T's
// products (tof_mul_hi, or tof_mul_hiN for uintN).
#define TOF_MOD_OPS(T, S, MULHI)                                             \
  inline T tof_mod##S(T x, tof_uint n, tof_uint m) {                         \
    const tof_uint l = 32u - tof_clz(n - 1u);                                \
    const T t = MULHI(x, (T)(m));                                            \
    return x - ((t + ((x - t) >> 1)) >> (l - 1u)) * (T)(n);                  \
  }
TOF_MOD_OPS(tof_uint, , tof_mul_hi)

#endif
