// "plymesh": Stanford PLY files, ASCII and binary little/big endian (see mesh.h).
//
// | parameter           | meaning                                                     |
// | string filename     | the .ply file, relative to the folder of the scene file     |
// | texture displacement, float edgelength (v3) | read; warned as ignored              |
// | texture alpha, shadowalpha | cut-outs, read by flatten_shapes.cpp (as trianglemesh) |
//
// vertex: x y z, nx ny nz, u v | s t | texture_u texture_v | texture_s texture_t
// (any scalar type; other properties skipped). face: vertex_indices or
// vertex_index list (any integer count/index type); triangles, quads (split)
// and larger polygons (fan). Other elements are skipped. Every count is
// bounded by the bytes left in the file before anything is allocated.
#include "flatten/mesh.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace tof {
namespace {

enum class Scalar { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64, None };

Scalar scalar_of(const std::string& t) {
  if (t == "char" || t == "int8") return Scalar::Int8;
  if (t == "uchar" || t == "uint8") return Scalar::UInt8;
  if (t == "short" || t == "int16") return Scalar::Int16;
  if (t == "ushort" || t == "uint16") return Scalar::UInt16;
  if (t == "int" || t == "int32") return Scalar::Int32;
  if (t == "uint" || t == "uint32") return Scalar::UInt32;
  if (t == "float" || t == "float32") return Scalar::Float32;
  if (t == "double" || t == "float64") return Scalar::Float64;
  return Scalar::None;
}

size_t scalar_size(Scalar s) {
  switch (s) {
    case Scalar::Int8: case Scalar::UInt8: return 1;
    case Scalar::Int16: case Scalar::UInt16: return 2;
    case Scalar::Int32: case Scalar::UInt32: case Scalar::Float32: return 4;
    case Scalar::Float64: return 8;
    default: return 0;
  }
}

bool is_integer(Scalar s) { return s != Scalar::Float32 && s != Scalar::Float64; }

struct Property {
  std::string name;
  Scalar type = Scalar::None;        // value type (list: item type)
  Scalar count_type = Scalar::None;  // list count type; None for scalars
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
  int line = 0;
};

enum class Format { Ascii, BinaryLE, BinaryBE };

class PlyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Sequential reader of the data section.
class Reader {
 public:
  Reader(const std::string& data, size_t pos, Format f) : d_(data), pos_(pos), f_(f) {}
  size_t left() const { return d_.size() - pos_; }

