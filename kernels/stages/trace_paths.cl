// The CPU devices' render loop: one work-item follows path i through every
// depth (closest hit, shade, light sample's shadow ray, the next bounce)
// without queues, so the path's state stays in the core's cache from stage
// to stage and no work-item waits on a shared queue counter. The same device
// functions as the wavefront stages (path_generate, shade_path,
// shadow_record) and the single-ray traversal, whose hits are bit for bit
// the packets' (common/bvh.cl): the output is the wavefront's byte for byte
// (scripts/compare_renders.sh). GPUs keep the wavefront stages, whose
// coherent launches suit them (PathBackend, host/render/render.cpp).
#include "common/args.cl"
#include "common/bvh.cl"
#include "common/alpha.cl"  // cut-outs, compiled in by TOF_HAS_ALPHA
#include "common/queue.cl"

__kernel void trace_paths(STAGE_PARAMS) {
  SCENE_INIT(sc);
  uint stack_node[BVH_STACK_SIZE];
  float stack_t[BVH_STACK_SIZE];
  uint i = get_global_id(0);
  uint rays = 0u;
  if (i < P->path_capacity) {
    path_generate(STAGE_ARGS, i);
    for (uint depth = 0u; depth < P->max_depth; ++depth) {
      closest_hit_path(&sc, i, ray_o, ray_d, hit, stack_node, stack_t);
      ++rays;
      uint push = shade_path(STAGE_ARGS, i, depth);
      if (push & SHADE_SHADOW) {
        ++rays;
        shadow_test_path(&sc, P, pixel_list, i, depth, shadow_o, shadow_d, shadow_l, radiance, rec_len, rec_val, stack_node,
                         stack_t);
      }
      if (!(push & SHADE_CONTINUE)) break;
    }
  }
  count_rays(counters, rays);
}
