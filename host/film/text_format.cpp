#include "film/text_format.h"

#include <cstdint>
#include <cstdlib>

namespace tof {

namespace {

// 10^k, k = 0..27: exact in long double (x87 extended, 64-bit significand:
// 5^27 < 2^64).
struct Pow10 {
  long double v[28];
  Pow10() {
    v[0] = 1.0L;
    for (int k = 1; k < 28; ++k) v[k] = v[k - 1] * 10.0L;
  }
};
const Pow10 kPow10;

// "%.9g" of sign and nine digits d (10^8 <= d < 10^9) times 10^(e - 8):
// fixed notation for -4 <= e < 9, else d.dddddddde+-XX; trailing zeros
// (and a bare point) dropped, as %g does.
char* write_g9(char* p, bool negative, std::uint64_t d, int e) {
  char dig[9];
  for (int i = 8; i >= 0; --i) {
    dig[i] = char('0' + d % 10);
    d /= 10;
  }
  int nd = 9;
  while (nd > 1 && dig[nd - 1] == '0') --nd;
  if (negative) *p++ = '-';
  if (e >= -4 && e < 9) {
    if (e >= 0) {
      for (int i = 0; i <= e; ++i) *p++ = dig[i];
      if (nd > e + 1) {
        *p++ = '.';
        for (int i = e + 1; i < nd; ++i) *p++ = dig[i];
      }
    } else {
      *p++ = '0';
      *p++ = '.';
      for (int i = 0; i < -e - 1; ++i) *p++ = '0';
      for (int i = 0; i < nd; ++i) *p++ = dig[i];
    }
    return p;
  }
  *p++ = dig[0];
  if (nd > 1) {
    *p++ = '.';
    for (int i = 1; i < nd; ++i) *p++ = dig[i];
  }
  *p++ = 'e';
  *p++ = e < 0 ? '-' : '+';
  const int ae = std::abs(e);
  if (ae >= 100) *p++ = char('0' + ae / 100);
  *p++ = char('0' + ae / 10 % 10);
  *p++ = char('0' + ae % 10);
  return p;
}

}  // namespace

// %.9g rounds |v| 10^(8 - e) to an integer, e = floor(log10 |v|). For
// 10^-19 <= |v| < 10^35 that product is one long double operation on exact
// operands (|v| times or divided by an exact 10^k), so it is within 2^-63
// relative, 2.2e-10 absolute, of the true value: where its fraction is
// farther than 10^-6 from one half, its rounding is the true rounding and the
// nine digits are exact. Otherwise (and outside that range) std::to_chars,
// exact but about 118 ns a number against about 75 (BENCHMARKS.md, issue 8).
// tests/text_format_test.cpp compares both with printf.
char* TextBuffer::format_g9_nonzero(char* p, double v) {
  const double a = std::fabs(v);
  if (a >= 1e-19 && a < 1e35) {
    int e = int(std::floor(std::ilogb(a) * 0.30102999566398120));  // floor(log10 a), or one less: the loop corrects it
    for (int tries = 0; tries < 3; ++tries) {
      const int k = 8 - e;
      if (k < -27 || k > 27) break;
      const long double x = k >= 0 ? (long double)a * kPow10.v[k] : (long double)a / kPow10.v[-k];
      if (x < 1e8L) {
        --e;
        continue;
      }
      if (x >= 1e9L) {
        ++e;
        continue;
      }
      const long double r = std::floor(x), f = x - r;
      if (std::fabs(f - 0.5L) < 1e-6L) break;
      // Through double (exact below 2^53): SSE converts it, x87 would switch rounding modes.
      std::uint64_t d = std::uint64_t(double(r)) + (f > 0.5L ? 1u : 0u);
      if (d == 1000000000u) {
        d = 100000000u;
        ++e;
      }
      return write_g9(p, std::signbit(v), d, e);
    }
  }
  return std::to_chars(p, p + kMaxNumber, v, std::chars_format::general, 9).ptr;
}

std::string format_g9(double v) {
  char b[TextBuffer::kMaxNumber];
  return std::string(b, TextBuffer::format_g9(b, v));
}

}  // namespace tof
