// run_tiles: the tile and batch loop shared by every integrator (see
// tile_driver.h). A batch: write RenderParams, the backend's kernels, the
// film's reduction, then one wait and a read of the counters; a finished
// tile is folded into the output.
//
// Several devices (--device all, --device 0,2): each device has its own
// DeviceRun (context, queue, program built for it, scene buffers, path state)
// on its own thread, and the threads take pixel tiles from one shared queue,
// so a faster device takes more tiles. The render thread writes the finished
// tiles to the output in tile (raster) order (the image film's tiles
// gathered into bands of rows first). A pixel's samples all run on
// the device that took its tile, in the same batches of samples whatever the
// device and however many there are (the sample split is planned once), and
// every random number depends on (seed, pixel, sample, bounce) only, so the
// output is the same bytes as the one-device render on the first listed
// device (as long as the devices compute the same arithmetic).
#include "render/tile_driver.h"

#include "render/film_output.h"
#include "render/kernel_program.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace tof {

namespace {

// Work-items per work-group of the film reduction on CPU devices: 64, or 1024
// from 4096 items (PoCL starts each work-group at a cost, about 4 us: the
// Cornell box's 8 launches of 65,536 items took 35 ms more in groups of 64
// than in PoCL's own groups of 4096); the launch in the tile loop says why it
// is fixed.
std::size_t cpu_reduce_local(std::size_t items) { return items >= 4096 ? 1024 : 64; }

// A device's context and the programs built on it, by main file and
// options: a render's own, or kept for the later renders of this process
// (RenderOptions::reuse_devices: by device index and profiling, never freed,
// as the process ends with them).
struct DeviceContext {
  DeviceContext(const cl::DeviceInfo& dev, bool profiling) : ctx(dev, profiling) {}
  cl::Context ctx;
  std::map<std::string, std::unique_ptr<cl::Program>> programs;
};
std::mutex g_kept_m;
std::map<std::pair<int, bool>, DeviceContext*> g_kept;

DeviceContext& kept_context(const cl::DeviceInfo& dev, bool profiling) {
  std::lock_guard<std::mutex> lk(g_kept_m);
  DeviceContext*& k = g_kept[{dev.index, profiling}];
  if (!k) k = new DeviceContext(dev, profiling);
  return *k;
}

// What a render holds on one device: its context and queue, the scene's
// program specialised for it, the scene buffers, the per-batch buffers, the
// backend bound to them and the film's reduction.
struct DeviceRun {
  DeviceRun(const FlatScene& scene, const RenderOptions& opts, const cl::DeviceInfo& info, bool name_device)
      : dev(info),
        own(opts.reuse_devices ? nullptr : std::make_unique<DeviceContext>(dev, opts.profile)),
        held(own ? *own : kept_context(dev, opts.profile)),
        ctx(held.ctx) {
    ctx.begin_render();
    // The program and its -D options (kernel_program.cpp: the integrator's
    // program, the scene's features, the state layout for this device).
    const KernelProgram kp = kernel_program(scene, dev.is_gpu, opts.layout, opts.schedule);
    rays_per_item = kp.rays_per_item;
    std::string key = kp.main_file;
    for (const auto& d : kp.defines) key += " " + d;
    std::unique_ptr<cl::Program>& slot = held.programs[key];
    if (!slot) {
      slot = std::make_unique<cl::Program>(ctx.build(kp.main_file, kp.defines, [&] {
        if (opts.quiet) return;
        if (name_device)
          std::fprintf(stderr,
                       "building kernels for this scene's features on device %d (first run, cached afterwards)…\n",
                       dev.index);
        else
          std::fprintf(stderr, "building kernels for this scene's features (first run, cached afterwards)…\n");
      }));
      build_seconds = slot->build_seconds();
      // The compiler's warnings are kept next to the cache entry (KEY.log);
      // they reach the terminal only when asked for.
      if (opts.verbose && !opts.quiet && !slot->build_log().empty())
        std::fprintf(stderr, "kernel build messages (device %d, %s):\n%s%s", dev.index, dev.device_name.c_str(),
                     slot->build_log().c_str(), slot->build_log().back() == '\n' ? "" : "\n");
    }
    prog_ = slot.get();
  }

