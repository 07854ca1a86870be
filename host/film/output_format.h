// Output formats, chosen by the output file's extension (case-insensitive):
// .txt or .dat (the original tool's text formats; the pbrt-v3 port's scenes
// name them .dat), .npy (numpy), .h5/.hdf5 (HDF5),
// .exr (OpenEXR), .png (8-bit sRGB). Which films write which is decided by
// the film (flatten_settings.cpp checks it before rendering).
#pragma once

#include <algorithm>
#include <cctype>
#include <optional>
#include <string>

namespace tof {

enum class OutputFormat { Text, Npy, Hdf5, Exr, Png };

// The extension of `path` after its last '.', lower-case ("" when none).
inline std::string output_extension(const std::string& path) {
  auto slash = path.find_last_of('/');
  auto dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string e = path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

inline std::optional<OutputFormat> output_format_of(const std::string& path) {
  const std::string e = output_extension(path);
  if (e == "txt" || e == "dat") return OutputFormat::Text;  // .dat: the pbrt-v3 ToF port's name
  if (e == "npy") return OutputFormat::Npy;
  if (e == "h5" || e == "hdf5") return OutputFormat::Hdf5;
  if (e == "exr") return OutputFormat::Exr;
  if (e == "png") return OutputFormat::Png;
  return std::nullopt;
}

inline const char* output_format_name(OutputFormat f) {
  switch (f) {
    case OutputFormat::Text: return ".txt";
    case OutputFormat::Npy: return ".npy";
    case OutputFormat::Hdf5: return ".h5";
    case OutputFormat::Exr: return ".exr";
    case OutputFormat::Png: return ".png";
  }
  return "?";
}

}  // namespace tof
