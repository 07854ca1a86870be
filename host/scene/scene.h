// The parsed scene: what a pbrt-v2 or pbrt-v3 file says, with the place every
// directive and parameter came from. Knows the pbrt language and nothing about
// OpenCL; host/flatten/ turns it into device arrays.
#pragma once

#include <glm/glm.hpp>

#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace tof {

// A place in a scene file. `file` is shared between all locations of one file.
struct SourceLoc {
  std::shared_ptr<const std::string> file;
  int line = 0;
  int col = 0;
  std::string str() const;  // "path:line:col", or "<unknown>"
};

// Every scene error: what() is "file:line:col: error: message". main() maps it
// to exit code 2.
class SceneError : public std::runtime_error {
 public:
  SceneError(const SourceLoc& loc, const std::string& message);
  const SourceLoc& loc() const { return loc_; }
  const std::string& message() const { return message_; }

 private:
  SourceLoc loc_;
  std::string message_;
};

enum class ParamType {
  Float, Integer, Bool, String, Texture,
  Point2, Vector2, Point3, Vector3, Normal3,
  RGB, XYZ, Blackbody, Spectrum
};
const char* param_type_name(ParamType t);

// A spectrum as written in the file; host/flatten/spectrum.* evaluates it.
struct SpectrumDesc {
  enum class Kind { RGB, XYZ, Blackbody, Sampled, Named } kind = Kind::Sampled;
  glm::dvec3 rgb{0.0};        // RGB, XYZ
  std::vector<double> lambda_nm, value;  // Sampled: sorted by wavelength
  double temperature_k = 0.0; // Blackbody
  double blackbody_scale = 1.0;
  bool blackbody_normalized = false;  // pbrt-v3: peak normalised to 1
  std::string name;           // Named, e.g. "metal-Cu-eta"
  SourceLoc loc;
};

struct Param {
  ParamType type = ParamType::Float;
  std::string name;
  std::string type_word;            // the type as written ("color", "point3", ...), for messages
  SourceLoc loc;                    // of the "type name" string
  std::vector<double> numbers;      // float/int/point/vector/normal/rgb/xyz/blackbody/spectrum pairs
  std::vector<std::string> strings; // string, texture, spectrum given as file or name
  std::vector<bool> bools;
  std::vector<SpectrumDesc> spectra;  // filled for RGB/XYZ/Blackbody/Spectrum
  mutable bool looked_up = false;
};

// Parameter list of one directive. Getters mark the parameter as used and throw
// SceneError (at the parameter's place) on a wrong type or value count.
class ParamSet {
 public:
  void add(Param p);  // a later parameter of the same name replaces the earlier
  // Adds the parameters of `defaults` this set does not have (v2 named materials).
  void inherit(const ParamSet& defaults);

  const Param* find(std::string_view name) const;  // marks used; nullptr if absent
  bool has(std::string_view name) const;           // does not mark

  double get_float(std::string_view name, double def) const;
  int get_int(std::string_view name, int def) const;
  bool get_bool(std::string_view name, bool def) const;
  std::string get_string(std::string_view name, const std::string& def) const;
  std::vector<double> get_floats(std::string_view name) const;  // empty if absent
  std::vector<int> get_ints(std::string_view name) const;
  std::vector<glm::dvec2> get_point2s(std::string_view name) const;
  std::vector<glm::dvec3> get_point3s(std::string_view name) const;  // point / point3
  std::vector<glm::dvec3> get_vector3s(std::string_view name) const;
  std::vector<glm::dvec3> get_normals(std::string_view name) const;
  std::optional<glm::dvec3> get_point3(std::string_view name) const;
  std::optional<SpectrumDesc> get_spectrum(std::string_view name) const;
  std::string get_texture(std::string_view name) const;  // "" if absent

  // Location of a parameter (for messages); the directive's place if absent.
  SourceLoc loc_of(std::string_view name, const SourceLoc& fallback) const;
  std::vector<const Param*> unused() const;
  const std::vector<Param>& params() const { return params_; }
  bool empty() const { return params_.empty(); }
  // Marks every parameter as used (e.g. the inherited copies of a named material).
  void mark_all_used() const;

 private:
  std::vector<Param> params_;
  // name -> index in params_, so adding n parameters is O(n), not O(n^2).
  std::unordered_map<std::string, std::size_t> index_;
};

using Transform = glm::dmat4;  // column-major, glm conventions

