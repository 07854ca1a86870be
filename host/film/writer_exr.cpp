// OpenEXR: one float channel per value of a pixel, named by the layout
// (histograms: t0000, t0001, ... one per bin; groundtruth: d, L, distance,
// depth), the render's attributes in the header. Streams row by row.
#include "film/exr_writer.h"
#include "film/film_writer.h"

namespace tof {
namespace {

class ExrWriter final : public RasterWriter {
 public:
  ExrWriter(const std::string& path, const FilmLayout& layout, const FilmMeta& meta)
      : RasterWriter(layout), per_(layout.per_pixel()), row_(std::size_t(layout.xres) * per_) {
    ExrAttributes a;
    a.text = {{"film", meta.film}, {"units", meta.units}, {"scene_file", meta.scene_file},
              {"toftracer_version", meta.version}};
    if (meta.binsize_m > 0) a.numbers.push_back({"binsize", {meta.binsize_m}});
    if (meta.range_m > 0) a.numbers.push_back({"range", {meta.range_m}});
    a.numbers.insert(a.numbers.end(), {{"lambda_range", {meta.lambda_min_nm, meta.lambda_max_nm}},
                 {"spp", {double(meta.spp)}},
                 {"seed", {double(meta.seed)}}});
    if (!meta.frequencies_hz.empty()) a.numbers.push_back({"frequencies", meta.frequencies_hz});
    if (!meta.phases_rad.empty()) a.numbers.push_back({"phases", meta.phases_rad});
    if (!meta.gate_start_m.empty()) a.numbers.push_back({"gate_start", meta.gate_start_m});
    if (!meta.gate_width_m.empty()) a.numbers.push_back({"gate_width", meta.gate_width_m});
    exr_ = std::make_unique<ExrStream>(path, layout.xres, layout.yres, layout.channels, a);
  }

 private:
  void put(const double* v) override {
    for (std::size_t i = 0; i < per_; ++i) row_[x_ * per_ + i] = static_cast<float>(v[i]);
    if (++x_ < std::size_t(layout_.xres)) return;
    exr_->write_row(row_.data());
    x_ = 0;
  }
  void finish() override { exr_->commit(); }

  std::size_t per_;
  std::vector<float> row_;
  std::size_t x_ = 0;
  std::unique_ptr<ExrStream> exr_;
};

}  // namespace

std::size_t exr_writer_bytes(const FilmLayout& layout) {
  // The row of floats, and OpenEXR's: ZIP compresses blocks of 16 scanlines,
  // each block held uncompressed and compressed (measured: a 64 x 16 x 10^4
  // film peaked 69 MiB over the tiles and the base, 28 rows); the header's
  // channel list (a map node and a name per channel).
  const std::size_t row = std::size_t(layout.xres) * layout.per_pixel() * sizeof(float);
  return RasterWriter::held_bytes(layout) + row + 2 * 16 * row + layout.per_pixel() * 128;
}

std::unique_ptr<FilmWriter> make_exr_writer(const std::string& path, const FilmLayout& layout, const FilmMeta& meta) {
  return std::make_unique<ExrWriter>(path, layout, meta);
}

}  // namespace tof
