// Consumes: the ray queue of this depth (A on even depths, B on odd).
// Produces: hit[path] = (t, prim, u, v), t < 0 for a miss.
#include "common/args.cl"
#include "common/bvh.cl"
#include "common/alpha.cl"  // cut-outs, compiled in by TOF_HAS_ALPHA

__kernel void intersect_closest(STAGE_PARAMS) {
  uint depth = counters[Q_DEPTH];
  uint n = counters[(depth & 1u) ? Q_RAYS_B : Q_RAYS_A];
  uint j = get_global_id(0);
  if (j >= n) return;
  uint i = ((depth & 1u) ? queue_b : queue_a)[j];
  SCENE_GEOM_INIT(g);
  float4 o = ray_o[i], d = ray_d[i];
  Hit h;
  if (bvh_intersect_closest(&g, o.xyz, d.xyz, 0.0f, INFINITY, &h))
    hit[i] = (float4)(h.t, as_float(h.prim), h.u, h.v);
  else
    hit[i] = (float4)(-1.0f, 0.0f, 0.0f, 0.0f);
}
