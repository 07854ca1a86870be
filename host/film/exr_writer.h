// OpenEXR output (and input, for image textures and tests) of float images
// with arbitrary channel names ("R", "G", "B", "L", "Y", per-band names...).
// Writing is atomic (see atomic_file.h).
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace tof {

// One channel of a width x height image: row-major, y down, (0,0) = top left.
struct ExrChannel {
  std::string name;
  std::vector<float> data;  // width * height values
};

struct ExrImage {
  int width = 0, height = 0;
  std::vector<ExrChannel> channels;  // in the file's order (sorted by name)
};

// Writes 32-bit float channels with ZIP compression to `path`, atomically: a
// temporary file in the same folder, renamed over `path` when complete. On
// any failure (bad arguments, unwritable folder, I/O error) nothing is left
// behind and std::runtime_error("cannot write <path>: <reason>") is thrown.
void write_exr(const std::string& path, int width, int height,
               const std::vector<ExrChannel>& channels);

// Header attributes: text, and numbers (one: a double; more: a float vector).
struct ExrAttributes {
  std::vector<std::pair<std::string, std::string>> text;
  std::vector<std::pair<std::string, std::vector<double>>> numbers;
};

// Streams a float EXR (ZIP) scanline by scanline, top row first, into an
// atomic file (write_exr's rules); nothing but a row is held by the caller.
class ExrStream {
 public:
  // Throws "cannot write <path>: <reason>" (bad size, duplicate channel).
  ExrStream(const std::string& path, int width, int height, const std::vector<std::string>& channels,
            const ExrAttributes& attrs = {});
  ~ExrStream();
  ExrStream(const ExrStream&) = delete;
  ExrStream& operator=(const ExrStream&) = delete;
  // The next row: width pixels of channels.size() values, in `channels` order.
  void write_row(const float* interleaved);
  // After `height` rows: completes the file and renames it into place.
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Reads every channel of an EXR file as 32-bit floats (half and uint channels
// are converted), data window mapped to (0,0). Throws std::runtime_error
// ("cannot read <path>: <reason>").
ExrImage read_exr(const std::string& path);

}  // namespace tof
