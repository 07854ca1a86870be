#include "film/fixed_point.h"

#include <cmath>
#include <stdexcept>

namespace tof::fx {

Int from_double(double x) {
  if (!std::isfinite(x) || std::fabs(x) >= std::ldexp(1.0, TOF_FX_MAX_EXP))
    throw std::range_error("fixed-point contribution out of range");
  int e = 0;
  const double m = std::frexp(std::fabs(x), &e);  // |x| = m 2^e, m in [0.5, 1)
  if (m == 0.0) return 0;
  // |x| 2^64 = (m 2^53) 2^(e - 53 + 64): an integer mantissa and a shift.
  const auto mi = static_cast<UInt>(std::ldexp(m, 53));
  const int sh = e - 53 + TOF_FX_FRAC_BITS;
  UInt q;
  if (sh >= 0)
    q = mi << sh;
  else if (-sh >= 54)
    q = 0;
  else
    q = (mi + (static_cast<UInt>(1) << (-sh - 1))) >> -sh;
  const Int v = static_cast<Int>(q);
  return x < 0 ? -v : v;
}

std::vector<Int> from_word_pairs(const std::vector<std::uint64_t>& words) {
  std::vector<Int> v(words.size() / 2);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = from_words(words[2 * i], words[2 * i + 1]);
  return v;
}

std::vector<double> to_doubles(const std::vector<Int>& v) {
  std::vector<double> d(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) d[i] = to_double(v[i]);
  return d;
}

std::string error_text(std::uint32_t flags) {
  std::string s;
  if (flags & TOF_FX_ERR_NONFINITE) s += "a sample contributed NaN or infinity";
  if (flags & TOF_FX_ERR_RANGE) {
    if (!s.empty()) s += "; ";
    s += "a contribution of magnitude 2^62 (4.6e18) or more, or a sum past 2^63 (9.2e18), left the range of the "
         "exact accumulators (128-bit fixed point, 64 fractional bits)";
  }
  return s;
}

}  // namespace tof::fx
