// Reduction kernels: one work-item per pixel of the batch owns that pixel's
// accumulators, so sums need no atomics. Accumulators are exact: each
// contribution is rounded once to a 128-bit fixed-point integer and summed in
// integers (reduce/fixed_point.cl, shared/fixed_point.h), so the sum does not
// depend on the order of the samples, and renders split by samples or pixels
// merge to the same bits (host/film/partial_film.h). The arithmetic before
// the rounding (cos of the phase, filter weights) is in acc_t: double where
// the device has fp64. `err` collects the TOF_FX_ERR_* flags of the launch.
// Each kernel's host side (its accumulators per pixel, its arguments, the
// pixels it writes) is its film's class in host/film/film_<kind>.cpp.
#include "shared/render_types.h"
#include "shared/filter_params.h"
#include "shared/image_tile.h"
#include "reduce/fixed_point.cl"
#include "reduce/histogram_bin.cl"  // acc_t, histogram_bin

// A sample's first-hit length (camera -> first hit -> light), summed with a
// count where the sample hit (first_len >= 0): the groundtruth film's d, the
// cwtof film's multipath reference. Returns whether it hit.
inline bool add_first_len(__global const float* first_len, ulong path, fx_t* sum, uint* hits, uint* err) {
  float fl = first_len[path];
  if (!(fl >= 0.0f)) return false;
  fx_add(sum, fx_from_float(fl, err), err);
  *hits += 1;
  return true;
}

// Histogram: bin floor(length / binsize) (histogram_bin); records at or past
// the range are counted in out_of_range (energy) instead. trace_lanes bins
// its records the same way itself where it can (RenderParams.lanes_accumulate).
__kernel void histogram_accumulate(__constant RenderParams* P, __global const float* rec_len,
                                   __global const float* rec_val, __global ulong* hist,
                                   __global ulong* out_of_range, float binsize, uint nbins,
                                   __global uint* err_flags) {
  uint lp = get_global_id(0);
  if (lp >= P->pixel_count) return;
  __global ulong* h = hist + (ulong)lp * nbins * 2;
  fx_t outside = fx_zero();
  uint err = 0;
  uint rpp = P->records_per_path;
  for (uint s = 0; s < P->spp_batch; ++s) {
    ulong base = ((ulong)lp * P->spp_batch + s) * rpp;
    for (uint k = 0; k < rpp; ++k) {
      float v = rec_val[base + k];
      if (v == 0.0f) continue;
      uint bin = histogram_bin(P, rec_len[base + k], binsize, nbins);
      fx_t q = fx_from_float(v, &err);
      if (bin < nbins)
        fx_add_global(h, bin, q, &err);
      else
        fx_add(&outside, q, &err);
    }
  }
  fx_add_global(out_of_range, lp, outside, &err);
  fx_report(err_flags, err);
}

// Continuous-wave correlation: sum of L * cos(2 pi f d / c + phase) per
// (frequency, phase), frequency-major.
__kernel void signal_accumulate(__constant RenderParams* P, __global const float* rec_len,
                                __global const float* rec_val, __global const acc_t* freqs,
                                __global const acc_t* phases, uint nfreq, uint nphase,
                                __global ulong* signal, __global uint* err_flags) {
  uint lp = get_global_id(0);
  if (lp >= P->pixel_count) return;
  __global ulong* out = signal + (ulong)lp * nfreq * nphase * 2;
  uint rpp = P->records_per_path, err = 0;
  for (uint s = 0; s < P->spp_batch; ++s) {
    ulong base = ((ulong)lp * P->spp_batch + s) * rpp;
    for (uint k = 0; k < rpp; ++k) {
      float v = rec_val[base + k];
      if (v == 0.0f) continue;
      acc_t len = rec_len[base + k];
      for (uint f = 0; f < nfreq; ++f) {
        acc_t w = (acc_t)2 * ACC_PI * freqs[f] * len / ACC_C_M_PER_S;
        for (uint p = 0; p < nphase; ++p)
          fx_add_global(out, f * nphase + p, fx_from_acc((acc_t)v * cos(w + phases[p]), &err), &err);
      }
    }
  }
  fx_report(err_flags, err);
}

