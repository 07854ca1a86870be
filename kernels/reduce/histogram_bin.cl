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
// NaN, go to nbins, as floor's did. One body for the scalar form
// (histogram_bin, the reduction's) and OpenCL vector forms
// (TOF_HISTOGRAM_BIN_OPS(_pk, 16): histogram_bin_pk, trace_lanes'), written
// with select and convert_ so that both compute the same operations, lane by
// lane (tests/schedule_test.cpp: the lanes kernel's binning and the
// reduction's give the same file byte for byte).
#ifdef TOF_HAS_FP64
#define TOF_ACC_VEC(n) double##n
#define TOF_ACC_CONVERT(n) convert_double##n
#else
#define TOF_ACC_VEC(n) float##n
#define TOF_ACC_CONVERT(n) convert_float##n
#endif
#define TOF_HISTOGRAM_BIN_OPS(S, N) TOF_HISTOGRAM_BIN_OPS_(S, N)
#define TOF_HISTOGRAM_BIN_OPS_(S, N)                                                                  \
  inline uint##N histogram_bin##S(__constant RenderParams* P, float##N len, float binsize, uint nbins) { \
    const TOF_ACC_VEC(N) b = TOF_ACC_CONVERT(N)(len) / (acc_t)binsize;                               \
    long##N bin = select((long##N)(nbins), convert_long##N(b), convert_long##N(b < (TOF_ACC_VEC(N))((acc_t)nbins))); \
    bin = select(bin, bin - (long##N)(1), convert_long##N(TOF_ACC_CONVERT(N)(bin) > b));             \
    const long##N in = convert_long##N(len < P->film_range_m) & convert_long##N(bin >= (long##N)(0)) & \
                       convert_long##N(bin < (long##N)(nbins));                                       \
    return convert_uint##N(select((long##N)(nbins), bin, in));                                        \
  }
TOF_HISTOGRAM_BIN_OPS(, )
#endif
