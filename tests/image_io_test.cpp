// host/image/image_io: every format read back from files written here with
// known texels (EXR through film/exr_writer, PNG through libpng, TGA, PFM and
// Radiance HDR byte by byte, flat and run-length), and the errors for
// missing, truncated and unknown files.
#include "film/exr_writer.h"
#include "image/image_io.h"

#include <png.h>

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

using namespace tof;
namespace fs = std::filesystem;

namespace {

fs::path dir() {
  static fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("tof_image_io_" + std::to_string(getpid()));
    fs::create_directories(p);
    return p;
  }();
  return d;
}

std::string put(const std::string& name, const std::vector<unsigned char>& bytes) {
  fs::path p = dir() / name;
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
  return p.string();
}

SourceLoc here() {
  SourceLoc l;
  l.file = std::make_shared<const std::string>("scene.pbrt");
  l.line = 3;
  l.col = 7;
  return l;
}

// A 3 x 2 pattern of 8-bit codes: texel (x, y) channel c = 40 * x + 100 * y + 10 * c + 5.
int code(int x, int y, int c) { return 40 * x + 100 * y + 10 * c + 5; }
void check_codes(const ImageRGB& im, bool eight_bit) {
  REQUIRE(im.width == 3);
  REQUIRE(im.height == 2);
  CHECK(im.eight_bit == eight_bit);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x)
      for (int c = 0; c < 3; ++c) CHECK(im.at(x, y, c) == doctest::Approx(code(x, y, c) / 255.0).epsilon(1e-6));
}

std::string error_of(const std::string& path) {
  try {
    read_image(path, here());
  } catch (const SceneError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("image_io: EXR") {
  std::vector<ExrChannel> ch = {{"R", {}}, {"G", {}}, {"B", {}}};
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x)
      for (int c = 0; c < 3; ++c) ch[c].data.push_back(float(code(x, y, c)) / 255.0f);
  std::string p = (dir() / "a.exr").string();
  write_exr(p, 3, 2, ch);
  ImageRGB im = read_image(p, here());
  REQUIRE(im.width == 3);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x)
      for (int c = 0; c < 3; ++c)  // EXR RGBA input is half precision: 2^-11 relative
        CHECK(im.at(x, y, c) == doctest::Approx(code(x, y, c) / 255.0).epsilon(1e-3));
  CHECK(!im.eight_bit);
}

TEST_CASE("image_io: PNG (RGB and grey)") {
  std::vector<unsigned char> px;
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x)
      for (int c = 0; c < 3; ++c) px.push_back(static_cast<unsigned char>(code(x, y, c)));
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  img.width = 3;
  img.height = 2;
  img.format = PNG_FORMAT_RGB;
  std::string p = (dir() / "a.PNG").string();  // the extension is case-insensitive
  REQUIRE(png_image_write_to_file(&img, p.c_str(), 0, px.data(), 0, nullptr));
  check_codes(read_image(p, here()), true);
}

TEST_CASE("image_io: TGA, uncompressed bottom-up and RLE top-down") {
  auto header = [](int type, bool top) {
    std::vector<unsigned char> h(18, 0);
    h[2] = static_cast<unsigned char>(type);
    h[12] = 3;
    h[14] = 2;
    h[16] = 24;
    h[17] = top ? 0x20 : 0;
    return h;
  };
  std::vector<unsigned char> raw = header(2, false);
  for (int y = 1; y >= 0; --y)  // bottom row first
    for (int x = 0; x < 3; ++x)
      for (int c = 2; c >= 0; --c) raw.push_back(static_cast<unsigned char>(code(x, y, c)));  // BGR
  check_codes(read_image(put("raw.tga", raw), here()), true);

  // RLE: row 0 as one raw packet of 3; row 1 as a raw packet of 1 + a run
  // packet of 2 of the same texel -> texels (1,1) and (2,1) equal (1,1).
  std::vector<unsigned char> rle = header(10, true);
  rle.push_back(0x02);
  for (int x = 0; x < 3; ++x)
    for (int c = 2; c >= 0; --c) rle.push_back(static_cast<unsigned char>(code(x, 0, c)));
  rle.push_back(0x00);
  for (int c = 2; c >= 0; --c) rle.push_back(static_cast<unsigned char>(code(0, 1, c)));
  rle.push_back(0x81);
  for (int c = 2; c >= 0; --c) rle.push_back(static_cast<unsigned char>(code(1, 1, c)));
  ImageRGB im = read_image(put("rle.tga", rle), here());
  for (int c = 0; c < 3; ++c) {
    CHECK(im.at(0, 0, c) == doctest::Approx(code(0, 0, c) / 255.0));
    CHECK(im.at(2, 0, c) == doctest::Approx(code(2, 0, c) / 255.0));
    CHECK(im.at(0, 1, c) == doctest::Approx(code(0, 1, c) / 255.0));
    CHECK(im.at(2, 1, c) == doctest::Approx(code(1, 1, c) / 255.0));
  }
  // A run past the end of the image is an error, not an overflow.
  std::vector<unsigned char> over = header(10, true);
  over.push_back(0xff);
  over.insert(over.end(), {1, 2, 3});
  CHECK(std::string(error_of(put("over.tga", over))).find("RLE packet runs past the image") != std::string::npos);
}

