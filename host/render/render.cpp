// render_scene and the wavefront integrators' backend of the tile driver
// (tile_driver.h, which runs the tiles and batches). A batch runs
//   generate -> [intersect_closest -> shade -> intersect_shadow -> advance] x maxdepth
//   -> <film>_accumulate
// with no host synchronisation between stages: queue counts live on the
// device and every stage is launched at capacity and returns past the count.
#include "render/render.h"
#include "render/film_output.h"
#include "render/render_setup.h"
#include "render/bdpt.h"
#include "render/tile_driver.h"
#include "render/kernel_program.h"
#include "render/device_types.h"
#include "shared/geometry.h"

#include "cl/runtime.h"
#include "film/atomic_file.h"
#include "film/exr_writer.h"
#include "flatten/spectrum.h"
#include "shared/path_state.h"

#include <fmt/format.h>

#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <sstream>
#include <memory>
#include <stdexcept>
#include <utility>

namespace tof {

std::size_t peak_rss_bytes() {
  struct rusage ru {};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<std::size_t>(ru.ru_maxrss) * 1024u;
}

PendingCommit::PendingCommit(std::function<void()> commit)
    : thread_([this, c = std::move(commit)] {
        try {
          c();
        } catch (...) {
          error_ = std::current_exception();
        }
      }) {}

void PendingCommit::wait() {
  if (thread_.joinable()) thread_.join();
  waited_ = true;
  if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
}

PendingCommit::~PendingCommit() {
  if (thread_.joinable()) thread_.join();
  if (error_ && !waited_) {
    try {
      std::rethrow_exception(error_);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "toftracer: error: %s\n", e.what());
    } catch (...) {
      std::fprintf(stderr, "toftracer: error: the output's commit failed\n");
    }
  }
}

