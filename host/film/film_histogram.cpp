// Film "histogram": per pixel, the radiance of the records binned by path
// length (histogram_accumulate), and the energy at or past the range; with
// binsize 0, the raw records as text ("# x y d L d L ...").
#include "film/film_kinds.h"

#include "film/atomic_file.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace tof {

namespace {

class HistogramFilm final : public ArrayFilm {
 public:
  explicit HistogramFilm(const FlatScene& scene)
      : ArrayFilm(scene), nbins_(static_cast<std::uint32_t>(std::ceil(film_.range_m / film_.binsize_m - 1e-9))) {}
  std::size_t values() const override { return nbins_; }
  bool binned() const override { return true; }
  const char* smaller_hint() const override { return " (fewer bins: range / binsize)"; }

  void bind(cl::Context&, cl::Program& prog, const ReduceInputs& in, FilmReduce& r) const override {
    r.kernel = prog.kernel("histogram_accumulate");
    cl::set_args(r.kernel, "histogram_accumulate", in.params, in.rec_len, in.rec_val, r.acc, r.outside,
                 static_cast<float>(film_.binsize_m), nbins_, r.err);
  }
  // trace_lanes bins its records with histogram_accumulate's histogram_bin
  // (kernels/reduce/histogram_bin.cl), into the same accumulators.
  bool bind_in_kernel(cl_kernel k, cl_uint first, const FilmReduce& r) const override {
    cl::KernelArgs(k, "trace_lanes", first).add(r.acc, r.outside, static_cast<float>(film_.binsize_m), nbins_, r.err).done();
    return true;
  }

 protected:
  void describe(FilmLayout& layout, FilmMeta& meta, TextStyle& style) const override {
    layout.dims = {nbins_};
    layout.dataset = meta.film = "histogram";
    // EXR: a channel per bin, t0000, t0001, ... (more digits past 10000 bins).
    const int digits = std::max<int>(4, int(std::to_string(nbins_ - 1).size()));
    // Named only for the formats that read the names (HDF5: up to 64): a
    // string per bin is 32 bytes or more (32 MB for 10^6 bins).
    if (film_.format == OutputFormat::Exr || film_.format == OutputFormat::Png ||
        (film_.format == OutputFormat::Hdf5 && nbins_ <= 64))
      for (std::uint32_t b = 0; b < nbins_; ++b) layout.channels.push_back(fmt::format("t{:0{}}", b, digits));
    meta.units = "radiance W sr^-1 m^-2 per bin; bin i holds path lengths [i*binsize, (i+1)*binsize) m";
    meta.binsize_m = film_.binsize_m;
    meta.range_m = film_.range_m;
    if (film_.nlos.enabled) meta.nlos = &film_.nlos;
    style = TextStyle::Histogram;
  }
  void pixel(std::size_t, const fx::Int* acc, const fx::Int* outside, double inv_spp, double* out,
             FilmEnergy& e) override {
    for (std::uint32_t b = 0; b < nbins_; ++b) {
      out[b] = fx::to_double(acc[b]) * inv_spp;
      e.total += out[b];
    }
    e.outside += fx::to_double(*outside) * inv_spp;
    e.total += fx::to_double(*outside) * inv_spp;
  }

 private:
  std::uint32_t nbins_;
};


// binsize 0: no reduction; the tile driver reads the records back
// (FilmOutput::add_raw) and they are written as text.
class RawFilm final : public Film {
 public:
  using Film::Film;
  std::size_t values() const override { return 0; }
  bool raw() const override { return true; }
  void bind(cl::Context&, cl::Program&, const ReduceInputs&, FilmReduce&) const override {}

  void open(FilmMeta) override { out_ = std::make_unique<AtomicFile>(film_.filename); }
  void write(const FilmTile& tile, double inv_spp, FilmEnergy& e) override {
    for (std::size_t p = 0; p < tile.ids.size(); ++p) {
      const std::size_t id = tile.ids[p];
      text_.put("# ");
      text_.put_int(static_cast<long long>(id % std::size_t(film_.xres)));
      text_.put(' ');
      text_.put_int(static_cast<long long>(id / std::size_t(film_.xres)));
      for (auto& [d, v] : tile.raw[p]) {
        e.total += v * inv_spp;
        if (v * inv_spp < film_.minimum_l) continue;
        char* q = text_.reserve(2 * TextBuffer::kMaxNumber + 2);
        *q++ = ' ';
        q = TextBuffer::format_g9(q, d);
        *q++ = ' ';
        text_.commit(TextBuffer::format_g9(q, v * inv_spp));
      }
      text_.put('\n');
      if (text_.size() >= AtomicFile::kWritebackBlock) flush();
    }
    flush();
  }
  void commit() override { out_->commit(); }

 private:
  // As the text writer: each block goes to the disk as it is written, so
  // commit's fsync waits only for the last (AtomicFile::start_writeback).
  void flush() {
    if (!text_.flush_to(out_->file())) throw std::runtime_error("write failed: " + film_.filename);
    out_->start_writeback();
  }
  std::unique_ptr<AtomicFile> out_;
  TextBuffer text_;
};

}  // namespace

std::unique_ptr<Film> make_histogram_film(const FlatScene& scene) { return std::make_unique<HistogramFilm>(scene); }
std::unique_ptr<Film> make_raw_film(const FlatScene& scene) { return std::make_unique<RawFilm>(scene); }

}  // namespace tof
