// What the rendering tests share on top of cli_support.h: render a scene
// text with the binary and read its L channel, and the -D options a scene's
// features compile in.
#pragma once

#include "cli_support.h"
#include "film/exr_writer.h"
#include "flatten/flat_scene.h"
#include "scene/scene.h"

#include <string>
#include <vector>

namespace tof_test {

// Renders `scene` (written to dir/name.pbrt) and returns channel L of the image.
inline std::vector<float> render_L(const TempDir& dir, const std::string& name, const std::string& scene,
                                   const std::string& extra = "") {
  std::string sp = dir.write(name + ".pbrt", scene), out = dir.file(name + ".exr");
  Run r = run_tof("--quiet " + extra + " --outfile '" + out + "' '" + sp + "'");
  REQUIRE_MESSAGE(r.code == 0, "toftracer failed on ", name, ":\n", r.out);
  tof::ExrImage im = tof::read_exr(out);
  for (auto& c : im.channels)
    if (c.name == "L") return c.data;
  FAIL("no L channel");
  return {};
}

// The -D options the kernels of scene `text` are built with, space-separated.
inline std::string feature_defines(const std::string& text) {
  auto scene = tof::parse_scene_string(text, "t.pbrt");
  auto flat_scene = tof::flatten_scene(scene, tof::FlattenOptions{});
  std::string all;
  for (const auto& d : flat_scene.features.defines()) all += d + " ";
  return all;
}

}  // namespace tof_test
