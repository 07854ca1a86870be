// The lane layer: one function body for a path vertex's arithmetic, compiled
// at two widths (docs/architecture.md, "The lane layer").
//   LW = 1: plain scalars, one path a work-item (the fused and wavefront
//     kernels, GPUs);
//   LW = BVH_PACKET (16 or 8): OpenCL vectors, one path a lane (trace_lanes
//     on CPUs; needs common/bvh.cl's packet types pkf, pki, pku).
// A generic file (common/*_lanes.cl) is written once with the names below and
// included once per width: before each inclusion the includer defines LW and
// includes this header (no include guard: every inclusion sets the layer
// for the current LW). LN(name) gives the function its width's name
// (name_1, name_pk), so both instances live in one program. LSFX(name) names
// the instances of the older suffix macros (TOF_LD_OPS, TOF_MOD_OPS: no
// suffix for scalars, _pk for packets).
//
// Types: lane_f, lane_i, lane_u (one value a lane) and lane_f3 (a 3-vector of
// lane_f with components .x .y .z: float3 at LW 1, a struct of three pkf
// otherwise). A broadcast is the cast (lane_f)(x) at both widths.
//
// Masks (lane_i) mean the same at both widths only through these helpers:
// a comparison gives 1 at LW 1 and -1 in vectors, scalar any()/all() test
// the sign bit, and select() on scalars tests nonzero (on vectors the sign
// bit). Build masks from comparisons, &, | and ! and l_mask_of; read them
// with l_sel, l_any, l_all and l_bits; never with ~, any() or all().
//   l_sel(a, b, m)  b where m, else a (select's argument order)
//   l_any(m), l_all(m)   whether any / every lane is set
//   l_bits(m), l_mask(bits)  a mask as lane bits (bit l: lane l) and back
//   l_mask_of(c)  a uniform condition c as a mask
//
// Arithmetic whose rounding differs between the forms: L_DOT3 and
// l3_normalize are the builtins dot and normalize at LW 1 (what the scalar
// kernels always used) and the component sums in vectors (what the lanes
// kernel always used; PoCL's vector builtins of float3 values do not
// vectorise across lanes). L_DOT3 is a macro, so its sum is contracted with
// the expression around it as the written-out form was. Both kernels keep
// their bytes; they agree with each other to rounding.
//
// The speed-critical forms live here: l_mul_hilo (Philox's 32 x 32 -> 64-bit
// products: tof_mul_hilo16 at 16 lanes, BENCHMARKS.md, "Where the lanes
// kernel's time goes"), and the sign-bit masks of pk_bits / pk_any.
#ifndef LW
#error "define LW (1 or BVH_PACKET) before including common/lanes.h"
#endif
#include "shared/fast_mod.h"
#include "common/float_bits.cl"

#undef lane_f
#undef lane_i
#undef lane_u
#undef lane_f3
#undef LN
#undef LSFX
#undef l_sel
#undef l_any
#undef l_all
#undef l_bits
#undef l_mask
#undef l_mask_of
#undef L_DOT3
#undef l3
#undef l3_neg
#undef l3_normalize
#undef l3_cross
#undef l3_lin3
#undef l_next_up
#undef l_to_float
#undef l_to_int
#undef l_mul_hilo

#define L_DOT3_COMPONENTS(a, b) ((a).x * (b).x + (a).y * (b).y + (a).z * (b).z)

#if LW == 1
#define lane_f float
#define lane_i int
#define lane_u uint
#define lane_f3 float3
#define LN(name) name##_1
#define LSFX(name) name
#define l_sel(a, b, m) ((m) ? (b) : (a))
#define l_any(m) ((m) != 0)
#define l_all(m) ((m) != 0)
#define l_bits(m) ((uint)((m) != 0))
#define l_mask(bits) ((int)((bits) & 1u))
#define l_mask_of(c) ((int)((c) ? 1 : 0))
#define L_DOT3(a, b) dot(a, b)
#define l3(x, y, z) ((float3)((x), (y), (z)))
#define l3_neg(v) (-(v))
#define l3_normalize(v) normalize(v)
#define l3_cross(a, b) cross(a, b)
#define l3_lin3(a, u, b, v, c, w) ((a) * (u) + (b) * (v) + (c) * (w))
#define l_next_up(v) next_float_up(v)
#define l_to_float(x) ((float)(x))
#define l_to_int(x) ((int)(x))
#define l_mul_hilo(a, b, hi, lo) lane_mul_hilo_1((a), (b), (hi), (lo))
#ifndef TOF_LANES_H_1
#define TOF_LANES_H_1
// Both halves of a 32 x 32 -> 64-bit product.
inline void lane_mul_hilo_1(uint a, uint b, uint* hi, uint* lo) {
  const ulong p = (ulong)a * (ulong)b;
  *hi = (uint)(p >> 32);
  *lo = (uint)p;
}
#endif

