// The one argument list every tofpath stage kernel takes, so the host binds
// the same buffers to every stage in the same order (host/render/render.cpp,
// PathBackend::bind): the scene buffers (kernels/shared/scene_buffers.h),
// the render parameters, the batch's pixels and counters, the ray
// queues and the path state (kernels/shared/path_state.h).
#ifndef TOF_ARGS_CL
#define TOF_ARGS_CL
#include "common/scene.cl"
#include "shared/path_state.h"

#define TOF_PATH_PARAM(type, name, mult) , __global type* restrict name
#define STAGE_PARAMS                                                                       \
  BATCH_PARAMS, __global uint *queue_a, __global uint *queue_b,                            \
      __global uint *shadow_queue TOF_PATH_STATE(TOF_PATH_PARAM)

// The same list as arguments, for a device function that takes STAGE_PARAMS.
#define TOF_PATH_ARG(type, name, mult) , name
#define STAGE_ARGS BATCH_ARGS, queue_a, queue_b, shadow_queue TOF_PATH_STATE(TOF_PATH_ARG)

// The path state's `mis` (common/mis.cl) is read and written where MIS or
// the optical path length is compiled in.
#if defined(TOF_HAS_MIS) || defined(TOF_OPTICAL_LENGTH)
#define TOF_MIS_STATE 1
#endif

// Band-major on GPUs (neighbouring work-items touch neighbouring words),
// path-major on CPUs (one path's bands share a cache line).
#ifdef TOF_BAND_MAJOR
#define BAND(arr, b, i) arr[(b) * P->path_capacity + (i)]
#else
#define BAND(arr, b, i) arr[(i) * TOF_NBANDS + (b)]
#endif
#endif
