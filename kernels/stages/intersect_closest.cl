// Consumes: the ray queue of this depth (A on even depths, B on odd).
// Produces: hit[path] = (t, prim, u, v), t < 0 for a miss.
//
// Packet traversal at every depth, work-item j tracing entries
// [BVH_PACKET j, BVH_PACKET (j + 1)) (the host launches one work-item per
// packet); the hits are bit for bit those of single-ray traversal
// (kernels/common/bvh.cl). Camera rays are coherent; bounce rays less so, but
// consecutive queue entries are still samples of one pixel, and packets at
// every depth measured 9 % faster end to end on the Cornell box than packets
// for camera rays only, with identical output. With alpha cut-outs (which
// the packet traversal does not test) every ray goes alone: the host's
// TOF_RAYS_PER_ITEM (common/packets.cl), by which it also launches.
#include "common/args.cl"
#include "common/bvh.cl"
#include "common/alpha.cl"  // cut-outs, compiled in by TOF_HAS_ALPHA

#include "common/packets.cl"  // TOF_RAYS_PER_ITEM, checked
#if TOF_RAYS_PER_ITEM > 1
#define TOF_CLOSEST_PACKETS 1
#endif

// Path i's ray alone: hit[i] = (t, prim, u, v), t < 0 for a miss (also the
// fused kernel's, trace_paths.cl).
inline void closest_hit_path(const Scene* sc, uint i, __global const float4* ray_o, __global const float4* ray_d,
                             __global float4* hit, uint* stack_node, float* stack_t) {
  float4 o = ray_o[i], d = ray_d[i];
  Hit h;
  hit[i] = bvh_traverse_stack(sc, o.xyz, d.xyz, 0.0f, INFINITY, false, &h, stack_node, stack_t)
               ? (float4)(h.t, as_float(h.prim), h.u, h.v)
               : (float4)(-1.0f, 0.0f, 0.0f, 0.0f);
}

__kernel void intersect_closest(STAGE_PARAMS) {
  SCENE_INIT(sc);
  uint depth = counters[Q_DEPTH];
  uint n = counters[(depth & 1u) ? Q_RAYS_B : Q_RAYS_A];
  __global const uint* queue = (depth & 1u) ? queue_b : queue_a;
  uint stack_node[BVH_STACK_SIZE];  // one stack for either traversal
  float stack_t[BVH_STACK_SIZE];
#ifdef TOF_CLOSEST_PACKETS
  {
    uint j0 = get_global_id(0) * BVH_PACKET;
    if (j0 >= n) return;
    BvhPacket r;
    uint valid = bvh_packet_load(&r, queue, j0, n, ray_o, ray_d, false);
    pkf t, u, v;
    pku ref;
    bvh_traverse_packet(&sc, &r, valid, false, &t, &ref, &u, &v, 0, stack_node, stack_t);
    #pragma unroll
    for (int l = 0; l < BVH_PACKET; ++l) {
      if (!((valid >> l) & 1u)) continue;
      hit[queue[j0 + l]] = ref[l] != 0xFFFFFFFFu ? (float4)(t[l], as_float(ref[l]), u[l], v[l])
                                          : (float4)(-1.0f, 0.0f, 0.0f, 0.0f);
    }
    return;
  }
#endif
  uint j = get_global_id(0);
  if (j >= n) return;
  closest_hit_path(&sc, queue[j], ray_o, ray_d, hit, stack_node, stack_t);
}
