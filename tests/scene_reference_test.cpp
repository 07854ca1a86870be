// Parses the reference corner scenes from the shared folder (TOF_SHARED_DIR):
// corner.pbrt (pbrt-v2) and the three pbrt-v3 tof_corner_*_v3.pbrt files,
// checking their shape, light, material and film. corner_batch.pbrt is a
// template with <var> placeholders and is not parsed. Skips when absent.
#include "scene/scene.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <filesystem>

using namespace tof;

namespace {

const std::string kCorner = TOF_SHARED_DIR "/reference/corner/";

bool have_reference() {
  if (std::filesystem::is_directory(kCorner)) return true;
  MESSAGE("skipped: " << kCorner << " is missing");
  return false;
}

// What all four corner scenes share: camera, one light, one material, the room mesh.
void check_room(const SceneDescription& s) {
  CHECK(s.camera.type == "perspective");
  CHECK(s.camera.params.get_float("fov", 0) == 60);
  glm::dvec4 eye = s.camera.camera_to_world * glm::dvec4(0, 0, 0, 1);
  CHECK(eye.x == doctest::Approx(2));
  CHECK(eye.y == doctest::Approx(2));
  CHECK(eye.z == doctest::Approx(2));

  REQUIRE(s.lights.size() == 1);
  CHECK(s.lights[0].type == "point");
  CHECK(s.lights[0].params.get_point3("from").value() == glm::dvec3(2, 2, 2));
  auto I = s.lights[0].params.get_spectrum("I").value();
  CHECK(I.kind == SpectrumDesc::Kind::Sampled);
  CHECK(I.lambda_nm == std::vector<double>{620, 630, 632, 634, 644});
  CHECK(I.value == std::vector<double>{0, 0.5, 1, 0.5, 0});

  REQUIRE(s.materials.size() == 1);
  CHECK(s.materials[0].type == "uber");
  CHECK(s.materials[0].params.get_spectrum("Kd")->value == std::vector<double>{1, 1});

  REQUIRE(s.shapes.size() == 1);
  const ShapeEntity& mesh = s.shapes[0];
  CHECK(mesh.type == "trianglemesh");
  CHECK(mesh.material == 0);
  CHECK(mesh.area_light == -1);
  auto P = mesh.params.get_point3s("P");
  auto idx = mesh.params.get_ints("indices");
  CHECK(P.size() == 12);
  CHECK(mesh.params.get_normals("N").size() == 12);
  CHECK(idx.size() == 18);
  CHECK(idx.size() / 3 == 6);  // triangles
  CHECK(P[0].y == doctest::Approx(2e-6));
  CHECK(mesh.loc.file);
  CHECK(mesh.loc.str().find("geometry/room_geometry.pbrt:1:1") != std::string::npos);
  CHECK(s.file_count == 2);
}

}  // namespace

TEST_CASE("the v2 corner scene parses with its histogram film, tofpath integrator and subrange sampler") {
  if (!have_reference()) return;
  auto s = parse_scene_file(kCorner + "corner.pbrt");
  CHECK(s.syntax == 2);
  check_room(s);
  CHECK(s.renderer.type == "sampler");
  CHECK(s.film.type == "histogram");
  CHECK(s.film.params.get_string("filename", "") == "corner.txt");
  CHECK(s.film.params.get_int("xresolution", 0) == 100);
  CHECK(s.film.params.get_int("yresolution", 0) == 100);
  CHECK(s.film.params.get_float("minimumL", -1) == 0);
  CHECK(s.film.params.get_float("range", 0) == 15);
  CHECK(s.film.params.get_float("binsize", 0) == doctest::Approx(0.01));
  CHECK(s.surface_integrator.type == "tofpath");
  CHECK(s.surface_integrator.params.get_int("maxdepth", 0) == 5);
  CHECK(s.surface_integrator.params.get_float("lambdamin", 0) == 400);
  CHECK(s.sampler.type == "subrange");
  CHECK(s.sampler.params.get_int("pixelsamples", 0) == 8192);
  CHECK(s.sampler.params.get_int("xcoordinates", 0) == 50);
}

TEST_CASE("the v3 groundtruth corner scene parses with the directtof integrator") {
  if (!have_reference()) return;
  auto s = parse_scene_file(kCorner + "tof_corner_groundtruth_v3.pbrt");
  CHECK(s.syntax == 3);
  check_room(s);
  CHECK(s.integrator.type == "directtof");
  CHECK(s.film.type == "groundtruth");
  CHECK(s.film.params.get_string("filename", "") == "output/corner_groundtruth.dat");
  CHECK(s.sampler.type == "lowdiscrepancy");
  CHECK(s.sampler.params.get_int("pixelsamples", 0) == 128);
}

TEST_CASE("the v3 path corner scene parses with a histogram film") {
  if (!have_reference()) return;
  auto s = parse_scene_file(kCorner + "tof_corner_path_v3.pbrt");
  CHECK(s.syntax == 3);
  check_room(s);
  CHECK(s.integrator.type == "pathtof");
  CHECK(s.integrator.params.get_int("maxdepth", 0) == 5);
  CHECK(s.film.type == "histogram");
  CHECK(s.film.params.get_float("minL", -1) == 0);
  CHECK(s.film.params.get_float("maxpathlength", 0) == 20);
  CHECK(s.film.params.get_float("binsize", 0) == doctest::Approx(0.1));
}

TEST_CASE("the v3 signal corner scene parses with its frequencies and phases") {
  if (!have_reference()) return;
  auto s = parse_scene_file(kCorner + "tof_corner_signal_v3.pbrt");
  CHECK(s.syntax == 3);
  check_room(s);
  CHECK(s.integrator.type == "bdpttof");
  CHECK(s.film.type == "signal");
  CHECK(s.film.params.get_floats("frequencies") == std::vector<double>{0.32, 0.58, 0.12, 0});
  CHECK(s.film.params.get_floats("phases") == std::vector<double>{0, 1.23, 3.12, 6.32});
  CHECK(s.film.params.get_int("xresolution", 0) == 100);
}

TEST_CASE("report_unused lists exactly the corner parameters nothing read") {
  if (!have_reference()) return;
  auto s = parse_scene_file(kCorner + "tof_corner_signal_v3.pbrt");
  check_room(s);
  // check_room read fov, from, I, Kd, P, N and indices; left: five film
  // parameters, the sampler's pixelsamples, the light's scale, Ks and Kr.
  auto w = report_unused(s, false);
  CHECK(w.size() == 9);
  CHECK(std::find(w.begin(), w.end(),
                  kCorner + "tof_corner_signal_v3.pbrt:21:3: warning: unused parameter \"spectrum scale\" of LightSource \"point\"") !=
        w.end());
}
