// Unit tests for the file- and subdivision-based meshes: "plymesh" (ASCII,
// binary little/big endian, quads, polygons, uv, normals, corrupt files),
// "loopsubdiv" (counts per level, limit positions, hull property, boundary
// rules, planarity) and "nurbs" (a bilinear patch is its plane exactly).
#include "flatten/mesh.h"
#include "scene/scene.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <unistd.h>

using namespace tof;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir() {
  static fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("tof_mesh_loaders_test_" + std::to_string(::getpid()));
    fs::create_directories(p);
    return p;
  }();
  return d;
}

void write_file(const fs::path& p, const std::string& bytes) {
  std::ofstream o(p, std::ios::binary);
  o.write(bytes.data(), std::streamsize(bytes.size()));
}

// Builds the first shape of a world block parsed as if from <temp>/scene.pbrt.
MeshData build(const std::string& shape, std::vector<std::string>* warns = nullptr) {
  std::string text = "WorldBegin\n" + shape + "\nWorldEnd\n";
  SceneDescription sd = parse_scene_string(text, (temp_dir() / "scene.pbrt").string());
  REQUIRE(sd.shapes.size() == 1);
  std::vector<std::string> w;
  MeshData m = build_mesh(sd.shapes[0], sd, w);
  if (warns) *warns = w;
  return m;
}

MeshData ply(const std::string& file, std::vector<std::string>* warns = nullptr) {
  return build("Shape \"plymesh\" \"string filename\" \"" + file + "\"", warns);
}

// A unit square in z = 1 as one quad, with normals and uv.
const double kSquare[4][3] = {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};

template <class T>
void put(std::string& out, T v, bool big) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big) std::reverse(b, b + sizeof(T));
  out.append(b, sizeof(T));
}

// Binary PLY: float x y z, double nx ny nz, float u v, a uchar ignored;
// faces as uchar-counted int lists (one quad) plus an extra int property.
std::string binary_square(bool big) {
  std::string h = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                  " 1.0\ncomment made by the test\nelement vertex 4\nproperty float x\nproperty float y\n"
                  "property float z\nproperty double nx\nproperty double ny\nproperty double nz\n"
                  "property float u\nproperty float v\nproperty uchar red\n"
                  "element face 1\nproperty list uchar int vertex_indices\nproperty int flags\nend_header\n";
  for (int i = 0; i < 4; ++i) {
    for (int k = 0; k < 3; ++k) put<float>(h, float(kSquare[i][k]), big);
    put<double>(h, 0.0, big);
    put<double>(h, 0.0, big);
    put<double>(h, 1.0, big);
    put<float>(h, float(kSquare[i][0]), big);
    put<float>(h, float(kSquare[i][1]), big);
    put<std::uint8_t>(h, 200, big);
  }
  put<std::uint8_t>(h, 4, big);
  for (int i = 0; i < 4; ++i) put<std::int32_t>(h, i, big);
  put<std::int32_t>(h, 7, big);
  return h;
}

void check_square(const MeshData& m, bool uv, bool normals) {
  REQUIRE(m.positions.size() == 4);
  REQUIRE(m.indices.size() == 6);  // the quad is split in two
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 3; ++k) CHECK(m.positions[i][k] == kSquare[i][k]);
  // Both triangles are counter-clockwise seen from +z, like the quad.
  for (int t = 0; t < 2; ++t) {
    const int* f = &m.indices[3 * t];
    glm::dvec3 n = glm::cross(m.positions[f[1]] - m.positions[f[0]], m.positions[f[2]] - m.positions[f[0]]);
    CHECK(n.z == doctest::Approx(1.0));  // each half of the unit square: |2A| = 1
  }
  if (normals) {
    REQUIRE(m.normals.size() == 4);
    for (const auto& n : m.normals) CHECK(n == glm::dvec3(0, 0, 1));
  } else {
    CHECK(m.normals.empty());
  }
  if (uv) {
    REQUIRE(m.uvs.size() == 4);
    for (int i = 0; i < 4; ++i) CHECK(m.uvs[i] == glm::dvec2(kSquare[i][0], kSquare[i][1]));
  } else {
    CHECK(m.uvs.empty());
  }
}

}  // namespace

