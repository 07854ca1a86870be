#include "image/image_io.h"

#include <ImfArray.h>
#include <ImfRgbaFile.h>
#include <png.h>

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <sstream>

namespace tof {
namespace {

constexpr int kMaxDim = 1 << 15;

std::string lower_ext(const std::string& path) {
  auto dot = path.find_last_of('.');
  std::string e = dot == std::string::npos ? "" : path.substr(dot + 1);
  for (auto& ch : e) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return e;
}

std::vector<unsigned char> slurp(const std::string& path, const SourceLoc& loc) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw SceneError(loc, fmt::format("cannot open image \"{}\": {}", path, std::strerror(errno)));
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(f), {});
}

void check_dims(long w, long h, const std::string& path, const SourceLoc& loc) {
  if (w <= 0 || h <= 0 || w > kMaxDim || h > kMaxDim)
    throw SceneError(loc, fmt::format("image \"{}\" has an invalid size {}x{}", path, w, h));
}

ImageRGB read_exr(const std::string& path, const SourceLoc& loc) {
  try {
    Imf::RgbaInputFile file(path.c_str());
    Imath::Box2i dw = file.dataWindow();
    long w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    check_dims(w, h, path, loc);
    Imf::Array2D<Imf::Rgba> px(h, w);
    file.setFrameBuffer(&px[0][0] - dw.min.x - dw.min.y * w, 1, static_cast<size_t>(w));
    file.readPixels(dw.min.y, dw.max.y);
    ImageRGB im;
    im.width = static_cast<int>(w);
    im.height = static_cast<int>(h);
    im.rgb.resize(static_cast<size_t>(w * h * 3));
    for (long y = 0; y < h; ++y)
      for (long x = 0; x < w; ++x) {
        const Imf::Rgba& p = px[y][x];
        float* o = &im.rgb[static_cast<size_t>((y * w + x) * 3)];
        o[0] = p.r;
        o[1] = p.g;
        o[2] = p.b;
      }
    return im;
  } catch (const SceneError&) {
    throw;
  } catch (const std::exception& e) {
    throw SceneError(loc, fmt::format("cannot read EXR image \"{}\": {}", path, e.what()));
  }
}

ImageRGB read_png(const std::string& path, const SourceLoc& loc) {
  std::vector<unsigned char> data = slurp(path, loc);
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&img, data.data(), data.size()))
    throw SceneError(loc, fmt::format("cannot read PNG image \"{}\": {}", path, img.message));
  check_dims(static_cast<long>(img.width), static_cast<long>(img.height), path, loc);
  img.format = PNG_FORMAT_RGB;
  std::vector<unsigned char> buf(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, buf.data(), 0, nullptr)) {
    std::string msg = img.message;
    png_image_free(&img);
    throw SceneError(loc, fmt::format("cannot read PNG image \"{}\": {}", path, msg));
  }
  ImageRGB im;
  im.width = static_cast<int>(img.width);
  im.height = static_cast<int>(img.height);
  im.eight_bit = true;
  im.rgb.resize(buf.size());
  for (size_t i = 0; i < buf.size(); ++i) im.rgb[i] = buf[i] / 255.0f;
  return im;
}

