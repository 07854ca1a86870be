#include "film/partial_film.h"

#include "film/atomic_file.h"
#include "render/film_output.h"
#include "render/render.h"
#include "render/render_setup.h"

#include <fmt/format.h>
#include <openssl/evp.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <map>
#include <set>
#include <stdexcept>

namespace tof {

namespace {

constexpr char kMagic[8] = {'T', 'O', 'F', 'P', 'A', 'R', 'T', '\0'};
constexpr char kEndMagic[8] = {'T', 'O', 'F', 'E', 'N', 'D', '\0', '\0'};
constexpr std::size_t kChecksumBytes = 32;  // SHA-256

// Little-endian byte strings (x86 and every OpenCL host this runs on).
class Blob {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    b_.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void put_str(const std::string& s) {
    put<std::uint64_t>(s.size());
    b_ += s;
  }
  template <class T>
  void put_vec(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    put<std::uint64_t>(v.size());
    b_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  const std::string& bytes() const { return b_; }

 private:
  std::string b_;
};

class Cursor {
 public:
  Cursor(const std::string& b, const std::string& path) : b_(b), path_(path) {}
  template <class T>
  T get() {
    T v;
    need(sizeof v);
    std::memcpy(&v, b_.data() + at_, sizeof v);
    at_ += sizeof v;
    return v;
  }
  std::string get_str() {
    const auto n = get<std::uint64_t>();
    need(n);
    std::string s = b_.substr(at_, n);
    at_ += n;
    return s;
  }
  template <class T>
  std::vector<T> get_vec() {
    const auto n = get<std::uint64_t>();
    if (n > b_.size() / sizeof(T)) need(b_.size() + 1);
    need(n * sizeof(T));
    std::vector<T> v(n);
    std::memcpy(v.data(), b_.data() + at_, n * sizeof(T));
    at_ += n * sizeof(T);
    return v;
  }

