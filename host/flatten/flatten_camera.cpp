// Cameras, pbrt-v2 conventions: the CTM at Camera is world-to-camera; fov
// spans the shorter image axis; the screen window defaults to [-ratio, ratio]
// along the longer one. The world is recentred on the camera (in double, before
// anything becomes float) so scenes far from the origin keep their precision.
//
// | type  | name            | default        | meaning                         |
// | float | fov             | 90             | degrees, shorter image axis     |
// | float | halffov         | -              | v2: fov = 2 * halffov           |
// | float | lensradius      | 0              | thin lens (depth of field)      |
// | float | focaldistance   | 1e6            | thin lens                       |
// | float | frameaspectratio| xres / yres    |                                 |
// | float[4] | screenwindow | see above      | xmin xmax ymin ymax             |
#include "flatten/flat_scene.h"

#include <fmt/format.h>

#include <cmath>

namespace tof::flatten_detail {

void flatten_camera(Context& c) {
  const CameraEntity& e = c.scene.camera;
  CameraSettings& cam = c.out.camera;
  std::string type = e.type.empty() ? "perspective" : e.type;
  cam.type_name = type;
  const ParamSet& ps = e.params;
  if (type == "nlos") {
    flatten_nlos_camera(c);
    return;
  }
  if (type == "perspective") cam.type = CAM_PERSPECTIVE;
  else if (type == "orthographic") cam.type = CAM_ORTHOGRAPHIC;
  else
    throw SceneError(e.loc, fmt::format("camera \"{}\" is not supported; supported: perspective, orthographic, nlos", type));
  const FilmSettings& f = c.out.film;
  double frame = ps.get_float("frameaspectratio", double(f.xres) / double(f.yres));
  if (!(frame > 0.0)) throw SceneError(ps.loc_of("frameaspectratio", e.loc), "\"frameaspectratio\" must be > 0");
  if (frame > 1.0) {
    cam.screen[0] = -frame; cam.screen[1] = frame; cam.screen[2] = -1.0; cam.screen[3] = 1.0;
  } else {
    cam.screen[0] = -1.0; cam.screen[1] = 1.0; cam.screen[2] = -1.0 / frame; cam.screen[3] = 1.0 / frame;
  }
  auto sw = ps.get_floats("screenwindow");
  if (!sw.empty()) {
    if (sw.size() != 4) throw SceneError(ps.loc_of("screenwindow", e.loc), "\"screenwindow\" takes 4 values: xmin xmax ymin ymax");
    for (int i = 0; i < 4; ++i) cam.screen[i] = sw[i];
    // A flipped window mirrors the image (pbrt allows it); an empty one sees nothing.
    if (sw[0] == sw[1] || sw[2] == sw[3])
      throw SceneError(ps.loc_of("screenwindow", e.loc),
                       fmt::format("\"screenwindow\" [{} {} {} {}] is empty: xmin = xmax or ymin = ymax", sw[0], sw[1], sw[2], sw[3]));
  }
  // A crop window narrows the screen window to the cropped part of the film.
  ps.get_float("shutteropen", 0.0);
  ps.get_float("shutterclose", 1.0);
  cam.lens_radius = ps.get_float("lensradius", 0.0);
  cam.focal_distance = ps.get_float("focaldistance", 1e6);
  if (cam.lens_radius < 0.0) throw SceneError(ps.loc_of("lensradius", e.loc), "\"lensradius\" must be >= 0");
  if (!(cam.focal_distance > 0.0)) throw SceneError(ps.loc_of("focaldistance", e.loc), "\"focaldistance\" must be > 0");
  if (cam.type == CAM_PERSPECTIVE) {
    cam.fov_deg = ps.get_float("fov", 90.0);
    double half = ps.get_float("halffov", -1.0);
    if (half > 0.0) cam.fov_deg = 2.0 * half;
    if (!(cam.fov_deg > 0.0 && cam.fov_deg < 180.0))
      throw SceneError(ps.loc_of("fov", e.loc), fmt::format("\"fov\" must be in (0, 180) degrees (got {})", cam.fov_deg));
  }
  glm::dvec3 pos = glm::dvec3(e.camera_to_world[3]);
  cam.position = pos;
  c.origin_shift = pos;
  glm::dmat4 shifted = e.camera_to_world;
  shifted[3] = glm::dvec4(pos - c.origin_shift, 1.0);
  for (int col = 0; col < 3; ++col)
    for (int r = 0; r < 3; ++r)
      if (!(std::fabs(shifted[col][r]) <= kMaxCoordinate))
        throw SceneError(e.loc, "the camera transform's inverse is past the float range (a near-singular Scale before Camera?)");
  cam.camera_to_world = shifted;
}

}  // namespace tof::flatten_detail