// CW-ToF camera (Film "cwtof"): per pixel [I, C(f, p)..., sum first_len, hits]:
// I = sum L, C(f, p) = sum L w(2 pi f d / c + phase_p) frequency-major, w
// the waveform (nwave == 0: cos; else a table of nwave samples over one
// period, linearly interpolated), and the first-hit lengths of the samples
// that hit (the groundtruth film's d, for the multipath error map).
__kernel void cwtof_accumulate(__constant RenderParams* P, __global const float* rec_len,
                               __global const float* rec_val, __global const float* first_len,
                               __global const acc_t* freqs, __global const acc_t* phases, uint nfreq,
                               uint nphase, __global const acc_t* wave, uint nwave, __global ulong* acc,
                               __global uint* err_flags) {
  uint lp = get_global_id(0);
  if (lp >= P->pixel_count) return;
  const uint per = 3 + nfreq * nphase;
  __global ulong* out = acc + (ulong)lp * per * 2;
  uint rpp = P->records_per_path, err = 0, hits = 0;
  fx_t sum_first = fx_zero(), total = fx_zero();
  for (uint s = 0; s < P->spp_batch; ++s) {
    ulong path = (ulong)lp * P->spp_batch + s;
    add_first_len(first_len, path, &sum_first, &hits, &err);
    ulong base = path * rpp;
    for (uint k = 0; k < rpp; ++k) {
      float v = rec_val[base + k];
      if (v == 0.0f) continue;
      fx_add(&total, fx_from_float(v, &err), &err);
      acc_t len = rec_len[base + k];
      for (uint f = 0; f < nfreq; ++f) {
        acc_t w = (acc_t)2 * ACC_PI * freqs[f] * len / ACC_C_M_PER_S;
        for (uint p = 0; p < nphase; ++p) {
          acc_t x = w + phases[p], c;
          if (nwave == 0) {
            c = cos(x);
          } else {
            acc_t t = x / ((acc_t)2 * ACC_PI);
            t = (t - floor(t)) * (acc_t)nwave;
            uint i = min((uint)t, nwave - 1);
            acc_t fr = t - (acc_t)i;
            c = wave[i] * (1 - fr) + wave[(i + 1) % nwave] * fr;
          }
          fx_add_global(out, 1 + f * nphase + p, fx_from_acc((acc_t)v * c, &err), &err);
        }
      }
    }
  }
  fx_add_global(out, 0, total, &err);
  fx_add_global(out, per - 2, sum_first, &err);
  fx_add_global(out, per - 1, fx_from_count(hits), &err);
  fx_report(err_flags, err);
}

// Time-gated images (Film "gated"): per pixel and gate g, the radiance of
// the records with gate_lo[g] <= length < gate_hi[g].
__kernel void gated_accumulate(__constant RenderParams* P, __global const float* rec_len,
                               __global const float* rec_val, __global const acc_t* gate_lo,
                               __global const acc_t* gate_hi, uint ngates, __global ulong* acc,
                               __global uint* err_flags) {
  uint lp = get_global_id(0);
  if (lp >= P->pixel_count) return;
  __global ulong* out = acc + (ulong)lp * ngates * 2;
  uint rpp = P->records_per_path, err = 0;
  for (uint s = 0; s < P->spp_batch; ++s) {
    ulong base = ((ulong)lp * P->spp_batch + s) * rpp;
    for (uint k = 0; k < rpp; ++k) {
      float v = rec_val[base + k];
      if (v == 0.0f) continue;
      acc_t len = rec_len[base + k];
      fx_t q = fx_from_float(v, &err);
      for (uint g = 0; g < ngates; ++g)
        if (len >= gate_lo[g] && len < gate_hi[g]) fx_add_global(out, g, q, &err);
    }
  }
  fx_report(err_flags, err);
}

// Ground truth: per pixel, over the samples that hit, the sums of the
// first-hit lengths (camera -> first hit -> light), their count, the
// radiance, and the sums of the first hits' distances and depths.
// acc = [sum_len, hits, sum_L, sum_distance, sum_depth] per pixel.
__kernel void groundtruth_accumulate(__constant RenderParams* P, __global const float* rec_val,
                                     __global const float* first_len, __global const float2* first_hit,
                                     __global ulong* acc,
                                     __global uint* err_flags) {
  uint lp = get_global_id(0);
  if (lp >= P->pixel_count) return;
  uint rpp = P->records_per_path, err = 0, hits = 0;
  fx_t sum_len = fx_zero(), sum_l = fx_zero(), sum_dist = fx_zero(), sum_depth = fx_zero();
  for (uint s = 0; s < P->spp_batch; ++s) {
    ulong path = (ulong)lp * P->spp_batch + s;
    if (add_first_len(first_len, path, &sum_len, &hits, &err)) {
      float2 fh = first_hit[path];
      fx_add(&sum_dist, fx_from_float(fh.x, &err), &err);
      fx_add(&sum_depth, fx_from_float(fh.y, &err), &err);
    }
    for (uint k = 0; k < rpp; ++k) fx_add(&sum_l, fx_from_float(rec_val[path * rpp + k], &err), &err);
  }
  fx_add_global(acc, (ulong)lp * 5 + 0, sum_len, &err);
  fx_add_global(acc, (ulong)lp * 5 + 1, fx_from_count(hits), &err);
  fx_add_global(acc, (ulong)lp * 5 + 2, sum_l, &err);
  fx_add_global(acc, (ulong)lp * 5 + 3, sum_dist, &err);
  fx_add_global(acc, (ulong)lp * 5 + 4, sum_depth, &err);
  fx_report(err_flags, err);
}

