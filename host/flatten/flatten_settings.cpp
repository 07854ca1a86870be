// Film, sampler, integrator, renderer and pixel filter settings, with the
// manual's parameter tables and defaults. Every bad value is a SceneError at
// the parameter's place.
#include "film/cwtof.h"
#include "flatten/flat_scene.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <set>
#include <stdexcept>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace tof {

OutputFormat choose_output_format(const FilmSettings& f) {
  std::vector<OutputFormat> ok;
  if (f.kind == FilmKind::Image || f.kind == FilmKind::Gated)
    ok = {OutputFormat::Exr, OutputFormat::Png, OutputFormat::Npy, OutputFormat::Hdf5};
  else if (f.kind == FilmKind::CwTof) ok = {OutputFormat::Exr, OutputFormat::Npy, OutputFormat::Hdf5};
  else if (f.kind == FilmKind::Histogram && f.binsize_m == 0.0) ok = {OutputFormat::Text};
  else ok = {OutputFormat::Text, OutputFormat::Npy, OutputFormat::Hdf5, OutputFormat::Exr};
  auto fmt_ = output_format_of(f.filename);
  // A device node or FIFO (/dev/null, a pipe) is written in place, front to
  // back. Text, .npy and a single .png stream; EXR (its offset table) and
  // HDF5 write out of order, and the gated film's PNGs are one file a gate,
  // so a target that cannot seek (a FIFO, a socket, a terminal) is refused
  // for them here, before rendering.
  std::error_code ec;
  const auto st = std::filesystem::status(f.filename, ec);
  const bool special = !ec && (std::filesystem::is_character_file(st) || std::filesystem::is_fifo(st) ||
                               std::filesystem::is_block_file(st) || std::filesystem::is_socket(st));
  bool seekable = true;
  if (special && (std::filesystem::is_fifo(st) || std::filesystem::is_socket(st))) {
    seekable = false;
  } else if (special) {
    const int fd = ::open(f.filename.c_str(), O_WRONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd >= 0) {
      seekable = ::lseek(fd, 0, SEEK_CUR) >= 0;
      ::close(fd);
    }
  }
  auto streams = [&](OutputFormat o) {
    return o == OutputFormat::Text || o == OutputFormat::Npy || (o == OutputFormat::Png && f.kind != FilmKind::Gated);
  };
  if (!fmt_ && special) {
    // No extension: the film's first format (text for the ToF films, EXR
    // for images), or where that one cannot stream into it, .npy.
    fmt_ = ok.front();
    if (!seekable && !streams(*fmt_) && std::find(ok.begin(), ok.end(), OutputFormat::Npy) != ok.end())
      fmt_ = OutputFormat::Npy;
  }
  if (fmt_ && special && !seekable && !streams(*fmt_) && std::find(ok.begin(), ok.end(), *fmt_) != ok.end()) {
    std::string list;
    for (auto o : ok)
      if (streams(o)) list += std::string(list.empty() ? "" : ", ") + output_format_name(o);
    const std::string why = *fmt_ == OutputFormat::Png ? "this film writes .png as one file per gate"
                                                         : fmt::format("{} output is not written front to back",
                                                                       output_format_name(*fmt_));
    throw std::invalid_argument(fmt::format(
        "\"{}\" is a {} that cannot seek, and {}; film \"{}\" streams {} into it (or write {} to a regular file)",
        f.filename, std::filesystem::is_fifo(st) ? "FIFO" : std::filesystem::is_socket(st) ? "socket" : "device", why,
        f.type_name, list.empty() ? "nothing" : list, output_format_name(*fmt_)));
  }
  if (!fmt_ || std::find(ok.begin(), ok.end(), *fmt_) == ok.end()) {
    std::string list;
    for (auto o : ok) list += std::string(list.empty() ? "" : ", ") + output_format_name(o);
    std::string ext = output_extension(f.filename);
    throw std::invalid_argument(
        fmt::format("\"{}\": {}; film \"{}\"{} writes {}", f.filename,
                    !fmt_ ? (ext.empty() ? std::string("no extension to choose the format by")
                                         : "unknown output extension \"." + ext + "\"")
                          : std::string("this film cannot write ") + output_format_name(*fmt_),
                    f.type_name, f.kind == FilmKind::Histogram && f.binsize_m == 0.0 ? " with binsize 0 (raw records)" : "",
                    list));
  }
  return *fmt_;
}

}  // namespace tof

