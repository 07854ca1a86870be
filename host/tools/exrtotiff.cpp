// exrtotiff: converts an RGB(A) OpenEXR image (the "image" film's output) into
// an 8- or 16-bit RGB TIFF, the format the batch tool (scripts/autogenerate.py)
// puts into <root>/<name>/images/images/. It replaces the converter that came
// with pbrt-v2 (the original Time-of-Flight Tracer manual, section 4.2).
//
//   exrtotiff [--exposure E] [--gamma G | --srgb] [--16bit] IN.exr OUT.tif[f]
//
// Every pixel value v (linear radiance, per channel) becomes
//   v' = clamp(v * 2^E, 0, 1)       (NaN and negative values become 0)
//   sRGB transfer curve (default) or v'^(1/G) with --gamma G
//   round(v' * 255) or round(v' * 65535) with --16bit.
// Alpha is ignored (the TIFF is RGB, 3 samples per pixel). A luminance-only
// (Y) EXR is read as grey by Imf::RgbaInputFile; R, G, B channels are read
// as 32-bit floats (missing ones are 0). The TIFF covers the EXR's data
// window. The output is written to a temporary file next to OUT and renamed
// into place, so OUT is either the old file or the complete new one.
//
// Exit codes: 0 success, 2 bad arguments or unreadable/invalid input,
// 3 the output could not be written.
#include <CLI/CLI.hpp>
#include <fmt/core.h>

// OpenEXR's Rgba constructor shadows its members; keep -Wshadow quiet for it.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wshadow"
#include <ImfArray.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfRgbaFile.h>
#pragma GCC diagnostic pop
#include <tiffio.h>

#include <algorithm>
#include <cerrno>
#include <cctype>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

