// Spectra on the host: turns a parsed tof::SpectrumDesc (rgb, xyz, blackbody,
// sampled pairs, named) into the renderer's fixed bands, and converts bands to
// CIE XYZ and linear sRGB for the colour films.
//
// Conventions (shared with the kernels):
//  * TOF_NBANDS bands cover [lmin, lmax]; band b is [lmin + b*w, lmin + (b+1)*w],
//    w = (lmax - lmin) / nbands. A band's value is the exact mean of the
//    spectrum over the band, so the mean over all bands equals the mean over
//    [lmin, lmax] whatever nbands is.
//  * Every spectrum is represented as a piecewise-linear function of
//    wavelength, constant beyond its first and last knot (pbrt-v2/v3's
//    convention for sampled spectra), and integrated exactly.
//  * Consequences in the near infrared, where pbrt has no data: RGB/XYZ
//    colours (Smits basis, 380..720 nm) keep their 720 nm value, blackbodies
//    (sampled by pbrt at 360..830 nm) their 830 nm value, named metals their
//    last tabulated value (~885 nm). These are extrapolations, not physics.
#pragma once

#include "scene/scene.h"

#include <glm/glm.hpp>

#include <string>
#include <vector>

namespace tof {

// How an RGB (or XYZ) colour is upsampled, as pbrt-v2's
// SampledSpectrum::FromRGB(rgb, SPECTRUM_REFLECTANCE / SPECTRUM_ILLUMINANT).
// Note: pbrt-v2's ParamSet itself converts every "rgb"/"color"/"xyz"
// parameter with the reflectance tables (FromRGB's default), lights included;
// callers that want pbrt-v2's numbers exactly pass Reflectance there too.
enum class SpectrumUse { Reflectance, Illuminant };

// Band means of `s` over nbands equal bands of [lmin_nm, lmax_nm].
// Throws SceneError (at s.loc) for an unknown named spectrum or an empty or
// malformed sampled one; std::invalid_argument for nbands < 1 or lmax <= lmin.
std::vector<double> spectrum_bands(const SpectrumDesc& s, double lmin_nm, double lmax_nm,
                                   int nbands, SpectrumUse use);

// Band means of pbrt-v2's Smits basis spectrum k (0..6: white, cyan,
// magenta, yellow, red, green, blue) with FromRGB's scale (0.94 reflectance,
// 0.86445 illuminant), not clamped: the kernels upsample RGB texels as a
// linear combination of these (texture.cl tex_rgb_bands) and clamp the sum.
std::vector<double> smits_basis_bands(int k, double lmin_nm, double lmax_nm, int nbands,
                                      SpectrumUse use);

// Exact mean of `s` over [lmin_nm, lmax_nm] (= mean of spectrum_bands).
double spectrum_mean(const SpectrumDesc& s, double lmin_nm, double lmax_nm, SpectrumUse use);

// The spectrum's value at one wavelength (the piecewise-linear form).
double spectrum_value(const SpectrumDesc& s, double lambda_nm, SpectrumUse use);

// Named spectra (pbrt-v4's names): "metal-<M>-eta"/"metal-<M>-k" for
// M in Ag Al Au Cu CuZn MgO TiO2, and "glass-BK7", "glass-BAF10",
// "glass-FK51A", "glass-LASF9", "glass-F5", "glass-F10", "glass-F11".
const std::vector<std::string>& named_spectrum_names();
bool is_named_spectrum(const std::string& name);
// The named spectrum as a Sampled description (loc copied into it). Throws
// SceneError(loc, "unknown named spectrum \"x\"; known: ...").
SpectrumDesc named_spectrum(const std::string& name, const SourceLoc& loc);

// pbrt-v2's default copper for the "metal" material (materials/metal.cpp:
// CopperWavelengths / CopperN / CopperK), as Sampled descriptions.
SpectrumDesc pbrt_v2_copper_eta();
SpectrumDesc pbrt_v2_copper_k();

// --- colour -----------------------------------------------------------------
// CIE 1931 2-degree observer, 1 nm table 360..830 nm, linear between samples
// and zero outside. Normalised like pbrt: divided by the integral of ybar over
// 360..830 nm, so a constant spectrum of 1 there has Y = 1.

// Per-band weights: XYZ = sum_b bands[b] * weights[b] (what the device uses).
std::vector<glm::dvec3> band_xyz_weights(double lmin_nm, double lmax_nm, int nbands);
// XYZ of the band-piecewise-constant spectrum `bands` over [lmin, lmax].
glm::dvec3 bands_to_xyz(const std::vector<double>& bands, double lmin_nm, double lmax_nm);
// Linear sRGB (Rec. 709 primaries, D65 white) <-> XYZ, pbrt-v2's matrices.
glm::dvec3 xyz_to_linear_srgb(glm::dvec3 xyz);
glm::dvec3 linear_srgb_to_xyz(glm::dvec3 rgb);
// Integral of ybar over 360..830 nm (nm units), the normaliser above.
double cie_y_integral();

// Raw tables, defined in spectrum_data.cpp (sources named there).
namespace spectrum_data {
constexpr int kCieFirstNm = 360;
constexpr int kCieCount = 471;  // 360..830 nm, 1 nm apart
extern const double kCieX[kCieCount];
extern const double kCieY[kCieCount];
extern const double kCieZ[kCieCount];

// Smits-style RGB -> spectrum basis of pbrt-v2, 32 samples evenly spaced over
// [380, 720] nm. Index 0..6: white, cyan, magenta, yellow, red, green, blue.
constexpr int kSmitsCount = 32;
constexpr double kSmitsLambdaMin = 380.0, kSmitsLambdaMax = 720.0;
extern const double kSmitsRefl[7][kSmitsCount];
extern const double kSmitsIllum[7][kSmitsCount];

struct NamedTable {
  const char* name;
  const double* lambda_value;  // interleaved wavelength (nm), value pairs
  int count;                   // number of pairs
};
extern const NamedTable kNamedSpectra[];
extern const int kNamedSpectraCount;

constexpr int kCopperV2Count = 56;
extern const double kCopperV2Lambda[kCopperV2Count];
extern const double kCopperV2Eta[kCopperV2Count];
extern const double kCopperV2K[kCopperV2Count];
}  // namespace spectrum_data

}  // namespace tof
