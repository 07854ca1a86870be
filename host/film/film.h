// A film kind in one place: each kind (histogram, raw histogram, signal,
// groundtruth, image, cwtof, gated) is one class implementing Film, in its
// own file host/film/film_<kind>.cpp, with its reduction kernel in
// kernels/reduce/film_accumulate.cl:
//
//   plan     values(): the exact accumulators per pixel (the memory budget,
//            the partial films);
//   device   bind(): the reduce kernel and its arguments, and the tables it
//            reads, on one device (the driver allocates the accumulators);
//   output   open(), write(), commit(): the output file, and each finished
//            tile's pixels from their accumulators (or a raw histogram's
//            records) — on FilmOutput's writer thread (render/film_output.h).
//
// A new film adds a FilmKind (flatten/flat_scene.h), its settings
// (flatten/flatten_settings.cpp), a class here and its kernel.
#pragma once

#include "cl/runtime.h"
#include "film/film_writer.h"
#include "film/fixed_point.h"
#include "flatten/flat_scene.h"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

namespace tof {

// The film's type as the scene names it ("image", "histogram", ...).
const char* film_kind_name(FilmKind kind);

// The per-batch buffers a reduction reads (kernels/reduce/film_accumulate.cl):
// RenderParams and the path outputs of the integrator's backend.
struct ReduceInputs {
  const cl::Buffer& params;
  const cl::Buffer& rec_len;
  const cl::Buffer& rec_val;
  const cl::Buffer& first_len;
  const cl::Buffer& first_hit;  // (distance, depth) of the first hit
  const cl::Buffer& radiance;
  const cl::Buffer& film_pos;
};

// A film's reduction bound on one device: its kernel, its accumulators (and
// the binned histogram's out-of-range energy) and the tables it reads.
struct FilmReduce {
  cl_kernel kernel = nullptr;  // none: the raw histogram (records are read back)
  cl::Buffer acc, outside;
  cl::Buffer err;                  // the kernels' TOF_FX_ERR_* flags (one uint)
  cl::Buffer tile;                 // image: the ImageTile being gathered (written per tile)
  std::vector<cl::Buffer> tables;  // frequencies, phases, gates, waveform, filter, ...
  std::size_t values = 0;          // accumulators per pixel
  // Zeroes the error flags and, unless the path kernel zeroes them itself
  // (trace_lanes binning its own pixels), the accumulators for the next tile.
  void clear(cl::Context& ctx, bool accumulators = true) const;
};

// The exact accumulators of a finished tile (fixed_point.h): `acc` its
// pixels' values, `outside` (binned histogram) one per pixel.
struct TileAcc {
  std::vector<fx::Int> acc, outside;
};

// A finished tile as the output takes it.
struct FilmTile {
  std::vector<std::size_t> ids;  // raster ids of its pixels, increasing
  std::vector<fx::Int> acc, outside;
  std::vector<std::vector<std::pair<float, float>>> raw;  // raw histogram: per pixel (length, value)
};

// What the output adds up for the statistics (RenderStats).
struct FilmEnergy {
  double total = 0.0, outside = 0.0;
};

class Film {
 public:
  explicit Film(const FlatScene& scene) : scene_(scene), film_(scene.film) {}
  virtual ~Film() = default;
  Film(const Film&) = delete;
  Film& operator=(const Film&) = delete;

  // Plan: exact accumulators per pixel (0: the raw histogram's records);
  // whether out-of-range energy is kept per pixel besides (binned histogram).
  virtual std::size_t values() const = 0;
  virtual bool binned() const { return false; }
  virtual bool raw() const { return false; }
  // The kind's name in messages ("histogram", "image", ...).
  const char* name() const { return film_kind_name(film_.kind); }
  // What to do about a pixel that does not fit the memory budget, in words
  // (" (fewer bins: range / binsize)"), or "".
  virtual const char* smaller_hint() const { return ""; }
  // Plan: the bytes its output holds that grow with the film's shape (its
  // writer's rows, tables and libraries' buffers, a pixel's values:
  // film_writer_bytes), charged to the memory budget before the tiles.
  virtual std::size_t output_bytes() const { return 0; }

  // Device: r.acc (values() per pixel), r.outside and r.err are allocated;
  // sets r.kernel bound to them, to `in` and to the kind's tables. Called
  // once per device, from the device's thread (const: no output state).
  virtual void bind(cl::Context& ctx, cl::Program& prog, const ReduceInputs& in, FilmReduce& r) const = 0;
  // Whether a path kernel may accumulate into r itself instead of writing
  // records for the reduction (trace_lanes, RenderParams.lanes_accumulate):
  // if so, sets the kernel's film arguments from index `first` on (the
  // histogram's: accumulators, out-of-range energy, bin size, bin count,
  // error flags) and returns true. Only the binned histogram does.
  virtual bool bind_in_kernel(cl_kernel, cl_uint /*first*/, const FilmReduce&) const { return false; }

  // Output: opens the file (`meta` holds the render's common attributes);
  // writes a tile's pixels (on the writer thread), adding to `e`; commits.
  virtual void open(FilmMeta meta) = 0;
  virtual void write(const FilmTile& tile, double inv_spp, FilmEnergy& e) = 0;
  virtual void commit() = 0;

 protected:
  // acc_t tables (frequencies, phases): double with fp64, else float.
  static cl::Buffer upload_acc(cl::Context& ctx, const std::vector<double>& v);
  const FlatScene& scene_;
  const FilmSettings& film_;
};

// The Film of scene.film.kind (a histogram with binsize 0: the raw film).
std::unique_ptr<Film> make_film(const FlatScene& scene);

// Allocates the accumulators of acc_pixels pixels and binds `film`'s reduction.
FilmReduce setup_reduce(cl::Context& ctx, cl::Program& prog, const Film& film, std::size_t acc_pixels,
                        const ReduceInputs& in);

// Reads the accumulators of a finished tile of tile_pixels pixels into `t`,
// reusing its vectors (film.cpp). Throws std::runtime_error if a kernel
// flagged a contribution or a sum out of range.
void read_tile(cl::Context& ctx, const FilmReduce& red, std::size_t tile_pixels, bool binned, TileAcc& t);

}  // namespace tof
