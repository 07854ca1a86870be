// The host side of the films' exact accumulators (kernels/shared/fixed_point.h,
// kernels/reduce/fixed_point.cl): signed 128-bit integers counting units of
// 2^-64, read from the device as (low, high) 64-bit word pairs, added with an
// overflow check when partial films merge (partial_film.h), and converted to
// double once, for the output.
#pragma once

#include "shared/fixed_point.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace tof::fx {

__extension__ typedef __int128 Int;  // GCC and clang (-Wpedantic knows no __int128)
__extension__ typedef unsigned __int128 UInt;

inline Int from_words(std::uint64_t lo, std::uint64_t hi) {
  return static_cast<Int>((static_cast<UInt>(hi) << 64) | lo);
}
inline std::uint64_t low_word(Int v) { return static_cast<std::uint64_t>(static_cast<UInt>(v)); }
inline std::uint64_t high_word(Int v) { return static_cast<std::uint64_t>(static_cast<UInt>(v) >> 64); }

// The value as the nearest double (one rounding: the integer to 53 bits,
// then an exact scaling by 2^-64). A value that fits in 64 bits (|x| < 0.5,
// most bins) converts as an int64, one instruction with the same rounding,
// rather than through the 128-bit library conversion.
inline double to_double(Int v) {
  const auto w = static_cast<std::int64_t>(v);
  if (static_cast<Int>(w) == v) return static_cast<double>(w) * 0x1p-64;
  return static_cast<double>(v) * 0x1p-64;
}

// On this host (little-endian, as the build checks) a device's (low, high)
// word pair has the bytes of the Int itself, so tiles are read straight into
// Ints (read_tile) without a pass through from_word_pairs.
static_assert(sizeof(Int) == 16, "fx::Int is 16 bytes");
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the accumulators are read as little-endian word pairs");

// a += b; false (a unchanged) where the sum leaves the 128-bit range.
inline bool add(Int& a, Int b) {
  Int s;
  if (__builtin_add_overflow(a, b, &s)) return false;
  a = s;
  return true;
}

// A host-side contribution as the kernels round it (tests, references):
// x * 2^64 to nearest, ties away from zero; |x| < 2^62.
Int from_double(double x);

// Word pairs -> values, and values -> doubles.
std::vector<Int> from_word_pairs(const std::vector<std::uint64_t>& words);
std::vector<double> to_doubles(const std::vector<Int>& v);

// What the kernels' TOF_FX_ERR_* flags mean, in words ("" for 0).
std::string error_text(std::uint32_t flags);

}  // namespace tof::fx
