// The cost of an AVX-512 16-lane gather from L1-resident data on this host,
// against the same 16 loads done one by one (BENCHMARKS.md, "Where the lanes kernel's time goes": why
// the lanes kernel blends the hit triangle's vertices in during traversal and
// reads values its lanes share once). Not built by CMake:
//   gcc -O2 -mavx512f bench/gather_bench.c -o /tmp/gather_bench && /tmp/gather_bench
#include <immintrin.h>
#include <stdio.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

// The 16 loads one by one through memory, as a compiler does without gathers.
static inline __m512 loads16(__m512i idx, const float* base) {
  int ix[16] __attribute__((aligned(64)));
  float o[16] __attribute__((aligned(64)));
  _mm512_store_si512(ix, idx);
  for (int l = 0; l < 16; l++) o[l] = base[ix[l]];
  return _mm512_load_ps(o);
}

int main(void) {
  static float data[4096];
  for (int i = 0; i < 4096; i++) data[i] = i * 0.5f;
  const long n = 20000000;
  __m512i idx = _mm512_set_epi32(105, 42, 65, 132, 11, 90, 18, 104, 7, 36, 5, 68, 3, 38, 1, 0);
  __m512 acc = _mm512_setzero_ps();
  double t0 = now();
  for (long i = 0; i < n; i++) {  // independent gathers
    acc = _mm512_add_ps(acc, _mm512_i32gather_ps(idx, data, 4));
    idx = _mm512_xor_si512(idx, _mm512_set1_epi32((int)(i & 1)));
  }
  double t1 = now();
  __m512i chain = idx;
  for (long i = 0; i < n; i++)  // each gather's indices from the one before
    chain = _mm512_and_si512(_mm512_i32gather_epi32(chain, (const int*)data, 4), _mm512_set1_epi32(1023));
  double t2 = now();
  for (long i = 0; i < n; i++) {
    acc = _mm512_add_ps(acc, loads16(idx, data));
    idx = _mm512_xor_si512(idx, _mm512_set1_epi32((int)(i & 1)));
  }
  double t3 = now();
  float s[16];
  int c[16];
  _mm512_storeu_ps(s, acc);
  _mm512_storeu_si512(c, chain);
  printf("gather, independent: %.1f ns\ngather, chained:     %.1f ns\n16 loads one by one: %.1f ns\n(checksum %g %d)\n",
         (t1 - t0) / n * 1e9, (t2 - t1) / n * 1e9, (t3 - t2) / n * 1e9, s[0], c[0]);
  return 0;
}
