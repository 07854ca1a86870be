// The films' text formatter (host/film/text_format.h) writes the same bytes
// as printf's "%.9g", which the films used before (through fmt's "{:.9g}").
#include "film/text_format.h"

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>

namespace {
std::string printf_g9(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}
}  // namespace

TEST_CASE("format_g9 equals printf %.9g") {
  const double special[] = {0.0, -0.0, 1.0, -1.0, 0.1, 5.3, 19.9, 1e-300, 4.9e-324, 1.7976931348623157e308,
                            123456789.0, 1234567890.0, 0.000123456789, 1e-5, 1e-4, 999999999.5, 9.999999995,
                            std::numeric_limits<double>::min(), 0.5, 2.5e-7, 3.0 * 0.1};
  for (double v : special) CHECK(tof::format_g9(v) == printf_g9(v));
  std::mt19937_64 rng(7);
  int mismatches = 0;
  for (int i = 0; i < 200000; ++i) {
    std::uint64_t bits = rng();
    double v;
    std::memcpy(&v, &bits, 8);
    if (!std::isfinite(v)) continue;
    if (tof::format_g9(v) != printf_g9(v)) ++mismatches;
    // float radiance values as the films write them
    double f = double(float(std::ldexp(double(rng() % 100000) / 100000.0, int(rng() % 60) - 40)));
    if (tof::format_g9(f) != printf_g9(f)) ++mismatches;
  }
  CHECK(mismatches == 0);
}

TEST_CASE("format_g9's nine-digit fast path equals printf %.9g: its whole range, powers of ten, near ties") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> expo(-21.0, 37.0), unit(0.0, 1.0);
  int mismatches = 0, checked = 0;
  auto check = [&](double v) {
    ++checked;
    if (tof::format_g9(v) != printf_g9(v)) {
      if (++mismatches < 10) INFO(printf_g9(v) << " formatted as " << tof::format_g9(v));
      CHECK(tof::format_g9(v) == printf_g9(v));
    }
    if (tof::format_g9(-v) != printf_g9(-v)) ++mismatches;
  };
  for (int i = 0; i < 300000; ++i) check(std::pow(10.0, expo(rng)));  // log-uniform over the fast range and past it
  for (int k = -22; k <= 37; ++k) {
    const double t = std::pow(10.0, k);  // around every power of ten, where e changes
    double lo = t, hi = t;
    for (int j = 0; j < 40; ++j) {
      check(lo);
      check(hi);
      lo = std::nextafter(lo, 0.0);
      hi = std::nextafter(hi, 1e300);
    }
    check(t * (1.0 - 5e-10));  // 9.999999995e(k-1): rounds up to the next power
    check(t * (1.0 - 4e-10));
  }
  for (int i = 0; i < 100000; ++i) {
    // Near ties: nine digits and a half, 10^(e - 8) apart, and their neighbours.
    const double d = 100000000.0 + std::floor(unit(rng) * 900000000.0);
    const double t = (d + 0.5) * std::pow(10.0, int(expo(rng) * 0.5) - 8);
    check(t);
    check(std::nextafter(t, 0.0));
    check(std::nextafter(t, 1e300));
  }
  for (std::uint64_t d = 100000000; d < 100000000 + 2000; ++d) check(double(d));  // integers, nine digits
  CHECK(checked > 600000);
  CHECK(mismatches == 0);
}

TEST_CASE("TextBuffer builds a histogram line") {
  tof::TextBuffer t;
  t.put("# ");
  t.put_int(12);
  t.put(' ');
  t.put_int(-3);
  t.put(' ');
  t.put_g9(0.1);
  t.put(' ');
  t.put_g9(0.0);
  t.put('\n');
  CHECK(std::string(t.view()) == "# 12 -3 0.1 0\n");
  // Growth keeps what was written.
  for (int i = 0; i < 100000; ++i) t.put_g9(1.0 / 3.0);
  CHECK(t.size() == 14 + 100000 * 11);
  CHECK(std::string(t.view().substr(14, 11)) == "0.333333333");
}
