// Spectral evaluation on the host: every SpectrumDesc becomes a
// piecewise-linear function of wavelength (constant beyond its end knots),
// which is integrated exactly over each band. Also the CIE 1931 band weights
// and the XYZ <-> linear sRGB matrices. Tables live in spectrum_data.cpp.
#include "flatten/spectrum.h"

#include "flatten/rgb_spectrum_table.h"
#include "shared/rgb_spectrum.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <map>
#include <mutex>
#include <tuple>
#include <utility>

namespace tof {

namespace sd = spectrum_data;

namespace {

// A piecewise-linear function through (x[i], y[i]), x sorted ascending,
// constant y.front() below x.front() and y.back() above x.back() (pbrt's
// convention for sampled spectra). With clamp_negative the function is
// max(0, f): pbrt-v2 clamps its RGB-upsampled spectra to non-negative values,
// and clamping the continuous function keeps the band means exact.
struct Pwl {
  std::vector<double> x, y;
  bool clamp_negative = false;

  double eval(double l) const {
    double v;
    if (l <= x.front()) {
      v = y.front();
    } else if (l >= x.back()) {
      v = y.back();
    } else {
      // first knot strictly greater than l; l lies in [x[i-1], x[i])
      const std::size_t i =
          static_cast<std::size_t>(std::upper_bound(x.begin(), x.end(), l) - x.begin());
      const double x0 = x[i - 1], x1 = x[i];
      const double t = x1 > x0 ? (l - x0) / (x1 - x0) : 0.0;
      v = y[i - 1] + t * (y[i] - y[i - 1]);
    }
    return clamp_negative ? std::max(v, 0.0) : v;
  }

  // Area under the straight line from (a, ya) to (b, yb), a <= b, clipped at 0
  // from below when clamping.
  double segment_area(double a, double ya, double b, double yb) const {
    const double len = b - a;
    if (len <= 0.0) return 0.0;
    if (!clamp_negative || (ya >= 0.0 && yb >= 0.0)) return 0.5 * (ya + yb) * len;
    if (ya <= 0.0 && yb <= 0.0) return 0.0;
    // One end positive: the positive part is a triangle up to the zero crossing.
    const double pos = std::max(ya, yb);
    const double frac = pos / (std::fabs(ya) + std::fabs(yb));
    return 0.5 * pos * frac * len;
  }

