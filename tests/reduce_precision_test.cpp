// Precision of the histogram reduction (kernels/reduce/film_accumulate.cl,
// histogram_accumulate): one work-item per pixel owns its bins and adds the
// records into exact accumulators (128-bit fixed point, 64 fractional bits:
// kernels/shared/fixed_point.h), relaunch after relaunch. Runs the kernel
// directly through the OpenCL runtime on synthetic records and compares one
// bin holding 10^8 records (10^9 with TOF_LONG_TESTS=1) with the exact sum on
// the host.
//
// The records are floats >= 1e-6, so multiples of 2^-44: each is exact in
// the fixed point, and the bin must equal the host's integer sum bit for bit
// (the former double accumulators were off by up to n 2^-53 of the sum, 1e-8
// at 10^8). A float accumulator, for contrast, stops growing once the sum
// reaches 2^24 times the record value, so at 10^8 records its relative
// error is O(1).
//
// Also: contributions out of the fixed point's range (>= 2^62, NaN, inf) set
// the kernel's error flag instead of wrapping.
#include "cl/runtime.h"
#include "film/fixed_point.h"
#include "shared/render_types.h"

#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

namespace {

struct Result {
  tof::fx::Int film = 0, outside = 0, exact = 0;
  std::uint32_t err = 0;
  double float_sum = 0;  // what a float accumulator would give, for contrast
  double seconds = 0;
};

// The program that holds the film reductions (the histogram's is tested
// here), with the options of the corner scene's ToF renders (one flat band,
// triangles, packets), which the render tests build too: the reduction does
// not depend on them, and a cold build of a program of its own cost this
// test most of its time.
tof::cl::Program reduce_program(tof::cl::Context& ctx) {
  return ctx.build("tof_program.cl", {"-DTOF_NBANDS=1", "-DTOF_HAS_TRIANGLES", "-DTOF_RAYS_PER_ITEM=16"});
}

// One pixel, one record a path, every record in range: the parameters both
// cases launch histogram_accumulate with (spp_batch and path_capacity per launch).
RenderParams one_pixel_params() {
  RenderParams rp;
  std::memset(&rp, 0, sizeof rp);
  rp.pixel_count = 1;
  rp.film_range_m = 1e30f;
  rp.records_per_path = 1;
  return rp;
}

// Accumulates `batches` launches of `per_batch` records (one pixel, one path
// of per_batch records... laid out as spp_batch samples x 1 record), all in
// bin 12 of 0.1 m bins, into one double histogram.
Result accumulate(std::size_t per_batch, int batches) {
  tof::cl::Context ctx(tof::cl::select_device("cpu"));
  tof::cl::Program prog = reduce_program(ctx);
  cl_kernel k = prog.kernel("histogram_accumulate");

  RenderParams rp = one_pixel_params();
  rp.spp_batch = static_cast<tof_uint>(per_batch);
  rp.path_capacity = static_cast<tof_uint>(per_batch);

  // Values log-uniform over [1e-6, 1] (radiance-like, many exponents): their
  // bits reach 2^-44 while the bin's sum is ~10^7-10^8, so a double sum must
  // round on almost every addition (values of one exponent would sum
  // exactly in double and test nothing). Lengths in [1.2, 1.3).
  std::mt19937 gen(12345);
  std::uniform_real_distribution<float> ul(1.2001f, 1.2999f);
  std::uniform_real_distribution<double> ue(std::log(1e-6), 0.0);
  std::vector<float> len(per_batch), val(per_batch);
  tof::fx::Int batch_exact = 0;
  float fsum = 0;
  for (std::size_t i = 0; i < per_batch; ++i) {
    len[i] = ul(gen);
    val[i] = static_cast<float>(std::exp(ue(gen)));
    batch_exact += tof::fx::from_double(val[i]);  // exact: a multiple of 2^-44
  }
  const float binsize = 0.1f;
  const cl_uint nbins = 20;
  auto b_params = ctx.alloc(sizeof rp, &rp, CL_MEM_READ_ONLY);
  auto b_len = ctx.upload(len), b_val = ctx.upload(val);
  auto b_hist = ctx.alloc(nbins * 16);
  auto b_out = ctx.alloc(16);
  auto b_err = ctx.alloc(4);
  ctx.fill_zero(b_hist);
  ctx.fill_zero(b_out);
  ctx.fill_zero(b_err);
  tof::cl::set_args(k, "histogram_accumulate", b_params, b_len, b_val, b_hist, b_out, binsize, nbins, b_err);

  Result r;
  auto t0 = std::chrono::steady_clock::now();
  for (int b = 0; b < batches; ++b) {
    ctx.launch(k, 1, 0, "histogram_accumulate");
    // Contrast: float accumulation of the same sequence (only while it still
    // means something; it saturates long before 10^8).
    if (b < 100)
      for (float v : val) fsum += v;
  }
  ctx.finish();
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  auto hist = tof::fx::from_word_pairs(ctx.download<std::uint64_t>(b_hist, 2 * nbins));
  r.outside = tof::fx::from_word_pairs(ctx.download<std::uint64_t>(b_out, 2))[0];
  r.err = ctx.download<cl_uint>(b_err, 1)[0];
  for (cl_uint i = 0; i < nbins; ++i)
    if (i != 12) CHECK(hist[i] == 0);
  r.film = hist[12];
  r.exact = batch_exact * batches;  // the same batch every launch
  r.float_sum = double(fsum) * (double(batches) / std::min(batches, 100));
  return r;
}

void check(std::size_t per_batch, int batches) {
  Result r = accumulate(per_batch, batches);
  const double exact = tof::fx::to_double(r.exact);
  double frel = std::fabs(r.float_sum - exact) / exact;
  const double n = double(per_batch) * batches;
  MESSAGE(n << " records in one bin: sum " << tof::fx::to_double(r.film) << ", exact " << exact
            << " (float accumulator: relative error " << frel << "), " << r.seconds << " s, " << n / r.seconds / 1e6
            << " M records/s");
  CHECK(r.err == 0);
  CHECK(r.outside == 0);
  CHECK(r.film == r.exact);  // every bit
  // The data is hard enough that float accumulation is far off.
  CHECK(frel > 1e-6);
}

}  // namespace

