// Unit tests for the pbrt parser's directives and graphics-state rules: option
// sections, the CTM (checked numerically), the transform/attribute stacks,
// named coordinate systems, materials, textures, lights, area lights, object
// instances, ReverseOrientation, Include resolution and syntax detection.
#include "scene/scene.h"

#include <doctest/doctest.h>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <filesystem>

using namespace tof;

namespace {

SceneDescription parse(const std::string& text) { return parse_scene_string(text, "s.pbrt"); }
SceneDescription world(const std::string& body) { return parse("WorldBegin\n" + body + "\nWorldEnd\n"); }

glm::dvec3 xform(const Transform& m, glm::dvec3 p) {
  glm::dvec4 r = m * glm::dvec4(p, 1.0);
  return glm::dvec3(r) / r.w;
}

void check_near(const Transform& a, const Transform& b) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) CHECK_MESSAGE(a[c][r] == doctest::Approx(b[c][r]), "column ", c, " row ", r);
}

void check_near(glm::dvec3 a, glm::dvec3 b) {
  CHECK(a.x == doctest::Approx(b.x));
  CHECK(a.y == doctest::Approx(b.y));
  CHECK(a.z == doctest::Approx(b.z));
}

// A shape's object_to_world after `transforms` in the world block.
Transform ctm_after(const std::string& transforms) {
  auto s = world(transforms + "\nShape \"sphere\"");
  REQUIRE(s.shapes.size() == 1);
  return s.shapes[0].object_to_world;
}

}  // namespace

TEST_CASE("the options before WorldBegin are stored with their types, parameters and places") {
  auto s = parse(
      "Accelerator \"bvh\" \"integer maxnodeprims\" 4\n"
      "Film \"histogram\" \"integer xresolution\" [100]\n"
      "Sampler \"subrange\" \"integer pixelsamples\" 8\n"
      "PixelFilter \"gaussian\"\n"
      "Renderer \"sampler\"\n"
      "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" 5\n"
      "VolumeIntegrator \"single\"\n"
      "Camera \"orthographic\"\n"
      "WorldBegin\nWorldEnd\n");
  CHECK(s.accelerator.type == "bvh");
  CHECK(s.accelerator.params.get_int("maxnodeprims", 0) == 4);
  CHECK(s.film.type == "histogram");
  CHECK(s.film.loc.str() == "s.pbrt:2:1");
  CHECK(s.film.directive == "Film");
  CHECK(s.film.params.get_int("xresolution", 0) == 100);
  CHECK(s.sampler.type == "subrange");
  CHECK(s.filter.type == "gaussian");
  CHECK(s.renderer.type == "sampler");
  CHECK(s.surface_integrator.type == "tofpath");
  CHECK(s.volume_integrator.type == "single");
  CHECK(s.camera.type == "orthographic");
  CHECK(s.integrator.type == "");
  CHECK(s.syntax == 2);
}

TEST_CASE("absent options leave an empty film type and a default perspective camera") {
  auto s = parse("WorldBegin\nWorldEnd\n");
  CHECK(s.film.type == "");
  CHECK(s.camera.type == "perspective");
  CHECK(s.camera.params.get_float("fov", 0) == 90);
  CHECK(s.top_file == "");
}

TEST_CASE("the Integrator directive is pbrt-v3 and sets the syntax to 3") {
  auto s = parse("Integrator \"bdpttof\" \"integer maxdepth\" 4\nWorldBegin\nWorldEnd\n");
  CHECK(s.integrator.type == "bdpttof");
  CHECK(s.syntax == 3);
}

TEST_CASE("Translate, Scale and Rotate post-multiply the CTM") {
  Transform m = ctm_after("Translate 1 2 3\nScale 2 2 2");
  check_near(xform(m, {1, 1, 1}), {3, 4, 5});
  check_near(m, glm::scale(glm::translate(Transform(1.0), glm::dvec3(1, 2, 3)), glm::dvec3(2)));
  Transform r = ctm_after("Rotate 90 0 0 1");
  check_near(xform(r, {1, 0, 0}), {0, 1, 0});
  Transform r2 = ctm_after("Rotate 90 0 0 5\nTranslate 1 0 0");  // axis need not be unit
  check_near(xform(r2, {0, 0, 0}), {0, 1, 0});
}

