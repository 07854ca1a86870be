// HDF5 (libhdf5's C API): one float32 dataset of shape (yres, xres, dims...)
// named after the film, chunked by rows of pixels and compressed (shuffle +
// deflate 4), with the render's attributes on it (film_writer.h FilmMeta).
// Rows are written as they complete, so the file streams.
#include "film/atomic_file.h"
#include "film/film_writer.h"

#include <hdf5.h>

#include <algorithm>
#include <stdexcept>

namespace tof {
namespace {

class Hdf5Writer final : public RasterWriter {
 public:
  Hdf5Writer(const std::string& path, const FilmLayout& layout, const FilmMeta& meta)
      : RasterWriter(layout), out_(path), per_(layout.per_pixel()), row_(std::size_t(layout.xres) * per_) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors are thrown, not printed
    out_.close_stream();
    file_ = check(H5Fcreate(out_.temp_path().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), "create");
    std::vector<hsize_t> shape = {hsize_t(layout.yres), hsize_t(layout.xres)};
    for (auto d : layout.dims) shape.push_back(hsize_t(d));
    // Chunks of about 1 MiB: some pixels of a row, all of their values (or
    // part of one pixel's values when a pixel alone is larger).
    std::vector<hsize_t> chunk(shape.size(), 1);
    const std::size_t target = std::size_t(1) << 18;  // floats
    std::size_t inner = 1;
    for (std::size_t i = shape.size(); i-- > 2;) {
      chunk[i] = std::max<hsize_t>(1, std::min<hsize_t>(shape[i], target / inner));
      inner *= chunk[i];
    }
    chunk[1] = std::max<hsize_t>(1, std::min<hsize_t>(shape[1], target / inner));
    space_ = check(H5Screate_simple(int(shape.size()), shape.data(), nullptr), "dataspace");
    hid_t dcpl = check(H5Pcreate(H5P_DATASET_CREATE), "property list");
    check(H5Pset_chunk(dcpl, int(chunk.size()), chunk.data()), "chunk");
    check(H5Pset_shuffle(dcpl), "shuffle");
    check(H5Pset_deflate(dcpl, 4), "deflate");
    // No creation time in the file: the same render writes the same bytes
    // (toftracer merge's output is byte-identical to the single render).
    check(H5Pset_obj_track_times(dcpl, 0), "track times");
    dset_ = check(H5Dcreate2(file_, layout.dataset.c_str(), H5T_IEEE_F32LE, space_, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                  "dataset");
    H5Pclose(dcpl);
    attr_string("film", meta.film);
    attr_string("units", meta.units);
    attr_string("scene_file", meta.scene_file);
    attr_string("toftracer_version", meta.version);
    std::string names;
    for (const auto& c : layout.channels) names += (names.empty() ? "" : ",") + c;
    if (!names.empty() && layout.channels.size() <= 64) attr_string("channels", names);
    if (meta.binsize_m > 0) attr_doubles("binsize", {meta.binsize_m});
    if (meta.range_m > 0) attr_doubles("range", {meta.range_m});
    attr_doubles("lambda_range", {meta.lambda_min_nm, meta.lambda_max_nm});
    attr_uint("spp", meta.spp);
    attr_uint("seed", meta.seed);
    if (!meta.frequencies_hz.empty()) attr_doubles("frequencies", meta.frequencies_hz);
    if (!meta.phases_rad.empty()) attr_doubles("phases", meta.phases_rad);
    if (!meta.gate_start_m.empty()) attr_doubles("gate_start", meta.gate_start_m);
    if (!meta.gate_width_m.empty()) attr_doubles("gate_width", meta.gate_width_m);
  }
  ~Hdf5Writer() override {
    try {
      close();
    } catch (...) {
    }
  }

 private:
  hid_t check(hid_t r, const char* what) {
    if (r < 0) throw std::runtime_error("cannot write " + out_.path() + ": HDF5 " + what + " failed");
    return r;
  }
  void close() {
    if (dset_ >= 0) H5Dclose(dset_);
    if (space_ >= 0) H5Sclose(space_);
    herr_t r = file_ >= 0 ? H5Fclose(file_) : 0;
    dset_ = space_ = file_ = -1;
    if (r < 0) throw std::runtime_error("cannot write " + out_.path() + ": HDF5 close failed");
  }
  void attr_string(const char* name, const std::string& v) {
    hid_t type = check(H5Tcopy(H5T_C_S1), "string type");
    H5Tset_size(type, std::max<std::size_t>(1, v.size()));
    hid_t sp = check(H5Screate(H5S_SCALAR), "attribute space");
    hid_t a = check(H5Acreate2(dset_, name, type, sp, H5P_DEFAULT, H5P_DEFAULT), "attribute");
    std::string buf = v.empty() ? std::string(1, '\0') : v;
    check(H5Awrite(a, type, buf.data()), "attribute write");
    H5Aclose(a);
    H5Sclose(sp);
    H5Tclose(type);
  }
  void attr_doubles(const char* name, const std::vector<double>& v) {
    hsize_t n = v.size();
    hid_t sp = check(v.size() == 1 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), "attribute space");
    hid_t a = check(H5Acreate2(dset_, name, H5T_IEEE_F64LE, sp, H5P_DEFAULT, H5P_DEFAULT), "attribute");
    check(H5Awrite(a, H5T_NATIVE_DOUBLE, v.data()), "attribute write");
    H5Aclose(a);
    H5Sclose(sp);
  }
  void attr_uint(const char* name, std::uint32_t v) {
    hid_t sp = check(H5Screate(H5S_SCALAR), "attribute space");
    hid_t a = check(H5Acreate2(dset_, name, H5T_STD_U32LE, sp, H5P_DEFAULT, H5P_DEFAULT), "attribute");
    check(H5Awrite(a, H5T_NATIVE_UINT32, &v), "attribute write");
    H5Aclose(a);
    H5Sclose(sp);
  }
  void put(const double* v) override {
    for (std::size_t i = 0; i < per_; ++i) row_[x_ * per_ + i] = static_cast<float>(v[i]);
    if (++x_ < std::size_t(layout_.xres)) return;
    // A row is complete: write it as the hyperslab (y, 0, 0...) + (1, xres, dims...).
    std::vector<hsize_t> start(2 + layout_.dims.size(), 0), count = {1, hsize_t(layout_.xres)};
    start[0] = hsize_t(y_);
    for (auto d : layout_.dims) count.push_back(hsize_t(d));
    hid_t mem = check(H5Screate_simple(int(count.size()), count.data(), nullptr), "memory space");
    check(H5Sselect_hyperslab(space_, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr), "selection");
    herr_t r = H5Dwrite(dset_, H5T_NATIVE_FLOAT, mem, space_, H5P_DEFAULT, row_.data());
    H5Sclose(mem);
    check(r, "write");
    x_ = 0;
    ++y_;
  }
  void finish() override {
    close();
    out_.commit();
  }

  AtomicFile out_;
  std::size_t per_;
  std::vector<float> row_;
  std::size_t x_ = 0, y_ = 0;
  hid_t file_ = -1, space_ = -1, dset_ = -1;
};

}  // namespace

std::unique_ptr<FilmWriter> make_hdf5_writer(const std::string& path, const FilmLayout& layout, const FilmMeta& meta) {
  return std::make_unique<Hdf5Writer>(path, layout, meta);
}

}  // namespace tof
