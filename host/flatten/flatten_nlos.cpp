// Camera "nlos" (docs/nlos.md): a laser and a sensor focused on points of a
// relay wall. Its parameters (positions in camera space: the world where no
// transform precedes Camera):
//
// | type    | name              | default    | meaning                                  |
// | point   | laser, sensor     | required   | the devices' positions                   |
// | float   | power             | 1          | W delivered to the spot, flat spectrum   |
// | point   | wallcorner        | required   | the scan grid: pixel (i, j) is           |
// | vector  | wallu, wallv      | required   | corner + (i+.5)/xres u + (j+.5)/yres v   |
// | string  | scan              | confocal   | confocal, single, exhaustive             |
// | point   | laserspot         | (single)   | the laser's fixed spot                   |
// | integer | laserxresolution, laseryresolution | film's | exhaustive: the laser grid  |
// | point   | laserwallcorner   | wallcorner | exhaustive: the laser grid's rectangle   |
// | vector  | laserwallu, laserwallv | wallu, wallv |                                  |
// | bool    | devicelegs        | false      | lengths include laser->spot, point->sensor |
// | float   | hiddensampling    | 0.5        | share of a pixel's samples whose first bounce |
// |         |                   |            | samples the hidden geometry (else the BSDF)   |
//
// flatten_nlos_camera reads them (the world is recentred on the wall's
// centre); flatten_nlos, once the shapes and their BVH exist, puts every grid
// point on a triangle of the scene (or refuses the scene), makes the laser
// the scene's one light (LIGHT_NLOS) and writes the kernels' tables
// (kernels/shared/nlos.h) and the output's metadata (FilmSettings::nlos).
#include "flatten/flat_scene.h"
#include "shared/nlos.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <set>

namespace tof::flatten_detail {

namespace {

const char* kScanNames[] = {"confocal", "single", "exhaustive"};

glm::dvec3 required_point(const ParamSet& ps, const SourceLoc& loc, const char* name, const glm::dmat4& m) {
  auto p = ps.get_point3(name);
  if (!p) throw SceneError(loc, fmt::format("Camera \"nlos\" needs \"point {}\"", name));
  return glm::dvec3(m * glm::dvec4(*p, 1.0));
}

glm::dvec3 vector_param(const ParamSet& ps, const SourceLoc& loc, const char* name, const glm::dmat4& m,
                        const glm::dvec3* def) {
  auto v = ps.get_vector3s(name);
  if (v.empty()) {
    if (def) return *def;
    throw SceneError(loc, fmt::format("Camera \"nlos\" needs \"vector {}\"", name));
  }
  if (v.size() != 1) throw SceneError(ps.loc_of(name, loc), fmt::format("\"{}\" takes one vector (3 values)", name));
  return glm::dvec3(m * glm::dvec4(v[0], 0.0));
}

// The triangle of the scene nearest to p within tol: its primitive index,
// the barycentrics (b1, b2) of p's projection, the unit geometric normal.
struct SurfacePoint {
  int tri = -1;
  double dist = std::numeric_limits<double>::infinity();
  double b1 = 0, b2 = 0;
  glm::dvec3 n{0.0}, p{0.0};
};

// Closest point of triangle (a, b, c) to p (Ericson, Real-Time Collision
// Detection 5.1.5), as barycentrics (b1 on b, b2 on c).
void closest_on_triangle(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c, double& v,
                         double& w) {
  const glm::dvec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) { v = 0; w = 0; return; }
  const glm::dvec3 bp = p - b;
  const double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) { v = 1; w = 0; return; }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) { v = d1 / (d1 - d3); w = 0; return; }
  const glm::dvec3 cp = p - c;
  const double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) { v = 0; w = 1; return; }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) { v = 0; w = d2 / (d2 - d6); return; }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) { w = (d4 - d3) / ((d4 - d3) + (d5 - d6)); v = 1 - w; return; }
  const double denom = 1.0 / (va + vb + vc);
  v = vb * denom;
  w = vc * denom;
}

