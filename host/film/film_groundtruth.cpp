// Film "groundtruth": per pixel, over the samples that hit, the mean
// first-hit length d (camera -> first hit -> light), the radiance L, and the
// mean distance and depth of the first hit (groundtruth_accumulate:
// [sum_len, hits, sum_L, sum_distance, sum_depth]).
#include "film/film_kinds.h"

namespace tof {

namespace {

class GroundTruthFilm final : public ArrayFilm {
 public:
  using ArrayFilm::ArrayFilm;
  std::size_t values() const override { return 5; }

  void bind(cl::Context&, cl::Program& prog, const ReduceInputs& in, FilmReduce& r) const override {
    r.kernel = prog.kernel("groundtruth_accumulate");
    cl::set_args(r.kernel, "groundtruth_accumulate", in.params, in.rec_val, in.first_len, in.first_hit, r.acc, r.err);
  }

 protected:
  void describe(FilmLayout& layout, FilmMeta& meta, TextStyle& style) const override {
    // The text format writes d and L only.
    layout.dims = {4};
    layout.dataset = meta.film = "groundtruth";
    layout.channels = {"d", "L", "distance", "depth"};
    meta.units = "d: mean camera -> first hit -> light length, m; L: radiance W sr^-1 m^-2; distance: mean camera -> "
                 "first hit, m; depth: mean camera-space z of the first hit, m";
    style = TextStyle::GroundTruth;
  }
  void pixel(std::size_t, const fx::Int* acc, const fx::Int*, double inv_spp, double* out, FilmEnergy&) override {
    auto a = [&](int k) { return fx::to_double(acc[k]); };
    const double hits = a(1);
    out[0] = hits > 0 ? a(0) / hits : 0.0;
    out[1] = hits == 0 ? 0.0 : a(2) * inv_spp;
    out[2] = hits > 0 ? a(3) / hits : 0.0;
    out[3] = hits > 0 ? a(4) / hits : 0.0;
  }
};

}  // namespace

std::unique_ptr<Film> make_groundtruth_film(const FlatScene& scene) { return std::make_unique<GroundTruthFilm>(scene); }

}  // namespace tof
