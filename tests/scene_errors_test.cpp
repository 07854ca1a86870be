// Error tests: every file in tests/data/malformed/ holds one kind of mistake;
// the table below gives the exact message and the line:col it must be reported
// at ("where" differs from the file parsed when the error is in an Include).
#include "scene/scene.h"

#include <doctest/doctest.h>

#include <filesystem>
#include <set>
#include <string>

#include <unistd.h>

using namespace tof;

namespace {

struct Expected {
  const char* file;     // parsed with parse_scene_file
  const char* where;    // file the error is reported in
  int line, col;
  const char* message;  // SceneError::message()
};

const Expected kTable[] = {
    {"after_worldend.pbrt", "after_worldend.pbrt", 3, 1, "Shape after WorldEnd"},
    {"bad_active_transform.pbrt", "bad_active_transform.pbrt", 1, 17, "ActiveTransform needs All, StartTime or EndTime, got \"Middle\""},
    {"bad_param_decl.pbrt", "bad_param_decl.pbrt", 2, 16, "parameter declaration \"radius\" needs a type and a name"},
    {"blackbody_count.pbrt", "blackbody_count.pbrt", 2, 21, "parameter \"blackbody I\" needs one temperature or [temperature scale] pairs, got 3 values"},
    {"bool_value.pbrt", "bool_value.pbrt", 2, 28, "parameter \"bool flip\": expected true or false, got string \"yes\""},
    {"camera_after_world.pbrt", "camera_after_world.pbrt", 2, 1, "Camera is not allowed after WorldBegin"},
    {"empty_values.pbrt", "empty_values.pbrt", 2, 16, "parameter \"float radius\" has no values"},
    {"include_cycle_a.pbrt", "include_cycle_b.pbrt", 2, 9, "Include cycle: include_cycle_a.pbrt -> include_cycle_b.pbrt -> include_cycle_a.pbrt"},
    {"include_cycle_b.pbrt", "include_cycle_a.pbrt", 2, 9, "Include cycle: include_cycle_b.pbrt -> include_cycle_a.pbrt -> include_cycle_b.pbrt"},
    {"inf_number.pbrt", "inf_number.pbrt", 2, 32, "number \"inf\" is not finite"},
    {"integer_fraction.pbrt", "integer_fraction.pbrt", 1, 37, "parameter \"integer xresolution\" has non-integer value 1.5"},
    {"integer_range.pbrt", "integer_range.pbrt", 1, 36, "parameter \"integer xresolution\" value 3000000000 is out of integer range"},
    {"invalid_number.pbrt", "invalid_number.pbrt", 2, 32, "invalid number \"1.2.3\""},
    {"lookat_degenerate.pbrt", "lookat_degenerate.pbrt", 1, 1, "LookAt up vector is parallel to the viewing direction"},
    {"mismatched_nesting.pbrt", "mismatched_nesting.pbrt", 3, 3, "TransformBegin without matching TransformEnd"},
    {"missing_argument.pbrt", "missing_argument.pbrt", 2, 7, "expected a quoted string after Shape, got \"1\""},
    {"missing_include.pbrt", "missing_include.pbrt", 2, 9, "Include file \"no/such/file.pbrt\" not found"},
    {"missing_spectrum_file.pbrt", "missing_spectrum_file.pbrt", 2, 32, "parameter \"spectrum Kd\": cannot read spectrum file \"missing.spd\" (not found)"},
    {"missing_worldbegin.pbrt", "missing_worldbegin.pbrt", 3, 1, "missing WorldBegin"},
    {"missing_worldend.pbrt", "missing_worldend.pbrt", 4, 1, "missing WorldEnd"},
    {"named_material_no_type.pbrt", "named_material_no_type.pbrt", 2, 1, "MakeNamedMaterial \"gold\" needs a \"string type\" parameter"},
    {"nan_number.pbrt", "nan_number.pbrt", 2, 13, "number \"nan\" is not finite"},
    {"nested_object.pbrt", "nested_object.pbrt", 3, 1, "ObjectBegin \"b\" inside object \"a\""},
    {"overflow_number.pbrt", "overflow_number.pbrt", 2, 33, "number \"1e999\" is not finite"},
    {"param_no_value.pbrt", "param_no_value.pbrt", 2, 16, "parameter \"float radius\" has no value"},
    {"point_count.pbrt", "point_count.pbrt", 2, 21, "parameter \"point from\" needs a multiple of 3 values, got 4"},
    {"rgb_count.pbrt", "rgb_count.pbrt", 2, 18, "parameter \"rgb Kd\" needs a multiple of 3 values, got 2"},
    {"rotate_zero_axis.pbrt", "rotate_zero_axis.pbrt", 2, 1, "Rotate axis must not be zero"},
    {"shape_before_world.pbrt", "shape_before_world.pbrt", 1, 1, "Shape is not allowed before WorldBegin"},
    {"spectrum_odd.pbrt", "spectrum_odd.pbrt", 3, 3, "parameter \"spectrum Kd\" needs wavelength-value pairs, got 3 values"},
    {"stray_attribute_end.pbrt", "stray_attribute_end.pbrt", 4, 1, "AttributeEnd without matching AttributeBegin"},
    {"stray_object_end.pbrt", "stray_object_end.pbrt", 2, 1, "ObjectEnd without matching ObjectBegin"},
    {"stray_transform_end.pbrt", "stray_transform_end.pbrt", 1, 1, "TransformEnd without matching TransformBegin"},
    {"string_as_directive.pbrt", "string_as_directive.pbrt", 2, 33, "expected a directive, got \"2\""},
    {"string_expected.pbrt", "string_expected.pbrt", 1, 33, "parameter \"string filename\": expected a quoted string, got \"out\""},
    {"texture_type.pbrt", "texture_type.pbrt", 2, 13, "unknown texture type \"vector\" (known: float, spectrum, color, rgb)"},
    {"transform_count.pbrt", "transform_count.pbrt", 1, 1, "Transform needs 16 numbers, got 15"},
    {"unknown_coordsys.pbrt", "unknown_coordsys.pbrt", 1, 19, "unknown coordinate system \"nowhere\""},
    {"unknown_directive.pbrt", "unknown_directive.pbrt", 2, 3, "unknown directive \"Shpae\""},
    {"unknown_named_material.pbrt", "unknown_named_material.pbrt", 2, 15, "unknown named material \"gold\""},
    {"unknown_named_spectrum.pbrt", "unknown_named_spectrum.pbrt", 2, 33, "parameter \"spectrum eta\": unknown named spectrum \"metal-Xx-eta\""},
    {"unknown_object.pbrt", "unknown_object.pbrt", 2, 16, "unknown object \"tree\""},
    {"unknown_param_type.pbrt", "unknown_param_type.pbrt", 2, 16, "unknown parameter type \"flaot\" in \"flaot radius\""},
    {"unknown_plugin.pbrt", "unknown_plugin.pbrt", 2, 7, "unknown Shape \"spere\" (known: trianglemesh, plymesh, loopsubdiv, heightfield, nurbs, sphere, disk, cylinder, cone, paraboloid, hyperboloid, bilinearmesh, curve)"},
    {"unmatched_attribute_begin.pbrt", "unmatched_attribute_begin.pbrt", 2, 1, "AttributeBegin without matching AttributeEnd"},
    {"unmatched_transform_begin.pbrt", "unmatched_transform_begin.pbrt", 2, 1, "TransformBegin without matching TransformEnd"},
    {"unterminated_bracket.pbrt", "unterminated_bracket.pbrt", 2, 31, "unterminated [ (no matching ])"},
    {"unterminated_string.pbrt", "unterminated_string.pbrt", 2, 16, "unterminated string"},
    {"worldbegin_twice.pbrt", "worldbegin_twice.pbrt", 2, 1, "WorldBegin inside the world block"},
};

const std::string kDir = TOF_TEST_DATA "/malformed/";

}  // namespace

