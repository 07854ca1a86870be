// Per-path state arrays, one entry per path of the batch (index = path id),
// declared once as an X-macro: X(type, name, multiplicity). The kernels expand
// it into parameters (common/args.cl), the host into allocations, their
// binding and the enum indices by which it finds the film's inputs
// (host/render/render.cpp: kPathFields, PathField::k_<name>), so adding a field is
// one line. Multiplicity: ONE, BANDS (TOF_NBANDS floats;
// the BAND() macro in common/args.cl picks the layout per device) or RECORDS (records_per_path,
// path-major: [path * records_per_path + slot]).
#ifndef TOF_PATH_STATE_H
#define TOF_PATH_STATE_H
#define TOF_PATH_STATE(X)                                                              \
  X(float4, ray_o, ONE)      /* xyz origin; w: path length so far (m) */              \
  X(float4, ray_d, ONE)      /* xyz unit direction; w: 1 after a specular bounce */   \
  X(float, throughput, BANDS)                                                          \
  X(float4, mis, ONE)        /* x: glossy vertex's BSDF pdf; y: distance since; z: eta (common/mis.cl) */ \
  X(float4, hit, ONE)        /* t, prim (uint bits), u, v; t < 0: no hit */           \
  X(float4, shadow_o, ONE)   /* xyz origin; w: total path length to the light (m) */  \
  X(float4, shadow_d, ONE)   /* xyz: to the light point; w: tmax */                    \
  X(float, shadow_l, BANDS)  /* the connection's contribution if unoccluded */         \
  X(float, rec_len, RECORDS) /* total path length of each record (m) */               \
  X(float, rec_val, RECORDS) /* band-mean radiance of each record; 0: empty slot */   \
  X(float, first_len, ONE)   /* groundtruth d: camera -> first hit -> light; < 0: none */ \
  X(float2, first_hit, ONE)  /* groundtruth: camera -> first hit (m), its depth (m); with first_len */ \
  X(float2, film_pos, ONE)   /* film position of the camera sample (pixels) */        \
  X(float, radiance, BANDS)  /* everything the path delivered (image film) */
#endif
