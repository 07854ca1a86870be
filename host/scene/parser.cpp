// The pbrt-v2/v3 parser: reads directives from a stack of tokenized files
// (Include pushes one, end of an included file pops it), keeps pbrt's graphics
// state (CTM, attribute/transform stacks, materials, area lights, named
// coordinate systems, object definitions) and fills a SceneDescription.
//
// It never recurses per token or per Include, bounds include depth and file
// count, reads only regular files and caps their size, so any byte sequence
// ends in a SceneDescription or one SceneError (see fuzz/fuzz_parser.cpp).
//
// WorldEnd: pbrt-v2 requires it; pbrt-v3 files may end without it. The parser
// therefore reports "missing WorldEnd" only when the file never used a v3-only
// directive or type (syntax == 2 at the end of input).
#include "scene/scene.h"
#include "scene/tokenizer.h"

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace tof {

using scene_detail::qstr;
using scene_detail::Token;
using scene_detail::Tokenizer;
namespace fs = std::filesystem;

namespace {

constexpr int kMaxIncludeDepth = 64;
constexpr int kMaxFiles = 100000;
// Larger inputs are certainly a mistake (or /dev/zero behind a link) and would
// only exhaust memory; gzip'd files are capped after decompression.
constexpr uint64_t kMaxFileBytes = uint64_t(4) << 30;
constexpr uint64_t kGzFloorBytes = uint64_t(256) << 20;
constexpr uint64_t kGzMaxRatio = 64;

using K = Token::Kind;

// Reads a regular file (gzip'd when the name ends in .gz). Returns "" on
// success, else why it failed.
std::string read_file(const std::string& path, std::string& out) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return "not found";
  if (!fs::is_regular_file(path, ec)) return "not a regular file";
  const bool gz = path.size() > 3 && path.compare(path.size() - 3, 3, ".gz") == 0;
  if (gz) {
    // Scene text compresses 3-10x; gzip can reach 1000x. Past 256 MiB the
    // unpacked text may be at most 64x the packed file, so a small "bomb"
    // is refused before it fills memory (what is read is held whole).
    const auto packed = fs::file_size(path, ec);
    const uint64_t cap = std::min<uint64_t>(kMaxFileBytes, std::max<uint64_t>(kGzFloorBytes, (ec ? 0 : packed) * kGzMaxRatio));
    gzFile f = gzopen(path.c_str(), "rb");
    if (!f) return "cannot open";
    char buf[1 << 16];
    for (;;) {
      int n = gzread(f, buf, sizeof buf);
      if (n < 0) {
        gzclose(f);
        return "corrupt gzip data";
      }
      if (n == 0) break;
      out.append(buf, static_cast<size_t>(n));
      if (out.size() > cap) {
        gzclose(f);
        out.clear();
        out.shrink_to_fit();
        return cap == kMaxFileBytes ? std::string("file too large")
                                    : "unpacks to more than " + std::to_string(cap >> 20) + " MiB, " +
                                          std::to_string(kGzMaxRatio) +
                                          " times its packed size: a corrupt file or a gzip bomb";
      }
    }
    gzclose(f);
    return "";
  }
  auto size = fs::file_size(path, ec);
  if (ec) return "cannot stat";
  if (size > kMaxFileBytes) return "file too large";
  std::ifstream in(path, std::ios::binary);
  if (!in) return "cannot open";
  out.resize(size);
  in.read(out.data(), static_cast<std::streamsize>(size));
  out.resize(static_cast<size_t>(in.gcount()));
  return "";
}

std::string fmt_num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

std::string describe(const Token& t) {
  switch (t.kind) {
    case K::End: return "end of file";
    case K::String: return "string " + qstr(t.text);
    case K::Word: return qstr(t.text);
    case K::LBracket: return "[";
    case K::RBracket: return "]";
  }
  return "?";
}

// Parses a bare word as a finite double; throws at the token otherwise.
double to_number(const Token& t) {
  if (t.kind != K::Word) throw SceneError(t.loc, "expected a number, got " + describe(t));
  const char* b = t.text.data();
  const char* e = b + t.text.size();
  // from_chars takes no leading '+', pbrt files sometimes have one.
  if (b != e && *b == '+') {
    ++b;
    if (b != e && (*b == '+' || *b == '-')) throw SceneError(t.loc, "invalid number " + qstr(t.text));
  }
  double v = 0.0;
  auto r = std::from_chars(b, e, v);
  if (r.ec == std::errc::invalid_argument || r.ptr != e || b == e)
    throw SceneError(t.loc, "invalid number " + qstr(t.text));
  if (r.ec == std::errc::result_out_of_range) {
    // Overflow (1e999) becomes HUGE_VAL below; underflow is a harmless 0/denormal.
    v = std::strtod(std::string(b, e).c_str(), nullptr);
  }
  if (!std::isfinite(v)) throw SceneError(t.loc, "number " + qstr(t.text) + " is not finite");
  // The device computes in float: a number past float range would become inf
  // there, and a nonzero one below its smallest normal value would become 0
  // or lose its precision, silently.
  const double a = std::fabs(v);
  if (a > double(std::numeric_limits<float>::max()))
    throw SceneError(t.loc, "number " + qstr(t.text) + " is past the float range (|x| <= 3.4e38)");
  if (a != 0.0 && a < double(std::numeric_limits<float>::min()))
    throw SceneError(t.loc, "number " + qstr(t.text) +
                                " is below the float range (nonzero |x| >= 1.2e-38); write 0 for zero");
  return v;
}

const std::set<std::string, std::less<>>& named_spectra() {
  // pbrt-v4's built-in spectra (flatten decides which it can evaluate).
  static const std::set<std::string, std::less<>> names = {
      "glass-BK7", "glass-BAF10", "glass-FK51A", "glass-LASF9", "glass-F5", "glass-F10", "glass-F11",
      "metal-Ag-eta", "metal-Ag-k", "metal-Al-eta", "metal-Al-k", "metal-Au-eta", "metal-Au-k",
      "metal-Cu-eta", "metal-Cu-k", "metal-CuZn-eta", "metal-CuZn-k", "metal-MgO-eta",
      "metal-MgO-k", "metal-TiO2-eta", "metal-TiO2-k", "stdillum-A", "stdillum-D50",
      "stdillum-D65", "stdillum-F1", "stdillum-F2", "stdillum-F3", "stdillum-F4", "stdillum-F5",
      "stdillum-F6", "stdillum-F7", "stdillum-F8", "stdillum-F9", "stdillum-F10", "stdillum-F11",
      "stdillum-F12", "illum-acesD60", "illum-shortRed", "illum-shortGreen", "illum-shortBlue"};
  return names;
}

struct TypeInfo {
  ParamType type;
  bool v3_only;
};

const std::unordered_map<std::string, TypeInfo>& type_words() {
  static const std::unordered_map<std::string, TypeInfo> m = {
      {"float", {ParamType::Float, false}},      {"integer", {ParamType::Integer, false}},
      {"bool", {ParamType::Bool, false}},        {"string", {ParamType::String, false}},
      {"texture", {ParamType::Texture, false}},  {"point", {ParamType::Point3, false}},
      {"vector", {ParamType::Vector3, false}},   {"normal", {ParamType::Normal3, false}},
      {"color", {ParamType::RGB, false}},        {"rgb", {ParamType::RGB, false}},
      {"xyz", {ParamType::XYZ, false}},          {"blackbody", {ParamType::Blackbody, false}},
      {"spectrum", {ParamType::Spectrum, false}}, {"point2", {ParamType::Point2, true}},
      {"point3", {ParamType::Point3, true}},     {"vector2", {ParamType::Vector2, true}},
      {"vector3", {ParamType::Vector3, true}},   {"normal3", {ParamType::Normal3, true}},
  };
  return m;
}

struct GraphicsState {
  Transform ctm{1.0};
  bool reverse_orientation = false;
  int material = -1;
  int plain_material = -1;  // last Material directive: what v2 named materials inherit
  int area_light = -1;
  bool active_start = true, active_end = true;
  // pbrt-v3 MediumInterface: names ("" vacuum) and where they were written.
  std::string medium_inside, medium_outside;
  SourceLoc medium_inside_loc, medium_outside_loc;
};

struct Frame {
  enum class Kind { Attribute, Transform, Object } kind;
  SourceLoc loc;
  GraphicsState saved;
};

const char* begin_name(Frame::Kind k) {
  switch (k) {
    case Frame::Kind::Attribute: return "AttributeBegin";
    case Frame::Kind::Transform: return "TransformBegin";
    case Frame::Kind::Object: return "ObjectBegin";
  }
  return "?";
}
const char* end_name(Frame::Kind k) {
  switch (k) {
    case Frame::Kind::Attribute: return "AttributeEnd";
    case Frame::Kind::Transform: return "TransformEnd";
    case Frame::Kind::Object: return "ObjectEnd";
  }
  return "?";
}

struct Input {
  std::unique_ptr<Tokenizer> tok;
  std::string path;       // as shown in locations
  std::string dir;        // folder Includes resolve against first
  std::string canonical;  // for cycle detection; "" for a string
};

class Parser {
 public:
  Parser(SceneDescription& scene, const ParseOptions& opts) : s_(scene) {
    named_cs_["world"] = Transform(1.0);
    if (!(opts.metres_per_unit > 0.0) || !std::isfinite(opts.metres_per_unit))
      throw std::invalid_argument("metres per scene unit must be a positive number");
    s_.metres_per_unit = opts.metres_per_unit;
    unit_ = glm::scale(Transform(1.0), glm::dvec3(opts.metres_per_unit));
  }

  void push(std::string text, const std::string& path, const std::string& dir,
            const std::string& canonical) {
    Input in;
    in.tok = std::make_unique<Tokenizer>(std::move(text), std::make_shared<const std::string>(path));
    in.path = path;
    in.dir = dir;
    in.canonical = canonical;
    inputs_.push_back(std::move(in));
  }

  void run(const std::string& top_dir);

 private:
  using Handler = void (Parser::*)(const Token&);
  static const std::unordered_map<std::string, Handler>& handlers();
  static bool is_directive(const std::string& w) { return handlers().count(w) != 0; }

  Tokenizer& tok() { return *inputs_.back().tok; }
  Token next() { return tok().next(); }
  const Token& peek() { return tok().peek(); }

  void warn(const SourceLoc& loc, const std::string& msg) {
    s_.warnings.push_back(loc.str() + ": warning: " + msg);
  }

  // --- arguments -----------------------------------------------------------
  Token expect_string(const Token& dir) {
    Token t = next();
    if (t.kind != K::String)
      throw SceneError(t.loc, "expected a quoted string after " + dir.text + ", got " + describe(t));
    return t;
  }
  double expect_number(const Token& dir) {
    Token t = next();
    if (t.kind != K::Word || is_directive(t.text))
      throw SceneError(t.loc, "expected a number after " + dir.text + ", got " + describe(t));
    return to_number(t);
  }
  Transform read_matrix(const Token& dir);
  void check_plugin(const Token& dir, const std::string& directive, const Token& name_tok) {
    check_plugin_name(directive, name_tok.text, name_tok.loc);
    (void)dir;
  }
  void check_plugin_name(const std::string& directive, const std::string& name, const SourceLoc& loc);
  ParamSet read_params();
  Param read_param(const Token& decl);
  void fill_spectrum_strings(Param& p, const std::vector<Token>& vals);
  Entity read_entity(const Token& dir);

  // --- state ---------------------------------------------------------------
  void require_world(const Token& dir) {
    if (!in_world_) throw SceneError(dir.loc, dir.text + " is not allowed before WorldBegin");
  }
  void require_options(const Token& dir) {
    if (in_world_) throw SceneError(dir.loc, dir.text + " is not allowed after WorldBegin");
  }
  void require_balanced() {
    if (!frames_.empty()) {
      const Frame& f = frames_.back();
      throw SceneError(f.loc, std::string(begin_name(f.kind)) + " without matching " + end_name(f.kind));
    }
  }
  void apply(const Transform& m, const Token& d) {
    // Motion blur is not simulated: only the start transform is kept, so
    // directives under "ActiveTransform EndTime" change nothing.
    if (gs_.active_start) set_ctm(gs_.ctm * m, d);
  }
  void set_ctm(const Transform& m, const Token& d) {
    if (!gs_.active_start) return;
    // The device computes in float: a transform past float range (Translate
    // 3e38 twice) would put the geometry at inf and render nothing.
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r)
        if (!(std::fabs(m[c][r]) <= double(std::numeric_limits<float>::max())))
          throw SceneError(d.loc, d.text + " makes the current transform leave the float range (|x| <= 3.4e38)");
    gs_.ctm = m;
  }
  void push_frame(Frame::Kind k, const SourceLoc& loc) { frames_.push_back({k, loc, gs_}); }
  void pop_frame(Frame::Kind k, const Token& end);
  void set_v3() { s_.syntax = 3; }

  // --- directives ----------------------------------------------------------
  void d_accelerator(const Token& d) { require_options(d); s_.accelerator = read_entity(d); }
  void d_camera(const Token& d);
  void d_film(const Token& d) { require_options(d); s_.film = read_entity(d); }
  void d_filter(const Token& d) { require_options(d); s_.filter = read_entity(d); }
  void d_renderer(const Token& d) { require_options(d); s_.renderer = read_entity(d); }
  void d_sampler(const Token& d) { require_options(d); s_.sampler = read_entity(d); }
  void d_surface(const Token& d) { require_options(d); s_.surface_integrator = read_entity(d); }
  void d_volint(const Token& d) { require_options(d); s_.volume_integrator = read_entity(d); }
  void d_integrator(const Token& d) { set_v3(); require_options(d); s_.integrator = read_entity(d); }
  void d_active(const Token& d);
  void d_area_light(const Token& d);
  void d_attr_begin(const Token& d) { push_frame(Frame::Kind::Attribute, d.loc); }
  void d_attr_end(const Token& d) { pop_frame(Frame::Kind::Attribute, d); }
  void d_trans_begin(const Token& d) { push_frame(Frame::Kind::Transform, d.loc); }
  void d_trans_end(const Token& d) { pop_frame(Frame::Kind::Transform, d); }
  void d_concat(const Token& d) { apply(read_matrix(d), d); }
  void d_transform(const Token& d) { set_ctm(read_matrix(d), d); }
  void d_identity(const Token& d) { set_ctm(Transform(1.0), d); }
  void d_translate(const Token& d);
  void d_scale(const Token& d);
  void d_rotate(const Token& d);
  void d_lookat(const Token& d);
  void d_coordsys(const Token& d) { named_cs_[expect_string(d).text] = gs_.ctm; }
  void d_coordsys_transform(const Token& d);
  void d_transform_times(const Token& d) {
    require_options(d);
    expect_number(d);
    expect_number(d);
  }
  void d_reverse(const Token&) { gs_.reverse_orientation = !gs_.reverse_orientation; }
  void d_include(const Token& d);
  void d_import(const Token& d) { set_v3(); d_include(d); }
  void d_light(const Token& d);
  void d_make_named_material(const Token& d);
  void d_material(const Token& d);
  void d_named_material(const Token& d);
  void d_object_begin(const Token& d);
  void d_object_end(const Token& d);
  void d_object_instance(const Token& d);
  void d_shape(const Token& d);
  void d_texture(const Token& d);
  void d_volume(const Token& d) {
    require_world(d);
    MediumEntity v;
    static_cast<Entity&>(v) = read_entity(d);
    v.medium_to_world = unit_ * gs_.ctm;
    s_.volumes.push_back(std::move(v));
  }
  // A MediumInterface name as a medium index (-1: "", vacuum).
  int medium_index(const std::string& name, const SourceLoc& loc) const {
    if (name.empty()) return -1;
    auto it = s_.named_media.find(name);
    if (it == s_.named_media.end()) throw SceneError(loc, "named medium " + qstr(name) + " is not defined");
    return it->second;
  }
  void d_make_named_medium(const Token& d);
  void d_medium_interface(const Token& d);
  void d_world_begin(const Token& d);
  void d_world_end(const Token& d);

  SceneDescription& s_;
  std::vector<Input> inputs_;
  std::string top_dir_;
  GraphicsState gs_;
  std::vector<Frame> frames_;
  std::map<std::string, Transform> named_cs_;
  Transform unit_{1.0};  // scene units -> metres (ParseOptions::metres_per_unit)
  bool in_world_ = false, world_ended_ = false, camera_seen_ = false, motion_warned_ = false;
  std::string current_object_;  // "" outside ObjectBegin/End
};

