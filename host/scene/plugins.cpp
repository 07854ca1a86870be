// The plugin names each directive accepts: pbrt-v2's and pbrt-v3's own plus the
// time-of-flight extensions the manual documents. The parser rejects any other
// name with a message that lists these, so a typo never renders silently.
#include "scene/scene.h"

#include <map>

namespace tof {

const std::vector<std::string>& known_plugins(std::string_view directive) {
  static const std::map<std::string, std::vector<std::string>, std::less<>> table = {
      {"Renderer", {"sampler", "groundtruth", "metropolis", "surfacepoints", "createprobes",
                    "aggregatetest"}},
      // "rgb" is what pbrt-v3 ports (and v4's "gbuffer" after conversion) name an image film.
      {"Film", {"image", "histogram", "signal", "groundtruth", "rgb", "cwtof", "gated"}},
      {"SurfaceIntegrator",
       {"tofdirect", "tofpath", "tofbipath", "directlighting", "path", "whitted", "photonmap",
        "irradiancecache", "igi", "dipolesubsurface", "ambientocclusion", "diffuseprt",
        "glossyprt", "useprobes"}},
      {"Integrator", {"pathtof", "directtof", "bdpttof", "path", "directlighting", "whitted", "bdpt",
                      "mlt", "sppm", "volpath", "ambientocclusion"}},
      {"VolumeIntegrator", {"emission", "single"}},
      {"Sampler", {"subrange", "random", "stratified", "lowdiscrepancy", "02sequence", "halton",
                   "sobol", "bestcandidate", "adaptive", "maxmindist", "zerotwosequence"}},
      {"Shape", {"trianglemesh", "plymesh", "loopsubdiv", "heightfield", "nurbs", "sphere", "disk",
                 "cylinder", "cone", "paraboloid", "hyperboloid", "bilinearmesh", "curve"}},
      {"Camera", {"perspective", "orthographic", "environment", "realistic", "nlos"}},
      {"LightSource", {"point", "spot", "distant", "goniometric", "projection", "infinite"}},
      {"AreaLightSource", {"diffuse", "area"}},
      {"Material", {"matte", "plastic", "uber", "mirror", "glass", "metal", "substrate",
                    "translucent", "mix", "measured", "subsurface", "kdsubsurface", "shinymetal",
                    "fourier", "disney", "hair", "none", ""}},
      {"Texture", {"constant", "scale", "mix", "imagemap", "checkerboard", "uv", "bilerp", "dots",
                   "fbm", "wrinkled", "marble", "windy", "ptex", "directionmix"}},
      {"PixelFilter", {"box", "gaussian", "mitchell", "triangle", "sinc"}},
      {"Accelerator", {"bvh", "kdtree", "grid", "bruteforce"}},
      {"Volume", {"homogeneous", "exponential", "volumegrid"}},
      {"MakeNamedMedium", {"homogeneous", "heterogeneous"}},
  };
  static const std::vector<std::string> none;
  // MakeNamedMaterial's "string type" names a Material.
  auto it = table.find(directive == "MakeNamedMaterial" ? std::string_view("Material") : directive);
  if (it == table.end()) return none;
  return it->second;
}

}  // namespace tof