TEST_CASE("ConcatTransform reads 16 column-major numbers with the translation in 12..14") {
  Transform m = ctm_after("Translate 0 0 1\nConcatTransform [1 0 0 0  0 1 0 0  0 0 1 0  5 6 7 1]");
  CHECK(m[3][0] == 5);
  CHECK(m[3][1] == 6);
  CHECK(m[3][2] == 8);
  check_near(xform(m, {0, 0, 0}), {5, 6, 8});
  Transform s = ctm_after("ConcatTransform [2 0 0 0  0 3 0 0  0 0 4 0  0 0 0 1]");
  check_near(xform(s, {1, 1, 1}), {2, 3, 4});
}

TEST_CASE("Transform replaces the CTM and Identity resets it") {
  Transform m = ctm_after("Translate 9 9 9\nTransform [1 0 0 0 0 1 0 0 0 0 1 0 1 2 3 1]");
  check_near(xform(m, {0, 0, 0}), {1, 2, 3});
  Transform b = ctm_after("Translate 9 9 9\nTransform 1 0 0 0 0 1 0 0 0 0 1 0 1 2 3 1");
  check_near(b, m);
  check_near(ctm_after("Translate 9 9 9\nIdentity"), Transform(1.0));
}

TEST_CASE("LookAt builds pbrt's left-handed world-to-camera matrix") {
  // Looking down -z from z=5 with y up: camera x is world -x.
  auto s = parse("LookAt 0 0 5  0 0 0  0 1 0\nCamera \"perspective\"\nWorldBegin\nWorldEnd\n");
  Transform expect(1.0);
  expect[0] = {-1, 0, 0, 0};
  expect[1] = {0, 1, 0, 0};
  expect[2] = {0, 0, -1, 0};
  expect[3] = {0, 0, 5, 1};
  check_near(s.camera.world_to_camera, expect);
  check_near(s.camera.camera_to_world, glm::inverse(expect));
  // Looking down +z from the origin with y up is the identity.
  auto id = parse("LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\"\nWorldBegin\nWorldEnd\n");
  check_near(id.camera.world_to_camera, Transform(1.0));
}

TEST_CASE("LookAt puts the eye at the camera origin and the target on the camera's +z axis") {
  auto s = parse("LookAt 2 2 2 0 0.5 1 0 0 1\nCamera \"perspective\" \"float fov\" [60]\nWorldBegin\nWorldEnd\n");
  const Transform& w2c = s.camera.world_to_camera;
  check_near(xform(w2c, {2, 2, 2}), {0, 0, 0});
  glm::dvec3 t = xform(w2c, {0, 0.5, 1});
  CHECK(t.x == doctest::Approx(0).epsilon(1e-12));
  CHECK(t.y == doctest::Approx(0).epsilon(1e-12));
  CHECK(t.z == doctest::Approx(std::sqrt(4 + 2.25 + 1)));
  // World up (z) lands in the camera's upper half.
  CHECK(xform(w2c, {2, 2, 3}).y > 0);
  check_near(s.camera.camera_to_world * s.camera.world_to_camera, Transform(1.0));
}

TEST_CASE("the CTM at Camera is world-to-camera and WorldBegin resets the CTM") {
  auto s = parse("Translate 1 2 3\nCamera \"perspective\"\nWorldBegin\nShape \"sphere\"\nWorldEnd\n");
  check_near(xform(s.camera.world_to_camera, {0, 0, 0}), {1, 2, 3});
  check_near(xform(s.camera.camera_to_world, {0, 0, 0}), {-1, -2, -3});
  check_near(s.shapes[0].object_to_world, Transform(1.0));
}

