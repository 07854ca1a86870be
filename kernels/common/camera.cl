// pbrt-v2 cameras: raster (0,0) at the top left, the screen window spans the
// shorter image axis as [-1,1], camera space looks down +z with +x = image
// right (LookAt: up x dir) and +y = image up.
#ifndef TOF_CAMERA_CL
#define TOF_CAMERA_CL
#include "common/sampling.cl"

// Returns the world-space ray (unit direction) for a film position in pixels.
inline void camera_ray(__constant RenderParams* P, float2 film, float2 lens_u, float3* o,
                       float3* d) {
  float sx = P->screen_min[0] + (film.x / (float)P->width) * (P->screen_max[0] - P->screen_min[0]);
  float sy = P->screen_max[1] - (film.y / (float)P->height) * (P->screen_max[1] - P->screen_min[1]);
  float3 oc, dc;
  if (P->camera_type == CAM_ORTHOGRAPHIC) {
    oc = (float3)(sx, sy, 0.0f);
    dc = (float3)(0.0f, 0.0f, 1.0f);
  } else {
    oc = (float3)(0.0f, 0.0f, 0.0f);
    dc = normalize((float3)(sx * P->tan_half_fov, sy * P->tan_half_fov, 1.0f));
  }
  if (P->lens_radius > 0.0f) {
    float2 l = P->lens_radius * concentric_disk(lens_u);
    float ft = P->focal_distance / dc.z;
    float3 pf = oc + ft * dc;
    oc = oc + (float3)(l.x, l.y, 0.0f);
    dc = normalize(pf - oc);
  }
  *o = cam_xform_point(P->camera_to_world, oc);
  *d = normalize(cam_xform_vector(P->camera_to_world, dc));
}
#endif
