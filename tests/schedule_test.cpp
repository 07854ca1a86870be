// The two tofpath schedules (--schedule; host/render/render.cpp PathBackend):
// the wavefront (a kernel per stage and depth, queues between them: what
// GPUs run) and the fused kernel (kernels/stages/trace_paths.cl, one
// work-item per path through every depth: what CPUs run) call the same
// device functions with the same random numbers, and the fused kernel's
// single-ray traversal finds bit for bit the hits of the wavefront's
// packets, so every output must be the same bytes, and the same number of
// rays must be traced. CI has no GPU: this is where the GPUs' schedule is
// checked against the one CPUs render with. Also --profile's table for both.
#include "cli_support.h"
#include "scene_texts.h"

#include <map>
#include <regex>
#include <sstream>

using namespace tof_test;

namespace {

// "N rays" from the statistics line.
std::string rays(const std::string& out) {
  std::smatch m;
  REQUIRE_MESSAGE(std::regex_search(out, m, std::regex("samples, ([0-9]+) rays")), out);
  return m[1];
}

// Renders `scene` with both schedules; checks the outputs are identical and
// returns the output's size.
std::size_t check_schedules(const TempDir& dir, const std::string& name, const std::string& scene,
                            const std::string& ext, const std::string& args = "") {
  const std::string sc = dir.write(name + ".pbrt", scene);
  std::string ref, ref_rays;
  for (const std::string& how : {std::string("wavefront"), std::string("fused")}) {
    const std::string out = dir.file(name + "_" + how + "." + ext);
    Run r = run_tof("--seed 4 --schedule " + how + " " + args + " --outfile " + out + " " + sc);
    INFO(name << " " << how << ": " << r.out);
    REQUIRE(r.code == 0);
    if (how == "wavefront") {
      ref = slurp(out);
      ref_rays = rays(r.out);
      REQUIRE(ref.size() > 0);
    } else {
      CHECK(slurp(out) == ref);
      CHECK(rays(r.out) == ref_rays);
    }
  }
  return ref.size();
}


// The room of tests/scene_texts.h with a 12 x 10 film.
std::string room(const std::string& film, const std::string& integrator) {
  return "LookAt 2 2 2 0 0.5 1 0 0 1\nCamera \"perspective\" \"float fov\" [60]\n" + film +
         " \"integer xresolution\" [12] \"integer yresolution\" [10]\n" + integrator +
         "\nSampler \"random\" \"integer pixelsamples\" [32]\n" + kRoomWorld;
}

}  // namespace

TEST_CASE("the corner: the fused kernel renders the wavefront's histogram byte for byte") {
  TempDir dir("schedule_corner");
  const std::string hist = "Film \"histogram\" \"float range\" [20] \"float binsize\" [0.1]";
  CHECK(check_schedules(dir, "corner", corner_scene(hist, "Sampler \"random\" \"integer pixelsamples\" [64]",
                                                    "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]", 12),
                        "txt") > 10000);
  // The sobol sampler (every bounce dimension from the padded sequence) and
  // small batches (several batches a tile).
  CHECK(check_schedules(dir, "corner_sobol", corner_scene(hist, "Sampler \"sobol\" \"integer pixelsamples\" [64]",
                                                          "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]", 12),
                        "txt", "--batch-paths 2000") > 10000);
}

TEST_CASE("two lights, an emitter, specular chains, tofdirect, the image and groundtruth films: the same bytes either way") {
  TempDir dir("schedule_room");
  const std::string path = "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [6]";
  check_schedules(dir, "room_hist", room("Film \"histogram\" \"float range\" [30] \"float binsize\" [0.1]", path),
                  "txt");
  check_schedules(dir, "room_image", room("Film \"image\"", path), "exr");
  check_schedules(dir, "room_direct",
                  room("Film \"histogram\" \"float range\" [30] \"float binsize\" [0.1]",
                       "SurfaceIntegrator \"tofdirect\" \"integer maxdepth\" [4]"),
                  "txt");
  check_schedules(dir, "room_gt", room("Film \"groundtruth\"", path), "txt");
  check_schedules(dir, "room_signal",
                  room("Film \"signal\" \"float frequencies\" [2e7] \"float phases\" [0 1.5708]", path), "txt");
}

// --profile's table (stdout): a row per stage with its seconds. Structure
// only (no timing is asserted): each schedule's stages are there, and the
// kernels' sum is the sum of the stage rows.
TEST_CASE("--profile lists the stages of either schedule") {
  TempDir dir("schedule_profile");
  const std::string sc = dir.write(
      "c.pbrt", corner_scene("Film \"histogram\" \"float range\" [20] \"float binsize\" [0.1]",
                             "Sampler \"random\" \"integer pixelsamples\" [8]",
                             "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]", 12));
  const std::vector<std::string> wavefront = {"generate", "intersect", "shade", "shadow", "advance", "reduce"};
  const std::vector<std::string> fused = {"trace_paths", "reduce"};
  for (const std::string& how : {std::string("wavefront"), std::string("fused")}) {
    Run r = run_command(std::string(TOF_BINARY) + " --quiet --profile --schedule " + how + " --outfile " +
                        dir.file(how + ".txt") + " " + sc + " 2>/dev/null");
    INFO(how << ":\n" << r.out);
    REQUIRE(r.code == 0);
    std::map<std::string, double> rows;
    std::istringstream in(r.out);
    std::string line;
    const std::regex re("^(.+?) +([0-9.]+) s +([0-9.]+) %.*");
    while (std::getline(in, line)) {
      std::smatch m;
      if (std::regex_match(line, m, re)) rows[m[1]] = std::stod(m[2]);
    }
    const auto& stages = how == "wavefront" ? wavefront : fused;
    double sum = 0.0;
    for (const auto& s : stages) {
      REQUIRE_MESSAGE(rows.count(s) == 1, s);
      sum += rows[s];
    }
    for (const char* s : {"start-up", "kernels (sum)", "host output", "output wait", "outside kernels", "wall"})
      CHECK_MESSAGE(rows.count(s) == 1, std::string(s));
    CHECK(rows.count(how == "wavefront" ? "trace_paths" : "shade") == 0);
    CHECK(rows["kernels (sum)"] == doctest::Approx(sum).epsilon(0.01).scale(1.0));
    CHECK(rows["outside kernels"] + rows["kernels (sum)"] == doctest::Approx(rows["wall"]).epsilon(0.01));
    CHECK(rows["start-up"] < rows["wall"]);
  }
}