TEST_CASE("plymesh: ASCII triangles, relative to the scene file's folder") {
  fs::create_directories(temp_dir() / "sub");
  write_file(temp_dir() / "sub" / "tri.ply",
             "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\nproperty float y\r\n"
             "property float z\r\nelement face 1\r\nproperty list uchar int vertex_index\r\nend_header\r\n"
             "0 0 0\r\n1.5 0 0\r\n0 2.5e0 -1\r\n3 0 1 2\r\n");
  MeshData m = ply("sub/tri.ply");
  REQUIRE(m.positions.size() == 3);
  CHECK(m.positions[1] == glm::dvec3(1.5, 0, 0));
  CHECK(m.positions[2] == glm::dvec3(0, 2.5, -1));
  CHECK(m.indices == std::vector<int>{0, 1, 2});
  CHECK(m.normals.empty());
  CHECK(m.uvs.empty());
}

TEST_CASE("plymesh: ASCII quad with normals and s t") {
  std::ostringstream o;
  o << "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
       "property float nx\nproperty float ny\nproperty float nz\nproperty float s\nproperty float t\n"
       "element face 1\nproperty list uint uint vertex_indices\nend_header\n";
  for (int i = 0; i < 4; ++i)
    o << kSquare[i][0] << " " << kSquare[i][1] << " " << kSquare[i][2] << " 0 0 1 " << kSquare[i][0] << " "
      << kSquare[i][1] << "\n";
  o << "4 0 1 2 3\n";
  write_file(temp_dir() / "quad_ascii.ply", o.str());
  check_square(ply("quad_ascii.ply"), true, true);
}

TEST_CASE("plymesh: binary little and big endian") {
  write_file(temp_dir() / "le.ply", binary_square(false));
  write_file(temp_dir() / "be.ply", binary_square(true));
  check_square(ply("le.ply"), true, true);
  check_square(ply("be.ply"), true, true);
  // An absolute path works too.
  check_square(ply((temp_dir() / "be.ply").string()), true, true);
}

TEST_CASE("plymesh: texture_u/texture_v, polygons fanned, short faces skipped, other elements skipped") {
  std::string h =
      "ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
      "property float z\nproperty float texture_u\nproperty float texture_v\n"
      "element face 2\nproperty list int uint vertex_indices\n"
      "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n";
  const float P[5][2] = {{0, 0}, {2, 0}, {3, 1}, {1, 2}, {-1, 1}};
  for (const auto& p : P) {
    put<float>(h, p[0], false);
    put<float>(h, p[1], false);
    put<float>(h, 0.f, false);
    put<float>(h, p[0] / 4, false);
    put<float>(h, p[1] / 4, false);
  }
  put<std::int32_t>(h, 5, false);  // a pentagon: 3 triangles
  for (std::uint32_t i = 0; i < 5; ++i) put<std::uint32_t>(h, i, false);
  put<std::int32_t>(h, 2, false);  // a 2-vertex "face": skipped with a warning
  put<std::uint32_t>(h, 0, false);
  put<std::uint32_t>(h, 1, false);
  put<std::int32_t>(h, 0, false);
  put<std::int32_t>(h, 1, false);
  write_file(temp_dir() / "pentagon.ply", h);
  std::vector<std::string> w;
  MeshData m = ply("pentagon.ply", &w);
  CHECK(m.positions.size() == 5);
  CHECK(m.indices == std::vector<int>{0, 1, 2, 0, 2, 3, 0, 3, 4});
  REQUIRE(m.uvs.size() == 5);
  CHECK(m.uvs[2] == glm::dvec2(0.75, 0.25));
  REQUIRE(w.size() == 1);
  CHECK(w[0].find("1 faces with fewer than 3 vertices skipped") != std::string::npos);
}

TEST_CASE("plymesh: v3 displacement/edgelength are read and warned about") {
  write_file(temp_dir() / "le2.ply", binary_square(false));
  std::vector<std::string> w;
  MeshData m = build("Texture \"d\" \"float\" \"constant\" \"float value\" 1\n"
                     "Shape \"plymesh\" \"string filename\" \"le2.ply\" \"float edgelength\" 2 \"texture displacement\" \"d\"",
                     &w);
  check_square(m, true, true);
  REQUIRE(w.size() == 2);
  CHECK(w[0].find("\"displacement\" is not supported; ignored") != std::string::npos);
  CHECK(w[1].find("\"edgelength\" is not supported; ignored") != std::string::npos);
}

