// Structs shared by the host and the kernels for one render: the per-render
// constants, materials, lights. Spectra are TOF_NBANDS band means over
// [lambda_min, lambda_max] stored in one float table; structs hold offsets.
#ifndef TOF_RENDER_TYPES_H
#define TOF_RENDER_TYPES_H
#include "shared/compat.h"

#define TOF_NO_SPECTRUM 0xFFFFFFFFu

// Camera kinds.
#define CAM_PERSPECTIVE 0u
#define CAM_ORTHOGRAPHIC 1u

// Sampler kinds (the first two dimensions of every pixel sample; the rest are
// Philox random numbers).
#define SAMPLER_RANDOM 0u
#define SAMPLER_STRATIFIED 1u
#define SAMPLER_LOWDISCREPANCY 2u  // scrambled (0,2)-sequence; also "sobol"
#define SAMPLER_HALTON 3u

// Integrator kinds.
#define INTEGRATOR_DIRECT 0u  // tofdirect, directlighting: light sampled at the first hit only
#define INTEGRATOR_PATH 1u    // tofpath, path
#define INTEGRATOR_DIRECT_SPECULAR 2u  // directlighting, whitted: also at the ends of specular chains

// Per-render constants, one __constant block.
typedef struct TOF_ALIGN(16) {
  float camera_to_world[12];  // row-major 3x4, world recentred on the camera
  float screen_min[2];        // screen window
  float screen_max[2];
  float lens_radius, focal_distance;
  float tan_half_fov;  // perspective: tan(fov/2) along the shorter image axis
  tof_uint camera_type;

  tof_int width, height;     // film resolution (after crop: the full resolution)
  tof_uint pixel_count;      // pixels in this batch
  tof_uint spp_batch;        // samples per pixel in this batch

  tof_uint sample_offset;    // index of the batch's first sample within its pixel
  tof_uint total_spp;        // samples per pixel over the whole render
  tof_uint seed;
  tof_uint sampler_type;

  tof_uint strata_x, strata_y;  // stratified sampler
  tof_uint max_depth;           // vertices at which light is sampled
  tof_uint integrator;

  tof_uint num_lights;
  tof_uint records_per_path;
  float rr_threshold;        // Russian roulette starts below this throughput

  tof_uint rr_start_depth;
  tof_uint path_capacity;    // paths in this batch = pixel_count * spp_batch
  float scene_radius;        // for distant and infinite lights
  float film_range_m;        // histogram: records at or past this length are out of range

  float scene_center[3];
  tof_uint infinite_light;   // index of the infinite light, or TOF_NO_SPECTRUM

  float path_cut_m;          // paths are terminated once their length reaches this
  tof_uint lanes_accumulate; // trace_lanes bins its records into the histogram itself (no records, no reduction)
  tof_uint pixel_offset;     // lanes_accumulate: the batch's first pixel in the tile's pixel list and accumulators
  tof_uint ld_mod_magic;     // tof_mod_magic(total_spp) (shared/fast_mod.h): the padded Sobol' permutation's modulo
  tof_uint camera_medium;    // participating media: the camera's medium + 1, 0 for vacuum (shared/medium.h)
} RenderParams;
#define TOF_LAYOUT_RenderParams(S, F)                                                           \
  S(RenderParams, 192) F(RenderParams, camera_to_world, 0) F(RenderParams, screen_min, 48)      \
  F(RenderParams, screen_max, 56) F(RenderParams, lens_radius, 64)                              \
  F(RenderParams, focal_distance, 68) F(RenderParams, tan_half_fov, 72)                         \
  F(RenderParams, camera_type, 76) F(RenderParams, width, 80) F(RenderParams, height, 84)       \
  F(RenderParams, pixel_count, 88) F(RenderParams, spp_batch, 92)                               \
  F(RenderParams, sample_offset, 96) F(RenderParams, total_spp, 100) F(RenderParams, seed, 104) \
  F(RenderParams, sampler_type, 108) F(RenderParams, strata_x, 112)                             \
  F(RenderParams, strata_y, 116) F(RenderParams, max_depth, 120)                                \
  F(RenderParams, integrator, 124) F(RenderParams, num_lights, 128)                             \
  F(RenderParams, records_per_path, 132) F(RenderParams, rr_threshold, 136)                     \
  F(RenderParams, rr_start_depth, 140) F(RenderParams, path_capacity, 144)                      \
  F(RenderParams, scene_radius, 148) F(RenderParams, film_range_m, 152)                         \
  F(RenderParams, scene_center, 156) F(RenderParams, infinite_light, 168)                       \
  F(RenderParams, path_cut_m, 172) F(RenderParams, lanes_accumulate, 176)         \
  F(RenderParams, pixel_offset, 180) F(RenderParams, ld_mod_magic, 184) F(RenderParams, camera_medium, 188)
