// Textures: pbrt-v2's texture classes compiled into TexNode trees that
// kernels/common/texture.cl evaluates at each hit. Operands (tex1, tex2,
// amount, v00.., inside, outside) may be values or other textures; values
// become constant nodes with host-exact band spectra.
//
// | class        | parameters (pbrt-v2 defaults)                                                  |
// | constant     | value 1                                                                        |
// | scale        | tex1 1, tex2 1                                                                 |
// | mix          | tex1 0, tex2 1, amount 0.5 (float)                                             |
// | bilerp       | v00 0, v01 1, v10 0, v11 1; 2D mapping                                         |
// | checkerboard | dimension 2 (2D mapping) or 3 (3D), tex1 1, tex2 0, aamode (accepted; no AA)   |
// | imagemap     | filename, wrap repeat/black/clamp, scale 1, gamma (v2 float 1: pow(scale v,     |
// |              | gamma); v3 bool, default true for .png/.tga: scale * sRGB decode), invert       |
// |              | false, maxanisotropy, trilinear, filter (accepted: bilinear lookups)            |
// | uv           | spectrum only: RGB (frac s, frac t, 0); 2D mapping                             |
// | dots         | inside 1, outside 0; 2D mapping                                                |
// | fbm wrinkled | octaves 8, roughness 0.5; 3D                                                   |
// | windy        | 3D                                                                             |
// | marble       | spectrum only: octaves 8, roughness 0.5, scale 1, variation 0.2; 3D            |
// | 2D mappings  | mapping uv (uscale 1 vscale 1 udelta 0 vdelta 0), spherical, cylindrical,      |
// |              | planar (v1 1,0,0 v2 0,1,0 udelta 0 vdelta 0)                                   |
// 3D textures map the world point by the CTM at the Texture directive, as
// pbrt-v2/v3 do (IdentityMapping3D is given tex2world); spherical and
// cylindrical use its inverse. Image rows: v2 puts t = 0 at the first row
// of the file, v3 (syntax 3) at the last.
#include "flatten/textures.h"
#include "flatten/spectrum.h"
#include "image/image_io.h"

#include <fmt/format.h>
#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace tof::flatten_detail {
namespace {

constexpr int kMaxTreeNodes = 64;
constexpr int kMaxDepth = 32;

void rowmajor34(const glm::dmat4& m, float* out) {
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 4; ++k) out[r * 4 + k] = static_cast<float>(m[k][r]);
}

bool ends_with_ci(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  for (size_t i = 0; i < suffix.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - suffix.size() + i])) != suffix[i]) return false;
  return true;
}

}  // namespace

int TextureCompiler::index_of(const TextureEntity& t) const {
  return static_cast<int>(&t - c_.scene.textures.data());
}

const TextureEntity& TextureCompiler::lookup(const std::string& name, const std::string& value_type,
                                             const SourceLoc& loc, int before) const {
  const auto& all = c_.scene.textures;
  int end = before >= 0 ? before : static_cast<int>(all.size());
  for (int i = end - 1; i >= 0; --i)  // the last definition wins, as in pbrt
    if (all[i].name == name && all[i].value_type == value_type) return all[i];
  throw SceneError(loc, fmt::format("{} texture \"{}\" is not defined", value_type, name));
}

bool TextureCompiler::is_constant(const TextureEntity& t) const {
  if (t.type == "constant") return true;
  if (t.type != "scale" && t.type != "mix") return false;
  int self = index_of(t);
  for (const char* op : {"tex1", "tex2", "amount"}) {
    const Param* p = t.params.find(op);
    if (!p || p->type != ParamType::Texture) continue;
    std::string vt = std::string(op) == "amount" ? "float" : t.value_type;
    if (!is_constant(lookup(t.params.get_texture(op), vt, p->loc, self))) return false;
  }
  return true;
}

tof_int TextureCompiler::compile(const TextureEntity& t) {
  int idx = index_of(t);
  auto it = roots_.find(idx);
  if (it != roots_.end()) return it->second;  // a whole tree can serve as a root again
  tof_int root = tree(t, 0);
  roots_[idx] = root;
  return root;
}

tof_int TextureCompiler::compile_scaled(const TextureEntity& t, double k) {
  if (k == 1.0) return compile(t);
  const std::size_t first = c_.out.tex_nodes.size();
  TexNode n{};
  for (auto& ch : n.child) ch = -1;
  n.type = TEX_SCALE;
  if (t.value_type == "float") n.flags |= TEXF_FLOAT;
  n.child[0] = tree(t, 0);
  n.child[1] = constant_node(std::vector<double>(static_cast<size_t>(c_.opts.nbands), k));
  return push(n, first);
}

