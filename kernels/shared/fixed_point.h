// The films' exact accumulators (kernels/reduce/film_accumulate.cl, host
// host/film/fixed_point.h): every contribution is rounded once, to nearest
// (ties away from zero), to a signed 128-bit fixed-point number with
// TOF_FX_FRAC_BITS fractional bits, and summed in integers. Integer sums do
// not depend on their order, so a render split by samples or pixels
// (--samples, --pixels, host/film/partial_film.h) merges to the same bits.
// Stored as two 64-bit words per value: [2 i] the low word, [2 i + 1] the
// high word (two's complement).
//   resolution 2^-64 = 5.4e-20 (a contribution below 2^-65 counts 0);
//   range      |sum| < 2^63 = 9.2e18; a contribution of magnitude >= 2^62, a
//              NaN or an infinity sets an error flag, as does a sum past the
//              range: the render then fails, never wraps silently.
#ifndef TOF_FIXED_POINT_H
#define TOF_FIXED_POINT_H
#define TOF_FX_FRAC_BITS 64
#define TOF_FX_MAX_EXP 62         // contributions must be < 2^62 in magnitude
#define TOF_FX_ERR_RANGE 1u       // a contribution >= 2^62 or a sum past +-2^63
#define TOF_FX_ERR_NONFINITE 2u   // a contribution was NaN or infinite
#define TOF_FX_WORDS 2            // 64-bit words per accumulator
#endif