const std::unordered_map<std::string, Parser::Handler>& Parser::handlers() {
  static const std::unordered_map<std::string, Handler> m = {
      {"Accelerator", &Parser::d_accelerator},
      {"ActiveTransform", &Parser::d_active},
      {"AreaLightSource", &Parser::d_area_light},
      {"AttributeBegin", &Parser::d_attr_begin},
      {"AttributeEnd", &Parser::d_attr_end},
      {"Camera", &Parser::d_camera},
      {"ConcatTransform", &Parser::d_concat},
      {"CoordinateSystem", &Parser::d_coordsys},
      {"CoordSysTransform", &Parser::d_coordsys_transform},
      {"Film", &Parser::d_film},
      {"Identity", &Parser::d_identity},
      {"Import", &Parser::d_import},
      {"Include", &Parser::d_include},
      {"Integrator", &Parser::d_integrator},
      {"LightSource", &Parser::d_light},
      {"LookAt", &Parser::d_lookat},
      {"MakeNamedMaterial", &Parser::d_make_named_material},
      {"MakeNamedMedium", &Parser::d_make_named_medium},
      {"Material", &Parser::d_material},
      {"MediumInterface", &Parser::d_medium_interface},
      {"NamedMaterial", &Parser::d_named_material},
      {"ObjectBegin", &Parser::d_object_begin},
      {"ObjectEnd", &Parser::d_object_end},
      {"ObjectInstance", &Parser::d_object_instance},
      {"PixelFilter", &Parser::d_filter},
      {"Renderer", &Parser::d_renderer},
      {"ReverseOrientation", &Parser::d_reverse},
      {"Rotate", &Parser::d_rotate},
      {"Sampler", &Parser::d_sampler},
      {"Scale", &Parser::d_scale},
      {"Shape", &Parser::d_shape},
      {"SurfaceIntegrator", &Parser::d_surface},
      {"Texture", &Parser::d_texture},
      {"TransformBegin", &Parser::d_trans_begin},
      {"TransformEnd", &Parser::d_trans_end},
      {"TransformTimes", &Parser::d_transform_times},
      {"Transform", &Parser::d_transform},
      {"Translate", &Parser::d_translate},
      {"Volume", &Parser::d_volume},
      {"VolumeIntegrator", &Parser::d_volint},
      {"WorldBegin", &Parser::d_world_begin},
      {"WorldEnd", &Parser::d_world_end},
  };
  return m;
}

