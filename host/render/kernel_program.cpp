#include "render/kernel_program.h"
#include "render/bdpt.h"

#include "shared/geometry.h"

namespace tof {

namespace {

// A material trace_lanes evaluates in vector types: Lambertian alone, or black.
bool lanes_vector_material(const Material& m) {
  const float* w = m.lobe_weight;
  const bool black = w[0] == 0.0f && w[1] == 0.0f && w[2] == 0.0f && w[3] == 0.0f;  // an emitter's, often
  const bool lambert = m.kd != TOF_NO_SPECTRUM && w[0] == 1.0f && w[1] == 0.0f && w[2] == 0.0f && w[3] == 0.0f &&
                       m.sigma_a == 1.0f && m.sigma_b == 0.0f;
  return (black || lambert) && m.opacity >= 1.0f && m.glossy_fresnel != MAT_FRESNEL_BLEND &&
         m.distribution != MAT_DIST_DISNEY && m.refl_scale == TOF_NO_SPECTRUM && m.trans_scale == TOF_NO_SPECTRUM &&
         (m.distribution == MAT_DIST_BLINN || (m.ks == TOF_NO_SPECTRUM && !(m.mflags & MATM_GLOSSY_T)));
}

// A material whose lanes stay in the vector code and take the scalar
// bsdf_eval / bsdf_sample lane by lane (-DTOF_LANES_SCALAR_LOBES): a glossy
// reflection lobe (pbrt-v2's Blinn or pbrt-v3's Trowbridge-Reitz: metal,
// plastic), isotropic, maybe with Lambert, no specular, transmitting,
// Oren-Nayar, FresnelBlend or disney lobes, opaque.
bool lanes_scalar_material(const Material& m) {
  const float* w = m.lobe_weight;
  return w[1] > 0.0f && w[2] == 0.0f && w[3] == 0.0f && m.sigma_a == 1.0f && m.sigma_b == 0.0f &&
         m.opacity >= 1.0f && m.glossy_fresnel != MAT_FRESNEL_BLEND && m.distribution != MAT_DIST_DISNEY &&
         m.refl_scale == TOF_NO_SPECTRUM && m.trans_scale == TOF_NO_SPECTRUM && !(m.mflags & MATM_GLOSSY_T) &&
         m.alpha_u == m.alpha_v;  // isotropic: an anisotropic lobe's frame is material_at's dpdu
}

// A material's textures as the vector code evaluates them (material_at,
// lane by lane): none, or textured reflectances: Kd of a Lambertian
// material, Kd and Ks of a glossy one (lanes_scalar_material: plastic); no
// mix, bump map, opacity, roughness, eta or Oren-Nayar sigma textures.
bool lanes_textures(const Material& m, const MatTex* mt) {
  if (mt == nullptr || mt->flags == 0u) return true;
  const bool glossy = lanes_scalar_material(m);
  if (mt->flags != MATF_TEXTURED || !(lanes_vector_material(m) || glossy)) return false;
  for (int k = 0; k < MT_SLOTS; ++k)
    if (k != MT_KD && !(glossy && k == MT_KS) && mt->tex[k] >= 0) return false;
  return true;
}

}  // namespace

bool lanes_scene(const FlatScene& scene) {
  // Every scene but tofbipath's (its own program): media
  // (kernels/common/medium.cl: free flights, medium vertices and shadow
  // transmittance lane by lane), alpha cut-outs (the packet traversal's),
  // NLOS captures and the direct-lighting integrators (their vertices all
  // shade_vertex's, mark_lanes_materials).
  return !scene.integrator.bidirectional;
}

bool lanes_scalar_vertices(const FlatScene& scene) {
  for (std::size_t i = 0; i < scene.materials.size(); ++i)
    if (scene.materials[i].mflags & MATM_LANES_SCALAR) return true;
  return false;
}

void mark_lanes_materials(FlatScene& scene) {
  // Every vertex of an NLOS capture (Camera "nlos": the wall departure, the
  // arrival's weight and the laser spot as the light sample,
  // kernels/common/nlos.cl) and of the direct-lighting integrators
  // (tofdirect, directlighting, whitted: light samples at the first hit or
  // the ends of specular chains only) is shade_vertex's.
  const bool vector_vertices = scene.integrator.kind == IntegratorKind::Path && !scene.features.nlos;
  for (std::size_t i = 0; i < scene.materials.size(); ++i) {
    Material& m = scene.materials[i];
    const MatTex* mt = i < scene.mat_tex.size() ? &scene.mat_tex[i] : nullptr;
    // Glossy vertices with MIS weigh their light sample and the emitter
    // their BSDF ray finds: shade_vertex's.
    const bool in_vectors = vector_vertices &&
        (lanes_vector_material(m) || (lanes_scalar_material(m) && !scene.features.mis)) && lanes_textures(m, mt);
    m.mflags = in_vectors ? m.mflags & ~MATM_LANES_SCALAR : m.mflags | MATM_LANES_SCALAR;
    // pbrt-v3's metal and plastic (a Trowbridge-Reitz reflection with a
    // conductor's, a dielectric's or no Fresnel term, maybe over Lambert;
    // isotropic, untextured) in vectors: microfacet_lanes.cl's functions at
    // the packet width; other glossy lobes take bsdf_eval lane by lane.
    // pbrt-v2's Blinn lobes (metal, plastic, uber) the same way.
    const bool glossy = in_vectors && lanes_scalar_material(m) &&
                        (m.glossy_fresnel == MAT_FRESNEL_NONE || m.glossy_fresnel == MAT_FRESNEL_DIELECTRIC ||
                         m.glossy_fresnel == MAT_FRESNEL_CONDUCTOR) &&
                        m.p_transmit == 0.0f && (mt == nullptr || mt->flags == 0u);
    const bool tr = glossy && m.distribution == MAT_DIST_TR, blinn = glossy && m.distribution == MAT_DIST_BLINN;
    m.mflags = tr ? m.mflags | MATM_LANES_TR : m.mflags & ~MATM_LANES_TR;
    m.mflags = blinn ? m.mflags | MATM_LANES_BLINN : m.mflags & ~MATM_LANES_BLINN;
  }
}

bool lanes_scalar_lobes(const FlatScene& scene) {
  for (const Material& m : scene.materials)
    if (!lanes_vector_material(m) && !(m.mflags & MATM_LANES_SCALAR)) return true;
  return false;
}

Schedule resolve_schedule(Schedule requested, bool gpu, const FlatScene& scene) {
  if (requested != Schedule::Auto) return requested;
  // Scenes with glossy lanes too (lanes_scalar_lobes): the corner with a
  // rough metal floor rendered in 0.49x the fused kernel's time, and textured
  // ones (a checkerboard Kd on the corner's walls: 0.52x; plastic walls: 0.85x);
  // shade_vertex's lanes (glass, MIS, mix, bump maps, disney, ...) 0.5x to
  // 0.9x on rooms with a matte wall (docs/architecture.md): none slower.
  return gpu ? Schedule::Wavefront : lanes_scene(scene) ? Schedule::Lanes : Schedule::Fused;
}

KernelProgram kernel_program(const FlatScene& scene, bool gpu, int layout, Schedule schedule) {
  KernelProgram k;
  // tofbipath runs its own program (kernels/bdpt_program.cl), so the
  // unidirectional stages are untouched by it.
  k.main_file = scene.integrator.bidirectional ? "bdpt_program.cl" : "tof_program.cl";
  k.defines = scene.features.defines();
  // Band-major state on GPUs (coalesced), path-major on CPUs (one path's
  // bands in one cache line); --layout forces either, so the GPU layout is
  // tested on CPUs too.
  if (layout == 1 || (layout < 0 && gpu)) k.defines.push_back("-DTOF_BAND_MAJOR");
  // Packets of BVH_PACKET rays per work-item in the intersect stages
  // (kernels/common/packets.cl checks the kernels agree; the packet traversal
  // tests alpha cut-outs as bvh_traverse does).
  if (scene.integrator.bidirectional && bdpt_one_kernel(gpu)) k.defines.push_back("-DTOF_BDPT_ONE_KERNEL");
  if (!scene.integrator.bidirectional) {
    // The lanes kernel runs on CPUs only (PathBackend::bind), so GPUs do not
    // compile it, and only in lanes: a lanes scene rendered fused or in the
    // wavefront (--schedule) never launches it, so its program is the one
    // any other scene of those features builds.
    const bool lanes = !gpu && lanes_scene(scene) && resolve_schedule(schedule, gpu, scene) == Schedule::Lanes;
    // Media trace their rays alone too in the other kernels: a shadow ray
    // passes interface surfaces and its medium is in dir.w
    // (kernels/common/medium.cl); trace_lanes takes them lane by lane.
    k.rays_per_item = scene.features.media && !lanes ? 1 : BVH_PACKET;
    k.defines.push_back("-DTOF_RAYS_PER_ITEM=" + std::to_string(k.rays_per_item));
    if (lanes) {
      // A render in lanes launches trace_lanes alone (and the reductions
      // where it does not bin): the other stages stay out of the program,
      // whose cached binary PoCL parses at every start (corner: 65 -> 52 ms
      // in clBuildProgram, BENCHMARKS.md, "Start-up and the time outside kernels").
      k.defines.push_back("-DTOF_LANES_OK");
      if (lanes_scalar_lobes(scene)) k.defines.push_back("-DTOF_LANES_SCALAR_LOBES");
      if (lanes_scalar_vertices(scene)) k.defines.push_back("-DTOF_LANES_SCALAR_VERTEX");
      k.defines.push_back("-DTOF_LANES_PROGRAM");
    }
  }
  return k;
}

}  // namespace tof
