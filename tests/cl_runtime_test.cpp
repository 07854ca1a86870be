// The OpenCL runtime on the default CPU device (PoCL in CI): builds, runs,
// caches and reports errors with their place.
#include <doctest/doctest.h>

#include "cl/runtime.h"

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

using namespace tof;

TEST_CASE("runtime: a kernel built with -D options computes y = a*x + y + offset") {
  auto dev = cl::select_device("cpu");
  cl::Context ctx(dev);
  auto prog = ctx.build("tests/runtime_probe.cl", {"-DPROBE_OFFSET=0.25f"});
  std::vector<float> x(1000), y(1000);
  for (int i = 0; i < 1000; ++i) {
    x[i] = float(i);
    y[i] = 1.0f;
  }
  auto bx = ctx.upload(x);
  auto by = ctx.upload(y, CL_MEM_READ_WRITE);
  cl_kernel k = prog.kernel("saxpy");
  cl::set_args(k, "saxpy", bx, by, 2.0f, cl_uint(1000));
  ctx.launch(k, 1000, 64, "saxpy");
  ctx.finish();
  auto out = ctx.download<float>(by, 1000);
  for (int i = 0; i < 1000; i += 97) CHECK(out[i] == doctest::Approx(2.0 * i + 1.25));
  CHECK(out[999] == doctest::Approx(2.0 * 999 + 1.25));
}

TEST_CASE("runtime: binding fewer or more arguments than a kernel takes is an error naming it") {
  auto dev = cl::select_device("cpu");
  cl::Context ctx(dev);
  auto prog = ctx.build("tests/runtime_probe.cl", {"-DPROBE_OFFSET=0.25f"});
  auto bx = ctx.upload(std::vector<float>(4, 1.0f));
  cl_kernel k = prog.kernel("saxpy");  // 4 arguments
  CHECK_THROWS_WITH_AS(cl::set_args(k, "saxpy", bx, bx, 2.0f), "kernel saxpy: 3 arguments set, but it takes 4",
                       cl::ClError);
  cl::KernelArgs args(k, "saxpy");
  args.add(bx, bx, 2.0f, cl_uint(4));
  CHECK(args.count() == 4);
  CHECK_NOTHROW(args.done());
}

TEST_CASE("runtime: a file first included inside a dropped #if branch is still there when included again") {
  auto dev = cl::select_device("cpu");
  cl::Context ctx(dev);
  auto prog = ctx.build("tests/runtime_cond_include.cl", {});
  auto by = ctx.upload(std::vector<float>(64, 0.0f), CL_MEM_READ_WRITE);
  cl_kernel k = prog.kernel("probe");
  cl::set_args(k, "probe", by);
  ctx.launch(k, 64, 0, "probe");
  ctx.finish();
  auto out = ctx.download<float>(by, 64);
  CHECK(out[0] == 3.5f);
  CHECK(out[63] == 3.5f);
}

