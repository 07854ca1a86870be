// HDF5 (libhdf5's C API): one float32 dataset of shape (yres, xres, dims...)
// named after the film, chunked by rows of pixels and compressed (shuffle +
// deflate 1: the corner's 100 x 100 x 1500-bin tofbipath histogram, 256 spp
// (bench/scenes/lanes/tofbipath_corner.pbrt, a 2-vCPU AMD EPYC, AVX-512),
// renders in 2.6-2.8 s instead of 3.4 s at deflate 4, whose zlib took 18 % of
// the process on 2 cores, for a file 3.7 % larger: 23.0 against 22.2 MB),
// with the render's attributes on it (film_writer.h FilmMeta).
// Rows are written as they complete, so the file streams. A histogram of
// Camera "nlos" is written in y-tal's capture format instead (NlosWriter,
// docs/nlos.md).
//
// libhdf5 is loaded (dlopen) when the first .h5 film is written, not linked:
// with the libraries it needs (libcurl, OpenSSL, Kerberos, LDAP... about 30
// on Debian) it took 13 ms of every process start, HDF5 output or not
// (measured: an empty program linked with it, 2 cores). hdf5.h gives the
// types and the functions' signatures; the library's own macros for its
// type and class ids (H5T_NATIVE_FLOAT and so on) read globals of the
// library, so they are looked up here too.
#include "film/atomic_file.h"
#include "film/film_writer.h"
#include "flatten/flat_scene.h"
#include "shared/nlos.h"

#include <hdf5.h>

#include <dlfcn.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <mutex>
#include <utility>
#include <stdexcept>

