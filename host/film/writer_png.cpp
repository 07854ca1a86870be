// PNG (libpng): 8-bit sRGB. Each of R, G, B (or, without them, the first
// channel as grey) is clamp(v, 0, 1) with NaN -> 0, encoded with the sRGB
// curve and rounded to 0..255: linear values of 1 are white (the image film's
// `scale` is the exposure). Streams row by row.
#include "film/atomic_file.h"
#include "film/film_writer.h"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <csetjmp>
#include <stdexcept>

namespace tof {
namespace {

class PngWriter final : public RasterWriter {
 public:
  PngWriter(const std::string& path, const FilmLayout& layout, double scale)
      : RasterWriter(layout), out_(path), scale_(scale) {
    auto find = [&](const char* n) -> int {
      auto it = std::find(layout.channels.begin(), layout.channels.end(), n);
      return it == layout.channels.end() ? -1 : int(it - layout.channels.begin());
    };
    int r = find("R"), g = find("G"), b = find("B");
    if (r >= 0 && g >= 0 && b >= 0) src_ = {r, g, b};
    else src_ = {0};
    per_ = layout.per_pixel();
    row_.resize(std::size_t(layout.xres) * src_.size());
    png_ = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    info_ = png_ ? png_create_info_struct(png_) : nullptr;
    if (!info_) fail("libpng initialisation");
    if (setjmp(png_jmpbuf(png_))) fail("libpng error");
    png_init_io(png_, out_.file());
    png_set_IHDR(png_, info_, png_uint_32(layout.xres), png_uint_32(layout.yres), 8,
                 src_.size() == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_sRGB(png_, info_, PNG_sRGB_INTENT_PERCEPTUAL);
    png_write_info(png_, info_);
  }
  ~PngWriter() override { png_destroy_write_struct(&png_, &info_); }

 private:
  [[noreturn]] void fail(const char* why) { throw std::runtime_error("cannot write " + out_.path() + ": " + why); }
  void put(const double* v) override {
    for (std::size_t c = 0; c < src_.size(); ++c) {
      double e = srgb_encode(v[src_[c]] * scale_);
      row_[x_ * src_.size() + c] = static_cast<png_byte>(std::lround(e * 255.0));
    }
    if (++x_ < std::size_t(layout_.xres)) return;
    if (setjmp(png_jmpbuf(png_))) fail("libpng error");
    png_write_row(png_, row_.data());
    x_ = 0;
  }
  void finish() override {
    if (setjmp(png_jmpbuf(png_))) fail("libpng error");
    png_write_end(png_, nullptr);
    out_.commit();
  }

  AtomicFile out_;
  double scale_;
  std::vector<int> src_;
  std::size_t per_ = 0, x_ = 0;
  std::vector<png_byte> row_;
  png_structp png_ = nullptr;
  png_infop info_ = nullptr;
};

// One PngWriter per channel, each handed its value of every pixel.
class PngSeries final : public FilmWriter {
 public:
  PngSeries(const std::string& path, const FilmLayout& layout, double scale) {
    FilmLayout one = layout;
    one.dims = {1};
    for (const auto& c : layout.channels) {
      one.channels = {c};
      parts_.push_back(std::make_unique<PngWriter>(png_series_path(path, c), one, scale));
    }
  }
  void pixel(std::size_t id, const double* values) override {
    for (std::size_t i = 0; i < parts_.size(); ++i) parts_[i]->pixel(id, values + i);
  }
  void commit() override {
    for (auto& p : parts_) p->commit();
  }

 private:
  std::vector<std::unique_ptr<PngWriter>> parts_;
};

}  // namespace

std::string png_series_path(const std::string& path, const std::string& channel) {
  const auto dot = path.find_last_of('.');
  return path.substr(0, dot) + "." + channel + path.substr(dot);
}

std::size_t png_writer_bytes(const FilmLayout& layout) {
  return RasterWriter::held_bytes(layout) + std::size_t(layout.xres) * 3;  // a row of at most 3 bytes a pixel
}

std::size_t png_series_writer_bytes(const FilmLayout& layout) {
  // A PNG per channel, each with libpng's and zlib's state (about 300 KiB:
  // deflate's window and hash tables) besides its row.
  FilmLayout one;
  one.xres = layout.xres;
  one.dims = {1};
  return layout.per_pixel() * (png_writer_bytes(one) + (std::size_t(300) << 10));
}

std::unique_ptr<FilmWriter> make_png_writer(const std::string& path, const FilmLayout& layout, double scale) {
  return std::make_unique<PngWriter>(path, layout, scale);
}

std::unique_ptr<FilmWriter> make_png_series_writer(const std::string& path, const FilmLayout& layout, double scale) {
  return std::make_unique<PngSeries>(path, layout, scale);
}

}  // namespace tof