TEST_CASE("TransformBegin and TransformEnd save and restore the CTM only") {
  auto s = world("Material \"matte\"\nTransformBegin\nTranslate 1 0 0\nMaterial \"plastic\"\nShape \"sphere\"\n"
                 "TransformEnd\nShape \"disk\"");
  REQUIRE(s.shapes.size() == 2);
  check_near(xform(s.shapes[0].object_to_world, {0, 0, 0}), {1, 0, 0});
  check_near(s.shapes[1].object_to_world, Transform(1.0));
  CHECK(s.shapes[1].material == 1);  // the material set inside survives
}

TEST_CASE("AttributeBegin and AttributeEnd save and restore the whole graphics state") {
  auto s = world("Material \"matte\"\nAttributeBegin\nTranslate 1 0 0\nMaterial \"plastic\"\nReverseOrientation\n"
                 "AreaLightSource \"diffuse\"\nShape \"sphere\"\nAttributeEnd\nShape \"disk\"");
  REQUIRE(s.shapes.size() == 2);
  CHECK(s.shapes[0].material == 1);
  CHECK(s.shapes[0].reverse_orientation);
  CHECK(s.shapes[0].area_light == 0);
  CHECK(s.shapes[1].material == 0);
  CHECK_FALSE(s.shapes[1].reverse_orientation);
  CHECK(s.shapes[1].area_light == -1);
  check_near(s.shapes[1].object_to_world, Transform(1.0));
}

TEST_CASE("nested attribute blocks unwind one level at a time") {
  auto s = world("AttributeBegin\nTranslate 1 0 0\nAttributeBegin\nTranslate 0 1 0\nShape \"sphere\"\nAttributeEnd\n"
                 "Shape \"sphere\"\nAttributeEnd\nShape \"sphere\"");
  REQUIRE(s.shapes.size() == 3);
  check_near(xform(s.shapes[0].object_to_world, {0, 0, 0}), {1, 1, 0});
  check_near(xform(s.shapes[1].object_to_world, {0, 0, 0}), {1, 0, 0});
  check_near(xform(s.shapes[2].object_to_world, {0, 0, 0}), {0, 0, 0});
}

TEST_CASE("ActiveTransform EndTime leaves the kept start transform alone") {
  check_near(xform(ctm_after("ActiveTransform EndTime\nTranslate 5 0 0\nActiveTransform All\nTranslate 0 1 0"), {0, 0, 0}),
             {0, 1, 0});
  check_near(xform(ctm_after("ActiveTransform StartTime\nTranslate 5 0 0"), {0, 0, 0}), {5, 0, 0});
  auto s = parse("TransformTimes 0 1\nWorldBegin\nWorldEnd\n");
  CHECK(s.syntax == 2);
  // Motion blur is not simulated, and the scene says so, once, where it starts.
  auto m = parse("WorldBegin\nActiveTransform EndTime\nRotate 7 0 0 1\nActiveTransform EndTime\nWorldEnd\n");
  REQUIRE(m.warnings.size() == 1);
  CHECK(m.warnings[0].rfind("s.pbrt:2:1: warning: motion blur is not simulated", 0) == 0);
  CHECK(parse("WorldBegin\nActiveTransform StartTime\nWorldEnd\n").warnings.empty());
}

TEST_CASE("CoordinateSystem stores the CTM and CoordSysTransform restores it") {
  check_near(xform(ctm_after("Translate 1 2 3\nCoordinateSystem \"here\"\nIdentity\nScale 2 2 2\nCoordSysTransform \"here\""),
                   {0, 0, 0}),
             {1, 2, 3});
}

TEST_CASE("the camera coordinate system is camera-to-world and world is the identity") {
  auto s = parse("Translate 0 0 -4\nCamera \"perspective\"\nWorldBegin\nCoordSysTransform \"camera\"\nShape \"sphere\"\n"
                 "Translate 7 7 7\nCoordSysTransform \"world\"\nShape \"disk\"\nWorldEnd\n");
  check_near(s.shapes[0].object_to_world, s.camera.camera_to_world);
  check_near(xform(s.shapes[0].object_to_world, {0, 0, 0}), {0, 0, 4});
  check_near(s.shapes[1].object_to_world, Transform(1.0));
}

