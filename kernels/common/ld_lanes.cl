// The padded, Owen-scrambled Sobol' numbers (common/sampling.cl states the
// method) at the lane width LW (common/lanes.h): ld_sample2 (LW 1) and the
// lanes kernel's packets draw the same numbers, bit for bit. The integer
// steps are TOF_LD_OPS / TOF_MOD_OPS at that width (LSFX). Included once
// per width (the includer sets LW and includes common/lanes.h first).
#if (LW == 1 && !defined(TOF_LD_LANES_1)) || (LW != 1 && !defined(TOF_LD_LANES_PK))
#if LW == 1
#define TOF_LD_LANES_1
#else
#define TOF_LD_LANES_PK
TOF_LD_OPS(pku, _pk)
TOF_MOD_OPS(pku, _pk, BVH_PK_CAT(tof_mul_hi, BVH_PACKET))
#endif

// Element i of a pseudo-random permutation of [0, n) (Kensler 2013, as
// pbrt-v4's PermutationElement): rounds until the value falls in [0, n),
// each lane until its own does. m = tof_mod_magic(n)
// (RenderParams.ld_mod_magic): the final modulo by multiplications
// (shared/fast_mod.h), the same value as (i + p) % n.
inline lane_u LN(ld_permute)(lane_u i, uint n, uint m, lane_u p) {
  if (n <= 1u) return (lane_u)(0u);
  const uint w = ld_permute_mask(n);
  lane_i done = (lane_i)(0);
  do {
    i = l_sel(LSFX(ld_permute_round)(i, p, w), i, done);
    done |= i < (lane_u)(n);
  } while (!l_all(done));
  return LSFX(tof_mod)(i + p, n, m);
}

// Two numbers in [0,1) of 2D dimension `dim` for sample s of the pixel:
// Sobol' dimensions 0 (the radical inverse, reversed: idx itself) and 1.
inline void LN(ld_sample2)(__constant RenderParams* P, lane_u pixel, lane_u s, lane_u dim, lane_f* x, lane_f* y) {
  const lane_u h = LSFX(ld_hash)(P->seed, pixel, dim);
  const lane_u idx = LN(ld_permute)(s, P->total_spp, P->ld_mod_magic, h);
  *x = LN(u01)(LSFX(ld_owen_rev)(idx, LSFX(ld_mix32)(h ^ 0x68E31DA4u)));
  *y = LN(u01)(LSFX(ld_owen_rev)(LSFX(sobol2_bits_rev)(idx), LSFX(ld_mix32)(h ^ 0xB5297A4Du)));
}
#endif
