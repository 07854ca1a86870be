// Row-major 3x4 affine transforms, m[4 r + c] (Quadric's object_to_world and
// world_to_object, TexNode.xform, RenderParams.camera_to_world): the one
// place the kernels apply them.
//
// Two roundings of the same product are kept (one line of reason: merging them
// changes the last bit of about 70 % of the results on PoCL, so every render
// would change):
//   xform_point, xform_vector: rows loaded as float4, dot products (the
//     quadrics' object space, textures);
//   xform_point_madd, xform_vector_madd: products summed left to right (the
//     camera, area-light points on quadrics); also for __constant matrices
//     (the _const variants: OpenCL C 1.2 has no generic address space).
#ifndef TOF_XFORM_CL
#define TOF_XFORM_CL

inline float3 xform_point(__global const float* m, float3 p) {
  float4 r0 = vload4(0, m), r1 = vload4(1, m), r2 = vload4(2, m);
  return (float3)(dot(r0.xyz, p) + r0.w, dot(r1.xyz, p) + r1.w, dot(r2.xyz, p) + r2.w);
}
inline float3 xform_vector(__global const float* m, float3 v) {
  float4 r0 = vload4(0, m), r1 = vload4(1, m), r2 = vload4(2, m);
  return (float3)(dot(r0.xyz, v), dot(r1.xyz, v), dot(r2.xyz, v));
}
// Transpose of the 3x3 part applied to n: with m = world_to_object this maps
// an object-space normal to world space (normals transform with the inverse
// transpose).
inline float3 xform_normal(__global const float* m, float3 n) {
  float4 r0 = vload4(0, m), r1 = vload4(1, m), r2 = vload4(2, m);
  return r0.xyz * n.x + r1.xyz * n.y + r2.xyz * n.z;
}

#define TOF_XFORM_MADD(AS, SUFFIX)                                                        \
  inline float3 xform_point_madd##SUFFIX(AS const float* m, float3 p) {                   \
    return (float3)(m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3],                          \
                    m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],                          \
                    m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]);                       \
  }                                                                                       \
  inline float3 xform_vector_madd##SUFFIX(AS const float* m, float3 v) {                  \
    return (float3)(m[0] * v.x + m[1] * v.y + m[2] * v.z, m[4] * v.x + m[5] * v.y + m[6] * v.z, \
                    m[8] * v.x + m[9] * v.y + m[10] * v.z);                               \
  }
TOF_XFORM_MADD(__global, )
TOF_XFORM_MADD(__constant, _const)
#undef TOF_XFORM_MADD

#endif
