// Consumes: the shadow queue (count in counters[Q_SHADOW]).
// Produces: one record per unoccluded light sample, in the path's slot
// 2 * depth + 1, and its bands added to the path's radiance.
//
// Packet any-hit traversal, BVH_PACKET queue entries per work-item, at every
// depth: measured 9 % faster end to end on the Cornell box than packets at
// depth 0 only (3.90-3.96 s against 4.22-4.35 s, 16 spp), with identical
// output; alpha cut-outs are tested in packets as by the single-ray
// traversal. With media every ray goes alone (TOF_RAYS_PER_ITEM 1,
// common/packets.cl: the host's decision, by which it also launches). Either
// way the same rays are found occluded.
#include "common/args.cl"
#include "common/bvh.cl"
#include "common/alpha.cl"  // cut-outs, compiled in by TOF_HAS_ALPHA
#include "common/records.cl"
#include "common/medium.cl"  // shadow_transmittance, compiled in by TOF_HAS_MEDIA

#include "common/packets.cl"  // TOF_RAYS_PER_ITEM, checked
#if TOF_RAYS_PER_ITEM > 1 && !defined(TOF_HAS_MEDIA)
#define TOF_SHADOW_PACKETS 1
#endif

// The record and radiance of the unoccluded light sample of path i.
inline void shadow_record(__constant RenderParams* P, __global const float* shadow_l, __global float* radiance,
                          __global float* rec_len, __global float* rec_val, uint i, uint depth, float len_m) {
  float c[TOF_NBANDS];
  for (int b = 0; b < TOF_NBANDS; ++b) c[b] = BAND(shadow_l, b, i);
  record_write(P, radiance, rec_len, rec_val, i, REC_SLOT_LIGHT(depth), len_m, c, 1.0f);
}

// Path i's shadow ray alone: its record where unoccluded (also the fused
// kernel's, trace_paths.cl).
inline void shadow_test_path(const Scene* sc, __constant RenderParams* P, __global const uint* pixel_list, uint i,
                             uint depth, __global const float4* shadow_o, __global const float4* shadow_d,
                             __global const float* shadow_l, __global float* radiance, __global float* rec_len,
                             __global float* rec_val, uint* stack_node, float* stack_t) {
  float4 so = shadow_o[i], sd = shadow_d[i];
#ifdef TOF_HAS_MEDIA
  // Through media and interface surfaces, the transmittance multiplied in.
  float tr[TOF_NBANDS];
  if (shadow_transmittance(sc, P, pixel_list, i, depth, so.xyz, sd.xyz, SHADOW_MEDIUM(sd.w), tr, stack_node, stack_t)) {
    float c[TOF_NBANDS];
    for (int b = 0; b < TOF_NBANDS; ++b) c[b] = BAND(shadow_l, b, i) * tr[b];
    record_write(P, radiance, rec_len, rec_val, i, REC_SLOT_LIGHT(depth), so.w, c, 1.0f);
  }
  return;
#endif
  Hit unused;
  if (!bvh_traverse_stack(sc, so.xyz, sd.xyz, 0.0f, sd.w, true, &unused, stack_node, stack_t))
    shadow_record(P, shadow_l, radiance, rec_len, rec_val, i, depth, so.w);
}

__kernel void intersect_shadow(STAGE_PARAMS) {
  SCENE_INIT(sc);
  uint n = counters[Q_SHADOW];
  uint depth = counters[Q_DEPTH];
  uint stack_node[BVH_STACK_SIZE];  // one stack for either traversal
  float stack_t[BVH_STACK_SIZE];
#ifdef TOF_SHADOW_PACKETS
  {
    uint j0 = get_global_id(0) * BVH_PACKET;
    if (j0 >= n) return;
    BvhPacket r;
    uint valid = bvh_packet_load(&r, shadow_queue, j0, n, shadow_o, shadow_d, true);
    pkf t, u, v;
    pku ref;
    uint occ = bvh_traverse_packet(&sc, &r, valid, true, &t, &ref, &u, &v, 0, stack_node, stack_t);
    #pragma unroll
    for (int l = 0; l < BVH_PACKET; ++l) {
      if (!((valid >> l) & 1u) || ((occ >> l) & 1u)) continue;
      uint i = shadow_queue[j0 + l];
      shadow_record(P, shadow_l, radiance, rec_len, rec_val, i, depth, shadow_o[i].w);
    }
    return;
  }
#endif
  uint j = get_global_id(0);
  if (j >= n) return;
  shadow_test_path(&sc, P, pixel_list, shadow_queue[j], depth, shadow_o, shadow_d, shadow_l, radiance, rec_len, rec_val,
                   stack_node, stack_t);
}