 private:
  void need(std::uint64_t n) const {
    if (n > b_.size() - at_) throw std::invalid_argument(path_ + ": not a partial film (its header is cut short)");
  }
  const std::string& b_;
  const std::string& path_;
  std::size_t at_ = 0;
};

// Every FilmSettings field the output depends on (the filename, its place
// and format are the merge's own). A field added to FilmSettings must be
// added here too, or a merge would silently use its default: the size check
// stops the build until it is.
static_assert(sizeof(FilmSettings) == 624, "FilmSettings changed: serialise the new field in partial_film.cpp");
void put_film(Blob& b, const FilmSettings& f) {
  b.put(static_cast<std::uint32_t>(f.kind));
  b.put_str(f.type_name);
  b.put_str(f.scene_file);
  b.put(f.xres);
  b.put(f.yres);
  for (double c : f.cropwindow) b.put(c);
  b.put(f.image_scale);
  b.put(f.max_sample_luminance);
  b.put(f.minimum_l);
  b.put(f.range_m);
  b.put(f.binsize_m);
  b.put_vec(f.frequencies_hz);
  b.put_vec(f.phases_rad);
  b.put_str(f.waveform);
  b.put_vec(f.waveform_table);
  b.put(f.electrons);
  b.put(f.ambient);
  b.put(f.read_noise);
  b.put(f.full_well);
  b.put(static_cast<std::uint8_t>(f.shot_noise));
  b.put(f.adc_bits);
  b.put(f.noise_seed);
  b.put(f.unwrap_range_m);
  b.put(static_cast<std::uint8_t>(f.multipath_error));
  b.put_vec(f.gate_start_m);
  b.put_vec(f.gate_width_m);
  const NlosCapture& n = f.nlos;  // Camera "nlos": the output's y-tal fields
  b.put(static_cast<std::uint8_t>(n.enabled));
  const std::int32_t ni[] = {n.scan, n.sx, n.sy, n.lx, n.ly, n.devicelegs};
  for (auto v : ni) b.put(v);
  b.put(n.power);
  b.put(n.hidden_sampling);
  for (int k = 0; k < 3; ++k) b.put(n.sensor[k]);
  for (int k = 0; k < 3; ++k) b.put(n.laser[k]);
  b.put_vec(n.sensor_grid);
  b.put_vec(n.sensor_normals);
  b.put_vec(n.laser_grid);
  b.put_vec(n.laser_normals);
}
FilmSettings get_film(Cursor& c) {
  FilmSettings f;
  f.kind = static_cast<FilmKind>(c.get<std::uint32_t>());
  f.type_name = c.get_str();
  f.scene_file = c.get_str();
  f.xres = c.get<int>();
  f.yres = c.get<int>();
  for (double& v : f.cropwindow) v = c.get<double>();
  f.image_scale = c.get<double>();
  f.max_sample_luminance = c.get<double>();
  f.minimum_l = c.get<double>();
  f.range_m = c.get<double>();
  f.binsize_m = c.get<double>();
  f.frequencies_hz = c.get_vec<double>();
  f.phases_rad = c.get_vec<double>();
  f.waveform = c.get_str();
  f.waveform_table = c.get_vec<double>();
  f.electrons = c.get<double>();
  f.ambient = c.get<double>();
  f.read_noise = c.get<double>();
  f.full_well = c.get<double>();
  f.shot_noise = c.get<std::uint8_t>() != 0;
  f.adc_bits = c.get<int>();
  f.noise_seed = c.get<std::uint32_t>();
  f.unwrap_range_m = c.get<double>();
  f.multipath_error = c.get<std::uint8_t>() != 0;
  f.gate_start_m = c.get_vec<double>();
  f.gate_width_m = c.get_vec<double>();
  NlosCapture& n = f.nlos;
  n.enabled = c.get<std::uint8_t>() != 0;
  n.scan = c.get<std::int32_t>();
  n.sx = c.get<std::int32_t>();
  n.sy = c.get<std::int32_t>();
  n.lx = c.get<std::int32_t>();
  n.ly = c.get<std::int32_t>();
  n.devicelegs = c.get<std::int32_t>() != 0;
  n.power = c.get<double>();
  n.hidden_sampling = c.get<double>();
  for (int k = 0; k < 3; ++k) n.sensor[k] = c.get<double>();
  for (int k = 0; k < 3; ++k) n.laser[k] = c.get<double>();
  n.sensor_grid = c.get_vec<double>();
  n.sensor_normals = c.get_vec<double>();
  n.laser_grid = c.get_vec<double>();
  n.laser_normals = c.get_vec<double>();
  return f;
}

void put_pixels(Blob& b, const PixelList& p) {
  b.put(static_cast<std::uint8_t>(p.rect));
  b.put(p.x0);
  b.put(p.x1);
  b.put(p.y0);
  b.put(p.y1);
  b.put(p.xres);
  b.put_vec(p.ids);
}
PixelList get_pixels(Cursor& c) {
  PixelList p;
  p.rect = c.get<std::uint8_t>() != 0;
  p.x0 = c.get<int>();
  p.x1 = c.get<int>();
  p.y0 = c.get<int>();
  p.y1 = c.get<int>();
  p.xres = c.get<int>();
  p.ids = c.get_vec<int>();
  return p;
}

// The output block: what the merge needs to write the film as the render would.
void put_output(Blob& b, const PartialInfo& i) {
  put_film(b, i.film);
  b.put(i.lambda_min_nm);
  b.put(i.lambda_max_nm);
  put_pixels(b, i.sampled);
}

std::string header_bytes(const PartialInfo& i) {
  Blob b;
  b.put_str(i.version);
  b.put_str(i.device);
  b.put_str(i.kernel);
  b.put(static_cast<std::uint32_t>(i.kind));
  b.put(static_cast<std::uint8_t>(i.binned));
  b.put(static_cast<std::uint8_t>(i.raw));
  b.put(i.xres);
  b.put(i.yres);
  b.put(i.spp);
  b.put(i.seed);
  b.put(i.samples.begin);
  b.put(i.samples.end);
  b.put(i.pixels.begin);
  b.put(i.pixels.end);
  b.put(i.values);
  b.put(static_cast<std::uint8_t>(i.outside_lower_bound));
  put_output(b, i);
  return b.bytes();
}

}  // namespace

namespace detail {

class Sha256 {
 public:
  Sha256() : ctx_(EVP_MD_CTX_new()) {
    if (!ctx_ || EVP_DigestInit_ex(ctx_, EVP_sha256(), nullptr) != 1) throw std::runtime_error("SHA-256 unavailable");
  }
  ~Sha256() { EVP_MD_CTX_free(ctx_); }
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void add(const void* p, std::size_t n) {
    // Each piece is prefixed by its length, so concatenations cannot alias.
    const std::uint64_t len = n;
    EVP_DigestUpdate(ctx_, &len, sizeof len);
    if (n) EVP_DigestUpdate(ctx_, p, n);
  }
  template <class T>
  void add_vec(const std::vector<T>& v) {
    add(v.data(), v.size() * sizeof(T));
  }
  void add_str(const std::string& s) { add(s.data(), s.size()); }
  // The bytes alone (a file's checksum).
  void update(const void* p, std::size_t n) {
    if (n) EVP_DigestUpdate(ctx_, p, n);
  }
  Fingerprint done() {
    Fingerprint f{};
    unsigned int n = 0;
    EVP_DigestFinal_ex(ctx_, f.data(), &n);
    return f;
  }

