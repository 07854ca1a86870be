// The histogram film's binning, for its reduction (histogram_accumulate,
// reduce/film_accumulate.cl) and for trace_lanes, which bins its records
// itself where it can (RenderParams.lanes_accumulate): one definition, so
// both put a record in the same bin. acc_t: the reductions' arithmetic
// before the rounding to fixed point, double where the device has fp64.
#ifndef TOF_HISTOGRAM_BIN_CL
#define TOF_HISTOGRAM_BIN_CL
#include "shared/render_types.h"

#ifdef TOF_HAS_FP64
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double acc_t;
#define ACC_PI M_PI
#define ACC_C_M_PER_S 299792458.0
#else
// No double literal may reach a device without fp64 (tests/gpu_compile_check.py
// builds with cl_khr_fp64 off and -Werror).
typedef float acc_t;
#define ACC_PI M_PI_F
#define ACC_C_M_PER_S 299792458.0f
#endif

// The bin of a record of total path length len (m): floor(len / binsize),
// or nbins where it lies outside (at or past the range, negative, NaN).
// floor in acc_t: a length of exactly i * binsize lands in bin i.
// Truncation, one step down for negative fractions: floor() without PoCL's
// library call (the reduce stage 25 % faster); quotients from nbins on, and
// NaN, go to nbins, as floor's did.
inline uint histogram_bin(__constant RenderParams* P, float len, float binsize, uint nbins) {
  acc_t b = (acc_t)len / (acc_t)binsize;
  long bin = b < (acc_t)nbins ? (long)b : (long)nbins;
  if ((acc_t)bin > b) bin -= 1;
  return len < P->film_range_m && bin >= 0 && bin < (long)nbins ? (uint)bin : nbins;
}
#endif