#elif LW == BVH_PACKET
#define lane_f pkf
#define lane_i pki
#define lane_u pku
#define lane_f3 pkf3
#define LN(name) name##_pk
#define LSFX(name) name##_pk
#define l_sel(a, b, m) select((a), (b), (m))
#define l_any(m) pk_any(m)
#define l_all(m) pk_all(m)
#define l_bits(m) pk_bits(m)
#define l_mask(bits) pk_mask(bits)
#define l_mask_of(c) ((pki)((c) ? -1 : 0))
#define L_DOT3(a, b) L_DOT3_COMPONENTS(a, b)
#define l3(x, y, z) pkf3_make((x), (y), (z))
#define l3_neg(v) pkf3_neg(v)
#define l3_normalize(v) pkf3_normalize(v)
#define l3_cross(a, b) pkf3_cross(a, b)
#define l3_lin3(a, u, b, v, c, w) pkf3_lin3(a, u, b, v, c, w)
#define l_next_up(v) pk_next_up(v)
#define l_to_float(x) BVH_PK_CAT(convert_float, BVH_PACKET)(x)
#define l_to_int(x) BVH_PK_CAT(convert_int, BVH_PACKET)(x)
#if BVH_PACKET == 16
#define l_mul_hilo(a, b, hi, lo) tof_mul_hilo16((a), (pku)(b), (hi), (lo))
#else
#define l_mul_hilo(a, b, hi, lo) lane_mul_hilo_pk((a), (b), (hi), (lo))
#endif
#ifndef TOF_LANES_H_PK
#define TOF_LANES_H_PK
typedef struct {
  pkf x, y, z;
} pkf3;
inline pkf3 pkf3_make(pkf x, pkf y, pkf z) {
  pkf3 v;
  v.x = x;
  v.y = y;
  v.z = z;
  return v;
}
inline pkf3 pkf3_neg(pkf3 v) { return pkf3_make(-v.x, -v.y, -v.z); }
// v / |v| by one reciprocal (the lanes kernel's form).
inline pkf3 pkf3_normalize(pkf3 v) {
  const pkf inv = 1.0f / sqrt(L_DOT3_COMPONENTS(v, v));
  return pkf3_make(v.x * inv, v.y * inv, v.z * inv);
}
inline pkf3 pkf3_cross(pkf3 a, pkf3 b) {
  return pkf3_make(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
// a u + b v + c w (scalars a, b, c).
inline pkf3 pkf3_lin3(pkf a, pkf3 u, pkf b, pkf3 v, pkf c, pkf3 w) {
  return pkf3_make(a * u.x + b * v.x + c * w.x, a * u.y + b * v.y + c * w.y, a * u.z + b * v.z + c * w.z);
}
#if BVH_PACKET != 16
// The products taken whole in 64-bit lanes (PoCL's mul_hi of uintN splits
// the factors into 16-bit halves).
inline void lane_mul_hilo_pk(pku a, uint b, pku* hi, pku* lo) {
  const BVH_PK_CAT(ulong, BVH_PACKET) p =
      BVH_PK_CAT(convert_ulong, BVH_PACKET)(a) * (BVH_PK_CAT(ulong, BVH_PACKET))((ulong)b);
  *hi = BVH_PK_CAT(convert_uint, BVH_PACKET)(p >> 32);
  *lo = BVH_PK_CAT(convert_uint, BVH_PACKET)(p);
}
#endif
#endif

#else
#error "LW must be 1 or BVH_PACKET"
#endif
