// tof_mod (kernels/shared/fast_mod.h): x % n by the magic multiplier, on the
// host and on the device (scalar and 16 lanes, as the lanes kernel uses it),
// against the % operator. The padded Sobol' sampler's permutation depends on
// it (common/ld_lanes.cl ld_permute), so a wrong quotient would change which sample
// index a pixel's dimension takes and break its stratification.
#include "cl/runtime.h"
#include "shared/fast_mod.h"

#include <doctest/doctest.h>

#include <cstdint>
#include <random>
#include <vector>

using namespace tof;

namespace {

// Divisors: every n below 5000, powers of two and their neighbours, 2000
// random ones, the top of the range.
std::vector<std::uint32_t> divisors() {
  std::vector<std::uint32_t> d;
  for (std::uint32_t n = 2; n < 5000; ++n) d.push_back(n);
  for (int k = 1; k < 32; ++k) {
    d.push_back(std::uint32_t(1) << k);
    d.push_back((std::uint32_t(1) << k) + 1u);
    if (k > 1) d.push_back((std::uint32_t(1) << k) - 1u);  // n >= 2
  }
  std::mt19937 g(7);
  for (int i = 0; i < 2000; ++i) d.push_back(std::max<std::uint32_t>(2u, g()));
  d.push_back(0xFFFFFFFFu);
  d.push_back(0xFFFFFFFEu);
  return d;
}

// Numerators for n: 0, 1, multiples of n and their neighbours, the top of the
// range and random values; 64 of them (a multiple of 16).
std::vector<std::uint32_t> numerators(std::uint32_t n, std::mt19937& g) {
  const std::uint32_t top = 0xFFFFFFFFu / n * n;
  std::vector<std::uint32_t> x = {0u, 1u, n - 1u, n, n + 1u, top, top - 1u, 0xFFFFFFFFu, 0xFFFFFFFEu, 2u * n - 1u};
  while (x.size() < 64) x.push_back(g());
  return x;
}

}  // namespace

TEST_CASE("fast_mod: tof_mod equals % on the host for every tested divisor and numerator") {
  std::mt19937 g(1);
  long long checked = 0, wrong = 0;
  for (std::uint32_t n : divisors()) {
    const std::uint32_t m = tof_mod_magic(n);
    for (std::uint32_t x : numerators(n, g)) {
      wrong += tof_mod(x, n, m) != x % n;
      ++checked;
    }
  }
  CHECK(checked > 400000);
  CHECK(wrong == 0);
  // A wrong magic (one less) fails: the check above can fail.
  int off = 0;
  for (std::uint32_t n : {3u, 7u, 100u, 1000u, 12345u})
    for (std::uint32_t x = 0xFFFFFF00u; x != 0; ++x) off += tof_mod(x, n, tof_mod_magic(n) - 1u) != x % n;
  CHECK(off > 0);
}

TEST_CASE("fast_mod: the device's tof_mod, scalar and in 16 lanes, equals %") {
  auto dev = cl::select_device("cpu");
  cl::Context ctx(dev);
  auto prog = ctx.build("tests/fast_mod_probe.cl", {});
  std::mt19937 g(2);
  std::vector<std::uint32_t> all = divisors();
  // A spread of the divisors (every device call is a launch).
  std::vector<std::uint32_t> ns;
  for (std::size_t i = 0; i < all.size(); i += 37) ns.push_back(all[i]);
  ns.push_back(0xFFFFFFFFu);
  long long wrong = 0;
  for (std::uint32_t n : ns) {
    std::vector<std::uint32_t> x = numerators(n, g);
    auto bx = ctx.upload(x);
    auto bs = ctx.alloc(x.size() * 4);
    auto bl = ctx.alloc(x.size() * 4);
    cl_kernel ks = prog.kernel("mod_scalar"), kl = prog.kernel("mod_lanes");
    const cl_uint m = tof_mod_magic(n), count = cl_uint(x.size());
    cl::set_args(ks, "mod_scalar", bx, bs, cl_uint(n), m, count);
    cl::set_args(kl, "mod_lanes", bx, bl, cl_uint(n), m, cl_uint(count / 16));
    ctx.launch(ks, count, 0, "mod_scalar");
    ctx.launch(kl, count / 16, 0, "mod_lanes");
    ctx.finish();
    auto s = ctx.download<std::uint32_t>(bs, x.size());
    auto l = ctx.download<std::uint32_t>(bl, x.size());
    for (std::size_t i = 0; i < x.size(); ++i) {
      wrong += s[i] != x[i] % n;
      wrong += l[i] != x[i] % n;
    }
  }
  CHECK(ns.size() > 150);
  CHECK(wrong == 0);
}