TEST_CASE("ReverseOrientation toggles the flag of following shapes") {
  auto s = world("ReverseOrientation\nShape \"sphere\"\nReverseOrientation\nShape \"sphere\"");
  CHECK(s.shapes[0].reverse_orientation);
  CHECK_FALSE(s.shapes[1].reverse_orientation);
}

TEST_CASE("shapes use the current material and default to none") {
  auto s = world("Shape \"sphere\"\nMaterial \"plastic\" \"rgb Kd\" [1 0 0]\nShape \"disk\"");
  CHECK(s.shapes[0].material == -1);
  REQUIRE(s.materials.size() == 1);
  CHECK(s.materials[0].type == "plastic");
  CHECK(s.materials[0].name == "");
  CHECK(s.materials[0].directive == "Material");
  CHECK(s.shapes[1].material == 0);
  CHECK(s.shapes[1].type == "disk");
}

TEST_CASE("MakeNamedMaterial takes its type from the string type parameter and NamedMaterial selects it") {
  auto s = world("MakeNamedMaterial \"gold\" \"string type\" \"metal\" \"spectrum eta\" \"metal-Au-eta\"\n"
                 "Material \"matte\"\nShape \"sphere\"\nNamedMaterial \"gold\"\nShape \"disk\"");
  REQUIRE(s.materials.size() == 2);
  REQUIRE(s.named_materials.count("gold"));
  int gold = s.named_materials.at("gold");
  CHECK(s.materials[gold].type == "metal");
  CHECK(s.materials[gold].name == "gold");
  CHECK(s.materials[gold].directive == "MakeNamedMaterial");
  CHECK(s.shapes[0].material == 1);
  CHECK(s.shapes[1].material == gold);
}

TEST_CASE("a v2 named material inherits unset parameters from the current material") {
  auto s = world("Material \"uber\" \"rgb Kd\" [0.1 0.2 0.3] \"float roughness\" 0.5\n"
                 "MakeNamedMaterial \"m\" \"string type\" \"plastic\" \"float roughness\" 0.1");
  int m = s.named_materials.at("m");
  CHECK(s.materials[m].params.get_float("roughness", 0) == doctest::Approx(0.1));
  REQUIRE(s.materials[m].params.get_spectrum("Kd"));
  CHECK(s.materials[m].params.get_spectrum("Kd")->rgb == glm::dvec3(0.1, 0.2, 0.3));
  // The inherited copy is not reported twice: only the original "Kd" and "roughness" of "uber".
  auto w = report_unused(s, false);
  CHECK(w.size() == 2);
}

TEST_CASE("a v3 named material does not inherit") {
  auto s = parse("Integrator \"path\"\nWorldBegin\nMaterial \"uber\" \"rgb Kd\" [0.1 0.2 0.3]\n"
                 "MakeNamedMaterial \"m\" \"string type\" \"plastic\"\nWorldEnd\n");
  CHECK_FALSE(s.materials[s.named_materials.at("m")].params.has("Kd"));
}

TEST_CASE("a redefined named material replaces the old one with a warning") {
  auto s = world("MakeNamedMaterial \"m\" \"string type\" \"matte\"\nMakeNamedMaterial \"m\" \"string type\" \"glass\"");
  CHECK(s.materials[s.named_materials.at("m")].type == "glass");
  REQUIRE(s.warnings.size() == 1);
  CHECK(s.warnings[0] == "s.pbrt:3:1: warning: named material \"m\" redefined");
}

