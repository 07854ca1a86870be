// The films' text formatting (histogram, raw, signal, groundtruth in the
// seed's format): numbers as printf's "%.9g" (std::to_chars, general format,
// precision 9: the same bytes as fmt's "{:.9g}" that the films used before),
// integers in decimal, appended to one growing buffer with no allocation per
// number. Callers write the buffer out in large blocks.
#pragma once

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

namespace tof {

class TextBuffer {
 public:
  // Longest "%.9g" of a double ("-1.23456789e-308") and of an int64.
  static constexpr std::size_t kMaxNumber = 24;

  void clear() { size_ = 0; }
  std::size_t size() const { return size_; }
  const char* data() const { return buf_.data(); }
  std::string_view view() const { return {buf_.data(), size_}; }

  // Room for n more bytes; returns where they go. commit(end) after writing.
  char* reserve(std::size_t n) {
    if (size_ + n > buf_.size()) buf_.resize(std::max(buf_.size() * 2, size_ + n + 4096));
    return buf_.data() + size_;
  }
  void commit(char* end) { size_ = static_cast<std::size_t>(end - buf_.data()); }

  void put(char c) {
    char* p = reserve(1);
    *p = c;
    commit(p + 1);
  }
  void put(std::string_view s) {
    char* p = reserve(s.size());
    s.copy(p, s.size());
    commit(p + s.size());
  }
  void put_int(long long v) {
    char* p = reserve(kMaxNumber);
    commit(std::to_chars(p, p + kMaxNumber, v).ptr);
  }
  // "%.9g".
  void put_g9(double v) {
    char* p = reserve(kMaxNumber);
    commit(format_g9(p, v));
  }

  // Writes "%.9g" of v at p (kMaxNumber bytes of room); returns the end.
  static char* format_g9(char* p, double v) {
    if (v == 0.0 && !std::signbit(v)) {  // most bins: the fast path
      *p = '0';
      return p + 1;
    }
    return format_g9_nonzero(p, v);
  }
  // format_g9 of any v but +0 (text_format.cpp): 9 digits by one double
  // product where its rounding is unambiguous, else std::to_chars.
  static char* format_g9_nonzero(char* p, double v);

  // Writes the buffer to f and clears it; false on a write error.
  bool flush_to(std::FILE* f) {
    bool ok = size_ == 0 || std::fwrite(buf_.data(), 1, size_, f) == size_;
    size_ = 0;
    return ok;
  }

 private:
  std::vector<char> buf_;
  std::size_t size_ = 0;
};

// "%.9g" of v as a string (bin labels, formatted once per film).
std::string format_g9(double v);

}  // namespace tof