  // Exact integral over [a, b] (a <= b).
  double integral(double a, double b) const {
    if (!(b > a)) return 0.0;
    const double lo = x.front(), hi = x.back();
    double sum = 0.0;
    // constant part below the first knot
    if (a < lo) {
      const double e = std::min(b, lo);
      sum += segment_area(a, y.front(), e, y.front());
    }
    // constant part above the last knot
    if (b > hi) {
      const double s = std::max(a, hi);
      sum += segment_area(s, y.back(), b, y.back());
    }
    // linear segments inside [lo, hi]
    const double ia = std::max(a, lo), ib = std::min(b, hi);
    if (ib > ia) {
      std::size_t i =
          static_cast<std::size_t>(std::upper_bound(x.begin(), x.end(), ia) - x.begin());
      if (i == 0) i = 1;
      for (; i < x.size() && x[i - 1] < ib; ++i) {
        const double x0 = x[i - 1], x1 = x[i];
        if (!(x1 > x0)) continue;  // duplicate wavelength: a step, no area
        const double s = std::max(ia, x0), e = std::min(ib, x1);
        if (!(e > s)) continue;
        const double slope = (y[i] - y[i - 1]) / (x1 - x0);
        sum += segment_area(s, y[i - 1] + slope * (s - x0), e, y[i - 1] + slope * (e - x0));
      }
    }
    return sum;
  }
};

// A constant spectrum, for the degenerate cases.
Pwl constant_pwl(double v) {
  Pwl p;
  p.x = {0.0};
  p.y = {v};
  return p;
}

// Blackbody as pbrt does it: evaluated at the CIE table's wavelengths
// (360..830 nm, 1 nm) and then treated as a sampled spectrum (pbrt-v2
// paramset.cpp AddBlackbodySpectrum: Blackbody(CIE_lambda, ...) then
// Spectrum::FromSampled; pbrt-v3 the same with BlackbodyNormalized). It is
// therefore linear between those samples and constant beyond 830 nm; we keep
// that so that a scene renders the light pbrt would, and note that the flat
// tail past 830 nm is pbrt's extrapolation, not Planck's law.
Pwl blackbody_pwl(double T, double scale, bool v3_normalized) {
  Pwl p;
  p.x.resize(sd::kCieCount);
  p.y.assign(sd::kCieCount, 0.0);
  for (int i = 0; i < sd::kCieCount; ++i) p.x[i] = sd::kCieFirstNm + i;
  if (!(T > 0.0) || scale == 0.0) return p;  // pbrt: non-positive temperature emits nothing
  // Both forms are Planck's law B(l) = 2 h c^2 / (l^5 (exp(c2 / (l T)) - 1))
  // relative to its value at a reference wavelength r. Where the direct
  // quotient overflows (at a few kelvin either exponential alone does: a 1 K
  // body gave inf / inf = NaN), the ratio (r / l)^5 (exp(c2 / (r T)) - 1) /
  // (exp(c2 / (l T)) - 1) is taken in logarithms, log(exp(x) - 1) = x +
  // log1p(-exp(-x)); elsewhere the direct one keeps the bands' bits.
  auto log_expm1 = [](double x) { return x > 30.0 ? x + std::log1p(-std::exp(-x)) : std::log(std::expm1(x)); };
  auto relative = [&](double l_nm, double ref_nm, double c2_nm_k) {
    return std::exp(5.0 * std::log(ref_nm / l_nm) + log_expm1(c2_nm_k / (ref_nm * T)) - log_expm1(c2_nm_k / (l_nm * T)));
  };
  if (!v3_normalized) {
    // pbrt-v2 core/spectrum.cpp Blackbody(): Planck's law relative to its
    // value at 555 nm, with c2 = hc/k = 1.4388e7 nm K. Below about 100 K its
    // value at 830 nm is past the float range relative to that at 555 nm
    // (spectrum_bands says so).
    const double C2 = 1.4388e7;
    const double norm = std::pow(555.0, 5.0) * (std::exp(C2 / (555.0 * T)) - 1.0);
    for (int i = 0; i < sd::kCieCount; ++i) {
      const double l = p.x[i], den = std::pow(l, 5.0) * (std::exp(C2 / (l * T)) - 1.0);
      p.y[i] = std::isfinite(norm) && std::isfinite(den) ? scale * norm / den : scale * relative(l, 555.0, C2);
    }
  } else {
    // pbrt-v3 BlackbodyNormalized(): Planck's law divided by its value at the
    // Wien peak lambda_max = b / T, b = 2.8977721e-3 m K (so the peak is 1);
    // c2 = h c / k from the same constants. A cold body is black: its
    // visible values underflow to 0.
    const double c = 299792458.0, h = 6.62606957e-34, kb = 1.3806488e-23;
    const double c2 = h * c / kb * 1e9;  // nm K
    auto planck = [&](double lambda_nm) {
      const double l = lambda_nm * 1e-9;
      return (2.0 * h * c * c) / (std::pow(l, 5.0) * (std::exp((h * c) / (l * kb * T)) - 1.0));
    };
    const double peak_nm = 2.8977721e-3 / T * 1e9, peak = planck(peak_nm);
    for (int i = 0; i < sd::kCieCount; ++i) {
      const double v = planck(p.x[i]) / peak;
      p.y[i] = std::isfinite(v) && peak > 0.0 ? scale * v : scale * relative(p.x[i], peak_nm, c2);
    }
  }
  return p;
}

Pwl interleaved_pwl(const double* lv, int n) {
  Pwl p;
  p.x.resize(n);
  p.y.resize(n);
  for (int i = 0; i < n; ++i) {
    p.x[i] = lv[2 * i];
    p.y[i] = lv[2 * i + 1];
  }
  return p;
}

const sd::NamedTable* find_named(const std::string& name) {
  for (int i = 0; i < sd::kNamedSpectraCount; ++i)
    if (name == sd::kNamedSpectra[i].name) return &sd::kNamedSpectra[i];
  return nullptr;
}

[[noreturn]] void throw_unknown_named(const std::string& name, const SourceLoc& loc) {
  std::string known;
  for (const auto& n : named_spectrum_names()) {
    if (!known.empty()) known += ", ";
    known += n;
  }
  throw SceneError(loc, "unknown named spectrum \"" + name + "\"; known: " + known);
}

Pwl sampled_pwl(const SpectrumDesc& s) {
  if (s.lambda_nm.size() != s.value.size())
    throw SceneError(s.loc, "sampled spectrum has " + std::to_string(s.lambda_nm.size()) +
                                " wavelengths but " + std::to_string(s.value.size()) +
                                " values");
  if (s.lambda_nm.empty()) throw SceneError(s.loc, "sampled spectrum has no samples");
  std::vector<std::pair<double, double>> pairs(s.lambda_nm.size());
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    if (!std::isfinite(s.lambda_nm[i]) || !std::isfinite(s.value[i]))
      throw SceneError(s.loc, "sampled spectrum has a non-finite wavelength or value");
    pairs[i] = {s.lambda_nm[i], s.value[i]};
  }
  // The parser sorts, but a hand-made SpectrumDesc may not be; stable so that
  // repeated wavelengths (a step) keep their written order.
  std::stable_sort(pairs.begin(), pairs.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  Pwl p;
  p.x.reserve(pairs.size());
  p.y.reserve(pairs.size());
  for (const auto& [l, v] : pairs) {
    p.x.push_back(l);
    p.y.push_back(v);
  }
  return p;
}

// Every spectrum in a scene is a physical quantity that cannot be negative
// (radiance, intensity, reflectance, index, absorption): a negative one
// would render black without a word, so it is refused at its place.
void check_physical(const SpectrumDesc& s) {
  auto neg = [&](const char* what, double v) {
    throw SceneError(s.loc, std::string(what) + " must be >= 0 (got " + std::to_string(v) +
                                "): a negative radiance, reflectance or index renders nothing");
  };
  switch (s.kind) {
    case SpectrumDesc::Kind::RGB:
    case SpectrumDesc::Kind::XYZ:
      for (int k = 0; k < 3; ++k)
        if (s.rgb[k] < 0.0) neg(s.kind == SpectrumDesc::Kind::RGB ? "an rgb component" : "an xyz component", s.rgb[k]);
      break;
    case SpectrumDesc::Kind::Blackbody:
      if (!(s.temperature_k > 0.0))
        throw SceneError(s.loc, "blackbody temperature must be > 0 K (got " + std::to_string(s.temperature_k) + ")");
      if (s.blackbody_scale < 0.0) neg("the blackbody scale", s.blackbody_scale);
      break;
    case SpectrumDesc::Kind::Sampled:
      for (double v : s.value)
        if (v < 0.0) neg("a spectrum value", v);
      for (double l : s.lambda_nm)
        if (!(l > 0.0)) throw SceneError(s.loc, "spectrum wavelengths must be > 0 nm (got " + std::to_string(l) + ")");
      break;
    case SpectrumDesc::Kind::Named: break;
  }
}

Pwl to_pwl(const SpectrumDesc& s, SpectrumUse use) {
  check_physical(s);
  switch (s.kind) {
    case SpectrumDesc::Kind::RGB:
    case SpectrumDesc::Kind::XYZ:
      break;  // not piecewise linear: rgb_bands()
    case SpectrumDesc::Kind::Blackbody: {
      Pwl p = blackbody_pwl(s.temperature_k, s.blackbody_scale, s.blackbody_normalized);
      for (std::size_t i = 0; i < p.y.size(); ++i)
        if (!std::isfinite(p.y[i])) {
          // pbrt-v2's [T scale] form is relative to 555 nm: a cold body is
          // dark at 555 nm and far brighter in the red, relative to it.
          const double c2 = 1.4388e7, T = s.temperature_k, l = p.x.back();  // the largest, at 830 nm
          const double log10_ratio = (5.0 * std::log(555.0 / l) + c2 / (555.0 * T) - c2 / (l * T)) / std::log(10.0);
          throw SceneError(s.loc, fmt::format(
              "blackbody [{:g} {:g}]: this pbrt-v2 form is Planck's law relative to its value at 555 nm, and at {:g} K "
              "its value at {:g} nm is 1e{:.0f} times that, past the float range (temperatures below about 100 K "
              "overflow); the pbrt-v3 form \"blackbody\" [{:g}], normalised to its peak, renders a cold body black",
              T, s.blackbody_scale, T, l, log10_ratio, T));
        }
      return p;
    }
    case SpectrumDesc::Kind::Sampled:
      return sampled_pwl(s);
    case SpectrumDesc::Kind::Named: {
      const sd::NamedTable* t = find_named(s.name);
      if (!t) throw_unknown_named(s.name, s.loc);
      return interleaved_pwl(t->lambda_value, t->count);
    }
  }
  return constant_pwl(0.0);
}

bool is_rgb(const SpectrumDesc& s) {
  return s.kind == SpectrumDesc::Kind::RGB || s.kind == SpectrumDesc::Kind::XYZ;
}

// xyz parameters are linear sRGB after the matrix (pbrt's FromXYZ).
glm::dvec3 rgb_of(const SpectrumDesc& s) {
  check_physical(s);  // every RGB path comes here, as every other one through to_pwl
  return s.kind == SpectrumDesc::Kind::XYZ ? xyz_to_linear_srgb(s.rgb) : s.rgb;
}

// Band means of an RGB colour: the same float code the kernels run
// (kernels/shared/rgb_spectrum.h), so constant colours and texels agree.
std::vector<double> rgb_bands(glm::dvec3 c, double lmin, double lmax, int nbands, SpectrumUse use) {
  const std::vector<float>& blk = rgb_spectrum_block(lmin, lmax, nbands);
  const int illum = use == SpectrumUse::Illuminant ? 1 : 0;
  float coef[3];
  const double scale = rgbs_coeffs(blk.data(), float(c.x), float(c.y), float(c.z), illum, coef);
  std::vector<double> out(static_cast<std::size_t>(nbands), 0.0);
  if (scale == 0.0) return out;
  for (int b = 0; b < nbands; ++b) out[b] = scale * double(rgbs_band(blk.data(), coef, b, illum));
  return out;
}

void check_range(double lmin, double lmax, int nbands) {
  if (nbands < 1) throw std::invalid_argument("spectrum: nbands must be >= 1");
  if (!(lmax > lmin) || !std::isfinite(lmin) || !std::isfinite(lmax))
    throw std::invalid_argument("spectrum: need finite lambdamin < lambdamax");
}

// Band edges computed the same way everywhere: lmin + b * w.
double band_edge(double lmin, double lmax, int nbands, int b) {
  if (b == nbands) return lmax;  // exact upper edge, no rounding drift
  return lmin + (lmax - lmin) * b / nbands;
}

struct CieTables {
  Pwl x, y, z;
  double y_integral = 0.0;
};

const CieTables& cie() {
  static const CieTables t = [] {
    CieTables c;
    for (Pwl* p : {&c.x, &c.y, &c.z}) p->x.resize(sd::kCieCount);
    for (int i = 0; i < sd::kCieCount; ++i) {
      const double l = sd::kCieFirstNm + i;
      c.x.x[i] = c.y.x[i] = c.z.x[i] = l;
    }
    c.x.y.assign(sd::kCieX, sd::kCieX + sd::kCieCount);
    c.y.y.assign(sd::kCieY, sd::kCieY + sd::kCieCount);
    c.z.y.assign(sd::kCieZ, sd::kCieZ + sd::kCieCount);
    c.y_integral = c.y.integral(c.y.x.front(), c.y.x.back());
    return c;
  }();
  return t;
}

// Integral of a colour matching function over [a, b]; the CIE functions are
// zero outside their table (unlike spectra, they are not extended).
double cmf_integral(const Pwl& f, double a, double b) {
  const double s = std::max(a, f.x.front()), e = std::min(b, f.x.back());
  return e > s ? f.integral(s, e) : 0.0;
}

}  // namespace

namespace {

// The device holds bands as floats: a band that is NaN or past the float
// range (an RGB colour near 3.4e38, whose upsampling scale overflows, or a
// cold pbrt-v2 blackbody) is refused where the spectrum is written.
void check_bands(const SpectrumDesc& s, const std::vector<double>& out, double lmin_nm, double lmax_nm) {
  const int nbands = static_cast<int>(out.size());
  for (int b = 0; b < nbands; ++b) {
    if (std::fabs(out[b]) <= 3.4028234663852886e38) continue;
    const double a = band_edge(lmin_nm, lmax_nm, nbands, b), e = band_edge(lmin_nm, lmax_nm, nbands, b + 1);
    const std::string value = std::isnan(out[b]) ? std::string("NaN") : fmt::format("{:g}", out[b]);
    std::string what = fmt::format("spectrum value {} over {:g}-{:g} nm", value, a, e);
    if (is_rgb(s)) {
      const glm::dvec3 c = rgb_of(s);
      what = fmt::format("the {} colour ({:g}, {:g}, {:g}) upsampled to a spectrum has the value {} over {:g}-{:g} nm",
                         s.kind == SpectrumDesc::Kind::XYZ ? "xyz" : "rgb", c.x, c.y, c.z, value, a, e);
    }
    throw SceneError(s.loc, what + ", past the float range (|x| <= 3.4e38)");
  }
}

}  // namespace

std::vector<double> spectrum_bands(const SpectrumDesc& s, double lmin_nm, double lmax_nm,
                                   int nbands, SpectrumUse use) {
  check_range(lmin_nm, lmax_nm, nbands);
  std::vector<double> out(static_cast<std::size_t>(nbands));
  if (is_rgb(s)) {
    out = rgb_bands(rgb_of(s), lmin_nm, lmax_nm, nbands, use);
  } else {
    const Pwl p = to_pwl(s, use);
    for (int b = 0; b < nbands; ++b) {
      const double a = band_edge(lmin_nm, lmax_nm, nbands, b);
      const double e = band_edge(lmin_nm, lmax_nm, nbands, b + 1);
      out[b] = p.integral(a, e) / (e - a);
    }
  }
  check_bands(s, out, lmin_nm, lmax_nm);
  return out;
}

double spectrum_mean(const SpectrumDesc& s, double lmin_nm, double lmax_nm, SpectrumUse use) {
  check_range(lmin_nm, lmax_nm, 1);
  const std::vector<double> m = {is_rgb(s) ? rgb_bands(rgb_of(s), lmin_nm, lmax_nm, 1, use)[0]
                                           : to_pwl(s, use).integral(lmin_nm, lmax_nm) / (lmax_nm - lmin_nm)};
  check_bands(s, m, lmin_nm, lmax_nm);
  return m[0];
}

double spectrum_value(const SpectrumDesc& s, double lambda_nm, SpectrumUse use) {
  if (is_rgb(s)) {
    const glm::dvec3 c = rgb_of(s);
    float coef[3];
    const auto& blk = rgb_spectrum_block(RGBS_LAMBDA_MIN, RGBS_LAMBDA_MAX, 1);
    const bool illum = use == SpectrumUse::Illuminant;
    const double scale = rgbs_coeffs(blk.data(), float(c.x), float(c.y), float(c.z), illum, coef);
    const double t = std::clamp((lambda_nm - RGBS_LAMBDA_MIN) / (RGBS_LAMBDA_MAX - RGBS_LAMBDA_MIN), 0.0, 1.0);
    const double v = scale * rgbs_sigmoid(float((coef[0] * t + coef[1]) * t + coef[2]));
    return illum ? v * d65_normalized(lambda_nm) : v;
  }
  return to_pwl(s, use).eval(lambda_nm);
}

const std::vector<std::string>& named_spectrum_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (int i = 0; i < sd::kNamedSpectraCount; ++i) n.emplace_back(sd::kNamedSpectra[i].name);
    return n;
  }();
  return names;
}

