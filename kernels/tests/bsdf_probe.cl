// Test kernels for the BSDFs (tests/bsdf_test.cpp): bsdf_eval and
// bsdf_sample of kernels/common/material.cl for a batch of directions, in
// the shading frame n = +z, dpdu = +x, with a material and spectra table as
// flatten_materials builds them. Built with -DTOF_NBANDS=1.
#include "shared/render_types.h"
#include "common/material.cl"

inline ShadeMaterial probe_material(__global const Material* materials, uint mat) {
  ShadeMaterial sm;
  sm.m = materials[mat];
#ifdef TOF_HAS_TEXTURES
  sm.textured = 0u;
#endif
#ifdef TOF_HAS_ANISOTROPIC
  sm.tangent = (float3)(1.0f, 0.0f, 0.0f);
#endif
  return sm;
}

// Produces f(wo, wi) (band 0) and the mixture pdf bsdf_eval returns.
__kernel void bsdf_probe_eval(__global const Material* materials, __global const float* spectra, uint mat,
                              __global const float4* wo, __global const float4* wi, __global float2* out,
                              uint count) {
  uint i = get_global_id(0);
  if (i >= count) return;
  ShadeMaterial sm = probe_material(materials, mat);
  LobeWeights lw = material_lobes(&sm);
  float f[TOF_NBANDS];
  float pdf = bsdf_eval(&sm, spectra, lw, (float3)(0.0f, 0.0f, 1.0f), wo[i].xyz, wi[i].xyz, f);
  out[i] = (float2)(f[0], pdf);
}

// One wo, count samples with the numbers u[i]. Produces (wi, flag) with
// flag 0: no sample, 1: a non-specular sample, 2: a specular one; and
// (weight band 0, pdf_out).
__kernel void bsdf_probe_sample(__global const Material* materials, __global const float* spectra, uint mat,
                                float4 wo, __global const float4* u, __global float4* wi_out,
                                __global float2* w_out, uint count) {
  uint i = get_global_id(0);
  if (i >= count) return;
  ShadeMaterial sm = probe_material(materials, mat);
  LobeWeights lw = material_lobes(&sm);
  float3 wi = (float3)(0.0f);
  float weight[TOF_NBANDS];
  bool specular = false;
  float pdf = 0.0f;
  bool ok = bsdf_sample(&sm, spectra, lw, (float3)(0.0f, 0.0f, 1.0f), wo.xyz, u[i], &wi, weight, &specular, &pdf);
  wi_out[i] = (float4)(wi, ok ? (specular ? 2.0f : 1.0f) : 0.0f);
  w_out[i] = ok ? (float2)(weight[0], pdf) : (float2)(0.0f, 0.0f);
}
