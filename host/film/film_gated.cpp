// Film "gated": per pixel and gate g, the radiance of the records with
// gate_start[g] <= length < gate_start[g] + gate_width[g] (gated_accumulate).
#include "film/film_kinds.h"

#include <fmt/format.h>

namespace tof {

namespace {

class GatedFilm final : public ArrayFilm {
 public:
  using ArrayFilm::ArrayFilm;
  std::size_t values() const override { return film_.gate_start_m.size(); }

  void bind(cl::Context& ctx, cl::Program& prog, const ReduceInputs& in, FilmReduce& r) const override {
    const std::size_t ng = film_.gate_start_m.size();
    std::vector<double> hi(ng);
    for (std::size_t g = 0; g < ng; ++g) hi[g] = film_.gate_start_m[g] + film_.gate_width_m[g];
    r.tables.push_back(upload_acc(ctx, film_.gate_start_m));
    r.tables.push_back(upload_acc(ctx, hi));
    r.kernel = prog.kernel("gated_accumulate");
    cl::set_args(r.kernel, "gated_accumulate", in.params, in.rec_len, in.rec_val, r.tables[0], r.tables[1],
                 static_cast<cl_uint>(ng), r.acc, r.err);
  }

 protected:
  void describe(FilmLayout& layout, FilmMeta& meta, TextStyle&) const override {
    const std::size_t ng = film_.gate_start_m.size();
    layout.dims = {ng};
    layout.dataset = meta.film = "gated";
    for (std::size_t g = 0; g < ng; ++g) layout.channels.push_back(fmt::format("gate.{:04}", g));
    meta.units = "radiance W sr^-1 m^-2 of the paths with length in [gate_start, gate_start + gate_width) m";
    meta.gate_start_m = film_.gate_start_m;
    meta.gate_width_m = film_.gate_width_m;
  }
  std::unique_ptr<FilmWriter> make_writer(const FilmLayout& layout, const FilmMeta& meta, TextStyle style) const override {
    if (film_.format == OutputFormat::Png) return make_png_series_writer(film_.filename, layout, film_.image_scale);
    return ArrayFilm::make_writer(layout, meta, style);
  }
  std::size_t writer_bytes(const FilmLayout& layout, TextStyle style) const override {
    if (film_.format == OutputFormat::Png) return png_series_writer_bytes(layout);
    return ArrayFilm::writer_bytes(layout, style);
  }
};

}  // namespace

std::unique_ptr<Film> make_gated_film(const FlatScene& scene) { return std::make_unique<GatedFilm>(scene); }

}  // namespace tof
