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
//  * RGB/XYZ colours are Jakob-Hanika sigmoid polynomials (rgb_spectrum.h),
//    band means by Gauss-Legendre quadrature, not piecewise linear.
//  * Consequences in the near infrared, where pbrt has no data: RGB/XYZ
//    colours keep their 830 nm value (the fit and D65 end there), blackbodies
//    (sampled by pbrt at 360..830 nm) their 830 nm value, named metals their
//    last tabulated value (~885 nm). These are extrapolations, not physics.
#pragma once

#include "scene/scene.h"

#include <glm/glm.hpp>

#include <string>
#include <vector>

namespace tof {

// How an RGB (or XYZ) colour is upsampled (pbrt-v4): Reflectance is the
// sigmoid-polynomial spectrum whose colour under D65 is the RGB
// (RGBAlbedoSpectrum, RGBUnboundedSpectrum above 1); Illuminant is that
// spectrum of rgb / 2max, times 2max and D65 / Y(D65)
// (RGBIlluminantSpectrum), so that an emitter's RGB is the RGB it renders.
// Other kinds (sampled, named, blackbody) ignore it.
enum class SpectrumUse { Reflectance, Illuminant };

// Where spectra live: nbands equal bands of [lmin, lmax] (the default), or
// pbrt-v3's RGB mode (--color rgb): three "bands" holding linear sRGB R, G, B,
// multiplied channel by channel (pbrt-v3's RGBSpectrum). In RGB mode an rgb
// value is taken as it is (lights too, no D65), xyz goes through the matrix,
// and sampled, named and blackbody spectra become the sRGB of their CIE XYZ
// (pbrt-v3's FromSampled).
struct BandSpace {
  double lmin_nm = 400.0, lmax_nm = 1000.0;
  int nbands = 16;
  bool rgb = false;
};
std::vector<double> spectrum_bands(const SpectrumDesc& s, const BandSpace& space, SpectrumUse use);
// The mean of those bands (in RGB mode (R + G + B) / 3).
double spectrum_mean(const SpectrumDesc& s, const BandSpace& space, SpectrumUse use);
// XYZ weights of the bands as the image film uses them: white balanced, so
// that the bands of D65 (rgb 1 1 1 as a light) give sRGB (1, 1, 1) whatever
// the band count and lambdamin (RGB mode: the columns of the sRGB -> XYZ
// matrix).
std::vector<glm::dvec3> band_xyz_weights(const BandSpace& space);
// band_white_rgb below; (1, 1, 1) in RGB mode.
glm::dvec3 band_white_rgb(const BandSpace& space);
// Linear sRGB of a spectrum through the CIE 1931 functions (pbrt-v3
// RGBSpectrum::FromSampled); rgb and xyz kinds as given.
glm::dvec3 spectrum_to_linear_srgb(const SpectrumDesc& s);

// Band means of `s` over nbands equal bands of [lmin_nm, lmax_nm].
// Throws SceneError (at s.loc) for an unknown named spectrum or an empty or
// malformed sampled one; std::invalid_argument for nbands < 1 or lmax <= lmin.
std::vector<double> spectrum_bands(const SpectrumDesc& s, double lmin_nm, double lmax_nm,
                                   int nbands, SpectrumUse use);

// The RGB upsampling block for bands of [lmin, lmax] (layout in
// kernels/shared/rgb_spectrum.h): quadrature nodes per band and the
// Jakob-Hanika coefficient table. Uploaded for textures and light maps;
// spectrum_bands uses the same block for rgb and xyz parameters.
const std::vector<float>& rgb_spectrum_block(double lmin_nm, double lmax_nm, int nbands);

// CIE D65 scaled to luminance Y = 1 (linear between its 5 nm samples,
// constant outside 300..830 nm): the illuminant RGB lights are multiplied by.
double d65_normalized(double lambda_nm);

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
// Linear sRGB of the bands of rgb (1, 1, 1) as an illuminant (D65, Y = 1):
// (1, 1, 1) for continuous spectra, off by the band discretisation otherwise
// (16 bands over 400..1000 nm: 1.002, 0.999, 0.991). The image film divides by it.
glm::dvec3 band_white_rgb(double lmin_nm, double lmax_nm, int nbands);
// Integral of ybar over 360..830 nm (nm units), the normaliser above.
double cie_y_integral();

// Raw tables, defined in spectrum_data.cpp (sources named there).
namespace spectrum_data {
constexpr int kCieFirstNm = 360;
constexpr int kCieCount = 471;  // 360..830 nm, 1 nm apart
extern const double kCieX[kCieCount];
extern const double kCieY[kCieCount];
extern const double kCieZ[kCieCount];

// CIE standard illuminant D65 (relative spectral power, 100 at 560 nm),
// 300..830 nm every 5 nm; the white of sRGB.
constexpr int kD65FirstNm = 300, kD65StepNm = 5, kD65Count = 107;
extern const double kD65[kD65Count];

// Linear sRGB (Rec. 709 primaries, D65 white) <-> CIE XYZ, pbrt's matrices.
extern const double kXyzToSrgb[3][3];
extern const double kSrgbToXyz[3][3];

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