void Parser::run(const std::string& top_dir) {
  top_dir_ = top_dir;
  for (;;) {
    Token t = next();
    if (t.kind == K::End) {
      if (inputs_.size() > 1) {
        inputs_.pop_back();
        continue;
      }
      break;
    }
    if (t.kind != K::Word) throw SceneError(t.loc, "expected a directive, got " + describe(t));
    auto it = handlers().find(t.text);
    if (it == handlers().end()) {
      // A stray value (one number too many) reads better than "unknown directive".
      const unsigned char c0 = static_cast<unsigned char>(t.text[0]);
      if (std::isdigit(c0) || c0 == '-' || c0 == '+' || c0 == '.')
        throw SceneError(t.loc, "expected a directive, got " + describe(t));
      throw SceneError(t.loc, "unknown directive " + qstr(t.text));
    }
    if (world_ended_) throw SceneError(t.loc, t.text + " after WorldEnd");
    (this->*(it->second))(t);
  }
  const SourceLoc eof = tok().end_loc();
  require_balanced();
  if (!in_world_) throw SceneError(eof, "missing WorldBegin");
  if (!world_ended_ && s_.syntax == 2) throw SceneError(eof, "missing WorldEnd");
}

void Parser::check_plugin_name(const std::string& directive, const std::string& name,
                               const SourceLoc& loc) {
  const auto& known = known_plugins(directive);
  if (known.empty() || std::find(known.begin(), known.end(), name) != known.end()) return;
  std::string list;
  for (const auto& k : known) {
    if (!list.empty()) list += ", ";
    list += k.empty() ? std::string("\"\"") : k;
  }
  throw SceneError(loc, "unknown " + directive + " " + qstr(name) + " (known: " + list + ")");
}

