// Texture trees for the kernels (flatten_textures.cpp): flatten_materials
// folds textures whose value is the same everywhere and compiles the others
// into FlatScene::tex_nodes (kernels/shared/texture_types.h).
#pragma once

#include "flatten/flat_scene.h"

#include <map>
#include <string>

namespace tof::flatten_detail {

class TextureCompiler {
 public:
  explicit TextureCompiler(Context& c) : c_(c) {}

  // The texture `name` of `value_type` ("float" or "spectrum"): the last
  // definition, or the last before texture index `before` (>= 0) for a
  // texture's own operands. Throws SceneError at loc when there is none.
  const TextureEntity& lookup(const std::string& name, const std::string& value_type,
                              const SourceLoc& loc, int before = -1) const;
  // constant, and scale / mix whose operands are all constant.
  bool is_constant(const TextureEntity& t) const;
  // Root node of t's tree (one tree per texture and material use).
  tof_int compile(const TextureEntity& t);
  // t's tree times the constant k, a tree of its own (bump displacements are
  // lengths in scene units: k = metres per unit converts them to metres).
  tof_int compile_scaled(const TextureEntity& t, double k);
  // A material parameter that is a texture or a value (def when absent).
  tof_int compile_param(const ParamSet& ps, const char* name, const std::string& value_type,
                        double def);

 private:
  tof_int tree(const TextureEntity& t, int depth);
  tof_int operand(const TextureEntity& t, const char* name, const std::string& value_type,
                  double def, int depth);
  tof_int constant_node(const std::vector<double>& bands);
  int octaves(const TextureEntity& t);  // fbm, wrinkled, marble: 0..64, a warning past 64
  tof_int push(TexNode n, std::size_t first);
  void map2d(const TextureEntity& t, TexNode& n);
  void map3d(const TextureEntity& t, TexNode& n);
  void imagemap(const TextureEntity& t, TexNode& n);
  tof_uint basis();
  int index_of(const TextureEntity& t) const;

  Context& c_;
  std::map<int, tof_int> roots_;          // texture index -> compiled root
  struct Image {
    tof_uint offset, width, height;
  };
  std::map<std::string, Image> images_;  // file + conversion -> texels in tex_data
  tof_uint basis_ = TOF_NO_SPECTRUM;
};

}  // namespace tof::flatten_detail
