// Multiple importance sampling of emitters at glossy vertices (tofpath,
// tofdirect, path, directlighting; docs/path-length.md), compiled in by
// TOF_HAS_MIS (a glossy material and an area or infinite light).
//
// A vertex whose material has a glossy lobe (bsdf_glossy) weighs its light
// sample by the power heuristic against the BSDF density of that direction,
// and the emitter its BSDF-sampled ray hits next by the power heuristic
// against light_sample's density of that point (its light selection, half
// by power and half uniform, included: area_light_pdf, infinite_light_pdf).
// Every other vertex keeps light sampling alone (the emitter its
// non-specular ray hits is not counted), as before: each vertex decides
// both of its weights, so the mix is unbiased, and scenes without glossy
// materials render the same bytes.
//
// The path state's `mis` (kernels/shared/path_state.h) carries from a
// glossy vertex to the next hit: x the BSDF density of the sampled
// direction (0: not a glossy vertex, or a specular lobe), y the distance
// travelled since that vertex through pass-through (uber opacity) surfaces,
// z the index of refraction of the medium the ray travels in (optical path
// length, TOF_OPTICAL_LENGTH), read and written where TOF_MIS_STATE is
// (common/args.cl).
#ifndef TOF_MIS_CL
#define TOF_MIS_CL
#include "common/light.cl"
#include "common/material.cl"

// The power heuristic (beta = 2) weight of the strategy with density a
// against the one with density b.
inline float mis_power(float a, float b) {
  float a2 = a * a, b2 = b * b;
  return a2 + b2 > 0.0f ? a2 / (a2 + b2) : 0.0f;
}

// Whether a vertex combines light and BSDF sampling: its material (after mix
// selection) has a glossy lobe. Lambertian, Oren-Nayar and purely specular
// vertices do not. A disney material's lobes (all sampled as its one lobe,
// lobe_weight[0]) are glossy.
inline bool bsdf_glossy(const ShadeMaterial* m, LobeWeights lw) {
  return lw.w_g > 0.0f || m->m.distribution == MAT_DIST_DISNEY;
}

// Whether a transmission through this material changes the medium (a
// dielectric interface: glass), for the optical path length. translucent's
// transmission is a thin sheet's and does not.
inline bool material_refracts(const ShadeMaterial* m) {
  return m->m.kt != TOF_NO_SPECTRUM || (m->m.mflags & MATM_REFRACTS) != 0u;
}
#endif
