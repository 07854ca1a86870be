// The parts every film writer shares (film_writer.h).
#include "film/film_writer.h"

#include <cmath>
#include <stdexcept>

namespace tof {

RasterWriter::RasterWriter(const FilmLayout& layout)
    : layout_(layout), zeros_(layout.per_pixel(), 0.0), total_(std::size_t(layout.xres) * std::size_t(layout.yres)) {
  layout_.channels = {};
}

void RasterWriter::pixel(std::size_t id, const double* values) {
  if (id < next_ || id >= total_) throw std::logic_error("film writer: pixels out of raster order");
  for (; next_ < id; ++next_) put(zeros_.data());
  put(values);
  ++next_;
}

void RasterWriter::commit() {
  for (; next_ < total_; ++next_) put(zeros_.data());
  finish();
}

std::unique_ptr<FilmWriter> make_film_writer(OutputFormat format, const std::string& path, const FilmLayout& layout,
                                             const FilmMeta& meta) {
  switch (format) {
    case OutputFormat::Npy: return make_npy_writer(path, layout);
    case OutputFormat::Hdf5: return make_hdf5_writer(path, layout, meta);
    case OutputFormat::Exr: return make_exr_writer(path, layout, meta);
    case OutputFormat::Png: return make_png_writer(path, layout);
    case OutputFormat::Text: break;
  }
  throw std::logic_error("make_film_writer: text needs make_text_writer");
}

std::size_t film_writer_bytes(OutputFormat format, const FilmLayout& layout, TextStyle style) {
  switch (format) {
    case OutputFormat::Text: return text_writer_bytes(layout, style);
    case OutputFormat::Npy: return npy_writer_bytes(layout);
    case OutputFormat::Hdf5: return hdf5_writer_bytes(layout);
    case OutputFormat::Exr: return exr_writer_bytes(layout);
    case OutputFormat::Png: return png_writer_bytes(layout);
  }
  return 0;
}

double srgb_encode(double v) {
  if (!(v > 0.0)) return 0.0;
  if (v >= 1.0) return 1.0;
  return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
}

}  // namespace tof