Entity Parser::read_entity(const Token& dir) {
  Entity e;
  Token name = expect_string(dir);
  check_plugin(dir, dir.text, name);
  e.type = name.text;
  e.loc = dir.loc;
  e.directive = dir.text;
  e.params = read_params();
  return e;
}

ParamSet Parser::read_params() {
  ParamSet ps;
  while (peek().kind == K::String) {
    Token decl = next();
    ps.add(read_param(decl));
  }
  return ps;
}

Param Parser::read_param(const Token& decl) {
  // "type name": exactly two words.
  std::istringstream words(decl.text);
  std::string type_word, name, extra;
  words >> type_word >> name >> extra;
  if (name.empty() || !extra.empty())
    throw SceneError(decl.loc, "parameter declaration " + qstr(decl.text) +
                                   " needs a type and a name");
  auto ti = type_words().find(type_word);
  if (ti == type_words().end())
    throw SceneError(decl.loc, "unknown parameter type " + qstr(type_word) + " in " + qstr(decl.text));
  if (ti->second.v3_only) set_v3();

  Param p;
  p.type = ti->second.type;
  p.name = name;
  p.type_word = type_word;
  p.loc = decl.loc;
  const std::string what = "parameter " + qstr(type_word + " " + name);

  // The values: a bracketed list or one bare value.
  std::vector<Token> vals;
  if (peek().kind == K::LBracket) {
    Token open = next();
    for (;;) {
      Token t = next();
      if (t.kind == K::RBracket) break;
      // A directive keyword inside the list almost always means the ']' is
      // missing; saying so beats "invalid number".
      if (t.kind == K::End || (t.kind == K::Word && is_directive(t.text)))
        throw SceneError(open.loc, "unterminated [ (no matching ])");
      if (t.kind == K::LBracket) throw SceneError(t.loc, "unexpected [ inside the values of " + what);
      vals.push_back(std::move(t));
    }
  } else if (peek().kind == K::String || (peek().kind == K::Word && !is_directive(peek().text))) {
    vals.push_back(next());
  } else {
    throw SceneError(decl.loc, what + " has no value");
  }
  if (vals.empty()) throw SceneError(decl.loc, what + " has no values");

  auto numbers = [&]() {
    p.numbers.reserve(vals.size());
    for (const Token& t : vals) {
      if (t.kind != K::Word) throw SceneError(t.loc, what + ": expected a number, got " + describe(t));
      p.numbers.push_back(to_number(t));
    }
  };
  auto multiple_of = [&](size_t n) {
    if (p.numbers.size() % n != 0)
      throw SceneError(decl.loc, what + " needs a multiple of " + std::to_string(n) +
                                     " values, got " + std::to_string(p.numbers.size()));
  };

  switch (p.type) {
    case ParamType::Float: numbers(); break;
    case ParamType::Integer:
      numbers();
      for (size_t i = 0; i < vals.size(); ++i) {
        double v = p.numbers[i];
        if (v != std::floor(v))
          throw SceneError(vals[i].loc, what + " has non-integer value " + vals[i].text);
        if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
          throw SceneError(vals[i].loc, what + " value " + vals[i].text + " is out of integer range");
      }
      break;
    case ParamType::Bool:
      for (const Token& t : vals) {
        // "true"/"false" quoted (v2/v3) or bare (v4).
        if ((t.kind == K::String || t.kind == K::Word) && (t.text == "true" || t.text == "false"))
          p.bools.push_back(t.text == "true");
        else
          throw SceneError(t.loc, what + ": expected true or false, got " + describe(t));
      }
      break;
    case ParamType::String:
    case ParamType::Texture:
      for (const Token& t : vals) {
        if (t.kind != K::String)
          throw SceneError(t.loc, what + ": expected a quoted string, got " + describe(t));
        p.strings.push_back(t.text);
      }
      break;
    case ParamType::Point2:
    case ParamType::Vector2: numbers(); multiple_of(2); break;
    case ParamType::Point3:
    case ParamType::Vector3:
    case ParamType::Normal3: numbers(); multiple_of(3); break;
    case ParamType::RGB:
    case ParamType::XYZ:
      numbers();
      multiple_of(3);
      for (size_t i = 0; i < p.numbers.size(); i += 3) {
        SpectrumDesc sd;
        sd.kind = p.type == ParamType::RGB ? SpectrumDesc::Kind::RGB : SpectrumDesc::Kind::XYZ;
        sd.rgb = glm::dvec3(p.numbers[i], p.numbers[i + 1], p.numbers[i + 2]);
        sd.loc = p.loc;
        p.spectra.push_back(sd);
      }
      break;
    case ParamType::Blackbody:
      numbers();
      if (p.numbers.size() == 1) {
        // pbrt-v3 style: one temperature, spectrum normalised to peak 1.
        SpectrumDesc sd;
        sd.kind = SpectrumDesc::Kind::Blackbody;
        sd.temperature_k = p.numbers[0];
        sd.blackbody_normalized = true;
        sd.loc = p.loc;
        p.spectra.push_back(sd);
      } else if (p.numbers.size() % 2 == 0) {
        for (size_t i = 0; i < p.numbers.size(); i += 2) {  // pbrt-v2: [T scale] pairs
          SpectrumDesc sd;
          sd.kind = SpectrumDesc::Kind::Blackbody;
          sd.temperature_k = p.numbers[i];
          sd.blackbody_scale = p.numbers[i + 1];
          sd.loc = p.loc;
          p.spectra.push_back(sd);
        }
      } else {
        throw SceneError(decl.loc, what + " needs one temperature or [temperature scale] pairs, got " +
                                       std::to_string(p.numbers.size()) + " values");
      }
      break;
    case ParamType::Spectrum:
      if (vals[0].kind == K::String) {
        fill_spectrum_strings(p, vals);
      } else {
        numbers();
        if (p.numbers.size() % 2 != 0)
          throw SceneError(decl.loc, what + " needs wavelength-value pairs, got " +
                                         std::to_string(p.numbers.size()) + " values");
        SpectrumDesc sd;
        sd.kind = SpectrumDesc::Kind::Sampled;
        sd.loc = p.loc;
        std::vector<std::pair<double, double>> pairs;
        for (size_t i = 0; i < p.numbers.size(); i += 2) pairs.emplace_back(p.numbers[i], p.numbers[i + 1]);
        std::stable_sort(pairs.begin(), pairs.end(),
                         [](const auto& a, const auto& b) { return a.first < b.first; });
        for (const auto& [l, v] : pairs) {
          sd.lambda_nm.push_back(l);
          sd.value.push_back(v);
        }
        p.spectra.push_back(std::move(sd));
      }
      break;
  }
  return p;
}

