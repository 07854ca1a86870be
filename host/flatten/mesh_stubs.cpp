// Placeholders until the PLY loader, Loop subdivision and NURBS land.
#include "flatten/mesh.h"

namespace tof {
MeshData load_plymesh(const ShapeEntity& s, std::vector<std::string>&) {
  throw SceneError(s.loc, "shape \"plymesh\" is not supported yet");
}
MeshData loop_subdivide(const ShapeEntity& s, std::vector<std::string>&) {
  throw SceneError(s.loc, "shape \"loopsubdiv\" is not supported yet");
}
MeshData tessellate_nurbs(const ShapeEntity& s, std::vector<std::string>&) {
  throw SceneError(s.loc, "shape \"nurbs\" is not supported yet");
}
}  // namespace tof