TEST_CASE("histogram_accumulate: 10^8 records in one bin sum exactly in the fixed-point accumulators") {
  // 100 launches of 10^6 records (about 1 s on 2 cores).
  check(1000000, 100);
}

TEST_CASE("histogram_accumulate: 10^9 records in one bin (TOF_LONG_TESTS=1)") {
  const char* env = std::getenv("TOF_LONG_TESTS");
  if (!env || std::string(env) != "1") {
    MESSAGE("skipped: set TOF_LONG_TESTS=1 to accumulate 10^9 records (1000 launches of 10^6)");
    return;
  }
  check(1000000, 1000);
}

TEST_CASE("histogram_accumulate: contributions past 2^62, NaN and infinity set the error flag, never wrap") {
  tof::cl::Context ctx(tof::cl::select_device("cpu"));
  tof::cl::Program prog = reduce_program(ctx);
  cl_kernel k = prog.kernel("histogram_accumulate");
  RenderParams rp = one_pixel_params();
  auto run = [&](std::vector<float> val) {
    rp.spp_batch = rp.path_capacity = static_cast<tof_uint>(val.size());
    std::vector<float> len(val.size(), 0.05f);
    auto b_params = ctx.alloc(sizeof rp, &rp, CL_MEM_READ_ONLY);
    auto b_len = ctx.upload(len), b_val = ctx.upload(val);
    auto b_hist = ctx.alloc(2 * 16), b_out = ctx.alloc(16), b_err = ctx.alloc(4);
    ctx.fill_zero(b_hist);
    ctx.fill_zero(b_out);
    ctx.fill_zero(b_err);
    tof::cl::set_args(k, "histogram_accumulate", b_params, b_len, b_val, b_hist, b_out, 0.1f, cl_uint(2), b_err);
    ctx.launch(k, 1, 0, "histogram_accumulate");
    ctx.finish();
    auto h = tof::fx::from_word_pairs(ctx.download<std::uint64_t>(b_hist, 4));
    return std::make_pair(ctx.download<cl_uint>(b_err, 1)[0], h[0]);
  };
  const float big = std::ldexp(1.0f, 61);  // the largest power of two allowed
  CHECK(run({big, -big, 1.5f}).first == 0);
  CHECK(run({big, -big, 1.5f}).second == tof::fx::from_double(1.5));
  CHECK(run({-0.75f, 0.25f}).second == tof::fx::from_double(-0.5));
  // 2^-65 rounds away from zero to 2^-64; 2^-66 to 0.
  CHECK(run({std::ldexp(1.0f, -65)}).second == 1);
  CHECK(run({std::ldexp(1.0f, -66)}).second == 0);
  CHECK(run({std::ldexp(1.0f, 62)}).first == TOF_FX_ERR_RANGE);
  CHECK(run({1.0f, NAN}).first == TOF_FX_ERR_NONFINITE);
  CHECK(run({INFINITY}).first == TOF_FX_ERR_NONFINITE);
  // Four contributions of 2^61 sum to 2^63: past the range of the sum.
  CHECK(run({big, big, big, big}).first == TOF_FX_ERR_RANGE);
  CHECK(run({big, big, big}).first == 0);
}
