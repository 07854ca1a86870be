// Runs a flattened scene through the wavefront stages and the film's
// reduction, and writes the film's output file.
#pragma once

#include "flatten/flat_scene.h"

#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace tof {

// A command-line option the render cannot honour (main: exit code 2, like
// other bad input).
class OptionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Which kernels render tofpath and tofdirect (--schedule; PathBackend in
// render.cpp): Auto picks lanes where lanes_scene allows and fused otherwise
// on CPUs, the wavefront on GPUs.
enum class Schedule { Auto, Wavefront, Fused, Lanes };

struct RenderOptions {
  std::string device;           // "", "cpu", "gpu", an index, "all" or indices "0,2" (cl::select_devices)
  std::uint32_t seed = 0;
  bool quiet = false;
  bool verbose = false;             // print the kernel build's compiler messages (never with quiet)
  std::size_t path_capacity = 0;    // paths per batch; 0: chosen from the device
  std::size_t memory_budget = 0;    // bytes for film tiles; 0: from available memory
  std::size_t local_size = 0;       // work-group size; 0: the driver's choice
  bool trace_past_range = false;    // histogram: do not end paths at the range
  int layout = -1;                  // path state: -1 the device's choice, 0 path-major, 1 band-major
  Schedule schedule = Schedule::Auto;
  bool profile = false;             // --profile: OpenCL profiling events per stage
  // The command line, which exits after the render: the devices' OpenCL
  // objects (context, program, buffers) are left to the process's exit
  // instead of released, as releasing PoCL's program frees its LLVM module
  // (about 10 ms of every run, measured on the corner). A library caller
  // that renders again leaves it false.
  bool leave_devices_to_exit = false;
  // Keep each device's context and the programs built on it for the renders
  // that follow in this process (the CLI given several scenes): a later
  // render of the same features skips PoCL's platform start, the context and
  // the program's load (about 0.1 s a scene). Kept until the process exits.
  bool reuse_devices = false;
  // Where this render's clock starts, in seconds since the process started
  // (seconds_since_process_start): 0 for the process's first scene, the
  // start of its handling for a later one (RenderStats' start-up and wall).
  double clock_origin_seconds = 0.0;
  // Leave the output's commit (flush, fsync, rename into place) running on a
  // thread of its own when the render returns (RenderStats::pending_commit),
  // so that a run of several scenes renders the next one meanwhile (the
  // corner frame's commit: 45-60 ms). The output is in place once it is
  // waited for. The scene must outlive it.
  bool defer_commit = false;
  // Split renders (film/partial_film.h): samples [sample_begin, sample_end)
  // of the pixels with raster ids in [pixel_begin, pixel_end) (end 0: to the
  // last), written as a partial film to partial_path when that is set.
  std::uint64_t sample_begin = 0, sample_end = 0, pixel_begin = 0, pixel_end = 0;
  std::string partial_path;
};

// Device time of one kernel stage over the render (--profile).
struct StageSeconds {
  std::string stage;
  double seconds = 0.0;
  int launches = 0;
};

// One device's part of a render (--device all or a list).
struct DeviceShare {
  int index = 0;  // in --list-devices
  std::string name;
  std::uint64_t samples = 0;
  int tiles = 0;
};

// A render's output being made durable and renamed into place on a thread
// of its own (RenderOptions::defer_commit). wait() joins it and rethrows its
// error; the destructor joins it too and prints an error nobody waited for.
class PendingCommit {
 public:
  explicit PendingCommit(std::function<void()> commit);
  ~PendingCommit();
  PendingCommit(const PendingCommit&) = delete;
  PendingCommit& operator=(const PendingCommit&) = delete;
  void wait();

 private:
  std::exception_ptr error_;  // before thread_: set by the thread, so initialised before it starts
  bool waited_ = false;
  std::thread thread_;
};

struct RenderStats {
  double seconds = 0.0, build_seconds = 0.0;
  std::uint64_t samples = 0, rays = 0;
  std::size_t peak_rss_bytes = 0;
  std::size_t film_bytes = 0;  // the manual's estimate: pixels * bins * 8
  int tiles = 0;
  double energy_total = 0.0, energy_outside = 0.0;  // histogram: outside = length >= range
  bool outside_is_lower_bound = false;  // paths were ended at the range
  std::string device_name;           // one device's name, or "N devices"
  std::vector<DeviceShare> devices;  // every device of the render, in --device order
  // --profile: device time per stage (OpenCL events), process start to the
  // first kernel launch, the writer thread's time (overlapped with rendering)
  // and the time the render loop waited for the output.
  std::vector<StageSeconds> stages;
  double startup_seconds = 0.0, output_writer_seconds = 0.0, output_blocking_seconds = 0.0;
  double wall_seconds = 0.0;  // process start (a later scene: its start) to the end of the render
  // RenderOptions::defer_commit: the output's commit, still running.
  std::shared_ptr<PendingCommit> pending_commit;
};

// The manual's memory equation for the histogram film: pixels * (range /
// binsize) * 8 bytes.
std::size_t histogram_film_bytes(const FlatScene& scene);

// Throws std::runtime_error (not writable, does not fit), tof::cl::ClError.
RenderStats render_scene(const FlatScene& scene, const RenderOptions& opts);

std::size_t peak_rss_bytes();
// Seconds since this process started (the kernel's start time, 10 ms steps),
// or since the first call when that cannot be read.
double seconds_since_process_start();
std::size_t available_memory_bytes();

}  // namespace tof