// A spectrum given as a string: a named spectrum, or an .spd file of
// wavelength-value pairs resolved against the folder of the file naming it.
void Parser::fill_spectrum_strings(Param& p, const std::vector<Token>& vals) {
  const std::string what = "parameter " + qstr(p.type_word + " " + p.name);
  if (vals.size() != 1)
    throw SceneError(p.loc, what + " needs one spectrum name or file, got " +
                                std::to_string(vals.size()) + " values");
  const Token& t = vals[0];
  p.strings.push_back(t.text);
  SpectrumDesc sd;
  sd.loc = p.loc;
  if (named_spectra().count(t.text)) {
    sd.kind = SpectrumDesc::Kind::Named;
    sd.name = t.text;
    p.spectra.push_back(std::move(sd));
    return;
  }
  fs::path file(t.text);
  if (file.is_relative()) file = fs::path(inputs_.back().dir) / file;
  const std::string path = file.lexically_normal().string();
  std::string text;
  std::string err = read_file(path, text);
  if (!err.empty()) {
    // A bare word without a path or extension was meant as a named spectrum.
    if (t.text.find_first_of("./\\") == std::string::npos)
      throw SceneError(t.loc, what + ": unknown named spectrum " + qstr(t.text));
    throw SceneError(t.loc, what + ": cannot read spectrum file " + qstr(t.text) + " (" + err + ")");
  }
  Tokenizer spd(std::move(text), std::make_shared<const std::string>(path));
  std::vector<double> nums;
  for (Token n = spd.next(); n.kind != K::End; n = spd.next()) nums.push_back(to_number(n));
  if (nums.empty() || nums.size() % 2 != 0)
    throw SceneError(t.loc, what + ": spectrum file " + qstr(t.text) +
                                " needs wavelength-value pairs, got " + std::to_string(nums.size()) +
                                " values");
  std::vector<std::pair<double, double>> pairs;
  for (size_t i = 0; i < nums.size(); i += 2) pairs.emplace_back(nums[i], nums[i + 1]);
  std::stable_sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  sd.kind = SpectrumDesc::Kind::Sampled;
  for (const auto& [l, v] : pairs) {
    sd.lambda_nm.push_back(l);
    sd.value.push_back(v);
  }
  p.spectra.push_back(std::move(sd));
}

Transform Parser::read_matrix(const Token& dir) {
  // pbrt writes the 16 numbers column by column (translation in 12..14), which
  // is glm's memory order; brackets are optional.
  std::vector<double> m;
  if (peek().kind == K::LBracket) {
    Token open = next();
    for (;;) {
      Token t = next();
      if (t.kind == K::RBracket) break;
      if (t.kind == K::End || (t.kind == K::Word && is_directive(t.text)))
        throw SceneError(open.loc, "unterminated [ (no matching ])");
      if (t.kind != K::Word) throw SceneError(t.loc, "expected a number in " + dir.text + ", got " + describe(t));
      m.push_back(to_number(t));
      if (m.size() > 16) throw SceneError(t.loc, dir.text + " needs 16 numbers, got more");
    }
  } else {
    while (m.size() < 16 && peek().kind == K::Word && !is_directive(peek().text)) m.push_back(to_number(next()));
  }
  if (m.size() != 16)
    throw SceneError(dir.loc, dir.text + " needs 16 numbers, got " + std::to_string(m.size()));
  // Elements 3, 7, 11, 15 are the bottom row. pbrt accepts a projective
  // matrix but its points and normals then go wrong in ways no renderer
  // agrees on; toftracer transforms affinely, so it refuses one.
  if (m[3] != 0.0 || m[7] != 0.0 || m[11] != 0.0 || m[15] != 1.0)
    throw SceneError(dir.loc, dir.text + " is projective: its bottom row (numbers 4, 8, 12, 16) is [" +
                                  fmt_num(m[3]) + " " + fmt_num(m[7]) + " " + fmt_num(m[11]) + " " + fmt_num(m[15]) +
                                  "], and only affine transforms (0 0 0 1) are supported");
  return glm::make_mat4(m.data());
}

