// Quantities in messages: sizes in bytes and rates with the unit that keeps
// three significant digits, so that small and large values both read as
// numbers ("0.0 MiB" and "0.00 Mrays/s" said nothing).
#pragma once

#include <fmt/format.h>

#include <cmath>
#include <cstdint>
#include <string>

namespace tof {

// 512 bytes, 1.50 KiB, 12.0 MiB, 305.2 MiB, 3.25 GiB (powers of 1024).
inline std::string format_bytes(double bytes) {
  static const char* units[] = {"KiB", "MiB", "GiB", "TiB", "PiB"};
  if (!(bytes >= 1024.0)) return fmt::format("{:.4g} byte{}", bytes, bytes == 1.0 ? "" : "s");
  int u = -1;
  while (bytes >= 1024.0 && u < 4) {
    bytes /= 1024.0;
    ++u;
  }
  return fmt::format("{:.{}f} {}", bytes, bytes < 10 ? 2 : 1, units[u]);
}

// 0.5, 512, 1.50 k, 12.0 M, 3.25 G (powers of 1000), then `unit`:
// format_si(2460, "rays/s") is "2.46 krays/s".
inline std::string format_si(double v, const char* unit) {
  static const char* prefixes[] = {"k", "M", "G", "T", "P"};
  if (!std::isfinite(v)) return fmt::format("{} {}", v, unit);
  if (v < 1000.0) return fmt::format("{:.3g} {}", v, unit);
  int p = -1;
  while (v >= 999.5 && p < 4) {
    v /= 1000.0;
    ++p;
  }
  return fmt::format("{:.{}f} {}{}", v, v < 9.995 ? 2 : v < 99.95 ? 1 : 0, prefixes[p], unit);
}

}  // namespace tof
