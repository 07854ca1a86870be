// The RGB -> spectrum coefficient table that host/tools/rgb2spec_opt.cpp
// computes at build time (layout in that file and kernels/shared/rgb_spectrum.h).
#pragma once

namespace tof::rgb_spectrum_table {
extern const int kRes;
extern const float kZNodes[];
extern const float kCoeffs[];  // 3 * kRes^3 * 3
}  // namespace tof::rgb_spectrum_table
