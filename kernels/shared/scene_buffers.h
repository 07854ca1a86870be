// The scene's device buffers, declared once: X(element type on the device,
// name in the kernels and in the host's SceneBuffers, FlatScene member it is
// uploaded from). Expanded into
//   - the kernels' parameters and the device Scene struct that device
//     functions take by pointer (kernels/common/scene.cl: SCENE_PARAMS,
//     SCENE_INIT), in the tofpath stages (common/args.cl) and the tofbipath
//     kernels (bdpt/bdpt_common.cl) alike;
//   - the host's buffers, their upload and their binding, in this order
//     (host/render/render_setup.h: SceneBuffers, upload_scene, bind_scene),
//     with a check that each FlatScene array holds the element size the
//     kernels read.
// Adding a buffer is one line here (and its FlatScene member).
//
// The geometry comes first: it is what the traversal reads (kernels/common/
// bvh.cl), and the geometry probes (kernels/tests/intersect_probe.cl) take
// only it.
#ifndef TOF_SCENE_BUFFERS_H
#define TOF_SCENE_BUFFERS_H
#define TOF_SCENE_GEOMETRY(X)                                                                  \
  X(float4, nodes, bvh_cells)      /* BvhCell array: 4-wide nodes and triangle blocks (geometry.h) */ \
  X(uint, prims, prims)            /* primitive references in BVH2 leaf order */              \
  X(float4, positions, positions)  /* triangle vertices, world space (w unused) */           \
  X(TriIndex, tris, tris)                                                                    \
  X(Quadric, quadrics, quadrics)   /* spheres, disks and cylinders share one array */
#define TOF_SCENE_SHADING(X)                                                                   \
  X(float4, normals, normals)      /* per-vertex shading normals */                          \
  X(float2, uvs, uvs)              /* per-vertex (u, v) */                                   \
  X(SurfaceInfo, surfaces, surfaces)                                                         \
  X(Material, materials, materials)                                                          \
  X(float, spectra, spectra)       /* band tables, TOF_NBANDS floats each */                 \
  X(Light, lights, lights)                                                                   \
  X(float, light_cdf, light_cdf)   /* light selection CDF */                                 \
  X(float, light_data, light_data) /* light frames, images, sampling tables */               \
  X(TexNode, tex_nodes, tex_nodes) /* texture trees (texture_types.h) */                     \
  X(float, tex_data, tex_data)     /* image texels */                                        \
  X(MatTex, mat_tex, mat_tex)      /* per material: its texture-valued parameters */         \
  X(Medium, media, media)          /* participating media (medium.h) */                      \
  X(float, medium_data, medium_data) /* their density grids */
#define TOF_SCENE_BUFFERS(X) TOF_SCENE_GEOMETRY(X) TOF_SCENE_SHADING(X)
#endif