namespace {

// How often `needle` occurs in `s`.
std::size_t count_of(const std::string& s, const std::string& needle) {
  std::size_t n = 0;
  for (std::size_t p = s.find(needle); p != std::string::npos; p = s.find(needle, p + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("runtime: a guarded file's repeats are left out of the expansion only where they are certainly empty") {
  const std::string src = cl::program_source("tests/runtime_repeat_include.cl");
  // runtime_inc.h: at file level, then inside each runtime_inc2.h expansion,
  // where it is already in: once. runtime_inc2.h: once in the #ifdef branch
  // (twice included), once in #else, once after #endif.
  CHECK(count_of(src, "return 3.5f") == 1);
  CHECK(count_of(src, "return 0.25f") == 3);
  // The shipped program: each guarded file of the corner's lanes program
  // once, not once per inclusion (17 MB before, about 1 MB).
  const std::string prog = cl::program_source("tof_program.cl");
  CHECK(prog.size() < 4000000);
  CHECK(count_of(prog, "#define TOF_COMPAT_H") <= 2);
  auto dev = cl::select_device("cpu");
  cl::Context ctx(dev);
  for (const char* d : {"-DPROBE_A", "-DPROBE_B"}) {
    auto probe = ctx.build("tests/runtime_repeat_include.cl", {d});
    auto by = ctx.upload(std::vector<float>(8, 0.0f), CL_MEM_READ_WRITE);
    cl_kernel k = probe.kernel("probe");
    cl::set_args(k, "probe", by);
    ctx.launch(k, 8, 0, "probe");
    ctx.finish();
    CHECK(ctx.download<float>(by, 8)[7] == 3.75f);
  }
}

TEST_CASE("runtime: a second build of the same program comes from the disk cache") {
  namespace fs = std::filesystem;
  // A folder of this process's own: checkouts running the suite at once do not share it.
  std::string dir = (fs::temp_directory_path() / ("tof_cache_test_" + std::to_string(getpid()))).string();
  auto dev = cl::select_device("cpu");
  const bool pocl = dev.platform_name.find("Portable") != std::string::npos;
  const char* env_mode = std::getenv("TOF_KERNEL_CACHE_MODE");  // restored at the end
  const std::string saved_mode = env_mode ? env_mode : "";
  // binary: the program binary (key.bin, the default); source: for PoCL a
  // marker (key.src) and the build from PoCL's own cache (runtime.cpp says why).
  for (const char* mode : {"binary", "source"}) {
    CAPTURE(mode);
    fs::remove_all(dir);
    setenv("TOF_CACHE_DIR", dir.c_str(), 1);
    setenv("TOF_KERNEL_CACHE_MODE", mode, 1);
    cl::Context ctx(dev);
    auto p1 = ctx.build("tests/runtime_probe.cl", {"-DPROBE_OFFSET=0.5f"});
    CHECK_FALSE(p1.from_cache());
    auto p2 = ctx.build("tests/runtime_probe.cl", {"-DPROBE_OFFSET=0.5f"});
    CHECK(p2.from_cache());
    auto p3 = ctx.build("tests/runtime_probe.cl", {"-DPROBE_OFFSET=0.75f"});
    CHECK_FALSE(p3.from_cache());  // other options, other key
    const std::string ext = pocl && std::string(mode) == "source" ? ".src" : ".bin";
    int entries = 0, locks = 0, others = 0;
    for (auto& e : fs::directory_iterator(dir))
      (e.path().extension() == ext ? entries : e.path().extension() == ".lock" ? locks : others) += 1;
    CHECK(entries == 2);
    const char* lock_env = std::getenv("TOF_BUILD_LOCK");
    CHECK(locks == (lock_env && std::string(lock_env) == "off" ? 0 : 2));  // one build lock a key (runtime.cpp: BuildLock)
    CHECK(others == 0);
  }
  setenv("TOF_KERNEL_CACHE_MODE", "sideways", 1);
  {
    cl::Context ctx(dev);
    CHECK_THROWS_WITH(ctx.build("tests/runtime_probe.cl", {"-DPROBE_OFFSET=0.5f"}),
                      doctest::Contains("TOF_KERNEL_CACHE_MODE must be binary or source"));
  }
  fs::remove_all(dir);
  unsetenv("TOF_CACHE_DIR");
  if (env_mode)
    setenv("TOF_KERNEL_CACHE_MODE", saved_mode.c_str(), 1);
  else
    unsetenv("TOF_KERNEL_CACHE_MODE");
}

namespace {

// The binary-mode cache entries (KEY.bin) of a folder.
std::vector<std::filesystem::path> bin_entries(const std::string& dir) {
  std::vector<std::filesystem::path> out;
  for (auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".bin") out.push_back(e.path());
  return out;
}

// runtime_probe.cl's saxpy on 1000 values: y = 2 x + 1 + PROBE_OFFSET.
float probe_value(cl::Context& ctx, cl::Program& prog) {
  std::vector<float> x(1000, 3.0f), y(1000, 1.0f);
  auto bx = ctx.upload(x);
  auto by = ctx.upload(y, CL_MEM_READ_WRITE);
  cl_kernel k = prog.kernel("saxpy");
  cl::set_args(k, "saxpy", bx, by, 2.0f, cl_uint(1000));
  ctx.launch(k, 1000, 64, "saxpy");
  ctx.finish();
  return ctx.download<float>(by, 1000)[999];
}

// Restores an environment variable at the end of a case.
struct EnvSaved {
  std::string name, value;
  bool had;
  explicit EnvSaved(const char* n) : name(n) {
    const char* v = std::getenv(n);
    had = v != nullptr;
    value = v ? v : "";
  }
  ~EnvSaved() {
    if (had)
      setenv(name.c_str(), value.c_str(), 1);
    else
      unsetenv(name.c_str());
  }
};

}  // namespace

TEST_CASE("runtime: a truncated or damaged cache entry is rebuilt, never loaded") {
  // A truncated KEY.bin crashed PoCL inside clBuildProgram, with no message;
  // a flipped byte was loaded as it was.
  namespace fs = std::filesystem;
  const std::string dir = (fs::temp_directory_path() / ("tof_cache_damage_" + std::to_string(getpid()))).string();
  EnvSaved keep_dir("TOF_CACHE_DIR"), keep_mode("TOF_KERNEL_CACHE_MODE");
  fs::remove_all(dir);
  setenv("TOF_CACHE_DIR", dir.c_str(), 1);
  setenv("TOF_KERNEL_CACHE_MODE", "binary", 1);
  auto dev = cl::select_device("cpu");
  cl::Context ctx(dev);
  const std::vector<std::string> opts = {"-DPROBE_OFFSET=0.125f"};
  {
    auto p = ctx.build("tests/runtime_probe.cl", opts);
    CHECK_FALSE(p.from_cache());
  }
  REQUIRE(bin_entries(dir).size() == 1);
  const fs::path entry = bin_entries(dir).front();
  const auto whole = fs::file_size(entry);
  REQUIRE(whole > 64);
  auto damage = [&](const std::string& how) {
    if (how == "truncated") {
      fs::resize_file(entry, whole / 2);
    } else if (how == "one byte short") {
      fs::resize_file(entry, whole - 1);
    } else if (how == "flipped") {
      std::fstream f(entry, std::ios::in | std::ios::out | std::ios::binary);
      f.seekg(std::streamoff(whole / 2));
      char c = 0;
      f.read(&c, 1);
      c = char(c ^ 0x10);
      f.seekp(std::streamoff(whole / 2));
      f.write(&c, 1);
    } else {
      std::ofstream(entry, std::ios::binary) << "not a program";
    }
  };
  for (const std::string how : {"truncated", "one byte short", "flipped", "replaced"}) {
    CAPTURE(how);
    damage(how);
    auto p = ctx.build("tests/runtime_probe.cl", opts);
    CHECK_FALSE(p.from_cache());  // rebuilt from source
    CHECK(probe_value(ctx, p) == 2.0f * 3.0f + 1.0f + 0.125f);
    REQUIRE(bin_entries(dir).size() == 1);
    auto q = ctx.build("tests/runtime_probe.cl", opts);
    CHECK(q.from_cache());  // stored again, whole
    CHECK(probe_value(ctx, q) == 7.125f);
  }
  fs::remove_all(dir);
}

TEST_CASE("runtime: the compiler's warnings go to the build log and KEY.log, not to stderr") {
  // PoCL's clang printed "N warnings generated." on the user's terminal
  // (--quiet or not).
  namespace fs = std::filesystem;
  const fs::path root = fs::temp_directory_path() / ("tof_build_log_" + std::to_string(getpid()));
  fs::remove_all(root);
  fs::create_directories(root / "kernels" / "tests");
  // Unique text: PoCL's own cache must not know the program.
  std::ofstream(root / "kernels" / "tests" / "warn_probe.cl")
      << "#warning \"a probe warning " << getpid() << "\"\n"
      << "__kernel void probe(__global float* y) { y[get_global_id(0)] = 4.5f; }\n";
  EnvSaved keep_dir("TOF_CACHE_DIR");
  setenv("TOF_CACHE_DIR", (root / "cache").c_str(), 1);
  auto dev = cl::select_device("cpu");
  cl::set_kernel_dir((root / "kernels").string());
  // fd 2 into a file while the program builds.
  std::fflush(stderr);
  const int saved = dup(2);
  const std::string err_path = (root / "stderr.txt").string();
  const int fd = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  REQUIRE(fd >= 0);
  dup2(fd, 2);
  std::string log;
  bool cached = true;
  {
    cl::Context ctx(dev);
    auto prog = ctx.build("tests/warn_probe.cl", {});
    log = prog.build_log();
    cached = prog.from_cache();
  }
  std::fflush(stderr);
  dup2(saved, 2);
  ::close(saved);
  ::close(fd);
  cl::set_kernel_dir("");
  std::ifstream in(err_path);
  const std::string printed((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK_FALSE(cached);
  CHECK_MESSAGE(printed.find("warning") == std::string::npos, printed);
  CHECK_MESSAGE(log.find("a probe warning") != std::string::npos, log);
  // Kept next to the cache entry.
  int logs = 0;
  for (auto& e : fs::directory_iterator(root / "cache"))
    if (e.path().extension() == ".log") {
      std::ifstream l(e.path());
      const std::string text((std::istreambuf_iterator<char>(l)), std::istreambuf_iterator<char>());
      CHECK(text.find("a probe warning") != std::string::npos);
      ++logs;
    }
  CHECK(logs == 1);
  fs::remove_all(root);
}

// The cache key stands for the program's text: with the embedded sources
// their build-time fingerprint, with a kernel folder the expanded text itself,
// so an edit to an included file there is a new key, never the old binary.
TEST_CASE("runtime: with a kernel folder, an edit to an included file rebuilds the program") {
  namespace fs = std::filesystem;
  const fs::path root = fs::temp_directory_path() / ("tof_cache_kdir_test_" + std::to_string(getpid()));
  fs::remove_all(root);
  fs::create_directories(root / "kernels" / "tests");
  fs::create_directories(root / "kernels" / "shared");
  auto put = [&](const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; };
  put(root / "kernels" / "tests" / "probe_kdir.cl",
      "#include \"shared/probe_value.h\"\n"
      "__kernel void probe(__global float* y) { y[get_global_id(0)] = PROBE_VALUE; }\n");
  put(root / "kernels" / "shared" / "probe_value.h", "#define PROBE_VALUE 1.5f\n");
  setenv("TOF_CACHE_DIR", (root / "cache").c_str(), 1);
  auto dev = cl::select_device("cpu");
  auto run = [&](bool expect_cached) {
    cl::Context ctx(dev);
    auto prog = ctx.build("tests/probe_kdir.cl", {});
    CHECK(prog.from_cache() == expect_cached);
    auto by = ctx.upload(std::vector<float>(8, 0.0f), CL_MEM_READ_WRITE);
    cl_kernel k = prog.kernel("probe");
    cl::set_args(k, "probe", by);
    ctx.launch(k, 8, 0, "probe");
    ctx.finish();
    return ctx.download<float>(by, 8)[3];
  };
  cl::set_kernel_dir((root / "kernels").string());
  CHECK(run(false) == 1.5f);
  CHECK(run(true) == 1.5f);
  put(root / "kernels" / "shared" / "probe_value.h", "#define PROBE_VALUE 2.5f\n");
  CHECK(run(false) == 2.5f);  // the edited include: a new key
  cl::set_kernel_dir("");
  // The embedded sources do not hold this file: the same name no longer builds.
  {
    cl::Context ctx(dev);
    CHECK_THROWS_WITH(ctx.build("tests/probe_kdir.cl", {}), doctest::Contains("kernel source not found"));
  }
  unsetenv("TOF_CACHE_DIR");
  fs::remove_all(root);
}

// Two builders of one cold program (two tests of a parallel ctest run, two
// renders of a scene) compiled it twice. The cache key's lock makes the second
// wait for the first and start from the cache. The first builder, once it has
// begun compiling (on_compile), lets the second start and waits up to 2 s for
// it to begin compiling too: without the lock it does, at once, and the test
// fails with two compiles. Two threads with a context each: flock holds
// between two open files of one process as between processes.
TEST_CASE("runtime: two builders of the same cold program at once compile it once") {
  namespace fs = std::filesystem;
  const fs::path root = fs::temp_directory_path() / ("tof_build_lock_" + std::to_string(getpid()));
  fs::remove_all(root);
  fs::create_directories(root / "kernels" / "tests");
  // Unique text: PoCL's own cache must not know the program.
  std::ofstream(root / "kernels" / "tests" / "lock_probe.cl")
      << "// lock probe " << getpid() << "\n"
      << "__kernel void probe(__global float* y) { y[get_global_id(0)] = 5.5f; }\n";
  EnvSaved keep_dir("TOF_CACHE_DIR");
  EnvSaved keep_lock("TOF_BUILD_LOCK");
  unsetenv("TOF_BUILD_LOCK");
  setenv("TOF_CACHE_DIR", (root / "cache").c_str(), 1);
  auto dev = cl::select_device("cpu");
  cl::set_kernel_dir((root / "kernels").string());
  std::mutex m;
  std::condition_variable cv;
  int compiles = 0;
  bool first_compiling = false;
  bool cached[2] = {true, true};
  float value[2] = {0.0f, 0.0f};
  auto builder = [&](int i) {
    try {
      cl::Context ctx(dev);
      auto prog = ctx.build("tests/lock_probe.cl", {}, [&] {
        std::unique_lock<std::mutex> lk(m);
        ++compiles;
        cv.notify_all();
        if (i == 0) {
          first_compiling = true;
          cv.wait_for(lk, std::chrono::seconds(2), [&] { return compiles >= 2; });
        }
      });
      cached[i] = prog.from_cache();
      auto by = ctx.upload(std::vector<float>(8, 0.0f), CL_MEM_READ_WRITE);
      cl_kernel k = prog.kernel("probe");
      cl::set_args(k, "probe", by);
      ctx.launch(k, 8, 0, "probe");
      ctx.finish();
      value[i] = ctx.download<float>(by, 8)[5];
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lk(m);
      MESSAGE("builder " << i << ": " << e.what());
    }
  };
  std::thread first(builder, 0);
  {
    std::unique_lock<std::mutex> lk(m);
    cv.wait(lk, [&] { return first_compiling; });
  }
  std::thread second(builder, 1);
  first.join();
  second.join();
  cl::set_kernel_dir("");
  CHECK(compiles == 1);
  CHECK_FALSE(cached[0]);
  CHECK(cached[1]);  // waited for the first, then found its entry
  CHECK(value[0] == 5.5f);
  CHECK(value[1] == 5.5f);
  int locks = 0;
  for (auto& e : fs::directory_iterator(root / "cache")) locks += e.path().extension() == ".lock";
  CHECK(locks == 1);

  // A cache folder that cannot be made (here: below a file) has no lock
  // file either: the program still builds, without the lock.
  std::ofstream(root / "a-file") << "x";
  setenv("TOF_CACHE_DIR", (root / "a-file" / "cache").c_str(), 1);
  {
    cl::Context ctx(dev);
    auto prog = ctx.build("tests/runtime_probe.cl", {"-DPROBE_OFFSET=0.25f"});
    CHECK_FALSE(prog.from_cache());
    CHECK(prog.kernel("saxpy") != nullptr);
  }
  fs::remove_all(root);
}

TEST_CASE("runtime: a failed build shows the log with the kernel file and line") {
  auto dev = cl::select_device("cpu");
  cl::Context ctx(dev);
  try {
    ctx.build("tests/runtime_broken.cl", {});
    FAIL("build should fail");
  } catch (const cl::ClError& e) {
    std::string what = e.what();
    CHECK(what.find("tests/runtime_broken.cl") != std::string::npos);
    CHECK(what.find("runtime_broken.cl:5") != std::string::npos);
    CHECK(what.find("undeclared_symbol") != std::string::npos);
  }
}

TEST_CASE("runtime: a bad device spec names the choices") {
  CHECK_THROWS_WITH_AS(cl::select_device("99"), doctest::Contains("expected cpu, gpu or an index"),
                       cl::ClError);
  CHECK_THROWS_WITH_AS(cl::select_device("fast"), doctest::Contains("--list-devices"), cl::ClError);
}

TEST_CASE("runtime: failed calls name the host file, line and operation") {
  try {
    CL_CHECK(clFinish(nullptr));
    FAIL("should throw");
  } catch (const cl::ClError& e) {
    std::string what = e.what();
    CHECK(what.find("cl_runtime_test.cpp:") != std::string::npos);
    CHECK(what.find("CL_INVALID_COMMAND_QUEUE") != std::string::npos);
    CHECK(what.find("clFinish") != std::string::npos);
  }
}