TOF_CHECK_LAYOUT(RenderParams)

// The paths of a batch that one work-item of trace_lanes renders
// (kernels/stages/trace_lanes.cl; the host launches ceil(paths / chunk) of
// them): about paths / 64, a multiple of 16 from 16 to 256, so that a batch
// still makes 64 work-items or more; where the kernel bins its records
// itself (accumulate), whole pixels, so that each pixel's histogram has one
// writer: k pixels of spp_batch samples, k * spp_batch <= 256 where a pixel
// fits, and 64 work-items or more where the batch has the pixels.
inline tof_uint lanes_chunk(tof_uint pixels, tof_uint spp_batch, tof_uint accumulate) {
  if (accumulate) {
    tof_uint k = 256u / spp_batch, most = pixels / 64u;
    k = k < most ? k : most;
    return (k > 1u ? k : 1u) * spp_batch;
  }
  tof_uint c = (pixels * spp_batch / 64u + 15u) & ~15u;
  return c < 16u ? 16u : c > 256u ? 256u : c;
}

// Materials are sums of lobes; absent lobes have TOF_NO_SPECTRUM.
#define MAT_FRESNEL_NONE 0u
#define MAT_FRESNEL_DIELECTRIC 1u
#define MAT_FRESNEL_CONDUCTOR 2u
#define MAT_FRESNEL_BLEND 3u  // substrate: kd and ks form pbrt's FresnelBlend (Ashikhmin-Shirley)
// The glossy lobe's microfacet distribution: pbrt-v2's Blinn (exponent) for
// pbrt-v2 files, pbrt-v3's Trowbridge-Reitz (alpha_u, alpha_v) for pbrt-v3
// files (kernels/common/material.cl, docs/materials.md).
#define MAT_DIST_BLINN 0u
#define MAT_DIST_TR 1u
// pbrt-v3's DisneyMaterial (kernels/common/material.cl bsdf_eval_disney,
// compiled in by TOF_HAS_DISNEY): kd is its colour, alpha_u / alpha_v the
// specular lobe's alphas, eta its index, p_transmit the probability of
// sampling the other side, and eta_spec the offset in the spectra table of
// its parameter block: DSN_COUNT scalars (DSN_*) followed by TOF_NBANDS
// luminance weights (pbrt's Spectrum::y() over the bands, summing to 1).
#define MAT_DIST_DISNEY 2u
#define DSN_METALLIC 0
#define DSN_ROUGHNESS 1
#define DSN_SPECTINT 2
#define DSN_ANISOTROPIC 3
#define DSN_SHEEN 4
#define DSN_SHEENTINT 5
#define DSN_CLEARCOAT 6
#define DSN_CCGLOSS 7      // GTR1 alpha: lerp(clearcoatgloss, 0.1, 0.001)
#define DSN_SPECTRANS 8
#define DSN_FLATNESS 9
#define DSN_DIFFTRANS 10   // difftrans / 2, as pbrt-v3's dt
#define DSN_THIN 11        // 1 for thin surfaces, else 0
#define DSN_P_DIFFUSE 12   // sampling probabilities of the strategies: cosine on wo's side,
#define DSN_P_DTRANS 13    // cosine on the other side (thin), Trowbridge-Reitz reflection,
#define DSN_P_SPEC 14      // GTR1 (clearcoat), Trowbridge-Reitz transmission; they sum to 1
#define DSN_P_CLEARCOAT 15
#define DSN_P_TRANS 16
#define DSN_LUM 17         // the luminance weights, TOF_NBANDS of them
#define DSN_COUNT 17
// Material.mflags.
#define MATM_REMAP 1u         // textured roughness goes through pbrt-v3's RoughnessToAlpha
#define MATM_GLOSSY_T 2u      // the glossy lobe also transmits (pbrt-v3 MicrofacetTransmission, index eta)
#define MATM_ROUGH_KT 4u      // kt is the glossy transmission's colour (rough glass), not a specular lobe
#define MATM_FR_SWAPPED 8u    // dielectric Fresnel as FresnelDielectric(eta, 1) (pbrt-v3 plastic)
#define MATM_REFRACTS 16u     // a transmission without kt enters index eta (disney with spectrans, not thin): optical path length
#define MATM_LANES_SCALAR 32u  // trace_lanes shades it lane by lane with shade_vertex (host/render/kernel_program.cpp)
#define MATM_LANES_BLINN 128u  // the same for pbrt-v2's Torrance-Sparrow lobe with the Blinn distribution (metal, plastic, uber)
#define MATM_LANES_TR 64u      // trace_lanes evaluates and samples it in vectors: a Trowbridge-Reitz reflection (metal, plastic), maybe over Lambert, untextured
typedef struct TOF_ALIGN(16) {
  tof_uint kd;          // Lambertian (Oren-Nayar when sigma > 0)
  tof_uint ks;          // glossy Torrance-Sparrow with a Blinn distribution
  tof_uint kr;          // perfect specular reflection
  tof_uint kt;          // perfect specular transmission
  tof_uint eta_spec;    // conductor eta (bands), glossy lobe
  tof_uint k_spec;      // conductor k (bands), glossy lobe
  tof_uint glossy_fresnel;
  tof_uint specular_fresnel;  // for kr/kt: dielectric (eta) or none
  float sigma_a, sigma_b;     // Oren-Nayar A and B
  float exponent;             // Blinn exponent (1 / roughness)
  float eta;                  // dielectric index
  float opacity;              // uber: probability of a surface event
  float lobe_weight[4];       // selection probabilities of kd, ks, kr, kt (host-computed)
  // translucent: kd and ks reflect scaled by refl_scale and transmit (the
  // lobe mirrored through the surface, pbrt's BRDFToBTDF) scaled by
  // trans_scale; p_transmit: probability of sampling the other side.
  tof_uint refl_scale, trans_scale;  // band tables, or TOF_NO_SPECTRUM
  float p_transmit;
  tof_uint distribution;      // MAT_DIST_*
  tof_uint mflags;            // MATM_*
  float alpha_u, alpha_v;     // Trowbridge-Reitz alphas along the shading frame's dpdu and its cross
} Material;
#define TOF_LAYOUT_Material(S, F)                                                              \
  S(Material, 96) F(Material, kd, 0) F(Material, ks, 4) F(Material, kr, 8) F(Material, kt, 12) \
  F(Material, eta_spec, 16) F(Material, k_spec, 20) F(Material, glossy_fresnel, 24)            \
  F(Material, specular_fresnel, 28) F(Material, sigma_a, 32) F(Material, sigma_b, 36)          \
  F(Material, exponent, 40) F(Material, eta, 44) F(Material, opacity, 48)                      \
  F(Material, lobe_weight, 52) F(Material, refl_scale, 68) F(Material, trans_scale, 72)        \
  F(Material, p_transmit, 76) F(Material, distribution, 80) F(Material, mflags, 84)             \
  F(Material, alpha_u, 88) F(Material, alpha_v, 92)
