// OpenCL runtime: device discovery, program builds with a binary cache keyed by
// (sources, device, driver, options), checked calls. See runtime.h.
#include "cl/runtime.h"

#include "cl/embedded_sources.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <string_view>
#include <mutex>
#include <thread>
#include <sstream>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>
#include <zlib.h>

namespace fs = std::filesystem;

namespace tof::cl {

const char* error_name(cl_int code) {
  switch (code) {
#define E(x) \
  case x:    \
    return #x;
    E(CL_SUCCESS) E(CL_DEVICE_NOT_FOUND) E(CL_DEVICE_NOT_AVAILABLE) E(CL_COMPILER_NOT_AVAILABLE)
    E(CL_MEM_OBJECT_ALLOCATION_FAILURE) E(CL_OUT_OF_RESOURCES) E(CL_OUT_OF_HOST_MEMORY)
    E(CL_PROFILING_INFO_NOT_AVAILABLE) E(CL_MEM_COPY_OVERLAP) E(CL_IMAGE_FORMAT_MISMATCH)
    E(CL_IMAGE_FORMAT_NOT_SUPPORTED) E(CL_BUILD_PROGRAM_FAILURE) E(CL_MAP_FAILURE)
    E(CL_MISALIGNED_SUB_BUFFER_OFFSET) E(CL_COMPILE_PROGRAM_FAILURE) E(CL_LINKER_NOT_AVAILABLE)
    E(CL_LINK_PROGRAM_FAILURE) E(CL_DEVICE_PARTITION_FAILED) E(CL_KERNEL_ARG_INFO_NOT_AVAILABLE)
    E(CL_INVALID_VALUE) E(CL_INVALID_DEVICE_TYPE) E(CL_INVALID_PLATFORM) E(CL_INVALID_DEVICE)
    E(CL_INVALID_CONTEXT) E(CL_INVALID_QUEUE_PROPERTIES) E(CL_INVALID_COMMAND_QUEUE)
    E(CL_INVALID_HOST_PTR) E(CL_INVALID_MEM_OBJECT) E(CL_INVALID_IMAGE_FORMAT_DESCRIPTOR)
    E(CL_INVALID_IMAGE_SIZE) E(CL_INVALID_SAMPLER) E(CL_INVALID_BINARY) E(CL_INVALID_BUILD_OPTIONS)
    E(CL_INVALID_PROGRAM) E(CL_INVALID_PROGRAM_EXECUTABLE) E(CL_INVALID_KERNEL_NAME)
    E(CL_INVALID_KERNEL_DEFINITION) E(CL_INVALID_KERNEL) E(CL_INVALID_ARG_INDEX)
    E(CL_INVALID_ARG_VALUE) E(CL_INVALID_ARG_SIZE) E(CL_INVALID_KERNEL_ARGS)
    E(CL_INVALID_WORK_DIMENSION) E(CL_INVALID_WORK_GROUP_SIZE) E(CL_INVALID_WORK_ITEM_SIZE)
    E(CL_INVALID_GLOBAL_OFFSET) E(CL_INVALID_EVENT_WAIT_LIST) E(CL_INVALID_EVENT)
    E(CL_INVALID_OPERATION) E(CL_INVALID_GL_OBJECT) E(CL_INVALID_BUFFER_SIZE)
    E(CL_INVALID_MIP_LEVEL) E(CL_INVALID_GLOBAL_WORK_SIZE) E(CL_INVALID_PROPERTY)
#undef E
    case -1001:
      return "CL_PLATFORM_NOT_FOUND_KHR";
    default:
      return "unknown OpenCL error";
  }
}

void fail(cl_int code, const char* op, const char* file, int line, const std::string& stage) {
  std::string f = file;
  auto pos = f.find("host/");
  if (pos != std::string::npos) f = f.substr(pos);
  std::string op_name = op;
  auto paren = op_name.find('(');
  if (paren != std::string::npos) op_name = op_name.substr(0, paren);
  throw ClError(fmt::format("{}:{}: {} ({}) in {}{}", f, line, error_name(code), code, op_name,
                            stage.empty() ? "" : " [" + stage + "]"),
                code);
}

void KernelArgs::done() const {
  cl_uint n = 0;
  CL_CHECK_STAGE(clGetKernelInfo(k_, CL_KERNEL_NUM_ARGS, sizeof(n), &n, nullptr), stage_);
  if (n != next_)
    throw ClError(fmt::format("kernel {}: {} arguments set, but it takes {}", stage_, next_, n),
                  CL_INVALID_KERNEL_ARGS);
}

namespace {

std::string platform_str(cl_platform_id p, cl_platform_info what) {
  size_t n = 0;
  CL_CHECK(clGetPlatformInfo(p, what, 0, nullptr, &n));
  std::string s(n, '\0');
  CL_CHECK(clGetPlatformInfo(p, what, n, s.data(), nullptr));
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

// Device queries never fail a render: a driver that does not answer one gets
// the documented fallback (list_devices, docs/devices.md).
std::string device_str(cl_device_id d, cl_device_info what, const char* fallback) {
  size_t n = 0;
  if (clGetDeviceInfo(d, what, 0, nullptr, &n) != CL_SUCCESS || n == 0) return fallback;
  std::string s(n, '\0');
  if (clGetDeviceInfo(d, what, n, s.data(), nullptr) != CL_SUCCESS) return fallback;
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

template <class T>
T device_val(cl_device_id d, cl_device_info what, T fallback) {
  T v{};
  if (clGetDeviceInfo(d, what, sizeof(T), &v, nullptr) != CL_SUCCESS) return fallback;
  return v;
}

const char* kNoPlatformHint =
    "no OpenCL platform found. Install an OpenCL driver: on Debian/Ubuntu "
    "`apt-get install pocl-opencl-icd ocl-icd-libopencl1` for CPUs (PoCL), or your GPU "
    "vendor's OpenCL ICD (e.g. nvidia-opencl-icd). `clinfo -l` lists what is found.";

std::string g_kernel_dir;  // "" = embedded

uint64_t fnv1a(const std::string& s, uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// Expands #include "x" from the source table, with #line markers so build
// logs point at the original file. The expansion cannot see which #if
// branches the compiler takes, so a repeat is left out only where it is
// certainly empty: the file has an include guard around all of it, and an
// earlier inclusion stands outside every #if branch that is still open (or
// in the same branch), so its guard is defined by then. A file first included
// in a branch the compiler may drop is expanded again where it is included
// next (tests/cl_runtime_test.cpp). Repeats left in cost: the corner's
// program was 17 MB of mostly guarded-out copies, lexed by PoCL's
// preprocessor at every start (docs/architecture.md, "The kernel program
// cache").
// `chain` (the files being expanded) stops a file from including itself.
// `#include "x"` or `#include <x>` (spaces allowed around '#'): *target = x.
// (A hand-written match: std::regex over the megabytes of expanded kernel
// source took 110-190 ms of every start-up.)
bool include_target(std::string_view line, std::string* target) {
  std::size_t i = 0;
  auto skip = [&] {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
  };
  skip();
  if (i >= line.size() || line[i] != '#') return false;
  ++i;
  skip();
  if (line.compare(i, 7, "include") != 0) return false;
  i += 7;
  skip();
  if (i >= line.size() || (line[i] != '"' && line[i] != '<')) return false;
  const char close = line[i] == '"' ? '"' : '>';
  const std::size_t end = line.find(close, i + 1);
  if (end == std::string_view::npos || end == i + 1) return false;
  *target = std::string(line.substr(i + 1, end - i - 1));
  return true;
}

bool source_exists(const std::string& name) {
  if (!g_kernel_dir.empty() && name.rfind("Random123/", 0) != 0 && fs::exists(fs::path(g_kernel_dir) / name))
    return true;
  for (const auto& e : tof::embedded_sources())
    if (name == e.path) return true;
  return false;
}

// One directive's name and its first word: "ifndef", "G" for `# ifndef G`;
// false for a line that is not a directive.
bool directive(std::string_view line, std::string_view* name, std::string_view* arg) {
  std::size_t i = 0;
  auto skip = [&] {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
  };
  auto word = [&] {
    const std::size_t b = i;
    while (i < line.size() && (std::isalnum(static_cast<unsigned char>(line[i])) || line[i] == '_')) ++i;
    return line.substr(b, i - b);
  };
  skip();
  if (i >= line.size() || line[i] != '#') return false;
  ++i;
  skip();
  *name = word();
  skip();
  *arg = word();
  return true;
}

// Calls f(line, in_comment) for each line of text: in_comment when the line
// starts inside a /* comment (a '#' there is no directive).
template <class F>
void for_lines(const std::string& text, F&& f) {
  bool block = false;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    const std::string_view line(text.data() + pos, eol - pos);
    pos = eol + 1;
    f(line, block);
    for (std::size_t i = 0; i + 1 < line.size(); ++i) {
      if (!block && line[i] == '/' && line[i + 1] == '/') break;
      if (!block && line[i] == '/' && line[i + 1] == '*') block = true, ++i;
      else if (block && line[i] == '*' && line[i + 1] == '/') block = false, ++i;
    }
  }
}

bool opens_branch(std::string_view d) { return d == "if" || d == "ifdef" || d == "ifndef"; }

// The macro of an include guard around the whole of `text` (`#ifndef G`,
// `#define G` as its first directives, their #endif its last line of code),
// or "" when there is none.
std::string include_guard(const std::string& text) {
  int depth = 0, n = 0;
  std::string guard;
  bool closed = false, code_after = false;
  for_lines(text, [&](std::string_view line, bool in_comment) {
    std::string_view d, a;
    const bool dir = !in_comment && directive(line, &d, &a);
    const std::size_t first = line.find_first_not_of(" \t\r");
    const bool blank = first == std::string_view::npos || line.substr(first).rfind("//", 0) == 0;
    if (closed && !blank && !in_comment) code_after = true;
    if (!dir) return;
    ++n;
    if (n == 1 && d == "ifndef" && !a.empty()) guard = std::string(a);
    if (n == 2 && !(d == "define" && a == guard)) guard.clear();
    if (opens_branch(d)) ++depth;
    else if (d == "endif" && --depth == 0) closed = true;
    else if (depth == 1 && (d == "else" || d == "elif")) guard.clear();  // the guard's own branch
  });
  return closed && !code_after && depth == 0 ? guard : std::string();
}

struct Expander {
  explicit Expander(std::string& o) : out(o) {}
  std::string& out;
  std::vector<std::string> chain;
  // Per open #if branch (outermost first, the file level at 0): the guarded
  // files an inclusion in that branch expanded.
  std::vector<std::vector<std::string>> done{{}};

  bool expanded(const std::string& name) const {
    for (const auto& d : done)
      if (std::find(d.begin(), d.end(), name) != d.end()) return true;
    return false;
  }

  void expand(const std::string& name, int depth) {
    if (depth > 32) throw std::runtime_error("kernel #include nesting too deep at " + name);
    if (std::find(chain.begin(), chain.end(), name) != chain.end()) return;
    std::string text = load_source(name);
    const std::string guard = include_guard(text);
    if (!guard.empty() && expanded(name)) return;
    chain.push_back(name);
    out += fmt::format("#line 1 \"{}\"\n", name);
    int lineno = 0, level = 0;  // level: this file's #if depth (its guard's not counted)
    bool guard_open = false;
    for_lines(text, [&](std::string_view line, bool in_comment) {
      ++lineno;
      std::string_view d, a;
      if (!in_comment && directive(line, &d, &a)) {
        std::string target;
        if (d == "include" && include_target(line, &target) && include(name, target, depth)) {
          out += fmt::format("#line {} \"{}\"\n", lineno + 1, name);
          return;
        }
        if (opens_branch(d)) {
          if (!guard.empty() && !guard_open && level == 0) {
            guard_open = true;  // the guard: its content is the file's own level
          } else {
            ++level;
            done.emplace_back();
          }
        } else if ((d == "else" || d == "elif") && level > 0) {
          done.back().clear();
        } else if (d == "endif" && level > 0) {
          --level;
          done.pop_back();
        }
      }
      out += line;
      out += '\n';
    });
    // An unbalanced #if (the compiler reports it) closes with its file here.
    for (; level > 0; --level) done.pop_back();
    chain.pop_back();
    if (!guard.empty()) done.back().push_back(name);
  }

  // Expands `target` as included from `from`; false when it is no kernel source.
  bool include(const std::string& from, std::string target, int depth) {
    // Relative to the including file first (Random123's own includes), then
    // relative to kernels/.
    auto slash = from.rfind('/');
    std::vector<std::string> candidates;
    if (slash != std::string::npos) candidates.push_back(from.substr(0, slash + 1) + target);
    candidates.push_back(target);
    for (const auto& cand : candidates) {
      if (source_exists(cand)) {
        expand(cand, depth + 1);
        return true;
      }
    }
    return false;
  }
};

}  // namespace

void set_kernel_dir(const std::string& dir) { g_kernel_dir = dir; }

std::string program_source(const std::string& main_file) {
  std::string source;
  Expander(source).expand(main_file, 0);
  return source;
}

std::string build_options(const DeviceInfo& device, const std::vector<std::string>& options) {
  std::string opts = kClStd;
  for (const auto& o : options) opts += " " + o;
  opts += device.has_fp64 ? " -DTOF_HAS_FP64" : " -DTOF_NO_FP64";
  // TOF_KERNEL_OPT=0 builds the kernels unoptimised (-cl-opt-disable): on
  // PoCL a cold build takes about half the CPU time and renders run about 4x
  // slower, with the same output bytes (docs/testing.md, "Unoptimised kernel
  // builds"). The test suite sets it for tests whose renders are tiny.
  if (const char* o = std::getenv("TOF_KERNEL_OPT"); o && *o) {
    if (std::string(o) == "0")
      opts += " -cl-opt-disable";
    else if (std::string(o) != "1")
      throw std::runtime_error(fmt::format("TOF_KERNEL_OPT must be 0 or 1, not '{}'", o));
  }
  return opts;
}

std::string load_source(const std::string& name) {
  if (!g_kernel_dir.empty() && name.rfind("Random123/", 0) != 0) {
    std::ifstream f(fs::path(g_kernel_dir) / name, std::ios::binary);
    if (f) {
      std::ostringstream ss;
      ss << f.rdbuf();
      return ss.str();
    }
  }
  for (const auto& e : tof::embedded_sources())
    if (name == e.path) return e.text;
  throw std::runtime_error("kernel source not found: " + name);
}

namespace {
std::once_flag g_platform_once;
std::shared_future<void> g_platform_init;  // waited for by list_devices and finish_platform_init
}  // namespace

void start_platform_init() {
  std::call_once(g_platform_once, [] {
    g_platform_init = std::async(std::launch::async, [] {
                        cl_uint n = 0;
                        clGetPlatformIDs(0, nullptr, &n);  // errors: list_devices asks again and reports
                      }).share();
  });
}

void finish_platform_init() {
  // Called by the thread that starts it (main), so valid() is not racy.
  if (g_platform_init.valid()) g_platform_init.wait();
}

std::vector<DeviceInfo> list_devices() {
  start_platform_init();
  g_platform_init.wait();
  cl_uint np = 0;
  cl_int err = clGetPlatformIDs(0, nullptr, &np);
  if (err == -1001 /*CL_PLATFORM_NOT_FOUND_KHR*/ || np == 0)
    throw ClError(kNoPlatformHint, err);
  if (err != CL_SUCCESS) fail(err, "clGetPlatformIDs", __FILE__, __LINE__);
  std::vector<cl_platform_id> plats(np);
  CL_CHECK(clGetPlatformIDs(np, plats.data(), nullptr));
  std::vector<DeviceInfo> out;
  for (auto p : plats) {
    cl_uint nd = 0;
    if (clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, 0, nullptr, &nd) != CL_SUCCESS || nd == 0) continue;
    std::vector<cl_device_id> devs(nd);
    CL_CHECK(clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, nd, devs.data(), nullptr));
    for (auto d : devs) {
      DeviceInfo di;
      di.index = static_cast<int>(out.size());
      di.platform = p;
      di.device = d;
      di.platform_name = platform_str(p, CL_PLATFORM_NAME);
      // Names and versions only key the program cache and label messages.
      di.device_name = device_str(d, CL_DEVICE_NAME, "unknown device");
      di.version = device_str(d, CL_DEVICE_VERSION, "OpenCL 1.2");
      di.driver = device_str(d, CL_DRIVER_VERSION, "unknown driver");
      // Not answered: treated as a CPU (path-major state, estimated work-group
      // sizes), which is correct on any device, only slower on a GPU.
      di.is_gpu = (device_val<cl_device_type>(d, CL_DEVICE_TYPE, CL_DEVICE_TYPE_CPU) & CL_DEVICE_TYPE_GPU) != 0;
      // Memory: OpenCL 1.2 guarantees max_alloc >= max(global / 4, 128 MiB), so
      // each stands in for the other; neither answered: 128 MiB and 512 MiB.
      const cl_ulong kMinAlloc = cl_ulong(128) << 20;
      cl_ulong global = device_val<cl_ulong>(d, CL_DEVICE_GLOBAL_MEM_SIZE, 0);
      cl_ulong alloc = device_val<cl_ulong>(d, CL_DEVICE_MAX_MEM_ALLOC_SIZE, 0);
      if (alloc == 0) alloc = std::max(global / 4, kMinAlloc);
      if (global == 0) global = alloc * 4;
      di.global_mem_bytes = global;
      di.max_alloc_bytes = std::min(alloc, global);
      di.compute_units = static_cast<int>(device_val<cl_uint>(d, CL_DEVICE_MAX_COMPUTE_UNITS, 1));
      // fp64: the extension string, or a non-zero double-precision config (the
      // OpenCL 1.2 way; some drivers list only one). Neither: float
      // accumulators (kernels/reduce/film_accumulate.cl).
      std::string ext = device_str(d, CL_DEVICE_EXTENSIONS, "");
      di.has_fp64 = ext.find("cl_khr_fp64") != std::string::npos ||
                    device_val<cl_device_fp_config>(d, CL_DEVICE_DOUBLE_FP_CONFIG, 0) != 0;
      di.has_int64_atomics = ext.find("cl_khr_int64_base_atomics") != std::string::npos;
      // Testing the fallback on a device that has fp64 (tests/device_fallback_test.cpp).
      if (const char* e = std::getenv("TOF_DISABLE_FP64"); e && *e == '1') di.has_fp64 = false;
      out.push_back(di);
    }
  }
  if (out.empty()) throw ClError(kNoPlatformHint, CL_DEVICE_NOT_FOUND);
  return out;
}

DeviceInfo select_device(const std::string& spec) {
  auto devs = list_devices();
  if (spec.empty() || spec == "auto" || spec == "gpu") {
    for (auto& d : devs)
      if (d.is_gpu) return d;
    if (spec == "gpu") throw ClError("--device gpu: no GPU OpenCL device found", CL_DEVICE_NOT_FOUND);
    for (auto& d : devs)
      if (!d.is_gpu) return d;
    return devs.front();
  }
  if (spec == "cpu") {
    for (auto& d : devs)
      if (!d.is_gpu) return d;
    throw ClError("--device cpu: no CPU OpenCL device found (install pocl-opencl-icd)",
                  CL_DEVICE_NOT_FOUND);
  }
  char* end = nullptr;
  long idx = std::strtol(spec.c_str(), &end, 10);
  if (end == spec.c_str() || *end != '\0' || idx < 0 || idx >= static_cast<long>(devs.size()))
    throw ClError(fmt::format("--device {}: expected cpu, gpu or an index 0..{} (see --list-devices)",
                              spec, devs.size() - 1),
                  CL_INVALID_DEVICE);
  return devs[static_cast<size_t>(idx)];
}

std::vector<DeviceInfo> select_devices(const std::string& spec) {
  if (spec == "all") return list_devices();
  if (spec.find(',') == std::string::npos) return {select_device(spec)};
  auto devs = list_devices();
  std::vector<DeviceInfo> out;
  std::size_t at = 0;
  while (at <= spec.size()) {
    const std::size_t comma = std::min(spec.find(',', at), spec.size());
    const std::string item = spec.substr(at, comma - at);
    char* end = nullptr;
    const long idx = item.empty() ? -1 : std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || item.find_first_not_of("0123456789") != std::string::npos || idx < 0 ||
        idx >= static_cast<long>(devs.size()))
      throw ClError(fmt::format("--device {}: \"{}\" is not a device index 0..{} (see --list-devices)", spec, item,
                                devs.size() - 1),
                    CL_INVALID_DEVICE);
    for (const auto& d : out)
      if (d.index == idx) throw ClError(fmt::format("--device {}: device {} is listed twice", spec, idx), CL_INVALID_DEVICE);
    out.push_back(devs[static_cast<std::size_t>(idx)]);
    at = comma + 1;
  }
  return out;
}

