// The CW-ToF camera (cwtof.h). Conventions, as docs/films.md "cwtof" states
// them: a return of radiance L at path length d adds L to I and
// L w(2 pi f d / c + phase_k) to C(f, k); the sensor's sample is
// q_k = (I + C(f, k)) / 2 + ambient (a correlation with a gate of 0..1, so
// q_k >= 0); the fit q_k = o + a cos(phase_k) + b sin(phase_k) gives
// amplitude 2 hypot(a, b) and phase theta = atan2(-b, a) in [0, 2 pi), so one
// return has theta = 2 pi f d / c; depth is half the path length.
#include "film/cwtof.h"

#include "flatten/flat_scene.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <stdexcept>

namespace tof {
namespace {
constexpr double kC = 299792458.0;
constexpr double kTwoPi = 6.283185307179586476925286766559;
}  // namespace

namespace {
// A^T A for A = [1, cos(phase), sin(phase)] (one row a phase); returns its determinant.
double normal_matrix(const std::vector<double>& phases_rad, double m[3][3]) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[i][j] = 0.0;
  for (double p : phases_rad) {
    const double r[3] = {1.0, std::cos(p), std::sin(p)};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) m[i][j] += r[i] * r[j];
  }
  return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}
}  // namespace

bool cwtof_phases_determined(const std::vector<double>& phases_rad) {
  double m[3][3];
  const double np = double(phases_rad.size());
  return np >= 3 && std::fabs(normal_matrix(phases_rad, m)) > 1e-9 * np * np * np;
}

double cwtof_ambiguity_range(const std::vector<double>& freqs_hz) {
  long long g = 0;
  for (double f : freqs_hz) g = std::gcd(g, std::llround(f));
  return g > 0 ? kC / (2.0 * double(g)) : 0.0;
}

CwTofCamera::CwTofCamera(const FilmSettings& film) : film_(film) {
  const std::size_t nf = film.frequencies_hz.size(), np = film.phases_rad.size();
  channels_ = {"depth", "intensity", "amplitude"};
  if (film.multipath_error) channels_.push_back("error");
  for (std::size_t i = 0; i < nf; ++i) channels_.push_back(fmt::format("phase.{}", i));
  for (std::size_t i = 0; i < nf; ++i) channels_.push_back(fmt::format("amplitude.{}", i));
  for (std::size_t i = 0; i < nf; ++i)
    for (std::size_t j = 0; j < np; ++j) channels_.push_back(fmt::format("corr.{}.{}", i, j));
  // (A^T A)^-1 A^T for A = [1, cos(phase), sin(phase)] (np x 3).
  double m[3][3];
  const double det = normal_matrix(film.phases_rad, m);
  if (!cwtof_phases_determined(film.phases_rad))  // flatten_settings refuses these at the scene's "phases"
    throw std::runtime_error("film \"cwtof\": the phases do not determine amplitude and phase");
  double inv[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int i1 = (j + 1) % 3, i2 = (j + 2) % 3, j1 = (i + 1) % 3, j2 = (i + 2) % 3;
      inv[i][j] = (m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]) / det;
    }
  fit_rows_.assign(3 * np, 0.0);
  for (std::size_t k = 0; k < np; ++k) {
    const double r[3] = {1.0, std::cos(film.phases_rad[k]), std::sin(film.phases_rad[k])};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) fit_rows_[std::size_t(i) * np + k] += inv[i][j] * r[j];
  }
}

void CwTofCamera::fit(const double* q, double* o, double* a, double* b) const {
  const std::size_t np = film_.phases_rad.size();
  double r[3] = {0, 0, 0};
  for (int i = 0; i < 3; ++i)
    for (std::size_t k = 0; k < np; ++k) r[i] += fit_rows_[std::size_t(i) * np + k] * q[k];
  *o = r[0];
  *a = r[1];
  *b = r[2];
}