// TGA: types 2 (true colour), 3 (grey), 10 and 11 (their RLE forms); 8, 24
// or 32 bits per pixel; either vertical origin.
ImageRGB read_tga(const std::string& path, const SourceLoc& loc) {
  std::vector<unsigned char> d = slurp(path, loc);
  auto bad = [&](const char* why) {
    return SceneError(loc, fmt::format("cannot read TGA image \"{}\": {}", path, why));
  };
  if (d.size() < 18) throw bad("file too short for a TGA header");
  int id_len = d[0], cmap_type = d[1], type = d[2];
  int w = d[12] | (d[13] << 8), h = d[14] | (d[15] << 8), bpp = d[16], desc = d[17];
  if (cmap_type != 0) throw bad("colour-mapped TGA files are not supported");
  bool rle = type == 10 || type == 11, grey = type == 3 || type == 11;
  if (!(type == 2 || type == 3 || rle)) throw bad("unsupported TGA image type");
  int bytes = bpp / 8;
  if (grey ? bpp != 8 : (bpp != 24 && bpp != 32)) throw bad("unsupported bits per pixel");
  check_dims(w, h, path, loc);
  size_t pos = 18 + static_cast<size_t>(id_len);
  size_t n = static_cast<size_t>(w) * static_cast<size_t>(h);
  std::vector<unsigned char> px(n * static_cast<size_t>(bytes));
  if (!rle) {
    if (d.size() < pos + px.size()) throw bad("truncated pixel data");
    std::memcpy(px.data(), &d[pos], px.size());
  } else {
    size_t out = 0;
    while (out < n) {
      if (pos >= d.size()) throw bad("truncated RLE data");
      int hdr = d[pos++];
      size_t count = static_cast<size_t>((hdr & 0x7f) + 1);
      if (out + count > n) throw bad("RLE packet runs past the image");
      if (hdr & 0x80) {
        if (pos + static_cast<size_t>(bytes) > d.size()) throw bad("truncated RLE data");
        for (size_t k = 0; k < count; ++k)
          std::memcpy(&px[(out + k) * static_cast<size_t>(bytes)], &d[pos], static_cast<size_t>(bytes));
        pos += static_cast<size_t>(bytes);
      } else {
        size_t len = count * static_cast<size_t>(bytes);
        if (pos + len > d.size()) throw bad("truncated RLE data");
        std::memcpy(&px[out * static_cast<size_t>(bytes)], &d[pos], len);
        pos += len;
      }
      out += count;
    }
  }
  bool top_origin = (desc & 0x20) != 0;
  ImageRGB im;
  im.width = w;
  im.height = h;
  im.eight_bit = true;
  im.rgb.resize(n * 3);
  for (int y = 0; y < h; ++y) {
    int sy = top_origin ? y : h - 1 - y;
    for (int x = 0; x < w; ++x) {
      const unsigned char* s = &px[(static_cast<size_t>(sy) * w + x) * static_cast<size_t>(bytes)];
      float* o = &im.rgb[(static_cast<size_t>(y) * w + x) * 3];
      if (grey) {
        o[0] = o[1] = o[2] = s[0] / 255.0f;
      } else {  // BGR(A)
        o[0] = s[2] / 255.0f;
        o[1] = s[1] / 255.0f;
        o[2] = s[0] / 255.0f;
      }
    }
  }
  return im;
}

// PFM: "PF" (RGB) or "Pf" (grey), width height, scale (negative: little
// endian), then float rows bottom to top.
ImageRGB read_pfm(const std::string& path, const SourceLoc& loc) {
  std::vector<unsigned char> d = slurp(path, loc);
  auto bad = [&](const char* why) {
    return SceneError(loc, fmt::format("cannot read PFM image \"{}\": {}", path, why));
  };
  size_t pos = 0;
  auto token = [&]() {
    while (pos < d.size() && std::isspace(d[pos])) ++pos;
    std::string t;
    while (pos < d.size() && !std::isspace(d[pos]) && t.size() < 64) t += static_cast<char>(d[pos++]);
    return t;
  };
  std::string magic = token();
  int ch = magic == "PF" ? 3 : magic == "Pf" ? 1 : 0;
  if (!ch) throw bad("not a PFM file (expected \"PF\" or \"Pf\")");
  long w = 0, h = 0;
  double scale = 0.0;
  try {
    w = std::stol(token());
    h = std::stol(token());
    scale = std::stod(token());
  } catch (const std::exception&) {
    throw bad("malformed header");
  }
  if (scale == 0.0 || !std::isfinite(scale)) throw bad("malformed header (scale)");
  check_dims(w, h, path, loc);
  ++pos;  // the single whitespace character after the scale
  size_t n = static_cast<size_t>(w * h * ch);
  if (d.size() < pos + n * 4) throw bad("truncated pixel data");
  bool little = scale < 0.0;
  ImageRGB im;
  im.width = static_cast<int>(w);
  im.height = static_cast<int>(h);
  im.rgb.resize(static_cast<size_t>(w * h * 3));
  const uint16_t one = 1;
  bool host_little = *reinterpret_cast<const unsigned char*>(&one) == 1;
  for (long y = 0; y < h; ++y)
    for (long x = 0; x < w; ++x)
      for (int c = 0; c < ch; ++c) {
        unsigned char b[4];
        std::memcpy(b, &d[pos + static_cast<size_t>(((y * w + x) * ch + c) * 4)], 4);
        if (little != host_little) {
          std::swap(b[0], b[3]);
          std::swap(b[1], b[2]);
        }
        float v;
        std::memcpy(&v, b, 4);
        long row = h - 1 - y;  // bottom-to-top on disk
        float* o = &im.rgb[static_cast<size_t>((row * w + x) * 3)];
        if (ch == 1) o[0] = o[1] = o[2] = v;
        else o[c] = v;
      }
  return im;
}