tof_int TextureCompiler::compile_param(const ParamSet& ps, const char* name, const std::string& vt,
                                       double def) {
  const Param* p = ps.find(name);
  if (p && p->type == ParamType::Texture) return compile(lookup(ps.get_texture(name), vt, p->loc));
  int nb = c_.opts.nbands;
  std::vector<double> bands(static_cast<size_t>(nb), def);
  if (p && (vt == "float" || p->type == ParamType::Float)) bands.assign(static_cast<size_t>(nb), ps.get_float(name, def));
  else if (p) bands = c_.bands(*ps.get_spectrum(name), SpectrumUse::Reflectance);
  return constant_node(bands);
}

// pbrt sums every octave it is given. Past ~25 octaves an octave's lambda * P
// has no fraction left in float and adds exactly 0 (tex_noise), so more
// octaves saturate; 64 is kept as a cap, said out loud.
int TextureCompiler::octaves(const TextureEntity& t) {
  const ParamSet& ps = t.params;
  const int n = ps.get_int("octaves", 8);
  if (n < 0) throw SceneError(ps.loc_of("octaves", t.loc), fmt::format("\"octaves\" must be >= 0 (got {})", n));
  if (n > 64)
    c_.out.warnings.push_back(fmt::format("{}: warning: \"octaves\" {} is clamped to 64 (octaves past about 25 add nothing in float)",
                                          ps.loc_of("octaves", t.loc).str(), n));
  return std::min(n, 64);
}

tof_int TextureCompiler::constant_node(const std::vector<double>& bands) {
  TexNode n{};
  n.type = TEX_CONST;
  for (auto& ch : n.child) ch = -1;
  n.data = c_.add_spectrum(bands);
  return push(n, c_.out.tex_nodes.size());
}

tof_int TextureCompiler::push(TexNode n, std::size_t first) {
  n.first = static_cast<tof_uint>(first);
  c_.out.tex_nodes.push_back(n);
  std::size_t self = c_.out.tex_nodes.size() - 1;
  int need = static_cast<int>(self - first);
  c_.out.features.tex_stack = std::max(c_.out.features.tex_stack, std::max(1, need));
  return static_cast<tof_int>(self);
}

tof_int TextureCompiler::operand(const TextureEntity& t, const char* name, const std::string& vt,
                                 double def, int depth) {
  const Param* p = t.params.find(name);
  if (p && p->type == ParamType::Texture)
    return tree(lookup(t.params.get_texture(name), vt, p->loc, index_of(t)), depth + 1);
  int nb = c_.opts.nbands;
  std::vector<double> bands(static_cast<size_t>(nb), def);
  if (p && (vt == "float" || p->type == ParamType::Float)) {
    bands.assign(static_cast<size_t>(nb), t.params.get_float(name, def));
  } else if (p) {
    bands = c_.bands(*t.params.get_spectrum(name), SpectrumUse::Reflectance);
  }
  return constant_node(bands);
}

void TextureCompiler::map2d(const TextureEntity& t, TexNode& n) {
  const ParamSet& ps = t.params;
  std::string m = ps.get_string("mapping", "uv");
  glm::dmat4 shift = glm::translate(glm::dmat4(1.0), c_.origin_shift);  // recentred -> scene world
  if (m == "uv") {
    n.mapping = TMAP_UV;
    n.map[0] = float(ps.get_float("uscale", 1.0));
    n.map[1] = float(ps.get_float("vscale", 1.0));
    n.map[2] = float(ps.get_float("udelta", 0.0));
    n.map[3] = float(ps.get_float("vdelta", 0.0));
  } else if (m == "spherical" || m == "cylindrical") {
    n.mapping = m == "spherical" ? TMAP_SPHERICAL : TMAP_CYLINDRICAL;
    rowmajor34(glm::inverse(t.texture_to_world) * shift, n.xform);
  } else if (m == "planar") {
    n.mapping = TMAP_PLANAR;
    auto v1s = ps.get_vector3s("v1"), v2s = ps.get_vector3s("v2");
    glm::dvec3 v1 = v1s.empty() ? glm::dvec3(1, 0, 0) : v1s[0], v2 = v2s.empty() ? glm::dvec3(0, 1, 0) : v2s[0];
    // v1, v2 are per scene unit; the world point is in metres (--scene-unit).
    v1 /= c_.scene.metres_per_unit;
    v2 /= c_.scene.metres_per_unit;
    // pbrt's planar mapping reads the world point: fold the recentring into the offsets.
    double du = ps.get_float("udelta", 0.0) + glm::dot(c_.origin_shift, v1);
    double dv = ps.get_float("vdelta", 0.0) + glm::dot(c_.origin_shift, v2);
    n.map[0] = float(v1.x), n.map[1] = float(v1.y), n.map[2] = float(v1.z), n.map[3] = float(du);
    n.map[4] = float(v2.x), n.map[5] = float(v2.y), n.map[6] = float(v2.z), n.map[7] = float(dv);
  } else {
    throw SceneError(ps.loc_of("mapping", t.loc),
                     fmt::format("unknown texture mapping \"{}\" (known: uv, spherical, cylindrical, planar)", m));
  }
}