void Parser::pop_frame(Frame::Kind k, const Token& end) {
  if (frames_.empty())
    throw SceneError(end.loc, std::string(end_name(k)) + " without matching " + begin_name(k));
  const Frame& f = frames_.back();
  if (f.kind != k) {
    // The innermost open block is the one left unclosed.
    throw SceneError(f.loc, std::string(begin_name(f.kind)) + " without matching " + end_name(f.kind));
  }
  if (k == Frame::Kind::Transform) {
    // TransformEnd restores only the transform.
    gs_.ctm = f.saved.ctm;
  } else {
    gs_ = f.saved;
  }
  frames_.pop_back();
}

void Parser::d_camera(const Token& d) {
  require_options(d);
  Entity e = read_entity(d);
  if (std::abs(glm::determinant(gs_.ctm)) < 1e-300)
    throw SceneError(d.loc, "the camera transform is singular");
  CameraEntity& c = s_.camera;
  static_cast<Entity&>(c) = std::move(e);
  named_cs_["camera"] = glm::inverse(gs_.ctm);  // in scene units, as the CTM is
  c.world_to_camera = gs_.ctm * glm::inverse(unit_);
  c.camera_to_world = unit_ * glm::inverse(gs_.ctm);
  c.medium = medium_index(gs_.medium_outside, gs_.medium_outside_loc);
  camera_seen_ = true;
}

void Parser::d_active(const Token& d) {
  Token t = next();
  if (t.kind == K::Word && t.text == "All") {
    gs_.active_start = gs_.active_end = true;
  } else if (t.kind == K::Word && t.text == "StartTime") {
    gs_.active_start = true;
    gs_.active_end = false;
  } else if (t.kind == K::Word && t.text == "EndTime") {
    gs_.active_start = false;
    gs_.active_end = true;
    if (!motion_warned_)
      warn(d.loc, "motion blur is not simulated: transforms under \"ActiveTransform EndTime\" are ignored (the shutter-open transform is used)");
    motion_warned_ = true;
  } else {
    throw SceneError(t.loc, d.text + " needs All, StartTime or EndTime, got " + describe(t));
  }
}

void Parser::d_area_light(const Token& d) {
  require_world(d);
  AreaLightEntity a;
  static_cast<Entity&>(a) = read_entity(d);
  s_.area_lights.push_back(std::move(a));
  gs_.area_light = static_cast<int>(s_.area_lights.size()) - 1;
}

void Parser::d_translate(const Token& d) {
  glm::dvec3 v;
  for (int i = 0; i < 3; ++i) v[i] = expect_number(d);
  apply(glm::translate(Transform(1.0), v), d);
}

void Parser::d_scale(const Token& d) {
  glm::dvec3 v;
  for (int i = 0; i < 3; ++i) v[i] = expect_number(d);
  apply(glm::scale(Transform(1.0), v), d);
}

void Parser::d_rotate(const Token& d) {
  double angle = expect_number(d);
  glm::dvec3 axis;
  for (int i = 0; i < 3; ++i) axis[i] = expect_number(d);
  double len = glm::length(axis);
  if (!(len > 0.0) || !std::isfinite(len)) throw SceneError(d.loc, "Rotate axis must not be zero");
  apply(glm::rotate(Transform(1.0), glm::radians(angle), axis / len), d);
}

void Parser::d_lookat(const Token& d) {
  double v[9];
  for (double& x : v) x = expect_number(d);
  glm::dvec3 eye(v[0], v[1], v[2]), look(v[3], v[4], v[5]), up(v[6], v[7], v[8]);
  // pbrt's LookAt (left-handed, camera looks down +z): build camera-to-world
  // from an orthonormal frame and post-multiply its inverse.
  glm::dvec3 dir = look - eye;
  double dl = glm::length(dir);
  if (!(dl > 0.0) || !std::isfinite(dl)) throw SceneError(d.loc, "LookAt eye and look-at points coincide");
  dir /= dl;
  double ul = glm::length(up);
  if (!(ul > 0.0) || !std::isfinite(ul)) throw SceneError(d.loc, "LookAt up vector is zero");
  glm::dvec3 right = glm::cross(up / ul, dir);
  double rl = glm::length(right);
  if (!(rl > 1e-12)) throw SceneError(d.loc, "LookAt up vector is parallel to the viewing direction");
  right /= rl;
  glm::dvec3 new_up = glm::cross(dir, right);
  Transform cam_to_world(1.0);
  cam_to_world[0] = glm::dvec4(right, 0.0);
  cam_to_world[1] = glm::dvec4(new_up, 0.0);
  cam_to_world[2] = glm::dvec4(dir, 0.0);
  cam_to_world[3] = glm::dvec4(eye, 1.0);
  apply(glm::inverse(cam_to_world), d);
}

void Parser::d_coordsys_transform(const Token& d) {
  Token name = expect_string(d);
  auto it = named_cs_.find(name.text);
  if (it == named_cs_.end())
    throw SceneError(name.loc, "unknown coordinate system " + qstr(name.text));
  set_ctm(it->second, d);
}

