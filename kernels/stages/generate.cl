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
  uint local_pixel = i / P->spp_batch;
  uint s = P->sample_offset + i % P->spp_batch;
  uint pixel = pixel_list[local_pixel];
  uint px = pixel % (uint)P->width, py = pixel / (uint)P->width;
  Rng rng = rng_make(P->seed, (ulong)pixel * P->total_spp + s, 0);
  float2 uv = pixel_sample_2d(P, pixel, s, &rng);
  float4 u2 = rng_next4(&rng);
  float2 film = (float2)((float)px + uv.x, (float)py + uv.y);
  float3 o, d;
  camera_ray(P, film, (float2)(u2.x, u2.y), &o, &d);
  ray_o[i] = (float4)(o, 0.0f);
  ray_d[i] = (float4)(d, 1.0f);  // camera rays see emitters like specular bounces do
  for (int b = 0; b < TOF_NBANDS; ++b) {
    BAND(throughput, b, i) = 1.0f;
    BAND(radiance, b, i) = 0.0f;
  }
  uint base = i * P->records_per_path;
  for (uint k = 0; k < P->records_per_path; ++k) {
    rec_len[base + k] = 0.0f;
    rec_val[base + k] = 0.0f;
  }
  first_len[i] = -1.0f;
  film_pos[i] = film;
  queue_a[i] = i;
}
