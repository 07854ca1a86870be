// numpy .npy (format version 1.0): a little-endian float32 array of shape
// (yres, xres, dims...), C order. The header goes first, then every pixel as
// the render hands it, so the file streams.
#include "film/atomic_file.h"
#include "film/film_writer.h"

#include <stdexcept>

namespace tof {
namespace {

class NpyWriter final : public RasterWriter {
 public:
  NpyWriter(const std::string& path, const FilmLayout& layout)
      : RasterWriter(layout), out_(path), row_(layout.per_pixel()) {
    std::string shape = "(" + std::to_string(layout.yres) + ", " + std::to_string(layout.xres);
    for (auto d : layout.dims) shape += ", " + std::to_string(d);
    shape += ")";
    std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': " + shape + ", }";
    // magic (6) + version (2) + length (2) + dict, padded with spaces to a
    // multiple of 64 and ended by '\n'.
    std::size_t total = 10 + dict.size() + 1;
    dict.append((64 - total % 64) % 64, ' ');
    dict += '\n';
    std::string head = "\x93NUMPY";
    head += char(1);
    head += char(0);
    head += char(dict.size() & 0xff);
    head += char((dict.size() >> 8) & 0xff);
    write(head.data(), head.size());
    write(dict.data(), dict.size());
  }

 private:
  void write(const void* p, std::size_t n) {
    if (std::fwrite(p, 1, n, out_.file()) != n) throw std::runtime_error("cannot write " + out_.path() + ": write failed");
  }
  void put(const double* v) override {
    for (std::size_t i = 0; i < row_.size(); ++i) row_[i] = static_cast<float>(v[i]);  // x86: little-endian
    write(row_.data(), row_.size() * 4);
  }
  void finish() override { out_.commit(); }

  AtomicFile out_;
  std::vector<float> row_;
};

}  // namespace

std::size_t npy_writer_bytes(const FilmLayout& layout) {
  return RasterWriter::held_bytes(layout) + layout.per_pixel() * sizeof(float);  // a pixel as floats
}

std::unique_ptr<FilmWriter> make_npy_writer(const std::string& path, const FilmLayout& layout) {
  return std::make_unique<NpyWriter>(path, layout);
}

}  // namespace tof
