// Source locations, SceneError and ParamSet: the typed parameter lists every
// directive carries. Getters mark a parameter used (for report_unused) and
// reject a wrong type or value count at the parameter's own place.
#include "scene/scene.h"
#include "scene/tokenizer.h"

#include <algorithm>
#include <cmath>
#include <climits>

namespace tof {

using scene_detail::qstr;

std::string SourceLoc::str() const {
  if (!file) return "<unknown>";
  if (line <= 0) return *file;  // the file as a whole (it could not be read)
  return *file + ":" + std::to_string(line) + ":" + std::to_string(col);
}

SceneError::SceneError(const SourceLoc& loc, const std::string& message)
    : std::runtime_error(loc.str() + ": error: " + message), loc_(loc), message_(message) {}

const char* param_type_name(ParamType t) {
  switch (t) {
    case ParamType::Float: return "float";
    case ParamType::Integer: return "integer";
    case ParamType::Bool: return "bool";
    case ParamType::String: return "string";
    case ParamType::Texture: return "texture";
    case ParamType::Point2: return "point2";
    case ParamType::Vector2: return "vector2";
    case ParamType::Point3: return "point3";
    case ParamType::Vector3: return "vector3";
    case ParamType::Normal3: return "normal";
    case ParamType::RGB: return "rgb";
    case ParamType::XYZ: return "xyz";
    case ParamType::Blackbody: return "blackbody";
    case ParamType::Spectrum: return "spectrum";
  }
  return "?";
}

namespace {

// "float fov" as the file wrote it, quoted, for messages.
std::string decl(const Param& p) {
  return qstr((p.type_word.empty() ? std::string(param_type_name(p.type)) : p.type_word) + " " +
                p.name);
}

void expect_type(const Param& p, ParamType t, const char* what = nullptr) {
  if (p.type != t)
    throw SceneError(p.loc, "parameter " + decl(p) + " has type " + param_type_name(p.type) +
                                ", expected " + (what ? what : param_type_name(t)));
}

void expect_count(const Param& p, size_t have, size_t want) {
  if (have != want)
    throw SceneError(p.loc, "parameter " + decl(p) + " needs " + std::to_string(want) +
                                (want == 1 ? " value" : " values") + ", got " + std::to_string(have));
}

template <class V, int N>
std::vector<V> tuples(const Param& p) {
  if (p.numbers.size() % N != 0)
    throw SceneError(p.loc, "parameter " + decl(p) + " needs a multiple of " + std::to_string(N) +
                                " values, got " + std::to_string(p.numbers.size()));
  std::vector<V> out(p.numbers.size() / N);
  for (size_t i = 0; i < out.size(); ++i)
    for (int k = 0; k < N; ++k) out[i][k] = p.numbers[i * N + k];
  return out;
}

}  // namespace

void ParamSet::add(Param p) {
  auto [it, fresh] = index_.emplace(p.name, params_.size());
  if (!fresh) {
    params_[it->second] = std::move(p);
    return;
  }
  params_.push_back(std::move(p));
}

void ParamSet::inherit(const ParamSet& defaults) {
  for (const auto& d : defaults.params_) {
    if (has(d.name)) continue;
    index_.emplace(d.name, params_.size());
    params_.push_back(d);
    // The copy is reported (if unused) by the directive that wrote it, so the
    // inherited copy must not produce a second warning.
    params_.back().looked_up = true;
  }
}

void ParamSet::mark_all_used() const {
  for (const auto& p : params_) p.looked_up = true;
}

const Param* ParamSet::find(std::string_view name) const {
  auto it = index_.find(std::string(name));
  if (it == index_.end()) return nullptr;
  const Param& p = params_[it->second];
  p.looked_up = true;
  return &p;
}

bool ParamSet::has(std::string_view name) const { return index_.count(std::string(name)) != 0; }

double ParamSet::get_float(std::string_view name, double def) const {
  const Param* p = find(name);
  if (!p) return def;
  expect_type(*p, ParamType::Float);
  expect_count(*p, p->numbers.size(), 1);
  return p->numbers[0];
}

int ParamSet::get_int(std::string_view name, int def) const {
  const Param* p = find(name);
  if (!p) return def;
  expect_type(*p, ParamType::Integer);
  expect_count(*p, p->numbers.size(), 1);
  return static_cast<int>(p->numbers[0]);  // the parser checked range and integrality
}

bool ParamSet::get_bool(std::string_view name, bool def) const {
  const Param* p = find(name);
  if (!p) return def;
  expect_type(*p, ParamType::Bool);
  expect_count(*p, p->bools.size(), 1);
  return p->bools[0];
}

std::string ParamSet::get_string(std::string_view name, const std::string& def) const {
  const Param* p = find(name);
  if (!p) return def;
  expect_type(*p, ParamType::String);
  expect_count(*p, p->strings.size(), 1);
  return p->strings[0];
}

std::vector<double> ParamSet::get_floats(std::string_view name) const {
  const Param* p = find(name);
  if (!p) return {};
  expect_type(*p, ParamType::Float);
  return p->numbers;
}

std::vector<int> ParamSet::get_ints(std::string_view name) const {
  const Param* p = find(name);
  if (!p) return {};
  expect_type(*p, ParamType::Integer);
  std::vector<int> out;
  out.reserve(p->numbers.size());
  for (double v : p->numbers) out.push_back(static_cast<int>(v));
  return out;
}

std::vector<glm::dvec2> ParamSet::get_point2s(std::string_view name) const {
  const Param* p = find(name);
  if (!p) return {};
  expect_type(*p, ParamType::Point2);
  return tuples<glm::dvec2, 2>(*p);
}

std::vector<glm::dvec3> ParamSet::get_point3s(std::string_view name) const {
  const Param* p = find(name);
  if (!p) return {};
  expect_type(*p, ParamType::Point3, "point");
  return tuples<glm::dvec3, 3>(*p);
}

std::vector<glm::dvec3> ParamSet::get_vector3s(std::string_view name) const {
  const Param* p = find(name);
  if (!p) return {};
  expect_type(*p, ParamType::Vector3, "vector");
  return tuples<glm::dvec3, 3>(*p);
}

std::vector<glm::dvec3> ParamSet::get_normals(std::string_view name) const {
  const Param* p = find(name);
  if (!p) return {};
  expect_type(*p, ParamType::Normal3);
  return tuples<glm::dvec3, 3>(*p);
}

std::optional<glm::dvec3> ParamSet::get_point3(std::string_view name) const {
  const Param* p = find(name);
  if (!p) return std::nullopt;
  expect_type(*p, ParamType::Point3, "point");
  expect_count(*p, p->numbers.size(), 3);
  return glm::dvec3(p->numbers[0], p->numbers[1], p->numbers[2]);
}

std::optional<SpectrumDesc> ParamSet::get_spectrum(std::string_view name) const {
  const Param* p = find(name);
  if (!p) return std::nullopt;
  if (p->type != ParamType::RGB && p->type != ParamType::XYZ && p->type != ParamType::Blackbody &&
      p->type != ParamType::Spectrum)
    throw SceneError(p->loc, "parameter " + decl(*p) + " has type " + param_type_name(p->type) +
                                 ", expected a spectrum (rgb, xyz, blackbody or spectrum)");
  if (p->spectra.size() != 1)
    throw SceneError(p->loc, "parameter " + decl(*p) + " needs 1 spectrum, got " +
                                 std::to_string(p->spectra.size()));
  return p->spectra[0];
}

std::string ParamSet::get_texture(std::string_view name) const {
  const Param* p = find(name);
  if (!p) return "";
  expect_type(*p, ParamType::Texture);
  expect_count(*p, p->strings.size(), 1);
  return p->strings[0];
}

SourceLoc ParamSet::loc_of(std::string_view name, const SourceLoc& fallback) const {
  auto it = index_.find(std::string(name));
  return it == index_.end() ? fallback : params_[it->second].loc;
}

std::vector<const Param*> ParamSet::unused() const {
  std::vector<const Param*> out;
  for (const auto& p : params_)
    if (!p.looked_up) out.push_back(&p);
  return out;
}

}  // namespace tof