TEST_CASE("Texture records name, value type, class, parameters and the CTM") {
  auto s = world("Translate 1 0 0\nTexture \"checks\" \"color\" \"checkerboard\" \"float uscale\" 4\n"
                 "Texture \"f\" \"float\" \"constant\"\nTexture \"r\" \"rgb\" \"imagemap\"\nTexture \"sp\" \"spectrum\" \"uv\"");
  REQUIRE(s.textures.size() == 4);
  CHECK(s.textures[0].name == "checks");
  CHECK(s.textures[0].value_type == "spectrum");
  CHECK(s.textures[0].type == "checkerboard");
  CHECK(s.textures[0].params.get_float("uscale", 0) == 4);
  check_near(xform(s.textures[0].texture_to_world, {0, 0, 0}), {1, 0, 0});
  CHECK(s.textures[1].value_type == "float");
  CHECK(s.textures[2].value_type == "spectrum");
  CHECK(s.textures[3].value_type == "spectrum");
}

TEST_CASE("LightSource keeps the CTM as light-to-world") {
  auto s = world("Translate 0 3 0\nLightSource \"point\" \"point from\" [1 0 0]");
  REQUIRE(s.lights.size() == 1);
  CHECK(s.lights[0].type == "point");
  check_near(xform(s.lights[0].light_to_world, *s.lights[0].params.get_point3("from")), {1, 3, 0});
}

TEST_CASE("AreaLightSource binds to the following shapes of its attribute scope") {
  auto s = world("Shape \"sphere\"\nAttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [1 1 1]\nShape \"disk\"\n"
                 "Shape \"sphere\"\nAttributeEnd\nShape \"cone\"\nAttributeBegin\nAreaLightSource \"diffuse\"\n"
                 "Shape \"cylinder\"\nAttributeEnd");
  REQUIRE(s.shapes.size() == 5);
  REQUIRE(s.area_lights.size() == 2);
  CHECK(s.area_lights[0].type == "diffuse");
  CHECK(s.shapes[0].area_light == -1);
  CHECK(s.shapes[1].area_light == 0);
  CHECK(s.shapes[2].area_light == 0);
  CHECK(s.shapes[3].area_light == -1);
  CHECK(s.shapes[4].area_light == 1);
}

TEST_CASE("object definitions collect their shapes and instances keep the CTM at instance time") {
  auto s = world("ObjectBegin \"tree\"\nTranslate 0 1 0\nShape \"sphere\"\nShape \"cone\"\nObjectEnd\n"
                 "Shape \"disk\"\nTranslate 5 0 0\nObjectInstance \"tree\"\nTranslate 5 0 0\nObjectInstance \"tree\"");
  REQUIRE(s.objects.count("tree"));
  const auto& tree = s.objects.at("tree");
  CHECK(tree.name == "tree");
  CHECK(tree.loc.str() == "s.pbrt:2:1");
  REQUIRE(tree.shapes.size() == 2);
  check_near(xform(tree.shapes[0].object_to_world, {0, 0, 0}), {0, 1, 0});
  // ObjectEnd restores the CTM, so "disk" is at the origin and not in the object.
  REQUIRE(s.shapes.size() == 1);
  check_near(s.shapes[0].object_to_world, Transform(1.0));
  REQUIRE(s.instances.size() == 2);
  CHECK(s.instances[0].object == "tree");
  check_near(xform(s.instances[0].instance_to_world, {0, 0, 0}), {5, 0, 0});
  check_near(xform(s.instances[1].instance_to_world, {0, 0, 0}), {10, 0, 0});
  CHECK(s.instances[1].loc.str() == "s.pbrt:11:1");
}

TEST_CASE("Volume, MakeNamedMedium and MediumInterface are accepted") {
  auto s = parse("MakeNamedMedium \"fog\" \"string type\" \"homogeneous\" \"rgb sigma_a\" [1 1 1]\n"
                 "MediumInterface \"\" \"fog\"\nWorldBegin\nMediumInterface \"fog\"\n"
                 "Volume \"homogeneous\" \"point p0\" [0 0 0]\nWorldEnd\n");
  CHECK(s.syntax == 3);
  REQUIRE(s.media.size() == 1);
  CHECK(s.media[0].type == "homogeneous");
  REQUIRE(s.volumes.size() == 1);
  CHECK(s.volumes[0].type == "homogeneous");
}

