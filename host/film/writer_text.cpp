// The original tool's text formats (README "Films"), numbers as %.9g so
// nothing is lost (the original's %f rounded small bins to zero).
#include "film/atomic_file.h"
#include "film/film_writer.h"

#include <fmt/format.h>

#include <stdexcept>

namespace tof {
namespace {

class TextWriter final : public FilmWriter {
 public:
  TextWriter(const std::string& path, const FilmLayout& layout, TextStyle style, double binsize, double minimum_l)
      : out_(path), layout_(layout), style_(style), binsize_(binsize), minimum_l_(minimum_l) {}

  void pixel(std::size_t id, const double* v) override {
    const std::size_t per = layout_.per_pixel();
    const std::size_t x = id % std::size_t(layout_.xres), y = id / std::size_t(layout_.xres);
    line_.clear();
    switch (style_) {
      case TextStyle::Histogram:
        fmt::format_to(std::back_inserter(line_), "# {} {}", x, y);
        for (std::size_t b = 0; b < per; ++b) {
          if (v[b] < minimum_l_) continue;
          fmt::format_to(std::back_inserter(line_), " {:.9g} {:.9g}", double(b) * binsize_, v[b]);
        }
        break;
      case TextStyle::Signal:
        for (; next_ < id; ++next_) put_zeros();
        for (std::size_t k = 0; k < per; ++k) fmt::format_to(std::back_inserter(line_), "{}{:.9g}", k ? " " : "", v[k]);
        ++next_;
        break;
      case TextStyle::GroundTruth:
        fmt::format_to(std::back_inserter(line_), "# {} {} {:.9g} {:.9g}", x, y, v[0], v[1]);
        break;
    }
    line_ += '\n';
    put(line_);
  }

  void commit() override {
    if (style_ == TextStyle::Signal)
      for (; next_ < std::size_t(layout_.xres) * std::size_t(layout_.yres); ++next_) put_zeros();
    out_.commit();
  }

 private:
  void put(const std::string& s) {
    if (std::fputs(s.c_str(), out_.file()) < 0) throw std::runtime_error("cannot write " + out_.path() + ": write failed");
  }
  void put_zeros() {
    std::string z;
    for (std::size_t k = 0; k < layout_.per_pixel(); ++k) z += k ? " 0" : "0";
    put(z + "\n");
  }

  AtomicFile out_;
  FilmLayout layout_;
  TextStyle style_;
  double binsize_, minimum_l_;
  std::string line_;
  std::size_t next_ = 0;
};

}  // namespace

std::unique_ptr<FilmWriter> make_text_writer(const std::string& path, const FilmLayout& layout, TextStyle style,
                                             double binsize_m, double minimum_l) {
  return std::make_unique<TextWriter>(path, layout, style, binsize_m, minimum_l);
}

}  // namespace tof
