// pbrt-v2 cameras: raster (0,0) at the top left, the screen window spans the
// shorter image axis as [-1,1], camera space looks down +z with +x = image
// right (LookAt: up x dir) and +y = image up.
#ifndef TOF_CAMERA_CL
#define TOF_CAMERA_CL
#include "common/sampling.cl"
#include "common/xform.cl"
#undef LW
#define LW 1
#include "common/lanes.h"
#include "common/camera_lanes.cl"

// Returns the world-space ray (unit direction) for a film position in pixels.
inline void camera_ray(__constant RenderParams* P, float2 film, float2 lens_u, float3* o,
                       float3* d) {
  float sx, sy;
  camera_screen_1(P, film.x, film.y, &sx, &sy);
  float3 oc, dc;
  if (P->camera_type == CAM_ORTHOGRAPHIC) {
    oc = (float3)(sx, sy, 0.0f);
    dc = (float3)(0.0f, 0.0f, 1.0f);
  } else {
    oc = (float3)(0.0f, 0.0f, 0.0f);
    dc = camera_pinhole_dir_1(P, sx, sy);
  }
  if (P->lens_radius > 0.0f) {
    float2 l = P->lens_radius * concentric_disk(lens_u);
    float ft = P->focal_distance / dc.z;
    float3 pf = oc + ft * dc;
    oc = oc + (float3)(l.x, l.y, 0.0f);
    dc = normalize(pf - oc);
  }
  *o = xform_point_madd_const(P->camera_to_world, oc);
  *d = normalize(camera_vector_to_world_1(P, dc));
}
// The groundtruth film's first hit of a camera ray that leaves the camera
// along unit world direction d and hits at distance t (m): (distance, depth),
// distance = t (from the ray's origin: the pinhole, the lens point, or the
// orthographic film plane) and depth = the hit's camera-space z in metres,
// t times the cosine between d and the view axis (every camera ray starts at
// camera z = 0).
inline float2 camera_first_hit(__constant RenderParams* P, float t, float3 d) {
  float3 axis = normalize(xform_vector_madd_const(P->camera_to_world, (float3)(0.0f, 0.0f, 1.0f)));
  return (float2)(t, t * dot(d, axis));
}
// The camera ray of path i of the batch (pixel list order, spp_batch
// samples per pixel): its pixel sample, lens sample and film position, the
// same for the path and the bidirectional integrators. *pixel and *sample:
// the raster id and the sample index within the pixel.
inline void camera_sample(__constant RenderParams* P, __global const uint* pixel_list, uint i, float3* o,
                          float3* d, float2* film, uint* pixel, uint* sample) {
  uint s = P->sample_offset + i % P->spp_batch;
  uint px_id = pixel_list[i / P->spp_batch];
  uint px = px_id % (uint)P->width, py = px_id / (uint)P->width;
  Rng rng = rng_make(P->seed, (ulong)px_id * P->total_spp + s, 0);
  float2 uv = pixel_sample_2d(P, px_id, s, &rng);
  // The lens sample (a pinhole draws none: the camera's stream ends here).
  float4 u2 = (float4)(0.0f);
  if (P->lens_radius > 0.0f) {
    if (P->sampler_type == SAMPLER_LOWDISCREPANCY || P->sampler_type == SAMPLER_HALTON)
      u2.xy = ld_sample2(P, px_id, s, 1u);  // 2D dimension 1 (common/sampling.cl)
    else
      u2 = rng_next4(&rng);
  }
  *film = (float2)((float)px + uv.x, (float)py + uv.y);
  camera_ray(P, *film, (float2)(u2.x, u2.y), o, d);
  *pixel = px_id;
  *sample = s;
}
#endif
