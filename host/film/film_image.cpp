// Film "image": each pixel gathers the samples of its neighbours weighted by
// the reconstruction filter (image_accumulate: [X, Y, Z, L, weight] per
// pixel of a tile, kernels/shared/filter_params.h, kernels/shared/image_tile.h;
// the tiles: render/image_tiles.h); written as linear sRGB and L.
#include "film/film_kinds.h"

#include "flatten/spectrum.h"
#include "shared/filter_params.h"
#include "shared/image_tile.h"

#include <algorithm>
#include <cmath>

namespace tof {

namespace {

tof_uint filter_type(const std::string& name) {
  if (name == "gaussian") return TOF_FILTER_GAUSSIAN;
  if (name == "mitchell") return TOF_FILTER_MITCHELL;
  if (name == "triangle") return TOF_FILTER_TRIANGLE;
  if (name == "sinc") return TOF_FILTER_SINC;
  return TOF_FILTER_BOX;
}

class ImageFilm final : public ArrayFilm {
 public:
  using ArrayFilm::ArrayFilm;
  std::size_t values() const override { return 5; }

  void bind(cl::Context& ctx, cl::Program& prog, const ReduceInputs& in, FilmReduce& r) const override {
    FilterParams f{};
    const FilterSettings& fs = scene_.filter;
    f.type = filter_type(fs.type);
    f.xwidth = fs.xwidth;
    f.ywidth = fs.ywidth;
    f.alpha = fs.alpha;
    f.exp_x = std::exp(-fs.alpha * fs.xwidth * fs.xwidth);
    f.exp_y = std::exp(-fs.alpha * fs.ywidth * fs.ywidth);
    f.b = fs.b;
    f.c = fs.c;
    f.tau = fs.tau;
    f.max_y = static_cast<float>(std::min(film_.max_sample_luminance, 3.0e38));
    r.tables.push_back(ctx.alloc(sizeof(f), &f, CL_MEM_READ_ONLY));
    std::vector<float> wf;
    for (auto& v : band_xyz_weights(scene_.band_space())) {
      wf.push_back(float(v.x));
      wf.push_back(float(v.y));
      wf.push_back(float(v.z));
    }
    r.tables.push_back(ctx.upload(wf));
    r.tile = ctx.alloc(sizeof(ImageTile), nullptr, CL_MEM_READ_ONLY);
    r.kernel = prog.kernel("image_accumulate");
    cl::set_args(r.kernel, "image_accumulate", in.params, r.tables[0], r.tile, in.radiance, in.film_pos, r.tables[1],
                 r.acc, r.err);
  }

 protected:
  void describe(FilmLayout& layout, FilmMeta& meta, TextStyle&) const override {
    layout.dims = {4};
    layout.dataset = meta.film = "image";
    layout.channels = {"R", "G", "B", "L"};
    meta.units = "R, G, B: linear sRGB; L: band-mean radiance W sr^-1 m^-2";
  }
  void pixel(std::size_t, const fx::Int* acc, const fx::Int*, double, double* out, FilmEnergy& e) override {
    auto a = [&](int k) { return fx::to_double(acc[k]); };
    const double wsum = a(4);
    glm::dvec3 xyz = wsum != 0.0 ? glm::dvec3(a(0), a(1), a(2)) / wsum : glm::dvec3(0.0);
    glm::dvec3 rgb = xyz_to_linear_srgb(xyz) * film_.image_scale;  // weights white balanced (band_xyz_weights)
    // float first, as the EXR has always stored them
    out[0] = double(float(rgb.x));
    out[1] = double(float(rgb.y));
    out[2] = double(float(rgb.z));
    out[3] = double(float(wsum != 0.0 ? a(3) / wsum : 0.0));
    e.total += out[3];
  }
};

}  // namespace

std::unique_ptr<Film> make_image_film(const FlatScene& scene) { return std::make_unique<ImageFilm>(scene); }

}  // namespace tof
