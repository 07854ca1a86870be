// Test kernels for the geometry core (tests/intersect_test.cpp and
// bench/rays_bench.cpp): trace a buffer of rays through bvh_intersect_closest
// or bvh_occluded, and spawn secondary rays with offset_ray_origin.
#include "shared/geometry.h"
#include "common/bvh.cl"
#include "common/ray_offset.cl"

// The scene's geometry buffers first (kernels/shared/scene_buffers.h,
// TOF_SCENE_GEOMETRY: nodes, prims, positions, tris, quadrics; nodes is the
// BvhCell array of build_wide_bvh, prims the BVH2 leaf order), as Scene g.

#define PROBE_NO_HIT 0xFFFFFFFFu

// Consumes: rays as (origin.xyz, tmin) and (direction.xyz, tmax).
// Produces: mode 0 (closest): the Hit, prim = PROBE_NO_HIT on a miss;
//           mode 1 (any hit): prim = 1 when occluded, 0 otherwise.
__kernel void intersect_probe(SCENE_GEOMETRY_PARAMS __global const float4 *ray_o,
                              __global const float4 *ray_d, uint mode, __global Hit *out,
                              uint count) {
  uint i = get_global_id(0);
  if (i >= count) return;
  SCENE_GEOMETRY_INIT(g);
  float4 o = ray_o[i], d = ray_d[i];
  Hit h;
  h.t = INFINITY;
  h.prim = PROBE_NO_HIT;
  h.u = h.v = 0.0f;
  if (mode == 0) {
    bvh_intersect_closest(&g, o.xyz, d.xyz, o.w, d.w, &h);
  } else {
    h.prim = bvh_occluded(&g, o.xyz, d.xyz, o.w, d.w) ? 1u : 0u;
  }
  out[i] = h;
}

// Packets (bvh_traverse_packet): work-item j traces rays
// [BVH_PACKET j, BVH_PACKET (j + 1)) of the buffer, with the same inputs and
// outputs as intersect_probe.
__kernel void intersect_probe_packet(SCENE_GEOMETRY_PARAMS __global const float4 *ray_o,
                                     __global const float4 *ray_d, uint mode, __global Hit *out,
                                     uint count) {
  uint j0 = get_global_id(0) * BVH_PACKET;
  if (j0 >= count) return;
  SCENE_GEOMETRY_INIT(g);
  BvhPacket r;
  uint valid = 0u;
  #pragma unroll
  for (int l = 0; l < BVH_PACKET; ++l) {
    uint i = j0 + l < count ? j0 + l : j0;
    if (j0 + l < count) valid |= 1u << l;
    float4 o = ray_o[i], d = ray_d[i];
    r.ox[l] = o.x; r.oy[l] = o.y; r.oz[l] = o.z; r.tmin[l] = o.w;
    r.dx[l] = d.x; r.dy[l] = d.y; r.dz[l] = d.z; r.tmax[l] = d.w;
  }
  pkf t, u, v;
  pku ref;
  uint stack_node[BVH_STACK_SIZE];
  float stack_t[BVH_STACK_SIZE];
  if (mode == 0) {
    bvh_traverse_packet(&g, &r, valid, false, &t, &ref, &u, &v, 0, stack_node, stack_t);
    #pragma unroll
    for (int l = 0; l < BVH_PACKET; ++l) {
      if (!((valid >> l) & 1u)) continue;
      Hit h;
      h.t = ref[l] == PROBE_NO_HIT ? INFINITY : t[l];
      h.prim = ref[l];
      h.u = ref[l] == PROBE_NO_HIT ? 0.0f : u[l];
      h.v = ref[l] == PROBE_NO_HIT ? 0.0f : v[l];
      out[j0 + l] = h;
    }
  } else {
    uint occ = bvh_traverse_packet(&g, &r, valid, true, &t, &ref, &u, &v, 0, stack_node, stack_t);
    #pragma unroll
    for (int l = 0; l < BVH_PACKET; ++l) {
      if (!((valid >> l) & 1u)) continue;
      Hit h;
      h.t = INFINITY;
      h.prim = (occ >> l) & 1u;
      h.u = h.v = 0.0f;
      out[j0 + l] = h;
    }
  }
}

// Consumes: primary rays (as above) and a direction w per ray.
// Produces: the primary hit, the hit of the ray spawned from it along w with
// origin offset_ray_origin(p, p_err, n_g, w) and tmin = 0, and that origin.
__kernel void spawn_probe(SCENE_GEOMETRY_PARAMS __global const float4 *ray_o,
                          __global const float4 *ray_d, __global const float4 *spawn_w,
                          __global Hit *first, __global Hit *second, __global float4 *origin,
                          uint count) {
  uint i = get_global_id(0);
  if (i >= count) return;
  SCENE_GEOMETRY_INIT(g);
  float4 o = ray_o[i], d = ray_d[i];
  Hit h1, h2;
  h1.t = h2.t = INFINITY;
  h1.prim = h2.prim = PROBE_NO_HIT;
  h1.u = h1.v = h2.u = h2.v = 0.0f;
  origin[i] = (float4)(0.0f);
  if (bvh_intersect_closest(&g, o.xyz, d.xyz, o.w, d.w, &h1)) {
    float3 p, ng, perr;
    bvh_hit_surface(&g, o.xyz, d.xyz, &h1, &p, &ng, &perr);
    float3 w = spawn_w[i].xyz;
    float3 o2 = offset_ray_origin(p, perr, ng, w);
    origin[i] = (float4)(o2, 0.0f);
    bvh_intersect_closest(&g, o2, w, 0.0f, INFINITY, &h2);
  }
  first[i] = h1;
  second[i] = h2;
}

// The packet mask helpers of common/bvh.cl (pk_bits, pk_any, pk_all; the
// target's sign-bit instruction where it has one), against the portable
// OR of lane bits and OpenCL's any() and all(): masks[16 i .. 16 i + 15] is
// mask i; out[4 i ..] = pk_bits, the OR of lane bits, pk_any, pk_all, and
// out2[2 i ..] = any(), all().
__kernel void lane_mask_probe(__global const int* masks, __global uint* out, __global uint* out2, uint count) {
  uint i = get_global_id(0);
  if (i >= count) return;
  pki m = pk_vload(masks + i * BVH_PACKET);
  pki b = m & BVH_PK_LANEBITS;
  uint bits = 0u;
  for (int l = 0; l < BVH_PACKET; ++l) bits |= (uint)b[l];
  out[4 * i + 0] = pk_bits(m);
  out[4 * i + 1] = bits;
  out[4 * i + 2] = pk_any(m) ? 1u : 0u;
  out[4 * i + 3] = pk_all(m) ? 1u : 0u;
  out2[2 * i + 0] = any(m) ? 1u : 0u;
  out2[2 * i + 1] = all(m) ? 1u : 0u;
}
