// The only place that talks to the OpenCL API: platforms and devices, program
// builds with an on-disk binary cache, buffers, kernel launches. Every call is
// checked and a failure names the host file:line, the operation and the stage.
#pragma once

#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <functional>
#include <string>
#include <type_traits>
#include <vector>

namespace tof::cl {

class ClError : public std::runtime_error {
 public:
  ClError(const std::string& what, cl_int code) : std::runtime_error(what), code_(code) {}
  cl_int code() const { return code_; }

 private:
  cl_int code_;
};

const char* error_name(cl_int code);
[[noreturn]] void fail(cl_int code, const char* op, const char* file, int line,
                       const std::string& stage = "");

#define CL_CHECK(call)                                                     \
  do {                                                                     \
    cl_int tof_cl_err_ = (call);                                           \
    if (tof_cl_err_ != CL_SUCCESS) ::tof::cl::fail(tof_cl_err_, #call, __FILE__, __LINE__); \
  } while (0)
#define CL_CHECK_STAGE(call, stage)                                        \
  do {                                                                     \
    cl_int tof_cl_err_ = (call);                                           \
    if (tof_cl_err_ != CL_SUCCESS)                                         \
      ::tof::cl::fail(tof_cl_err_, #call, __FILE__, __LINE__, stage);      \
  } while (0)

struct DeviceInfo {
  int index = 0;  // position in the flat list over all platforms
  cl_platform_id platform = nullptr;
  cl_device_id device = nullptr;
  std::string platform_name, device_name, version, driver;
  bool is_gpu = false;
  std::uint64_t global_mem_bytes = 0, max_alloc_bytes = 0;
  int compute_units = 0;
  bool has_fp64 = false, has_int64_atomics = false;  // TOF_DISABLE_FP64=1 clears has_fp64 (testing)
};

// All devices of all platforms. Throws ClError with a hint on what to install
// when there is no platform at all.
std::vector<DeviceInfo> list_devices();

// "" or "auto": the first GPU, else the first CPU device. "cpu", "gpu", or an
// index from list_devices().
DeviceInfo select_device(const std::string& spec);
// What --device names: "all" (every device of list_devices()), a list of
// distinct indices such as "0,2" (in that order), or one device as
// select_device. A bad list throws ClError(CL_INVALID_DEVICE) whose message
// starts with "--device".
std::vector<DeviceInfo> select_devices(const std::string& spec);

class Context;

class Program {
 public:
  Program() = default;
  Program(Program&&) noexcept;
  Program& operator=(Program&&) noexcept;
  Program(const Program&) = delete;
  ~Program();
  cl_kernel kernel(const std::string& name);  // created once, owned by the program
  cl_program get() const { return program_; }
  bool from_cache() const { return from_cache_; }
  double build_seconds() const { return build_seconds_; }
  // What the compiler said about a build from source (its warnings: the
  // driver's build log and what the compiler printed to stderr, such as
  // "N warnings generated."), "" for none or a build from the cache. Kept
  // in the cache folder as KEY.log; shown by toftracer --verbose only.
  const std::string& build_log() const { return build_log_; }

 private:
  friend class Context;
  cl_program program_ = nullptr;
  std::vector<std::pair<std::string, cl_kernel>> kernels_;
  bool from_cache_ = false;
  double build_seconds_ = 0.0;
  std::string build_log_;
};

class Buffer {
 public:
  Buffer() = default;
  Buffer(Buffer&&) noexcept;
  Buffer& operator=(Buffer&&) noexcept;
  Buffer(const Buffer&) = delete;
  ~Buffer();
  cl_mem get() const { return mem_; }
  std::size_t size() const { return bytes_; }

 private:
  friend class Context;
  cl_mem mem_ = nullptr;
  std::size_t bytes_ = 0;
};

// Device time of one stage, summed over its launches (--profile).
struct StageTime {
  std::string stage;
  double seconds = 0.0;
  int launches = 0;
};

class Context {
 public:
  // profiling: the queue records OpenCL profiling events for every launch,
  // summed per stage name at each finish() (profile()).
  explicit Context(const DeviceInfo& device, bool profiling = false);
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const DeviceInfo& device() const { return device_; }
  cl_context get() const { return context_; }
  cl_command_queue queue() const { return queue_; }

  // Builds kernels/<main_file> (e.g. "tof_program.cl") from the embedded
  // sources, or from `kernel_dir` when set (see set_kernel_dir). #include
  // "x" is resolved in the source table and #line markers keep build logs
  // pointing at the real .cl file. `options` are passed to clBuildProgram
  // (-D defines). The binary is cached on disk keyed by sources, device and
  // options. A failed build throws ClError with the build log.
  // `on_compile` runs before a build from source (the cache had no binary).
  Program build(const std::string& main_file, const std::vector<std::string>& options,
                const std::function<void()>& on_compile = {});

  // Buffers. `host` may be null; then the buffer is zero-filled.
  Buffer alloc(std::size_t bytes, const void* host = nullptr,
               cl_mem_flags flags = CL_MEM_READ_WRITE);
  // A buffer whose contents stay undefined until written: for buffers that
  // are cleared or written before every use (a tile's accumulators), or
  // that a schedule never touches. On a CPU device its pages are not even
  // touched (the corner frame's path state and accumulators: 14 MB, whose
  // zero-fill held its first launch back by 18 ms, BENCHMARKS.md, "Start-up and the time outside kernels").
  Buffer alloc_uninitialized(std::size_t bytes, cl_mem_flags flags = CL_MEM_READ_WRITE);
  template <class T>
  Buffer upload(const std::vector<T>& v, cl_mem_flags flags = CL_MEM_READ_ONLY) {
    return alloc(v.empty() ? sizeof(T) : v.size() * sizeof(T), v.empty() ? nullptr : v.data(),
                 flags);
  }
  void write(const Buffer& b, const void* src, std::size_t bytes, std::size_t offset = 0);
  void read(const Buffer& b, void* dst, std::size_t bytes, std::size_t offset = 0);
  template <class T>
  std::vector<T> download(const Buffer& b, std::size_t count) {
    std::vector<T> v(count);
    if (count) read(b, v.data(), count * sizeof(T));
    return v;
  }
  void fill_zero(const Buffer& b, std::size_t bytes = 0);  // whole buffer when 0

  // Launches a 1D kernel over `global` items (rounded up to a multiple of
  // `local` when local > 0). Kernels must check their index against the real
  // count. Does not wait.
  void launch(cl_kernel k, std::size_t global, std::size_t local = 0, const char* stage = "");
  void finish();

  // A new render on this context (RenderOptions::reuse_devices): its
  // profile and first launch start again.
  void begin_render();

  // Per-stage device time of the launches finished so far (profiling only).
  const std::vector<StageTime>& profile() const { return profile_; }
  // When the first kernel was enqueued; false before any launch.
  bool launched() const { return launched_; }
  std::chrono::steady_clock::time_point first_launch() const { return first_launch_; }

 private:
  Buffer create_buffer(std::size_t bytes, const void* host, cl_mem_flags flags);

  DeviceInfo device_;
  cl_context context_ = nullptr;
  cl_command_queue queue_ = nullptr;
  bool profiling_ = false, launched_ = false;
  std::chrono::steady_clock::time_point first_launch_;
  std::vector<std::pair<std::string, cl_event>> pending_;
  std::vector<StageTime> profile_;
};

// Sets a kernel's arguments in order, from argument 0: Buffers (a vector of
// them: each in turn) and trivially copyable values. Helpers that bind a
// group of arguments (render_setup::bind_scene) take the KernelArgs and go
// on from where it stands, so no caller counts argument positions; done()
// then checks that every argument the kernel has was set (ClError
// CL_INVALID_KERNEL_ARGS naming the kernel and both counts).
class KernelArgs {
 public:
  // Sets arguments from index `first` on (0: all of them).
  KernelArgs(cl_kernel k, const char* stage, cl_uint first = 0) : k_(k), stage_(stage), next_(first) {}
  template <class... Args>
  KernelArgs& add(const Args&... args) {
    (set(args), ...);
    return *this;
  }
  cl_uint count() const { return next_; }  // arguments set so far
  void done() const;

 private:
  void set(const Buffer& b) {
    cl_mem m = b.get();
    CL_CHECK_STAGE(clSetKernelArg(k_, next_++, sizeof(cl_mem), &m), stage_);
  }
  void set(const std::vector<Buffer>& bs) {
    for (const Buffer& b : bs) set(b);
  }
  template <class T>
  void set(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>, "a kernel argument by value");
    CL_CHECK_STAGE(clSetKernelArg(k_, next_++, sizeof(T), &v), stage_);
  }

  cl_kernel k_;
  const char* stage_;
  cl_uint next_ = 0;
};
template <class... Args>
void set_args(cl_kernel k, const char* stage, const Args&... args) {
  KernelArgs(k, stage).add(args...).done();
}

// Where program binaries are cached (for PoCL, which caches builds itself in
// POCL_CACHE_DIR, markers of the programs built): $TOF_CACHE_DIR, else
// $XDG_CACHE_HOME/toftracer, else ~/.cache/toftracer. Delete it to clear.
std::string cache_dir();
// Starts the OpenCL platform's initialisation (the ICD loader and its
// drivers: for PoCL about 60 ms of loading libLLVM, measured) on a
// background thread, so that it overlaps the scene's parsing and flattening;
// list_devices waits for it. Optional: without it list_devices initialises
// the platform itself. Once per process; later calls do nothing.
void start_platform_init();
// Waits for the background initialisation, if one was started. The process
// must not exit while that thread is inside the driver's loading (the ICD
// loader's dlopen of PoCL runs LLVM's static constructors): exit's static
// destructors then crashed about one error exit in ten. main() calls it on
// every return.
void finish_platform_init();
void set_kernel_dir(const std::string& dir);  // "" = embedded sources

// The program kernels/<main_file> as the driver is handed it: every #include
// expanded, with #line markers.
std::string program_source(const std::string& main_file);
// OpenCL C 1.2, what NVIDIA's driver accepts and every kernel is written in
// (tests/gpu_compile_check.py compiles them for NVIDIA and AMD targets).
constexpr const char* kClStd = "-cl-std=CL1.2";
// The clBuildProgram options: kClStd, `options`, and -DTOF_HAS_FP64 where the
// device has fp64, else -DTOF_NO_FP64: the film reductions' arithmetic before
// their exact accumulators (acc_t, kernels/reduce/film_accumulate.cl) is then
// double, else float.
std::string build_options(const DeviceInfo& device, const std::vector<std::string>& options);

// The source table (kernels/**, Random123 headers), generated at build time.
std::string load_source(const std::string& name);  // throws if absent

}  // namespace tof::cl
