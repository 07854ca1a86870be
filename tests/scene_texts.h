// Scene texts that several tests render, written once. The corner is the
// shipped scenes/corner/corner.pbrt with its settings as parameters and the
// room geometry inline (the mesh of geometry/room_geometry.pbrt without its
// 2e-6 jitter): a point light at the eye (2, 2, 2) with the manual's narrow
// red spectrum, three white Lambertian walls of 6 m meeting at the origin.
#pragma once

#include <string>

namespace tof_test {

// The corner's world block (WorldBegin .. WorldEnd).
inline std::string corner_world() {
  return R"(
WorldBegin
LightSource "point" "point from" [2 2 2]
  "spectrum I" [620 0 630 .5 632 1 634 .5 644 0] "spectrum scale" [400 20 1000 20]
Material "matte" "spectrum Kd" [400 1 1000 1]
Shape "trianglemesh" "point P" [6 0 0 6 6 0 0 6 0 0 0 0]  "integer indices" [0 1 2 0 2 3]
Shape "trianglemesh" "point P" [0 0 6 0 0 0 0 6 0 0 6 6]  "integer indices" [0 1 2 0 2 3]
Shape "trianglemesh" "point P" [6 0 6 6 0 0 0 0 0 0 0 6]  "integer indices" [0 1 2 0 2 3]
WorldEnd
)";
}

// The corner with `film` (the Film directive without its resolution), a
// res x res film, `integrator` and `sampler` directives.
inline std::string corner_scene(const std::string& film, const std::string& sampler,
                                const std::string& integrator = "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]",
                                int res = 100) {
  return "LookAt 2 2 2 0 0.5 1 0 0 1\nCamera \"perspective\" \"float fov\" [60]\n" + film +
         " \"integer xresolution\" [" + std::to_string(res) + "] \"integer yresolution\" [" + std::to_string(res) +
         "]\n" + integrator + "\n" + sampler + corner_world();
}

// The corner with an xres x yres film (tof_memory_test's large films).
inline std::string corner_scene_xy(const std::string& film, const std::string& sampler, const std::string& integrator,
                                   int xres, int yres) {
  return "LookAt 2 2 2 0 0.5 1 0 0 1\nCamera \"perspective\" \"float fov\" [60]\n" + film +
         " \"integer xresolution\" [" + std::to_string(xres) + "] \"integer yresolution\" [" + std::to_string(yres) +
         "]\n" + integrator + "\n" + sampler + corner_world();
}

}  // namespace tof_test