SurfacePoint locate(const FlatScene& s, const glm::dvec3& p, double tol) {
  SurfacePoint best;
  if (s.nodes.empty()) return best;
  auto vtx = [&](tof_uint i) { return glm::dvec3(s.positions[i].x, s.positions[i].y, s.positions[i].z); };
  std::vector<int> stack{0};
  while (!stack.empty()) {
    const BvhNode& nd = s.nodes[std::size_t(stack.back())];
    stack.pop_back();
    bool inside = true;
    for (int k = 0; k < 3; ++k)
      if (p[k] < double(nd.lo[k]) - tol || p[k] > double(nd.hi[k]) + tol) inside = false;
    if (!inside) continue;
    if (nd.count == 0) {
      stack.push_back(nd.left_first);
      stack.push_back(nd.left_first + 1);
      continue;
    }
    for (int k = 0; k < nd.count; ++k) {
      const tof_uint ref = s.prims[std::size_t(nd.left_first + k)];
      if (PRIM_KIND(ref) != PRIM_TRIANGLE) continue;
      const TriIndex& t = s.tris[PRIM_INDEX(ref)];
      const glm::dvec3 a = vtx(t.v[0]), b = vtx(t.v[1]), c = vtx(t.v[2]);
      const glm::dvec3 n = glm::cross(b - a, c - a);
      if (!(glm::length(n) > 0.0)) continue;
      double v = 0, w = 0;
      closest_on_triangle(p, a, b, c, v, w);
      const glm::dvec3 q = a + v * (b - a) + w * (c - a);
      const double d = glm::length(q - p);
      if (d < best.dist) {
        best.tri = int(PRIM_INDEX(ref));
        best.dist = d;
        best.b1 = v;
        best.b2 = w;
        best.n = glm::normalize(n);
        best.p = q;
      }
    }
  }
  if (best.dist > tol) best.tri = -1;
  return best;
}