namespace tof::flatten_detail {
namespace {

[[noreturn]] void bad(const ParamSet& ps, const char* name, const SourceLoc& fallback,
                      const std::string& msg) {
  throw SceneError(ps.loc_of(name, fallback), msg);
}

const Entity& integrator_entity(const SceneDescription& s) {
  if (!s.integrator.type.empty()) return s.integrator;
  return s.surface_integrator;
}

// A file named by a parameter, relative to the folder of the file that names it.
std::string resolve_scene_path(Context&, const std::string& name, const SourceLoc& loc) {
  std::filesystem::path path(name);
  if (path.is_relative() && loc.file && !loc.file->empty()) path = std::filesystem::path(*loc.file).parent_path() / path;
  return path.string();
}

// Film "cwtof" (docs/films.md, "cwtof"): a continuous-wave ToF camera.
// | float[] | frequencies     | (required) | Hz  | modulation frequencies, > 0          |
// | float[] | phases          | 0 pi/2 pi 3pi/2 | rad | sampling phases, 3 or more      |
// | string  | waveform        | sine       |     | sine, square, or a file of samples   |
// | float   | electrons       | 0          | e-  | photo-electrons per unit radiance; 0: no sensor model |
// | float   | ambient         | 0          | W/(sr m^2) | added to every sample          |
// | bool    | shotnoise       | false      |     | Poisson photo-electron counts        |
// | float   | readnoise       | 0          | e-  | Gaussian read noise (rms)            |
// | float   | fullwell        | 0          | e-  | saturation; 0: none                  |
// | integer | adcbits         | 0          |     | quantisation of [0, fullwell]; 0: none |
// | integer | noiseseed       | 0          |     | seed of the sensor noise             |
// | float   | unwraprange     | c/(2 gcd f)| m   | depths the unwrapping searches       |
// | bool    | multipatherror  | false      |     | also write depth - first-hit depth   |
void cwtof_film(Context& c, const Entity& e, FilmSettings& f) {
  const ParamSet& ps = e.params;
  f.frequencies_hz = ps.get_floats("frequencies");
  if (f.frequencies_hz.empty()) bad(ps, "frequencies", e.loc, "film \"cwtof\" needs a non-empty \"float frequencies\" list (Hz)");
  for (double v : f.frequencies_hz)
    if (!(v >= 1.0) || !std::isfinite(v) || v > 1e12)
      bad(ps, "frequencies", e.loc, fmt::format("\"frequencies\" must be in 1 Hz .. 1 THz (got {})", v));
  f.phases_rad = ps.get_floats("phases");
  if (f.phases_rad.empty()) f.phases_rad = {0.0, M_PI / 2, M_PI, 3 * M_PI / 2};
  if (f.phases_rad.size() < 3) bad(ps, "phases", e.loc, "film \"cwtof\" needs 3 or more \"phases\" (the fit has an offset)");
  for (double v : f.phases_rad)
    if (!std::isfinite(v)) bad(ps, "phases", e.loc, "\"phases\" must be finite");
  if (!cwtof_phases_determined(f.phases_rad))
    bad(ps, "phases", e.loc,
        "film \"cwtof\": these \"phases\" do not determine amplitude and phase (they are equal, or pi apart, "
        "modulo 2 pi): use three or more distinct phases, e.g. the default 0 pi/2 pi 3pi/2");
  f.waveform = ps.get_string("waveform", "sine");
  if (f.waveform == "square") {
    // Two square waves correlate to a unit triangle: 1 at 0, -1 at pi;
    // sampled at its corners, so linear interpolation is exact.
    const int n = 1024;
    for (int i = 0; i < n; ++i) f.waveform_table.push_back(1.0 - 4.0 * std::min(i, n - i) / double(n));
  } else if (f.waveform != "sine") {
    std::string path = resolve_scene_path(c, f.waveform, ps.loc_of("waveform", e.loc));
    std::ifstream in(path);
    if (!in) bad(ps, "waveform", e.loc, fmt::format("\"waveform\": cannot read \"{}\" (sine, square, or a file of correlation samples over one period)", path));
    double v;
    while (in >> v) {
      if (!std::isfinite(v)) bad(ps, "waveform", e.loc, fmt::format("\"{}\": a sample is not finite", path));
      f.waveform_table.push_back(v);
    }
    if (!in.eof() || f.waveform_table.size() < 2)
      bad(ps, "waveform", e.loc, fmt::format("\"{}\": needs 2 or more numbers (the correlation over one period from phase 0)", path));
  }
  f.electrons = ps.get_float("electrons", 0.0);
  f.ambient = ps.get_float("ambient", 0.0);
  f.shot_noise = ps.get_bool("shotnoise", false);
  f.read_noise = ps.get_float("readnoise", 0.0);
  f.full_well = ps.get_float("fullwell", 0.0);
  f.adc_bits = ps.get_int("adcbits", 0);
  f.noise_seed = static_cast<std::uint32_t>(ps.get_int("noiseseed", 0));
  if (!(f.electrons >= 0.0)) bad(ps, "electrons", e.loc, "\"electrons\" must be >= 0");
  if (!(f.ambient >= 0.0)) bad(ps, "ambient", e.loc, "\"ambient\" must be >= 0");
  if (!(f.read_noise >= 0.0)) bad(ps, "readnoise", e.loc, "\"readnoise\" must be >= 0");
  if (!(f.full_well >= 0.0)) bad(ps, "fullwell", e.loc, "\"fullwell\" must be >= 0");
  if (f.adc_bits < 0 || f.adc_bits > 24) bad(ps, "adcbits", e.loc, "\"adcbits\" must be in 0..24");
  const bool sensor = f.shot_noise || f.read_noise > 0 || f.full_well > 0 || f.adc_bits > 0;
  if (sensor && f.electrons == 0.0)
    bad(ps, "electrons", e.loc, "the sensor model (shotnoise, readnoise, fullwell, adcbits) needs \"float electrons\" > 0 (photo-electrons per unit radiance)");
  if (f.adc_bits > 0 && f.full_well == 0.0)
    bad(ps, "adcbits", e.loc, "\"adcbits\" quantises [0, fullwell]: set \"float fullwell\" too");
  f.unwrap_range_m = ps.get_float("unwraprange", cwtof_ambiguity_range(f.frequencies_hz));
  if (!(f.unwrap_range_m > 0.0)) bad(ps, "unwraprange", e.loc, "\"unwraprange\" must be > 0");
  const double lam = 299792458.0 / (2.0 * *std::min_element(f.frequencies_hz.begin(), f.frequencies_hz.end()));
  if (f.unwrap_range_m / lam > 65536.0)
    bad(ps, ps.has("unwraprange") ? "unwraprange" : "frequencies", e.loc,
        fmt::format("unwrapping would search {:.3g} wraps of the lowest frequency (range {:.4g} m, c / 2 gcd of the "
                    "frequencies); choose frequencies with a larger common divisor or a smaller \"unwraprange\"",
                    f.unwrap_range_m / lam, f.unwrap_range_m));
  f.multipath_error = ps.get_bool("multipatherror", false);
  f.range_m = 1e30;
}

// Film "gated": one image per gate, the radiance of the paths whose length
// falls in [start, start + width).
// | float[] | gatestart | (required) | m (or ns) | gate openings          |
// | float[] | gatewidth | (required) | m (or ns) | one, or one per gate   |
// | string  | gateunit  | m          |           | m or ns (times c)      |
void gated_film(const Entity& e, FilmSettings& f) {
  const ParamSet& ps = e.params;
  f.gate_start_m = ps.get_floats("gatestart");
  f.gate_width_m = ps.get_floats("gatewidth");
  std::string unit = ps.get_string("gateunit", "m");
  f.image_scale = ps.get_float("scale", 1.0);  // PNG only: v * scale through the sRGB curve
  if (unit != "m" && unit != "ns") bad(ps, "gateunit", e.loc, fmt::format("\"gateunit\" must be \"m\" or \"ns\" (got \"{}\")", unit));
  if (f.gate_start_m.empty()) bad(ps, "gatestart", e.loc, "film \"gated\" needs a non-empty \"float gatestart\" list");
  if (f.gate_width_m.size() == 1) f.gate_width_m.assign(f.gate_start_m.size(), f.gate_width_m[0]);
  if (f.gate_width_m.size() != f.gate_start_m.size())
    bad(ps, "gatewidth", e.loc, fmt::format("\"gatewidth\" needs one value or one per gate ({} gates, {} widths)",
                                            f.gate_start_m.size(), f.gate_width_m.size()));
  if (f.gate_start_m.size() > 4096) bad(ps, "gatestart", e.loc, "at most 4096 gates");
  const double k = unit == "ns" ? 299792458.0 * 1e-9 : 1.0;
  for (std::size_t i = 0; i < f.gate_start_m.size(); ++i) {
    f.gate_start_m[i] *= k;
    f.gate_width_m[i] *= k;
    if (!std::isfinite(f.gate_start_m[i])) bad(ps, "gatestart", e.loc, "\"gatestart\" must be finite");
    if (!(f.gate_width_m[i] > 0.0) || !std::isfinite(f.gate_width_m[i])) bad(ps, "gatewidth", e.loc, "\"gatewidth\" must be > 0");
  }
  f.range_m = 1e30;
}

// Film (manual 4.1):
// | type    | name        | default    | unit | meaning                               |
// | string  | filename    | output.txt | -    | output file (image: output.exr)       |
// | integer | xresolution | 640        | px   |                                       |
// | integer | yresolution | 480        | px   |                                       |
// | float   | minimumL    | 0          | W/(sr m^2) | histogram: bins below are not written |
// | float   | range       | 1          | m    | histogram: path lengths kept          |
// | float   | binsize     | 0.1        | m    | histogram: bin width; 0 = raw records |
// | float[] | frequencies | -          | Hz   | signal                                |
// | float[] | phases      | -          | rad  | signal                                |
void film(Context& c) {
  const Entity& e = c.scene.film;
  FilmSettings& f = c.out.film;
  std::string type = e.type.empty() ? "image" : e.type;
  f.type_name = type;
  if (type == "image" || type == "rgb") f.kind = FilmKind::Image;
  else if (type == "histogram") f.kind = FilmKind::Histogram;
  else if (type == "signal") f.kind = FilmKind::Signal;
  else if (type == "groundtruth") f.kind = FilmKind::GroundTruth;
  else if (type == "cwtof") f.kind = FilmKind::CwTof;
  else if (type == "gated") f.kind = FilmKind::Gated;
  else
    throw SceneError(e.loc, fmt::format("film \"{}\" is not supported; supported: image, histogram, "
                                        "signal, groundtruth, cwtof, gated", type));
  const ParamSet& ps = e.params;
  f.xres = ps.get_int("xresolution", 640);
  f.yres = ps.get_int("yresolution", 480);
  if (f.xres <= 0 || f.xres > 65536) bad(ps, "xresolution", e.loc, fmt::format("\"xresolution\" must be in 1..65536 (got {})", f.xres));
  if (f.yres <= 0 || f.yres > 65536) bad(ps, "yresolution", e.loc, fmt::format("\"yresolution\" must be in 1..65536 (got {})", f.yres));
  // Pixel ids are 32-bit signed on the host and the device.
  if (std::int64_t(f.xres) * f.yres > std::int64_t(kMaxFilmPixels))
    bad(ps, "yresolution", e.loc, fmt::format("the film's {} x {} = {} pixels are more than {} (pixel ids are 32-bit)",
                                              f.xres, f.yres, std::int64_t(f.xres) * f.yres, kMaxFilmPixels));
  const bool exr_default = f.kind == FilmKind::Image || f.kind == FilmKind::CwTof || f.kind == FilmKind::Gated;
  f.filename = ps.get_string("filename", exr_default ? "output.exr" : "output.txt");
  f.filename_loc = ps.loc_of("filename", e.loc);
  auto crop = ps.get_floats("cropwindow");
  if (!crop.empty()) {
    if (crop.size() != 4) bad(ps, "cropwindow", e.loc, "\"cropwindow\" takes 4 values: x0 x1 y0 y1");
    for (int i = 0; i < 4; ++i) f.cropwindow[i] = std::clamp(crop[i], 0.0, 1.0);
    if (f.cropwindow[0] >= f.cropwindow[1] || f.cropwindow[2] >= f.cropwindow[3])
      bad(ps, "cropwindow", e.loc, "\"cropwindow\" is empty");
  }
  if (f.kind == FilmKind::Image) {
    // pbrt's image film options that change nothing here (diagonal is the
    // realistic camera's sensor size)...
    ps.get_bool("writefrequently", false);
    ps.get_bool("premultiplyalpha", true);
    ps.get_float("diagonal", 35.0);
    // ... and pbrt-v3's two that do: RGB scaled on output (L, the radiance a
    // histogram's bins sum to, is not), and samples whose luminance exceeds
    // maxsampleluminance scaled down to it.
    f.image_scale = ps.get_float("scale", 1.0);
    f.max_sample_luminance = ps.get_float("maxsampleluminance", INFINITY);
    if (!(f.max_sample_luminance > 0.0))
      bad(ps, "maxsampleluminance", e.loc, fmt::format("\"maxsampleluminance\" must be > 0 (got {})", f.max_sample_luminance));
  }
  if (f.kind == FilmKind::Histogram) {
    f.minimum_l = ps.has("minL") ? ps.get_float("minL", 0.0) : ps.get_float("minimumL", 0.0);
    const char* range_name = ps.has("maxpathlength") ? "maxpathlength" : "range";
    f.range_m = ps.get_float(range_name, 1.0);
    f.binsize_m = ps.get_float("binsize", 0.1);
    if (!(f.range_m > 0.0)) bad(ps, range_name, e.loc, fmt::format("\"{}\" must be > 0 (got {})", range_name, f.range_m));
    if (f.binsize_m < 0.0) bad(ps, "binsize", e.loc, fmt::format("\"binsize\" must be >= 0 (got {})", f.binsize_m));
    if (f.binsize_m > 0.0 && f.range_m / f.binsize_m > 1e8)
      bad(ps, "binsize", e.loc, fmt::format("range / binsize = {:.3g} bins per pixel is more than 1e8", f.range_m / f.binsize_m));
    if (f.binsize_m > f.range_m)
      bad(ps, "binsize", e.loc, fmt::format("\"binsize\" ({}) is larger than \"{}\" ({}): the film would have no full bin", f.binsize_m, range_name, f.range_m));
  }
  if (f.kind == FilmKind::Signal) {
    f.frequencies_hz = ps.get_floats("frequencies");
    f.phases_rad = ps.get_floats("phases");
    if (f.frequencies_hz.empty()) bad(ps, "frequencies", e.loc, "film \"signal\" needs a non-empty \"float frequencies\" list (Hz)");
    if (f.phases_rad.empty()) bad(ps, "phases", e.loc, "film \"signal\" needs a non-empty \"float phases\" list (radians)");
    for (double v : f.frequencies_hz)
      if (!(v >= 0.0) || !std::isfinite(v)) bad(ps, "frequencies", e.loc, fmt::format("\"frequencies\" must be finite and >= 0 (got {})", v));
    for (double v : f.phases_rad)
      if (!std::isfinite(v)) bad(ps, "phases", e.loc, "\"phases\" must be finite");
    f.range_m = ps.get_float("range", 1e30);
  }
  if (f.kind == FilmKind::CwTof) cwtof_film(c, e, f);
  if (f.kind == FilmKind::Gated) gated_film(e, f);
  if (f.kind == FilmKind::GroundTruth) f.range_m = 1e30;
  if (f.kind == FilmKind::Image) f.range_m = 1e30;
  if (!c.opts.outfile_override.empty()) f.filename = c.opts.outfile_override;
  f.scene_file = c.scene.top_file;
  // The output format is the filename's extension (host/film/output_format.h);
  // one the film cannot write is an error now, before anything renders.
  try {
    f.format = choose_output_format(f);
  } catch (const std::invalid_argument& err) {
    throw SceneError(f.filename_loc, (c.opts.outfile_override.empty() ? "output " : "--outfile ") + std::string(err.what()));
  }
}

// Sampler: pbrt-v2's samplers and the manual's subrange.
// | type      | name         | default | meaning                            |
// | integer   | pixelsamples | 4       | rays per pixel (all but stratified) |
// | integer   | xsamples     | 2       | stratified                          |
// | integer   | ysamples     | 2       | stratified                          |
// | bool      | jitter       | true    | stratified                          |
// | integer[] | xcoordinates | -       | subrange: pixels to sample          |
// | integer[] | ycoordinates | -       | subrange                            |
void sampler(Context& c) {
  const Entity& e = c.scene.sampler;
  SamplerSettings& s = c.out.sampler;
  std::string type = e.type.empty() ? "lowdiscrepancy" : e.type;
  s.type_name = type;
  const ParamSet& ps = e.params;
  if (type == "random") s.kind = SAMPLER_RANDOM;
  else if (type == "stratified") s.kind = SAMPLER_STRATIFIED;
  else if (type == "lowdiscrepancy" || type == "02sequence" || type == "zerotwosequence" || type == "sobol")
    s.kind = SAMPLER_LOWDISCREPANCY;
  else if (type == "halton") s.kind = SAMPLER_HALTON;
  else if (type == "subrange") {
    s.kind = SAMPLER_RANDOM;
    s.subrange = true;
  } else if (type == "bestcandidate" || type == "adaptive" || type == "maxmindist") {
    s.kind = SAMPLER_LOWDISCREPANCY;
    c.out.warnings.push_back(fmt::format("{}: warning: sampler \"{}\" is rendered with the (0,2)-sequence of \"lowdiscrepancy\"", e.loc.str(), type));
    ps.get_int("minsamples", 0);
    ps.get_int("maxsamples", 0);
    ps.get_string("method", "");
  } else {
    throw SceneError(e.loc, fmt::format("sampler \"{}\" is not supported", type));
  }
  if (s.kind == SAMPLER_STRATIFIED) {
    ps.get_bool("jitter", true);
    s.strata_x = ps.get_int("xsamples", 2);
    s.strata_y = ps.get_int("ysamples", 2);
    if (s.strata_x <= 0) bad(ps, "xsamples", e.loc, "\"xsamples\" must be > 0");
    if (s.strata_y <= 0) bad(ps, "ysamples", e.loc, "\"ysamples\" must be > 0");
    const std::int64_t n = std::int64_t(s.strata_x) * s.strata_y;
    if (n > std::int64_t(kMaxSamplesPerPixel))
      bad(ps, "ysamples", e.loc, fmt::format("\"xsamples\" x \"ysamples\" = {} x {} = {} samples per pixel is more than {}",
                                             s.strata_x, s.strata_y, n, kMaxSamplesPerPixel));
    s.spp = static_cast<int>(n);
  } else {
    s.spp = ps.get_int("pixelsamples", 4);
    if (s.spp > kMaxSamplesPerPixel)
      bad(ps, "pixelsamples", e.loc, fmt::format("\"pixelsamples\" must be at most {} (got {})", kMaxSamplesPerPixel, s.spp));
  }
  if (s.spp <= 0) bad(ps, "pixelsamples", e.loc, fmt::format("\"pixelsamples\" must be > 0 (got {})", s.spp));
  if (c.opts.spp_override > 0) s.spp = c.opts.spp_override;

  const FilmSettings& f = c.out.film;
  if (s.subrange) {
    auto xs = ps.get_ints("xcoordinates"), ys = ps.get_ints("ycoordinates");
    if (xs.size() != ys.size())
      bad(ps, "ycoordinates", e.loc, fmt::format("\"xcoordinates\" has {} values but \"ycoordinates\" has {}; they must be equal", xs.size(), ys.size()));
    if (xs.empty()) bad(ps, "xcoordinates", e.loc, "sampler \"subrange\" needs \"xcoordinates\" and \"ycoordinates\"");
    std::set<int> ids;
    for (size_t i = 0; i < xs.size(); ++i) {
      if (xs[i] < 0 || xs[i] >= f.xres || ys[i] < 0 || ys[i] >= f.yres)
        bad(ps, xs[i] < 0 || xs[i] >= f.xres ? "xcoordinates" : "ycoordinates", e.loc,
            fmt::format("pixel ({}, {}) is outside the {}x{} image", xs[i], ys[i], f.xres, f.yres));
      ids.insert(ys[i] * f.xres + xs[i]);
    }
    s.pixels.ids.assign(ids.begin(), ids.end());  // raster order, each once
  } else {
    int x0 = static_cast<int>(std::ceil(f.xres * f.cropwindow[0]));
    int x1 = static_cast<int>(std::ceil(f.xres * f.cropwindow[1]));
    int y0 = static_cast<int>(std::ceil(f.yres * f.cropwindow[2]));
    int y1 = static_cast<int>(std::ceil(f.yres * f.cropwindow[3]));
    s.pixels = PixelList::rectangle(x0, x1, y0, y1, f.xres);
  }
}

// Integrators.
// | type    | name      | default | meaning                                          |
// | float   | lambdamin | 400     | nm, lower end of the band (time-of-flight ones)  |
// | float   | lambdamax | 1000    | nm, upper end                                    |
// | integer | maxdepth  | 5       | see below                                        |
//
// maxdepth, as each syntax's integrator means it (light-sampling vertices):
//   tofpath, tofdirect: maxdepth vertices (tofdirect samples only the first)
//   tofbipath: paths of up to maxdepth surface vertices besides the light
//   point, as tofpath's
//   v2 SurfaceIntegrator "path": maxdepth + 1 (pbrt-v2 breaks after bounce == maxDepth)
//   v3 Integrator "path": maxdepth (pbrt-v3 breaks at bounces >= maxDepth)
//   directlighting, whitted (both): the first hit and the hits of specular
//   chains up to maxdepth vertices (pbrt's ray.depth + 1 < maxDepth recursion)
void integrator(Context& c) {
  const Entity& e = integrator_entity(c.scene);
  IntegratorSettings& it = c.out.integrator;
  std::string type = e.type.empty() ? (c.scene.syntax >= 3 ? "path" : "directlighting") : e.type;
  it.type_name = type;
  const ParamSet& ps = e.params;
  if (type == "tofpath" || type == "pathtof") {
    it.kind = IntegratorKind::Path;
    it.tof = true;
  } else if (type == "tofdirect" || type == "directtof") {
    it.kind = IntegratorKind::Direct;
    it.tof = true;
  } else if (type == "tofbipath" || type == "bdpttof") {
    // Bidirectional path tracing with ToF records (host/render/bdpt.cpp).
    it.kind = IntegratorKind::Path;
    it.tof = true;
    it.bidirectional = true;
  } else if (type == "path") {
    it.kind = IntegratorKind::Path;
  } else if (type == "directlighting" || type == "whitted") {
    it.kind = IntegratorKind::Direct;
    it.light_after_specular = true;
    if (type == "directlighting") ps.get_string("strategy", "all");
    ps.get_int("samples", 1);
  } else if (type == "bdpt" || type == "mlt" || type == "sppm" || type == "volpath" || type == "photonmap" ||
             type == "exphotonmap" || type == "irradiancecache" || type == "igi" || type == "dipolesubsurface") {
    // Other estimators of the same steady-state image: rendered by path
    // tracing, said out loud. Their own parameters are accepted.
    it.kind = IntegratorKind::Path;
    for (const auto& p : ps.params())
      if (p.name != "maxdepth") p.looked_up = true;
    c.out.warnings.push_back(fmt::format("{}: warning: integrator \"{}\" is rendered with \"path\" (the same expected image, different noise)", e.loc.str(), type));
  } else {
    throw SceneError(e.loc, fmt::format("integrator \"{}\" is not supported; supported: tofpath, tofdirect, path, directlighting, whitted (bdpt, mlt, sppm, volpath, photonmap, irradiancecache, igi: rendered with path)", type));
  }
  it.max_depth = ps.get_int("maxdepth", 5);
  const bool v2_directive = c.scene.integrator.type.empty();  // SurfaceIntegrator, not Integrator
  const bool v2_path = type == "path" && v2_directive;  // maxdepth 0: light at the first hit only
  if (it.max_depth < (v2_path ? 0 : 1) || it.max_depth > 1000)
    bad(ps, "maxdepth", e.loc, fmt::format("\"maxdepth\" must be in {}..1000 (got {})", v2_path ? 0 : 1, it.max_depth));
  if (v2_path) it.max_depth += 1;
  it.lambda_min_nm = ps.get_float("lambdamin", 400.0);
  it.lambda_max_nm = ps.get_float("lambdamax", 1000.0);
  if (!(it.lambda_min_nm > 0.0)) bad(ps, "lambdamin", e.loc, fmt::format("\"lambdamin\" must be > 0 nm (got {})", it.lambda_min_nm));
  if (!(it.lambda_max_nm > it.lambda_min_nm))
    bad(ps, "lambdamax", e.loc, fmt::format("\"lambdamax\" ({}) must be greater than \"lambdamin\" ({})", it.lambda_max_nm, it.lambda_min_nm));
  if (c.scene.syntax >= 3) {
    ps.get_float("rrthreshold", 1.0);
    ps.get_string("lightsamplestrategy", "spatial");
    ps.get_ints("pixelbounds");
  }
}

// Renderer: "sampler" (histograms with multipath) or "groundtruth".
void renderer(Context& c) {
  const Entity& e = c.scene.renderer;
  std::string type = e.type.empty() ? "sampler" : e.type;
  c.out.renderer_name = type;
  if (type == "sampler") c.out.renderer = RendererKind::Sampler;
  else if (type == "groundtruth") c.out.renderer = RendererKind::GroundTruth;
  else if (type == "metropolis") {
    c.out.renderer = RendererKind::Sampler;
    for (const auto& p : e.params.params()) p.looked_up = true;
    c.out.warnings.push_back(fmt::format("{}: warning: renderer \"metropolis\" is rendered with \"sampler\" and the scene's integrator (the same expected image)", e.loc.str()));
  } else
    throw SceneError(e.loc, fmt::format("renderer \"{}\" is not supported; supported: sampler, groundtruth", type));
  if (c.out.film.kind == FilmKind::GroundTruth) c.out.renderer = RendererKind::GroundTruth;
  // The ground-truth renderer averages into one (d, L) per pixel.
  if (c.out.renderer == RendererKind::GroundTruth && c.out.film.kind == FilmKind::Histogram)
    c.out.film.kind = FilmKind::GroundTruth, c.out.film.range_m = 1e30;  // no histogram range: d is a mean
  // The ground-truth renderer comes from a Renderer "groundtruth" line or
  // from the film "groundtruth" (then there may be no Renderer line at all).
  if (c.out.renderer == RendererKind::GroundTruth && c.out.integrator.kind != IntegratorKind::Direct)
    c.out.warnings.push_back(fmt::format("{}: warning: the groundtruth renderer is meant for \"tofdirect\"; with \"{}\" its d averages first hits but L holds all bounces",
                                         (e.loc.file ? e.loc : c.scene.film.loc).str(), c.out.integrator.type_name));
  bool tof_film = c.out.film.kind != FilmKind::Image;
  if (tof_film && !c.out.integrator.tof)
    c.out.warnings.push_back(fmt::format("{}: warning: film \"{}\" with the steady-state integrator \"{}\": records carry path lengths all the same",
                                         c.scene.film.loc.str(), c.out.film.type_name, c.out.integrator.type_name));
}

// PixelFilter: pbrt's filters. box (xwidth, ywidth 0.5), gaussian (2, alpha 2),
// mitchell (2, B = C = 1/3), triangle (2), sinc (4, tau 3).
void filter(Context& c) {
  const Entity& e = c.scene.filter;
  FilterSettings& f = c.out.filter;
  std::string type = e.type.empty() ? "box" : e.type;
  f.type = type;
  const ParamSet& ps = e.params;
  double def = 0.5;
  if (type == "gaussian" || type == "mitchell" || type == "triangle") def = 2.0;
  else if (type == "sinc") def = 4.0;
  else if (type != "box")
    throw SceneError(e.loc, fmt::format("pixel filter \"{}\" is not supported; supported: box, gaussian, mitchell, triangle, sinc", type));
  f.xwidth = static_cast<float>(ps.get_float("xwidth", def));
  f.ywidth = static_cast<float>(ps.get_float("ywidth", def));
  if (!(f.xwidth > 0.0f)) bad(ps, "xwidth", e.loc, "\"xwidth\" must be > 0");
  if (!(f.ywidth > 0.0f)) bad(ps, "ywidth", e.loc, "\"ywidth\" must be > 0");
  if (f.xwidth > 16.0f || f.ywidth > 16.0f) bad(ps, "xwidth", e.loc, "filter widths above 16 pixels are not supported");
  if (type == "gaussian") f.alpha = static_cast<float>(ps.get_float("alpha", 2.0));
  if (type == "mitchell") {
    f.b = static_cast<float>(ps.get_float("B", 1.0 / 3.0));
    f.c = static_cast<float>(ps.get_float("C", 1.0 / 3.0));
  }
  if (type == "sinc") f.tau = static_cast<float>(ps.get_float("tau", 3.0));
  if (c.out.film.kind != FilmKind::Image && type != "box")
    c.out.warnings.push_back(fmt::format("{}: warning: time-of-flight films weight each pixel's own samples equally (a 0.5 box); PixelFilter \"{}\" applies to the image film only",
                                         e.loc.str(), type));
}

}  // namespace

void flatten_settings(Context& c) {
  film(c);
  sampler(c);
  integrator(c);
  renderer(c);
  filter(c);
  if (!c.scene.accelerator.type.empty()) {
    // Any accelerator is rendered with the BVH; its parameters change nothing.
    for (const auto& p : c.scene.accelerator.params.params()) p.looked_up = true;
  }
  // Volumes, media and the VolumeIntegrator: flatten_media (flatten_media.cpp).
}

}  // namespace tof::flatten_detail