  // Uploads the scene, allocates the batch buffers for tiles of tile_pixels
  // traced pixels and batches of `capacity` paths, binds the backend and the
  // reduction (accumulators for acc_pixels pixels).
  void setup(const FlatScene& scene, const RenderOptions& opts, const render_setup::FilmPlan& fp,
             const IntegratorBackend& backend, std::size_t tile_pixels, std::size_t capacity,
             std::size_t acc_pixels) {
    using namespace render_setup;
    sb = upload_scene(ctx, scene);
    params = ctx.alloc(sizeof(RenderParams), nullptr, CL_MEM_READ_ONLY);
    pixels = ctx.alloc(tile_pixels * 4);
    counters = ctx.alloc(Q_COUNT * 4);
    local = cpu_local_size(dev, opts, backend.private_bytes(), backend.cpu_group_items());
    bound = backend.bind(ctx, prog(), BatchBuffers{params, pixels, counters, sb, rays_per_item}, capacity, local);
    const PathOutputs po = bound->outputs();
    red = setup_reduce(ctx, prog(), *fp.film, acc_pixels,
                       ReduceInputs{params, *po.rec_len, *po.rec_val, *po.first_len, *po.first_hit, *po.radiance,
                                    *po.film_pos});
    film_in_kernel = bound->bind_film(*fp.film, red);
  }

  cl::DeviceInfo dev;
  std::unique_ptr<DeviceContext> own;  // this render's own context, unless reuse_devices
  DeviceContext& held;                 // own, or the one kept for the process
  cl::Context& ctx;
  cl::Program& prog() { return *prog_; }
  double build_seconds = 0.0;  // this render's program build (0 where a kept one was reused)
  render_setup::SceneBuffers sb;
  cl::Buffer params, pixels, counters;
  std::size_t local = 0, rays_per_item = 1;
  std::unique_ptr<BoundBackend> bound;
  FilmReduce red;
  bool film_in_kernel = false;  // the path kernel can bin into red itself (BoundBackend::bind_film)
  std::uint64_t rays = 0, samples = 0;
  int tiles = 0;

 private:
  cl::Program* prog_ = nullptr;  // in held.programs
};

// A rendered tile waiting for the output: its accumulators, or a raw
// histogram's records.
struct TileResult {
  TileAcc acc;  // exact accumulators (and out-of-range energy)
  FilmOutput::RawTile raw;
};

// The shared queue of pixel tiles. Device threads take the next tile and hand
// back its result; the render thread waits for the results in tile order. A
// tile is handed out only while it is fewer than `window` tiles past the
// output, which bounds the finished tiles held on the host. Round robin
// (TOF_TILE_ROUND_ROBIN=1, for tests): device k takes tiles k, k + n, k + 2n,
// ... whatever the speeds, so that every device surely renders some.
class TileQueue {
 public:
  TileQueue(std::size_t ntiles, std::size_t window, std::size_t ndev, bool round_robin)
      : ntiles_(ntiles), window_(window), ndev_(ndev), round_robin_(round_robin) {
    for (std::size_t k = 0; k < ndev; ++k) rr_next_.push_back(k);
  }

  // Device k is built and set up.
  void ready() {
    {
      std::lock_guard<std::mutex> lk(m_);
      ++ready_;
    }
    cv_.notify_all();
  }
  // Waits until every device is ready; false if the render failed first.
  bool wait_ready() {
    std::unique_lock<std::mutex> lk(m_);
    cv_.wait(lk, [&] { return error_ || ready_ == ndev_; });
    return !error_;
  }
  // Tiles are handed out from now on (the progress bar has started).
  void open() {
    {
      std::lock_guard<std::mutex> lk(m_);
      open_ = true;
    }
    cv_.notify_all();
  }

