// Consumes: pixel_list (the batch's raster pixel ids), RenderParams.
// Produces: one camera ray per path in queue A; resets the counters.
#include "common/args.cl"
#include "common/camera.cl"
#include "common/records.cl"
#include "common/nlos.cl"  // Camera "nlos", compiled in by TOF_HAS_NLOS
#include "common/medium.cl"  // RAY_W: the camera's medium with TOF_HAS_MEDIA

// Path i's camera ray, unit throughput and empty outputs.
inline void path_generate(STAGE_PARAMS, uint i) {
  float2 film;
#ifdef TOF_HAS_NLOS
  {  // the first ray ends at the sensed wall point (common/nlos.cl)
    SCENE_INIT(sc);
    float4 o4, d4;
    nlos_path_start(&sc, P, pixel_list, i, &o4, &d4, &film);
    ray_o[i] = o4;
    ray_d[i] = d4;
  }
#else
  float3 o, d;
  uint pixel, s;
  camera_sample(P, pixel_list, i, &o, &d, &film, &pixel, &s);
  ray_o[i] = (float4)(o, 0.0f);
  ray_d[i] = (float4)(d, RAY_W(true, P->camera_medium - 1));  // camera rays see emitters like specular bounces do
#endif
  for (int b = 0; b < TOF_NBANDS; ++b) BAND(throughput, b, i) = 1.0f;
#ifdef TOF_MIS_STATE
  mis[i] = (float4)(0.0f, 0.0f, 1.0f, 0.0f);  // no glossy vertex yet; in air (index 1)
#endif
  path_start(P, i, film, radiance, rec_val, first_len, first_hit, film_pos);
}

__kernel void generate(STAGE_PARAMS) {
  uint i = get_global_id(0);
  if (i == 0) {
    counters[Q_RAYS_A] = P->path_capacity;
    counters[Q_RAYS_B] = 0;
    counters[Q_SHADOW] = 0;
    counters[Q_DEPTH] = 0;
  }
  if (i >= P->path_capacity) return;
  path_generate(STAGE_ARGS, i);
  queue_a[i] = i;
}