 private:
  EVP_MD_CTX* ctx_;
};

}  // namespace detail

namespace {

using detail::Sha256;

std::FILE* open_read(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw std::invalid_argument(path + ": cannot open: " + std::strerror(errno));
  return f;
}

struct FileCloser {
  void operator()(std::FILE* f) const {
    if (f) std::fclose(f);
  }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

// Reads n bytes or fails with a message naming the file.
void read_exact(std::FILE* f, void* p, std::size_t n, const std::string& path) {
  if (n && std::fread(p, 1, n, f) != n)
    throw std::invalid_argument(path + ": the partial film is cut short (an interrupted copy?)");
}

PartialInfo read_header(std::FILE* f, const std::string& path) {
  char magic[8];
  if (std::fread(magic, 1, 8, f) != 8 || std::memcmp(magic, kMagic, 8) != 0)
    throw std::invalid_argument(path + ": not a partial film (toftracer --samples/--pixels writes them)");
  std::uint32_t version = 0;
  read_exact(f, &version, 4, path);
  if (version != kPartialVersion)
    throw std::invalid_argument(fmt::format(
        "{}: partial film format version {}, this toftracer reads version {}{}: render the part again with this "
        "toftracer",
        path, version, kPartialVersion, version < 2 ? " (from version 2 on a part carries a checksum of its data)" : ""));
  PartialInfo i;
  read_exact(f, i.fingerprint.data(), i.fingerprint.size(), path);
  std::uint64_t n = 0;
  read_exact(f, &n, 8, path);
  if (n > (std::uint64_t(1) << 32)) throw std::invalid_argument(path + ": not a partial film (header size " + std::to_string(n) + ")");
  std::string bytes(n, '\0');
  read_exact(f, bytes.data(), n, path);
  Cursor c(bytes, path);
  i.version = c.get_str();
  i.device = c.get_str();
  i.kernel = c.get_str();
  i.kind = static_cast<FilmKind>(c.get<std::uint32_t>());
  i.binned = c.get<std::uint8_t>() != 0;
  i.raw = c.get<std::uint8_t>() != 0;
  i.xres = c.get<int>();
  i.yres = c.get<int>();
  i.spp = c.get<std::uint32_t>();
  i.seed = c.get<std::uint32_t>();
  i.samples.begin = c.get<std::uint64_t>();
  i.samples.end = c.get<std::uint64_t>();
  i.pixels.begin = c.get<std::uint64_t>();
  i.pixels.end = c.get<std::uint64_t>();
  i.values = c.get<std::uint64_t>();
  i.outside_lower_bound = c.get<std::uint8_t>() != 0;
  i.film = get_film(c);
  i.lambda_min_nm = c.get<double>();
  i.lambda_max_nm = c.get<double>();
  i.sampled = get_pixels(c);
  return i;
}

}  // namespace

IndexRange parse_index_range(const std::string& text, const char* what, std::uint64_t limit) {
  const auto colon = text.find(':');
  auto number = [&](const std::string& s, std::uint64_t& v) {
    if (s.empty() || s.size() > 19 || s.find_first_not_of("0123456789") != std::string::npos) return false;
    v = std::stoull(s);
    return true;
  };
  IndexRange r;
  if (colon == std::string::npos || !number(text.substr(0, colon), r.begin) || !number(text.substr(colon + 1), r.end))
    throw std::invalid_argument(fmt::format("{} \"{}\": expected A:B, two whole numbers (the range [A, B))", what, text));
  if (!(r.begin < r.end) || r.end > limit)
    throw std::invalid_argument(
        fmt::format("{} {}: the range [A, B) must satisfy 0 <= A < B <= {}", what, text, limit));
  return r;
}

std::string fingerprint_hex(const Fingerprint& f) {
  std::string s;
  for (auto b : f) s += fmt::format("{:02x}", b);
  return s;
}

Fingerprint render_fingerprint(const FlatScene& scene, const RenderOptions& opts, bool fp64, const std::string& kernel) {
  Sha256 h;
  h.add_str(TOF_VERSION);
  h.add(&kPartialVersion, sizeof kPartialVersion);
  const std::uint8_t prec = fp64;
  h.add(&prec, 1);
  // The lanes kernel's records agree with the per-path kernels' to rounding,
  // not bit for bit (README, --schedule): parts of either kind do not sum to
  // one render.
  h.add_str(kernel);
  // The device buffers (render_setup::upload_scene).
  h.add_vec(scene.bvh_cells);
  h.add_vec(scene.prims);
  h.add_vec(scene.positions);
  h.add_vec(scene.normals);
  h.add_vec(scene.uvs);
  h.add_vec(scene.tris);
  h.add_vec(scene.quadrics);
  h.add_vec(scene.surfaces);
  h.add_vec(scene.materials);
  h.add_vec(scene.spectra);
  h.add_vec(scene.lights);
  h.add_vec(scene.light_cdf);
  h.add_vec(scene.light_data);
  h.add_vec(scene.tex_nodes);
  h.add_vec(scene.tex_data);
  h.add_vec(scene.mat_tex);
  // The per-render constants (camera, sampler, seed, spp, depth, range, ...).
  RenderStats dummy;
  const RenderParams rp = render_setup::base_params(scene, opts, 0, dummy);
  h.add(&rp, sizeof rp);
  for (const auto& d : scene.features.defines()) h.add_str(d);
  const IntegratorSettings& in = scene.integrator;
  const std::int32_t integ[] = {static_cast<std::int32_t>(in.kind), in.tof, in.max_depth, in.light_after_specular,
                                in.bidirectional, in.rr_start_depth, static_cast<std::int32_t>(scene.renderer),
                                in.optical_length};
  h.add(integ, sizeof integ);
  const double lam[] = {in.lambda_min_nm, in.lambda_max_nm};
  h.add(lam, sizeof lam);
  const FilterSettings& fs = scene.filter;
  h.add_str(fs.type);
  const float fl[] = {fs.xwidth, fs.ywidth, fs.alpha, fs.b, fs.c, fs.tau};
  h.add(fl, sizeof fl);
  Blob film;
  put_film(film, scene.film);
  put_pixels(film, scene.sampler.pixels);
  h.add_str(film.bytes());
  return h.done();
}

PartialWriter::PartialWriter(const std::string& path, const PartialInfo& info, const FlatScene& scene)
    : out_(std::make_unique<AtomicFile>(path)), hash_(std::make_unique<Sha256>()), info_(info) {
  (void)scene;
  const std::string header = header_bytes(info_);
  put(kMagic, 8);
  put(&kPartialVersion, 4);
  put(info_.fingerprint.data(), info_.fingerprint.size());
  const std::uint64_t n = header.size();
  put(&n, 8);
  put(header.data(), header.size());
}

PartialWriter::~PartialWriter() = default;

void PartialWriter::put(const void* p, std::size_t n) {
  if (n && std::fwrite(p, 1, n, out_->file()) != n)
    throw std::runtime_error("write failed: " + out_->path() + ": " + std::strerror(errno));
  hash_->update(p, n);
}

void PartialWriter::pixel(std::uint32_t id, const fx::Int* values, const fx::Int* outside) {
  put(&id, 4);
  for (std::uint64_t k = 0; k < info_.values; ++k) {
    const std::uint64_t w[2] = {fx::low_word(values[k]), fx::high_word(values[k])};
    put(w, 16);
  }
  if (info_.binned) {
    const std::uint64_t w[2] = {fx::low_word(*outside), fx::high_word(*outside)};
    put(w, 16);
  }
  ++stored_;
}

void PartialWriter::raw_pixel(std::uint32_t id, const std::vector<std::pair<float, float>>& records) {
  put(&id, 4);
  const std::uint32_t n = static_cast<std::uint32_t>(records.size());
  put(&n, 4);
  for (const auto& [len, val] : records) {
    const float r[2] = {len, val};
    put(r, 8);
  }
  ++stored_;
}

void PartialWriter::commit() {
  put(kEndMagic, 8);
  put(&stored_, 8);
  // The checksum of every byte before it.
  const Fingerprint sum = hash_->done();
  if (std::fwrite(sum.data(), 1, sum.size(), out_->file()) != sum.size())
    throw std::runtime_error("write failed: " + out_->path() + ": " + std::strerror(errno));
  out_->commit();
}

PartialInfo read_partial_info(const std::string& path) {
  File f(open_read(path));
  PartialInfo i = read_header(f.get(), path);
  // The trailer: the stored pixel count (and proof the file is whole), then
  // the checksum (verify_partial_checksum).
  if (std::fseek(f.get(), -std::int64_t(16 + kChecksumBytes), SEEK_END) != 0)
    throw std::invalid_argument(path + ": the partial film is cut short");
  char end[8];
  read_exact(f.get(), end, 8, path);
  if (std::memcmp(end, kEndMagic, 8) != 0)
    throw std::invalid_argument(path + ": the partial film is cut short (no end marker; an interrupted copy?)");
  read_exact(f.get(), &i.stored, 8, path);
  return i;
}

void verify_partial_checksum(const std::string& path) {
  File f(open_read(path));
  if (std::fseek(f.get(), 0, SEEK_END) != 0) throw std::invalid_argument(path + ": cannot seek: " + std::strerror(errno));
  const long size = std::ftell(f.get());
  if (size < long(kChecksumBytes)) throw std::invalid_argument(path + ": the partial film is cut short");
  std::rewind(f.get());
  Sha256 h;
  std::vector<char> buf(std::size_t(1) << 20);
  for (long left = size - long(kChecksumBytes); left > 0;) {
    const std::size_t n = std::size_t(std::min<long>(left, long(buf.size())));
    read_exact(f.get(), buf.data(), n, path);
    h.update(buf.data(), n);
    left -= long(n);
  }
  Fingerprint stored{};
  read_exact(f.get(), stored.data(), stored.size(), path);
  if (h.done() != stored)
    throw std::invalid_argument(path + ": the partial film's data does not match its checksum (SHA-256): the file is "
                                       "damaged; copy or render the part again");
}

namespace {

// A part being read pixel by pixel, in raster order.
struct PartReader {
  std::string path;
  PartialInfo info;
  File file;
  std::uint64_t read = 0;
  std::uint32_t next_id = 0;
  bool have_next = false;
  void open() {
    file.reset(open_read(path));
    read_header(file.get(), path);
    advance();
  }
  void advance() {
    have_next = read < info.stored;
    if (have_next) read_exact(file.get(), &next_id, 4, path);
  }
  void values(std::vector<fx::Int>& out, std::size_t n) {
    out.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      std::uint64_t w[2];
      read_exact(file.get(), w, 16, path);
      out[k] = fx::from_words(w[0], w[1]);
    }
    ++read;
    advance();
  }
  void records(std::vector<std::pair<float, float>>& out) {
    std::uint32_t n = 0;
    read_exact(file.get(), &n, 4, path);
    for (std::uint32_t k = 0; k < n; ++k) {
      float r[2];
      read_exact(file.get(), r, 8, path);
      out.push_back({r[0], r[1]});
    }
    ++read;
    advance();
  }
};

std::string range_text(const IndexRange& r) { return fmt::format("[{}, {})", r.begin, r.end); }

// Exact cover of [0, spp) x [0, npix) by the parts' rectangles: on the grid
// of their breakpoints, every cell in exactly one part.
void check_cover(const std::vector<PartReader>& parts, std::uint64_t spp, std::uint64_t npix) {
  std::set<std::uint64_t> sb{0, spp}, pb{0, npix};
  for (const auto& p : parts) {
    sb.insert(p.info.samples.begin);
    sb.insert(p.info.samples.end);
    pb.insert(p.info.pixels.begin);
    pb.insert(p.info.pixels.end);
  }
  const std::vector<std::uint64_t> s(sb.begin(), sb.end()), q(pb.begin(), pb.end());
  if ((s.size() - 1) * (q.size() - 1) > (std::size_t(1) << 26))
    throw std::invalid_argument("merge: too many distinct ranges to check (more than 2^26 cells)");
  std::vector<int> owner((s.size() - 1) * (q.size() - 1), -1);
  for (std::size_t k = 0; k < parts.size(); ++k) {
    const auto& in = parts[k].info;
    const std::size_t s0 = std::lower_bound(s.begin(), s.end(), in.samples.begin) - s.begin();
    const std::size_t s1 = std::lower_bound(s.begin(), s.end(), in.samples.end) - s.begin();
    const std::size_t q0 = std::lower_bound(q.begin(), q.end(), in.pixels.begin) - q.begin();
    const std::size_t q1 = std::lower_bound(q.begin(), q.end(), in.pixels.end) - q.begin();
    for (std::size_t i = s0; i < s1; ++i)
      for (std::size_t j = q0; j < q1; ++j) {
        int& o = owner[i * (q.size() - 1) + j];
        if (o >= 0)
          throw std::invalid_argument(fmt::format(
              "merge: {} and {} overlap: both hold samples {} of the pixels {} (each sample of each pixel must be in "
              "exactly one part)",
              parts[std::size_t(o)].path, parts[k].path, range_text({s[i], s[i + 1]}), range_text({q[j], q[j + 1]})));
        o = int(k);
      }
  }
  for (std::size_t i = 0; i + 1 < s.size(); ++i)
    for (std::size_t j = 0; j + 1 < q.size(); ++j)
      if (owner[i * (q.size() - 1) + j] < 0)
        throw std::invalid_argument(fmt::format(
            "merge: a gap: no part holds samples {} of the pixels {} (raster ids y * xres + x); the render has {} "
            "samples per pixel and {} pixels",
            range_text({s[i], s[i + 1]}), range_text({q[j], q[j + 1]}), spp, npix));
}

}  // namespace

MergeStats merge_partials(const std::string& out, const std::vector<std::string>& paths) {
  if (paths.empty()) throw std::invalid_argument("merge: no partial films given");
  std::vector<PartReader> parts(paths.size());
  for (std::size_t k = 0; k < paths.size(); ++k) {
    parts[k].path = paths[k];
    parts[k].info = read_partial_info(paths[k]);
  }
  // One render: the same fingerprint (the readable fields first, for a
  // message that says what differs).
  const PartialInfo& a = parts[0].info;
  for (const auto& p : parts) {
    const PartialInfo& b = p.info;
    auto differ = [&](const std::string& what) {
      throw std::invalid_argument(fmt::format("merge: {} and {} are not parts of one render: {}", parts[0].path, p.path, what));
    };
    if (b.version != a.version) differ(fmt::format("rendered by toftracer {} and {}", a.version, b.version));
    if (b.kind != a.kind) differ(fmt::format("{} film and {} film", film_kind_name(a.kind), film_kind_name(b.kind)));
    if (b.xres != a.xres || b.yres != a.yres)
      differ(fmt::format("films of {} x {} and {} x {} pixels", a.xres, a.yres, b.xres, b.yres));
    if (b.spp != a.spp) differ(fmt::format("{} and {} samples per pixel", a.spp, b.spp));
    if (b.seed != a.seed) differ(fmt::format("seeds {} and {}", a.seed, b.seed));
    if (b.film.scene_file != a.film.scene_file)
      differ(fmt::format("scene files \"{}\" and \"{}\" (the path as given goes into the output's metadata: render "
                         "every part with the same scene path)",
                         a.film.scene_file, b.film.scene_file));
    if (b.kernel != a.kernel) {
      auto name = [](const std::string& k) {
        return k == "lanes" ? std::string("the lanes kernel (--schedule lanes)")
                            : std::string("the per-path kernels (--schedule fused or wavefront)");
      };
      differ(fmt::format("rendered by {} and by {}, whose results agree to rounding, not bit for bit: render every "
                         "part with the same --schedule",
                         name(a.kernel), name(b.kernel)));
    }
    if (b.fingerprint != a.fingerprint)
      differ(fmt::format("different scenes, film or integrator settings (fingerprints {}... and {}...)",
                         fingerprint_hex(a.fingerprint).substr(0, 16), fingerprint_hex(b.fingerprint).substr(0, 16)));
  }
  const std::uint64_t npix = std::uint64_t(a.xres) * std::uint64_t(a.yres);
  check_cover(parts, a.spp, npix);
  // Every byte as it was written, before anything is added or the output opened.
  for (const auto& p : parts) verify_partial_checksum(p.path);

  // The output, as the render's FilmOutput writes it.
  FlatScene scene;
  scene.film = a.film;
  scene.film.filename = out;
  scene.integrator.lambda_min_nm = a.lambda_min_nm;
  scene.integrator.lambda_max_nm = a.lambda_max_nm;
  scene.sampler.pixels = a.sampled;
  scene.sampler.spp = int(a.spp);
  try {
    scene.film.format = choose_output_format(scene.film);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("merge -o ") + e.what());
  }
  std::string why;
  if (!can_write_file(out, &why)) throw std::runtime_error(fmt::format("merge: cannot write \"{}\": {}", out, why));
  render_setup::FilmPlan plan;
  plan.spp = a.spp;
  plan.film = make_film(scene);
  RenderStats stats;
  FilmOutput fo(scene, plan, stats, a.seed);