  // The next tile for device k to render, once the queue is open; false when
  // none is left or the render failed.
  bool take(std::size_t k, std::size_t& tile) {
    std::unique_lock<std::mutex> lk(m_);
    std::size_t& next = round_robin_ ? rr_next_[k] : next_take_;
    cv_.wait(lk, [&] { return error_ || (open_ && (next >= ntiles_ || next < next_out_ + window_)); });
    if (error_ || next >= ntiles_) return false;
    tile = next;
    next += round_robin_ ? ndev_ : 1;
    return true;
  }
  void put(std::size_t tile, TileResult&& r) {
    {
      std::lock_guard<std::mutex> lk(m_);
      done_[tile] = std::move(r);
    }
    cv_.notify_all();
  }
  // Waits for the result of tile `next_out`; false if the render failed.
  bool next(TileResult& r) {
    std::unique_lock<std::mutex> lk(m_);
    cv_.wait(lk, [&] { return error_ || done_.count(next_out_) != 0; });
    if (error_) return false;
    auto it = done_.find(next_out_);
    r = std::move(it->second);
    done_.erase(it);
    return true;
  }
  // The tile from next() is out: devices may run one tile further. `spent`
  // holds accumulators the output is done with (FilmOutput::end_tile hands
  // back the tile before), kept for a device's next read_tile.
  void written(TileAcc&& spent) {
    {
      std::lock_guard<std::mutex> lk(m_);
      ++next_out_;
      if (spent.acc.capacity() != 0) spare_.push_back(std::move(spent));
    }
    cv_.notify_all();
  }
  // Accumulators allocated ahead (run_tiles: while the devices build).
  void add_spare(TileAcc&& t) {
    std::lock_guard<std::mutex> lk(m_);
    spare_.push_back(std::move(t));
  }
  // Accumulators to read a tile into: a spent tile's (its memory is
  // allocated and touched already) or empty ones.
  TileAcc spare() {
    std::lock_guard<std::mutex> lk(m_);
    if (spare_.empty()) return {};
    TileAcc t = std::move(spare_.back());
    spare_.pop_back();
    return t;
  }
  // The first failure ends the render: every waiting thread wakes and stops.
  void fail(std::exception_ptr e) {
    {
      std::lock_guard<std::mutex> lk(m_);
      if (!error_) error_ = e;
    }
    cv_.notify_all();
  }
  std::exception_ptr error() {
    std::lock_guard<std::mutex> lk(m_);
    return error_;
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  const std::size_t ntiles_, window_, ndev_;
  const bool round_robin_;
  bool open_ = false;
  std::size_t next_take_ = 0, next_out_ = 0, ready_ = 0;
  std::vector<std::size_t> rr_next_;
  std::map<std::size_t, TileResult> done_;
  std::vector<TileAcc> spare_;
  std::exception_ptr error_;
};

// The --profile figures: stage times summed over the devices, start-up up to
// the first launch on any device.
void finish_profile(const std::vector<std::unique_ptr<DeviceRun>>& runs, const FilmOutput& fo, double origin,
                    RenderStats& stats) {
  const auto now = std::chrono::steady_clock::now();
  stats.wall_seconds = seconds_since_process_start() - origin;
  bool launched = false;
  std::chrono::steady_clock::time_point first;
  for (const auto& r : runs) {
    if (!r || !r->ctx.launched()) continue;
    if (!launched || r->ctx.first_launch() < first) first = r->ctx.first_launch();
    launched = true;
    for (const auto& s : r->ctx.profile()) {
      auto it = std::find_if(stats.stages.begin(), stats.stages.end(), [&](const StageSeconds& x) { return x.stage == s.stage; });
      if (it == stats.stages.end()) {
        stats.stages.push_back({s.stage, s.seconds, s.launches});
      } else {
        it->seconds += s.seconds;
        it->launches += s.launches;
      }
    }
  }
  if (launched) stats.startup_seconds = stats.wall_seconds - std::chrono::duration<double>(now - first).count();
  stats.output_writer_seconds = fo.writer_seconds();
  stats.output_blocking_seconds = fo.blocking_seconds();
}

}  // namespace

RenderStats run_tiles(const FlatScene& scene, const RenderOptions& opts, const IntegratorBackend& backend) {
  using namespace render_setup;
  auto t_start = std::chrono::steady_clock::now();
  RenderStats stats;

  const FilmPlan fp = plan_film(scene, opts);  // fails now if the output cannot be written
  const PixelList& pixels = fp.pixels;
  const std::size_t npix = pixels.size();
  stats.film_bytes = histogram_film_bytes(scene);

  const std::vector<cl::DeviceInfo> devs = cl::select_devices(opts.device);
  const std::size_t ndev = devs.size();
  const cl::DeviceInfo& lead = devs.front();
  for (const auto& d : devs)
    if (d.has_fp64 != lead.has_fp64) {
      std::fprintf(stderr,
                   "toftracer: warning: the devices differ in fp64 (device %d has %s): their tiles accumulate in %s "
                   "precision, so the output is not byte-identical to a render on device %d alone\n",
                   d.index, d.has_fp64 ? "it" : "none", d.has_fp64 ? "double" : "float", lead.index);
      break;
    }

  if (npix == 0 && !opts.partial_path.empty()) {
    // An empty part (plan_film): its header, fingerprint and range, no pixels.
    base_params(scene, opts, backend.records_per_path(), stats);  // stats.outside_is_lower_bound
    FilmOutput fo(scene, fp, stats, opts, lead);
    stats.pending_commit = fo.finish(opts.defer_commit);
    stats.device_name = ndev == 1 ? lead.device_name : fmt::format("{} devices", ndev);
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    stats.peak_rss_bytes = peak_rss_bytes();
    return stats;
  }

  // The tiles and the samples per batch: planned once, from the first
  // listed device, and run by every device. Per-pixel sums of a batch are
  // added to the accumulators batch by batch, so the split of a pixel's
  // samples into batches must not depend on which device or how many
  // devices take its tile; the pixels a tile holds do not matter (a pixel's
  // sums are its own). With several devices the tiles are cut smaller: eight
  // or more a device, so that a faster one takes more, and each a part of
  // the memory budget, as more tiles are in flight. The image film's tiles
  // are rectangles traced with the filter's halo (image_tiles.h), gathered
  // in bands of rows on the render thread.
  const bool image = scene.film.kind == FilmKind::Image;
  const std::uint32_t rpp = backend.records_per_path();
  BatchPlan bp = plan_batches(scene, fp, opts, lead, backend.bytes_per_path(), backend.cpu_batch_paths(),
                              backend.min_batch_paths());
  // Tiles a device may run past the output. One device: two where two
  // tiles' accumulators fit the budget, so that it renders the next tile
  // while the render thread hands the last one to the writer (a window of
  // one held it back 3 ms now and then: BENCHMARKS.md, "Start-up and the time outside kernels").
  const std::size_t window = ndev == 1 ? (2 * bp.tile_pixels <= bp.budget_pixels ? 2 : 1) : 4 * ndev;
  if (ndev > 1) {
    const std::size_t traced = image ? std::size_t(bp.image.traced_total()) : npix;
    const std::size_t per_device = (traced + 8 * ndev - 1) / (8 * ndev);
    const std::size_t min_pixels = (std::size_t(4096) + bp.spp_batch - 1) / bp.spp_batch;  // 4096 paths a batch
    const std::size_t by_memory = std::max<std::size_t>(1, bp.budget_pixels * 2 / (ndev + window + 1));
    const std::size_t limit = std::min({std::max(per_device, min_pixels), by_memory, bp.tile_pixels});
    if (image)
      bp.tile_image(scene, pixels, limit);
    else
      bp.tile_pixels = limit;
    bp.capacity = bp.tile_pixels * bp.spp_batch;
  }
  const std::size_t tile_pixels = bp.tile_pixels;
  const std::uint32_t spp_batch = bp.spp_batch;
  // The pixel list's tiles: runs of tile_pixels, tile k from pixel
  // tile_at[k]. The text films' last tile is formatted and written after the
  // render, while the cores idle, so where it is large (1024 pixels or
  // more) its second half becomes a tile of its own, rendered while the
  // first half is written (a quarter rendered faster than the half before it
  // was written). The corner frame at 256 spp: the end of its last kernel to
  // the fsync of its output 20 -> 9-12 ms (BENCHMARKS.md, "Text output and the final fsync"). Tiles
  // hold whole pixels, so the output is the same.
  std::vector<std::size_t> tile_at;
  if (!image) {
    for (std::size_t t0 = 0; t0 < npix; t0 += tile_pixels) tile_at.push_back(t0);
    const std::size_t last = npix - tile_at.back();
    if (fp.streamed && tile_at.size() >= 2 && last >= 1024)
      tile_at.push_back(npix - last / 2);
    tile_at.push_back(npix);
  }
  const std::size_t ntiles = image ? bp.image.size() : tile_at.size() - 1;
  // Samples traced: the image film's halos included.
  const std::uint64_t traced_pixels = image ? bp.image.traced_total() : std::uint64_t(npix);

  // Render parameters common to all batches.
  RenderParams rp_base = base_params(scene, opts, rpp, stats);
  rp_base.integrator = backend.params_integrator();

  FilmOutput fo(scene, fp, stats, opts, lead);  // opens the output now: an unwritable path fails here
  const std::uint32_t nsamples = fp.sample_end - fp.sample_begin;  // --samples
  // Started once every device has built its program (the cold-build message
  // comes first) and runs from the first tile.
  std::optional<Progress> progress;
  std::mutex progress_m;
  std::uint64_t done = 0;
  const char* rr = std::getenv("TOF_TILE_ROUND_ROBIN");
  // TOF_LANES_RECORDS=1 (for tests): the lanes kernel writes records for the
  // reduction even where it could bin them itself (the same bytes).
  const char* lr = std::getenv("TOF_LANES_RECORDS");
  const bool lanes_records = lr && std::string(lr) == "1";
  TileQueue queue(ntiles, window, ndev, rr && std::string(rr) == "1");
  std::vector<std::unique_ptr<DeviceRun>> runs(ndev);

  // A device thread: build and set up, then render the tiles it takes.
  auto device_thread = [&](std::size_t k) {
    try {
      runs[k] = std::make_unique<DeviceRun>(scene, opts, devs[k], ndev > 1);
      DeviceRun& d = *runs[k];
      d.setup(scene, opts, fp, backend, tile_pixels, bp.capacity, bp.acc_pixels);
      queue.ready();
      const PathOutputs po = d.bound->outputs();
      cl::Context& ctx = d.ctx;
      RenderParams rp = rp_base;
      std::size_t tile = 0;
      std::vector<cl_uint> ids;
      while (queue.take(k, tile)) {
        // The pixels traced (tp) and those reduced (items): a run of the
        // pixel list, or an image tile's traced rectangle and its interior.
        std::size_t tp = 0, items = 0;
        ids.clear();
        if (image) {
          const PixelRect t = bp.image.traced(tile);
          for (int y = t.y0; y < t.y1; ++y)
            for (int x = t.x0; x < t.x1; ++x)
              ids.push_back(cl_uint(y) * cl_uint(scene.film.xres) + cl_uint(x));
          tp = ids.size();
          items = bp.image.interior(tile).size();
          const ImageTile it = bp.image.device_tile(tile);
          ctx.write(d.red.tile, &it, sizeof(it));
        } else {
          const std::size_t t0 = tile_at[tile];
          tp = items = tile_at[tile + 1] - t0;
          for (std::size_t i = 0; i < tp; ++i) ids.push_back(static_cast<cl_uint>(pixels[t0 + i]));
        }
        ctx.write(d.pixels, ids.data(), ids.size() * 4);
        TileResult res;
        // The tile's batches: all its pixels by runs of spp_batch samples;
        // or, where the path kernel bins into the film itself, all its
        // pixels with all their samples in one batch (runs of pixels where
        // that passes --batch-paths, or 2^31 paths): each work-item owns whole pixels
        // (lanes_chunk, kernels/shared/render_types.h; 64 pixels make 64
        // work-items), no path state is used (a batch may exceed the
        // capacity), and one launch of many work-items balances the cores
        // where batches of 53 samples gave 5 work-groups (corner 1024 spp:
        // 2.88 -> 2.37 s, BENCHMARKS.md, "Where the lanes kernel's time goes"). The same sums either way.
        struct Batch {
          std::size_t p0, npx;
          std::uint32_t s0, ns;
        };
        std::vector<Batch> batches;
        const std::size_t cap = opts.path_capacity ? opts.path_capacity : (std::size_t(1) << 31) - 1;
        const std::size_t most = std::min<std::size_t>(tp, cap / nsamples);
        const bool accumulate = d.film_in_kernel && tp >= 64 && most >= 64 && !lanes_records;
        d.red.clear(ctx, !accumulate);  // binning itself, the kernel zeroes its pixels' accumulators
        if (accumulate) {
          // The device's first batch is an eighth of its first tile (64
          // pixels at least), so that the progress bar has a rate to go by
          // long before a large tile ends: a frame of eight 38 400-pixel
          // tiles showed 0 % and no ETA for its first eighth. A pixel's
          // samples stay in one batch, so the sums are the same.
          std::size_t p0 = 0;
          if (d.tiles == 0 && tp >= 128) {
            const std::size_t first = std::max<std::size_t>(64, std::min(most, tp / 8));
            batches.push_back({0, first, fp.sample_begin, nsamples});
            p0 = first;
          }
          const std::size_t rest = tp - p0, nb = (rest + most - 1) / most, per = (rest + nb - 1) / nb;
          for (; p0 < tp; p0 += per) batches.push_back({p0, std::min(per, tp - p0), fp.sample_begin, nsamples});
        } else {
          for (std::uint32_t s0 = fp.sample_begin; s0 < fp.sample_end; s0 += spp_batch)
            batches.push_back({0, tp, s0, std::min(spp_batch, fp.sample_end - s0)});
        }
        for (const Batch& bt : batches) {
          const std::uint32_t sbatch = bt.ns;
          rp.pixel_count = static_cast<tof_uint>(bt.npx);
          rp.pixel_offset = static_cast<tof_uint>(bt.p0);
          rp.spp_batch = sbatch;
          rp.sample_offset = bt.s0;
          rp.path_capacity = static_cast<tof_uint>(bt.npx * sbatch);
          rp.lanes_accumulate = accumulate ? 1u : 0u;
          ctx.write(d.params, &rp, sizeof(rp));
          const std::size_t n = bt.npx * sbatch;
          d.bound->enqueue_batch(ctx, rp);
          // The reduction runs a work-item per pixel (the ones past `items`
          // return), so its work-group size changes no sum. On CPUs it is
          // one of two sizes: PoCL compiles a kernel for each work-group size
          // it is launched with, and its own choice follows the item count
          // (a divisor of it), so each new film or tile size cost a compile
          // (about 0.4 CPU-s each; the test suite made over a hundred).
          if (d.red.kernel && !rp.lanes_accumulate)
            ctx.launch(d.red.kernel, items, d.dev.is_gpu ? 0 : cpu_reduce_local(items), "reduce");
          ctx.finish();
          cl_uint cnt[Q_COUNT];
          ctx.read(d.counters, cnt, sizeof(cnt));
          d.rays = d.bound->rays(cnt, d.rays);
          if (fp.raw)
            fo.add_raw(res.raw, tp, sbatch, rpp, ctx.download<float>(*po.rec_len, n * rpp),
                       ctx.download<float>(*po.rec_val, n * rpp));
          std::lock_guard<std::mutex> lk(progress_m);
          done += std::uint64_t(bt.npx) * sbatch;
          progress->update(done);
        }
        res.acc = queue.spare();
        read_tile(ctx, d.red, items, fp.binned, res.acc);
        d.samples += std::uint64_t(tp) * nsamples;
        d.tiles += 1;
        queue.put(tile, std::move(res));
      }
    } catch (const cl::ClError& e) {
      if (ndev == 1) {
        queue.fail(std::current_exception());
      } else {
        queue.fail(std::make_exception_ptr(
            cl::ClError(fmt::format("device {} ({}): {}", devs[k].index, devs[k].device_name, e.what()), e.code())));
      }
    } catch (...) {
      queue.fail(std::current_exception());
    }
  };

  // The image film: the band being gathered from its tiles, handed to the
  // output once its last tile is in (bands are runs of tiles).
  PixelRect band;
  TileAcc band_acc;
  const std::size_t nv = fp.film->values();  // accumulators per pixel
  auto end_band = [&] {
    if (band.empty()) return;
    PixelList ids;
    ids.ids = pixels_in(pixels, band, scene.film.xres);  // its gathered pixels
    TileAcc out;
    if (ids.ids.size() == band.size()) {
      out.acc.swap(band_acc.acc);
    } else {
      out.acc.reserve(ids.ids.size() * nv);
      const std::size_t xres = std::size_t(scene.film.xres), bw = std::size_t(band.width());
      for (int id : ids.ids) {
        const std::size_t q = (std::size_t(id) / xres - std::size_t(band.y0)) * bw + std::size_t(id) % xres -
                              std::size_t(band.x0);
        out.acc.insert(out.acc.end(), band_acc.acc.begin() + std::ptrdiff_t(q * nv),
                       band_acc.acc.begin() + std::ptrdiff_t((q + 1) * nv));
      }
    }
    fo.end_tile(ids, 0, ids.ids.size(), out);
    band = {};
  };

  std::vector<std::thread> threads;
  try {
    for (std::size_t k = 0; k < ndev; ++k) threads.emplace_back(device_thread, k);
    // The host accumulators of the first tiles the devices read (one more
    // than the devices, 64 MiB at most), allocated and touched on this thread
    // while the devices build their programs (one core's work; the other
    // core idles then), instead of on a device's thread between its tiles:
    // the corner frame's first two tiles waited 4-5 ms each for those page
    // faults (BENCHMARKS.md, "Start-up and the time outside kernels").
    const std::size_t tile_acc_bytes = (tile_pixels * nv + (fp.binned ? tile_pixels : 0)) * sizeof(fx::Int);
    if (!image && nv > 0)
      for (std::size_t k = 0; k < std::min(ntiles, ndev + 1) && (k + 1) * tile_acc_bytes <= (std::size_t(64) << 20);
           ++k) {
        TileAcc t;
        t.acc.resize(tile_pixels * nv);
        if (fp.binned) t.outside.resize(tile_pixels);
        queue.add_spare(std::move(t));
      }
    if (queue.wait_ready()) {
      progress.emplace(opts.quiet, traced_pixels * nsamples);
      queue.open();
    }
    // The finished tiles go to the output in tile order.
    for (std::size_t tile = 0; tile < ntiles; ++tile) {
      TileResult res;
      if (!queue.next(res)) break;
      if (image) {
        const PixelRect b = bp.image.band(tile), in = bp.image.interior(tile);
        if (b != band) {
          end_band();
          band = b;
          band_acc.acc.assign(b.size() * nv, 0);
        }
        // The tile's interior rows into the band's.
        const std::size_t row = std::size_t(in.width()) * nv;
        for (int y = in.y0; y < in.y1; ++y)
          std::copy(res.acc.acc.begin() + std::ptrdiff_t(std::size_t(y - in.y0) * row),
                    res.acc.acc.begin() + std::ptrdiff_t(std::size_t(y - in.y0 + 1) * row),
                    band_acc.acc.begin() + std::ptrdiff_t(((std::size_t(y - b.y0) * std::size_t(b.width())) +
                                                           std::size_t(in.x0 - b.x0)) * nv));
        if (tile + 1 == ntiles) {
          progress->writing();
          end_band();
        }
      } else {
        const std::size_t t0 = tile_at[tile], tp = tile_at[tile + 1] - t0;
        if (tile + 1 == ntiles) progress->writing();  // the last tile's write, then finish()
        fo.end_tile(pixels, t0, tp, res.acc, fp.raw ? &res.raw : nullptr);
      }
      queue.written(std::move(res.acc));
    }
  } catch (...) {
    queue.fail(std::current_exception());
  }
  for (auto& t : threads) t.join();
  if (std::exception_ptr e = queue.error()) std::rethrow_exception(e);

  if (!progress) progress.emplace(opts.quiet, traced_pixels * nsamples);
  progress->writing();
  stats.pending_commit = fo.finish(opts.defer_commit);
  progress->done();
  for (const auto& r : runs) {
    stats.rays += r->rays;
    stats.build_seconds = std::max(stats.build_seconds, r->build_seconds);
    stats.devices.push_back({r->dev.index, r->dev.device_name, r->samples, r->tiles});
  }
  stats.device_name = ndev == 1 ? lead.device_name : fmt::format("{} devices", ndev);
  stats.samples = traced_pixels * nsamples;  // the image film: halos included
  if (image) stats.tiles = static_cast<int>(ntiles);  // end_tile counted bands
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  stats.peak_rss_bytes = peak_rss_bytes();
  finish_profile(runs, fo, opts.clock_origin_seconds, stats);
  if (opts.leave_devices_to_exit) {
    // Never freed: the process ends soon (RenderOptions says why).
    static auto* left = new std::vector<std::unique_ptr<DeviceRun>>;
    for (auto& r : runs) left->push_back(std::move(r));
  }
  return stats;
}

}  // namespace tof
