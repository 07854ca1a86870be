// The films' "%.9g" formatter (host/film/text_format.h) against printf's in
// the same run: 2 M log-uniform float values (as the films write them, 1e-6
// to 1e-1), best of five passes each, nanoseconds a number and the ratio.
// Not a test, not built by CMake (no dependencies beyond the formatter):
//   g++ -O2 -std=c++17 -Ihost bench/format_bench.cpp host/film/text_format.cpp -o /tmp/format_bench
//   /tmp/format_bench
#include "film/text_format.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

int main() {
  std::mt19937_64 g(3);
  std::uniform_real_distribution<double> ex(-6, -1);
  std::vector<double> v(2000000);
  for (double& x : v) x = double(float(std::pow(10.0, ex(g))));
  auto best_of = [&](auto&& pass) {
    double best = 1e30;
    for (int r = 0; r < 5; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      pass();
      best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    return best / double(v.size()) * 1e9;
  };
  tof::TextBuffer b;
  const double ours = best_of([&] {
    b.clear();
    for (double x : v) {
      b.put(' ');
      b.put_g9(x);
    }
  });
  std::vector<char> out(v.size() * 24);
  std::size_t n = 0;
  const double libc = best_of([&] {
    n = 0;
    for (double x : v) n += std::size_t(std::snprintf(out.data() + n, 24, " %.9g", x));
  });
  std::printf("format_g9 %.1f ns a number, snprintf %.1f ns, ratio %.2f (%zu and %zu bytes)\n", ours, libc,
              libc / ours, b.size(), n);
  return b.size() == n ? 0 : 1;
}
