#include "film/text_format.h"

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>

namespace tof {

namespace {

// 10^j for j = -20 .. 36, the nearest doubles (exact for 0 <= j <= 22):
// kTen.at(j).
struct Ten {
  double v[57];
  Ten() {
    for (int j = -20; j <= 36; ++j) v[j + 20] = std::stod("1e" + std::to_string(j));  // correctly rounded
  }
  double at(int j) const { return v[j + 20]; }
};
const Ten kTen;

// "00" .. "99".
struct Digits2 {
  char v[200];
  Digits2() {
    for (int i = 0; i < 100; ++i) {
      v[2 * i] = char('0' + i / 10);
      v[2 * i + 1] = char('0' + i % 10);
    }
  }
};
const Digits2 kDigits2;

// "%.9g" of sign and nine digits d (10^8 <= d < 10^9) times 10^(e - 8):
// fixed notation for -4 <= e < 9, else d.dddddddde+-XX; trailing zeros
// (and a bare point) dropped, as %g does. Every copy has a fixed length
// (moves, no memcpy calls) and writes at most 19 bytes past p, inside the
// kMaxNumber room: the lengths only move the end pointer.
char* write_g9(char* p, bool negative, std::uint32_t d, int e) {
  char dig[16] = {};  // dig[9..15] only pad the fixed-length copies
  dig[0] = char('0' + d / 100000000u);
  std::uint32_t r = d % 100000000u;
  const std::uint32_t hi = r / 10000u, lo = r % 10000u;
  std::memcpy(dig + 1, kDigits2.v + 2 * (hi / 100u), 2);
  std::memcpy(dig + 3, kDigits2.v + 2 * (hi % 100u), 2);
  std::memcpy(dig + 5, kDigits2.v + 2 * (lo / 100u), 2);
  std::memcpy(dig + 7, kDigits2.v + 2 * (lo % 100u), 2);
  int nd = 9;
  while (nd > 1 && dig[nd - 1] == '0') --nd;
  *p = '-';
  p += negative ? 1 : 0;
  if (e >= 0 && e < 9) {
    std::memcpy(p, dig, 9);
    if (nd <= e + 1) return p + e + 1;
    p[e + 1] = '.';
    std::memcpy(p + e + 2, dig + e + 1, 8);  // bytes from dig[9] on land past the end
    return p + nd + 1;
  }
  if (e < 0 && e >= -4) {
    std::memcpy(p, "0.000", 5);
    std::memcpy(p + 1 - e, dig, 9);  // after "0." and -e - 1 zeros
    return p + 1 - e + nd;
  }
  p[0] = dig[0];
  p[1] = '.';
  std::memcpy(p + 2, dig + 1, 8);
  p += nd > 1 ? nd + 1 : 1;
  p[0] = 'e';
  p[1] = e < 0 ? '-' : '+';
  const int ae = std::abs(e);
  if (ae >= 100) {
    p[2] = char('0' + ae / 100);
    ++p;
  }
  std::memcpy(p + 2, kDigits2.v + 2 * (ae % 100), 2);
  return p + 4;
}

}  // namespace

// %.9g rounds |v| 10^(8 - e) to an integer, e = floor(log10 |v|). For
// 2^-63 <= |v| < 2^116 (about 1e-19 to 8e34) that product is one double
// operation on |v| and 10^|8 - e| (exact to 10^22, else correctly rounded),
// so within 2.3e-16 relative, 2.3e-7 absolute (it is below 10^9), of the true
// value: where its fraction is farther than 10^-6 from one half, its rounding
// is the true rounding and the nine digits are exact. Otherwise (and outside
// that range) std::to_chars, exact but several times slower. No library
// calls on the fast path: the exponent from the bits, floor(log10 2^k) as
// (k * 78913) >> 18 (exact for |k| < 1650), truncation for the floor (x > 0).
// tests/text_format_test.cpp compares both paths with printf; BENCHMARKS.md
// "Text output and the final fsync" has the time per number.
char* TextBuffer::format_g9_nonzero(char* p, double v) {
  std::uint64_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  const int be = int((bits >> 52) & 0x7FFu) - 1023;  // |v| in [2^be, 2^(be + 1))
  if (be >= -63 && be < 116) {
    const double a = std::fabs(v);
    // floor(log10 2^be), then one more where a >= 10^(e + 1): floor(log10 a)
    // but where a is within rounding of a power of ten, which the loop corrects.
    int e = (be * 78913) >> 18;
    e += a >= kTen.at(e + 1) ? 1 : 0;
    for (int tries = 0; tries < 3; ++tries) {
      const int k = 8 - e;
      if (k < -30 || k > 30) break;
      const double x = k >= 0 ? a * kTen.at(k) : a / kTen.at(-k);
      if (x < 1e8) {
        --e;
        continue;
      }
      if (x >= 1e9) {
        ++e;
        continue;
      }
      const std::uint32_t r = std::uint32_t(x);  // x > 0: truncation is the floor
      const double f = x - double(r);            // exact
      if (f > 0.5 - 1e-6 && f < 0.5 + 1e-6) break;
      std::uint32_t d = r + (f > 0.5 ? 1u : 0u);
      if (d == 1000000000u) {
        d = 100000000u;
        ++e;
      }
      return write_g9(p, (bits >> 63) != 0, d, e);
    }
  }
  return std::to_chars(p, p + kMaxNumber, v, std::chars_format::general, 9).ptr;
}

std::string format_g9(double v) {
  char b[TextBuffer::kMaxNumber];
  return std::string(b, TextBuffer::format_g9(b, v));
}

}  // namespace tof
