// Consumes: pixel_list (the batch's raster pixel ids), RenderParams.
// Produces: one camera ray per path in queue A; resets the counters.
#include "common/args.cl"
#include "common/camera.cl"

__kernel void generate(STAGE_PARAMS) {
  uint i = get_global_id(0);
  if (i == 0) {
    counters[Q_RAYS_A] = P->path_capacity;
    counters[Q_RAYS_B] = 0;
    counters[Q_SHADOW] = 0;
    counters[Q_DEPTH] = 0;
  }
  if (i >= P->path_capacity) return;
  float3 o, d;
  float2 film;
  uint pixel, s;
  camera_sample(P, pixel_list, i, &o, &d, &film, &pixel, &s);
  ray_o[i] = (float4)(o, 0.0f);
  ray_d[i] = (float4)(d, 1.0f);  // camera rays see emitters like specular bounces do
  for (int b = 0; b < TOF_NBANDS; ++b) {
    BAND(throughput, b, i) = 1.0f;
    BAND(radiance, b, i) = 0.0f;
  }
  // Empty slots have rec_val 0; readers look at rec_len only where it is not.
  uint base = i * P->records_per_path;
  for (uint k = 0; k < P->records_per_path; ++k) rec_val[base + k] = 0.0f;
  first_len[i] = -1.0f;
  first_hit[i] = (float2)(-1.0f, -1.0f);
  film_pos[i] = film;
  queue_a[i] = i;
}
