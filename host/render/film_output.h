// The output of a render, fed by the tile driver (tile_driver.cpp) for every
// integrator and by merge: it takes each finished tile's exact accumulators
// or, for a raw histogram, each batch's records, and streams them in raster
// order — the image film band by band (render/image_tiles.h), the other films
// tile by tile — to the film's output (its Film: film/film.h, which turns
// accumulators into pixels) or to a partial film (film/partial_film.h),
// keeping the energy statistics. A tile's pixels go out on a writer thread
// while the next tile renders.
#pragma once

#include "flatten/flat_scene.h"
#include "film/film.h"
#include "film/partial_film.h"
#include "render/render.h"
#include "render/render_setup.h"

#include <cstdint>
#include <exception>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace tof {

class FilmOutput {
 public:
  // Opens the output (text films) at once, so an unwritable path fails
  // before rendering. The plan gives the samples per pixel and the bins.
  FilmOutput(const FlatScene& scene, const render_setup::FilmPlan& plan, RenderStats& stats, std::uint32_t seed = 0);
  // A render's output: with opts.partial_path, a partial film of the plan's
  // samples and pixels (film/partial_film.h) instead of the film's file.
  FilmOutput(const FlatScene& scene, const render_setup::FilmPlan& plan, RenderStats& stats, const RenderOptions& opts,
             const cl::DeviceInfo& dev);

  // A raw histogram's records of one tile, gathered batch by batch.
  struct RawTile {
    std::vector<std::vector<std::pair<float, float>>> records;  // per pixel: (length, value)
    double outside = 0.0;  // energy of the records at or past the range (/ spp)
  };
  // Raw histogram (binsize 0): adds a batch of tile_pixels x spp_batch paths
  // with rpp record slots each, path-major (pixel, sample, slot), to `tile`.
  // Reads only the film's settings, so device threads call it at once.
  void add_raw(RawTile& tile, std::size_t tile_pixels, std::size_t spp_batch, std::uint32_t rpp,
               const std::vector<float>& len, const std::vector<float>& val) const;
  // A finished tile of pixels[t0 .. t0 + tp), tiles in raster order (the
  // image film: a band's pixels, gathered from its tiles):
  // `tile.acc` its exact accumulators; `tile.outside` the out-of-range
  // energy per pixel (binned histogram); `raw` its records (raw histogram;
  // merge passes the parts' records). The vectors are taken (swapped with
  // the writer's previous ones): the writer thread converts them to doubles
  // and hands the tile to the output while the caller renders the next.
  void end_tile(const PixelList& pixels, std::size_t t0, std::size_t tp, TileAcc& tile,
                RawTile* raw = nullptr);
  // Waits for the writer and commits the file; with `defer`, leaves the
  // commit running on a thread of its own and returns it (the output
  // objects move there; the scene must outlive it).
  std::shared_ptr<PendingCommit> finish(bool defer = false);
  ~FilmOutput();

  // Seconds the writer thread spent formatting and writing (overlapped with
  // rendering), and seconds the render loop waited for the output.
  double writer_seconds() const { return writer_seconds_; }
  double blocking_seconds() const { return blocking_seconds_; }

 private:
  void open_writer(const render_setup::FilmPlan& plan, std::uint32_t seed);
  void write_tile(const FilmTile& job);  // on the writer thread
  void wait_writer();

  const FlatScene& scene_;
  const FilmSettings& film_;
  RenderStats& stats_;
  double inv_spp_;
  std::unique_ptr<Film> kind_;              // the film's output (none for a partial film)
  std::unique_ptr<PartialWriter> partial_;  // --samples / --pixels
  std::size_t values_ = 0;                  // accumulators per pixel
  bool binned_ = false, raw_ = false;
  FilmTile job_;
  std::thread thread_;
  std::exception_ptr thread_error_;
  FilmEnergy writer_energy_;  // folded into stats_ by finish()
  double writer_seconds_ = 0.0, blocking_seconds_ = 0.0;
};

}  // namespace tof
