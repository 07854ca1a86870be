// Philox4x32-10 (Random123's philox4x32: its rounds, multipliers and key
// schedule) and the uniforms made from its words, at the lane width LW
// (common/lanes.h): rng_next4 (LW 1) and the lanes kernel's packets draw
// the same numbers, bit for bit. Included once per width (the includer sets
// LW and includes common/lanes.h first).
// Each round's two products are taken whole, both halves from one multiply
// (l_mul_hilo: at 16 lanes tof_mul_hilo16, two vpmuludq on AVX-512).
#if (LW == 1 && !defined(TOF_RNG_LANES_1)) || (LW != 1 && !defined(TOF_RNG_LANES_PK))
#if LW == 1
#define TOF_RNG_LANES_1
#else
#define TOF_RNG_LANES_PK
#endif

inline void LN(philox4x32)(lane_u c0, lane_u c1, lane_u c2, lane_u c3, uint k0, uint k1, lane_u* o0, lane_u* o1,
                           lane_u* o2, lane_u* o3) {
  for (int r = 0; r < 10; ++r) {
    lane_u hi0, lo0, hi1, lo1;
    l_mul_hilo(c0, 0xD2511F53u, &hi0, &lo0);
    l_mul_hilo(c2, 0xCD9E8D57u, &hi1, &lo1);
    const lane_u n0 = hi1 ^ c1 ^ (lane_u)(k0), n2 = hi0 ^ c3 ^ (lane_u)(k1);
    c0 = n0;
    c1 = lo1;
    c2 = n2;
    c3 = lo0;
    k0 += 0x9E3779B9u;
    k1 += 0xBB67AE85u;
  }
  *o0 = c0;
  *o1 = c1;
  *o2 = c2;
  *o3 = c3;
}

// 24 random bits of x -> [0, 1).
inline lane_f LN(u01)(lane_u x) { return l_to_float(x >> 8) * (1.0f / 16777216.0f); }
#endif
