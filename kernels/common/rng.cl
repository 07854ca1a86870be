// Counter-based random numbers (Random123 Philox4x32-10): a sample's numbers
// depend only on (seed, pixel, sample index, bounce, dimension), never on the
// work-group size, the batch split or the device, so a seed reproduces a
// render bit for bit.
#ifndef TOF_RNG_CL
#define TOF_RNG_CL
// Random123 recognises OpenCL by __OPENCL_VERSION__, which the drivers define
// (PoCL, NVIDIA, AMD) but a bare OpenCL C compiler does not (clang for
// nvptx64/amdgcn in tests/gpu_compile_check.py): it would fall through to
// clangfeatures.h, which is not in the kernel sources.
#if !defined(__OPENCL_VERSION__) && defined(__OPENCL_C_VERSION__)
#define __OPENCL_VERSION__ __OPENCL_C_VERSION__
#endif
#include "Random123/philox.h"

typedef struct {
  philox4x32_key_t key;
  philox4x32_ctr_t ctr;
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

inline float rng_u32_to_float(uint x) {
  // 24 random bits -> [0, 1)
  return (float)(x >> 8) * (1.0f / 16777216.0f);
}

// Four uniforms in [0,1); advances the counter.
inline float4 rng_next4(Rng* r) {
  philox4x32_ctr_t o = philox4x32(r->ctr, r->key);
  r->ctr.v[3]++;
  return (float4)(rng_u32_to_float(o.v[0]), rng_u32_to_float(o.v[1]),
                  rng_u32_to_float(o.v[2]), rng_u32_to_float(o.v[3]));
}

// Advances the counter as rng_next4 does, without computing the block.
inline void rng_skip4(Rng* r) { r->ctr.v[3]++; }

inline uint4 rng_next_u4(Rng* r) {
  philox4x32_ctr_t o = philox4x32(r->ctr, r->key);
  r->ctr.v[3]++;
  return (uint4)(o.v[0], o.v[1], o.v[2], o.v[3]);
}
#endif