// The first triangle that the segment a -> b (b excluded by `stop` metres)
// crosses, or -1 (Moller-Trumbore in double over the BVH2).
int segment_blocked(const FlatScene& s, const glm::dvec3& a, const glm::dvec3& b, double stop, glm::dvec3* where) {
  if (s.nodes.empty()) return -1;
  const glm::dvec3 d = b - a;
  const double len = glm::length(d);
  if (!(len > stop)) return -1;
  const glm::dvec3 dir = d / len;
  const double tmax = len - stop;
  auto vtx = [&](tof_uint i) { return glm::dvec3(s.positions[i].x, s.positions[i].y, s.positions[i].z); };
  std::vector<int> stack{0};
  while (!stack.empty()) {
    const BvhNode& nd = s.nodes[std::size_t(stack.back())];
    stack.pop_back();
    double t0 = 0.0, t1 = tmax;
    for (int k = 0; k < 3; ++k) {
      const double inv = 1.0 / dir[k];
      double ta = (double(nd.lo[k]) - a[k]) * inv, tb = (double(nd.hi[k]) - a[k]) * inv;
      if (ta > tb) std::swap(ta, tb);
      if (std::isnan(ta)) ta = -INFINITY;
      if (std::isnan(tb)) tb = INFINITY;
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (t0 > t1 * (1 + 1e-9) + 1e-12) continue;
    if (nd.count == 0) {
      stack.push_back(nd.left_first);
      stack.push_back(nd.left_first + 1);
      continue;
    }
    for (int k = 0; k < nd.count; ++k) {
      const tof_uint ref = s.prims[std::size_t(nd.left_first + k)];
      if (PRIM_KIND(ref) != PRIM_TRIANGLE) continue;
      const TriIndex& t = s.tris[PRIM_INDEX(ref)];
      const glm::dvec3 p0 = vtx(t.v[0]), e1 = vtx(t.v[1]) - p0, e2 = vtx(t.v[2]) - p0;
      const glm::dvec3 pv = glm::cross(dir, e2);
      const double det = glm::dot(e1, pv);
      if (std::fabs(det) < 1e-300) continue;
      const glm::dvec3 tv = a - p0;
      const double u = glm::dot(tv, pv) / det;
      if (u < 0.0 || u > 1.0) continue;
      const glm::dvec3 qv = glm::cross(tv, e1);
      const double v = glm::dot(dir, qv) / det;
      if (v < 0.0 || u + v > 1.0) continue;
      const double th = glm::dot(e2, qv) / det;
      if (th > 0.0 && th < tmax) {
        *where = a + th * dir;
        return int(PRIM_INDEX(ref));
      }
    }
  }
  return -1;
}

float as_float_bits(tof_uint u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

}  // namespace

void flatten_nlos_camera(Context& c) {
  const CameraEntity& e = c.scene.camera;
  const ParamSet& ps = e.params;
  CameraSettings& cam = c.out.camera;
  FilmSettings& f = c.out.film;
  NlosCapture& nc = f.nlos;
  cam.type_name = "nlos";
  cam.type = CAM_PERSPECTIVE;  // unused: the paths start on the wall (kernels/common/nlos.cl)
  c.out.features.nlos = true;
  nc.enabled = true;
  const glm::dmat4& m = e.camera_to_world;
  const glm::dvec3 laser = required_point(ps, e.loc, "laser", m), sensor = required_point(ps, e.loc, "sensor", m);
  const glm::dvec3 corner = required_point(ps, e.loc, "wallcorner", m);
  const glm::dvec3 u = vector_param(ps, e.loc, "wallu", m, nullptr), v = vector_param(ps, e.loc, "wallv", m, nullptr);
  if (!(glm::length(glm::cross(u, v)) > 0.0))
    throw SceneError(ps.loc_of("wallv", e.loc), "\"wallu\" and \"wallv\" must span a rectangle (non-zero, not parallel)");
  const std::string scan = ps.get_string("scan", "confocal");
  nc.scan = -1;
  for (int k = 0; k < 3; ++k)
    if (scan == kScanNames[k]) nc.scan = k;
  if (nc.scan < 0)
    throw SceneError(ps.loc_of("scan", e.loc),
                     fmt::format("\"scan\" \"{}\" is not supported; supported: confocal, single, exhaustive", scan));
  nc.power = ps.get_float("power", 1.0);
  if (!(nc.power > 0.0) || !std::isfinite(nc.power) || nc.power > 1e30)
    throw SceneError(ps.loc_of("power", e.loc), fmt::format("\"power\" must be > 0 W (and finite), got {}", nc.power));
  nc.devicelegs = ps.get_bool("devicelegs", false);
  nc.hidden_sampling = ps.get_float("hiddensampling", 0.5);
  if (!(nc.hidden_sampling >= 0.0 && nc.hidden_sampling <= 1.0))
    throw SceneError(ps.loc_of("hiddensampling", e.loc),
                     fmt::format("\"hiddensampling\" must be in [0, 1] (got {})", nc.hidden_sampling));
  nc.sx = f.xres;
  nc.sy = f.yres;
  nc.lx = nc.ly = 1;
  glm::dvec3 lcorner = corner, lu = u, lv = v, spot{0.0};
  if (nc.scan == NLOS_SCAN_CONFOCAL) {
    nc.lx = f.xres;
    nc.ly = f.yres;
  } else if (nc.scan == NLOS_SCAN_SINGLE) {
    spot = required_point(ps, e.loc, "laserspot", m);
  } else {
    nc.lx = ps.get_int("laserxresolution", f.xres);
    nc.ly = ps.get_int("laseryresolution", f.yres);
    if (nc.lx <= 0 || nc.ly <= 0 || nc.lx > 65536 || nc.ly > 65536)
      throw SceneError(ps.loc_of(nc.lx <= 0 || nc.lx > 65536 ? "laserxresolution" : "laseryresolution", e.loc),
                       fmt::format("the laser grid's resolution must be in 1..65536 (got {} x {})", nc.lx, nc.ly));
    if (ps.get_point3("laserwallcorner")) lcorner = required_point(ps, e.loc, "laserwallcorner", m);
    lu = vector_param(ps, e.loc, "laserwallu", m, &u);
    lv = vector_param(ps, e.loc, "laserwallv", m, &v);
    if (!(glm::length(glm::cross(lu, lv)) > 0.0))
      throw SceneError(ps.loc_of("laserwallv", e.loc), "\"laserwallu\" and \"laserwallv\" must span a rectangle");
    const std::int64_t total = std::int64_t(f.xres) * f.yres * nc.lx * nc.ly;
    if (total > kMaxFilmPixels)
      throw SceneError(ps.loc_of("laserxresolution", e.loc),
                       fmt::format("the exhaustive scan's {} x {} sensor x {} x {} laser points are more than {} pixels",
                                   f.xres, f.yres, nc.lx, nc.ly, kMaxFilmPixels));
  }
  // The kernels' tables hold a few floats per grid point in light_data, whose
  // offsets are floats (exact below 2^24): about 2 million scan points.
  const double table_floats = double(nc.sx) * nc.sy * NLOS_SENSOR_FLOATS + double(nc.lx) * nc.ly * NLOS_SPOT_FLOATS;
  if (table_floats >= double(1 << 24) - 1e6)
    throw SceneError(e.loc, fmt::format("Camera \"nlos\": {} x {} sensor and {} x {} laser points are more than the "
                                        "scan's tables hold (about 2 million scan points)",
                                        nc.sx, nc.sy, nc.lx, nc.ly));
  // What the camera films: a histogram of the scan, every pixel.
  if (f.kind != FilmKind::Histogram)
    throw SceneError(e.loc, fmt::format("Camera \"nlos\" records a histogram film (Film \"histogram\"), not \"{}\"",
                                        f.type_name));
  for (int k = 0; k < 4; ++k)
    if (f.cropwindow[k] != (k % 2 ? 1.0 : 0.0))
      throw SceneError(e.loc, "Camera \"nlos\": a \"cropwindow\" is not supported (every scan point is rendered)");
  if (c.out.sampler.subrange)
    throw SceneError(e.loc, "Camera \"nlos\": the sampler \"subrange\" is not supported (use --pixels A:B)");
  const IntegratorSettings& in = c.out.integrator;
  if (in.bidirectional || in.kind != IntegratorKind::Path)
    throw SceneError(e.loc, fmt::format("Camera \"nlos\" renders with tofpath (path), not \"{}\"", in.type_name));
  if (nc.scan == NLOS_SCAN_EXHAUSTIVE) {
    f.yres = nc.sy * nc.lx * nc.ly;  // rows: sensor rows j, then laser points l = li + lx lj
    c.out.sampler.pixels = PixelList::rectangle(0, f.xres, 0, f.yres, f.xres);
  }
  // The world recentred on the wall's centre (in double, before floats).
  const glm::dvec3 centre = corner + 0.5 * u + 0.5 * v;
  cam.position = centre;
  c.origin_shift = centre;
  cam.camera_to_world = glm::dmat4(1.0);
  cam.nlos = {laser - centre, sensor - centre, spot - centre, corner - centre, u, v, lcorner - centre, lu, lv};
  for (int k = 0; k < 3; ++k) {
    nc.sensor[k] = sensor[k];
    nc.laser[k] = laser[k];
  }
  c.check_position(laser - centre, ps.loc_of("laser", e.loc), "the laser");
  c.check_position(sensor - centre, ps.loc_of("sensor", e.loc), "the sensor");
}

void flatten_nlos(Context& c) {
  const CameraEntity& e = c.scene.camera;
  const ParamSet& ps = e.params;
  FlatScene& out = c.out;
  NlosCapture& nc = out.film.nlos;
  const CameraSettings::Nlos& g = out.camera.nlos;
  if (!out.lights.empty()) {
    const SourceLoc loc = !c.scene.lights.empty() ? c.scene.lights[0].loc
                          : !c.scene.area_lights.empty() ? c.scene.area_lights[0].loc
                                                         : e.loc;
    throw SceneError(loc, "Camera \"nlos\": the laser is the scene's only light; remove the LightSource and "
                          "AreaLightSource directives");
  }
  out.warnings.erase(std::remove_if(out.warnings.begin(), out.warnings.end(),
                                    [](const std::string& w) { return w.find("the scene has no lights") != std::string::npos; }),
                     out.warnings.end());
  // Tolerances from the scene's size: a grid point within tol of a triangle
  // is on it; first rays start eps off the wall.
  const double size = out.bounds_hi.x >= out.bounds_lo.x ? glm::length(out.bounds_hi - out.bounds_lo) : 1.0;
  const double tol = 1e-5 * std::max(size, 1e-2);
  const double eps = 1e-4 * std::max(size, 1e-2);
  const glm::dvec3 shift = c.origin_shift;

  // The relay wall: the planes of the triangles the grid points lie on, per
  // surface (a shape may hold the wall and hidden geometry alike: its
  // triangles off those planes are hidden).
  std::set<tof_uint> wall_surfaces;
  struct Plane {
    tof_uint surface;
    glm::dvec3 n;
    double d;
  };
  std::vector<Plane> planes;
  auto add_plane = [&](tof_uint surface, const glm::dvec3& n, const glm::dvec3& p) {
    for (const Plane& q : planes)
      if (q.surface == surface && std::fabs(glm::dot(q.n, n)) > 1.0 - 1e-6 &&
          std::fabs(glm::dot(q.n, p) - q.d) <= tol)
        return;
    if (planes.size() < 256) planes.push_back({surface, n, glm::dot(n, p)});
  };
  // A grid point on the scene: the triangle, its normal towards `device`.
  auto on_wall = [&](const glm::dvec3& p, const glm::dvec3& device, const char* param, const char* what, int i, int j,
                     SurfacePoint& sp) {
    sp = locate(out, p, tol);
    const glm::dvec3 w = p + shift;
    if (sp.tri < 0)
      throw SceneError(ps.loc_of(param, e.loc),
                       fmt::format("Camera \"nlos\": {} point ({}, {}) at ({:g}, {:g}, {:g}) lies on no triangle of the "
                                   "scene{}; every grid point must lie on the relay wall (a triangle mesh)",
                                   what, i, j, w.x, w.y, w.z,
                                   std::isfinite(sp.dist) ? fmt::format(" (the nearest is {:g} m away)", sp.dist) : ""));
    wall_surfaces.insert(out.tris[std::size_t(sp.tri)].surface);
    add_plane(out.tris[std::size_t(sp.tri)].surface, sp.n, sp.p);
    const glm::dvec3 to = device - p;
    if (glm::dot(sp.n, to) < 0.0) sp.n = -sp.n;
    if (!(glm::length(to) > 0.0) || std::fabs(glm::dot(sp.n, glm::normalize(to))) < 1e-3)
      throw SceneError(ps.loc_of(param, e.loc),
                       fmt::format("Camera \"nlos\": the {} does not see {} point ({}, {}) at ({:g}, {:g}, {:g}): it "
                                   "lies in the wall's plane",
                                   std::string(what) == "scan" ? "sensor" : "laser", what, i, j, w.x, w.y, w.z));
  };
  // The device legs are not traced: a grid point the device cannot see is
  // counted (one warning per device).
  int blocked[2] = {0, 0};
  glm::dvec3 first_block[2];
  auto check_leg = [&](int dev, const glm::dvec3& device, const glm::dvec3& p) {
    glm::dvec3 w;
    if (segment_blocked(out, device, p, 10.0 * eps, &w) >= 0 && blocked[dev]++ == 0) first_block[dev] = w + shift;
  };
  auto grid_point = [](const glm::dvec3& corner, const glm::dvec3& u, const glm::dvec3& v, int i, int j, int nx, int ny) {
    return corner + (double(i) + 0.5) / double(nx) * u + (double(j) + 0.5) / double(ny) * v;
  };

  std::vector<float> hd(NLOS_HEADER, 0.0f);
  hd[NLOS_SCAN] = float(nc.scan);
  hd[NLOS_SX] = float(nc.sx);
  hd[NLOS_SY] = float(nc.sy);
  hd[NLOS_LX] = float(nc.lx);
  hd[NLOS_LY] = float(nc.ly);
  hd[NLOS_EPS] = float(eps);
  // Sensor points: i + sx j.
  hd[NLOS_SENSORS] = float(hd.size());
  nc.sensor_grid.assign(std::size_t(nc.sx) * nc.sy * 3, 0.0);
  nc.sensor_normals = nc.sensor_grid;
  std::vector<float> sensors(std::size_t(nc.sx) * nc.sy * NLOS_SENSOR_FLOATS, 0.0f);
  for (int j = 0; j < nc.sy; ++j)
    for (int i = 0; i < nc.sx; ++i) {
      const glm::dvec3 p = grid_point(g.corner, g.u, g.v, i, j, nc.sx, nc.sy);
      SurfacePoint sp;
      on_wall(p, g.sensor, "wallcorner", "scan", i, j, sp);
      check_leg(0, g.sensor, sp.p);
      const glm::dvec3 ws = glm::normalize(g.sensor - p);
      const double back = eps / glm::dot(sp.n, ws);
      const glm::dvec3 o = p + back * ws;
      float* se = &sensors[(std::size_t(j) * nc.sx + i) * NLOS_SENSOR_FLOATS];
      se[0] = float(o.x), se[1] = float(o.y), se[2] = float(o.z);
      se[3] = float(-back + (nc.devicelegs ? glm::length(g.sensor - p) : 0.0));
      se[4] = float(-ws.x), se[5] = float(-ws.y), se[6] = float(-ws.z);
      const std::size_t q = (std::size_t(i) * nc.sy + j) * 3;
      for (int k = 0; k < 3; ++k) {
        nc.sensor_grid[q + k] = p[k] + shift[k];
        nc.sensor_normals[q + k] = sp.n[k];
      }
    }
  hd.insert(hd.end(), sensors.begin(), sensors.end());
  // Laser spots: l = li + lx lj.
  hd[NLOS_SPOTS] = float(hd.size());
  const int nl = nc.lx * nc.ly;
  nc.laser_grid.assign(std::size_t(nl) * 3, 0.0);
  nc.laser_normals = nc.laser_grid;
  std::vector<float> spots(std::size_t(nl) * NLOS_SPOT_FLOATS, 0.0f);
  for (int lj = 0; lj < nc.ly; ++lj)
    for (int li = 0; li < nc.lx; ++li) {
      glm::dvec3 p;
      const char* param = "wallcorner";
      if (nc.scan == NLOS_SCAN_SINGLE) {
        p = g.laserspot;
        param = "laserspot";
      } else if (nc.scan == NLOS_SCAN_CONFOCAL) {
        p = grid_point(g.corner, g.u, g.v, li, lj, nc.sx, nc.sy);
      } else {
        p = grid_point(g.lcorner, g.lu, g.lv, li, lj, nc.lx, nc.ly);
        if (ps.get_point3("laserwallcorner")) param = "laserwallcorner";
      }
      SurfacePoint sp;
      on_wall(p, g.laser, param, "laser", li, lj, sp);
      check_leg(1, g.laser, sp.p);
      const glm::dvec3 wl = glm::normalize(g.laser - p);
      const double t = eps / glm::dot(sp.n, wl);
      const glm::dvec3 o = p + t * wl;
      float* s = &spots[(std::size_t(lj) * nc.lx + li) * NLOS_SPOT_FLOATS];
      s[0] = float(p.x), s[1] = float(p.y), s[2] = float(p.z), s[3] = float(t);
      s[4] = float(o.x), s[5] = float(o.y), s[6] = float(o.z), s[7] = as_float_bits(PRIM_MAKE(PRIM_TRIANGLE, tof_uint(sp.tri)));
      s[8] = float(wl.x), s[9] = float(wl.y), s[10] = float(wl.z), s[11] = float(sp.b1);
      s[12] = float(sp.b2), s[13] = float(nc.devicelegs ? glm::length(g.laser - p) : 0.0);
      const std::size_t q = (std::size_t(li) * nc.ly + lj) * 3;
      for (int k = 0; k < 3; ++k) {
        nc.laser_grid[q + k] = p[k] + shift[k];
        nc.laser_normals[q + k] = sp.n[k];
      }
    }
  hd.insert(hd.end(), spots.begin(), spots.end());
  for (int dev = 0; dev < 2; ++dev)
    if (blocked[dev] > 0)
      out.warnings.push_back(fmt::format(
          "{}: warning: Camera \"nlos\": the {} does not see {} of its {} wall points (the first blocked at ({:g}, "
          "{:g}, {:g})); the device legs are not traced, so the capture takes them as seen",
          ps.loc_of(dev ? "laser" : "sensor", e.loc).str(), dev ? "laser" : "sensor", blocked[dev],
          dev ? nc.lx * nc.ly : nc.sx * nc.sy, first_block[dev].x, first_block[dev].y, first_block[dev].z));
  // The hidden geometry: every triangle off the relay wall's planes (a wall
  // shape's triangles on another plane are hidden: its surface is "mixed").
  std::vector<double> cdf;
  std::vector<tof_uint> refs;
  std::set<tof_uint> mixed_surfaces;
  double area = 0.0;
  for (std::size_t k = 0; k < out.tris.size(); ++k) {
    const TriIndex& t = out.tris[k];
    auto vtx = [&](tof_uint i) { return glm::dvec3(out.positions[i].x, out.positions[i].y, out.positions[i].z); };
    const glm::dvec3 a0 = vtx(t.v[0]), a1 = vtx(t.v[1]), a2 = vtx(t.v[2]);
    const glm::dvec3 cr = glm::cross(a1 - a0, a2 - a0);
    const double a = 0.5 * glm::length(cr);
    if (!(a > 0.0)) continue;
    if (wall_surfaces.count(t.surface)) {
      const glm::dvec3 n = cr / (2.0 * a);
      bool in_plane = planes.size() >= 256;  // too many planes to tell: the whole shape is wall
      for (const Plane& q : planes)
        if (q.surface == t.surface && std::fabs(glm::dot(q.n, n)) > 1.0 - 1e-6 &&
            std::fabs(glm::dot(q.n, a0) - q.d) <= tol && std::fabs(glm::dot(q.n, a1) - q.d) <= tol &&
            std::fabs(glm::dot(q.n, a2) - q.d) <= tol)
          in_plane = true;
      if (in_plane) continue;
      mixed_surfaces.insert(t.surface);
    }
    area += a;
    cdf.push_back(area);
    refs.push_back(PRIM_MAKE(PRIM_TRIANGLE, tof_uint(k)));
  }
  if (refs.size() >= (std::size_t(1) << 24)) {  // the table index travels as a float (common/nlos.cl)
    out.warnings.push_back(fmt::format("{}: warning: Camera \"nlos\": {} hidden triangles are too many to sample by "
                                       "area; the first bounce samples the wall's BSDF only",
                                       e.loc.str(), refs.size()));
    refs.clear();
  }
  hd[NLOS_HIDDEN_N] = float(refs.size());
  hd[NLOS_HIDDEN_CDF] = float(hd.size());
  hd[NLOS_HIDDEN_AREA] = float(area);
  hd[NLOS_ALPHA] = refs.empty() ? 0.0f : float(std::lround(nc.hidden_sampling * 1024.0));
  for (std::size_t k = 0; k < refs.size(); ++k) hd.push_back(k + 1 == refs.size() ? 1.0f : float(cdf[k] / area));
  for (tof_uint r : refs) hd.push_back(as_float_bits(r));
  hd[NLOS_SURF_HIDDEN] = float(hd.size());
  for (std::size_t k = 0; k < out.surfaces.size(); ++k)
    hd.push_back(mixed_surfaces.count(tof_uint(k)) ? 2.0f : wall_surfaces.count(tof_uint(k)) ? 0.0f : 1.0f);
  if (hd.size() + out.light_data.size() >= (std::size_t(1) << 24))
    throw SceneError(e.loc, "Camera \"nlos\": the scan's tables are too large (more than 2^24 floats)");
  // The laser: the scene's one light; its spectrum is the power, flat.
  Light l{};
  l.type = LIGHT_NLOS;
  l.spectrum = c.add_constant(nc.power);
  l.prim = 0;
  l.pos[0] = float(g.laser.x), l.pos[1] = float(g.laser.y), l.pos[2] = float(g.laser.z);
  l.power = float(nc.power);
  l.data = tof_uint(out.light_data.size());
  out.light_data.insert(out.light_data.end(), hd.begin(), hd.end());
  out.lights.push_back(l);
  out.light_cdf = {1.0f};
  out.stats.lights += 1;
}

}  // namespace tof::flatten_detail
