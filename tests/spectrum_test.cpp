// Tests of host/flatten/spectrum: band means checked against closed forms
// (areas of trapezoids, ramps, constants), pbrt-v2's RGB upsampling, the CIE
// normalisation, blackbody normalisations and the named tables.
#include "flatten/spectrum.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

using namespace tof;

namespace {

SpectrumDesc sampled(std::vector<double> l, std::vector<double> v) {
  SpectrumDesc d;
  d.kind = SpectrumDesc::Kind::Sampled;
  d.lambda_nm = std::move(l);
  d.value = std::move(v);
  return d;
}

SpectrumDesc rgb(double r, double g, double b) {
  SpectrumDesc d;
  d.kind = SpectrumDesc::Kind::RGB;
  d.rgb = {r, g, b};
  return d;
}

SpectrumDesc blackbody(double T, double scale, bool v3) {
  SpectrumDesc d;
  d.kind = SpectrumDesc::Kind::Blackbody;
  d.temperature_k = T;
  d.blackbody_scale = scale;
  d.blackbody_normalized = v3;
  return d;
}

SpectrumDesc named(const std::string& n) {
  SpectrumDesc d;
  d.kind = SpectrumDesc::Kind::Named;
  d.name = n;
  return d;
}

double mean(const std::vector<double>& v) {
  return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

// Round trip rgb -> spectrum -> XYZ -> linear sRGB.
glm::dvec3 round_trip(glm::dvec3 c, SpectrumUse use) {
  SpectrumDesc d = rgb(c.x, c.y, c.z);
  const auto b = spectrum_bands(d, 360, 830, 470, use);
  return xyz_to_linear_srgb(bands_to_xyz(b, 360, 830));
}

}  // namespace

TEST_CASE("corner light peak: mean is the area over the range, for any band count") {
  // [620 0 630 .5 632 1 634 .5 644 0] has area 2.5 + 1.5 + 1.5 + 2.5 = 8 nm;
  // times the constant scale 20 the mean over [400,1000] is 20 * 8 / 600.
  const SpectrumDesc peak = sampled({620, 630, 632, 634, 644}, {0, .5, 1, .5, 0});
  const SpectrumDesc scale = sampled({400, 1000}, {20, 20});
  for (int n : {1, 16, 60, 600}) {
    CAPTURE(n);
    const auto bp = spectrum_bands(peak, 400, 1000, n, SpectrumUse::Illuminant);
    const auto bs = spectrum_bands(scale, 400, 1000, n, SpectrumUse::Illuminant);
    REQUIRE(bp.size() == static_cast<std::size_t>(n));
    std::vector<double> prod(bp.size());
    for (std::size_t i = 0; i < bp.size(); ++i) prod[i] = bp[i] * bs[i];
    CHECK(mean(prod) == doctest::Approx(20.0 * 8.0 / 600.0).epsilon(1e-12));
    CHECK(mean(bp) == doctest::Approx(8.0 / 600.0).epsilon(1e-12));
  }
  CHECK(spectrum_mean(peak, 400, 1000, SpectrumUse::Illuminant) ==
        doctest::Approx(8.0 / 600.0).epsilon(1e-14));
  CHECK(20.0 * spectrum_mean(peak, 400, 1000, SpectrumUse::Illuminant) ==
        doctest::Approx(0.266667).epsilon(1e-5));
  // At 600 bands (1 nm) the band [631,632] runs .75..1 -> mean .875.
  const auto b600 = spectrum_bands(peak, 400, 1000, 600, SpectrumUse::Illuminant);
  CHECK(b600[231] == doctest::Approx(0.875));
  CHECK(b600[219] == doctest::Approx(0.0));  // [619,620]: before the peak
  CHECK(b600[220] == doctest::Approx(0.025));  // [620,621]: 0..0.05 -> 0.025
}

TEST_CASE("band means of a linear ramp are the band centres' values") {
  const SpectrumDesc ramp = sampled({400, 1000}, {0, 600});  // value = lambda - 400
  for (int n : {1, 7, 60}) {
    const auto b = spectrum_bands(ramp, 400, 1000, n, SpectrumUse::Reflectance);
    const double w = 600.0 / n;
    for (int i = 0; i < n; ++i) {
      CAPTURE(i);
      CHECK(b[i] == doctest::Approx((i + 0.5) * w).epsilon(1e-12));
    }
  }
  // A sub-range that cuts through the ramp.
  CHECK(spectrum_mean(ramp, 450, 470, SpectrumUse::Reflectance) == doctest::Approx(60.0));
}

TEST_CASE("sampled spectra are constant beyond their ends") {
  const SpectrumDesc s = sampled({500, 600}, {2, 4});
  CHECK(spectrum_value(s, 300, SpectrumUse::Reflectance) == doctest::Approx(2.0));
  CHECK(spectrum_value(s, 1200, SpectrumUse::Reflectance) == doctest::Approx(4.0));
  CHECK(spectrum_value(s, 550, SpectrumUse::Reflectance) == doctest::Approx(3.0));
  CHECK(spectrum_mean(s, 400, 450, SpectrumUse::Reflectance) == doctest::Approx(2.0));
  CHECK(spectrum_mean(s, 700, 1000, SpectrumUse::Reflectance) == doctest::Approx(4.0));
  // [450,550]: 50 nm at 2, then 2..3 over 50 nm -> (100 + 125) / 100.
  CHECK(spectrum_mean(s, 450, 550, SpectrumUse::Reflectance) == doctest::Approx(2.25));
  // A single sample is a constant.
  CHECK(spectrum_mean(sampled({700}, {0.3}), 400, 1000, SpectrumUse::Reflectance) ==
        doctest::Approx(0.3));
}

TEST_CASE("unsorted samples are sorted first") {
  const SpectrumDesc a = sampled({400, 500, 700, 1000}, {1, 3, 2, 5});
  const SpectrumDesc b = sampled({700, 400, 1000, 500}, {2, 1, 5, 3});
  const auto ba = spectrum_bands(a, 400, 1000, 32, SpectrumUse::Reflectance);
  const auto bb = spectrum_bands(b, 400, 1000, 32, SpectrumUse::Reflectance);
  for (std::size_t i = 0; i < ba.size(); ++i) CHECK(ba[i] == doctest::Approx(bb[i]));
}

TEST_CASE("malformed sampled spectra and bad ranges throw") {
  CHECK_THROWS_AS(spectrum_bands(sampled({}, {}), 400, 1000, 4, SpectrumUse::Reflectance),
                  SceneError);
  CHECK_THROWS_AS(spectrum_bands(sampled({400, 500}, {1}), 400, 1000, 4, SpectrumUse::Reflectance),
                  SceneError);
  CHECK_THROWS_AS(spectrum_bands(rgb(1, 1, 1), 400, 1000, 0, SpectrumUse::Reflectance),
                  std::invalid_argument);
  CHECK_THROWS_AS(spectrum_bands(rgb(1, 1, 1), 1000, 400, 4, SpectrumUse::Reflectance),
                  std::invalid_argument);
}

TEST_CASE("sigmoid upsampling: greys are flat, black is 0, values past 830 nm are the 830 nm value") {
  for (double g : {1.0, 0.5, 0.18, 0.02}) {
    CAPTURE(g);
    for (double v : spectrum_bands(rgb(g, g, g), 400, 1000, 60, SpectrumUse::Reflectance))
      CHECK(v == doctest::Approx(g).epsilon(1e-6));
  }
  CHECK(spectrum_mean(rgb(0, 0, 0), 400, 1000, SpectrumUse::Reflectance) == 0.0);
  // An rgb grey light is that grey times D65 of Y = 1.
  for (double l : {450.0, 560.0, 700.0})
    CHECK(spectrum_value(rgb(3, 3, 3), l, SpectrumUse::Illuminant) ==
          doctest::Approx(3.0 * d65_normalized(l)).epsilon(1e-6));
  CHECK(d65_normalized(560) == doctest::Approx(100.0 / 98.8898).epsilon(1e-4));  // D65(560) = 100, Y = 98.89
  const SpectrumDesc red = rgb(1, 0, 0);
  CHECK(spectrum_value(red, 950, SpectrumUse::Reflectance) ==
        doctest::Approx(spectrum_value(red, 830, SpectrumUse::Reflectance)));
  CHECK(spectrum_value(red, 830, SpectrumUse::Reflectance) > 0.9);   // red reflects the far red
  CHECK(spectrum_value(red, 450, SpectrumUse::Reflectance) < 0.05);  // and not blue
}

TEST_CASE("sigmoid upsampling: reflectances in [0, 1] stay in [0, 1]") {
  for (glm::dvec3 c : {glm::dvec3(1, 0, 0), glm::dvec3(0, 1, 0), glm::dvec3(0, 0, 1), glm::dvec3(0, 1, 1),
                       glm::dvec3(1, 0, 1), glm::dvec3(1, 1, 0), glm::dvec3(.9, .6, .1), glm::dvec3(.01, .02, .9)}) {
    const SpectrumDesc d = rgb(c.x, c.y, c.z);
    for (double v : spectrum_bands(d, 360, 830, 94, SpectrumUse::Reflectance)) {
      CHECK(v >= 0.0);
      CHECK(v <= 1.0);
    }
  }
}

TEST_CASE("RGB -> spectrum -> XYZ -> sRGB reproduces the RGB (illuminants; reflectances under D65)") {
  // 1 nm bands over the CIE range, so the band discretisation is negligible
  // and what is measured is the fit and the table's interpolation.
  const glm::dvec3 white = round_trip({1, 1, 1}, SpectrumUse::Illuminant);
  CHECK(white.x == doctest::Approx(1.0).epsilon(2e-4));
  CHECK(white.y == doctest::Approx(1.0).epsilon(2e-4));
  CHECK(white.z == doctest::Approx(1.0).epsilon(2e-4));
  const auto d65 = spectrum_bands(rgb(1, 1, 1), 360, 830, 470, SpectrumUse::Illuminant);
  double worst = 0.0, sq = 0.0;
  std::uint32_t state = 12345u;
  auto u01 = [&] {
    state = state * 1664525u + 1013904223u;
    return (state >> 8) / 16777216.0;
  };
  for (int k = 0; k < 200; ++k) {
    const glm::dvec3 c(u01(), u01(), u01());
    CAPTURE(c.x);
    CAPTURE(c.y);
    CAPTURE(c.z);
    const glm::dvec3 li = round_trip(c, SpectrumUse::Illuminant);
    auto refl = spectrum_bands(rgb(c.x, c.y, c.z), 360, 830, 470, SpectrumUse::Reflectance);
    for (std::size_t i = 0; i < refl.size(); ++i) refl[i] *= d65[i];
    const glm::dvec3 lr = xyz_to_linear_srgb(bands_to_xyz(refl, 360, 830));
    for (int q = 0; q < 3; ++q) {
      worst = std::max({worst, std::fabs(li[q] - c[q]), std::fabs(lr[q] - c[q])});
      sq += (li[q] - c[q]) * (li[q] - c[q]) + (lr[q] - c[q]) * (lr[q] - c[q]);
      // The 32^3 table's trilinear interpolation: worst 6e-3 near white.
      CHECK(std::fabs(li[q] - c[q]) < 1e-2);
      CHECK(std::fabs(lr[q] - c[q]) < 1e-2);
    }
  }
  const double rms = std::sqrt(sq / (200 * 6));
  MESSAGE("round trip over 200 random colours: worst " << worst << ", rms " << rms);
  CHECK(rms < 2e-3);
}

TEST_CASE("XYZ input goes through linear sRGB") {
  SpectrumDesc x;
  x.kind = SpectrumDesc::Kind::XYZ;
  x.rgb = linear_srgb_to_xyz({0.3, 0.6, 0.2});
  const auto bx = spectrum_bands(x, 400, 1000, 30, SpectrumUse::Reflectance);
  const auto br = spectrum_bands(rgb(0.3, 0.6, 0.2), 400, 1000, 30, SpectrumUse::Reflectance);
  for (std::size_t i = 0; i < bx.size(); ++i) CHECK(bx[i] == doctest::Approx(br[i]).epsilon(1e-5));
  const glm::dvec3 back = xyz_to_linear_srgb(linear_srgb_to_xyz({0.3, 0.6, 0.2}));
  CHECK(back.x == doctest::Approx(0.3).epsilon(1e-5));
  CHECK(back.y == doctest::Approx(0.6).epsilon(1e-5));
  CHECK(back.z == doctest::Approx(0.2).epsilon(1e-5));
}

TEST_CASE("CIE normalisation: a constant 1 spectrum has Y = 1") {
  const std::vector<double> ones(470, 1.0);
  const glm::dvec3 xyz = bands_to_xyz(ones, 360, 830);
  CHECK(xyz.y == doctest::Approx(1.0).epsilon(1e-12));
  // The CIE functions have (nearly) equal areas: equal-energy white is x = y = 1/3.
  CHECK(xyz.x == doctest::Approx(1.0).epsilon(2e-3));
  CHECK(xyz.z == doctest::Approx(1.0).epsilon(2e-3));
  // Over the renderer's default range almost all of ybar is inside.
  const glm::dvec3 d = bands_to_xyz(std::vector<double>(16, 1.0), 400, 1000);
  CHECK(d.y == doctest::Approx(1.0).epsilon(1e-3));
  CHECK(d.y < 1.0);
  // pbrt-v2's CIE_Y_integral (sum of the 1 nm samples) is 106.856895.
  CHECK(cie_y_integral() == doctest::Approx(106.856895).epsilon(1e-6));
  // Weights: the dot product with bands is bands_to_xyz, and Y weights sum to 1.
  const auto w = band_xyz_weights(360, 830, 47);
  double sy = 0.0;
  for (const auto& v : w) sy += v.y;
  CHECK(sy == doctest::Approx(1.0).epsilon(1e-12));
  // Nothing beyond 830 nm.
  const auto wn = band_xyz_weights(830, 1000, 4);
  for (const auto& v : wn) CHECK(v.y == 0.0);
  // A band inside 555..556 nm sees ybar ~ 1.
  const auto w1 = band_xyz_weights(555, 556, 1);
  CHECK(w1[0].y * cie_y_integral() == doctest::Approx(0.99985).epsilon(1e-3));
}

TEST_CASE("blackbody: pbrt-v2 normalises at 555 nm, peak near Wien's lambda") {
  const SpectrumDesc bb = blackbody(6500, 1.0, false);
  CHECK(spectrum_value(bb, 555, SpectrumUse::Illuminant) == doctest::Approx(1.0).epsilon(1e-12));
  const auto b = spectrum_bands(bb, 400, 500, 100, SpectrumUse::Illuminant);
  const int imax = static_cast<int>(std::max_element(b.begin(), b.end()) - b.begin());
  const double peak_nm = 400.0 + imax + 0.5;
  CHECK(std::fabs(peak_nm - 2.8977719e-3 / 6500 * 1e9) < 1.5);  // 445.8 nm
  // Scale multiplies.
  CHECK(spectrum_mean(blackbody(6500, 3.0, false), 400, 1000, SpectrumUse::Illuminant) ==
        doctest::Approx(3.0 * spectrum_mean(bb, 400, 1000, SpectrumUse::Illuminant)));
  // As in pbrt (sampled at the CIE wavelengths), constant beyond 830 nm.
  CHECK(spectrum_value(bb, 900, SpectrumUse::Illuminant) ==
        doctest::Approx(spectrum_value(bb, 830, SpectrumUse::Illuminant)));
  // pbrt renders a temperature <= 0 black without a word; toftracer refuses it (issue 13).
  CHECK_THROWS_WITH_AS(spectrum_mean(blackbody(0, 1, false), 400, 1000, SpectrumUse::Illuminant),
                       doctest::Contains("blackbody temperature must be > 0 K"), SceneError);
}

TEST_CASE("blackbody: pbrt-v3 normalises the peak to 1") {
  for (double T : {3000.0, 5000.0, 6500.0}) {
    CAPTURE(T);
    const SpectrumDesc bb = blackbody(T, 1.0, true);
    double vmax = 0.0, lmax = 0.0;
    for (double l = 360; l <= 830; l += 1.0) {
      const double v = spectrum_value(bb, l, SpectrumUse::Illuminant);
      if (v > vmax) vmax = v, lmax = l;
    }
    CHECK(vmax <= 1.0 + 1e-12);
    const double wien_nm = 2.8977719e-3 / T * 1e9;
    if (wien_nm < 830) {
      CHECK(vmax == doctest::Approx(1.0).epsilon(1e-4));
      CHECK(std::fabs(lmax - wien_nm) <= 1.0);
    } else {
      // 3000 K peaks at 966 nm, past pbrt's 830 nm sampling: rising to 830 nm.
      CHECK(lmax == 830.0);
      CHECK(vmax < 1.0);
    }
    for (double v : spectrum_bands(bb, 400, 1000, 60, SpectrumUse::Illuminant)) CHECK(v <= 1.0);
  }
  // 2.5 times the normalised curve.
  CHECK(spectrum_mean(blackbody(5000, 2.5, true), 400, 1000, SpectrumUse::Illuminant) ==
        doctest::Approx(2.5 * spectrum_mean(blackbody(5000, 1, true), 400, 1000,
                                            SpectrumUse::Illuminant)));
}

TEST_CASE("named spectra") {
  // pbrt's Cu eta: 590.400818 -> 0.468, 604.800842 -> 0.35125; at 600 nm 0.3902.
  CHECK(spectrum_value(named("metal-Cu-eta"), 600, SpectrumUse::Reflectance) ==
        doctest::Approx(0.468 + (600 - 590.400818) / (604.800842 - 590.400818) * (0.35125 - 0.468))
            .epsilon(1e-9));
  CHECK(spectrum_value(named("metal-Cu-eta"), 600, SpectrumUse::Reflectance) ==
        doctest::Approx(0.39).epsilon(0.01));
  CHECK(spectrum_value(named("metal-Cu-k"), 619.920898, SpectrumUse::Reflectance) ==
        doctest::Approx(3.24));
  CHECK(spectrum_value(named("metal-Au-k"), 400, SpectrumUse::Reflectance) ==
        doctest::Approx(1.956).epsilon(1e-3));
  CHECK(spectrum_value(named("metal-CuZn-eta"), 600, SpectrumUse::Reflectance) ==
        doctest::Approx(0.450));
  CHECK(spectrum_value(named("glass-BK7"), 586, SpectrumUse::Reflectance) ==
        doctest::Approx(1.516865556749));
  // Beyond the table (885.6 nm for Cu): constant.
  CHECK(spectrum_value(named("metal-Cu-eta"), 1000, SpectrumUse::Reflectance) ==
        doctest::Approx(0.3));
  for (const char* n : {"metal-Ag-eta", "metal-Ag-k", "metal-Al-eta", "metal-Al-k", "metal-Au-eta",
                        "metal-Au-k", "metal-Cu-eta", "metal-Cu-k", "metal-CuZn-eta",
                        "metal-CuZn-k", "metal-MgO-eta", "metal-MgO-k", "metal-TiO2-eta",
                        "metal-TiO2-k", "glass-BK7", "glass-BAF10", "glass-F11"}) {
    CAPTURE(n);
    CHECK(is_named_spectrum(n));
    const auto b = spectrum_bands(named(n), 400, 1000, 16, SpectrumUse::Reflectance);
    for (double v : b) CHECK(std::isfinite(v));
  }
  // named_spectrum() gives the same curve as a Sampled description.
  const SpectrumDesc d = named_spectrum("metal-Al-k", SourceLoc{});
  CHECK(d.kind == SpectrumDesc::Kind::Sampled);
  CHECK(spectrum_mean(d, 400, 1000, SpectrumUse::Reflectance) ==
        doctest::Approx(spectrum_mean(named("metal-Al-k"), 400, 1000, SpectrumUse::Reflectance)));
}

TEST_CASE("unknown named spectrum is a SceneError listing the known names") {
  SpectrumDesc d = named("metal-Unobtainium-eta");
  d.loc.file = std::make_shared<const std::string>("scene.pbrt");
  d.loc.line = 12;
  d.loc.col = 5;
  try {
    spectrum_bands(d, 400, 1000, 4, SpectrumUse::Reflectance);
    FAIL("no exception");
  } catch (const SceneError& e) {
    const std::string m = e.message();
    CHECK(m.find("unknown named spectrum \"metal-Unobtainium-eta\"") != std::string::npos);
    CHECK(m.find("known: ") != std::string::npos);
    CHECK(m.find("metal-Cu-eta") != std::string::npos);
    CHECK(e.loc().line == 12);
  }
  CHECK_FALSE(is_named_spectrum("nope"));
  CHECK_THROWS_AS(named_spectrum("nope", SourceLoc{}), SceneError);
}

TEST_CASE("pbrt-v2 default copper of the metal material") {
  const SpectrumDesc eta = pbrt_v2_copper_eta(), k = pbrt_v2_copper_k();
  REQUIRE(eta.lambda_nm.size() == 56);
  REQUIRE(k.value.size() == 56);
  CHECK(spectrum_value(eta, 600, SpectrumUse::Reflectance) == doctest::Approx(0.39).epsilon(0.01));
  CHECK(spectrum_value(k, 298.7570554, SpectrumUse::Reflectance) == doctest::Approx(1.662125));
  // Same data as pbrt-v4's metal-Cu, up to the wavelengths' printed digits.
  CHECK(spectrum_mean(eta, 400, 1000, SpectrumUse::Reflectance) ==
        doctest::Approx(spectrum_mean(named("metal-Cu-eta"), 400, 1000, SpectrumUse::Reflectance))
            .epsilon(1e-6));
}

TEST_CASE("band means average to the overall mean for every kind") {
  const std::vector<SpectrumDesc> all = {rgb(.9, .1, .4), rgb(0, 0, 1), blackbody(2700, 1, false),
                                         blackbody(4000, 2, true), named("metal-Au-k"),
                                         sampled({410, 415, 990}, {3, 0, 1})};
  for (const auto& s : all) {
    for (auto use : {SpectrumUse::Reflectance, SpectrumUse::Illuminant}) {
      const double m = spectrum_mean(s, 400, 1000, use);
      // rgb: float quadrature (shared with the kernels), exact to float rounding.
      const double eps = s.kind == SpectrumDesc::Kind::RGB ? 1e-5 : 1e-12;
      for (int n : {1, 3, 16, 60, 601})
        CHECK(mean(spectrum_bands(s, 400, 1000, n, use)) == doctest::Approx(m).epsilon(eps));
    }
  }
}