namespace tof {
namespace {

#define TOF_H5_FUNCTIONS(X)                                                                                        \
  X(H5open) X(H5Eset_auto2) X(H5Fcreate) X(H5Fclose) X(H5Screate) X(H5Screate_simple) X(H5Sselect_hyperslab)     \
  X(H5Sclose) X(H5Pcreate) X(H5Pset_chunk) X(H5Pset_shuffle) X(H5Pset_deflate) X(H5Pset_obj_track_times)          \
  X(H5Pclose) X(H5Dcreate2) X(H5Dwrite) X(H5Dclose) X(H5Tcopy) X(H5Tset_size) X(H5Tclose) X(H5Acreate2) X(H5Awrite) \
  X(H5Aclose) X(H5Tenum_create) X(H5Tenum_insert) X(H5Fflush) X(H5Fget_vfd_handle)
#define TOF_H5_IDS(X)                                                                                      \
  X(H5P_CLS_DATASET_CREATE_ID_g) X(H5T_IEEE_F32LE_g) X(H5T_IEEE_F64LE_g) X(H5T_STD_U32LE_g) X(H5T_C_S1_g) \
  X(H5T_NATIVE_FLOAT_g) X(H5T_NATIVE_DOUBLE_g) X(H5T_NATIVE_UINT32_g) X(H5T_NATIVE_INT_g) X(H5T_NATIVE_SCHAR_g)

// H5F_ACC_TRUNC without its calls of H5check and H5open (the library of the
// soname this was built against is the one loaded; H5open runs at load).
constexpr unsigned kAccTrunc = 0x0002u;

// The library's entry points, loaded once; throws if it cannot be loaded.
struct H5 {
#define TOF_H5_POINTER(f) decltype(&::f) f = nullptr;
  TOF_H5_FUNCTIONS(TOF_H5_POINTER)
#undef TOF_H5_POINTER
#define TOF_H5_ID(g) hid_t g = -1;
  TOF_H5_IDS(TOF_H5_ID)
#undef TOF_H5_ID
};

const H5& h5(const std::string& path) {
  static H5 api;
  static std::string error;
  static std::once_flag once;
  std::call_once(once, [] {
    void* lib = dlopen(TOF_HDF5_SONAME, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
      const char* e = dlerror();
      error = std::string("cannot load libhdf5 (" TOF_HDF5_SONAME "): ") + (e ? e : "unknown error");
      return;
    }
    auto sym = [&](const char* name) {
      void* p = dlsym(lib, name);
      if (!p && error.empty()) error = std::string("libhdf5 (" TOF_HDF5_SONAME ") lacks ") + name;
      return p;
    };
#define TOF_H5_LOAD(f) api.f = reinterpret_cast<decltype(&::f)>(sym(#f));
    TOF_H5_FUNCTIONS(TOF_H5_LOAD)
#undef TOF_H5_LOAD
    if (!error.empty()) return;
    if (api.H5open() < 0) {  // the ids below are set by H5open
      error = "libhdf5 (" TOF_HDF5_SONAME "): H5open failed";
      return;
    }
#define TOF_H5_READ(g)                            \
  if (void* p = sym(#g)) api.g = *static_cast<hid_t*>(p);
    TOF_H5_IDS(TOF_H5_READ)
#undef TOF_H5_READ
  });
  if (!error.empty()) throw std::runtime_error("cannot write " + path + ": " + error);
  return api;
}

class Hdf5Writer final : public RasterWriter {
 public:
  Hdf5Writer(const std::string& path, const FilmLayout& layout, const FilmMeta& meta)
      : RasterWriter(layout), h5_(h5(path)), out_(path), per_(layout.per_pixel()), row_(std::size_t(layout.xres) * per_) {
    out_.close_stream();
    try {
      create(layout, meta);
    } catch (...) {
      abandon();  // a throwing constructor runs no destructor: close what is open
      throw;
    }
  }
  ~Hdf5Writer() override {
    // Not committed (an error elsewhere, or in finish): nothing of the file
    // is kept, and every id is closed, or the library's exit handler
    // (H5_term_library) crashed closing them.
    abandon();
  }

 private:
  void create(const FilmLayout& layout, const FilmMeta& meta) {
    quiet();
    file_ = check(h5_.H5Fcreate(out_.temp_path().c_str(), kAccTrunc, H5P_DEFAULT, H5P_DEFAULT), "create");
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
    space_ = check(h5_.H5Screate_simple(int(shape.size()), shape.data(), nullptr), "dataspace");
    Id dcpl(check(h5_.H5Pcreate(h5_.H5P_CLS_DATASET_CREATE_ID_g), "property list"), h5_.H5Pclose);
    check(h5_.H5Pset_chunk(dcpl.id, int(chunk.size()), chunk.data()), "chunk");
    check(h5_.H5Pset_shuffle(dcpl.id), "shuffle");
    check(h5_.H5Pset_deflate(dcpl.id, 1), "deflate");
    // No creation time in the file: the same render writes the same bytes
    // (toftracer merge's output is byte-identical to the single render).
    check(h5_.H5Pset_obj_track_times(dcpl.id, 0), "track times");
    dset_ = check(h5_.H5Dcreate2(file_, layout.dataset.c_str(), h5_.H5T_IEEE_F32LE_g, space_, H5P_DEFAULT, dcpl.id, H5P_DEFAULT),
                  "dataset");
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
  // A temporary id (property list, type, space, attribute), closed on every path.
  struct Id {
    Id(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
    ~Id() {
      if (id >= 0) close(id);
    }
    Id(const Id&) = delete;
    Id& operator=(const Id&) = delete;
    hid_t id;
    herr_t (*close)(hid_t);
  };
  // The library prints its error stack unless told not to, on each thread
  // (the writer runs on the output thread): errors are thrown, not printed.
  void quiet() { h5_.H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }
  hid_t check(hid_t r, const char* what) {
    if (r < 0) throw std::runtime_error("cannot write " + out_.path() + ": HDF5 " + what + " failed");
    return r;
  }
  // Everything is in the file: flush, then close. A flush that fails (a full
  // disk) leaves the ids open and whole, and abandon() closes them.
  void close() {
    quiet();
    check(h5_.H5Fflush(file_, H5F_SCOPE_LOCAL), "flush");
    herr_t r = h5_.H5Dclose(std::exchange(dset_, -1));
    r = std::min(r, h5_.H5Sclose(std::exchange(space_, -1)));
    r = std::min(r, h5_.H5Fclose(std::exchange(file_, -1)));
    if (r < 0) throw std::runtime_error("cannot write " + out_.path() + ": HDF5 close failed");
  }
  // The file is given up: its descriptor is pointed at /dev/null first, so
  // that what the library still writes as it closes (the chunk cache, the
  // metadata) cannot fail; a close that fails half-way left a file id that
  // H5_term_library crashed on at exit. The AtomicFile removes the file.
  void abandon() {
    if (file_ < 0 && dset_ < 0 && space_ < 0) return;
    quiet();
    if (file_ >= 0) {
      void* handle = nullptr;
      if (h5_.H5Fget_vfd_handle(file_, H5P_DEFAULT, &handle) >= 0 && handle) {
        const int null_fd = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
        if (null_fd >= 0) {
          ::dup2(null_fd, *static_cast<int*>(handle));
          ::close(null_fd);
        }
      }
    }
    if (dset_ >= 0) h5_.H5Dclose(std::exchange(dset_, -1));
    if (space_ >= 0) h5_.H5Sclose(std::exchange(space_, -1));
    if (file_ >= 0) h5_.H5Fclose(std::exchange(file_, -1));
  }
  void attr_string(const char* name, const std::string& v) {
    Id type(check(h5_.H5Tcopy(h5_.H5T_C_S1_g), "string type"), h5_.H5Tclose);
    h5_.H5Tset_size(type.id, std::max<std::size_t>(1, v.size()));
    Id sp(check(h5_.H5Screate(H5S_SCALAR), "attribute space"), h5_.H5Sclose);
    Id a(check(h5_.H5Acreate2(dset_, name, type.id, sp.id, H5P_DEFAULT, H5P_DEFAULT), "attribute"), h5_.H5Aclose);
    std::string buf = v.empty() ? std::string(1, '\0') : v;
    check(h5_.H5Awrite(a.id, type.id, buf.data()), "attribute write");
  }
  void attr_doubles(const char* name, const std::vector<double>& v) {
    hsize_t n = v.size();
    Id sp(check(v.size() == 1 ? h5_.H5Screate(H5S_SCALAR) : h5_.H5Screate_simple(1, &n, nullptr), "attribute space"),
          h5_.H5Sclose);
    Id a(check(h5_.H5Acreate2(dset_, name, h5_.H5T_IEEE_F64LE_g, sp.id, H5P_DEFAULT, H5P_DEFAULT), "attribute"), h5_.H5Aclose);
    check(h5_.H5Awrite(a.id, h5_.H5T_NATIVE_DOUBLE_g, v.data()), "attribute write");
  }
  void attr_uint(const char* name, std::uint32_t v) {
    Id sp(check(h5_.H5Screate(H5S_SCALAR), "attribute space"), h5_.H5Sclose);
    Id a(check(h5_.H5Acreate2(dset_, name, h5_.H5T_STD_U32LE_g, sp.id, H5P_DEFAULT, H5P_DEFAULT), "attribute"), h5_.H5Aclose);
    check(h5_.H5Awrite(a.id, h5_.H5T_NATIVE_UINT32_g, &v), "attribute write");
  }
  void put(const double* v) override {
    for (std::size_t i = 0; i < per_; ++i) row_[x_ * per_ + i] = static_cast<float>(v[i]);
    if (++x_ < std::size_t(layout_.xres)) return;
    // A row is complete: write it as the hyperslab (y, 0, 0...) + (1, xres, dims...).
    std::vector<hsize_t> start(2 + layout_.dims.size(), 0), count = {1, hsize_t(layout_.xres)};
    start[0] = hsize_t(y_);
    for (auto d : layout_.dims) count.push_back(hsize_t(d));
    quiet();
    Id mem(check(h5_.H5Screate_simple(int(count.size()), count.data(), nullptr), "memory space"), h5_.H5Sclose);
    check(h5_.H5Sselect_hyperslab(space_, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr), "selection");
    check(h5_.H5Dwrite(dset_, h5_.H5T_NATIVE_FLOAT_g, mem.id, space_, H5P_DEFAULT, row_.data()), "write");
    x_ = 0;
    ++y_;
  }
  void finish() override {
    close();
    out_.commit();
  }

  const H5& h5_;
  AtomicFile out_;
  std::size_t per_;
  std::vector<float> row_;
  std::size_t x_ = 0, y_ = 0;
  hid_t file_ = -1, space_ = -1, dset_ = -1;
};

// Camera "nlos": y-tal's capture (tal.io.read_capture; field names, dtypes,
// shapes and enum values as tal/io/capture_data.py and tal/enums.py of y-tal
// 0.20 read and write them): H float32 (T, Sx, Sy), or (T, Lx, Ly, Sx, Sy)
// for exhaustive scans; H_format and the grid formats as HDF5 enums of
// int32 (h5py.enum_dtype(..., basetype='i'), shape (1,)); the positions
// float32, grids (X, Y, 3); delta_t and t_start float32 metres;
// t_accounts_first_and_last_bounces an h5py bool (enum of int8 FALSE/TRUE);
// scene_info a YAML string (variable length). The file holds nothing else (read_capture
// refuses unknown keys). Rows of the film (a sensor row j of laser point l)
// are written as they complete, as the hyperslab H[:, (li, lj,) :, j].
class NlosWriter final : public RasterWriter {
 public:
  NlosWriter(const std::string& path, const FilmLayout& layout, const FilmMeta& meta)
      : RasterWriter(layout), h5_(h5(path)), out_(path), nc_(*meta.nlos), nt_(layout.per_pixel()) {
    h5_.H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    out_.close_stream();
    file_ = check(h5_.H5Fcreate(out_.temp_path().c_str(), kAccTrunc, H5P_DEFAULT, H5P_DEFAULT), "create");
    const bool ex = nc_.scan == NLOS_SCAN_EXHAUSTIVE;
    std::vector<hsize_t> shape = {hsize_t(nt_)};
    if (ex) shape.insert(shape.end(), {hsize_t(nc_.lx), hsize_t(nc_.ly)});
    shape.insert(shape.end(), {hsize_t(nc_.sx), hsize_t(nc_.sy)});
    // A chunk per written column (all of its bins, at most 2^18 floats).
    std::vector<hsize_t> chunk(shape.size(), 1);
    chunk[shape.size() - 2] = hsize_t(nc_.sx);
    chunk[0] = std::max<hsize_t>(1, std::min<hsize_t>(nt_, (std::size_t(1) << 18) / std::size_t(nc_.sx)));
    space_ = check(h5_.H5Screate_simple(int(shape.size()), shape.data(), nullptr), "dataspace");
    hid_t dcpl = check(h5_.H5Pcreate(h5_.H5P_CLS_DATASET_CREATE_ID_g), "property list");
    check(h5_.H5Pset_chunk(dcpl, int(chunk.size()), chunk.data()), "chunk");
    check(h5_.H5Pset_shuffle(dcpl), "shuffle");
    check(h5_.H5Pset_deflate(dcpl, 1), "deflate");
    check(h5_.H5Pset_obj_track_times(dcpl, 0), "track times");
    dset_ = check(h5_.H5Dcreate2(file_, "H", h5_.H5T_IEEE_F32LE_g, space_, H5P_DEFAULT, dcpl, H5P_DEFAULT), "dataset");
    h5_.H5Pclose(dcpl);
    column_.assign(nt_ * std::size_t(nc_.sx), 0.0f);
    // H_format: tal.enums.HFormat; grid formats: tal.enums.GridFormat.
    enum_dataset("H_format", {{"UNKNOWN", 0}, {"T_Sx_Sy", 1}, {"T_Lx_Ly_Sx_Sy", 2}, {"T_Si", 3}, {"T_Li_Si", 4}},
                 ex ? 2 : 1);
    const std::vector<std::pair<const char*, int>> grid = {{"UNKNOWN", 0}, {"N_3", 1}, {"X_Y_3", 2}};
    enum_dataset("sensor_grid_format", grid, 2);
    enum_dataset("laser_grid_format", grid, 2);
    floats("sensor_xyz", {3}, std::vector<double>(nc_.sensor, nc_.sensor + 3));
    floats("laser_xyz", {3}, std::vector<double>(nc_.laser, nc_.laser + 3));
    floats("sensor_grid_xyz", {hsize_t(nc_.sx), hsize_t(nc_.sy), 3}, nc_.sensor_grid);
    floats("sensor_grid_normals", {hsize_t(nc_.sx), hsize_t(nc_.sy), 3}, nc_.sensor_normals);
    floats("laser_grid_xyz", {hsize_t(nc_.lx), hsize_t(nc_.ly), 3}, nc_.laser_grid);
    floats("laser_grid_normals", {hsize_t(nc_.lx), hsize_t(nc_.ly), 3}, nc_.laser_normals);
    floats("delta_t", {}, {meta.binsize_m});
    floats("t_start", {}, {0.0});
    bool_dataset("t_accounts_first_and_last_bounces", nc_.devicelegs);
    static const char* scans[] = {"confocal", "single", "exhaustive"};
    std::string info = "original_format: toftracer\n";
    info += "toftracer_version: '" + meta.version + "'\n";
    info += "scene_file: '" + meta.scene_file + "'\n";
    info += std::string("scan: ") + scans[nc_.scan] + "\n";
    info += "laser_power_W: " + std::to_string(nc_.power) + "\n";
    info += "hidden_sampling: " + std::to_string(nc_.hidden_sampling) + "\n";
    info += "spp: " + std::to_string(meta.spp) + "\n";
    info += "seed: " + std::to_string(meta.seed) + "\n";
    info += "lambda_range_nm: [" + std::to_string(meta.lambda_min_nm) + ", " + std::to_string(meta.lambda_max_nm) + "]\n";
    info += "units: 'H[t]: radiance (W sr^-1 m^-2) leaving the wall point towards the sensor from path lengths "
            "[t_start + t delta_t, t_start + (t + 1) delta_t) m'\n";
    string_dataset("scene_info", info);
  }
  ~NlosWriter() override {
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
    if (dset_ >= 0) h5_.H5Dclose(dset_);
    if (space_ >= 0) h5_.H5Sclose(space_);
    herr_t r = file_ >= 0 ? h5_.H5Fclose(file_) : 0;
    dset_ = space_ = file_ = -1;
    if (r < 0) throw std::runtime_error("cannot write " + out_.path() + ": HDF5 close failed");
  }
  void write_dataset(const char* name, hid_t file_type, hid_t mem_type, const std::vector<hsize_t>& dims, const void* data) {
    hid_t sp = check(dims.empty() ? h5_.H5Screate(H5S_SCALAR) : h5_.H5Screate_simple(int(dims.size()), dims.data(), nullptr),
                     "dataspace");
    hid_t dcpl = check(h5_.H5Pcreate(h5_.H5P_CLS_DATASET_CREATE_ID_g), "property list");
    check(h5_.H5Pset_obj_track_times(dcpl, 0), "track times");
    hid_t d = check(h5_.H5Dcreate2(file_, name, file_type, sp, H5P_DEFAULT, dcpl, H5P_DEFAULT), "dataset");
    h5_.H5Pclose(dcpl);
    herr_t r = h5_.H5Dwrite(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
    h5_.H5Dclose(d);
    h5_.H5Sclose(sp);
    check(r, "write");
  }
  void floats(const char* name, const std::vector<hsize_t>& dims, const std::vector<double>& v) {
    std::vector<float> f(v.begin(), v.end());
    write_dataset(name, h5_.H5T_IEEE_F32LE_g, h5_.H5T_NATIVE_FLOAT_g, dims, f.data());
  }
  void enum_dataset(const char* name, const std::vector<std::pair<const char*, int>>& members, int value) {
    hid_t t = check(h5_.H5Tenum_create(h5_.H5T_NATIVE_INT_g), "enum type");
    for (const auto& [n, v] : members) check(h5_.H5Tenum_insert(t, n, &v), "enum member");
    write_dataset(name, t, t, {1}, &value);
    h5_.H5Tclose(t);
  }
  void bool_dataset(const char* name, bool v) {  // h5py's bool: an enum of int8
    hid_t t = check(h5_.H5Tenum_create(h5_.H5T_NATIVE_SCHAR_g), "enum type");
    const signed char f = 0, tr = 1, val = v ? 1 : 0;
    check(h5_.H5Tenum_insert(t, "FALSE", &f), "enum member");
    check(h5_.H5Tenum_insert(t, "TRUE", &tr), "enum member");
    write_dataset(name, t, t, {}, &val);
    h5_.H5Tclose(t);
  }
  // A variable-length string, as h5py writes a str (read back as bytes,
  // which tal passes to yaml.load; a fixed-length one reads as numpy.bytes_,
  // which yaml's C loader refuses).
  void string_dataset(const char* name, const std::string& v) {
    hid_t t = check(h5_.H5Tcopy(h5_.H5T_C_S1_g), "string type");
    h5_.H5Tset_size(t, H5T_VARIABLE);
    const char* p = v.c_str();
    write_dataset(name, t, t, {}, &p);
    h5_.H5Tclose(t);
  }
  void put(const double* v) override {
    for (std::size_t t = 0; t < nt_; ++t) column_[t * std::size_t(nc_.sx) + x_] = static_cast<float>(v[t]);
    if (++x_ < std::size_t(nc_.sx)) return;
    // Row y_ of the film: sensor row j of laser point l = li + lx lj.
    const std::size_t j = y_ % std::size_t(nc_.sy), l = y_ / std::size_t(nc_.sy);
    std::vector<hsize_t> start = {0}, count = {hsize_t(nt_)};
    if (nc_.scan == NLOS_SCAN_EXHAUSTIVE) {
      start.insert(start.end(), {hsize_t(l % std::size_t(nc_.lx)), hsize_t(l / std::size_t(nc_.lx))});
      count.insert(count.end(), {1, 1});
    }
    start.insert(start.end(), {0, hsize_t(j)});
    count.insert(count.end(), {hsize_t(nc_.sx), 1});
    hid_t mem = check(h5_.H5Screate_simple(int(count.size()), count.data(), nullptr), "memory space");
    check(h5_.H5Sselect_hyperslab(space_, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr), "selection");
    herr_t r = h5_.H5Dwrite(dset_, h5_.H5T_NATIVE_FLOAT_g, mem, space_, H5P_DEFAULT, column_.data());
    h5_.H5Sclose(mem);
    check(r, "write");
    x_ = 0;
    ++y_;
  }
  void finish() override {
    close();
    out_.commit();
  }

  const H5& h5_;
  AtomicFile out_;
  const NlosCapture& nc_;
  std::size_t nt_;
  std::vector<float> column_;
  std::size_t x_ = 0, y_ = 0;
  hid_t file_ = -1, space_ = -1, dset_ = -1;
};

}  // namespace

std::size_t hdf5_writer_bytes(const FilmLayout& layout) {
  // The row of floats, and the library's: the chunk cache (1 MiB, or the
  // chunk when larger) and the filter pipeline's buffers (shuffle, deflate),
  // two chunks. Chunks are about 1 MiB (Hdf5Writer::create) or a row.
  const std::size_t row = std::size_t(layout.xres) * layout.per_pixel() * sizeof(float);
  const std::size_t chunk = std::min<std::size_t>(row, std::size_t(1) << 20);
  return RasterWriter::held_bytes(layout) + row + 3 * chunk;
}

std::unique_ptr<FilmWriter> make_hdf5_writer(const std::string& path, const FilmLayout& layout, const FilmMeta& meta) {
  if (meta.nlos) return std::make_unique<NlosWriter>(path, layout, meta);
  return std::make_unique<Hdf5Writer>(path, layout, meta);
}

}  // namespace tof
