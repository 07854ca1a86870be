// rgb2spec_opt OUT.cpp RES — the build-time optimiser of the RGB -> spectrum
// table (Jakob and Hanika 2019, "A Low-Dimensional Function Space for
// Efficient Spectral Upsampling"; the table layout follows pbrt-v4's
// RGBToSpectrumTable). Run by CMake; writes a C++ source holding the table.
//
// Every RGB colour in [0, 1]^3 of linear sRGB gets a spectrum
//     s(lambda) = S(c0 t^2 + c1 t + c2),  S(x) = 1/2 + x / (2 sqrt(1 + x^2)),
//     t = (lambda - 360 nm) / (830 nm - 360 nm),
// smooth and bounded in (0, 1), whose colour as a reflectance under the
// colour space's illuminant (D65) is the RGB: M_XYZ->sRGB * integral of
// s * D65 * (xbar, ybar, zbar) / integral of D65 * ybar. The coefficients are
// found by Gauss-Newton on the CIELAB difference (a finite-difference
// Jacobian), walking the table outwards from a start brightness so each
// solve starts from its neighbour's solution.
//
// Table (res^3 x 3 x 3 floats): for each maximum channel m (0 r, 1 g, 2 b),
// brightness index k (z = rgb[m] = zNodes[k], zNodes[k] = smoothstep twice of
// k / (res-1)), j, i (y = rgb[(m+2)%3] / z = j / (res-1), x = rgb[(m+1)%3] / z
// = i / (res-1)): c0, c1, c2. kernels/shared/rgb_spectrum.h reads it.
#include "flatten/spectrum.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

namespace sd = tof::spectrum_data;

