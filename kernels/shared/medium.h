// Participating media (pbrt-v3 MakeNamedMedium, pbrt-v2 Volume), shared by
// the host (host/flatten/flatten_media.cpp) and the kernels
// (kernels/common/medium.cl). docs/media.md says what each field means.
//
// A path's medium is an index into the `media` scene buffer, -1 for vacuum.
// A surface's medium interface lives in its SurfaceInfo flags (below), so
// that surfaces with different interfaces are different SurfaceInfo entries.
// Coefficients are per metre at density 1 (spectra offsets, TOF_NBANDS
// floats each); the density is 1 for homogeneous media and the grid's or
// the exponential's value otherwise.
#ifndef TOF_MEDIUM_H
#define TOF_MEDIUM_H
#include "shared/compat.h"

#define MEDIUM_HOMOGENEOUS 0u   // pbrt-v3 "homogeneous": constant everywhere (no box)
#define MEDIUM_BOX 1u           // pbrt-v2 Volume "homogeneous": density 1 inside the box p0..p1, 0 outside
#define MEDIUM_GRID 2u          // pbrt-v3 "heterogeneous": GridDensityMedium's trilinear lookup
#define MEDIUM_GRID_V2 3u       // pbrt-v2 Volume "volumegrid": VolumeGridDensity's clamped lookup
#define MEDIUM_EXPONENTIAL 4u   // pbrt-v2 Volume "exponential": a exp(-b h), h along up from p0

// SurfaceInfo.flags: the surface's pbrt-v3 MediumInterface. Medium indices
// are stored plus one (0: vacuum) in 12 bits each.
#define SURF_INTERFACE 32u            // Material "" (or "none"/"interface") with media: no vertex, rays pass
#define SURF_MEDIUM_TRANSITION 64u    // inside != outside: a ray crossing here changes medium
#define SURF_MEDIUM_INSIDE_SHIFT 8u
#define SURF_MEDIUM_OUTSIDE_SHIFT 20u
#define SURF_MEDIUM_MASK 0xFFFu
#define TOF_MAX_MEDIA 4095
// Majorant grid cells per axis (at most; fewer where the density grid has fewer samples).
#define MEDIUM_MAJORANT_CELLS 16

typedef struct TOF_ALIGN(16) {
  float world_to_medium[12];  // row-major 3x4 affine: the recentred world to the medium's space
  float p0[4], p1[4];         // medium-space box (xyz): the grid's bounds, the pbrt-v2 region
  float up[4];                // exponential: unit up direction in medium space (xyz)
  tof_uint type;              // MEDIUM_*
  tof_uint sigma_a, sigma_s;  // spectra offsets (per metre at density 1)
  float g;                    // Henyey-Greenstein asymmetry
  float majorant;             // per metre: max density x max over bands of sigma_t (delta/ratio tracking)
  float exp_a, exp_b;         // exponential: density a exp(-b h); b per medium-space unit
  tof_uint data;              // grids: offset of nx*ny*nz densities in medium_data (x fastest)
  tof_int nx, ny, nz;
  tof_uint maj_data;          // the majorant grid: offset of mx*my*mz majorants (per metre) in medium_data
  tof_int mx, my, mz;         // its cells per axis over the box p0..p1 (0: none, `majorant` alone)
  tof_uint pad_[3];
} Medium;
#define TOF_LAYOUT_Medium(S, F)                                                                      \
  S(Medium, 176) F(Medium, world_to_medium, 0) F(Medium, p0, 48) F(Medium, p1, 64) F(Medium, up, 80) \
  F(Medium, type, 96) F(Medium, sigma_a, 100) F(Medium, sigma_s, 104) F(Medium, g, 108)             \
  F(Medium, majorant, 112) F(Medium, exp_a, 116) F(Medium, exp_b, 120) F(Medium, data, 124)         \
  F(Medium, nx, 128) F(Medium, ny, 132) F(Medium, nz, 136) F(Medium, maj_data, 140) F(Medium, mx, 144) \
  F(Medium, my, 148) F(Medium, mz, 152)
TOF_CHECK_LAYOUT(Medium)
#endif