// Image film: each pixel gathers the samples of the pixels around it, weighted
// by the reconstruction filter (pbrt's filters, evaluated in film space).
// acc = [X, Y, Z, L, weight] per pixel of the tile's interior. The batch
// traces one tile with its halo (shared/image_tile.h, host/render/image_tiles.h);
// its interior pixels are the work-items.
inline float mitchell_1d(float x, float B, float C) {
  x = fabs(2.0f * x);
  if (x > 1.0f)
    return ((-B - 6 * C) * x * x * x + (6 * B + 30 * C) * x * x + (-12 * B - 48 * C) * x +
            (8 * B + 24 * C)) * (1.0f / 6.0f);
  return ((12 - 9 * B - 6 * C) * x * x * x + (-18 + 12 * B + 6 * C) * x * x + (6 - 2 * B)) *
         (1.0f / 6.0f);
}
inline float sinc_1d(float x, float tau) {
  x = fabs(x);
  if (x < 1e-5f) return 1.0f;
  if (x > 1.0f) return 0.0f;
  x *= M_PI_F;
  float s = sin(x * tau) / (x * tau);
  float l = sin(x) / x;
  return s * l;
}
inline float filter_eval(__constant FilterParams* F, float dx, float dy) {
  if (fabs(dx) > F->xwidth || fabs(dy) > F->ywidth) return 0.0f;
  switch (F->type) {
    case TOF_FILTER_GAUSSIAN:
      return fmax(0.0f, exp(-F->alpha * dx * dx) - F->exp_x) *
             fmax(0.0f, exp(-F->alpha * dy * dy) - F->exp_y);
    case TOF_FILTER_MITCHELL:
      return mitchell_1d(dx / F->xwidth, F->b, F->c) * mitchell_1d(dy / F->ywidth, F->b, F->c);
    case TOF_FILTER_TRIANGLE:
      return fmax(0.0f, F->xwidth - fabs(dx)) * fmax(0.0f, F->ywidth - fabs(dy));
    case TOF_FILTER_SINC:
      return sinc_1d(dx / F->xwidth, F->tau) * sinc_1d(dy / F->ywidth, F->tau);
    default:  // TOF_FILTER_BOX
      return 1.0f;
  }
}

__kernel void image_accumulate(__constant RenderParams* P, __constant FilterParams* F, __constant ImageTile* T,
                               __global const float* radiance, __global const float2* film_pos,
                               __global const float* band_xyz, __global ulong* acc, __global uint* err_flags) {
  uint i = get_global_id(0);
  if (i >= (uint)T->w * (uint)T->h) return;
  int x = T->x0 + (int)(i % (uint)T->w), y = T->y0 + (int)(i / (uint)T->w);
  float cx = (float)x + 0.5f, cy = (float)y + 0.5f;
  // The neighbours a sample can reach from, clipped to the traced pixels
  // (the interior and its halo clipped to the film: the neighbours on the
  // film, whatever the tile).
  int y_lo = max(T->ty0, y - T->halo_y), y_hi = min(T->ty0 + T->th - 1, y + T->halo_y);
  int x_lo = max(T->tx0, x - T->halo_x), x_hi = min(T->tx0 + T->tw - 1, x + T->halo_x);
  fx_t X = fx_zero(), Y = fx_zero(), Z = fx_zero(), L = fx_zero(), W = fx_zero();
  uint err = 0;
  for (int ny = y_lo; ny <= y_hi; ++ny)
    for (int nx = x_lo; nx <= x_hi; ++nx) {
      uint q = (uint)((ny - T->ty0) * T->tw + (nx - T->tx0));
      for (uint s = 0; s < P->spp_batch; ++s) {
        uint path = q * P->spp_batch + s;
        float2 fp = film_pos[path];
        float wt = filter_eval(F, fp.x - cx, fp.y - cy);
        if (wt == 0.0f) continue;
        float px = 0, py = 0, pz = 0, pl = 0;
        for (int b = 0; b < TOF_NBANDS; ++b) {
#ifdef TOF_BAND_MAJOR
          float r = radiance[b * P->path_capacity + path];
#else
          float r = radiance[path * TOF_NBANDS + b];
#endif
          px += r * band_xyz[3 * b + 0];
          py += r * band_xyz[3 * b + 1];
          pz += r * band_xyz[3 * b + 2];
          pl += r;
        }
        if (py > F->max_y) {
          float s = F->max_y / py;
          px *= s;
          py *= s;
          pz *= s;
          pl *= s;
        }
        fx_add(&X, fx_from_float(wt * px, &err), &err);
        fx_add(&Y, fx_from_float(wt * py, &err), &err);
        fx_add(&Z, fx_from_float(wt * pz, &err), &err);
        fx_add(&L, fx_from_float(wt * pl * (1.0f / TOF_NBANDS), &err), &err);
        fx_add(&W, fx_from_float(wt, &err), &err);
      }
    }
  fx_add_global(acc, (ulong)i * 5 + 0, X, &err);
  fx_add_global(acc, (ulong)i * 5 + 1, Y, &err);
  fx_add_global(acc, (ulong)i * 5 + 2, Z, &err);
  fx_add_global(acc, (ulong)i * 5 + 3, L, &err);
  fx_add_global(acc, (ulong)i * 5 + 4, W, &err);
  fx_report(err_flags, err);
}
