// The camera's screen position and pinhole ray at the lane width LW
// (common/lanes.h): camera_ray (LW 1) and the lanes kernel's camera rays.
// Included once per width (the includer sets LW and includes common/lanes.h
// first).
#if (LW == 1 && !defined(TOF_CAMERA_LANES_1)) || (LW != 1 && !defined(TOF_CAMERA_LANES_PK))
#if LW == 1
#define TOF_CAMERA_LANES_1
#else
#define TOF_CAMERA_LANES_PK
#endif

// The screen-window position (sx, sy) of film position (fx, fy) in pixels.
inline void LN(camera_screen)(__constant RenderParams* P, lane_f fx, lane_f fy, lane_f* sx, lane_f* sy) {
  *sx = P->screen_min[0] + (fx / (float)P->width) * (P->screen_max[0] - P->screen_min[0]);
  *sy = P->screen_max[1] - (fy / (float)P->height) * (P->screen_max[1] - P->screen_min[1]);
}

// The perspective camera's unit camera-space direction through (sx, sy).
inline lane_f3 LN(camera_pinhole_dir)(__constant RenderParams* P, lane_f sx, lane_f sy) {
  return l3_normalize(l3(sx * P->tan_half_fov, sy * P->tan_half_fov, (lane_f)(1.0f)));
}

// A camera-space vector in world space (camera_to_world's 3 x 3; not normalised).
inline lane_f3 LN(camera_vector_to_world)(__constant RenderParams* P, lane_f3 v) {
  __constant const float* m = P->camera_to_world;
  return l3(m[0] * v.x + m[1] * v.y + m[2] * v.z, m[4] * v.x + m[5] * v.y + m[6] * v.z,
            m[8] * v.x + m[9] * v.y + m[10] * v.z);
}
#endif
