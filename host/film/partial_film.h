// Split renders and their exact merge (docs/split-merge.md).
// `--samples A:B` renders samples [A, B) of every pixel and `--pixels A:B`
// the pixels with raster ids (y * xres + x) in [A, B); either writes a
// partial film instead of the film's output: the exact accumulators
// (film/fixed_point.h) of its pixels, or a raw histogram's records, with a
// header that says what was rendered. `toftracer merge -o OUT PART...`
// checks that the parts come from one render (the same fingerprint: scene,
// film, integrator, seed, spp) and cover [0, spp) x every pixel exactly once,
// adds them in integers and writes OUT as the single render would have:
// byte-identical, in the format OUT's extension selects.
//
// File layout (little-endian, version kPartialVersion):
//   "TOFPART\0"  u32 version  u8[32] fingerprint (SHA-256)  u64 header bytes
//   header:  the render (PartialInfo) and the film's output settings
//   pixels:  per stored pixel, in raster order: u32 raster id, then
//            values x (u64 low, u64 high) [+ the energy past the range], or
//            (raw histogram) u32 count, count x (f32 length, f32 value)
//   "TOFEND\0\0" u64 stored pixels
//   u8[32] SHA-256 of every byte before it (verify_partial_checksum)
#pragma once

#include "film/fixed_point.h"
#include "flatten/flat_scene.h"

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace tof {

class AtomicFile;
struct RenderOptions;
namespace detail {
class Sha256;
}
namespace cl {
struct DeviceInfo;
}

// 2: the kernel (lanes or paths), the film's Camera "nlos" fields and the trailing checksum.
constexpr std::uint32_t kPartialVersion = 2;

// A half-open range [begin, end) of samples or raster pixel ids.
struct IndexRange {
  std::uint64_t begin = 0, end = 0;
  bool empty() const { return end <= begin; }
  bool contains(std::uint64_t i) const { return i >= begin && i < end; }
};
// "A:B" -> [A, B); throws std::invalid_argument (the message names `what`)
// unless 0 <= A < B <= limit.
IndexRange parse_index_range(const std::string& text, const char* what, std::uint64_t limit);

using Fingerprint = std::array<std::uint8_t, 32>;
std::string fingerprint_hex(const Fingerprint& f);

// What a partial film holds, as its header says.
struct PartialInfo {
  Fingerprint fingerprint{};
  std::string version;      // the toftracer that rendered it
  std::string device;       // the OpenCL device (information only)
  std::string kernel;       // "lanes" (trace_lanes) or "paths" (trace_paths, the wavefront, tofbipath)
  FilmKind kind = FilmKind::Image;
  bool binned = false, raw = false;  // histogram with bins / raw records
  int xres = 0, yres = 0;
  std::uint32_t spp = 0, seed = 0;
  IndexRange samples, pixels;        // samples [A, B) of the pixels with raster ids [A, B)
  std::uint64_t values = 0;          // accumulators per pixel (the energy past the range aside)
  std::uint64_t stored = 0;          // pixels in the file
  bool outside_lower_bound = false;  // paths ended at the range (RenderStats::outside_is_lower_bound)
  // The output's settings (the film, its band range, the sampled pixels).
  FilmSettings film;
  double lambda_min_nm = 0.0, lambda_max_nm = 0.0;
  PixelList sampled;
};

// The fingerprint of a render: SHA-256 of the flattened scene's buffers, the
// per-render constants (camera, sampler, integrator, seed, spp, ...), the
// kernel build options, the film's settings, the toftracer version, the
// accumulation precision (fp64 or not) and the kernel that made the records
// (`kernel`: PartialInfo::kernel). Parts with equal fingerprints sum to the
// single render.
Fingerprint render_fingerprint(const FlatScene& scene, const RenderOptions& opts, bool fp64, const std::string& kernel);

// Writes a partial film: the header at construction, then pixels in raster
// order, then commit() (atomic: nothing is left behind without it).
class PartialWriter {
 public:
  PartialWriter(const std::string& path, const PartialInfo& info, const FlatScene& scene);
  ~PartialWriter();
  void pixel(std::uint32_t id, const fx::Int* values, const fx::Int* outside);
  void raw_pixel(std::uint32_t id, const std::vector<std::pair<float, float>>& records);
  void commit();

 private:
  void put(const void* p, std::size_t n);
  std::unique_ptr<AtomicFile> out_;
  std::unique_ptr<detail::Sha256> hash_;  // of every byte written
  PartialInfo info_;
  std::uint64_t stored_ = 0;
};

// Reads a partial film's header; throws std::invalid_argument ("PATH: ...")
// for a file that is not one, a truncated one or another format version.
PartialInfo read_partial_info(const std::string& path);
// Reads the whole part and compares its data with the checksum it ends
// with; throws std::invalid_argument ("PATH: ... damaged ...") on a mismatch.
void verify_partial_checksum(const std::string& path);

// toftracer merge: checks the parts (same render, exact cover of samples x
// pixels) and writes `out`. Throws std::invalid_argument for bad parts
// (main: exit 2), std::runtime_error for I/O failures (exit 1).
struct MergeStats {
  std::size_t parts = 0, pixels = 0;
  double energy_total = 0.0, energy_outside = 0.0;  // as RenderStats: the warning about the range
  bool outside_is_lower_bound = false;
  double range_m = 0.0;
};
MergeStats merge_partials(const std::string& out, const std::vector<std::string>& parts);

}  // namespace tof