std::string cache_dir() {
  if (const char* d = std::getenv("TOF_CACHE_DIR"); d && *d) return d;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::string(x) + "/toftracer";
  if (const char* h = std::getenv("HOME"); h && *h) return std::string(h) + "/.cache/toftracer";
  return "/tmp/toftracer-cache";
}

// ---------------------------------------------------------------- Program
Program::Program(Program&& o) noexcept { *this = std::move(o); }
Program& Program::operator=(Program&& o) noexcept {
  std::swap(program_, o.program_);
  std::swap(kernels_, o.kernels_);
  from_cache_ = o.from_cache_;
  build_seconds_ = o.build_seconds_;
  std::swap(build_log_, o.build_log_);
  return *this;
}
Program::~Program() {
  for (auto& k : kernels_) clReleaseKernel(k.second);
  if (program_) clReleaseProgram(program_);
}
cl_kernel Program::kernel(const std::string& name) {
  for (auto& k : kernels_)
    if (k.first == name) return k.second;
  cl_int err = CL_SUCCESS;
  cl_kernel k = clCreateKernel(program_, name.c_str(), &err);
  CL_CHECK_STAGE(err, name);
  kernels_.emplace_back(name, k);
  return k;
}

// ---------------------------------------------------------------- Buffer
Buffer::Buffer(Buffer&& o) noexcept { *this = std::move(o); }
Buffer& Buffer::operator=(Buffer&& o) noexcept {
  std::swap(mem_, o.mem_);
  std::swap(bytes_, o.bytes_);
  return *this;
}
Buffer::~Buffer() {
  if (mem_) clReleaseMemObject(mem_);
}