TEST_CASE("each malformed scene fails with the exact message at the exact place") {
  for (const Expected& e : kTable) {
    CAPTURE(e.file);
    try {
      parse_scene_file(kDir + e.file);
      FAIL_CHECK("parsed without error: ", e.file);
    } catch (const SceneError& err) {
      const std::string where = kDir + e.where;
      CHECK(std::string(err.what()) ==
            where + ":" + std::to_string(e.line) + ":" + std::to_string(e.col) + ": error: " + e.message);
      CHECK(err.message() == e.message);
      REQUIRE(err.loc().file);
      CHECK(*err.loc().file == where);
      CHECK(err.loc().line == e.line);
      CHECK(err.loc().col == e.col);
    }
  }
}

TEST_CASE("every file in the malformed folder has an entry in the table") {
  std::set<std::string> listed;
  for (const Expected& e : kTable) listed.insert(e.file);
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(kDir)) {
    if (entry.path().extension() != ".pbrt") continue;
    ++files;
    CHECK_MESSAGE(listed.count(entry.path().filename().string()), entry.path().string());
  }
  CHECK(files == static_cast<int>(std::size(kTable)));
  CHECK(files >= 20);
}

TEST_CASE("a scene error's what() is file:line:col: error: message") {
  SourceLoc loc;
  loc.file = std::make_shared<const std::string>("a/b.pbrt");
  loc.line = 3;
  loc.col = 7;
  SceneError e(loc, "something is wrong");
  CHECK(std::string(e.what()) == "a/b.pbrt:3:7: error: something is wrong");
  CHECK(e.message() == "something is wrong");
  CHECK(SceneError(SourceLoc{}, "x").what() == std::string("<unknown>: error: x"));
}

