// Bidirectional path tracing (tofbipath): one subpath vertex as the kernels
// store it (kernels/bdpt/*.cl) and the host sizes it (host/render/bdpt.cpp),
// and the per-path state they share (TOF_BDPT_STATE, below). Every path of a
// batch owns max_depth + 1 camera vertices and max_depth light vertices;
// their throughputs are separate band arrays.
#ifndef TOF_BDPT_TYPES_H
#define TOF_BDPT_TYPES_H
#include "shared/compat.h"

#define BDPT_DELTA 1u        // sampled by a specular (or pass-through) event: cannot be connected
#define BDPT_LIGHT 2u        // the light subpath's first vertex (on the light)
#define BDPT_DELTA_LIGHT 4u  // ... of a delta-position light (point, spot, goniometric, projection)
#define BDPT_SURFACE 8u      // lies on a surface: ng is meaningful (pdf conversions take its cosine)
#define BDPT_MEDIUM 16u      // a scattering event in a medium (TOF_HAS_MEDIA): the phase function is its BSDF
// flags bits 16..27: with media, the vertex's medium + 1 (0: vacuum): a
// medium vertex's own, a surface vertex's on the side its ray arrived from
// (the side a connection leaves into follows the surface's interface).
#define BDPT_MEDIUM_SHIFT 16u
#define BDPT_MEDIUM_BITS(medium) ((tof_uint)((medium) + 1) << BDPT_MEDIUM_SHIFT)
#define BDPT_VERTEX_MEDIUM(flags) ((int)(((flags) >> BDPT_MEDIUM_SHIFT) & 0xFFFu) - 1)
#define BDPT_NONE 0xFFFFFFFFu

#ifdef __OPENCL_C_VERSION__
#define BDPT_F4(name) float4 name
#else
#define BDPT_F4(name) alignas(16) float name[4]
#endif
typedef struct TOF_ALIGN(16) {
  BDPT_F4(p);   // xyz position; w: path length along the subpath from its origin (m)
  BDPT_F4(ng);  // xyz geometric normal (0 for point lights and medium vertices); w: pdf_fwd (area measure)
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

// tofbipath's per-path state, declared once as an X-macro: X(element type,
// name, elements per path). The kernels expand it into the last parameters
// of BDPT_PARAMS (bdpt/bdpt_common.cl), the host into its allocations, their
// binding, the bytes per path and the BdptFieldIndex::k_<name> indices by
// which it finds the film's inputs (host/render/bdpt.cpp). Elements per
// path, at maxdepth D:
// CAM_VERTS D + 1, LIGHT_VERTS D, CAM_BANDS and LIGHT_BANDS those times
// TOF_NBANDS (the vertices' throughputs), BANDS TOF_NBANDS, RECORDS
// records_per_path (one per strategy (s, t)), ONE 1.
#define TOF_BDPT_STATE(X)                                                     \
  X(BdptVertex, cam_v, CAM_VERTS)     /* camera subpath vertices */          \
  X(float, cam_beta, CAM_BANDS)       /* their throughputs */                \
  X(uint, cam_n, ONE)                 /* camera vertices stored */           \
  X(BdptVertex, light_v, LIGHT_VERTS) /* light subpath vertices */           \
  X(float, light_beta, LIGHT_BANDS)   /* their throughputs */                \
  X(uint, light_n, ONE)               /* light vertices stored */            \
  X(float, rec_len, RECORDS)          /* common/records.cl */                \
  X(float, rec_val, RECORDS)                                                 \
  X(float, radiance, BANDS)           /* everything the path delivered */    \
  X(float2, film_pos, ONE)            /* film position of the camera sample */ \
  X(float, first_len, ONE)            /* groundtruth d */                    \
  X(float2, first_hit, ONE)           /* groundtruth distance, depth */
#endif
