// The CW-ToF camera of Film "cwtof" (docs/films.md, "cwtof"): from a pixel's
// accumulators (kernels/reduce/film_accumulate.cl cwtof_accumulate: I, the
// correlations C(f, p), the first-hit lengths) to the samples a sensor reads
// (with its noise), amplitude and phase per frequency, the unwrapped depth
// and the multipath error. The Python twin is python/toftracer/cwtof.py.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tof {

struct FilmSettings;

// Unambiguous depth of a set of frequencies: c / (2 gcd), gcd over whole Hz.
double cwtof_ambiguity_range(const std::vector<double>& freqs_hz);

// Whether the correlation samples at these phases determine offset,
// amplitude and phase (the least-squares fit's normal matrix is regular):
// three or more phases, not all equal modulo pi.
bool cwtof_phases_determined(const std::vector<double>& phases_rad);

class CwTofCamera {
 public:
  explicit CwTofCamera(const FilmSettings& film);
  // Output channels, in order: depth, intensity, amplitude, [error,]
  // phase.<i>, amplitude.<i> per frequency, corr.<i>.<j> per sample.
  const std::vector<std::string>& channels() const { return channels_; }
  // acc: 3 + nfreq * nphase sums over spp samples (I, C(f, p)..., sum first
  // length, hits); out: channels().size() values. `pixel` keys the noise.
  void pixel(std::size_t pixel, const double* acc, double inv_spp, double* out) const;

  // The pieces, public for the tests.
  // Least squares q_k = o + a cos(phase_k) + b sin(phase_k) over the phases.
  void fit(const double* q, double* o, double* a, double* b) const;
  // Depth from the phases theta_i in [0, 2 pi) of every frequency.
  double unwrap(const double* theta) const;

 private:
  const FilmSettings& film_;
  std::vector<std::string> channels_;
  std::vector<double> fit_rows_;  // pseudo-inverse of [1, cos, sin] over the phases (3 x nphase)
};

}  // namespace tof
