// Scene texts that several tests render, written once. The corner is the
// shipped scenes/corner/corner.pbrt with its settings as parameters and the
// room geometry inline (the mesh of geometry/room_geometry.pbrt without its
// 2e-6 jitter): a point light at the eye (2, 2, 2) with the manual's narrow
// red spectrum, three white Lambertian walls of 6 m meeting at the origin.
#pragma once

#include <sstream>
#include <string>

namespace tof_test {

// A length of the corner times `scale`, as scene text.
inline std::string corner_length(double v, double scale) {
  std::ostringstream o;
  o << v * scale;
  return o.str();
}

// The corner's world block (WorldBegin .. WorldEnd), every length times
// `scale` (units_test: the corner written in millimetres).
inline std::string corner_world(double scale = 1.0) {
  auto n = [&](double v) { return corner_length(v, scale); };
  const double walls[3][4][3] = {{{6, 0, 0}, {6, 6, 0}, {0, 6, 0}, {0, 0, 0}},
                                 {{0, 0, 6}, {0, 0, 0}, {0, 6, 0}, {0, 6, 6}},
                                 {{6, 0, 6}, {6, 0, 0}, {0, 0, 0}, {0, 0, 6}}};
  std::string s = "\nWorldBegin\nLightSource \"point\" \"point from\" [" + n(2) + " " + n(2) + " " + n(2) +
                  "]\n  \"spectrum I\" [620 0 630 .5 632 1 634 .5 644 0] \"spectrum scale\" [400 20 1000 20]\n"
                  "Material \"matte\" \"spectrum Kd\" [400 1 1000 1]\n";
  for (const auto& w : walls) {
    s += "Shape \"trianglemesh\" \"point P\" [";
    for (int k = 0; k < 4; ++k) s += (k ? " " : "") + n(w[k][0]) + " " + n(w[k][1]) + " " + n(w[k][2]);
    s += "]  \"integer indices\" [0 1 2 0 2 3]\n";
  }
  return s + "WorldEnd\n";
}

// The corner with an xres x yres film: `film` (the Film directive without
// its resolution), `integrator` and `sampler` directives; lengths times `scale`.
inline std::string corner_scene_xy(const std::string& film, const std::string& sampler, const std::string& integrator,
                                   int xres, int yres, double scale = 1.0) {
  auto n = [&](double v) { return corner_length(v, scale); };
  return "LookAt " + n(2) + " " + n(2) + " " + n(2) + " 0 " + n(0.5) + " " + n(1) +
         " 0 0 1\nCamera \"perspective\" \"float fov\" [60]\n" + film + " \"integer xresolution\" [" +
         std::to_string(xres) + "] \"integer yresolution\" [" + std::to_string(yres) + "]\n" + integrator + "\n" +
         sampler + corner_world(scale);
}

// The same with a res x res film.
inline std::string corner_scene(const std::string& film, const std::string& sampler,
                                const std::string& integrator = "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]",
                                int res = 100, double scale = 1.0) {
  return corner_scene_xy(film, sampler, integrator, res, res, scale);
}

// Two walls of the corner (camera as the corner's) with a point light at the
// eye, a spherical area light under the ceiling and a glass sphere: a delta
// light and an emitter, quadrics and triangles, specular chains.
inline const char* const kRoomWorld = R"(
WorldBegin
LightSource "point" "point from" [2 2 2] "rgb I" [3 3 3]
AttributeBegin
  AreaLightSource "diffuse" "rgb L" [2 2 2]
  Translate 3 3 4
  Shape "sphere" "float radius" [0.3]
AttributeEnd
Material "matte" "rgb Kd" [0.7 0.7 0.7]
Shape "trianglemesh" "point P" [6 0 0 6 6 0 0 6 0 0 0 0]  "integer indices" [0 1 2 0 2 3]
Shape "trianglemesh" "point P" [0 0 6 0 0 0 0 6 0 0 6 6]  "integer indices" [0 1 2 0 2 3]
Material "glass"
Translate 1 1 0.5
Shape "sphere" "float radius" [0.4]
WorldEnd
)";

}  // namespace tof_test