TEST_CASE("errors in scene strings carry the string's name") {
  CHECK_THROWS_WITH(parse_scene_string("WorldBegin\n  Bogus\n", "inline"),
                    "inline:2:3: error: unknown directive \"Bogus\"");
  CHECK_THROWS_WITH(parse_scene_string("", "empty"), "empty:1:1: error: missing WorldBegin");
}

TEST_CASE("a missing WorldEnd is an error in v2 syntax only") {
  CHECK_THROWS_WITH(parse_scene_string("WorldBegin\n", "v2"), "v2:2:1: error: missing WorldEnd");
  CHECK_NOTHROW(parse_scene_string("Integrator \"path\"\nWorldBegin\n", "v3"));
}

TEST_CASE("open blocks at the end of a v3 file are reported where they were opened") {
  CHECK_THROWS_WITH(parse_scene_string("Integrator \"path\"\nWorldBegin\n AttributeBegin\n", "v3"),
                    "v3:3:2: error: AttributeBegin without matching AttributeEnd");
}

TEST_CASE("an unterminated ObjectBegin is reported where it was opened") {
  CHECK_THROWS_WITH(parse_scene_string("WorldBegin\nObjectBegin \"o\"\nWorldEnd\n", "o"),
                    "o:2:1: error: ObjectBegin without matching ObjectEnd");
}

TEST_CASE("a bracket missing before the next directive is reported at the opening bracket") {
  CHECK_THROWS_WITH(parse_scene_string("WorldBegin\nTranslate 1 2 3\nConcatTransform [1 0 0 0\nWorldEnd\n", "b"),
                    "b:3:17: error: unterminated [ (no matching ])");
}

TEST_CASE("a directive where a number is expected is an error at the directive") {
  CHECK_THROWS_WITH(parse_scene_string("WorldBegin\nTranslate 1 2\nWorldEnd\n", "t"),
                    "t:3:1: error: expected a number after Translate, got \"WorldEnd\"");
  CHECK_THROWS_WITH(parse_scene_string("WorldBegin\nScale 1 2", "t"),
                    "t:2:10: error: expected a number after Scale, got end of file");
}

TEST_CASE("a ParamSet getter on a parsed scene reports the parameter's place") {
  auto s = parse_scene_string("Film \"image\"\n  \"float xresolution\" [100]\nWorldBegin\nWorldEnd\n", "g");
  CHECK_THROWS_WITH(s.film.params.get_int("xresolution", 0),
                    "g:2:3: error: parameter \"float xresolution\" has type float, expected integer");
}

TEST_CASE("include depth is bounded") {
  // A chain of 80 distinct files (no cycle) must stop at the depth limit.
  namespace fs = std::filesystem;
  // A folder of this process's own: checkouts running the suite at once do not share it.
  fs::path dir = fs::temp_directory_path() / ("tof_scene_depth_test_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (int i = 0; i < 80; ++i) {
    std::FILE* f = std::fopen((dir / ("f" + std::to_string(i) + ".pbrt")).string().c_str(), "w");
    REQUIRE(f);
    std::fprintf(f, "Include \"f%d.pbrt\"\n", i + 1);
    std::fclose(f);
  }
  std::FILE* last = std::fopen((dir / "f80.pbrt").string().c_str(), "w");
  std::fclose(last);
  CHECK_THROWS_WITH(parse_scene_file((dir / "f0.pbrt").string()),
                    doctest::Contains("error: Include nested deeper than 64 files"));
  fs::remove_all(dir);
}