// Radiance RGBE (.hdr): a text header up to an empty line, the resolution
// "-Y h +X w" (top row first), then scanlines flat or in the "new" RLE
// (each scanline starts 2 2 hi lo and stores its four channels one after
// another, runs of up to 127 marked by a count > 128).
ImageRGB read_hdr(const std::string& path, const SourceLoc& loc) {
  std::vector<unsigned char> d = slurp(path, loc);
  auto bad = [&](const char* why) {
    return SceneError(loc, fmt::format("cannot read Radiance HDR image \"{}\": {}", path, why));
  };
  size_t pos = 0;
  auto line = [&]() {
    std::string l;
    while (pos < d.size() && d[pos] != '\n' && l.size() < 4096) l += static_cast<char>(d[pos++]);
    if (pos < d.size()) ++pos;
    return l;
  };
  std::string magic = line();
  if (magic.rfind("#?", 0) != 0) throw bad("not a Radiance file (no \"#?\" signature)");
  for (;;) {
    if (pos >= d.size()) throw bad("header has no end");
    std::string l = line();
    if (l.empty()) break;
    if (l.rfind("FORMAT=", 0) == 0 && l != "FORMAT=32-bit_rle_rgbe") throw bad("only the 32-bit_rle_rgbe format is supported");
  }
  std::istringstream res(line());
  std::string ya, xa;
  long h = 0, w = 0;
  if (!(res >> ya >> h >> xa >> w) || ya != "-Y" || xa != "+X") throw bad("unsupported resolution line (expected \"-Y h +X w\")");
  check_dims(w, h, path, loc);
  ImageRGB im;
  im.width = static_cast<int>(w);
  im.height = static_cast<int>(h);
  im.rgb.resize(static_cast<size_t>(w * h * 3));
  std::vector<unsigned char> scan(static_cast<size_t>(w) * 4);
  for (long y = 0; y < h; ++y) {
    if (pos + 4 > d.size()) throw bad("truncated pixel data");
    bool rle = w >= 8 && w < 32768 && d[pos] == 2 && d[pos + 1] == 2 && ((d[pos + 2] << 8) | d[pos + 3]) == w;
    if (rle) {
      pos += 4;
      for (int c = 0; c < 4; ++c) {
        long x = 0;
        while (x < w) {
          if (pos >= d.size()) throw bad("truncated RLE data");
          int count = d[pos++];
          if (count > 128) {
            count -= 128;
            if (x + count > w || pos >= d.size()) throw bad("RLE run past the scanline");
            for (int k = 0; k < count; ++k) scan[static_cast<size_t>((x + k) * 4 + c)] = d[pos];
            ++pos;
          } else {
            if (count == 0 || x + count > w || pos + static_cast<size_t>(count) > d.size()) throw bad("bad RLE data");
            for (int k = 0; k < count; ++k) scan[static_cast<size_t>((x + k) * 4 + c)] = d[pos++];
          }
          x += count;
        }
      }
    } else {
      if (pos + scan.size() > d.size()) throw bad("truncated pixel data");
      std::memcpy(scan.data(), &d[pos], scan.size());
      pos += scan.size();
    }
    for (long x = 0; x < w; ++x) {
      const unsigned char* p = &scan[static_cast<size_t>(x * 4)];
      float f = p[3] ? std::ldexp(1.0f, p[3] - (128 + 8)) : 0.0f;
      float* o = &im.rgb[static_cast<size_t>((y * w + x) * 3)];
      o[0] = (p[0] + 0.5f) * f * (p[3] != 0);
      o[1] = (p[1] + 0.5f) * f * (p[3] != 0);
      o[2] = (p[2] + 0.5f) * f * (p[3] != 0);
    }
  }
  return im;
}

}  // namespace

float srgb_to_linear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

ImageRGB read_image(const std::string& path, const SourceLoc& loc) {
  std::string ext = lower_ext(path);
  ImageRGB im;
  if (ext == "exr") im = read_exr(path, loc);
  else if (ext == "png") im = read_png(path, loc);
  else if (ext == "tga") im = read_tga(path, loc);
  else if (ext == "pfm") im = read_pfm(path, loc);
  else if (ext == "hdr" || ext == "pic") im = read_hdr(path, loc);
  else
    throw SceneError(loc, fmt::format("image \"{}\": unsupported format \".{}\" (supported: .exr, .png, .tga, .pfm, .hdr)", path, ext));
  for (float v : im.rgb)
    if (!std::isfinite(v))
      throw SceneError(loc, fmt::format("image \"{}\" contains non-finite values", path));
  return im;
}

}  // namespace tof
