// libFuzzer target for the scene language: feeds arbitrary bytes to
// parse_scene_string (tokenizer, parser, parameter checks, Include handling)
// and then exercises the typed getters and report_unused. A SceneError is the
// expected way to reject input; anything else (crash, sanitizer report,
// another exception, hang) is a bug.
#include "scene/scene.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace {

// Reads every parameter through the getters the flattener uses, so their
// type/count checks run on fuzzed input too.
void poke(const tof::ParamSet& ps) {
  for (const auto& p : ps.params()) {
    try {
      switch (p.type) {
        case tof::ParamType::Float: ps.get_floats(p.name); ps.get_float(p.name, 0); break;
        case tof::ParamType::Integer: ps.get_ints(p.name); ps.get_int(p.name, 0); break;
        case tof::ParamType::Bool: ps.get_bool(p.name, false); break;
        case tof::ParamType::String: ps.get_string(p.name, ""); break;
        case tof::ParamType::Texture: ps.get_texture(p.name); break;
        case tof::ParamType::Point2:
        case tof::ParamType::Vector2: ps.get_point2s(p.name); break;
        case tof::ParamType::Point3: ps.get_point3s(p.name); ps.get_point3(p.name); break;
        case tof::ParamType::Vector3: ps.get_vector3s(p.name); break;
        case tof::ParamType::Normal3: ps.get_normals(p.name); break;
        default: ps.get_spectrum(p.name); break;
      }
    } catch (const tof::SceneError&) {
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    tof::SceneDescription s = tof::parse_scene_string(text, "fuzz.pbrt");
    for (const auto& sh : s.shapes) poke(sh.params);
    for (const auto& m : s.materials) poke(m.params);
    for (const auto& l : s.lights) poke(l.params);
    poke(s.film.params);
    tof::report_unused(s, false);
    try {
      tof::report_unused(s, true);
    } catch (const tof::SceneError&) {
    }
  } catch (const tof::SceneError& e) {
    // The message must be well formed: "<loc>: error: <message>".
    std::string_view w = e.what();
    if (w.find(": error: ") == std::string_view::npos) __builtin_trap();
  }
  return 0;
}
