// Consumes: the shadow queue (count in counters[Q_SHADOW]).
// Produces: one record per unoccluded light sample, in the path's slot
// 2 * depth + 1, and its bands added to the path's radiance.
#include "common/args.cl"
#include "common/bvh.cl"
#include "common/alpha.cl"  // cut-outs, compiled in by TOF_HAS_ALPHA

__kernel void intersect_shadow(STAGE_PARAMS) {
  uint n = counters[Q_SHADOW];
  uint j = get_global_id(0);
  if (j >= n) return;
  uint i = shadow_queue[j];
  uint depth = counters[Q_DEPTH];
  SCENE_GEOM_INIT(g);
  float4 so = shadow_o[i], sd = shadow_d[i];
  if (bvh_occluded(&g, so.xyz, sd.xyz, 0.0f, sd.w)) return;
  float sum = 0.0f;
  for (int b = 0; b < TOF_NBANDS; ++b) {
    float c = BAND(shadow_l, b, i);
    BAND(radiance, b, i) += c;
    sum += c;
  }
  uint slot = i * P->records_per_path + 2u * depth + 1u;
  rec_len[slot] = so.w;
  rec_val[slot] = sum * (1.0f / TOF_NBANDS);
}
