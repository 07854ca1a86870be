// The fallbacks the host takes where a device query gives less than PoCL
// does (host/cl/runtime.cpp list_devices, docs/devices.md). A
// device without fp64 computes the film's phases and weights in float
// (kernels/reduce/film_accumulate.cl) before the exact fixed-point sums
// (kernels/reduce/fixed_point.cl, which needs no double);
// TOF_DISABLE_FP64=1 makes PoCL's CPU device look like such a GPU.
#include "cli_support.h"

#include <cstdlib>
#include <fstream>
#include <sstream>

using namespace tof_test;

namespace {

// A point light at the camera, a Lambertian plane 1.5 m away and a slanted
// panel in front of it (multipath between the two): every path's records fall
// into a few bins per pixel. Triangles only and flat reflectances, as the
// corner scene: the device with fp64 runs the program the other ToF tests
// build (a sphere here cost a program build of its own).
std::string scene(const std::string& film) {
  return "LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [30]\n" + film +
         "Sampler \"random\" \"integer pixelsamples\" [64]\n"
         "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]\n"
         "WorldBegin\nLightSource \"point\" \"point from\" [0 0 0] \"spectrum I\" [400 1 1000 1]\n"
         "Material \"matte\" \"spectrum Kd\" [400 0.5 1000 0.5]\n"
         "Shape \"trianglemesh\" \"integer indices\" [0 1 2 0 2 3] \"point P\" [-5 -5 1.5 5 -5 1.5 5 5 1.5 -5 5 1.5]\n"
         "Shape \"trianglemesh\" \"integer indices\" [0 1 2 0 2 3] \"point P\" [0 -0.2 1  0.3 -0.2 1.3  0.3 0.2 1.3 0 0.2 1]\n"
         "WorldEnd\n";
}

std::vector<double> numbers(const std::string& path) {
  std::ifstream f(path);
  std::vector<double> v;
  std::string tok;
  while (f >> tok)
    if (tok != "#") v.push_back(std::stod(tok));
  return v;
}

void compare(const std::string& what, const std::vector<double>& a, const std::vector<double>& b, double rel) {
  REQUIRE_MESSAGE(a.size() == b.size(), what);
  double scale = 0;
  for (double x : a) scale = std::max(scale, std::abs(x));
  REQUIRE(scale > 0);
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(a[i] - b[i]) / scale);
  INFO(what << ": worst difference " << worst << " of the largest value " << scale);
  CHECK(worst <= rel);
}

}  // namespace

TEST_CASE("a device without fp64: float arithmetic before the exact sums matches the double render to float precision") {
  // The sums are exact on both; float phases and cosines (signal film) are
  // off by a few 2^-24 per contribution, 64 samples x a few records per
  // pixel: at most 64 * 3 * 6e-8 = 1.2e-5 of the largest value. Intersections
  // also lose their double fallback for edge functions that round to 0 (no
  // such ray here).
  TempDir dir("nofp64");
  const std::string films[] = {
      "Film \"histogram\" \"integer xresolution\" [4] \"integer yresolution\" [4] \"float range\" [20] \"float binsize\" [0.1]\n",
      "Film \"signal\" \"integer xresolution\" [4] \"integer yresolution\" [4] \"float frequencies\" [2e7 5e7] \"float phases\" [0 1.5707963]\n",
      "Film \"groundtruth\" \"integer xresolution\" [4] \"integer yresolution\" [4]\n"};
  int i = 0;
  for (const auto& film : films) {
    std::string sc = dir.write("s" + std::to_string(i) + ".pbrt", scene(film));
    std::string d = dir.file("d" + std::to_string(i) + ".txt"), f = dir.file("f" + std::to_string(i) + ".txt");
    Run rd = run_tof("--quiet --device cpu --outfile " + d + " " + sc);
    REQUIRE_MESSAGE(rd.code == 0, rd.out);
    // run_tof puts the binary first, so the variable goes in through env(1).
    Run rf = run_tof_env("TOF_DISABLE_FP64=1", "--quiet --device cpu --outfile " + f + " " + sc);
    REQUIRE_MESSAGE(rf.code == 0, rf.out);
    compare(film.substr(0, 20), numbers(d), numbers(f), 1.2e-5);
    ++i;
  }
}