  double scalar(Scalar t, const char* what) {
    if (f_ == Format::Ascii) return ascii(t, what);
    size_t n = scalar_size(t);
    if (left() < n) throw PlyError(fmt::format("truncated: the data ends inside {}", what));
    unsigned char b[8];
    std::memcpy(b, d_.data() + pos_, n);
    pos_ += n;
    bool swap = f_ == Format::BinaryBE;
    if (swap) std::reverse(b, b + n);
    switch (t) {
      case Scalar::Int8: { std::int8_t v; std::memcpy(&v, b, 1); return v; }
      case Scalar::UInt8: return b[0];
      case Scalar::Int16: { std::int16_t v; std::memcpy(&v, b, 2); return v; }
      case Scalar::UInt16: { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
      case Scalar::Int32: { std::int32_t v; std::memcpy(&v, b, 4); return v; }
      case Scalar::UInt32: { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
      case Scalar::Float32: { float v; std::memcpy(&v, b, 4); return v; }
      case Scalar::Float64: { double v; std::memcpy(&v, b, 8); return v; }
      default: return 0;
    }
  }

 private:
  double ascii(Scalar t, const char* what) {
    while (pos_ < d_.size() && std::isspace(static_cast<unsigned char>(d_[pos_]))) ++pos_;
    if (pos_ >= d_.size()) throw PlyError(fmt::format("truncated: the data ends before {}", what));
    size_t end = pos_;
    while (end < d_.size() && !std::isspace(static_cast<unsigned char>(d_[end]))) ++end;
    size_t len = end - pos_;
    std::string tok = d_.substr(pos_, std::min<size_t>(len, 64));
    pos_ = end;
    char* stop = nullptr;
    double v = std::strtod(tok.c_str(), &stop);
    if (tok.empty() || *stop != '\0' || len > 64)
      throw PlyError(fmt::format("\"{}\" is not a number (reading {})", tok, what));
    if (is_integer(t) && v != std::floor(v))
      throw PlyError(fmt::format("\"{}\" is not an integer (reading {})", tok, what));
    return v;
  }

  const std::string& d_;
  size_t pos_;
  Format f_;
};

// Smallest number of bytes one item of `e` takes in the data section.
size_t min_item_bytes(const Element& e, Format f) {
  size_t n = 0;
  for (const auto& p : e.props) {
    if (f == Format::Ascii) n += 2;  // a digit and a separator, per value
    else n += p.count_type != Scalar::None ? scalar_size(p.count_type) : scalar_size(p.type);
  }
  return n;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw PlyError("cannot open the file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw PlyError("read error");
  return ss.str();
}

MeshData parse_ply(const std::string& data, std::vector<std::string>& notes) {
  // ---- header
  size_t pos = 0;
  int line_no = 0;
  auto next_line = [&](std::string& line) {
    if (pos >= data.size()) return false;
    size_t e = data.find('\n', pos);
    if (e == std::string::npos) e = data.size();
    line = data.substr(pos, e - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = e < data.size() ? e + 1 : e;
    ++line_no;
    return true;
  };
  std::string line;
  if (!next_line(line) || line != "ply") throw PlyError("not a PLY file (the first line is not \"ply\")");
  Format fmtk = Format::Ascii;
  bool have_format = false, ended = false;
  std::vector<Element> elems;
  while (next_line(line)) {
    if (line_no > 100000) throw PlyError("header is too long");
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    if (kw.empty() || kw == "comment" || kw == "obj_info") continue;
    if (kw == "end_header") {
      ended = true;
      break;
    }
    if (kw == "format") {
      std::string f, ver;
      ls >> f >> ver;
      if (f == "ascii") fmtk = Format::Ascii;
      else if (f == "binary_little_endian") fmtk = Format::BinaryLE;
      else if (f == "binary_big_endian") fmtk = Format::BinaryBE;
      else throw PlyError(fmt::format("header line {}: unknown format \"{}\"", line_no, f));
      have_format = true;
    } else if (kw == "element") {
      Element e;
      std::string count;
      ls >> e.name >> count;
      char* stop = nullptr;
      errno = 0;
      unsigned long long c = std::strtoull(count.c_str(), &stop, 10);
      if (e.name.empty() || count.empty() || *stop != '\0' || errno == ERANGE || count[0] == '-')
        throw PlyError(fmt::format("header line {}: bad element line \"{}\"", line_no, line));
      e.count = c;
      e.line = line_no;
      elems.push_back(e);
    } else if (kw == "property") {
      if (elems.empty()) throw PlyError(fmt::format("header line {}: property before any element", line_no));
      Property p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        p.count_type = scalar_of(ct);
        p.type = scalar_of(it);
        if (p.count_type == Scalar::None || p.type == Scalar::None || !is_integer(p.count_type))
          throw PlyError(fmt::format("header line {}: bad list property \"{}\"", line_no, line));
      } else {
        ls >> p.name;
        p.type = scalar_of(t);
        if (p.type == Scalar::None) throw PlyError(fmt::format("header line {}: unknown property type \"{}\"", line_no, t));
      }
      if (p.name.empty()) throw PlyError(fmt::format("header line {}: property without a name", line_no));
      elems.back().props.push_back(p);
    } else {
      throw PlyError(fmt::format("header line {}: unknown keyword \"{}\"", line_no, kw));
    }
  }
  if (!ended) throw PlyError("the header has no \"end_header\"");
  if (!have_format) throw PlyError("the header has no \"format\" line");

  const Element* ve = nullptr;
  const Element* fe = nullptr;
  for (const auto& e : elems) {
    if (e.name == "vertex" && !ve) ve = &e;
    if (e.name == "face" && !fe) fe = &e;
  }
  if (!ve || ve->count == 0) throw PlyError("no vertices (element \"vertex\" is missing or empty)");
  if (!fe || fe->count == 0) throw PlyError("no faces (element \"face\" is missing or empty)");

  // Bound every declared count by the data that is there.
  size_t remaining = data.size() - pos;
  {
    std::uint64_t need = 0;
    for (const auto& e : elems) {
      std::uint64_t per = min_item_bytes(e, fmtk);
      if (per > 0 && e.count > (std::uint64_t(remaining) + per) / per)
        throw PlyError(fmt::format("element \"{}\" declares {} items but only {} bytes of data follow the header",
                                   e.name, e.count, remaining));
      need += per * e.count;
    }
    // ASCII: the last value needs no separator.
    if (need > std::uint64_t(remaining) + (fmtk == Format::Ascii ? 1 : 0))
      throw PlyError(fmt::format("truncated: the header declares at least {} bytes of data, the file has {}", need, remaining));
  }

  int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1, iu = -1, iv = -1;
  for (size_t k = 0; k < ve->props.size(); ++k) {
    const Property& p = ve->props[k];
    int kk = int(k);
    if (p.count_type != Scalar::None) continue;
    const std::string& n = p.name;
    if (n == "x") ix = kk;
    else if (n == "y") iy = kk;
    else if (n == "z") iz = kk;
    else if (n == "nx") inx = kk;
    else if (n == "ny") iny = kk;
    else if (n == "nz") inz = kk;
    else if (iu < 0 && (n == "u" || n == "s" || n == "texture_u" || n == "texture_s")) iu = kk;
    else if (iv < 0 && (n == "v" || n == "t" || n == "texture_v" || n == "texture_t")) iv = kk;
  }
  if (ix < 0 || iy < 0 || iz < 0) throw PlyError("element \"vertex\" lacks one of the properties x, y, z");
  bool normals = inx >= 0 && iny >= 0 && inz >= 0, uvs = iu >= 0 && iv >= 0;
  int iidx = -1;
  for (size_t k = 0; k < fe->props.size(); ++k)
    if ((fe->props[k].name == "vertex_indices" || fe->props[k].name == "vertex_index") && iidx < 0) iidx = int(k);
  if (iidx < 0) throw PlyError("element \"face\" has no \"vertex_indices\" or \"vertex_index\" list");
  if (fe->props[iidx].count_type == Scalar::None) throw PlyError("face property \"vertex_indices\" is not a list");
  if (!is_integer(fe->props[iidx].type)) throw PlyError("face property \"vertex_indices\" has a floating-point type");

  MeshData m;
  m.positions.reserve(ve->count);
  if (normals) m.normals.reserve(ve->count);
  if (uvs) m.uvs.reserve(ve->count);
  Reader r(data, pos, fmtk);
  std::vector<double> vals;
  size_t skipped_faces = 0;
  for (const auto& e : elems) {
    bool is_v = &e == ve, is_f = &e == fe;
    if (e.props.empty()) continue;  // takes no bytes, whatever its count
    for (std::uint64_t item = 0; item < e.count; ++item) {
      vals.assign(e.props.size(), 0.0);
      for (size_t k = 0; k < e.props.size(); ++k) {
        const Property& p = e.props[k];
        std::string what = fmt::format("{} {} property \"{}\"", e.name, item, p.name);
        if (p.count_type == Scalar::None) {
          vals[k] = r.scalar(p.type, what.c_str());
          continue;
        }
        double c = r.scalar(p.count_type, what.c_str());
        size_t isz = fmtk == Format::Ascii ? 2 : scalar_size(p.type);
        if (c < 0 || c > double(r.left() / isz + 1))
          throw PlyError(fmt::format("{} {}: list length {} exceeds the data left in the file", e.name, item, c));
        size_t n = size_t(c);
        if (is_f && int(k) == iidx) {
          std::vector<long long> poly(n);
          for (size_t j = 0; j < n; ++j) {
            double v = r.scalar(p.type, what.c_str());
            if (v < 0 || v >= double(ve->count))
              throw PlyError(fmt::format("face {}: vertex index {} is out of range ({} vertices)", item, v, ve->count));
            poly[j] = static_cast<long long>(v);
          }
          if (n < 3) {
            ++skipped_faces;
            continue;
          }
          for (size_t j = 1; j + 1 < n; ++j)
            m.indices.insert(m.indices.end(), {int(poly[0]), int(poly[j]), int(poly[j + 1])});
        } else {
          for (size_t j = 0; j < n; ++j) r.scalar(p.type, what.c_str());
        }
      }
      if (is_v) {
        glm::dvec3 q(vals[ix], vals[iy], vals[iz]);
        if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z))
          throw PlyError(fmt::format("vertex {} has a non-finite position", item));
        m.positions.push_back(q);
        if (normals) m.normals.push_back({vals[inx], vals[iny], vals[inz]});
        if (uvs) m.uvs.push_back({vals[iu], vals[iv]});
      }
    }
  }
  if (m.indices.size() > size_t(INT32_MAX) || m.positions.size() > size_t(INT32_MAX))
    throw PlyError("the mesh is too large");
  if (m.indices.empty()) throw PlyError("no face has 3 or more vertices");
  if (skipped_faces) notes.push_back(fmt::format("{} faces with fewer than 3 vertices skipped", skipped_faces));
  if (normals) {
    bool ok = true;
    for (const auto& n : m.normals) ok &= std::isfinite(n.x) && std::isfinite(n.y) && std::isfinite(n.z);
    if (!ok) {
      notes.push_back("non-finite normals ignored");
      m.normals.clear();
    }
  }
  return m;
}

}  // namespace

MeshData load_plymesh(const ShapeEntity& s, std::vector<std::string>& warnings) {
  const ParamSet& ps = s.params;
  if (!ps.has("filename")) throw SceneError(s.loc, "shape \"plymesh\" needs \"string filename\"");
  std::string name = ps.get_string("filename", "");
  SourceLoc floc = ps.loc_of("filename", s.loc);
  if (name.empty()) throw SceneError(floc, "plymesh \"filename\" is empty");
  std::filesystem::path path(name);
  if (path.is_relative() && s.loc.file && !s.loc.file->empty())
    path = std::filesystem::path(*s.loc.file).parent_path() / path;
  for (const char* p : {"displacement", "edgelength"})
    if (ps.has(p)) {
      ps.find(p);
      warnings.push_back(fmt::format("{}: warning: plymesh \"{}\" is not supported; ignored", ps.loc_of(p, s.loc).str(), p));
    }
  std::vector<std::string> notes;
  MeshData m;
  try {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
      throw PlyError(std::filesystem::exists(path, ec) ? "not a regular file" : "no such file");
    m = parse_ply(read_file(path.string()), notes);
  } catch (const PlyError& e) {
    throw SceneError(floc, fmt::format("plymesh \"{}\": {}", path.string(), e.what()));
  } catch (const std::bad_alloc&) {
    throw SceneError(floc, fmt::format("plymesh \"{}\": out of memory", path.string()));
  }
  for (const auto& n : notes) warnings.push_back(fmt::format("{}: warning: plymesh \"{}\": {}", floc.str(), path.string(), n));
  return m;
}

}  // namespace tof
