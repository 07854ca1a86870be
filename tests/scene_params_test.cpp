// Unit tests for parameter lists: every parameter type as the parser reads it,
// the typed ParamSet getters (used-marking, wrong type/count errors at the
// parameter's place), inherit(), and report_unused().
#include "scene/scene.h"

#include <doctest/doctest.h>

using namespace tof;

namespace {

// The parameters of the one Shape in `params` (a sphere, in the world block).
ParamSet shape_params(const std::string& params) {
  auto s = parse_scene_string("WorldBegin\nShape \"sphere\" " + params + "\nWorldEnd\n", "p.pbrt");
  REQUIRE(s.shapes.size() == 1);
  return s.shapes[0].params;
}

std::string error_of(const std::string& params) {
  try {
    shape_params(params);
  } catch (const SceneError& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("float parameters take a bracketed list or one bare value") {
  auto ps = shape_params("\"float a\" [1 2.5 -3e2] \"float b\" 0.5");
  CHECK(ps.get_floats("a") == std::vector<double>{1, 2.5, -300});
  CHECK(ps.get_float("b", 0) == doctest::Approx(0.5));
  CHECK(ps.get_float("missing", 7) == 7);
}

TEST_CASE("numbers may have a leading plus, a leading dot or a trailing dot") {
  auto ps = shape_params("\"float a\" [+1 .5 20. 2e-006]");
  CHECK(ps.get_floats("a") == std::vector<double>{1, 0.5, 20, 2e-6});
}

TEST_CASE("integer parameters accept integral values only") {
  auto ps = shape_params("\"integer n\" [1 -2 3.0]");
  CHECK(ps.get_ints("n") == std::vector<int>{1, -2, 3});
  CHECK(error_of("\"integer n\" [1.5]") == "p.pbrt:2:29: error: parameter \"integer n\" has non-integer value 1.5");
}

TEST_CASE("bool parameters accept quoted and bare true and false") {
  auto ps = shape_params("\"bool a\" \"true\" \"bool b\" [\"false\"] \"bool c\" true \"bool d\" [false]");
  CHECK(ps.get_bool("a", false));
  CHECK_FALSE(ps.get_bool("b", true));
  CHECK(ps.get_bool("c", false));
  CHECK_FALSE(ps.get_bool("d", true));
  CHECK(error_of("\"bool a\" 1") == "p.pbrt:2:25: error: parameter \"bool a\": expected true or false, got \"1\"");
}

TEST_CASE("string and texture parameters hold strings") {
  auto ps = shape_params("\"string s\" \"hello\" \"texture Kd\" [\"wood\"] \"string list\" [\"a\" \"b\"]");
  CHECK(ps.get_string("s", "") == "hello");
  CHECK(ps.get_texture("Kd") == "wood");
  CHECK(ps.get_texture("absent") == "");
  const Param* l = ps.find("list");
  REQUIRE(l);
  CHECK(l->strings == std::vector<std::string>{"a", "b"});
}

TEST_CASE("point, vector and normal parameters come in threes, point2 and vector2 in twos") {
  auto ps = shape_params(
      "\"point P\" [0 0 0 1 2 3] \"vector v\" [1 0 0] \"normal N\" [0 0 1] "
      "\"point3 p3\" [4 5 6] \"vector3 v3\" [7 8 9] \"normal3 n3\" [0 1 0] \"point2 uv\" [0 1 1 0] \"vector2 d\" [2 3]");
  auto P = ps.get_point3s("P");
  REQUIRE(P.size() == 2);
  CHECK(P[1] == glm::dvec3(1, 2, 3));
  CHECK(ps.get_vector3s("v")[0] == glm::dvec3(1, 0, 0));
  CHECK(ps.get_normals("N")[0] == glm::dvec3(0, 0, 1));
  CHECK(ps.get_point3("p3").value() == glm::dvec3(4, 5, 6));
  CHECK(ps.get_vector3s("v3")[0] == glm::dvec3(7, 8, 9));
  CHECK(ps.get_normals("n3")[0] == glm::dvec3(0, 1, 0));
  auto uv = ps.get_point2s("uv");
  REQUIRE(uv.size() == 2);
  CHECK(uv[1] == glm::dvec2(1, 0));
  CHECK(ps.find("d")->type == ParamType::Vector2);
  CHECK(ps.find("P")->type == ParamType::Point3);
  CHECK(ps.find("p3")->type == ParamType::Point3);
}

TEST_CASE("the v3-only parameter types switch the syntax to 3 and normal does not") {
  for (const char* t : {"point2 a\" [0 0]", "point3 a\" [0 0 0]", "vector2 a\" [0 0]", "vector3 a\" [0 0 0]",
                        "normal3 a\" [0 0 1]"}) {
    auto s = parse_scene_string(std::string("WorldBegin\nShape \"sphere\" \"") + t + "\nWorldEnd\n", "x");
    CHECK_MESSAGE(s.syntax == 3, t);
  }
  auto s2 = parse_scene_string("WorldBegin\nShape \"sphere\" \"normal N\" [0 0 1] \"point P\" [0 0 0]\nWorldEnd\n", "x");
  CHECK(s2.syntax == 2);
}

TEST_CASE("rgb and color parameters are RGB spectra and xyz ones XYZ spectra") {
  auto ps = shape_params("\"rgb a\" [0.1 0.2 0.3] \"color b\" [1 1 1] \"xyz c\" [0.5 0.6 0.7]");
  auto a = ps.get_spectrum("a").value();
  CHECK(a.kind == SpectrumDesc::Kind::RGB);
  CHECK(a.rgb == glm::dvec3(0.1, 0.2, 0.3));
  CHECK(a.loc.str() == "p.pbrt:2:16");
  CHECK(ps.find("b")->type == ParamType::RGB);
  CHECK(ps.find("b")->type_word == "color");
  auto c = ps.get_spectrum("c").value();
  CHECK(c.kind == SpectrumDesc::Kind::XYZ);
  CHECK(c.rgb == glm::dvec3(0.5, 0.6, 0.7));
}

TEST_CASE("blackbody takes v2 [T scale] pairs or one normalised v3 temperature") {
  auto ps = shape_params("\"blackbody a\" [6500 2] \"blackbody b\" [3000]");
  auto a = ps.get_spectrum("a").value();
  CHECK(a.kind == SpectrumDesc::Kind::Blackbody);
  CHECK(a.temperature_k == 6500);
  CHECK(a.blackbody_scale == 2);
  CHECK_FALSE(a.blackbody_normalized);
  auto b = ps.get_spectrum("b").value();
  CHECK(b.temperature_k == 3000);
  CHECK(b.blackbody_scale == 1);
  CHECK(b.blackbody_normalized);
}

TEST_CASE("spectrum pairs are sorted by wavelength") {
  auto ps = shape_params("\"spectrum s\" [700 3 400 1 550 2]");
  auto s = ps.get_spectrum("s").value();
  CHECK(s.kind == SpectrumDesc::Kind::Sampled);
  CHECK(s.lambda_nm == std::vector<double>{400, 550, 700});
  CHECK(s.value == std::vector<double>{1, 2, 3});
  CHECK(ps.find("s")->numbers.size() == 6);
}

TEST_CASE("a spectrum may name a built-in spectrum") {
  auto ps = shape_params("\"spectrum eta\" \"metal-Cu-eta\"");
  auto s = ps.get_spectrum("eta").value();
  CHECK(s.kind == SpectrumDesc::Kind::Named);
  CHECK(s.name == "metal-Cu-eta");
  CHECK(ps.find("eta")->strings == std::vector<std::string>{"metal-Cu-eta"});
}

TEST_CASE("a spectrum file is read relative to the file that names it") {
  auto s = parse_scene_file(TOF_TEST_DATA "/scenes/include_main.pbrt");
  REQUIRE(s.materials.size() == 1);
  auto kd = s.materials[0].params.get_spectrum("Kd").value();
  CHECK(kd.kind == SpectrumDesc::Kind::Sampled);
  CHECK(kd.lambda_nm == std::vector<double>{400, 500, 600});
  CHECK(kd.value == std::vector<double>{0.25, 0.5, 0.75});
}

TEST_CASE("getters throw at the parameter's place on a wrong type") {
  auto ps = shape_params("\"integer n\" 3 \"float f\" [1 2]");
  try {
    ps.get_float("n", 0);
    FAIL("no error");
  } catch (const SceneError& e) {
    CHECK(std::string(e.what()) == "p.pbrt:2:16: error: parameter \"integer n\" has type integer, expected float");
  }
  CHECK_THROWS_WITH(ps.get_string("n", ""), "p.pbrt:2:16: error: parameter \"integer n\" has type integer, expected string");
  CHECK_THROWS_WITH(ps.get_spectrum("f"),
                    "p.pbrt:2:30: error: parameter \"float f\" has type float, expected a spectrum (rgb, xyz, blackbody or spectrum)");
  CHECK_THROWS_WITH(ps.get_point3s("f"), "p.pbrt:2:30: error: parameter \"float f\" has type float, expected point");
}

TEST_CASE("getters throw at the parameter's place on a wrong count") {
  auto ps = shape_params("\"float f\" [1 2] \"point p\" [1 2 3 4 5 6]");
  CHECK_THROWS_WITH(ps.get_float("f", 0), "p.pbrt:2:16: error: parameter \"float f\" needs 1 value, got 2");
  CHECK_THROWS_WITH(ps.get_point3("p"), "p.pbrt:2:32: error: parameter \"point p\" needs 3 values, got 6");
}

TEST_CASE("find and the getters mark parameters used and has does not") {
  auto ps = shape_params("\"float a\" 1 \"float b\" 2 \"float c\" 3");
  CHECK(ps.unused().size() == 3);
  CHECK(ps.has("a"));
  CHECK(ps.unused().size() == 3);
  ps.get_float("a", 0);
  ps.find("b");
  auto u = ps.unused();
  REQUIRE(u.size() == 1);
  CHECK(u[0]->name == "c");
  CHECK(ps.find("zzz") == nullptr);
}

TEST_CASE("a later parameter of the same name replaces the earlier one") {
  auto ps = shape_params("\"float r\" 1 \"float r\" 2");
  CHECK(ps.params().size() == 1);
  CHECK(ps.get_float("r", 0) == 2);
}

TEST_CASE("inherit adds only the parameters the set does not have, marked used") {
  ParamSet a, d;
  Param p;
  p.name = "x";
  p.numbers = {1};
  a.add(p);
  p.numbers = {2};
  d.add(p);
  p.name = "y";
  d.add(p);
  a.inherit(d);
  CHECK(a.params().size() == 2);
  CHECK(a.get_float("x", 0) == 1);
  CHECK(a.unused().empty());  // "y" is reported by the set it came from
  CHECK(a.get_float("y", 0) == 2);
}

TEST_CASE("loc_of gives the parameter's place or the fallback") {
  auto ps = shape_params("\"float a\" 1");
  CHECK(ps.loc_of("a", {}).str() == "p.pbrt:2:16");
  CHECK(ps.loc_of("b", {}).str() == "<unknown>");
}

TEST_CASE("every parameter keeps the place of its declaration string") {
  auto s = parse_scene_string("WorldBegin\nShape \"sphere\"\n   \"float radius\" 1\n\t\"string name\" \"x\"\nWorldEnd", "l.pbrt");
  CHECK(s.shapes[0].params.find("radius")->loc.str() == "l.pbrt:3:4");
  CHECK(s.shapes[0].params.find("name")->loc.str() == "l.pbrt:4:2");
  CHECK(s.shapes[0].loc.str() == "l.pbrt:2:1");
}

TEST_CASE("report_unused warns once per unused parameter with its directive and plugin") {
  auto s = parse_scene_string("Film \"image\" \"integer xresolution\" 10\nWorldBegin\nShape \"sphere\" \"float foo\" 1 \"float radius\" 2\nWorldEnd\n", "u.pbrt");
  s.shapes[0].params.get_float("radius", 1);
  s.film.params.get_int("xresolution", 1);
  auto w = report_unused(s, false);
  REQUIRE(w.size() == 1);
  CHECK(w[0] == "u.pbrt:3:16: warning: unused parameter \"float foo\" of Shape \"sphere\"");
}

TEST_CASE("report_unused names the type as the file wrote it") {
  auto s = parse_scene_string("WorldBegin\nMaterial \"matte\" \"color Kd\" [1 1 1]\nWorldEnd\n", "u.pbrt");
  auto w = report_unused(s, false);
  REQUIRE(w.size() == 1);
  CHECK(w[0] == "u.pbrt:2:18: warning: unused parameter \"color Kd\" of Material \"matte\"");
}

TEST_CASE("report_unused throws for the first unused parameter when strict") {
  auto s = parse_scene_string("WorldBegin\nLightSource \"point\" \"float bar\" 1\nWorldEnd\n", "u.pbrt");
  CHECK_THROWS_WITH(report_unused(s, true),
                    "u.pbrt:2:21: error: unused parameter \"float bar\" of LightSource \"point\"");
  s.lights[0].params.find("bar");
  CHECK(report_unused(s, true).empty());
}

TEST_CASE("the default camera's fov is not reported as unused") {
  auto s = parse_scene_string("WorldBegin\nWorldEnd\n", "u.pbrt");
  CHECK(s.camera.type == "perspective");
  CHECK(s.camera.params.get_float("fov", 0) == 90);
  CHECK(report_unused(s, true).empty());
}

TEST_CASE("parameter type names are the pbrt words") {
  CHECK(std::string(param_type_name(ParamType::Float)) == "float");
  CHECK(std::string(param_type_name(ParamType::Integer)) == "integer");
  CHECK(std::string(param_type_name(ParamType::Spectrum)) == "spectrum");
  CHECK(std::string(param_type_name(ParamType::Point3)) == "point3");
}

TEST_CASE("mark_all_used silences every parameter of a set") {
  auto ps = shape_params("\"float a\" 1 \"string b\" \"x\"");
  CHECK(ps.unused().size() == 2);
  ps.mark_all_used();
  CHECK(ps.unused().empty());
}
