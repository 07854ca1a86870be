// Counter-based random numbers (Philox4x32-10, common/rng_lanes.cl): a sample's numbers
// depend only on (seed, pixel, sample index, bounce, dimension), never on the
// work-group size, the batch split or the device, so a seed reproduces a
// render bit for bit.
#ifndef TOF_RNG_CL
#define TOF_RNG_CL
#undef LW
#define LW 1
#include "common/lanes.h"
#include "common/rng_lanes.cl"

typedef struct {
  struct {
    uint v[2];
  } key;
  struct {
    uint v[4];
  } ctr;
} Rng;

// global_sample = pixel * total_spp + sample; stream = bounce * 16 + purpose.
inline Rng rng_make(uint seed, ulong global_sample, uint stream) {
  Rng r;
  r.key.v[0] = seed;
  r.key.v[1] = 0x9E3779B9u;
  r.ctr.v[0] = (uint)global_sample;
  r.ctr.v[1] = (uint)(global_sample >> 32);
  r.ctr.v[2] = stream;
  r.ctr.v[3] = 0;
  return r;
}

// 24 random bits -> [0, 1)
inline float rng_u32_to_float(uint x) { return u01_1(x); }

// Philox4x32-10 of the counter under the key (philox4x32_1, common/rng_lanes.cl).
inline uint4 rng_block(const Rng* r) {
  uint o0, o1, o2, o3;
  philox4x32_1(r->ctr.v[0], r->ctr.v[1], r->ctr.v[2], r->ctr.v[3], r->key.v[0], r->key.v[1], &o0, &o1, &o2, &o3);
  return (uint4)(o0, o1, o2, o3);
}

// Four uniforms in [0,1); advances the counter.
inline float4 rng_next4(Rng* r) {
  const uint4 o = rng_block(r);
  r->ctr.v[3]++;
  return (float4)(u01_1(o.x), u01_1(o.y), u01_1(o.z), u01_1(o.w));
}

// Advances the counter as rng_next4 does, without computing the block.
inline void rng_skip4(Rng* r) { r->ctr.v[3]++; }

inline uint4 rng_next_u4(Rng* r) {
  const uint4 o = rng_block(r);
  r->ctr.v[3]++;
  return o;
}
#endif