TEST_CASE("plymesh: missing, truncated, hostile and garbage files are SceneErrors") {
  auto fails_with = [](const std::string& file, const std::string& what) {
    try {
      ply(file);
      FAIL("no error for ", file);
    } catch (const SceneError& e) {
      std::string msg = e.what();
      CHECK_MESSAGE(msg.find(file) != std::string::npos, msg);
      CHECK_MESSAGE(msg.find(what) != std::string::npos, msg);
      CHECK_MESSAGE(msg.find("scene.pbrt:2:") != std::string::npos, msg);  // at the shape's line
    }
  };
  fails_with("nonexistent.ply", "no such file");

  std::string good = binary_square(false);
  // Every truncation of the binary file fails cleanly.
  for (size_t n = 0; n + 1 < good.size(); n += (n < 400 ? 1 : 7)) {
    write_file(temp_dir() / "cut.ply", good.substr(0, n));
    CHECK_THROWS_AS(ply("cut.ply"), SceneError);
  }
  write_file(temp_dir() / "trunc.ply", good.substr(0, good.size() - 3));
  fails_with("trunc.ply", "truncated");

  write_file(temp_dir() / "garbage.ply", "\x89PNG\r\n\x1a\n garbage garbage");
  fails_with("garbage.ply", "not a PLY file");

  // A header that claims 4 billion vertices: refused before allocating.
  write_file(temp_dir() / "huge.ply",
             "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n"
             "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" +
                 std::string(64, '\0'));
  fails_with("huge.ply", "declares 4000000000 items");

  // A face list whose count runs past the end of the file.
  std::string h = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                  "property float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n";
  h += std::string(36, '\0');
  put<std::uint32_t>(h, 0xfffffff0u, false);
  put<std::int32_t>(h, 0, false);
  write_file(temp_dir() / "longlist.ply", h);
  fails_with("longlist.ply", "exceeds the data left");

  // Indices out of range, negative indices, NaN positions, ASCII junk.
  write_file(temp_dir() / "range.ply",
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  fails_with("range.ply", "out of range");
  write_file(temp_dir() / "neg.ply",
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
  fails_with("neg.ply", "out of range");
  write_file(temp_dir() / "nan.ply",
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n");
  fails_with("nan.ply", "non-finite");
  write_file(temp_dir() / "junk.ply",
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n");
  fails_with("junk.ply", "is not a number");
  write_file(temp_dir() / "noxyz.ply",
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nelement face 1\n"
             "property list uchar int vertex_indices\nend_header\n0\n3 0 0 0\n");
  fails_with("noxyz.ply", "lacks one of the properties x, y, z");
  write_file(temp_dir() / "noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\n");
  fails_with("noend.ply", "end_header");

  // Random byte flips of a valid file never crash: they load or throw SceneError.
  std::mt19937 rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    std::string bad = good;
    for (int k = 0; k < 4; ++k) bad[rng() % bad.size()] = char(rng());
    write_file(temp_dir() / "flip.ply", bad);
    try {
      ply("flip.ply");
    } catch (const SceneError&) {
    }
  }
}

// ------------------------------------------------------------- loopsubdiv --

namespace {

const char* kTetra =
    "Shape \"loopsubdiv\" \"integer {}\" [{}] \"point P\" [1 1 1  1 -1 -1  -1 1 -1  -1 -1 1]\n"
    "  \"integer indices\" [0 1 2  0 2 3  0 3 1  1 3 2]";

std::string tetra(const std::string& levels_name, int levels) {
  std::string s = kTetra;
  s.replace(s.find("{}"), 2, levels_name);
  s.replace(s.find("{}"), 2, std::to_string(levels));
  return s;
}

// Outward-facing: the normal points away from the origin for a mesh around it.
void check_closed_mesh_normals(const MeshData& m) {
  REQUIRE(m.normals.size() == m.positions.size());
  for (size_t i = 0; i < m.positions.size(); ++i) {
    CHECK(glm::length(m.normals[i]) == doctest::Approx(1.0));
    CHECK(glm::dot(m.normals[i], m.positions[i]) > 0.0);
  }
}

}  // namespace

TEST_CASE("loopsubdiv: tetrahedron counts per level, limit points, hull") {
  // Closed mesh: V' = V + E, E' = 2E + 3F, F' = 4F.
  long V = 4, E = 6, F = 4;
  for (int level = 0; level <= 4; ++level) {
    MeshData m = build(tetra(level % 2 ? "levels" : "nlevels", level));
    CHECK(long(m.positions.size()) == V);
    CHECK(long(m.indices.size()) == 3 * F);
    check_closed_mesh_normals(m);
    // Every face stays counter-clockwise seen from outside.
    for (size_t t = 0; t * 3 < m.indices.size(); ++t) {
      const int* f = &m.indices[3 * t];
      glm::dvec3 n = glm::cross(m.positions[f[1]] - m.positions[f[0]], m.positions[f[2]] - m.positions[f[0]]);
      CHECK(glm::dot(n, m.positions[f[0]] + m.positions[f[1]] + m.positions[f[2]]) > 0.0);
    }
    // The limit point of control vertex 0 (valence 3: beta = 3/16, gamma =
    // 1/(3 + 3/(8 beta)) = 1/5) is 2/5 v0 + 1/5 (v1 + v2 + v3) = (0.2, 0.2, 0.2)
    // at every level: subdivision converges to the same surface.
    CHECK(m.positions[0].x == doctest::Approx(0.2).epsilon(1e-12));
    CHECK(m.positions[0].y == doctest::Approx(0.2).epsilon(1e-12));
    CHECK(m.positions[0].z == doctest::Approx(0.2).epsilon(1e-12));
    // By symmetry the limit normal there is along (1,1,1).
    CHECK(m.normals[0].x == doctest::Approx(1 / std::sqrt(3.0)));
    CHECK(m.normals[0].z == doctest::Approx(1 / std::sqrt(3.0)));
    // Convex-combination masks: everything lies in the control hull
    // |x| + |y| + |z| ... for the tetrahedron: every face plane bounds it.
    for (const auto& p : m.positions) {
      // Face planes of the tetrahedron (outward normals n, offset 1): n.p <= 1.
      CHECK(-p.x - p.y - p.z <= 1.0 + 1e-12);
      CHECK(p.x + p.y - p.z <= 1.0 + 1e-12);
      CHECK(p.x - p.y + p.z <= 1.0 + 1e-12);
      CHECK(-p.x + p.y + p.z <= 1.0 + 1e-12);
    }
    long V2 = V + E, E2 = 2 * E + 3 * F, F2 = 4 * F;
    V = V2, E = E2, F = F2;
  }
  // Default: 3 levels, F = 4 * 4^3.
  MeshData m3 = build("Shape \"loopsubdiv\" \"point P\" [1 1 1  1 -1 -1  -1 1 -1  -1 -1 1]"
                      " \"integer indices\" [0 1 2  0 2 3  0 3 1  1 3 2]");
  CHECK(m3.indices.size() == 3u * 4 * 64);
}

TEST_CASE("loopsubdiv: octahedron converges inside its hull towards a sphere-like surface") {
  std::string oct = "Shape \"loopsubdiv\" \"integer levels\" [{}] \"point P\" [1 0 0  -1 0 0  0 1 0  0 -1 0  0 0 1  0 0 -1]"
                    " \"integer indices\" [0 2 4  2 1 4  1 3 4  3 0 4  2 0 5  1 2 5  3 1 5  0 3 5]";
  MeshData prev;
  for (int level = 0; level <= 4; ++level) {
    std::string s = oct;
    s.replace(s.find("{}"), 2, std::to_string(level));
    MeshData m = build(s);
    CHECK(m.indices.size() == 3u * 8u * (1u << (2 * level)));
    check_closed_mesh_normals(m);
    double rmin = 1e9, rmax = 0;
    for (const auto& p : m.positions) {
      CHECK(std::abs(p.x) + std::abs(p.y) + std::abs(p.z) <= 1.0 + 1e-12);  // inside the octahedron
      rmin = std::min(rmin, glm::length(p));
      rmax = std::max(rmax, glm::length(p));
    }
    // Limit point of a valence-4 control vertex: beta = 3/32, gamma = 1/(4 + 4) = 1/8:
    // 1/2 (1,0,0) + 1/8 (4 ring points at distance 1 on the axes) = (0.5, 0, 0).
    CHECK(m.positions[0].x == doctest::Approx(0.5).epsilon(1e-12));
    CHECK(std::abs(m.positions[0].y) < 1e-12);
    // A smooth, round-ish surface between the face centres and the vertices.
    CHECK(rmin > 0.4);
    CHECK(rmax <= 0.5 + 1e-12);
    // Convergence to one limit surface: the vertices of level k keep their
    // index at level k + 1 (as even vertices), and their limit points and
    // limit normals are the same surface points and normals.
    for (size_t i = 0; i < prev.positions.size(); ++i) {
      CHECK(glm::length(m.positions[i] - prev.positions[i]) < 1e-12);
      CHECK(glm::dot(m.normals[i], prev.normals[i]) == doctest::Approx(1.0).epsilon(1e-9));
    }
    prev = m;
  }
}

TEST_CASE("loopsubdiv: planar meshes stay planar; boundary rules") {
  // Two triangles forming a square in z = 0: every vertex is on the boundary.
  MeshData m = build("Shape \"loopsubdiv\" \"integer levels\" 2 \"point P\" [0 0 0  1 0 0  1 1 0  0 1 0]"
                     " \"integer indices\" [0 1 2  0 2 3]");
  // Open mesh counts: V' = V + E; level 1: 4 + 5 = 9, E' = 2*5 + 3*2 = 16; level 2: 9 + 16 = 25.
  CHECK(m.positions.size() == 25);
  CHECK(m.indices.size() == 3u * 32u);
  for (size_t i = 0; i < m.positions.size(); ++i) {
    CHECK(m.positions[i].z == 0.0);
    CHECK(m.normals[i].z == doctest::Approx(1.0));
    CHECK(m.positions[i].x >= -1e-12);
    CHECK(m.positions[i].x <= 1 + 1e-12);
  }
  // Boundary curves are cubic B-splines of the boundary polygon: the limit of
  // corner 0 is 2/3 v0 + 1/6 (v1 + v3) = (1/6, 1/6, 0), whatever the level.
  for (int level = 0; level <= 3; ++level) {
    MeshData q = build("Shape \"loopsubdiv\" \"integer levels\" " + std::to_string(level) +
                       " \"point P\" [0 0 0  1 0 0  1 1 0  0 1 0] \"integer indices\" [0 1 2  0 2 3]");
    CHECK(q.positions[0].x == doctest::Approx(1.0 / 6).epsilon(1e-12));
    CHECK(q.positions[0].y == doctest::Approx(1.0 / 6).epsilon(1e-12));
  }
  // Errors.
  CHECK_THROWS_AS(build("Shape \"loopsubdiv\" \"point P\" [0 0 0 1 0 0 0 1 0 1 1 1]"), SceneError);
  CHECK_THROWS_AS(build("Shape \"loopsubdiv\" \"point P\" [0 0 0 1 0 0 0 1 0] \"integer indices\" [0 1 5]"),
                  SceneError);
  CHECK_THROWS_AS(build("Shape \"loopsubdiv\" \"integer levels\" -1 \"point P\" [0 0 0 1 0 0 0 1 0] \"integer indices\" [0 1 2]"),
                  SceneError);
}

// ------------------------------------------------------------------ nurbs --

TEST_CASE("nurbs: a bilinear patch reproduces its plane exactly") {
  // Order 2 in u and v, 2x2 control points on the plane z = 0.5 x + 0.25 y + 1.
  auto z = [](double x, double y) { return 0.5 * x + 0.25 * y + 1; };
  std::ostringstream s;
  s << "Shape \"nurbs\" \"integer nu\" 2 \"integer nv\" 2 \"integer uorder\" 2 \"integer vorder\" 2"
       " \"float uknots\" [0 0 1 1] \"float vknots\" [0 0 1 1] \"point P\" [";
  const double cx[4] = {0, 2, 0, 2}, cy[4] = {0, 0, 3, 3};  // index v * nu + u
  for (int i = 0; i < 4; ++i) s << cx[i] << " " << cy[i] << " " << z(cx[i], cy[i]) << " ";
  s << "]";
  MeshData m = build(s.str());
  CHECK(m.positions.size() == 65u * 65u);
  CHECK(m.indices.size() == 6u * 64u * 64u);
  glm::dvec3 n = glm::normalize(glm::dvec3(-0.5, -0.25, 1));
  for (size_t i = 0; i < m.positions.size(); ++i) {
    const auto& p = m.positions[i];
    CHECK(p.z == doctest::Approx(z(p.x, p.y)).epsilon(1e-12));
    // Bilinear: P(u, v) = (2u, 3v, ...), so x / 2 = u, y / 3 = v.
    CHECK(p.x == doctest::Approx(2 * m.uvs[i].x).epsilon(1e-12));
    CHECK(p.y == doctest::Approx(3 * m.uvs[i].y).epsilon(1e-12));
    CHECK(glm::dot(m.normals[i], n) == doctest::Approx(1.0).epsilon(1e-12));
  }
  // A weighted (Pw) patch with equal weights is the same surface.
  std::ostringstream w;
  w << "Shape \"nurbs\" \"integer nu\" 2 \"integer nv\" 2 \"integer uorder\" 2 \"integer vorder\" 2"
       " \"float uknots\" [0 0 1 1] \"float vknots\" [0 0 1 1] \"float Pw\" [";
  for (int i = 0; i < 4; ++i) w << 3 * cx[i] << " " << 3 * cy[i] << " " << 3 * z(cx[i], cy[i]) << " 3 ";
  w << "]";
  MeshData mw = build(w.str());
  REQUIRE(mw.positions.size() == m.positions.size());
  for (size_t i = 0; i < m.positions.size(); ++i) CHECK(glm::length(mw.positions[i] - m.positions[i]) < 1e-12);
}

TEST_CASE("nurbs: rational quadratic quarter cylinder is exact; errors") {
  // A quarter circle of radius 1 in x-z (order 3, weights 1, 1/sqrt2, 1),
  // extruded along y (order 2): every point lies on x^2 + z^2 = 1.
  double w = 1 / std::sqrt(2.0);
  std::ostringstream s;
  s.precision(17);
  s << "Shape \"nurbs\" \"integer nu\" 3 \"integer nv\" 2 \"integer uorder\" 3 \"integer vorder\" 2"
       " \"float uknots\" [0 0 0 1 1 1] \"float vknots\" [0 0 1 1] \"float Pw\" [";
  for (int v = 0; v < 2; ++v) {
    s << "1 " << v << " 0 1  ";
    s << w << " " << v * w << " " << w << " " << w << "  ";
    s << "0 " << v << " 1 1  ";
  }
  s << "]";
  MeshData m = build(s.str());
  for (size_t i = 0; i < m.positions.size(); ++i) {
    const auto& p = m.positions[i];
    CHECK(p.x * p.x + p.z * p.z == doctest::Approx(1.0).epsilon(1e-12));
    CHECK(p.y >= -1e-12);
    CHECK(p.y <= 1 + 1e-12);
    // The normal is radial (either orientation).
    CHECK(std::abs(glm::dot(m.normals[i], glm::dvec3(p.x, 0, p.z))) == doctest::Approx(1.0).epsilon(1e-9));
  }
  CHECK_THROWS_AS(build("Shape \"nurbs\" \"integer nu\" 2 \"integer nv\" 2 \"integer uorder\" 2 \"integer vorder\" 2"
                        " \"float uknots\" [0 0 1] \"float vknots\" [0 0 1 1] \"point P\" [0 0 0 1 0 0 0 1 0 1 1 0]"),
                  SceneError);
  CHECK_THROWS_AS(build("Shape \"nurbs\" \"integer nu\" 2 \"integer nv\" 2 \"integer uorder\" 2 \"integer vorder\" 2"
                        " \"float uknots\" [0 0 1 1] \"float vknots\" [0 0 1 1] \"point P\" [0 0 0 1 0 0 0 1 0]"),
                  SceneError);
  CHECK_THROWS_AS(build("Shape \"nurbs\" \"integer nu\" 2 \"integer uorder\" 2 \"integer vorder\" 2"
                        " \"float uknots\" [0 0 1 1] \"float vknots\" [0 0 1 1] \"point P\" [0 0 0 1 0 0 0 1 0 1 1 0]"),
                  SceneError);
}