double seconds_since_process_start() {
  static const auto first = std::chrono::steady_clock::now();
  // Field 22 of /proc/self/stat: start time in clock ticks after boot.
  std::ifstream f("/proc/self/stat");
  std::string stat((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  auto rp = stat.rfind(')');
  timespec now {};
  if (rp != std::string::npos && clock_gettime(CLOCK_BOOTTIME, &now) == 0) {
    std::istringstream is(stat.substr(rp + 2));
    std::string field;
    for (int i = 3; i < 22 && is >> field; ++i) {
    }
    unsigned long long ticks = 0;
    if (is >> ticks) {
      double up = double(now.tv_sec) + double(now.tv_nsec) * 1e-9;
      return up - double(ticks) / double(sysconf(_SC_CLK_TCK));
    }
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - first).count();
}

std::size_t available_memory_bytes() {
  std::ifstream f("/proc/meminfo");
  std::string key;
  std::size_t kb = 0;
  std::string unit;
  while (f >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024u;
  return std::size_t(4) << 30;
}

std::size_t histogram_film_bytes(const FlatScene& s) {
  if (s.film.kind != FilmKind::Histogram || s.film.binsize_m <= 0.0) return 0;
  double bins = std::ceil(s.film.range_m / s.film.binsize_m);
  return static_cast<std::size_t>(double(s.sampler.pixels.size()) * bins * 8.0);
}

namespace {

// The path state (TOF_PATH_STATE): sizes, multiplicities, indices.
using namespace device_types;
enum Mult { kONE, kBANDS, kRECORDS };
using FieldInfo = StateField<Mult>;
const FieldInfo kPathFields[] = {TOF_PATH_STATE(TOF_STATE_FIELD)};
struct PathField {
  enum : std::size_t { TOF_PATH_STATE(TOF_STATE_INDEX) k_count };
};
static_assert(std::size(kPathFields) == PathField::k_count);

// tofpath, tofdirect and the steady-state integrators: the wavefront stages,
// the fused kernel or the lanes kernel (bind: which).
class PathBackend final : public IntegratorBackend {
 public:
  PathBackend(const FlatScene& scene, Schedule schedule)
      : scene_(scene), nb_(std::size_t(scene.features.nbands)), schedule_(schedule) {
    // Record slots (kernels/common/records.cl): a light sample per depth, and
    // an emission record per depth only where emitters can be hit.
    const bool emission_records = scene.features.area_lights || scene.features.infinite_light;
    rpp_ = (emission_records ? 2u : 1u) * static_cast<std::uint32_t>(scene.integrator.max_depth);
  }

  std::uint32_t records_per_path() const override { return rpp_; }
  std::size_t bytes_per_path() const override {
    std::size_t per_path = 3 * 4;  // queues
    for (const auto& f : kPathFields) per_path += f.elem * count(f);
    return per_path;
  }
  std::size_t cpu_batch_paths() const override { return std::size_t(1) << 18; }
  std::size_t min_batch_paths() const override { return 1024; }
  // CPU work-groups (render_setup.cpp): a work-item's private memory is
  // estimated at 1 KiB plus 16 bytes a band (32 with textures), fitted above
  // the measured limit (4096 items crash from 224 bands and run at 192, where
  // the estimate already says 13 MiB; shade keeps the throughput in a private
  // band array since issue 8, hence 16, not 12).
  // The fused kernel (trace_paths) holds the traversal stack
  // (BVH_STACK_SIZE x 8 bytes) besides shade's arrays.
  // The lanes kernel (trace_lanes) keeps BVH_PACKET paths' bands three
  // times (throughput, reflectance, contribution), two packets and the
  // camera rays made ahead (1 KiB).
  std::size_t private_bytes() const override {
    std::size_t b = 1024 + std::size_t(BVH_STACK_SIZE) * 8 + std::size_t(scene_.features.textures ? 32 : 16) * nb_;
    if (lanes_scene(scene_)) b += 5120 + 3 * std::size_t(BVH_PACKET) * 4 * nb_;
    return b;
  }
  // The lanes kernel's work-items each render whole pixels (hundreds of
  // paths): a work-group of one, so that PoCL's threads share a launch's
  // items evenly (interleaved against 64: corner kernels 5-6 % faster at 256
  // spp, 6.5-9 % at 1024, the Cornell box 11 %; BENCHMARKS.md, "Where the lanes kernel's time goes").
  std::size_t cpu_group_items() const override {
    return resolve_schedule(schedule_, false, scene_) == Schedule::Lanes ? 1 : IntegratorBackend::cpu_group_items();
  }
  tof_uint params_integrator() const override {
    return scene_.integrator.kind == IntegratorKind::Path ? INTEGRATOR_PATH
           : scene_.integrator.light_after_specular ? INTEGRATOR_DIRECT_SPECULAR
                                                    : INTEGRATOR_DIRECT;
  }

  std::unique_ptr<BoundBackend> bind(cl::Context& ctx, cl::Program& prog, const BatchBuffers& bb,
                                     std::size_t capacity, std::size_t local) const override {
    auto b = std::make_unique<Bound>(scene_, local, bb.rays_per_item);
    // CPUs run one work-item per path through every depth (trace_paths):
    // the path's state stays in the core's cache and no work-item waits on
    // a shared queue counter; GPUs keep the wavefront (same output either
    // way). Lambertian scenes (lanes_scene) run in lanes on CPUs
    // (trace_lanes: BVH_PACKET paths a work-item in vector types; the same
    // results to rounding).
    const bool gpu = ctx.device().is_gpu;
    if (schedule_ == Schedule::Lanes && gpu)
      throw std::runtime_error("--schedule lanes runs on CPU devices only; " + ctx.device().device_name + " is a GPU");
    b->mode = resolve_schedule(schedule_, gpu, scene_);
    // The lanes kernel uses no queues, and of the path state only the
    // outputs, which path_start writes in full before any reader sees them
    // (kernels/common/records.cl), and only where it does not bin itself:
    // neither is zero-filled (on a CPU device their pages stay untouched).
    // The other schedules keep zeroed buffers.
    auto alloc = [&](std::size_t bytes) {
      return b->mode == Schedule::Lanes ? ctx.alloc_uninitialized(bytes) : ctx.alloc(bytes);
    };
    b->qa = alloc(capacity * 4);
    b->qb = alloc(capacity * 4);
    b->qs = alloc(capacity * 4);
    for (const auto& f : kPathFields) b->state.push_back(alloc(capacity * count(f) * f.elem));
    // STAGE_PARAMS (kernels/common/args.cl): the scene, the parameters, the
    // batch's pixels and counters, the queues, the path state in its X-macro's order.
    // trace_lanes exists only in programs built with -DTOF_LANES_OK, and
    // with -DTOF_LANES_PROGRAM (kernel_program) it is the only stage.
    const int first = b->mode == Schedule::Lanes ? kLanes : 0;
    const int nstages = b->mode == Schedule::Lanes ? kStages : kStages - 1;
    for (int s = first; s < nstages; ++s) {
      cl_kernel k = prog.kernel(kStageNames[s]);
      b->stages[s] = k;
      cl::KernelArgs args(k, kStageNames[s]);
      render_setup::bind_scene(args, bb.scene);
      args.add(bb.params, bb.pixels, bb.counters, b->qa, b->qb, b->qs, b->state);
      if (s == kLanes) {  // the film's arguments: placeholders until bind_film
        b->film_arg = args.count();
        b->placeholder = ctx.alloc(16);
        args.add(b->placeholder, b->placeholder, 1.0f, cl_uint(0), b->placeholder);
      }
      args.done();
    }
    return b;
  }

 private:
  static constexpr int kStages = 7, kFused = 5, kLanes = 6;
  static constexpr const char* kStageNames[kStages] = {"generate", "intersect_closest", "shade", "intersect_shadow",
                                                       "advance", "trace_paths", "trace_lanes"};

  struct Bound final : BoundBackend {
    Bound(const FlatScene& s, std::size_t l, std::size_t per) : scene(s), local(l), rays_per_item(per) {}

    PathOutputs outputs() const override { return PathOutputs::of<PathField>(state); }

    bool bind_film(const Film& film, const FilmReduce& red) override {
      return mode == Schedule::Lanes && film.bind_in_kernel(stages[kLanes], film_arg, red);
    }

    void enqueue_batch(cl::Context& ctx, const RenderParams& rp) override {
      const std::size_t n = rp.path_capacity;
      if (mode == Schedule::Fused) {
        ctx.launch(stages[kFused], n, local, "trace_paths");
        return;
      }
      if (mode == Schedule::Lanes) {
        const std::size_t chunk = lanes_chunk(rp.pixel_count, rp.spp_batch, rp.lanes_accumulate);
        ctx.launch(stages[kLanes], (n + chunk - 1) / chunk, local, "trace_lanes");
        return;
      }
      ctx.launch(stages[0], n, local, "generate");
      for (int d = 0; d < scene.integrator.max_depth; ++d) {
        // The intersect stages trace bb.rays_per_item queue entries per
        // work-item (KernelProgram::rays_per_item, -DTOF_RAYS_PER_ITEM).
        const std::size_t per = rays_per_item;
        ctx.launch(stages[1], (n + per - 1) / per, local, "intersect_closest");
        ctx.launch(stages[2], n, local, "shade");
        ctx.launch(stages[3], (n + per - 1) / per, local, "intersect_shadow");
        ctx.launch(stages[4], 1, 0, "advance");
      }
    }

    // The device counts every ray of the render (Q_TOTAL, 64 bits).
    std::uint64_t rays(const cl_uint* cnt, std::uint64_t) const override {
      return (std::uint64_t(cnt[Q_TOTAL_HI]) << 32) | cnt[Q_TOTAL_LO];
    }

    const FlatScene& scene;
    std::size_t local, rays_per_item;
    Schedule mode = Schedule::Fused;  // resolved: never Auto
    cl::Buffer qa, qb, qs;
    std::vector<cl::Buffer> state;
    cl_kernel stages[kStages] = {};
    cl_uint film_arg = 0;     // trace_lanes: the index of its first film argument
    cl::Buffer placeholder;   // trace_lanes: its film buffers until bind_film
  };

  std::size_t count(const FieldInfo& f) const { return f.count == kONE ? 1 : f.count == kBANDS ? nb_ : rpp_; }

  const FlatScene& scene_;
  std::size_t nb_;
  std::uint32_t rpp_ = 0;
  Schedule schedule_;  // RenderOptions::schedule
};

}  // namespace

RenderStats render_scene(const FlatScene& scene, const RenderOptions& opts) {
  if (scene.integrator.bidirectional) return run_tiles(scene, opts, *make_bdpt_backend(scene));  // host/render/bdpt.cpp
  return run_tiles(scene, opts, PathBackend(scene, opts.schedule));
}

}  // namespace tof
