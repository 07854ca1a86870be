// Precision of the histogram reduction (kernels/reduce/film_accumulate.cl,
// histogram_accumulate): one work-item per pixel owns its bins and adds the
// records in a fixed order into double accumulators, relaunch after relaunch.
// Runs the kernel directly through the OpenCL runtime on synthetic records
// and compares one bin holding 10^8 records (10^9 with TOF_LONG_TESTS=1)
// with an exact sum on the host.
//
// Why double: a float accumulator stops growing once the sum reaches 2^24
// times the record value (1.7e7 records of ~1), so at 10^8 records its
// relative error is O(1); even pairwise float sums sit near 1e-7 per level.
// A double accumulator's error after n additions is bounded by n * 2^-53 *
// sum, i.e. 1.1e-8 at n = 10^8 and 1.1e-7 at 10^9 (worst case; rounding
// errors of random-ish values grow like sqrt(n) * 2^-53, ~1e-12). The bound
// we require, 1e-6, therefore holds with margin at 10^9 by the worst-case
// estimate, and the long case checks it directly.
#include "cl/runtime.h"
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
  double film = 0, outside = 0;
  long double exact = 0;
  double float_sum = 0;  // what a float accumulator would give, for contrast
  double seconds = 0;
};

// Accumulates `batches` launches of `per_batch` records (one pixel, one path
// of per_batch records... laid out as spp_batch samples x 1 record), all in
// bin 12 of 0.1 m bins, into one double histogram.
Result accumulate(std::size_t per_batch, int batches) {
  tof::cl::Context ctx(tof::cl::select_device("cpu"));
  REQUIRE_MESSAGE(ctx.device().has_fp64, "the CPU device has no fp64: the reduction would accumulate in float");
  tof::cl::Program prog = ctx.build("tof_program.cl", {"-DTOF_NBANDS=16", "-DTOF_HAS_TRIANGLES"});
  cl_kernel k = prog.kernel("histogram_accumulate");

  RenderParams rp;
  std::memset(&rp, 0, sizeof rp);
  rp.pixel_count = 1;
  rp.film_range_m = 1e30f;  // every record in range
  rp.spp_batch = static_cast<tof_uint>(per_batch);
  rp.records_per_path = 1;
  rp.path_capacity = static_cast<tof_uint>(per_batch);

  // Values log-uniform over [1e-6, 1] (radiance-like, many exponents): their
  // bits reach 2^-44 while the bin's sum is ~10^7-10^8, so a double sum must
  // round on almost every addition (values of one exponent would sum
  // exactly in double and test nothing). Lengths in [1.2, 1.3).
  std::mt19937 gen(12345);
  std::uniform_real_distribution<float> ul(1.2001f, 1.2999f);
  std::uniform_real_distribution<double> ue(std::log(1e-6), 0.0);
  std::vector<float> len(per_batch), val(per_batch);
  long double batch_exact = 0;
  float fsum = 0;
  for (std::size_t i = 0; i < per_batch; ++i) {
    len[i] = ul(gen);
    val[i] = static_cast<float>(std::exp(ue(gen)));
    // Exact in long double (64-bit mantissa): the batch sum is < 2^17 and
    // every value is a multiple of 2^-44.
    batch_exact += val[i];
  }
  const float binsize = 0.1f;
  const cl_uint nbins = 20;
  auto b_params = ctx.alloc(sizeof rp, &rp, CL_MEM_READ_ONLY);
  auto b_len = ctx.upload(len), b_val = ctx.upload(val);
  auto b_hist = ctx.alloc(nbins * sizeof(double));
  auto b_out = ctx.alloc(sizeof(double));
  tof::cl::set_args(k, "histogram_accumulate", b_params, b_len, b_val, b_hist, b_out, binsize, nbins);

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
  auto hist = ctx.download<double>(b_hist, nbins);
  r.outside = ctx.download<double>(b_out, 1)[0];
  for (cl_uint i = 0; i < nbins; ++i)
    if (i != 12) CHECK(hist[i] == 0);
  r.film = hist[12];
  r.exact = batch_exact * batches;  // exact: the same batch every launch
  r.float_sum = double(fsum) * (double(batches) / std::min(batches, 100));
  return r;
}

void check(std::size_t per_batch, int batches) {
  Result r = accumulate(per_batch, batches);
  double rel = double(std::fabs((long double)r.film - r.exact) / r.exact);
  double frel = double(std::fabs((long double)r.float_sum - r.exact) / r.exact);
  const double n = double(per_batch) * batches;
  MESSAGE(n << " records in one bin: relative error " << rel << " (float accumulator: "
                                      << frel << "), " << r.seconds << " s, "
                                      << n / r.seconds / 1e6 << " M records/s");
  CHECK(r.outside == 0);
  CHECK(rel < 1e-6);
  // The data is hard enough that float accumulation fails the same bound.
  CHECK(frel > 1e-6);
}

}  // namespace

TEST_CASE("histogram_accumulate: 10^8 records in one bin sum to 1e-6 relative in double") {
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