// ---------------------------------------------------------------- Context
Context::Context(const DeviceInfo& device, bool profiling) : device_(device), profiling_(profiling) {
  cl_int err = CL_SUCCESS;
  cl_context_properties props[] = {CL_CONTEXT_PLATFORM,
                                   reinterpret_cast<cl_context_properties>(device.platform), 0};
  context_ = clCreateContext(props, 1, &device_.device, nullptr, nullptr, &err);
  CL_CHECK(err);
  queue_ = clCreateCommandQueue(context_, device_.device, profiling ? CL_QUEUE_PROFILING_ENABLE : 0, &err);
  CL_CHECK(err);
}

void Context::begin_render() {
  finish();
  launched_ = false;
  profile_.clear();
}

Context::~Context() {
  for (auto& e : pending_) clReleaseEvent(e.second);
  if (queue_) clReleaseCommandQueue(queue_);
  if (context_) clReleaseContext(context_);
}

namespace {
// Maps "<file>:<line>:<col>: error" lines of a build log whose file is the
// synthetic program name back to the kernel file named by #line (compilers
// already print the #line file name; this only tidies the prefix).
std::string tidy_log(const std::string& log) {
  std::string out;
  std::istringstream in(log);
  std::string line;
  while (std::getline(in, line)) {
    out += "  " + line + "\n";
  }
  return out;
}

// One read of the known size (a stringstream copy of the corner's 0.9 MB
// binary took about 6 ms of the start-up).
bool read_file(const fs::path& p, std::string& out) {
  std::ifstream f(p, std::ios::binary | std::ios::ate);
  if (!f) return false;
  const std::streamoff n = f.tellg();
  if (n < 0) return false;
  out.resize(static_cast<std::size_t>(n));
  f.seekg(0);
  return static_cast<bool>(f.read(out.data(), n));
}

// TOF_KERNEL_LOG=FILE appends "<main file> <options>" for every program built:
// ctest sets it for the whole suite, so tests/gpu_compile_check.py also
// compiles for GPUs the feature sets the tests' own scenes use. One write per
// line with O_APPEND, so concurrent test processes do not interleave.
void log_build(const std::string& main_file, const std::string& opts) {
  const char* path = std::getenv("TOF_KERNEL_LOG");
  if (!path || !*path) return;
  std::string line = main_file + " " + opts + "\n";
  int fd = ::open(path, O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return;
  ssize_t n = ::write(fd, line.data(), line.size());
  (void)n;
  ::close(fd);
}

// The compiler's own printing: PoCL's clang writes "N warnings generated."
// straight to the process's stderr (the warnings themselves go to the build
// log), so every clBuildProgram runs with fd 2 pointed at a temporary file,
// and what it printed joins the build log instead of the user's terminal.
// Builds on several devices at once share the redirection (a count of
// users); each takes what was printed while it built.
class StderrCapture {
 public:
  StderrCapture() {
    std::lock_guard<std::mutex> lk(m());
    State& s = state();
    if (s.users == 0) {
      std::fflush(stderr);
      std::FILE* f = std::tmpfile();
      s.saved = f ? ::dup(2) : -1;
      if (f && s.saved >= 0 && ::dup2(::fileno(f), 2) >= 0) {
        s.file = f;
      } else {
        if (s.saved >= 0) ::close(s.saved);
        if (f) std::fclose(f);
        s.saved = -1;
      }
    }
    ++s.users;
    start_ = s.file ? ::lseek(::fileno(s.file), 0, SEEK_END) : 0;
  }
  // What was printed since this capture began.
  std::string take() {
    std::lock_guard<std::mutex> lk(m());
    State& s = state();
    std::string out;
    if (!s.file) return out;
    std::fflush(stderr);
    const off_t end = ::lseek(::fileno(s.file), 0, SEEK_END);
    if (end > start_) {
      out.resize(std::size_t(end - start_));
      const ssize_t n = ::pread(::fileno(s.file), out.data(), out.size(), start_);
      out.resize(n > 0 ? std::size_t(n) : 0);
    }
    start_ = end;
    return out;
  }
  ~StderrCapture() {
    std::lock_guard<std::mutex> lk(m());
    State& s = state();
    if (--s.users > 0 || !s.file) return;
    std::fflush(stderr);
    ::dup2(s.saved, 2);
    ::close(s.saved);
    std::fclose(s.file);
    s.file = nullptr;
    s.saved = -1;
  }
  StderrCapture(const StderrCapture&) = delete;
  StderrCapture& operator=(const StderrCapture&) = delete;

 private:
  struct State {
    int users = 0, saved = -1;
    std::FILE* file = nullptr;
  };
  static std::mutex& m() {
    static std::mutex mu;
    return mu;
  }
  static State& state() {
    static State st;
    return st;
  }
  off_t start_ = 0;
};

// clBuildProgram with the compiler's printing captured; *log gets the build
// log and that printing (trimmed; "" when the compiler said nothing).
cl_int build_program(cl_program prog, cl_device_id dev, const std::string& opts, std::string* log) {
  StderrCapture capture;
  const cl_int err = clBuildProgram(prog, 1, &dev, opts.c_str(), nullptr, nullptr);
  std::string printed = capture.take();
  size_t n = 0;
  std::string text;
  if (clGetProgramBuildInfo(prog, dev, CL_PROGRAM_BUILD_LOG, 0, nullptr, &n) == CL_SUCCESS && n > 1) {
    text.assign(n, '\0');
    clGetProgramBuildInfo(prog, dev, CL_PROGRAM_BUILD_LOG, n, text.data(), nullptr);
    while (!text.empty() && text.back() == '\0') text.pop_back();
  }
  if (!printed.empty()) text += (text.empty() || text.back() == '\n' ? "" : "\n") + printed;
  const auto first = text.find_first_not_of(" \t\r\n");
  if (log) *log = first == std::string::npos ? std::string() : text.substr(first);
  return err;
}

// A cache entry (KEY.bin): a header of the magic, the binary's size and its
// CRC-32, then the binary. A truncated or damaged entry (a full disk, a
// flipped byte) crashed PoCL inside clBuildProgram; one that does not match
// its header is rebuilt.
constexpr char kEntryMagic[8] = {'T', 'O', 'F', 'K', 'B', 'I', 'N', '1'};
constexpr std::size_t kEntryHeader = 24;  // magic, u64 size, u32 crc, u32 zero

std::string entry_of(const std::string& binary) {
  std::string e(kEntryHeader, '\0');
  std::memcpy(e.data(), kEntryMagic, 8);
  const std::uint64_t size = binary.size();
  const std::uint32_t crc = std::uint32_t(
      crc32_z(crc32_z(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(binary.data()), binary.size()));
  for (int i = 0; i < 8; ++i) e[8 + i] = char((size >> (8 * i)) & 0xff);
  for (int i = 0; i < 4; ++i) e[16 + i] = char((crc >> (8 * i)) & 0xff);
  return e + binary;
}

// The binary of a cache entry read whole; false when it does not check out.
bool binary_of(const std::string& entry, std::string* binary) {
  if (entry.size() < kEntryHeader || std::memcmp(entry.data(), kEntryMagic, 8) != 0) return false;
  std::uint64_t size = 0;
  std::uint32_t crc = 0;
  for (int i = 0; i < 8; ++i) size |= std::uint64_t(static_cast<unsigned char>(entry[8 + i])) << (8 * i);
  for (int i = 0; i < 4; ++i) crc |= std::uint32_t(static_cast<unsigned char>(entry[16 + i])) << (8 * i);
  if (size == 0 || size != entry.size() - kEntryHeader) return false;
  const Bytef* data = reinterpret_cast<const Bytef*>(entry.data() + kEntryHeader);
  if (std::uint32_t(crc32_z(crc32_z(0L, Z_NULL, 0), data, std::size_t(size))) != crc) return false;
  binary->assign(entry, kEntryHeader, std::string::npos);
  return true;
}

// The build log kept next to the cache entry (KEY.log), or none.
void keep_log(const fs::path& entry, const std::string& log) {
  fs::path p = entry;
  p.replace_extension(".log");
  std::error_code ec;
  if (log.empty()) {
    fs::remove(p, ec);
    return;
  }
  fs::create_directories(p.parent_path(), ec);
  std::ofstream(p, std::ios::binary) << log << (log.back() == '\n' ? "" : "\n");
}

// An advisory lock (flock) on KEY.lock in the cache folder, held while a
// program is looked up in the cache and, on a miss, built and stored: a second
// process (or thread) that builds the same program waits, then finds the
// entry and starts from the cache (PoCL's, for the marker) instead of
// compiling it again. Never an error: where the lock file cannot be opened (a
// read-only cache folder) or flock fails, the build goes on without it; the
// kernel drops the lock of a process that dies; a wait longer than
// kLockWait (a builder stopped or hung) gives up and builds. The lock files
// stay (an unlinked lock file could be held by one process while another
// locks a new one of the same name). TOF_BUILD_LOCK=off skips the lock (file
// systems whose flock blocks or misbehaves).
class BuildLock {
 public:
  static constexpr std::chrono::seconds kLockWait{300};
  explicit BuildLock(const fs::path& path) {
    if (const char* v = std::getenv("TOF_BUILD_LOCK"); v && std::string(v) == "off") return;
    std::error_code ec;
    fs::create_directories(path.parent_path(), ec);
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) return;
    const auto until = std::chrono::steady_clock::now() + kLockWait;
    while (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      if ((errno != EWOULDBLOCK && errno != EINTR) || std::chrono::steady_clock::now() > until) {
        ::close(fd_);
        fd_ = -1;
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  ~BuildLock() {
    if (fd_ >= 0) {
      ::flock(fd_, LOCK_UN);
      ::close(fd_);
    }
  }
  BuildLock(const BuildLock&) = delete;
  BuildLock& operator=(const BuildLock&) = delete;
  bool held() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

}  // namespace

Program Context::build(const std::string& main_file, const std::vector<std::string>& options,
                       const std::function<void()>& on_compile) {
  auto t0 = std::chrono::steady_clock::now();
  const std::string opts = build_options(device_, options);
  log_build(main_file, opts);

  // The key: the program's text, its options and the device. With the
  // embedded sources the text is fixed by the build, so their fingerprint
  // (computed at build time) and the main file's name stand for it, and the
  // program is expanded only when it is compiled: expanding and hashing the
  // megabyte of source took about 20 ms of every start-up (measured on the
  // corner, 2 cores). With --kernel-dir the expanded text itself is hashed.
  std::string source;
  std::string key_text = g_kernel_dir.empty()
                             ? std::string(tof::embedded_sources_fingerprint()) + "|" + main_file
                             : (source = program_source(main_file));
  key_text += "\n--\n" + opts + "\n--\n" + device_.platform_name + "|" + device_.device_name + "|" +
              device_.version + "|" + device_.driver;
  std::string key = fmt::format("{:016x}", fnv1a(key_text));
  auto source_text = [&]() -> const std::string& {
    if (source.empty()) source = program_source(main_file);
    return source;
  };
  // PoCL caches the build of a source itself (POCL_CACHE_DIR: the program's
  // bitcode, and each kernel's code per work-group size at its first
  // launch), and asking it for CL_PROGRAM_BINARIES compiles every kernel of
  // the program once more for a dynamic work-group size that no launch uses:
  // measured on 2 cores, 10 s to build the corner's program from source and
  // 31 s more for the binary, against 0.3 s for a rebuild from PoCL's cache.
  // But a warm start from that cache is slower than from the stored binary
  // (0.20 s against 0.125 s to the corner's first launch, measured), and a
  // user's renders are mostly warm. So the binary is kept by default
  // (key.bin); TOF_KERNEL_CACHE_MODE=source, which the test suite sets (its
  // builds are mostly cold), keeps a marker (key.src) for PoCL instead: the
  // program was built here before, build the source again (from PoCL's
  // cache). Other drivers always get their binary stored.
  const char* mode = std::getenv("TOF_KERNEL_CACHE_MODE");
  if (mode && *mode && std::string(mode) != "binary" && std::string(mode) != "source")
    throw std::runtime_error(fmt::format("TOF_KERNEL_CACHE_MODE must be binary or source, not '{}'", mode));
  const bool marker = device_.platform_name.find("Portable Computing Language") != std::string::npos &&
                      mode && std::string(mode) == "source";
  fs::path cache = fs::path(cache_dir()) / (key + (marker ? ".src" : ".bin"));
  const BuildLock lock(fs::path(cache_dir()) / (key + ".lock"));

  Program prog;
  cl_int err = CL_SUCCESS;
  std::string binary;
  if (marker && fs::exists(cache)) {
    const std::string& text = source_text();
    const char* src = text.c_str();
    size_t len = text.size();
    prog.program_ = clCreateProgramWithSource(context_, 1, &src, &len, &err);
    CL_CHECK_STAGE(err, main_file);
    if (build_program(prog.program_, device_.device, opts, nullptr) == CL_SUCCESS) {
      prog.from_cache_ = true;
    } else {  // rebuilt below, which reports the log
      clReleaseProgram(prog.program_);
      prog.program_ = nullptr;
    }
  } else if (std::string entry; !marker && read_file(cache, entry) && !entry.empty()) {
    if (!binary_of(entry, &binary)) {  // truncated or damaged: rebuilt below
      std::error_code ec;
      fs::remove(cache, ec);
    } else {
      const unsigned char* bp = reinterpret_cast<const unsigned char*>(binary.data());
      size_t bs = binary.size();
      cl_int bin_status = CL_SUCCESS;
      prog.program_ =
          clCreateProgramWithBinary(context_, 1, &device_.device, &bs, &bp, &bin_status, &err);
      if (err == CL_SUCCESS && bin_status == CL_SUCCESS &&
          build_program(prog.program_, device_.device, opts, nullptr) == CL_SUCCESS) {
        prog.from_cache_ = true;
      } else {
        if (prog.program_) clReleaseProgram(prog.program_);
        prog.program_ = nullptr;
        std::error_code ec;
        fs::remove(cache, ec);  // stale or corrupt entry
      }
    }
  }
  if (!prog.program_) {
    if (on_compile) on_compile();
    const std::string& text = source_text();
    const char* src = text.c_str();
    size_t len = text.size();
    prog.program_ = clCreateProgramWithSource(context_, 1, &src, &len, &err);
    CL_CHECK_STAGE(err, main_file);
    std::string log;
    err = build_program(prog.program_, device_.device, opts, &log);
    keep_log(cache, log);
    prog.build_log_ = log;
    if (err != CL_SUCCESS) {
      throw ClError(fmt::format("building kernels/{} for {} failed ({}), options: {}\n{}", main_file,
                                device_.device_name, error_name(err), opts, tidy_log(log)),
                    err);
    }
    // Store the binary (PoCL: the marker); a cache failure is not an error
    // (read-only home, say).
    size_t bs = 0;
    if (marker) {
      std::error_code ec;
      fs::create_directories(cache.parent_path(), ec);
      std::ofstream(cache) << main_file << " " << opts << "\n";
    } else if (clGetProgramInfo(prog.program_, CL_PROGRAM_BINARY_SIZES, sizeof(bs), &bs, nullptr) ==
            CL_SUCCESS &&
        bs > 0) {
      std::string bin(bs, '\0');
      unsigned char* bp = reinterpret_cast<unsigned char*>(bin.data());
      if (clGetProgramInfo(prog.program_, CL_PROGRAM_BINARIES, sizeof(bp), &bp, nullptr) ==
          CL_SUCCESS) {
        std::error_code ec;
        fs::create_directories(cache.parent_path(), ec);
        fs::path tmp = cache;
        // Per process and thread: several devices of one render may build
        // the same program at once (--device all).
        tmp += fmt::format(".tmp{}.{}", static_cast<long>(getpid()),
                           std::hash<std::thread::id>{}(std::this_thread::get_id()));
        {
          const std::string entry = entry_of(bin);
          std::ofstream f(tmp, std::ios::binary);
          if (f) f.write(entry.data(), static_cast<std::streamsize>(entry.size()));
          f.close();
          if (!f) fs::remove(tmp, ec);  // a short write (a full disk) is no entry
        }
        fs::rename(tmp, cache, ec);
        if (ec) fs::remove(tmp, ec);
      }
    }
  }
  prog.build_seconds_ =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return prog;
}

Buffer Context::alloc(std::size_t bytes, const void* host, cl_mem_flags flags) {
  Buffer b = create_buffer(bytes, host, flags);
  if (!host) fill_zero(b);
  return b;
}

Buffer Context::alloc_uninitialized(std::size_t bytes, cl_mem_flags flags) { return create_buffer(bytes, nullptr, flags); }

Buffer Context::create_buffer(std::size_t bytes, const void* host, cl_mem_flags flags) {
  if (bytes == 0) bytes = 16;
  Buffer b;
  cl_int err = CL_SUCCESS;
  if (host) flags |= CL_MEM_COPY_HOST_PTR;
  b.mem_ = clCreateBuffer(context_, flags, bytes, const_cast<void*>(host), &err);
  if (err != CL_SUCCESS)
    throw ClError(fmt::format("host/cl/runtime.cpp: {} allocating a {:.1f} MiB device buffer on {}",
                              error_name(err), bytes / 1048576.0, device_.device_name),
                  err);
  b.bytes_ = bytes;
  return b;
}

void Context::write(const Buffer& b, const void* src, std::size_t bytes, std::size_t offset) {
  CL_CHECK(clEnqueueWriteBuffer(queue_, b.get(), CL_TRUE, offset, bytes, src, 0, nullptr, nullptr));
}

void Context::read(const Buffer& b, void* dst, std::size_t bytes, std::size_t offset) {
  CL_CHECK(clEnqueueReadBuffer(queue_, b.get(), CL_TRUE, offset, bytes, dst, 0, nullptr, nullptr));
}

void Context::fill_zero(const Buffer& b, std::size_t bytes) {
  if (bytes == 0) bytes = b.size();
  // PoCL fills a 4-byte pattern word by word, a 1-byte one as a memset
  // (measured on the 2-vCPU Xeon: 4.3 against 2.2 ms for 16 MiB), so CPU
  // devices get bytes; GPUs keep words.
  const cl_uint zero = 0;
  if (bytes % 4 == 0 && device_.is_gpu) {
    CL_CHECK(clEnqueueFillBuffer(queue_, b.get(), &zero, sizeof(zero), 0, bytes, 0, nullptr,
                                 nullptr));
  } else {
    const unsigned char z = 0;
    CL_CHECK(clEnqueueFillBuffer(queue_, b.get(), &z, 1, 0, bytes, 0, nullptr, nullptr));
  }
}

void Context::launch(cl_kernel k, std::size_t global, std::size_t local, const char* stage) {
  if (global == 0) return;
  size_t g = global;
  if (local > 0) g = (global + local - 1) / local * local;
  size_t l = local;
  if (!launched_) {
    launched_ = true;
    first_launch_ = std::chrono::steady_clock::now();
  }
  cl_event ev = nullptr;
  CL_CHECK_STAGE(clEnqueueNDRangeKernel(queue_, k, 1, nullptr, &g, local > 0 ? &l : nullptr, 0,
                                        nullptr, profiling_ ? &ev : nullptr),
                 stage);
  if (ev) pending_.emplace_back(stage, ev);
}

void Context::finish() {
  CL_CHECK(clFinish(queue_));
  // Profiling: fold the finished launches into the per-stage totals.
  for (auto& [stage, ev] : pending_) {
    cl_ulong t0 = 0, t1 = 0;
    cl_int e0 = clGetEventProfilingInfo(ev, CL_PROFILING_COMMAND_START, sizeof(t0), &t0, nullptr);
    cl_int e1 = clGetEventProfilingInfo(ev, CL_PROFILING_COMMAND_END, sizeof(t1), &t1, nullptr);
    clReleaseEvent(ev);
    auto it = std::find_if(profile_.begin(), profile_.end(), [&](const StageTime& s) { return s.stage == stage; });
    if (it == profile_.end()) it = profile_.insert(profile_.end(), StageTime{stage, 0.0, 0});
    it->launches += 1;
    if (e0 == CL_SUCCESS && e1 == CL_SUCCESS && t1 >= t0) it->seconds += double(t1 - t0) * 1e-9;
  }
  pending_.clear();
}

}  // namespace tof::cl
