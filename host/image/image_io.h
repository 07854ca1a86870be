// Reading the image files scenes refer to (imagemap textures, lat-long
// environment maps, goniometric and projection lights): OpenEXR (OpenEXR),
// PNG (libpng), TGA, PFM and Radiance HDR (read here: each is a header and
// raw or run-length rows).
#pragma once

#include "scene/scene.h"

#include <string>
#include <vector>

namespace tof {

struct ImageRGB {
  int width = 0, height = 0;
  std::vector<float> rgb;   // width * height * 3, row-major, top row first
  bool eight_bit = false;   // PNG/TGA: values are code/255, still gamma-encoded
  float at(int x, int y, int c) const { return rgb[(static_cast<size_t>(y) * width + x) * 3 + c]; }
};

// Reads by extension (case-insensitive): .exr, .png, .tga, .pfm, .hdr. The path is
// resolved by the caller (relative to the scene file). Errors (missing file,
// unknown format, corrupt data, a zero-size image) throw SceneError at loc,
// naming the file.
ImageRGB read_image(const std::string& path, const SourceLoc& loc);

// sRGB transfer function, code value in [0,1] -> linear.
float srgb_to_linear(float v);

}  // namespace tof
