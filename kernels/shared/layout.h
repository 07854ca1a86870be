// Every struct the host and the kernels share, each with its layout stated
// next to its definition (TOF_LAYOUT_<name>, kernels/shared/compat.h).
// Expanded by the layout probe (kernels/tests/layout_probe.cl) and its test
// (tests/layout_test.cpp), which compare the device's sizeof and offsetof
// of every field with the host's. A new shared struct is added here.
#ifndef TOF_LAYOUT_H
#define TOF_LAYOUT_H
#include "shared/bdpt_types.h"
#include "shared/filter_params.h"
#include "shared/geometry.h"
#include "shared/image_tile.h"
#include "shared/medium.h"
#include "shared/render_types.h"
#include "shared/texture_types.h"

#define TOF_SHARED_STRUCTS(X)                                                   \
  X(BvhNode) X(BvhCell) X(TriIndex) X(Quadric) X(SurfaceInfo) X(Hit)            \
  X(RenderParams) X(Material) X(Light) X(TexNode) X(MatTex) X(BdptVertex)       \
  X(FilterParams) X(ImageTile) X(Medium)
#endif