TOF_CHECK_LAYOUT(Material)

#define LIGHT_POINT 0u
#define LIGHT_SPOT 1u
#define LIGHT_DISTANT 2u
#define LIGHT_AREA 3u
#define LIGHT_INFINITE 4u
#define LIGHT_GONIOMETRIC 5u
#define LIGHT_PROJECTION 6u
#define LIGHT_TWOSIDED 1u
// Light.flags bits 8..19: with media, the light's medium + 1 (0: vacuum;
// shared/medium.h). Point, spot, goniometric and projection lights: the
// outside medium current at LightSource; area lights: their shape's outside
// medium (the side a ray leaves into follows the shape's interface).
// tofbipath's light subpaths start in it (kernels/bdpt/bdpt_kernels.cl).
#define LIGHT_MEDIUM_SHIFT 8u
#define LIGHT_MEDIUM(flags) ((int)(((flags) >> LIGHT_MEDIUM_SHIFT) & 0xFFFu) - 1)
// Goniometric, projection and mapped infinite lights keep their frame and
// image in the light_data buffer (layout: host/flatten/flatten_lights.cpp).
#define LIGHT_MAP_HEADER 24u
typedef struct TOF_ALIGN(16) {
  tof_uint type;
  tof_uint spectrum;  // intensity (point, spot), radiance (area, distant, infinite)
  tof_uint prim;      // area: primitive reference
  tof_uint flags;
  float pos[3];       // point, spot
  float cos_total;    // spot
  float dir[3];       // spot, distant: the direction light travels
  float cos_falloff;  // spot
  float area;         // area lights: triangle: world area; quadric: object area * |det M|
  float power;        // selection weight
  tof_uint data;      // goniometric, projection, infinite: header offset in light_data (0: none)
  float pad;
} Light;
#define TOF_LAYOUT_Light(S, F)                                                               \
  S(Light, 64) F(Light, type, 0) F(Light, spectrum, 4) F(Light, prim, 8) F(Light, flags, 12) \
  F(Light, pos, 16) F(Light, cos_total, 28) F(Light, dir, 32) F(Light, cos_falloff, 44)      \
  F(Light, area, 48) F(Light, power, 52) F(Light, data, 56) F(Light, pad, 60)
TOF_CHECK_LAYOUT(Light)

// Counters and queue slots on the device.
#define Q_RAYS_A 0
#define Q_RAYS_B 1
#define Q_SHADOW 2
#define Q_DEPTH 3
#define Q_TOTAL_LO 4  // rays traced so far (64 bits in two words)
#define Q_TOTAL_HI 5
#define Q_COUNT 8
#endif
