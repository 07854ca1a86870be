// The one argument list every stage kernel takes, so the host binds the same
// buffers to every stage in the same order (host/render/render.cpp).
#ifndef TOF_ARGS_CL
#define TOF_ARGS_CL
#include "shared/geometry.h"
#include "shared/render_types.h"
#include "shared/texture_types.h"
#include "shared/path_state.h"

#define TOF_PATH_PARAM(type, name, mult) , __global type* restrict name
#define STAGE_PARAMS                                                                        \
  __constant RenderParams *P, __global const float4 *nodes, __global const uint *prims,    \
      __global const float4 *positions, __global const float4 *normals,                    \
      __global const float2 *uvs, __global const TriIndex *tris,                           \
      __global const Quadric *quadrics, __global const SurfaceInfo *surfaces,              \
      __global const Material *materials, __global const float *spectra,                   \
      __global const Light *lights, __global const float *light_cdf,                       \
      __global const uint *pixel_list, __global volatile uint *counters,                   \
      __global uint *queue_a, __global uint *queue_b, __global uint *shadow_queue,         \
      __global const float *light_data, __global const TexNode *tex_nodes,                 \
      __global const float *tex_data, __global const MatTex *mat_tex                       \
      TOF_PATH_STATE(TOF_PATH_PARAM)

#define SCENE_GEOM_INIT(g)    \
  SceneGeom g;                \
  g.nodes = nodes;            \
  g.prims = prims;            \
  g.positions = positions;    \
  g.tris = tris;              \
  g.quadrics = quadrics;      \
  SCENE_GEOM_INIT_ALPHA(g)
#ifdef TOF_HAS_ALPHA
#define SCENE_GEOM_INIT_ALPHA(g) \
  g.surfaces = surfaces;         \
  g.uvs = uvs;                   \
  g.tex_nodes = tex_nodes;       \
  g.tex_data = tex_data;         \
  g.spectra = spectra
#else
#define SCENE_GEOM_INIT_ALPHA(g)
#endif

// Band-major on GPUs (neighbouring work-items touch neighbouring words),
// path-major on CPUs (one path's bands share a cache line).
#ifdef TOF_BAND_MAJOR
#define BAND(arr, b, i) arr[(b) * P->path_capacity + (i)]
#else
#define BAND(arr, b, i) arr[(i) * TOF_NBANDS + (b)]
#endif
#endif