struct Entity {
  std::string type;  // plugin name, e.g. "perspective"; "" if the directive was absent
  ParamSet params;
  SourceLoc loc;     // of the directive keyword
  std::string directive;  // the keyword, e.g. "Shape", "MakeNamedMaterial" (for messages)
};

struct CameraEntity : Entity {
  Transform camera_to_world{1.0};  // inverse of the CTM at the Camera directive
  Transform world_to_camera{1.0};
  int medium = -1;  // pbrt-v3: the outside medium current at Camera (index into media); -1: vacuum
};

// pbrt-v3 MakeNamedMedium, or a pbrt-v2 Volume (name ""): the transform
// current at the directive maps the medium's space to the world.
struct MediumEntity : Entity {
  std::string name;
  Transform medium_to_world{1.0};
};

struct MaterialEntity : Entity {
  std::string name;  // for named materials; "" otherwise
};

struct TextureEntity : Entity {
  std::string name;
  std::string value_type;  // "float" or "spectrum" ("color" and "rgb" map to "spectrum")
  Transform texture_to_world{1.0};
};

struct LightEntity : Entity {
  Transform light_to_world{1.0};
  int medium = -1;  // pbrt-v3: the outside medium current at LightSource (index into media); -1: vacuum
};

struct AreaLightEntity : Entity {};

struct ShapeEntity : Entity {
  Transform object_to_world{1.0};
  bool reverse_orientation = false;
  int material = -1;    // index into SceneDescription::materials; -1: default matte
  int area_light = -1;  // index into SceneDescription::area_lights; -1: none
  // pbrt-v3 MediumInterface current at the shape: indices into media, -1 vacuum.
  int medium_inside = -1, medium_outside = -1;
};

struct ObjectDefinition {
  std::string name;
  SourceLoc loc;
  std::vector<ShapeEntity> shapes;  // object_to_world relative to the instance
};

struct InstanceEntity {
  std::string object;
  Transform instance_to_world{1.0};
  SourceLoc loc;
};

struct SceneDescription {
  int syntax = 2;             // 3 once a v3-only directive or type is seen
  double metres_per_unit = 1.0;  // ParseOptions::metres_per_unit, already applied
  std::string top_file;       // path of the top-level file ("" for strings)
  CameraEntity camera;        // type "perspective" with fov 90 if absent
  Entity film;                // type "" if absent (then "image")
  Entity sampler, filter, renderer, surface_integrator, volume_integrator, integrator,
      accelerator;
  std::vector<MaterialEntity> materials;
  std::map<std::string, int> named_materials;
  std::vector<TextureEntity> textures;
  std::vector<LightEntity> lights;
  std::vector<AreaLightEntity> area_lights;
  std::vector<ShapeEntity> shapes;
  std::map<std::string, ObjectDefinition> objects;
  std::vector<InstanceEntity> instances;
  std::vector<MediumEntity> volumes, media;  // pbrt-v2 Volume; pbrt-v3 MakeNamedMedium (docs/media.md)
  std::map<std::string, int> named_media;    // name -> index into media (the last definition)
  std::vector<std::string> warnings;   // "file:line:col: warning: ..." in order
  int file_count = 0;                  // files read, includes counted
};

struct ParseOptions {
  bool strict = false;  // unused parameters are errors
  // --scene-unit: metres per scene unit. Every world transform (shapes,
  // lights, textures, instances, the camera) gets a uniform scale by it on
  // the world side, so the scene's world space is in metres: path lengths,
  // areas and the inverse-square falloff of point lights are metres.
  double metres_per_unit = 1.0;
};

// "m", "cm", "mm", "km" or a positive number of metres; throws
// std::invalid_argument otherwise.
double parse_scene_unit(const std::string& u);

SceneDescription parse_scene_file(const std::string& path, const ParseOptions& opts = {});
SceneDescription parse_scene_string(std::string_view text, const std::string& name,
                                    const ParseOptions& opts = {});

// Known plugin names per directive ("Shape", "Camera", "Film", ...), for
// validation and for the "unknown plugin" message.
const std::vector<std::string>& known_plugins(std::string_view directive);

// After everything that reads parameters has run: one warning per unused
// parameter ("file:line:col: warning: unused parameter \"float foo\" of Shape \"sphere\""),
// or a SceneError for the first when `strict`.
std::vector<std::string> report_unused(const SceneDescription& scene, bool strict);

}  // namespace tof
