// A film's output file behind one small interface, one format per file:
// writer_text.cpp (the original tool's text), writer_npy.cpp (numpy .npy),
// writer_hdf5.cpp (HDF5), writer_exr.cpp (OpenEXR), writer_png.cpp (8-bit
// sRGB PNG). A film hands its pixels in increasing raster order, as the
// render finishes them; pixels it never hands are 0 in the array formats
// (absent from the text of the histogram and groundtruth films). Every writer
// streams: nothing but one row is held, so out-of-core films stay bounded.
// Files are atomic (atomic_file.h): commit() renames the finished file into
// place; a writer destroyed without commit() leaves nothing behind.
#pragma once

#include "film/output_format.h"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tof {

struct NlosCapture;  // flatten/flat_scene.h

// What self-describing formats (HDF5 attributes, EXR header attributes)
// record about the render.
struct FilmMeta {
  std::string film;            // film type ("histogram", "signal", ...)
  std::string units;           // what the values are, in words
  std::string scene_file;
  std::string version;         // toftracer version
  double binsize_m = 0.0, range_m = 0.0;
  double lambda_min_nm = 0.0, lambda_max_nm = 0.0;
  std::uint32_t spp = 0, seed = 0;
  std::vector<double> frequencies_hz, phases_rad;
  std::vector<double> gate_start_m, gate_width_m;  // gated film
  // Camera "nlos": its HDF5 output is y-tal's capture format instead (writer_hdf5.cpp)
  const NlosCapture* nlos = nullptr;
};

// The array a film writes: yres x xres pixels of `dims` values each (C order).
struct FilmLayout {
  int xres = 0, yres = 0;
  std::vector<std::size_t> dims;      // per pixel: {nbins}, {nfreq, nphase}, {2}, ...
  std::vector<std::string> channels;  // a name per value (EXR channels, HDF5 attribute)
  std::string dataset;                // HDF5 dataset name ("histogram", "signal", ...)
  std::size_t per_pixel() const {
    std::size_t n = 1;
    for (auto d : dims) n *= d;
    return n;
  }
};

class FilmWriter {
 public:
  virtual ~FilmWriter() = default;
  // The values (layout.per_pixel() of them) of raster pixel `id`; ids increase.
  virtual void pixel(std::size_t id, const double* values) = 0;
  // Completes the file (pixels not given are 0) and renames it into place.
  virtual void commit() = 0;
};

// Base of the array formats: the pixels between those handed are 0.
class RasterWriter : public FilmWriter {
 public:
  // Keeps the layout but its channel names (a name per bin: read only by
  // the writers' constructors).
  explicit RasterWriter(const FilmLayout& layout);
  void pixel(std::size_t id, const double* values) final;
  void commit() final;
  // What the base holds: a pixel of zeros.
  static std::size_t held_bytes(const FilmLayout& layout) { return layout.per_pixel() * sizeof(double); }

 protected:
  virtual void put(const double* values) = 0;  // the next pixel in raster order
  virtual void finish() = 0;                   // every pixel is put: complete and rename
  FilmLayout layout_;

 private:
  std::vector<double> zeros_;
  std::size_t next_ = 0, total_;
};

// The text formats of the original tool, one per film.
enum class TextStyle {
  Histogram,    // "# x y d1 L1 d2 L2 ...": bins >= minimum_l, d = i * binsize
  Signal,       // one line per pixel of the film, every pixel, the values
  GroundTruth,  // "# x y d L": values[0], values[1]
};
std::unique_ptr<FilmWriter> make_text_writer(const std::string& path, const FilmLayout& layout, TextStyle style,
                                             double binsize_m, double minimum_l);
std::unique_ptr<FilmWriter> make_npy_writer(const std::string& path, const FilmLayout& layout);
std::unique_ptr<FilmWriter> make_hdf5_writer(const std::string& path, const FilmLayout& layout, const FilmMeta& meta);
std::unique_ptr<FilmWriter> make_exr_writer(const std::string& path, const FilmLayout& layout, const FilmMeta& meta);
// Channels "R", "G", "B" (else the first channel, grey), each clamp(v * scale,
// 0, 1) through the sRGB curve, 8 bits.
std::unique_ptr<FilmWriter> make_png_writer(const std::string& path, const FilmLayout& layout, double scale = 1.0);
// One grey PNG per value of a pixel (the gated film's gates): "a/b.png" writes
// a/b.<channel>.png for each channel of the layout.
std::unique_ptr<FilmWriter> make_png_series_writer(const std::string& path, const FilmLayout& layout,
                                                   double scale = 1.0);
// The file name of one channel of a PNG series.
std::string png_series_path(const std::string& path, const std::string& channel);

// The writer for `format` (text needs its style: make_text_writer).
std::unique_ptr<FilmWriter> make_film_writer(OutputFormat format, const std::string& path, const FilmLayout& layout,
                                             const FilmMeta& meta);

// The bytes a writer holds that grow with the film's shape: its rows, a
// pixel's conversions, its tables, the libraries' buffers of rows and
// chunks. --memory-budget charges them (docs/memory.md); buffers of a fixed
// size (the text's 1 MiB blocks) belong to the fixed base. Each writer's own
// figure is defined next to it (writer_*.cpp); film_writer_bytes picks the
// one of `format` (text: of `style`).
std::size_t text_writer_bytes(const FilmLayout& layout, TextStyle style);
std::size_t npy_writer_bytes(const FilmLayout& layout);
std::size_t hdf5_writer_bytes(const FilmLayout& layout);
std::size_t exr_writer_bytes(const FilmLayout& layout);
std::size_t png_writer_bytes(const FilmLayout& layout);
std::size_t png_series_writer_bytes(const FilmLayout& layout);
std::size_t film_writer_bytes(OutputFormat format, const FilmLayout& layout, TextStyle style);

// The sRGB transfer curve, linear [0, 1] -> encoded [0, 1] (PNG, exrtotiff).
double srgb_encode(double v);

}  // namespace tof
