// The scene as the kernels see it: one struct of __global pointers, one per
// buffer of TOF_SCENE_BUFFERS (kernels/shared/scene_buffers.h), built once at
// the top of each kernel from its parameters and passed by pointer to the
// device functions (traversal, interaction, lights, materials, textures).
//
//   __kernel void k(SCENE_PARAMS __constant RenderParams* P, ...) {
//     SCENE_INIT(sc);
//     ... light_sample(&sc, P, ...) ...
#ifndef TOF_SCENE_CL
#define TOF_SCENE_CL
#include "shared/geometry.h"
#include "shared/medium.h"
#include "shared/render_types.h"
#include "shared/scene_buffers.h"
#include "shared/texture_types.h"

#define TOF_SCENE_FIELD(type, name, member) __global const type* name;
typedef struct {
  TOF_SCENE_BUFFERS(TOF_SCENE_FIELD)
} Scene;
#undef TOF_SCENE_FIELD

// The kernels' scene parameters, each followed by a comma: every kernel
// takes them first (the host's bind_scene sets arguments 0 ..). They are
// named scene_<name>, so a kernel body reads the scene through its Scene.
#define TOF_SCENE_PARAM(type, name, member) __global const type* scene_##name,
#define SCENE_PARAMS TOF_SCENE_BUFFERS(TOF_SCENE_PARAM)
#define SCENE_GEOMETRY_PARAMS TOF_SCENE_GEOMETRY(TOF_SCENE_PARAM)
// What every kernel of both programs takes first: the scene, the render
// parameters, the batch's pixel ids and counters (the host's BatchBuffers,
// host/render/tile_driver.h, bound in this order by each backend's bind).
#define BATCH_PARAMS \
  SCENE_PARAMS __constant RenderParams *P, __global const uint *pixel_list, __global volatile uint *counters

// Declares Scene `s` filled from the kernel's scene parameters (in the
// struct's order); SCENE_GEOMETRY_INIT: from the geometry parameters only,
// the rest null (kernels that only trace, without alpha cut-outs).
#define TOF_SCENE_ARG(type, name, member) scene_##name,
#define TOF_SCENE_NULL(type, name, member) 0,
#define BATCH_ARGS TOF_SCENE_BUFFERS(TOF_SCENE_ARG) P, pixel_list, counters
#define SCENE_INIT(s) const Scene s = {TOF_SCENE_BUFFERS(TOF_SCENE_ARG)}
#define SCENE_GEOMETRY_INIT(s) const Scene s = {TOF_SCENE_GEOMETRY(TOF_SCENE_ARG) TOF_SCENE_SHADING(TOF_SCENE_NULL)}
#endif
