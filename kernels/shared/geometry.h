// Geometry as the kernels see it: a BVH2 over primitive references, triangles
// in world space, analytic quadrics with their transforms.
#ifndef TOF_GEOMETRY_H
#define TOF_GEOMETRY_H
#include "shared/compat.h"

// 32 bytes, two per cache line. Inner node: children at left_first and
// left_first + 1, count == 0. Leaf: prims[left_first .. left_first + count).
typedef struct TOF_ALIGN(16) {
  float lo[3];
  tof_int left_first;
  float hi[3];
  tof_int count;
} BvhNode;
TOF_STATIC_ASSERT(sizeof(BvhNode) == 32, "BvhNode layout");

// A primitive reference: kind in the top 3 bits, index in the rest.
#define PRIM_TRIANGLE 0u
#define PRIM_SPHERE 1u
#define PRIM_DISK 2u
#define PRIM_CYLINDER 3u
#define PRIM_KIND_SHIFT 29u
#define PRIM_INDEX_MASK 0x1FFFFFFFu
#define PRIM_MAKE(kind, index) (((kind) << PRIM_KIND_SHIFT) | (index))
#define PRIM_KIND(ref) ((ref) >> PRIM_KIND_SHIFT)
#define PRIM_INDEX(ref) ((ref) & PRIM_INDEX_MASK)

// Triangle: three indices into the vertex arrays and the surface it belongs to.
typedef struct TOF_ALIGN(16) {
  tof_uint v[3];
  tof_uint surface;  // index into SurfaceInfo
} TriIndex;

// Analytic quadric in its object space (pbrt's sphere, disk, cylinder).
// Row-major 3x4 affine transforms.
typedef struct TOF_ALIGN(16) {
  float object_to_world[12];
  float world_to_object[12];
  float radius;        // sphere, disk (outer), cylinder
  float zmin, zmax;    // sphere, cylinder; disk: zmin = height
  float phimax;        // radians
  float inner_radius;  // disk
  tof_uint surface;
  tof_uint pad[2];
} Quadric;
TOF_STATIC_ASSERT(sizeof(Quadric) == 128, "Quadric layout");

// What a hit needs to know about the surface a primitive belongs to.
#define SURF_REVERSE_ORIENTATION 1u
#define SURF_HAS_NORMALS 2u
#define SURF_HAS_UV 4u
typedef struct TOF_ALIGN(16) {
  tof_uint material;
  tof_int area_light;  // index into lights, -1 if none
  tof_uint flags;
  tof_uint pad;
} SurfaceInfo;

// Closest hit: distance along the (unnormalised) direction and the primitive's
// parametric coordinates (barycentrics b1, b2 for triangles; object-space
// phi and z-fraction for quadrics).
typedef struct {
  float t;
  tof_uint prim;
  float u, v;
} Hit;
#endif