TEST_CASE("every directive the manual lists parses") {
  auto s = parse(R"(# all directives
Accelerator "kdtree"
ActiveTransform All
Camera "perspective"
ConcatTransform [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1]
CoordinateSystem "c"
CoordSysTransform "c"
Film "image"
Identity
LookAt 0 0 0 0 0 1 0 1 0
PixelFilter "box"
Renderer "sampler"
Rotate 10 1 0 0
Sampler "halton"
Scale 1 1 1
SurfaceIntegrator "tofbipath"
TransformTimes 0 1
Transform [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1]
Translate 0 0 0
VolumeIntegrator "emission"
WorldBegin
AttributeBegin
AreaLightSource "diffuse"
LightSource "distant"
Material "glass"
MakeNamedMaterial "n" "string type" "mirror"
NamedMaterial "n"
Texture "t" "float" "fbm"
ReverseOrientation
TransformBegin
Shape "cylinder"
TransformEnd
AttributeEnd
ObjectBegin "o"
Shape "paraboloid"
ObjectEnd
ObjectInstance "o"
Volume "exponential"
WorldEnd
)");
  CHECK(s.shapes.size() == 1);
  CHECK(s.instances.size() == 1);
  CHECK(s.syntax == 2);
}

TEST_CASE("Include resolves against the including file's folder first, then the top-level folder") {
  auto s = parse_scene_file(TOF_TEST_DATA "/scenes/include_main.pbrt");
  CHECK(s.top_file == TOF_TEST_DATA "/scenes/include_main.pbrt");
  REQUIRE(s.shapes.size() == 3);
  CHECK(s.shapes[0].type == "sphere");    // sub/local.pbrt: next to the including file
  CHECK(s.shapes[1].type == "disk");      // top_only.pbrt: only in the top-level folder
  CHECK(s.shapes[2].type == "cylinder");  // sub/shadow.pbrt wins over ./shadow.pbrt
  CHECK(s.shapes[0].loc.str() == TOF_TEST_DATA "/scenes/sub/local.pbrt:1:1");
  CHECK(s.shapes[1].loc.str() == TOF_TEST_DATA "/scenes/top_only.pbrt:1:1");
  CHECK(s.shapes[0].material == 0);  // the graphics state carries into included files
  CHECK(s.file_count == 5);
}

TEST_CASE("a gzip'd Include is decompressed") {
  auto s = parse_scene_file(TOF_TEST_DATA "/scenes/gz_main.pbrt");
  REQUIRE(s.shapes.size() == 1);
  CHECK(s.shapes[0].type == "trianglemesh");
  CHECK(s.shapes[0].params.get_ints("indices").size() == 3);
  CHECK(s.shapes[0].params.find("P")->loc.str() == TOF_TEST_DATA "/scenes/gz_geometry.pbrt.gz:2:3");
  CHECK(s.file_count == 2);
}

TEST_CASE("Import is accepted as Include and marks the file as v3") {
  auto s = parse("WorldBegin\nImport \"" TOF_TEST_DATA "/scenes/top_only.pbrt\"\nWorldEnd\n");
  REQUIRE(s.shapes.size() == 1);
  CHECK(s.shapes[0].type == "disk");
  CHECK(s.syntax == 3);
}

TEST_CASE("a scene string resolves relative Includes against the current directory") {
  auto old = std::filesystem::current_path();
  std::filesystem::current_path(TOF_TEST_DATA "/scenes");
  SceneDescription s;
  std::string err;
  try {
    s = parse("WorldBegin\nInclude \"sub/local.pbrt\"\nWorldEnd\n");
  } catch (const SceneError& e) {
    err = e.what();
  }
  std::filesystem::current_path(old);
  CHECK(err == "");
  REQUIRE(s.shapes.size() == 1);
  CHECK(s.shapes[0].loc.str() == "sub/local.pbrt:1:1");
}