void Parser::d_include(const Token& d) {
  Token name = expect_string(d);
  if (static_cast<int>(inputs_.size()) > kMaxIncludeDepth)
    throw SceneError(name.loc, d.text + " nested deeper than " + std::to_string(kMaxIncludeDepth) + " files");
  if (name.text.empty()) throw SceneError(name.loc, d.text + " file name is empty");
  // The including file's folder first, then the top-level scene's folder.
  std::vector<fs::path> candidates;
  fs::path rel(name.text);
  if (rel.is_absolute()) {
    candidates.push_back(rel);
  } else {
    candidates.push_back(fs::path(inputs_.back().dir) / rel);
    candidates.push_back(fs::path(top_dir_) / rel);
  }
  std::string chosen, other;
  for (const auto& c : candidates) {
    std::error_code ec;
    std::string cs = c.lexically_normal().string();
    if (fs::is_regular_file(cs, ec)) {
      chosen = cs;
      break;
    }
    if (other.empty() && fs::exists(cs, ec)) other = cs;
  }
  if (chosen.empty() && !other.empty()) {
    std::error_code ec;
    throw SceneError(name.loc, d.text + " file " + qstr(name.text) + " is " +
                                   (fs::is_directory(other, ec) ? "a folder" : "not a regular file (a FIFO or device?)"));
  }
  if (chosen.empty()) throw SceneError(name.loc, d.text + " file " + qstr(name.text) + " not found");
  std::error_code ec;
  std::string canon = fs::canonical(chosen, ec).string();
  if (ec) canon = chosen;
  for (size_t i = 0; i < inputs_.size(); ++i) {
    if (inputs_[i].canonical == canon) {
      std::string chain;
      for (size_t j = i; j < inputs_.size(); ++j) chain += fs::path(inputs_[j].path).filename().string() + " -> ";
      chain += fs::path(chosen).filename().string();
      throw SceneError(name.loc, d.text + " cycle: " + chain);
    }
  }
  if (++s_.file_count > kMaxFiles)
    throw SceneError(name.loc, "more than " + std::to_string(kMaxFiles) + " files included");
  std::string text;
  std::string err = read_file(chosen, text);
  if (!err.empty())
    throw SceneError(name.loc, "cannot read " + d.text + " file " + qstr(name.text) + " (" + err + ")");
  push(std::move(text), chosen, fs::path(chosen).parent_path().string(), canon);
}

void Parser::d_light(const Token& d) {
  require_world(d);
  LightEntity l;
  static_cast<Entity&>(l) = read_entity(d);
  l.light_to_world = unit_ * gs_.ctm;
  l.medium = medium_index(gs_.medium_outside, gs_.medium_outside_loc);  // pbrt-v3: the light emits into it
  s_.lights.push_back(std::move(l));
}

void Parser::d_material(const Token& d) {
  require_world(d);
  MaterialEntity m;
  static_cast<Entity&>(m) = read_entity(d);
  s_.materials.push_back(std::move(m));
  gs_.material = gs_.plain_material = static_cast<int>(s_.materials.size()) - 1;
}

void Parser::d_make_named_material(const Token& d) {
  require_world(d);
  Token name = expect_string(d);
  MaterialEntity m;
  m.name = name.text;
  m.loc = d.loc;
  m.directive = d.text;
  m.params = read_params();
  // pbrt-v2 takes unset parameters from the current Material; pbrt-v3 does not.
  if (s_.syntax == 2 && gs_.plain_material >= 0) m.params.inherit(s_.materials[gs_.plain_material].params);
  const Param* type = m.params.find("type");
  if (!type)
    throw SceneError(d.loc, d.text + " " + qstr(name.text) + " needs a \"string type\" parameter");
  m.type = m.params.get_string("type", "");
  check_plugin_name("Material", m.type, type->loc);
  auto it = s_.named_materials.find(m.name);
  if (it != s_.named_materials.end()) warn(d.loc, "named material " + qstr(m.name) + " redefined");
  s_.materials.push_back(std::move(m));
  s_.named_materials[name.text] = static_cast<int>(s_.materials.size()) - 1;
}

void Parser::d_named_material(const Token& d) {
  require_world(d);
  Token name = expect_string(d);
  auto it = s_.named_materials.find(name.text);
  if (it == s_.named_materials.end())
    throw SceneError(name.loc, "unknown named material " + qstr(name.text));
  gs_.material = it->second;
}

void Parser::d_object_begin(const Token& d) {
  require_world(d);
  Token name = expect_string(d);
  if (!current_object_.empty())
    throw SceneError(d.loc, "ObjectBegin " + qstr(name.text) + " inside object " + qstr(current_object_));
  push_frame(Frame::Kind::Object, d.loc);
  current_object_ = name.text;
  if (s_.objects.count(name.text)) warn(d.loc, "object " + qstr(name.text) + " redefined");
  ObjectDefinition def;
  def.name = name.text;
  def.loc = d.loc;
  s_.objects[name.text] = std::move(def);
}

void Parser::d_object_end(const Token& d) {
  require_world(d);
  if (current_object_.empty()) throw SceneError(d.loc, "ObjectEnd without matching ObjectBegin");
  pop_frame(Frame::Kind::Object, d);
  current_object_.clear();
}

void Parser::d_object_instance(const Token& d) {
  require_world(d);
  Token name = expect_string(d);
  if (!current_object_.empty())
    throw SceneError(d.loc, "ObjectInstance inside object " + qstr(current_object_) + " is not supported");
  if (!s_.objects.count(name.text)) throw SceneError(name.loc, "unknown object " + qstr(name.text));
  InstanceEntity inst;
  inst.object = name.text;
  inst.instance_to_world = unit_ * gs_.ctm;
  inst.loc = d.loc;
  s_.instances.push_back(std::move(inst));
}

void Parser::d_shape(const Token& d) {
  require_world(d);
  ShapeEntity sh;
  static_cast<Entity&>(sh) = read_entity(d);
  // Inside ObjectBegin the transform is relative to the instance's, which
  // carries the unit.
  sh.object_to_world = current_object_.empty() ? unit_ * gs_.ctm : gs_.ctm;
  sh.reverse_orientation = gs_.reverse_orientation;
  sh.material = gs_.material;
  sh.area_light = gs_.area_light;
  sh.medium_inside = medium_index(gs_.medium_inside, gs_.medium_inside_loc);
  sh.medium_outside = medium_index(gs_.medium_outside, gs_.medium_outside_loc);
  if (!current_object_.empty())
    s_.objects[current_object_].shapes.push_back(std::move(sh));
  else
    s_.shapes.push_back(std::move(sh));
}