bool is_named_spectrum(const std::string& name) { return find_named(name) != nullptr; }

SpectrumDesc named_spectrum(const std::string& name, const SourceLoc& loc) {
  const sd::NamedTable* t = find_named(name);
  if (!t) throw_unknown_named(name, loc);
  SpectrumDesc d;
  d.kind = SpectrumDesc::Kind::Sampled;
  d.name = name;
  d.loc = loc;
  for (int i = 0; i < t->count; ++i) {
    d.lambda_nm.push_back(t->lambda_value[2 * i]);
    d.value.push_back(t->lambda_value[2 * i + 1]);
  }
  return d;
}

namespace {
SpectrumDesc copper_v2(const double* values) {
  SpectrumDesc d;
  d.kind = SpectrumDesc::Kind::Sampled;
  d.lambda_nm.assign(sd::kCopperV2Lambda, sd::kCopperV2Lambda + sd::kCopperV2Count);
  d.value.assign(values, values + sd::kCopperV2Count);
  return d;
}
}  // namespace

SpectrumDesc pbrt_v2_copper_eta() { return copper_v2(sd::kCopperV2Eta); }
SpectrumDesc pbrt_v2_copper_k() { return copper_v2(sd::kCopperV2K); }

double cie_y_integral() { return cie().y_integral; }