// Search the wraps of the lowest frequency over [0, unwrap range) for the
// depth whose wrapped depths best match every frequency's (least squared
// phase error, in cycles), then average the frequencies' depths unwrapped
// next to it, weighted by f^2 (phase noise gives depth noise ~ 1 / f).
double CwTofCamera::unwrap(const double* theta) const {
  const auto& f = film_.frequencies_hz;
  const std::size_t nf = f.size();
  std::size_t i0 = 0;
  for (std::size_t i = 1; i < nf; ++i)
    if (f[i] < f[i0]) i0 = i;
  auto lam = [&](std::size_t i) { return kC / (2.0 * f[i]); };
  auto wrapped = [&](std::size_t i) { return theta[i] / kTwoPi * lam(i); };
  const double l0 = lam(i0), r0 = wrapped(i0);
  const long ncand = std::max(1L, long(std::ceil(film_.unwrap_range_m / l0 - 1e-9)));
  double best = r0, best_cost = INFINITY;
  for (long n = 0; n < ncand; ++n) {
    const double cand = r0 + double(n) * l0;
    double cost = 0;
    for (std::size_t j = 0; j < nf; ++j) {
      const double lj = lam(j);
      double e = std::fmod(cand - wrapped(j), lj);
      if (e < -lj / 2) e += lj;
      if (e > lj / 2) e -= lj;
      cost += (e / lj) * (e / lj);
    }
    if (cost < best_cost) best_cost = cost, best = cand;
  }
  double sw = 0, s = 0;
  for (std::size_t j = 0; j < nf; ++j) {
    const double lj = lam(j), rj = wrapped(j);
    const double est = rj + std::round((best - rj) / lj) * lj;
    s += f[j] * f[j] * est;
    sw += f[j] * f[j];
  }
  return s / sw;
}

namespace {
// A Poisson count of mean `mu`. std::poisson_distribution<long long> never
// returns for a mean near 1e30 (and a count past 2^63 has no long long), so
// from a mean of 1e9 on the count is the normal approximation N(mu, mu),
// rounded: the Poisson law's skewness there, 1 / sqrt(mu), is below 3.2e-5.
double shot_noise(double mu, std::mt19937_64& rng, std::normal_distribution<double>& gauss) {
  constexpr double kNormalFrom = 1e9;
  if (mu < kNormalFrom) return double(std::poisson_distribution<long long>(mu)(rng));
  return std::max(0.0, std::round(mu + std::sqrt(mu) * gauss(rng)));
}
}  // namespace

void CwTofCamera::pixel(std::size_t pixel, const double* acc, double inv_spp, double* out) const {
  const std::size_t nf = film_.frequencies_hz.size(), np = film_.phases_rad.size();
  const double I = acc[0] * inv_spp;
  std::vector<double> q(nf * np);
  for (std::size_t k = 0; k < nf * np; ++k) q[k] = 0.5 * (I + acc[1 + k] * inv_spp) + film_.ambient;
  if (film_.electrons > 0.0) {
    // Sensor: mu = electrons * q photo-electrons; Poisson counts (shot
    // noise), Gaussian read noise, clipped to [0, fullwell], quantised by the
    // ADC to round(N / step) of step = fullwell / (2^bits - 1); back in
    // radiance units.
    std::seed_seq seq{film_.noise_seed, std::uint32_t(pixel), std::uint32_t(std::uint64_t(pixel) >> 32)};
    std::mt19937_64 rng(seq);
    std::normal_distribution<double> gauss(0.0, 1.0);
    for (double& v : q) {
      double n = film_.electrons * v;
      if (film_.shot_noise) n = shot_noise(std::max(0.0, n), rng, gauss);
      if (film_.read_noise > 0.0) n += film_.read_noise * gauss(rng);
      if (film_.full_well > 0.0) n = std::clamp(n, 0.0, film_.full_well);
      if (film_.adc_bits > 0) {
        const double levels = std::ldexp(1.0, film_.adc_bits) - 1.0, step = film_.full_well / levels;
        n = std::clamp(std::round(n / step), 0.0, levels) * step;
      }
      v = n / film_.electrons;
    }
  }
  std::vector<double> theta(nf), amp(nf);
  for (std::size_t i = 0; i < nf; ++i) {
    double o, a, b;
    fit(&q[i * np], &o, &a, &b);
    amp[i] = 2.0 * std::hypot(a, b);
    double t = std::atan2(-b, a);
    theta[i] = t < 0 ? t + kTwoPi : t;
  }
  std::size_t c = 0;
  const double depth = unwrap(theta.data());
  out[c++] = depth;
  out[c++] = I;
  out[c++] = std::accumulate(amp.begin(), amp.end(), 0.0) / double(nf);
  if (film_.multipath_error) {
    const double hits = acc[1 + nf * np + 1];
    out[c++] = hits > 0 ? depth - 0.5 * acc[1 + nf * np] / hits : 0.0;
  }
  for (std::size_t i = 0; i < nf; ++i) out[c++] = theta[i];
  for (std::size_t i = 0; i < nf; ++i) out[c++] = amp[i];
  for (double v : q) out[c++] = v;
}

}  // namespace tof