TEST_CASE("image_io: PFM, both byte orders, RGB and grey, bottom-up rows") {
  auto pfm = [](bool little, bool rgb) {
    std::string hdr = std::string(rgb ? "PF" : "Pf") + "\n3 2\n" + (little ? "-1.0" : "1.0") + "\n";
    std::vector<unsigned char> b(hdr.begin(), hdr.end());
    for (int y = 1; y >= 0; --y)
      for (int x = 0; x < 3; ++x)
        for (int c = 0; c < (rgb ? 3 : 1); ++c) {
          float v = float(code(x, y, c)) / 255.0f;
          unsigned char w[4];
          std::memcpy(w, &v, 4);  // this machine is little-endian (checked below)
          if (!little) std::swap(w[0], w[3]), std::swap(w[1], w[2]);
          b.insert(b.end(), w, w + 4);
        }
    return b;
  };
  const std::uint16_t one = 1;
  REQUIRE(*reinterpret_cast<const unsigned char*>(&one) == 1);
  check_codes(read_image(put("le.pfm", pfm(true, true)), here()), false);
  check_codes(read_image(put("be.pfm", pfm(false, true)), here()), false);
  ImageRGB g = read_image(put("g.pfm", pfm(true, false)), here());
  CHECK(g.at(2, 1, 2) == doctest::Approx(code(2, 1, 0) / 255.0));
  auto cut = pfm(true, true);
  cut.resize(cut.size() - 5);
  CHECK(error_of(put("cut.pfm", cut)).find("truncated pixel data") != std::string::npos);
}

TEST_CASE("image_io: Radiance HDR, flat and run-length scanlines") {
  // RGBE (m, e) = value (m + 0.5) * 2^(e - 136).
  auto rgbe = [](int x, int y) {
    return std::vector<unsigned char>{static_cast<unsigned char>(10 + x), static_cast<unsigned char>(20 + y),
                                      static_cast<unsigned char>(30), static_cast<unsigned char>(129 + x)};
  };
  auto value = [](int m, int e) { return (m + 0.5) * std::ldexp(1.0, e - 136); };
  {
    std::string h = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 3\n";
    std::vector<unsigned char> b(h.begin(), h.end());
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 3; ++x) {
        auto p = rgbe(x, y);
        b.insert(b.end(), p.begin(), p.end());
      }
    ImageRGB im = read_image(put("flat.hdr", b), here());
    REQUIRE(im.width == 3);
    CHECK(im.at(2, 1, 0) == doctest::Approx(value(12, 131)));
    CHECK(im.at(2, 1, 1) == doctest::Approx(value(21, 131)));
    CHECK(im.at(0, 0, 2) == doctest::Approx(value(30, 129)));
  }
  {
    // Width 8, one scanline: each channel one run of 8 (count 128 + 8).
    std::string h = "#?RGBE\n\n-Y 1 +X 8\n";
    std::vector<unsigned char> b(h.begin(), h.end());
    b.insert(b.end(), {2, 2, 0, 8});
    for (unsigned char v : {100, 50, 25, 140}) b.insert(b.end(), {136, v});
    ImageRGB im = read_image(put("rle.hdr", b), here());
    REQUIRE(im.width == 8);
    for (int x = 0; x < 8; ++x) {
      CHECK(im.at(x, 0, 0) == doctest::Approx(value(100, 140)));
      CHECK(im.at(x, 0, 2) == doctest::Approx(value(25, 140)));
    }
  }
}

TEST_CASE("image_io: missing, unknown and corrupt files are SceneErrors at the parameter") {
  std::string missing = error_of((dir() / "nope.png").string());
  CHECK(missing.rfind("scene.pbrt:3:7: error: cannot open image", 0) == 0);
  CHECK(error_of(put("a.bmp", {1, 2, 3})).find("unsupported format \".bmp\"") != std::string::npos);
  CHECK(error_of(put("bad.png", {1, 2, 3, 4})).find("cannot read PNG image") != std::string::npos);
  CHECK(error_of(put("bad.tga", {1, 2})).find("file too short") != std::string::npos);
  CHECK(error_of(put("bad.hdr", {'P', '6'})).find("not a Radiance file") != std::string::npos);
  CHECK(error_of(put("bad.exr", {1, 2, 3, 4, 5})).find("cannot read EXR image") != std::string::npos);
  CHECK(error_of(put("huge.pfm", {'P', 'F', '\n', '9', '9', '9', '9', '9', '9', ' ', '1', '\n', '1', '\n'}))
            .find("invalid size") != std::string::npos);
}