  // Pixel intervals between the parts' pixel breakpoints; in each, the parts
  // that cover it, in sample order, are read in lockstep.
  std::set<std::uint64_t> pb{0, npix};
  for (const auto& p : parts) {
    pb.insert(p.info.pixels.begin);
    pb.insert(p.info.pixels.end);
  }
  for (auto& p : parts) p.open();
  const std::size_t nval = a.values;
  TileAcc tile;
  std::vector<std::vector<std::pair<float, float>>> raw;
  PixelList ids;  // the tile's raster ids
  std::vector<fx::Int> vals;
  const std::size_t tile_max = std::max<std::size_t>(1, (std::size_t(64) << 20) / (16 * (nval + 1)));
  auto flush = [&] {
    if (ids.ids.empty()) return;
    FilmOutput::RawTile rt;
    rt.records = std::move(raw);
    raw.clear();
    fo.end_tile(ids, 0, ids.ids.size(), tile, a.raw ? &rt : nullptr);
    ids.ids.clear();
    tile = {};
  };
  MergeStats ms;
  ms.parts = parts.size();
  const std::vector<std::uint64_t> q(pb.begin(), pb.end());
  for (std::size_t j = 0; j + 1 < q.size(); ++j) {
    std::vector<PartReader*> cover;
    for (auto& p : parts)
      if (p.info.pixels.begin <= q[j] && p.info.pixels.end >= q[j + 1]) cover.push_back(&p);
    std::sort(cover.begin(), cover.end(),
              [](const PartReader* x, const PartReader* y) { return x->info.samples.begin < y->info.samples.begin; });
    for (;;) {
      // The next pixel of this interval: every covering part must hold it.
      PartReader* first = cover.front();
      const bool more = first->have_next && first->next_id < q[j + 1];
      for (PartReader* p : cover)
        if ((p->have_next && p->next_id < q[j + 1]) != more || (more && p->next_id != first->next_id))
          throw std::invalid_argument(fmt::format("merge: {} and {} hold different pixels of {} (damaged parts?)",
                                                  first->path, p->path, range_text({q[j], q[j + 1]})));
      if (!more) break;
      const std::uint32_t id = first->next_id;
      if (id < q[j]) throw std::invalid_argument(first->path + ": pixels out of raster order (a damaged part?)");
      if (a.raw) {
        raw.emplace_back();
        for (PartReader* p : cover) p->records(raw.back());
        ids.ids.push_back(int(id));
      } else {
        std::vector<fx::Int> sum(nval + (a.binned ? 1 : 0), 0);
        for (PartReader* p : cover) {
          p->values(vals, sum.size());
          for (std::size_t k = 0; k < sum.size(); ++k)
            if (!fx::add(sum[k], vals[k]))
              throw std::runtime_error("merge: the sum of the parts leaves the range of the exact accumulators at "
                                       "pixel " + std::to_string(id));
        }
        tile.acc.insert(tile.acc.end(), sum.begin(), sum.begin() + std::ptrdiff_t(nval));
        if (a.binned) tile.outside.push_back(sum[nval]);
        ids.ids.push_back(int(id));
      }
      ++ms.pixels;
      if (ids.ids.size() >= tile_max) flush();
    }
  }
  for (const auto& p : parts)
    if (p.read != p.info.stored || p.have_next)
      throw std::invalid_argument(p.path + ": holds pixels outside its range (a damaged part?)");
  flush();
  fo.finish();
  ms.energy_total = stats.energy_total;
  ms.energy_outside = stats.energy_outside;
  ms.outside_is_lower_bound = a.outside_lower_bound;
  ms.range_m = a.film.range_m;
  return ms;
}

}  // namespace tof