std::vector<glm::dvec3> band_xyz_weights(double lmin_nm, double lmax_nm, int nbands) {
  check_range(lmin_nm, lmax_nm, nbands);
  const CieTables& c = cie();
  std::vector<glm::dvec3> w(static_cast<std::size_t>(nbands));
  for (int b = 0; b < nbands; ++b) {
    const double a = band_edge(lmin_nm, lmax_nm, nbands, b);
    const double e = band_edge(lmin_nm, lmax_nm, nbands, b + 1);
    w[b] = glm::dvec3(cmf_integral(c.x, a, e), cmf_integral(c.y, a, e),
                      cmf_integral(c.z, a, e)) /
           c.y_integral;
  }
  return w;
}

glm::dvec3 bands_to_xyz(const std::vector<double>& bands, double lmin_nm, double lmax_nm) {
  if (bands.empty()) return glm::dvec3(0.0);
  const auto w = band_xyz_weights(lmin_nm, lmax_nm, static_cast<int>(bands.size()));
  glm::dvec3 xyz(0.0);
  for (std::size_t b = 0; b < bands.size(); ++b) xyz += bands[b] * w[b];
  return xyz;
}

glm::dvec3 xyz_to_linear_srgb(glm::dvec3 v) {
  const auto& m = sd::kXyzToSrgb;
  return {m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z, m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
          m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
}

glm::dvec3 linear_srgb_to_xyz(glm::dvec3 c) {
  const auto& m = sd::kSrgbToXyz;
  return {m[0][0] * c.x + m[0][1] * c.y + m[0][2] * c.z, m[1][0] * c.x + m[1][1] * c.y + m[1][2] * c.z,
          m[2][0] * c.x + m[2][1] * c.y + m[2][2] * c.z};
}

glm::dvec3 spectrum_to_linear_srgb(const SpectrumDesc& s) {
  if (is_rgb(s)) return rgb_of(s);
  const Pwl p = to_pwl(s, SpectrumUse::Reflectance);
  const CieTables& c = cie();
  glm::dvec3 xyz(0.0);
  // Trapezoid on the CIE table's 1 nm grid (the spectrum is evaluated there).
  for (int i = 0; i < sd::kCieCount; ++i) {
    const double step = (i == 0 || i == sd::kCieCount - 1) ? 0.5 : 1.0;
    xyz += p.eval(sd::kCieFirstNm + i) * step * glm::dvec3(c.x.y[i], c.y.y[i], c.z.y[i]);
  }
  return xyz_to_linear_srgb(xyz / c.y_integral);
}

std::vector<double> spectrum_bands(const SpectrumDesc& s, const BandSpace& space, SpectrumUse use) {
  if (!space.rgb) return spectrum_bands(s, space.lmin_nm, space.lmax_nm, space.nbands, use);
  const glm::dvec3 c = spectrum_to_linear_srgb(s);
  return {c.x, c.y, c.z};
}

double spectrum_mean(const SpectrumDesc& s, const BandSpace& space, SpectrumUse use) {
  if (!space.rgb) return spectrum_mean(s, space.lmin_nm, space.lmax_nm, use);
  const glm::dvec3 c = spectrum_to_linear_srgb(s);
  return (c.x + c.y + c.z) / 3.0;
}

std::vector<glm::dvec3> band_xyz_weights(const BandSpace& space) {
  if (!space.rgb) {
    // Folded in: the bands' white (band_white_rgb) maps to sRGB (1, 1, 1).
    auto w = band_xyz_weights(space.lmin_nm, space.lmax_nm, space.nbands);
    const glm::dvec3 white = band_white_rgb(space.lmin_nm, space.lmax_nm, space.nbands);
    for (auto& v : w) v = linear_srgb_to_xyz(xyz_to_linear_srgb(v) / white);
    return w;
  }
  std::vector<glm::dvec3> w(3);
  for (int k = 0; k < 3; ++k) w[k] = glm::dvec3(sd::kSrgbToXyz[0][k], sd::kSrgbToXyz[1][k], sd::kSrgbToXyz[2][k]);
  return w;
}

glm::dvec3 band_white_rgb(const BandSpace& space) {
  if (space.rgb) return glm::dvec3(1.0);
  return band_white_rgb(space.lmin_nm, space.lmax_nm, space.nbands);
}

glm::dvec3 band_white_rgb(double lmin_nm, double lmax_nm, int nbands) {
  const auto b = rgb_bands(glm::dvec3(1.0), lmin_nm, lmax_nm, nbands, SpectrumUse::Illuminant);
  return xyz_to_linear_srgb(bands_to_xyz(b, lmin_nm, lmax_nm));
}

double d65_normalized(double lambda_nm) {
  static const double inv_y = [] {
    // Y of D65 on the CIE table's 1 nm grid (trapezoid), as rgb2spec_opt fits it.
    double num = 0.0, den = 0.0;
    for (int i = 0; i < sd::kCieCount; ++i) {
      const double step = (i == 0 || i == sd::kCieCount - 1) ? 0.5 : 1.0;
      const double l = sd::kCieFirstNm + i;
      const double x = (l - sd::kD65FirstNm) / sd::kD65StepNm;
      const int k = std::min(int(x), sd::kD65Count - 2);
      const double d = sd::kD65[k] + (x - k) * (sd::kD65[k + 1] - sd::kD65[k]);
      num += sd::kCieY[i] * d * step;
      den += sd::kCieY[i] * step;
    }
    return den / num;
  }();
  const double x = (lambda_nm - sd::kD65FirstNm) / sd::kD65StepNm;
  if (x <= 0.0) return sd::kD65[0] * inv_y;
  if (x >= sd::kD65Count - 1) return sd::kD65[sd::kD65Count - 1] * inv_y;
  const int k = int(x);
  return (sd::kD65[k] + (x - k) * (sd::kD65[k + 1] - sd::kD65[k])) * inv_y;
}

const std::vector<float>& rgb_spectrum_block(double lmin_nm, double lmax_nm, int nbands) {
  check_range(lmin_nm, lmax_nm, nbands);
  static std::mutex mu;
  static std::map<std::tuple<double, double, int>, std::vector<float>> cache;
  std::lock_guard<std::mutex> lock(mu);
  auto key = std::make_tuple(lmin_nm, lmax_nm, nbands);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  namespace rt = rgb_spectrum_table;
  std::vector<float> blk(RGBS_BANDS + std::size_t(nbands) + 1, 0.0f);
  const double lo = RGBS_LAMBDA_MIN, hi = RGBS_LAMBDA_MAX;
  auto node = [&](double l, double w) {
    const double t = std::clamp((l - lo) / (hi - lo), 0.0, 1.0);
    blk.push_back(float(t));
    blk.push_back(float(w));
    blk.push_back(float(w * d65_normalized(l)));
  };
  const double g = 0.5 / std::sqrt(3.0);  // two-point Gauss-Legendre: mid +- g * length
  for (int b = 0; b < nbands; ++b) {
    blk[RGBS_BANDS + b] = float(blk.size());
    const double a = band_edge(lmin_nm, lmax_nm, nbands, b), e = band_edge(lmin_nm, lmax_nm, nbands, b + 1);
    // Pieces cut at D65's 5 nm knots; beyond the tables everything is constant
    // (one node per piece there).
    double u = a;
    while (u < e) {
      double v = std::min(e, (std::floor(u / sd::kD65StepNm) + 1.0) * sd::kD65StepNm);
      if (u < sd::kD65FirstNm) v = std::min(e, double(sd::kD65FirstNm));
      const double last = sd::kD65FirstNm + sd::kD65StepNm * (sd::kD65Count - 1);
      if (u >= last) v = e;
      const double w = (v - u) / (e - a);
      if (u >= last || v <= sd::kD65FirstNm) {
        node(0.5 * (u + v), w);
      } else {
        node(0.5 * (u + v) - g * (v - u), 0.5 * w);
        node(0.5 * (u + v) + g * (v - u), 0.5 * w);
      }
      u = v;
    }
  }
  blk[RGBS_BANDS + nbands] = float(blk.size());
  blk[RGBS_RES] = float(rt::kRes);
  blk[RGBS_ZNODES] = float(blk.size());
  blk.insert(blk.end(), rt::kZNodes, rt::kZNodes + rt::kRes);
  blk[RGBS_COEFFS] = float(blk.size());
  blk.insert(blk.end(), rt::kCoeffs, rt::kCoeffs + std::size_t(3) * rt::kRes * rt::kRes * rt::kRes * 3);
  return cache.emplace(key, std::move(blk)).first->second;
}

}  // namespace tof
