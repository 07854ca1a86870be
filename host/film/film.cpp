#include "film/film.h"

#include "film/film_kinds.h"

#include <stdexcept>

namespace tof {

const char* film_kind_name(FilmKind kind) {
  switch (kind) {
    case FilmKind::Image: return "image";
    case FilmKind::Histogram: return "histogram";
    case FilmKind::Signal: return "signal";
    case FilmKind::GroundTruth: return "groundtruth";
    case FilmKind::CwTof: return "cwtof";
    case FilmKind::Gated: return "gated";
  }
  return "?";
}

std::unique_ptr<Film> make_film(const FlatScene& scene) {
  switch (scene.film.kind) {
    case FilmKind::Histogram:
      return scene.film.binsize_m > 0.0 ? make_histogram_film(scene) : make_raw_film(scene);
    case FilmKind::Signal: return make_signal_film(scene);
    case FilmKind::GroundTruth: return make_groundtruth_film(scene);
    case FilmKind::CwTof: return make_cwtof_film(scene);
    case FilmKind::Gated: return make_gated_film(scene);
    case FilmKind::Image: return make_image_film(scene);
  }
  throw std::logic_error("make_film: unknown film kind");
}

cl::Buffer Film::upload_acc(cl::Context& ctx, const std::vector<double>& v) {
  if (ctx.device().has_fp64) return ctx.upload(v);
  return ctx.upload(std::vector<float>(v.begin(), v.end()));
}

void FilmReduce::clear(cl::Context& ctx, bool accumulators) const {
  if (accumulators && acc.get()) ctx.fill_zero(acc);
  if (accumulators && outside.get()) ctx.fill_zero(outside);
  if (err.get()) ctx.fill_zero(err);
}

FilmReduce setup_reduce(cl::Context& ctx, cl::Program& prog, const Film& film, std::size_t acc_pixels,
                        const ReduceInputs& in) {
  FilmReduce r;
  const std::size_t ab = 2 * sizeof(std::uint64_t);  // an exact accumulator
  r.values = film.values();
  if (film.raw()) return r;
  // Cleared before every tile (FilmReduce::clear), so not zero-filled here.
  r.err = ctx.alloc_uninitialized(sizeof(cl_uint));
  r.acc = ctx.alloc_uninitialized(acc_pixels * r.values * ab);
  if (film.binned()) r.outside = ctx.alloc_uninitialized(acc_pixels * ab);
  film.bind(ctx, prog, in, r);
  return r;
}

void read_tile(cl::Context& ctx, const FilmReduce& red, std::size_t tile_pixels, bool binned, TileAcc& t) {
  if (!red.kernel) {
    t = {};
    return;
  }
  const std::uint32_t flags = ctx.download<cl_uint>(red.err, 1)[0];
  if (flags)
    throw std::runtime_error("the film's accumulators cannot hold this render: " + fx::error_text(flags));
  // The tile's own pixels: a short last tile leaves the rest of the buffer.
  // Word pairs read straight into Ints (fixed_point.h: the same bytes). A
  // spent tile's vectors have the size already: resize neither allocates nor
  // zeroes them (zeroing and first-touch page faults of fresh vectors were
  // about 4 ms a tile of the corner frame, on the device's thread).
  t.acc.resize(tile_pixels * red.values);
  ctx.read(red.acc, t.acc.data(), t.acc.size() * sizeof(fx::Int));
  if (binned) {
    t.outside.resize(tile_pixels);
    ctx.read(red.outside, t.outside.data(), t.outside.size() * sizeof(fx::Int));
  } else {
    t.outside.clear();
  }
}

void ArrayFilm::open(FilmMeta meta) {
  FilmLayout layout;
  layout.xres = film_.xres;
  layout.yres = film_.yres;
  TextStyle style = TextStyle::Histogram;
  describe(layout, meta, style);
  values_.assign(layout.per_pixel(), 0.0);
  writer_ = make_writer(layout, meta, style);
}

std::size_t ArrayFilm::output_bytes() const {
  FilmLayout layout;
  layout.xres = film_.xres;
  layout.yres = film_.yres;
  FilmMeta meta;
  TextStyle style = TextStyle::Histogram;
  describe(layout, meta, style);
  return layout.per_pixel() * sizeof(double) + writer_bytes(layout, style);  // values_ and the writer's
}

std::size_t ArrayFilm::writer_bytes(const FilmLayout& layout, TextStyle style) const {
  return film_writer_bytes(film_.format, layout, style);
}

std::unique_ptr<FilmWriter> ArrayFilm::make_writer(const FilmLayout& layout, const FilmMeta& meta, TextStyle style) const {
  if (film_.format == OutputFormat::Text)
    return make_text_writer(film_.filename, layout, style, film_.binsize_m, film_.minimum_l);
  return make_film_writer(film_.format, film_.filename, layout, meta);
}

void ArrayFilm::pixel(std::size_t, const fx::Int* acc, const fx::Int*, double inv_spp, double* out, FilmEnergy&) {
  for (std::size_t k = 0; k < values(); ++k) out[k] = fx::to_double(acc[k]) * inv_spp;
}

void ArrayFilm::write(const FilmTile& tile, double inv_spp, FilmEnergy& e) {
  const std::size_t nv = values();
  for (std::size_t p = 0; p < tile.ids.size(); ++p) {
    pixel(tile.ids[p], &tile.acc[p * nv], binned() ? &tile.outside[p] : nullptr, inv_spp, values_.data(), e);
    writer_->pixel(tile.ids[p], values_.data());
  }
}

}  // namespace tof