void TextureCompiler::map3d(const TextureEntity& t, TexNode& n) {
  n.mapping = TMAP_3D;
  rowmajor34(t.texture_to_world * glm::translate(glm::dmat4(1.0), c_.origin_shift), n.xform);
}

tof_uint TextureCompiler::basis() {
  if (basis_ != TOF_NO_SPECTRUM) return basis_;
  const auto& in = c_.out.integrator;
  // The RGB upsampling block (shared/rgb_spectrum.h), once per scene; none
  // in RGB mode (texels are the bands).
  if (c_.out.features.color_rgb) return basis_ = 0;
  const std::vector<float>& blk = rgb_spectrum_block(in.lambda_min_nm, in.lambda_max_nm, c_.opts.nbands);
  basis_ = static_cast<tof_uint>(c_.out.spectra.size());
  c_.out.spectra.insert(c_.out.spectra.end(), blk.begin(), blk.end());
  return basis_;
}

void TextureCompiler::imagemap(const TextureEntity& t, TexNode& n) {
  const ParamSet& ps = t.params;
  bool is_float = t.value_type == "float";
  if (!ps.has("filename")) throw SceneError(t.loc, "texture \"imagemap\" needs \"string filename\"");
  std::string name = ps.get_string("filename", "");
  SourceLoc floc = ps.loc_of("filename", t.loc);
  std::filesystem::path path(name);
  if (path.is_relative() && t.loc.file && !t.loc.file->empty())
    path = std::filesystem::path(*t.loc.file).parent_path() / path;
  std::string wrap = ps.get_string("wrap", "repeat");
  if (wrap == "black") n.flags |= TEXF_WRAP_BLACK;
  else if (wrap == "clamp") n.flags |= TEXF_WRAP_CLAMP;
  else if (wrap != "repeat")
    throw SceneError(ps.loc_of("wrap", t.loc), fmt::format("unknown wrap mode \"{}\" (known: repeat, black, clamp)", wrap));
  double scale = ps.get_float("scale", 1.0);
  ps.get_float("maxanisotropy", 8.0);
  ps.get_bool("trilinear", false);
  ps.get_string("filter", "bilinear");
  bool invert = ps.get_bool("invert", false);
  // v2: float gamma, texel = pow(scale v, gamma). v3: bool gamma (default
  // on for 8-bit formats), texel = scale * (gamma ? sRGB decode : v).
  const Param* g = ps.find("gamma");
  bool v3_gamma = g ? g->type == ParamType::Bool : c_.scene.syntax == 3;
  double gamma = 1.0;
  bool decode = false;
  if (v3_gamma) decode = g ? ps.get_bool("gamma", false) : (ends_with_ci(name, ".png") || ends_with_ci(name, ".tga"));
  else gamma = ps.get_float("gamma", 1.0);
  bool flip = c_.scene.syntax == 3;
  std::string key = fmt::format("{}|{}|{}|{}|{}|{}|{}", path.string(), is_float, scale, gamma, decode, invert, flip);
  auto cached = images_.find(key);
  if (cached == images_.end()) {
    ImageRGB img = read_image(path.string(), floc);
    auto conv = [&](double v) {
      if (v3_gamma) v = scale * (decode ? srgb_to_linear(static_cast<float>(v)) : v);
      else v = (scale * v >= 0.0 && gamma != 1.0) ? std::pow(scale * v, gamma) : scale * v;
      return invert ? std::max(0.0, 1.0 - v) : v;
    };
    Image im{static_cast<tof_uint>(c_.out.tex_data.size()), static_cast<tof_uint>(img.width), static_cast<tof_uint>(img.height)};
    for (int y = 0; y < img.height; ++y) {
      int sy = flip ? img.height - 1 - y : y;
      for (int x = 0; x < img.width; ++x) {
        double r = img.at(x, sy, 0), gg = img.at(x, sy, 1), b = img.at(x, sy, 2);
        if (is_float) {
          c_.out.tex_data.push_back(static_cast<float>(conv(0.212671 * r + 0.715160 * gg + 0.072169 * b)));
        } else {
          for (double v : {r, gg, b}) c_.out.tex_data.push_back(static_cast<float>(conv(v)));
        }
      }
    }
    cached = images_.emplace(key, im).first;
  }
  n.data = cached->second.offset;
  n.width = cached->second.width;
  n.height = cached->second.height;
  if (!is_float) n.basis = basis();
  map2d(t, n);
}

