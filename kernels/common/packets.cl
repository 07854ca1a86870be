// The intersect stages' queue entries per work-item, TOF_RAYS_PER_ITEM, set
// by the host (render/kernel_program.cpp; see kernels/shared/geometry.h),
// which launches its work-items by the same number. Checked here, so a build
// that disagrees with the packet traversal fails instead of tracing wrongly.
#ifndef TOF_PACKETS_CL
#define TOF_PACKETS_CL
#include "shared/geometry.h"
#ifndef TOF_RAYS_PER_ITEM
#error "TOF_RAYS_PER_ITEM (1 or BVH_PACKET) comes from the host: render/kernel_program.cpp"
#endif
#if TOF_RAYS_PER_ITEM != 1 && TOF_RAYS_PER_ITEM != BVH_PACKET
#error "TOF_RAYS_PER_ITEM must be 1 or BVH_PACKET"
#endif
#endif
