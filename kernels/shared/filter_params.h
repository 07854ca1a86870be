// The image film's reconstruction filter, shared by the host
// (host/film/film_image.cpp fills it from the scene's PixelFilter) and
// image_accumulate (kernels/reduce/film_accumulate.cl, __constant).
#ifndef TOF_FILTER_PARAMS_H
#define TOF_FILTER_PARAMS_H
#include "shared/compat.h"

// FilterParams.type: pbrt's pixel filters.
#define TOF_FILTER_BOX 0u
#define TOF_FILTER_GAUSSIAN 1u
#define TOF_FILTER_MITCHELL 2u
#define TOF_FILTER_TRIANGLE 3u
#define TOF_FILTER_SINC 4u

typedef struct {
  tof_uint type;              // TOF_FILTER_*
  float xwidth, ywidth;       // radius in pixels
  float alpha, exp_x, exp_y;  // gaussian: exp(-alpha x^2) - exp(-alpha width^2)
  float b, c;                 // mitchell
  float tau;                  // sinc
  float max_y;                // pbrt-v3 maxsampleluminance: brighter samples are scaled to it
  float pad[2];
} FilterParams;
#define TOF_LAYOUT_FilterParams(S, F)                                              \
  S(FilterParams, 48) F(FilterParams, type, 0) F(FilterParams, xwidth, 4)          \
  F(FilterParams, ywidth, 8) F(FilterParams, alpha, 12) F(FilterParams, exp_x, 16) \
  F(FilterParams, exp_y, 20) F(FilterParams, b, 24) F(FilterParams, c, 28)         \
  F(FilterParams, tau, 32) F(FilterParams, max_y, 36) F(FilterParams, pad, 40)
TOF_CHECK_LAYOUT(FilterParams)

#endif
