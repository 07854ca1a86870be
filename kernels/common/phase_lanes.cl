// The Henyey-Greenstein phase function at the lane width LW (common/lanes.h):
// one body for the scalar kernels (common/medium.cl's hg_phase and
// hg_sample call these) and the lanes kernel's medium vertices. Included
// once per width (the includer sets LW and includes common/lanes.h and
// common/sampling_lanes.cl first).
#if (LW == 1 && !defined(TOF_PHASE_LANES_1)) || (LW != 1 && !defined(TOF_PHASE_LANES_PK))
#if LW == 1
#define TOF_PHASE_LANES_1
#else
#define TOF_PHASE_LANES_PK
#endif

// Henyey-Greenstein with cos_fwd = cos(propagation direction, new direction):
// pbrt-v3's PhaseHG(dot(wo, wi), g) with wo = -d.
inline lane_f LN(hg_phase)(lane_f cos_fwd, lane_f g) {
  const lane_f denom = 1.0f + g * g - 2.0f * g * cos_fwd;
  return (1.0f / (4.0f * M_PI_F)) * (1.0f - g * g) / (denom * sqrt(fmax(denom, 1e-30f)));
}

// A direction about unit d distributed as hg_phase for the numbers (u0, u1)
// (the sample's weight is 1).
inline lane_f3 LN(hg_sample)(lane_f3 d, lane_f g, lane_f u0, lane_f u1) {
  const lane_f s = (1.0f - g * g) / (1.0f - g + 2.0f * g * u0);
  lane_f c = l_sel((1.0f + g * g - s * s) / (2.0f * g), 1.0f - 2.0f * u0, fabs(g) < 1e-3f);
  c = clamp(c, -1.0f, 1.0f);
  const lane_f st = sqrt(fmax((lane_f)(0.0f), 1.0f - c * c));
  lane_f cx, cy;
  LN(cos_sin_2pi)(u1, &cx, &cy);
  lane_f3 t, b;
  LN(make_frame)(d, &t, &b);
  return l3_normalize(l3(st * cx * t.x + st * cy * b.x + c * d.x, st * cx * t.y + st * cy * b.y + c * d.y,
                         st * cx * t.z + st * cy * b.z + c * d.z));
}
#endif