void Parser::d_texture(const Token& d) {
  require_world(d);
  Token name = expect_string(d);
  Token vt = expect_string(d);
  TextureEntity t;
  t.name = name.text;
  if (vt.text == "float") {
    t.value_type = "float";
  } else if (vt.text == "spectrum" || vt.text == "color" || vt.text == "rgb") {
    t.value_type = "spectrum";
  } else {
    throw SceneError(vt.loc, "unknown texture type " + qstr(vt.text) + " (known: float, spectrum, color, rgb)");
  }
  Token cls = expect_string(d);
  check_plugin(d, d.text, cls);
  t.type = cls.text;
  t.loc = d.loc;
  t.directive = d.text;
  t.params = read_params();
  t.texture_to_world = unit_ * gs_.ctm;
  s_.textures.push_back(std::move(t));
}

void Parser::d_make_named_medium(const Token& d) {
  set_v3();
  Token name = expect_string(d);
  MediumEntity e;
  e.name = name.text;
  e.medium_to_world = unit_ * gs_.ctm;
  e.loc = d.loc;
  e.directive = d.text;
  e.params = read_params();
  const Param* type = e.params.find("type");
  if (!type) throw SceneError(d.loc, d.text + " " + qstr(name.text) + " needs a \"string type\" parameter");
  e.type = e.params.get_string("type", "");
  check_plugin_name(d.text, e.type, type->loc);
  if (s_.named_media.count(e.name)) warn(d.loc, "named medium " + qstr(e.name) + " redefined");
  s_.media.push_back(std::move(e));
  s_.named_media[name.text] = static_cast<int>(s_.media.size()) - 1;
}

// pbrt-v3: MediumInterface "inside" ["outside"] (one name: both sides).
// The names are looked up where they are used (Shape, Camera), as pbrt-v3
// does, so a medium defined later is an error there.
void Parser::d_medium_interface(const Token& d) {
  set_v3();
  Token in = expect_string(d);
  Token out = in;
  if (peek().kind == K::String) out = next();
  gs_.medium_inside = in.text;
  gs_.medium_inside_loc = in.loc;
  gs_.medium_outside = out.text;
  gs_.medium_outside_loc = out.loc;
}

void Parser::d_world_begin(const Token& d) {
  if (in_world_) throw SceneError(d.loc, "WorldBegin inside the world block");
  require_balanced();
  in_world_ = true;
  gs_.ctm = Transform(1.0);
  named_cs_["world"] = Transform(1.0);
}

void Parser::d_world_end(const Token& d) {
  if (!in_world_) throw SceneError(d.loc, "WorldEnd without WorldBegin");
  require_balanced();
  world_ended_ = true;
}

void finish(SceneDescription& s) {
  if (s.camera.type.empty()) {
    s.camera.type = "perspective";
    s.camera.directive = "Camera";
    Param fov;
    fov.type = ParamType::Float;
    fov.name = "fov";
    fov.type_word = "float";
    fov.numbers = {90.0};
    fov.looked_up = true;  // a default, not something the user wrote
    s.camera.params.add(fov);
  }
}

}  // namespace

SceneDescription parse_scene_file(const std::string& path, const ParseOptions& opts) {
  SceneDescription s;
  s.top_file = path;
  std::string text;
  std::string err = read_file(path, text);
  if (!err.empty()) {
    SourceLoc loc;
    loc.file = std::make_shared<const std::string>(path);
    throw SceneError(loc, "cannot read scene file " + qstr(path) + " (" + err + ")");
  }
  s.file_count = 1;
  Parser p(s, opts);
  std::error_code ec;
  std::string canon = fs::canonical(path, ec).string();
  if (ec) canon = path;
  const std::string dir = fs::path(path).parent_path().string();
  p.push(std::move(text), path, dir, canon);
  p.run(dir);
  finish(s);
  return s;
}

SceneDescription parse_scene_string(std::string_view text, const std::string& name,
                                    const ParseOptions& opts) {
  SceneDescription s;
  Parser p(s, opts);
  // A string has no folder: its Includes resolve against the current directory.
  p.push(std::string(text), name, "", "");
  p.run("");
  finish(s);
  return s;
}

double parse_scene_unit(const std::string& u) {
  if (u == "m") return 1.0;
  if (u == "cm") return 0.01;
  if (u == "mm") return 0.001;
  if (u == "km") return 1000.0;
  double v = 0.0;
  const char* end = u.data() + u.size();
  auto [ptr, ec] = std::from_chars(u.data(), end, v);
  if (u.empty() || ec != std::errc() || ptr != end || !(v > 0.0) || !std::isfinite(v))
    throw std::invalid_argument("--scene-unit \"" + u + "\": expected m, cm, mm, km or a positive number of metres per unit");
  return v;
}

std::vector<std::string> report_unused(const SceneDescription& scene, bool strict) {
  std::vector<std::string> out;
  auto check = [&](const Entity& e, const std::string& label) {
    for (const Param* p : e.params.unused()) {
      std::string msg = "unused parameter " +
                        qstr((p->type_word.empty() ? std::string(param_type_name(p->type)) : p->type_word) +
                               " " + p->name) +
                        " of " + (e.directive.empty() ? std::string("directive") : e.directive) + " " +
                        qstr(label);
      if (strict) throw SceneError(p->loc, msg);
      out.push_back(p->loc.str() + ": warning: " + msg);
    }
  };
  auto plain = [&](const Entity& e) {
    if (!e.type.empty() || !e.params.empty()) check(e, e.type);
  };
  plain(scene.camera);
  plain(scene.film);
  plain(scene.sampler);
  plain(scene.filter);
  plain(scene.renderer);
  plain(scene.surface_integrator);
  plain(scene.volume_integrator);
  plain(scene.integrator);
  plain(scene.accelerator);
  for (const auto& m : scene.materials) check(m, m.name.empty() ? m.type : m.name);
  for (const auto& t : scene.textures) check(t, t.name);
  for (const auto& l : scene.lights) plain(l);
  for (const auto& a : scene.area_lights) plain(a);
  for (const auto& sh : scene.shapes) plain(sh);
  for (const auto& [name, obj] : scene.objects)
    for (const auto& sh : obj.shapes) plain(sh);
  for (const auto& v : scene.volumes) plain(v);
  for (const auto& m : scene.media) plain(m);
  return out;
}

}  // namespace tof
