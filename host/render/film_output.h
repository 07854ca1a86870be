// The host side of a film, shared by the unidirectional (render.cpp) and the
// bidirectional (bdpt.cpp) render loops: it takes each finished tile's
// accumulators (as kernels/reduce/film_accumulate.cl lays them out) or, for a
// raw histogram, each batch's records, and streams them to the output — the
// histogram, signal and groundtruth films tile by tile, the image at the end —
// through the writer of the output's format (host/film/film_writer.h),
// keeping the energy statistics.
#pragma once

#include "flatten/flat_scene.h"
#include "film/atomic_file.h"
#include "film/cwtof.h"
#include "film/film_writer.h"
#include "render/render.h"
#include "render/render_setup.h"

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace tof {

class FilmOutput {
 public:
  // Opens the output (text films) at once, so an unwritable path fails
  // before rendering. The plan gives the samples per pixel and the bins.
  FilmOutput(const FlatScene& scene, const render_setup::FilmPlan& plan, RenderStats& stats, std::uint32_t seed = 0);

  void begin_tile(std::size_t tile_pixels);
  // Raw histogram (binsize 0): a batch of tile_pixels x spp_batch paths with
  // rpp record slots each, path-major (pixel, sample, slot).
  void add_raw(std::size_t tile_pixels, std::size_t spp_batch, std::uint32_t rpp, const std::vector<float>& len,
               const std::vector<float>& val);
  // A finished tile of pixels[t0 .. t0 + tp): `acc` its accumulators;
  // `outside` the out-of-range energy per pixel (binned histogram).
  void end_tile(const PixelList& pixels, std::size_t t0, std::size_t tp, const std::vector<double>& acc,
                const std::vector<double>& outside);
  // Writes what waits for the end (signal, image) and commits the file.
  void finish();

 private:
  void put(const std::string& line);

  const FlatScene& scene_;
  const FilmSettings& film_;
  RenderStats& stats_;
  double inv_spp_;
  std::uint32_t nbins_;
  bool binned_, raw_;
  std::size_t per_pixel_signal_;
  std::unique_ptr<AtomicFile> out_;      // raw records (text)
  std::unique_ptr<FilmWriter> writer_;   // every other film
  std::unique_ptr<CwTofCamera> cwtof_;   // Film "cwtof"
  std::vector<std::vector<std::pair<float, float>>> raw_records_;
  std::vector<double> image_all_, values_;
};

}  // namespace tof
