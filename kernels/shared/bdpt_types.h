// Bidirectional path tracing (tofbipath): one subpath vertex as the kernels
// store it (kernels/bdpt/*.cl) and the host sizes it (host/render/bdpt.cpp).
// Every path of a batch owns max_depth + 1 camera vertices and max_depth
// light vertices; their throughputs are separate band arrays.
#ifndef TOF_BDPT_TYPES_H
#define TOF_BDPT_TYPES_H
#include "shared/compat.h"

#define BDPT_DELTA 1u        // sampled by a specular (or pass-through) event: cannot be connected
#define BDPT_LIGHT 2u        // the light subpath's first vertex (on the light)
#define BDPT_DELTA_LIGHT 4u  // ... of a delta-position light (point, spot, goniometric, projection)
#define BDPT_SURFACE 8u      // lies on a surface: ng is meaningful (pdf conversions take its cosine)
#define BDPT_NONE 0xFFFFFFFFu

#ifdef __OPENCL_C_VERSION__
#define BDPT_F4(name) float4 name
#else
#define BDPT_F4(name) alignas(16) float name[4]
#endif
typedef struct TOF_ALIGN(16) {
  BDPT_F4(p);   // xyz position; w: path length along the subpath from its origin (m)
  BDPT_F4(ng);  // xyz geometric normal (0 for point lights); w: pdf_fwd (area measure)
  BDPT_F4(ns);  // xyz shading normal before bump mapping; w: pdf_rev (area measure)
  BDPT_F4(wo);  // xyz unit direction to the previous vertex; w unused
  BDPT_F4(h);   // the hit (t, prim bits, u, v): texture evaluation at connections
  tof_uint mat;     // material (after mix selection)
  tof_uint flags;   // BDPT_*
  tof_uint light;   // light vertex: light index
  tof_uint surface; // surface record
} BdptVertex;
#define TOF_LAYOUT_BdptVertex(S, F)                                                          \
  S(BdptVertex, 96) F(BdptVertex, p, 0) F(BdptVertex, ng, 16) F(BdptVertex, ns, 32)          \
  F(BdptVertex, wo, 48) F(BdptVertex, h, 64) F(BdptVertex, mat, 80) F(BdptVertex, flags, 84) \
  F(BdptVertex, light, 88) F(BdptVertex, surface, 92)
TOF_CHECK_LAYOUT(BdptVertex)
#endif
