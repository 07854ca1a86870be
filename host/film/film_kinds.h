// Private to host/film/film*.cpp: the base of the films written as arrays
// and the factory of each kind (film.h).
#pragma once

#include "film/film.h"
#include "film/text_format.h"

namespace tof {

// A film written through a FilmWriter (every kind but the raw histogram):
// its layout and metadata, then each pixel's values from its accumulators.
class ArrayFilm : public Film {
 public:
  using Film::Film;
  void open(FilmMeta meta) override;
  void write(const FilmTile& tile, double inv_spp, FilmEnergy& e) override;
  void commit() override { writer_->commit(); }
  std::size_t output_bytes() const override;

 protected:
  // The array the film writes, its metadata, and its text format's style.
  virtual void describe(FilmLayout& layout, FilmMeta& meta, TextStyle& style) const = 0;
  // The writer (the gated film's PNG series overrides it).
  virtual std::unique_ptr<FilmWriter> make_writer(const FilmLayout& layout, const FilmMeta& meta, TextStyle style) const;
  // What that writer holds (film_writer_bytes).
  virtual std::size_t writer_bytes(const FilmLayout& layout, TextStyle style) const;
  // One pixel's values (layout.per_pixel()) into `out` from its values()
  // accumulators (and `outside`, binned histogram), adding to `e`. By
  // default the sums / spp (signal, gated).
  virtual void pixel(std::size_t id, const fx::Int* acc, const fx::Int* outside, double inv_spp, double* out,
                     FilmEnergy& e);

 private:
  std::unique_ptr<FilmWriter> writer_;
  std::vector<double> values_;
};

std::unique_ptr<Film> make_histogram_film(const FlatScene& scene);  // film_histogram.cpp
std::unique_ptr<Film> make_raw_film(const FlatScene& scene);        // film_histogram.cpp
std::unique_ptr<Film> make_signal_film(const FlatScene& scene);     // film_signal.cpp
std::unique_ptr<Film> make_groundtruth_film(const FlatScene& scene);
std::unique_ptr<Film> make_image_film(const FlatScene& scene);
std::unique_ptr<Film> make_cwtof_film(const FlatScene& scene);
std::unique_ptr<Film> make_gated_film(const FlatScene& scene);

}  // namespace tof