TEST_CASE("the same file may be included twice when it is not a cycle") {
  auto s = parse("WorldBegin\nInclude \"" TOF_TEST_DATA "/scenes/top_only.pbrt\"\nInclude \"" TOF_TEST_DATA
                 "/scenes/top_only.pbrt\"\nWorldEnd\n");
  CHECK(s.shapes.size() == 2);
}

TEST_CASE("a v3 file may end without WorldEnd") {
  auto s = parse_scene_file(TOF_TEST_DATA "/scenes/v3_no_worldend.pbrt");
  CHECK(s.syntax == 3);
  CHECK(s.shapes.size() == 1);
}

TEST_CASE("a missing top-level file is an error naming it") {
  CHECK_THROWS_WITH(parse_scene_file("/nonexistent/x.pbrt"),
                    "/nonexistent/x.pbrt: error: cannot read scene file \"/nonexistent/x.pbrt\" (not found)");
}

TEST_CASE("known_plugins lists the manual's extensions and pbrt's own names") {
  auto has = [](std::string_view d, const std::string& n) {
    const auto& k = known_plugins(d);
    return std::find(k.begin(), k.end(), n) != k.end();
  };
  for (const char* n : {"sampler", "groundtruth", "metropolis", "surfacepoints", "createprobes", "aggregatetest"})
    CHECK(has("Renderer", n));
  for (const char* n : {"image", "histogram", "signal", "groundtruth", "rgb"}) CHECK(has("Film", n));
  for (const char* n : {"tofdirect", "tofpath", "tofbipath", "path", "photonmap", "useprobes"})
    CHECK(has("SurfaceIntegrator", n));
  for (const char* n : {"pathtof", "directtof", "bdpttof", "bdpt", "volpath"}) CHECK(has("Integrator", n));
  for (const char* n : {"subrange", "lowdiscrepancy", "02sequence", "zerotwosequence", "sobol"}) CHECK(has("Sampler", n));
  for (const char* n : {"trianglemesh", "plymesh", "curve", "bilinearmesh"}) CHECK(has("Shape", n));
  for (const char* n : {"perspective", "realistic"}) CHECK(has("Camera", n));
  for (const char* n : {"point", "goniometric", "infinite"}) CHECK(has("LightSource", n));
  CHECK(has("AreaLightSource", "diffuse"));
  for (const char* n : {"matte", "uber", "disney", "none", ""}) CHECK(has("Material", n));
  CHECK(has("MakeNamedMaterial", "uber"));
  for (const char* n : {"imagemap", "ptex", "directionmix"}) CHECK(has("Texture", n));
  for (const char* n : {"box", "sinc"}) CHECK(has("PixelFilter", n));
  for (const char* n : {"bvh", "bruteforce"}) CHECK(has("Accelerator", n));
  CHECK(known_plugins("Frobnicate").empty());
  CHECK_FALSE(has("Shape", "spere"));
}

TEST_CASE("an unknown plugin name is an error listing the known names") {
  CHECK_THROWS_WITH(parse("Film \"png\"\nWorldBegin\nWorldEnd\n"),
                    "s.pbrt:1:6: error: unknown Film \"png\" (known: image, histogram, signal, groundtruth, rgb, cwtof, gated)");
  CHECK_THROWS_WITH(world("MakeNamedMaterial \"m\" \"string type\" \"wood\""),
                    doctest::Contains("s.pbrt:2:23: error: unknown Material \"wood\" (known: matte, plastic,"));
}

TEST_CASE("an empty material type is allowed") {
  auto s = world("Material \"\"\nShape \"sphere\"");
  CHECK(s.materials[0].type == "");
}

TEST_CASE("parsing arbitrary bytes gives a SceneError, not a crash") {
  std::string junk;
  for (int i = 0; i < 256; ++i) junk += static_cast<char>(i);
  CHECK_THROWS_AS(parse(junk), SceneError);
  CHECK_THROWS_AS(parse(std::string(10000, '[')), SceneError);
  CHECK_THROWS_AS(parse("WorldBegin\nShape \"sphere\" \"float r\" [" + std::string(100000, '1') + "]"), SceneError);
}
