// Film "cwtof": the CW-ToF camera (film/cwtof.h) from per pixel [I,
// C(f, p)..., sum first_len, hits] (cwtof_accumulate).
#include "film/film_kinds.h"

#include "film/cwtof.h"

namespace tof {

namespace {

class CwTofFilm final : public ArrayFilm {
 public:
  explicit CwTofFilm(const FlatScene& scene) : ArrayFilm(scene), camera_(film_) {}
  std::size_t values() const override { return 3 + film_.frequencies_hz.size() * film_.phases_rad.size(); }

  void bind(cl::Context& ctx, cl::Program& prog, const ReduceInputs& in, FilmReduce& r) const override {
    std::vector<double> wave = film_.waveform_table;
    const cl_uint nwave = static_cast<cl_uint>(wave.size());
    if (wave.empty()) wave.push_back(0.0);  // no zero-size buffers
    r.tables.push_back(upload_acc(ctx, film_.frequencies_hz));
    r.tables.push_back(upload_acc(ctx, film_.phases_rad));
    r.tables.push_back(upload_acc(ctx, wave));
    r.kernel = prog.kernel("cwtof_accumulate");
    cl::set_args(r.kernel, "cwtof_accumulate", in.params, in.rec_len, in.rec_val, in.first_len, r.tables[0],
                 r.tables[1], static_cast<cl_uint>(film_.frequencies_hz.size()),
                 static_cast<cl_uint>(film_.phases_rad.size()), r.tables[2], nwave, r.acc, r.err);
  }

 protected:
  void describe(FilmLayout& layout, FilmMeta& meta, TextStyle&) const override {
    layout.channels = camera_.channels();
    layout.dims = {layout.channels.size()};
    layout.dataset = meta.film = "cwtof";
    meta.units = "depth, error: m; phase: rad; intensity, amplitude, corr: W sr^-1 m^-2 (README \"Film cwtof\")";
    meta.frequencies_hz = film_.frequencies_hz;
    meta.phases_rad = film_.phases_rad;
    meta.range_m = film_.unwrap_range_m;
  }
  void pixel(std::size_t id, const fx::Int* acc, const fx::Int*, double inv_spp, double* out, FilmEnergy& e) override {
    sums_.resize(values());
    for (std::size_t k = 0; k < sums_.size(); ++k) sums_[k] = fx::to_double(acc[k]);
    camera_.pixel(id, sums_.data(), inv_spp, out);
    e.total += out[1];
  }

 private:
  CwTofCamera camera_;
  std::vector<double> sums_;
};

}  // namespace

std::unique_ptr<Film> make_cwtof_film(const FlatScene& scene) { return std::make_unique<CwTofFilm>(scene); }

}  // namespace tof
