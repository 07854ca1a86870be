// tofbipath (bidirectional path tracing with time-of-flight records;
// kernels/bdpt/) as a backend of the tile driver (tile_driver.h): a batch runs
//   bdpt_camera -> bdpt_light -> bdpt_connect -> <film>_accumulate
// one work-item per path in each; on CPUs the first three as one kernel,
// bdpt_paths: a path's subpaths are still in the core's cache when its
// connections read them (the same bytes; BENCHMARKS.md, "Transient
// efficiency against mitransient and the original"; TOF_BDPT_SPLIT=1
// launches them apart there too). Every path has bdpt_records_per_path
// slots (one per strategy (s, t)), reduced by the same film kernels as tofpath.
#include "render/bdpt.h"
#include "render/tile_driver.h"
#include "render/device_types.h"

#include "cl/runtime.h"
#include "shared/bdpt_types.h"

#include <cstdlib>
#include <iterator>
#include <string>
#include <memory>
#include <vector>

namespace tof {

namespace {

// The per-path state of TOF_BDPT_STATE (kernels/shared/bdpt_types.h): element
// sizes, counts per path, and each array's index in the bound state buffers.
using namespace device_types;
enum PerPath { kCAM_VERTS, kLIGHT_VERTS, kCAM_BANDS, kLIGHT_BANDS, kBANDS, kRECORDS, kONE };
using BdptField = StateField<PerPath>;
const BdptField kBdptFields[] = {TOF_BDPT_STATE(TOF_STATE_FIELD)};
struct BdptFieldIndex {
  enum : std::size_t { TOF_BDPT_STATE(TOF_STATE_INDEX) k_count };
};
static_assert(std::size(kBdptFields) == BdptFieldIndex::k_count);

// Elements per path of field f at maxdepth d with nb bands.
std::size_t elements(const BdptField& f, std::size_t d, std::size_t nb) {
  switch (f.count) {
    case kCAM_VERTS: return d + 1;
    case kLIGHT_VERTS: return d;
    case kCAM_BANDS: return (d + 1) * nb;
    case kLIGHT_BANDS: return d * nb;
    case kBANDS: return nb;
    case kRECORDS: return bdpt_records_per_path(static_cast<int>(d));
    case kONE: break;
  }
  return 1;
}

}  // namespace

bool bdpt_one_kernel(bool gpu) {
  const char* split = std::getenv("TOF_BDPT_SPLIT");
  return !gpu && !(split && std::string(split) == "1");
}

std::size_t bdpt_bytes_per_path(int max_depth, int nbands) {
  std::size_t bytes = 0;
  for (const BdptField& f : kBdptFields)
    bytes += f.elem * elements(f, static_cast<std::size_t>(max_depth), static_cast<std::size_t>(nbands));
  return bytes;
}

namespace {

class BdptBackend final : public IntegratorBackend {
 public:
  explicit BdptBackend(const FlatScene& scene)
      : scene_(scene), D_(static_cast<std::size_t>(scene.integrator.max_depth)),
        nb_(static_cast<std::size_t>(scene.features.nbands)), rpp_(bdpt_records_per_path(scene.integrator.max_depth)) {}

  std::uint32_t records_per_path() const override { return rpp_; }
  std::size_t bytes_per_path() const override {
    return bdpt_bytes_per_path(scene_.integrator.max_depth, scene_.features.nbands) + std::size_t(rpp_) * 4;
  }
  std::size_t cpu_batch_paths() const override { return std::size_t(1) << 16; }
  std::size_t min_batch_paths() const override { return 1; }
  // CPU work-groups: as the wavefront's (render.cpp), with a larger
  // private-memory estimate (each work-item runs whole subpaths: a traversal
  // stack and several band arrays).
  std::size_t private_bytes() const override { return 4096 + std::size_t(scene_.features.textures ? 96 : 48) * nb_; }
  tof_uint params_integrator() const override { return INTEGRATOR_PATH; }

  std::unique_ptr<BoundBackend> bind(cl::Context& ctx, cl::Program& prog, const BatchBuffers& bb,
                                     std::size_t capacity, std::size_t local) const override {
    auto b = std::make_unique<Bound>(local, bb.counters);
    // Which light each emitting primitive is (s = 0 needs its selection
    // probability): triangles first, then quadrics.
    std::vector<tof_uint> prim_light(scene_.tris.size() + scene_.quadrics.size() + 1, 0xFFFFFFFFu);
    const tof_uint quad_base = static_cast<tof_uint>(scene_.tris.size());
    for (std::size_t li = 0; li < scene_.lights.size(); ++li) {
      const Light& l = scene_.lights[li];
      if (l.type != LIGHT_AREA) continue;
      tof_uint idx = PRIM_INDEX(l.prim);
      std::size_t at = PRIM_KIND(l.prim) == PRIM_TRIANGLE ? idx : quad_base + idx;
      if (at < prim_light.size()) prim_light[at] = static_cast<tof_uint>(li);
    }
    b->prim_light = ctx.upload(prim_light);
    for (const BdptField& f : kBdptFields) b->state.push_back(ctx.alloc(capacity * elements(f, D_, nb_) * f.elem));
    // BDPT_PARAMS (kernels/bdpt/bdpt_common.cl): the scene, the parameters,
    // the batch's pixels and counters, the emitters' lights, the per-path state.
    b->fused = bdpt_one_kernel(ctx.device().is_gpu);
    for (int s = 0; s < kKernels; ++s) {
      if ((s == kOneKernel) != b->fused) continue;  // not in the program
      b->ks[s] = prog.kernel(kNames[s]);
      cl::KernelArgs args(b->ks[s], kNames[s]);
      render_setup::bind_scene(args, bb.scene);
      args.add(bb.params, bb.pixels, bb.counters, b->prim_light, quad_base, b->state).done();
    }
    return b;
  }

 private:
  static constexpr int kKernels = 4;
  static constexpr const char* kNames[kKernels] = {"bdpt_camera", "bdpt_light", "bdpt_connect", "bdpt_paths"};
  static constexpr int kOneKernel = 3;

  struct Bound final : BoundBackend {
    Bound(std::size_t l, const cl::Buffer& c) : local(l), counters(c) {}

    PathOutputs outputs() const override { return PathOutputs::of<BdptFieldIndex>(state); }

    void enqueue_batch(cl::Context& ctx, const RenderParams& rp) override {
      const std::size_t n = rp.path_capacity;
      ctx.fill_zero(counters);
      if (fused) {
        ctx.launch(ks[kOneKernel], n, local, kNames[kOneKernel]);
      } else {
        for (int k = 0; k < kOneKernel; ++k) ctx.launch(ks[k], n, local, kNames[k]);
      }
    }

    // counters[0] counts the batch's rays (zeroed before each batch).
    std::uint64_t rays(const cl_uint* cnt, std::uint64_t before) const override { return before + cnt[0]; }

    std::size_t local;
    const cl::Buffer& counters;
    cl::Buffer prim_light;
    std::vector<cl::Buffer> state;  // TOF_BDPT_STATE, in its order
    cl_kernel ks[kKernels] = {};
    bool fused = false;
  };

  const FlatScene& scene_;
  std::size_t D_, nb_;
  std::uint32_t rpp_;
};

}  // namespace

std::unique_ptr<IntegratorBackend> make_bdpt_backend(const FlatScene& scene) {
  return std::make_unique<BdptBackend>(scene);
}

}  // namespace tof
