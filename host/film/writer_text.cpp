// The original tool's text formats (docs/films.md), numbers as %.9g so
// nothing is lost (the original's %f rounded small bins to zero), formatted
// by film/text_format.h into one buffer written in blocks of
// AtomicFile::kWritebackBlock.
#include "film/atomic_file.h"
#include "film/film_writer.h"
#include "film/text_format.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace tof {
namespace {

class TextWriter final : public FilmWriter {
 public:
  TextWriter(const std::string& path, const FilmLayout& layout, TextStyle style, double binsize, double minimum_l)
      : out_(path), layout_(layout), style_(style), binsize_(binsize), minimum_l_(minimum_l) {
    layout_.channels = {};  // a name per bin, unused here
    // Histogram bin labels " d ": the same for every pixel, formatted once
    // (up to kLabelTableBins bins), each in a fixed-size slot that is copied
    // whole (a move, not a memcpy call) and the end pointer moved by its
    // length. More bins are labelled as they are written: the table would be
    // 40 bytes a bin (40 MB for 10^6 bins), and the bytes are the same.
    if (style_ == TextStyle::Histogram && layout_.per_pixel() <= kLabelTableBins) {
      labels_.resize(layout_.per_pixel());
      for (std::size_t b = 0; b < labels_.size(); ++b) {
        const std::string s = ' ' + format_g9(double(b) * binsize) + ' ';  // at most kMaxNumber + 2 bytes
        std::copy(s.begin(), s.end(), labels_[b].text);
        labels_[b].size = s.size();
      }
    }
  }

  static constexpr std::size_t kLabelTableBins = std::size_t(1) << 16;
  struct Label {
    char text[TextBuffer::kMaxNumber + 8];
    std::size_t size;
  };

  void pixel(std::size_t id, const double* v) override {
    const std::size_t per = layout_.per_pixel();
    const std::size_t x = id % std::size_t(layout_.xres), y = id / std::size_t(layout_.xres);
    switch (style_) {
      case TextStyle::Histogram:
        header(x, y);
        // A pixel's line goes out in blocks as well: one of 10^6 bins is up
        // to 50 MB of text.
        if (!labels_.empty()) {
          for (std::size_t b = 0; b < per; ++b) {
            if (v[b] < minimum_l_) continue;
            const Label& lab = labels_[b];
            char* q = buf_.reserve(sizeof lab.text + TextBuffer::kMaxNumber);
            std::memcpy(q, lab.text, sizeof lab.text);
            buf_.commit(TextBuffer::format_g9(q + lab.size, v[b]));
            if (buf_.size() >= kFlushBytes) flush();
          }
        } else {
          for (std::size_t b = 0; b < per; ++b) {
            if (v[b] < minimum_l_) continue;
            char* q = buf_.reserve(3 + 2 * TextBuffer::kMaxNumber);
            *q++ = ' ';
            q = TextBuffer::format_g9(q, double(b) * binsize_);
            *q++ = ' ';
            buf_.commit(TextBuffer::format_g9(q, v[b]));
            if (buf_.size() >= kFlushBytes) flush();
          }
        }
        break;
      case TextStyle::Signal:
        for (; next_ < id; ++next_) put_zeros();
        for (std::size_t k = 0; k < per; ++k) {
          if (k) buf_.put(' ');
          buf_.put_g9(v[k]);
          if (buf_.size() >= kFlushBytes) flush();
        }
        ++next_;
        break;
      case TextStyle::GroundTruth:
        header(x, y);
        buf_.put(' ');
        buf_.put_g9(v[0]);
        buf_.put(' ');
        buf_.put_g9(v[1]);
        break;
    }
    buf_.put('\n');
    if (buf_.size() >= kFlushBytes) flush();
  }

  void commit() override {
    if (style_ == TextStyle::Signal)
      for (; next_ < std::size_t(layout_.xres) * std::size_t(layout_.yres); ++next_) {
        put_zeros();
        if (buf_.size() >= kFlushBytes) flush();
      }
    flush();
    out_.commit();
  }

 private:
  static constexpr std::size_t kFlushBytes = AtomicFile::kWritebackBlock;
  void header(std::size_t x, std::size_t y) {
    buf_.put("# ");
    buf_.put_int(static_cast<long long>(x));
    buf_.put(' ');
    buf_.put_int(static_cast<long long>(y));
  }
  void flush() {
    if (!buf_.flush_to(out_.file())) throw std::runtime_error("cannot write " + out_.path() + ": write failed");
    out_.start_writeback();
  }
  void put_zeros() {
    for (std::size_t k = 0; k < layout_.per_pixel(); ++k) {
      buf_.put(k ? " 0" : "0");
      if (buf_.size() >= kFlushBytes) flush();
    }
    buf_.put('\n');
  }

  AtomicFile out_;
  FilmLayout layout_;
  TextStyle style_;
  double binsize_, minimum_l_;
  std::vector<Label> labels_;
  TextBuffer buf_;
  std::size_t next_ = 0;
};

}  // namespace

std::size_t text_writer_bytes(const FilmLayout& layout, TextStyle style) {
  // The label table; the text goes out in blocks of a fixed size (the base).
  const std::size_t n = layout.per_pixel();
  return style == TextStyle::Histogram && n <= TextWriter::kLabelTableBins ? n * sizeof(TextWriter::Label) : 0;
}

std::unique_ptr<FilmWriter> make_text_writer(const std::string& path, const FilmLayout& layout, TextStyle style,
                                             double binsize_m, double minimum_l) {
  return std::make_unique<TextWriter>(path, layout, style, binsize_m, minimum_l);
}

}  // namespace tof