tof_int TextureCompiler::tree(const TextureEntity& t, int depth) {
  if (depth > kMaxDepth) throw SceneError(t.loc, "textures nested too deeply");
  const std::size_t first = c_.out.tex_nodes.size();
  const std::string& vt = t.value_type;
  const bool fl = vt == "float";
  const ParamSet& ps = t.params;
  TexNode n{};
  for (auto& ch : n.child) ch = -1;
  if (fl) n.flags |= TEXF_FLOAT;
  const std::string& k = t.type;
  auto no_float = [&] {
    if (fl) throw SceneError(t.loc, fmt::format("texture \"{}\" has no float version (pbrt-v2 defines it for spectra only)", k));
  };
  if (k == "constant") {
    return operand(t, "value", vt, 1.0, depth);
  } else if (k == "scale") {
    n.type = TEX_SCALE;
    n.child[0] = operand(t, "tex1", vt, 1.0, depth);
    n.child[1] = operand(t, "tex2", vt, 1.0, depth);
  } else if (k == "mix") {
    n.type = TEX_MIX;
    n.child[0] = operand(t, "tex1", vt, 0.0, depth);
    n.child[1] = operand(t, "tex2", vt, 1.0, depth);
    n.child[2] = operand(t, "amount", "float", 0.5, depth);
  } else if (k == "bilerp") {
    n.type = TEX_BILERP;
    n.child[0] = operand(t, "v00", vt, 0.0, depth);
    n.child[1] = operand(t, "v01", vt, 1.0, depth);
    n.child[2] = operand(t, "v10", vt, 0.0, depth);
    n.child[3] = operand(t, "v11", vt, 1.0, depth);
    map2d(t, n);
  } else if (k == "checkerboard") {
    int dim = ps.get_int("dimension", 2);
    if (dim != 2 && dim != 3)
      throw SceneError(ps.loc_of("dimension", t.loc), fmt::format("checkerboard \"dimension\" must be 2 or 3, not {}", dim));
    ps.get_string("aamode", "closedform");
    n.child[0] = operand(t, "tex1", vt, 1.0, depth);
    n.child[1] = operand(t, "tex2", vt, 0.0, depth);
    n.type = dim == 2 ? TEX_CHECKER2D : TEX_CHECKER3D;
    if (dim == 2) map2d(t, n);
    else map3d(t, n);
  } else if (k == "imagemap") {
    n.type = TEX_IMAGE;
    imagemap(t, n);
  } else if (k == "uv") {
    no_float();
    n.type = TEX_UV;
    n.basis = basis();
    map2d(t, n);
  } else if (k == "dots") {
    n.type = TEX_DOTS;
    n.child[0] = operand(t, "inside", vt, 1.0, depth);
    n.child[1] = operand(t, "outside", vt, 0.0, depth);
    map2d(t, n);
  } else if (k == "fbm" || k == "wrinkled") {
    n.type = k == "fbm" ? TEX_FBM : TEX_WRINKLED;
    n.p[0] = float(ps.get_float("roughness", 0.5));
    n.p[1] = float(octaves(t));
    map3d(t, n);
  } else if (k == "windy") {
    n.type = TEX_WINDY;
    map3d(t, n);
  } else if (k == "marble") {
    no_float();
    n.type = TEX_MARBLE;
    n.p[0] = float(ps.get_float("roughness", 0.5));
    n.p[1] = float(octaves(t));
    n.p[2] = float(ps.get_float("scale", 1.0));
    n.p[3] = float(ps.get_float("variation", 0.2));
    static const double colours[9][3] = {{.58, .58, .6}, {.58, .58, .6}, {.58, .58, .6},
                                         {.5, .5, .5},   {.6, .59, .58}, {.58, .58, .6},
                                         {.58, .58, .6}, {.2, .2, .33},  {.58, .58, .6}};
    for (int i = 0; i < 9; ++i) {
      SpectrumDesc d;
      d.kind = SpectrumDesc::Kind::RGB;
      d.rgb = glm::dvec3(colours[i][0], colours[i][1], colours[i][2]);
      tof_uint off = c_.add_spectrum(c_.bands(d, SpectrumUse::Reflectance));
      if (i == 0) n.data = off;
    }
    map3d(t, n);
  } else {
    throw SceneError(t.loc, fmt::format("texture class \"{}\" is not supported (supported: constant, scale, mix, "
                                        "bilerp, checkerboard, imagemap, uv, dots, fbm, wrinkled, marble, windy)", k));
  }
  tof_int self = push(n, first);
  if (self - static_cast<tof_int>(first) > kMaxTreeNodes)
    throw SceneError(t.loc, fmt::format("texture \"{}\" expands to {} nodes; at most {} are supported", t.name,
                                        self - static_cast<tof_int>(first) + 1, kMaxTreeNodes + 1));
  return self;
}

}  // namespace tof::flatten_detail
