// Film "signal": per pixel and (frequency, phase), frequency-major, the sum
// of L cos(2 pi f d / c + phase) over the records (signal_accumulate), / spp.
#include "film/film_kinds.h"

#include <fmt/format.h>

namespace tof {

namespace {

class SignalFilm final : public ArrayFilm {
 public:
  using ArrayFilm::ArrayFilm;
  std::size_t values() const override { return film_.frequencies_hz.size() * film_.phases_rad.size(); }
  const char* smaller_hint() const override { return " (fewer frequencies x phases)"; }

  void bind(cl::Context& ctx, cl::Program& prog, const ReduceInputs& in, FilmReduce& r) const override {
    r.tables.push_back(upload_acc(ctx, film_.frequencies_hz));
    r.tables.push_back(upload_acc(ctx, film_.phases_rad));
    r.kernel = prog.kernel("signal_accumulate");
    cl::set_args(r.kernel, "signal_accumulate", in.params, in.rec_len, in.rec_val, r.tables[0], r.tables[1],
                 static_cast<cl_uint>(film_.frequencies_hz.size()), static_cast<cl_uint>(film_.phases_rad.size()),
                 r.acc, r.err);
  }

 protected:
  void describe(FilmLayout& layout, FilmMeta& meta, TextStyle& style) const override {
    layout.dims = {film_.frequencies_hz.size(), film_.phases_rad.size()};
    layout.dataset = meta.film = "signal";
    for (std::size_t f = 0; f < film_.frequencies_hz.size(); ++f)
      for (std::size_t p = 0; p < film_.phases_rad.size(); ++p) layout.channels.push_back(fmt::format("corr.{}.{}", f, p));
    meta.units = "sum of L cos(2 pi f d / c + phase), L in W sr^-1 m^-2";
    meta.frequencies_hz = film_.frequencies_hz;
    meta.phases_rad = film_.phases_rad;
    style = TextStyle::Signal;
  }
};

}  // namespace

std::unique_ptr<Film> make_signal_film(const FlatScene& scene) { return std::make_unique<SignalFilm>(scene); }

}  // namespace tof
