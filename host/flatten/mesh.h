// Shapes that become triangle meshes, in object space: trianglemesh,
// heightfield, the tessellated quadrics (cone, paraboloid, hyperboloid), and
// the file- or subdivision-based ones (plymesh, loopsubdiv, nurbs).
#pragma once

#include "scene/scene.h"

#include <glm/glm.hpp>

#include <string>
#include <vector>

namespace tof {

struct MeshData {
  std::vector<glm::dvec3> positions, normals;  // normals empty or one per vertex
  std::vector<glm::dvec2> uvs;                 // empty or one per vertex
  std::vector<int> indices;                    // three per triangle
};

// Any mesh-like shape. Throws SceneError at the shape or parameter.
MeshData build_mesh(const ShapeEntity& s, const SceneDescription& scene,
                    std::vector<std::string>& warnings);

// Validates and copies P/N/uv/st/indices (shared by trianglemesh and loopsubdiv).
MeshData mesh_from_params(const ShapeEntity& s, bool need_indices);

// mesh_ply.cpp: "plymesh" (ASCII and binary little/big endian PLY: vertex x y z,
// nx ny nz, u v / s t / texture_u texture_v; faces as vertex_indices or
// vertex_index lists of 3 or 4). `path` is resolved against the scene file's folder.
MeshData load_plymesh(const ShapeEntity& s, std::vector<std::string>& warnings);
// mesh_subdiv.cpp: "loopsubdiv" (levels, default 3) and "nurbs" (tessellated).
MeshData loop_subdivide(const ShapeEntity& s, std::vector<std::string>& warnings);
MeshData tessellate_nurbs(const ShapeEntity& s, std::vector<std::string>& warnings);

}  // namespace tof
