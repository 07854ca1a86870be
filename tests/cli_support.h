// What the CLI-level tests share: running the toftracer binary, temporary
// folders, reading histogram files, and a small double-precision vector for
// the quadratures.
#pragma once

#include <doctest/doctest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

namespace tof_test {

namespace fs = std::filesystem;

struct Run {
  int code = -1;
  std::string out;  // stdout and stderr together
  double seconds = 0;
};

// Runs a shell command line and collects its stdout (add 2>&1 for stderr).
inline Run run_command(const std::string& cmd) {
  Run r;
  auto t0 = std::chrono::steady_clock::now();
  FILE* p = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf{};
  while (p && fgets(buf.data(), buf.size(), p)) r.out += buf.data();
  int st = p ? pclose(p) : -1;
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// Runs TOF_BINARY with `args` (a shell fragment).
inline Run run_tof(const std::string& args) { return run_command(std::string(TOF_BINARY) + " " + args + " 2>&1"); }

// The same with environment assignments (`env` syntax: "A=1 B='x y'").
inline Run run_tof_env(const std::string& env, const std::string& args) {
  return run_command("env " + env + " " + std::string(TOF_BINARY) + " " + args + " 2>&1");
}

inline bool has(const std::string& s, const std::string& what) {
  return s.find(what) != std::string::npos;
}

// The bytes of a file ("" when it cannot be read).
inline std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

// A temporary folder removed at the end of the case.
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& tag) {
    static int counter = 0;
    path = fs::temp_directory_path() /
           ("tof_" + tag + "_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path / name) << text;
    return file(name);
  }
};

// One pixel of a histogram file: "# x y d1 L1 d2 L2 ...".
struct PixelHist {
  int x = -1, y = -1;
  std::vector<std::pair<double, double>> pairs;  // (label or raw length, radiance)
  // Sum of the radiance whose label lies in [lo, hi). The labels are
  // i * binsize printed with %.9g; half a bin of slack keeps 5.3 in [5.30, ...).
  double sum(double lo, double hi, double binsize) const {
    double s = 0;
    for (auto& [d, v] : pairs)
      if (d >= lo - 0.5 * binsize && d < hi - 0.5 * binsize) s += v;
    return s;
  }
  double total() const {
    double s = 0;
    for (auto& p : pairs) s += p.second;
    return s;
  }
};

inline std::vector<PixelHist> read_histogram(const std::string& path) {
  std::ifstream f(path);
  std::vector<PixelHist> out;
  std::string tok;
  while (f >> tok) {
    if (tok == "#") {
      out.emplace_back();
      f >> out.back().x >> out.back().y;
      continue;
    }
    REQUIRE(!out.empty());
    double d = std::stod(tok), v = 0;
    f >> v;
    out.back().pairs.push_back({d, v});
  }
  return out;
}

struct V3 {
  double x, y, z;
};
inline V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(double s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(V3 a, V3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double len(V3 a) { return std::sqrt(dot(a, a)); }
inline V3 unit(V3 a) { return (1.0 / len(a)) * a; }

}  // namespace tof_test
