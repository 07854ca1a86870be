// A path's records (what the film reductions read, kernels/reduce/) and the
// two writers every integrator uses: path_start before the first ray and
// record_write for each contribution.
//
// Record slots of a tofpath path: with emitters a path can hit (area lights,
// an infinite light) two per depth, 2 depth (emission seen) and 2 depth + 1
// (light sample); without, only the light samples, one per depth. The host
// allocates records_per_path = maxdepth x that (host/render/render.cpp).
// tofbipath has a slot per strategy (s, t) (bdpt_slot, bdpt/bdpt_common.cl).
#ifndef TOF_RECORDS_CL
#define TOF_RECORDS_CL
#include "common/args.cl"

#if defined(TOF_HAS_AREA_LIGHTS) || defined(TOF_HAS_INFINITE_LIGHT)
#define TOF_EMISSION_RECORDS 1
#define REC_SLOT_EMISSION(depth) (2u * (depth))
#define REC_SLOT_LIGHT(depth) (2u * (depth) + 1u)
#else
#define REC_SLOT_LIGHT(depth) (depth)
#endif

// Path i's outputs before its first ray: no radiance, every record slot
// empty (rec_val 0: readers look at rec_len only where rec_val is not), no
// first hit yet, and the film position of its camera sample.
inline void path_start(__constant RenderParams* P, uint i, float2 film, __global float* radiance,
                       __global float* rec_val, __global float* first_len, __global float2* first_hit,
                       __global float2* film_pos) {
  for (int b = 0; b < TOF_NBANDS; ++b) BAND(radiance, b, i) = 0.0f;
  uint base = i * P->records_per_path;
  for (uint k = 0; k < P->records_per_path; ++k) rec_val[base + k] = 0.0f;
  first_len[i] = -1.0f;
  first_hit[i] = (float2)(-1.0f, -1.0f);
  film_pos[i] = film;
}

#undef LW
#define LW 1
#include "common/lanes.h"
#include "common/records_lanes.cl"

// A record's value: the band mean of a contribution of w c[b] per band.
inline float record_value(const float* c, float w) { return record_value_1(c, w); }

// Record `slot` of path i: a contribution of w c[b] per band at total path
// length len_m (m). Its band mean (record_value) goes to the record, its
// bands to the path's radiance (the image film).
inline void record_write(__constant RenderParams* P, __global float* radiance, __global float* rec_len,
                         __global float* rec_val, uint i, uint slot, float len_m, const float* c, float w) {
  for (int b = 0; b < TOF_NBANDS; ++b) {
    const float v = c[b] * w;  // rounded before the sum, as in record_value
    BAND(radiance, b, i) += v;
  }
  uint r = i * P->records_per_path + slot;
  rec_len[r] = len_m;
  rec_val[r] = record_value(c, w);
}
#endif
