// OpenEXR output (and input, for image textures and tests) of float images
// with arbitrary channel names ("R", "G", "B", "L", "Y", per-band names...).
// Writing is atomic (see atomic_file.h).
#pragma once

#include <string>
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

// Reads every channel of an EXR file as 32-bit floats (half and uint channels
// are converted), data window mapped to (0,0). Throws std::runtime_error
// ("cannot read <path>: <reason>").
ExrImage read_exr(const std::string& path);

}  // namespace tof