namespace {

// An error with the exit code main() should return.
struct ToolError : std::runtime_error {
  int code;
  ToolError(int c, const std::string& msg) : std::runtime_error(msg), code(c) {}
};

struct Options {
  std::string input, output;
  double exposure = 0.0;
  double gamma = 0.0;  // 0: sRGB curve
  bool srgb = false;
  bool sixteen = false;
};

// Linear RGB image, row-major, 3 floats per pixel.
struct Image {
  int width = 0, height = 0;
  std::vector<float> rgb;
};

// Files with R/G/B channels are read with Imf::InputFile into FLOAT slices,
// keeping full float precision (Imf::Rgba is half, too coarse for --16bit);
// missing colour channels read as 0. Luminance(/chroma) files go through
// Imf::RgbaInputFile, which converts them to RGB.
Image read_exr(const std::string& path) {
  try {
    Imf::InputFile file(path.c_str());
    const Imf::Header& header = file.header();
    const Imath::Box2i dw = header.dataWindow();
    const long long w = static_cast<long long>(dw.max.x) - dw.min.x + 1;
    const long long h = static_cast<long long>(dw.max.y) - dw.min.y + 1;
    if (w <= 0 || h <= 0) throw ToolError(2, fmt::format("'{}': empty data window", path));
    if (w > 1000000 || h > 1000000 || w * h > (1LL << 31))
      throw ToolError(2, fmt::format("'{}': image too large ({} x {})", path, w, h));
    Image img;
    img.width = static_cast<int>(w);
    img.height = static_cast<int>(h);
    img.rgb.assign(static_cast<size_t>(w * h * 3), 0.0f);
    const Imf::ChannelList& ch = header.channels();
    const bool has_rgb = ch.findChannel("R") || ch.findChannel("G") || ch.findChannel("B");
    if (has_rgb) {
      // Slice base: the address of pixel (0, 0) in data window coordinates.
      char* base = reinterpret_cast<char*>(img.rgb.data()) -
                   (static_cast<long long>(dw.min.x) + static_cast<long long>(dw.min.y) * w) *
                       static_cast<long long>(3 * sizeof(float));
      Imf::FrameBuffer fb;
      const char* names[3] = {"R", "G", "B"};
      for (int c = 0; c < 3; ++c)
        fb.insert(names[c], Imf::Slice(Imf::FLOAT, base + c * sizeof(float), 3 * sizeof(float),
                                       static_cast<size_t>(3 * sizeof(float) * w), 1, 1, 0.0));
      file.setFrameBuffer(fb);
      file.readPixels(dw.min.y, dw.max.y);
      return img;
    }
    if (!ch.findChannel("Y"))
      throw ToolError(2, fmt::format("'{}': no R, G, B or Y channel", path));
    Imf::RgbaInputFile rgba(path.c_str());
    Imf::Array2D<Imf::Rgba> pixels(h, w);
    rgba.setFrameBuffer(&pixels[0][0] - dw.min.x - dw.min.y * w, 1, static_cast<size_t>(w));
    rgba.readPixels(dw.min.y, dw.max.y);
    for (long long y = 0; y < h; ++y)
      for (long long x = 0; x < w; ++x) {
        const Imf::Rgba& p = pixels[y][x];
        float* o = &img.rgb[static_cast<size_t>((y * w + x) * 3)];
        o[0] = p.r;
        o[1] = p.g;
        o[2] = p.b;
      }
    return img;
  } catch (const ToolError&) {
    throw;
  } catch (const std::exception& e) {
    throw ToolError(2, fmt::format("cannot read EXR '{}': {}", path, e.what()));
  }
}

double srgb_encode(double v) {
  return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
}

// Linear value -> display value in [0, 1].
double tone_map(double v, double scale, double gamma) {
  if (!(v == v)) return 0.0;  // NaN
  v *= scale;
  if (!(v > 0.0)) return 0.0;
  if (v >= 1.0) return 1.0;
  return gamma > 0.0 ? std::pow(v, 1.0 / gamma) : srgb_encode(v);
}

// libtiff reports through handlers; keep the last message for our own error.
std::string g_tiff_error;
void tiff_error_handler(const char* module, const char* fmt_str, va_list ap) {
  char buf[1024];
  std::vsnprintf(buf, sizeof buf, fmt_str, ap);
  g_tiff_error = module ? fmt::format("{}: {}", module, buf) : std::string(buf);
}
void tiff_warning_handler(const char*, const char*, va_list) {}

void write_tiff(const std::string& path, const Image& img, const Options& opt) {
  const double scale = std::exp2(opt.exposure);
  const int bits = opt.sixteen ? 16 : 8;
  const double maxv = opt.sixteen ? 65535.0 : 255.0;

  // Temporary file in the output's directory so that rename() stays atomic.
  const std::string tmp = fmt::format("{}.tmp-{}", path, static_cast<long>(getpid()));
  TIFFSetErrorHandler(tiff_error_handler);
  TIFFSetWarningHandler(tiff_warning_handler);
  TIFF* tif = TIFFOpen(tmp.c_str(), "w");
  if (!tif)
    throw ToolError(3, fmt::format("cannot create '{}': {}", tmp,
                                   g_tiff_error.empty() ? std::strerror(errno) : g_tiff_error));
  bool ok = true;
  ok &= TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(img.width)) == 1;
  ok &= TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<uint32_t>(img.height)) == 1;
  ok &= TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 3) == 1;
  ok &= TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, bits) == 1;
  ok &= TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_UINT) == 1;
  ok &= TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB) == 1;
  ok &= TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG) == 1;
  ok &= TIFFSetField(tif, TIFFTAG_ORIENTATION, ORIENTATION_TOPLEFT) == 1;
  ok &= TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_ADOBE_DEFLATE) == 1;
  ok &= TIFFSetField(tif, TIFFTAG_SOFTWARE, "toftracer exrtotiff") == 1;
  ok &= TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, TIFFDefaultStripSize(tif, 0)) == 1;

  const size_t row_values = static_cast<size_t>(img.width) * 3;
  std::vector<uint8_t> row8(opt.sixteen ? 0 : row_values);
  std::vector<uint16_t> row16(opt.sixteen ? row_values : 0);
  for (int y = 0; ok && y < img.height; ++y) {
    const float* src = &img.rgb[static_cast<size_t>(y) * row_values];
    for (size_t i = 0; i < row_values; ++i) {
      const double q = std::floor(tone_map(src[i], scale, opt.gamma) * maxv + 0.5);
      if (opt.sixteen)
        row16[i] = static_cast<uint16_t>(q);
      else
        row8[i] = static_cast<uint8_t>(q);
    }
    void* buf = opt.sixteen ? static_cast<void*>(row16.data()) : static_cast<void*>(row8.data());
    ok = TIFFWriteScanline(tif, buf, static_cast<uint32_t>(y), 0) == 1;
  }
  if (ok) ok = TIFFWriteDirectory(tif) == 1;
  TIFFClose(tif);
  if (!ok) {
    std::remove(tmp.c_str());
    throw ToolError(3, fmt::format("cannot write '{}': {}", path,
                                   g_tiff_error.empty() ? "libtiff error" : g_tiff_error));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp.c_str());
    throw ToolError(3, fmt::format("cannot rename '{}' to '{}': {}", tmp, path, std::strerror(err)));
  }
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  CLI::App app{
      "Converts an RGB(A) OpenEXR image into an 8-bit (or 16-bit) RGB TIFF.\n"
      "Each value is scaled by 2^exposure, clamped to [0, 1] (NaN and negative -> 0),\n"
      "encoded with the sRGB curve (default) or a power 1/gamma, and quantised.\n"
      "Alpha is dropped. The output is written atomically (temporary file + rename).\n"
      "Exit codes: 0 ok, 2 bad arguments or input, 3 output not writable.",
      "exrtotiff"};
  app.add_option("input", opt.input, "input OpenEXR file (RGB, RGBA or Y)")->required();
  app.add_option("output", opt.output, "output TIFF file (.tif or .tiff)")->required();
  app.add_option("-e,--exposure", opt.exposure, "exposure in stops: values are multiplied by 2^E")
      ->capture_default_str();
  auto* gamma = app.add_option("-g,--gamma", opt.gamma, "encode with v^(1/G) instead of sRGB (G > 0)")
                    ->check(CLI::PositiveNumber);
  auto* srgb = app.add_flag("--srgb", opt.srgb, "encode with the sRGB transfer curve (the default)");
  gamma->excludes(srgb);
  app.add_flag("--16bit", opt.sixteen, "write 16 bits per sample instead of 8");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }
  if (!std::isfinite(opt.exposure)) {
    fmt::print(stderr, "exrtotiff: error: exposure must be finite\n");
    return 2;
  }
  if (opt.srgb) opt.gamma = 0.0;
  {
    // It writes TIFF only: another extension (x.png, x.jpg) is refused
    // rather than given TIFF bytes under a name that says otherwise.
    std::string ext = opt.output.substr(std::min(opt.output.size(), opt.output.find_last_of('.') + 1));
    for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (opt.output.find_last_of('.') == std::string::npos || (ext != "tif" && ext != "tiff")) {
      fmt::print(stderr,
                 "exrtotiff: error: '{}': the output must end in .tif or .tiff (exrtotiff writes TIFF only; the "
                 "image film writes PNG itself: --outfile x.png)\n",
                 opt.output);
      return 2;
    }
  }
  try {
    const Image img = read_exr(opt.input);
    write_tiff(opt.output, img, opt);
  } catch (const ToolError& e) {
    fmt::print(stderr, "exrtotiff: error: {}\n", e.what());
    return e.code;
  } catch (const std::exception& e) {
    fmt::print(stderr, "exrtotiff: error: {}\n", e.what());
    return 2;
  }
  return 0;
}