namespace {

constexpr double kLambdaMin = 360.0, kLambdaMax = 830.0;
constexpr int kSamples = 471;  // the CIE table's 1 nm samples

// Per sample: t, and the XYZ weights (cmf * D65 * trapezoid step / norm).
std::array<double, kSamples> g_t;
std::array<std::array<double, 3>, kSamples> g_w;
double g_white[3];  // XYZ of D65 (Y = 1), the CIELAB white

double d65(double l) {
  const double x = (l - sd::kD65FirstNm) / sd::kD65StepNm;
  if (x <= 0) return sd::kD65[0];
  if (x >= sd::kD65Count - 1) return sd::kD65[sd::kD65Count - 1];
  const int i = int(x);
  const double f = x - i;
  return sd::kD65[i] * (1 - f) + sd::kD65[i + 1] * f;
}

void init_tables() {
  double norm = 0.0;
  for (int i = 0; i < kSamples; ++i) {
    const double l = sd::kCieFirstNm + i;
    const double step = (i == 0 || i == kSamples - 1) ? 0.5 : 1.0;
    g_t[i] = (l - kLambdaMin) / (kLambdaMax - kLambdaMin);
    const double e = d65(l) * step;
    g_w[i] = {sd::kCieX[i] * e, sd::kCieY[i] * e, sd::kCieZ[i] * e};
    norm += g_w[i][1];
  }
  g_white[0] = g_white[1] = g_white[2] = 0.0;
  for (auto& w : g_w)
    for (int c = 0; c < 3; ++c) {
      w[c] /= norm;
      g_white[c] += w[c];
    }
}

double lab_f(double t) {
  const double d = 6.0 / 29.0;
  return t > d * d * d ? std::cbrt(t) : t / (3 * d * d) + 4.0 / 29.0;
}

void xyz_to_lab(const double* xyz, double* lab) {
  const double fx = lab_f(xyz[0] / g_white[0]), fy = lab_f(xyz[1] / g_white[1]),
               fz = lab_f(xyz[2] / g_white[2]);
  lab[0] = 116 * fy - 16;
  lab[1] = 500 * (fx - fy);
  lab[2] = 200 * (fy - fz);
}

double lab_df(double t) {
  const double d = 6.0 / 29.0;
  return t > d * d * d ? 1.0 / (3.0 * std::cbrt(t * t)) : 1.0 / (3 * d * d);
}

// The CIELAB colour of the spectrum with coefficients c, and its Jacobian
// J[q][k] = d lab[q] / d c[k] (analytic: S'(x) = 1 / (2 (1 + x^2)^1.5)).
void lab_and_jacobian(const double* c, double* lab, double J[3][3]) {
  double xyz[3] = {0, 0, 0}, d[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};  // d[q][k] = dXYZ_q / dc_k
  for (int i = 0; i < kSamples; ++i) {
    const double t = g_t[i];
    const double x = (c[0] * t + c[1]) * t + c[2];
    const double u = 1.0 / std::sqrt(1.0 + x * x);
    const double s = 0.5 + 0.5 * x * u, ds = 0.5 * u * u * u;
    const double p[3] = {ds * t * t, ds * t, ds};
    for (int q = 0; q < 3; ++q) {
      xyz[q] += s * g_w[i][q];
      for (int k = 0; k < 3; ++k) d[q][k] += p[k] * g_w[i][q];
    }
  }
  xyz_to_lab(xyz, lab);
  double f[3];
  for (int q = 0; q < 3; ++q) f[q] = lab_df(xyz[q] / g_white[q]) / g_white[q];
  for (int k = 0; k < 3; ++k) {
    const double fx = f[0] * d[0][k], fy = f[1] * d[1][k], fz = f[2] * d[2][k];
    J[0][k] = 116 * fy;
    J[1][k] = 500 * (fx - fy);
    J[2][k] = 200 * (fy - fz);
  }
}

// Solves A x = b (3x3) by Gaussian elimination with partial pivoting;
// false if singular.
bool solve3(double A[3][3], double* b) {
  for (int col = 0; col < 3; ++col) {
    int p = col;
    for (int r = col + 1; r < 3; ++r)
      if (std::fabs(A[r][col]) > std::fabs(A[p][col])) p = r;
    if (std::fabs(A[p][col]) < 1e-15) return false;
    std::swap(A[p], A[col]);
    std::swap(b[p], b[col]);
    for (int r = col + 1; r < 3; ++r) {
      const double f = A[r][col] / A[col][col];
      for (int k = col; k < 3; ++k) A[r][k] -= f * A[col][k];
      b[r] -= f * b[col];
    }
  }
  for (int r = 2; r >= 0; --r) {
    for (int k = r + 1; k < 3; ++k) b[r] -= A[r][k] * b[k];
    b[r] /= A[r][r];
  }
  return true;
}

// Gauss-Newton from c; returns the final residual norm (CIELAB units).
double gauss_newton(const double* rgb, double* c) {
  double xyz[3];
  for (int q = 0; q < 3; ++q)
    xyz[q] = sd::kSrgbToXyz[q][0] * rgb[0] + sd::kSrgbToXyz[q][1] * rgb[1] + sd::kSrgbToXyz[q][2] * rgb[2];
  double target[3];
  xyz_to_lab(xyz, target);
  double norm = 0.0;
  for (int it = 0; it < 50; ++it) {
    double lab[3], J[3][3];
    lab_and_jacobian(c, lab, J);
    double r[3] = {target[0] - lab[0], target[1] - lab[1], target[2] - lab[2]};
    norm = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    if (norm < 1e-6) break;
    if (!solve3(J, r)) break;
    // Damp huge steps: the sigmoid saturates and Gauss-Newton overshoots there.
    const double len = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    const double scale = len > 20.0 ? 20.0 / len : 1.0;
    for (int k = 0; k < 3; ++k) c[k] += r[k] * scale;
  }
  return norm;
}

double smoothstep(double x) { return x * x * (3.0 - 2.0 * x); }

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: rgb2spec_opt OUT.cpp RES\n");
    return 2;
  }
  const std::string out = argv[1];
  const int res = std::atoi(argv[2]);
  if (res < 3 || res > 256) {
    std::fprintf(stderr, "rgb2spec_opt: RES must be in 3..256\n");
    return 2;
  }
  init_tables();
  std::vector<double> z(res);
  for (int k = 0; k < res; ++k) z[k] = smoothstep(smoothstep(k / double(res - 1)));
  std::vector<float> table(size_t(3) * res * res * res * 3);
  std::vector<double> worst(size_t(3) * res, 0.0);
  auto row = [&](int m, int j) {
    const double y = j / double(res - 1);
    for (int i = 0; i < res; ++i) {
      const double x = i / double(res - 1);
      const int start = res / 5;
      for (int pass = 0; pass < 2; ++pass) {
        double c[3] = {0, 0, 0};
        for (int k = start; pass == 0 ? k < res : k >= 0; k += pass == 0 ? 1 : -1) {
          double rgb[3];
          rgb[m] = z[k];
          rgb[(m + 1) % 3] = x * z[k];
          rgb[(m + 2) % 3] = y * z[k];
          double err = gauss_newton(rgb, c);
          double& w = worst[size_t(m) * res + j];
          w = std::max(w, err);
          const size_t at = ((((size_t(m) * res + k) * res + j) * res) + i) * 3;
          for (int q = 0; q < 3; ++q) table[at + q] = float(c[q]);
        }
      }
    }
  };
  unsigned nthreads = std::max(1u, std::min(4u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < nthreads; ++t)
    pool.emplace_back([&, t] {
      for (int q = int(t); q < 3 * res; q += int(nthreads)) row(q / res, q % res);
    });
  for (auto& th : pool) th.join();
  double wmax = *std::max_element(worst.begin(), worst.end());

  const std::string tmp = out + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "w");
  if (!f) {
    std::perror(tmp.c_str());
    return 1;
  }
  std::fprintf(f,
               "// Generated by host/tools/rgb2spec_opt.cpp at build time (resolution %d); do not edit.\n"
               "// Worst CIELAB residual of the fit: %.3g.\n"
               "#include \"flatten/rgb_spectrum_table.h\"\n"
               "namespace tof::rgb_spectrum_table {\n"
               "const int kRes = %d;\n"
               "const float kZNodes[%d] = {\n",
               res, wmax, res, res);
  for (int k = 0; k < res; ++k) std::fprintf(f, "%.9g,%s", float(z[k]), k % 8 == 7 ? "\n" : " ");
  std::fprintf(f, "};\nconst float kCoeffs[%zu] = {\n", table.size());
  for (size_t q = 0; q < table.size(); ++q) std::fprintf(f, "%.9g,%s", table[q], q % 9 == 8 ? "\n" : "");
  std::fprintf(f, "};\n}  // namespace tof::rgb_spectrum_table\n");
  if (std::fclose(f) != 0 || std::rename(tmp.c_str(), out.c_str()) != 0) {
    std::perror(out.c_str());
    return 1;
  }
  std::printf("rgb2spec_opt: %d^3 x 3 table, worst CIELAB residual %.3g -> %s\n", res, wmax, out.c_str());
  return 0;
}
