// `toftracer --check` and the command line: summaries of the reference scenes,
// exit codes, error text. Reads ../shared/reference/corner (allowed for this
// test by the issue); skips when it is absent.
#include <doctest/doctest.h>

#include "cli_support.h"
#include "scene_texts.h"

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;

namespace {
using tof_test::has;
using Result = tof_test::Run;
inline Result run(const std::string& args) { return tof_test::run_tof(args); }
fs::path ref_dir() { return fs::path(TOF_SHARED_DIR) / "reference" / "corner"; }
}  // namespace

TEST_CASE("check: corner.pbrt has 6 triangles (12 vertices), 1 point light and 1 uber material") {
  if (!fs::exists(ref_dir() / "corner.pbrt")) {
    MESSAGE("reference scenes not found; skipped");
    return;
  }
  auto r = run("--check " + (ref_dir() / "corner.pbrt").string());
  INFO(r.out);
  CHECK(r.code == 0);
  // The mesh in geometry/room_geometry.pbrt: 12 points, 18 indices.
  CHECK(has(r.out, "shapes      1 (6 triangles, 12 vertices"));
  CHECK(has(r.out, "lights      1 (1 point"));
  CHECK(has(r.out, "materials   1 [uber]"));
  CHECK(has(r.out, "film        histogram"));
  CHECK(has(r.out, "\"float binsize\" [0.01]"));
  CHECK(has(r.out, "sampler     subrange"));
  CHECK(has(r.out, "integrator  tofpath"));
  CHECK(has(r.out, "renderer    sampler"));
  CHECK(has(r.out, "pixels      1 sampled of 100x100, 8192 samples each"));
  CHECK(has(r.out, "pbrt-v2 syntax, 2 files"));
}

TEST_CASE("check: the three pbrt-v3 variants of the corner are accepted with their films") {
  if (!fs::exists(ref_dir())) {
    MESSAGE("reference scenes not found; skipped");
    return;
  }
  struct Case {
    const char* file;
    const char* film;
    const char* integrator;
  } cases[] = {{"tof_corner_path_v3.pbrt", "film        histogram", "integrator  pathtof"},
               {"tof_corner_groundtruth_v3.pbrt", "film        groundtruth", "integrator  directtof"},
               {"tof_corner_signal_v3.pbrt", "film        signal", "integrator  bdpttof"}};
  for (const auto& c : cases) {
    auto r = run("--check " + (ref_dir() / c.file).string());
    INFO(c.file, "\n", r.out);
    CHECK(r.code == 0);
    CHECK(has(r.out, "pbrt-v3 syntax"));
    CHECK(has(r.out, c.film));
    CHECK(has(r.out, c.integrator));
    CHECK(has(r.out, "shapes      1 (6 triangles, 12 vertices"));
    CHECK(has(r.out, "lights      1 (1 point"));
    CHECK(has(r.out, "materials   1 [uber]"));
  }
}

TEST_CASE("check: the shipped corner scene checks and names its output") {
  auto r = run("--check " + std::string(TOF_SOURCE_DIR) + "/scenes/corner/corner.pbrt");
  INFO(r.out);
  CHECK(r.code == 0);
  CHECK(has(r.out, "output      histogram film -> corner.txt"));
  CHECK(has(r.out, "materials   1 [matte]"));
}

TEST_CASE("cli: tofbipath checks and renders (bidirectional), never substituting another integrator") {
  // A folder of this process's own: checkouts running the suite at once do not share it.
  tof_test::TempDir tmp("cli_bipath");
  const fs::path dir = tmp.path;
  std::ofstream(dir / "s.pbrt") << "Film \"histogram\" \"string filename\" [\"" << (dir / "o.txt").string()
                                << "\"]\nSurfaceIntegrator \"tofbipath\"\nWorldBegin\nWorldEnd\n";
  auto c = run("--check " + (dir / "s.pbrt").string());
  CHECK(c.code == 0);
  CHECK_FALSE(has(c.out, "not available"));
  CHECK(has(c.out, "light       bidirectional: paths of up to 5 surface vertices"));
  CHECK_FALSE(has(c.out, "--schedule"));
  // --schedule is for the unidirectional kernels: a note, not a silent no-op.
  auto s = run("--check --schedule lanes " + (dir / "s.pbrt").string());
  CHECK(s.code == 0);
  CHECK(has(s.out, "note: --schedule lanes is for tofpath and tofdirect"));
  auto r = run("--quiet " + (dir / "s.pbrt").string());
  INFO(r.out);
  CHECK(r.code == 0);
  CHECK(fs::exists(dir / "o.txt"));
}

TEST_CASE("cli: bad options exit with 2, --version and --help with 0") {
  CHECK(run("--version").code == 0);
  CHECK(has(run("--version").out, "toftracer "));
  CHECK(run("--help").code == 0);
  CHECK(run("--spp -3 x.pbrt").code == 2);
  CHECK(run("").code == 2);
  auto r = run("/nonexistent/scene.pbrt");
  CHECK(r.code == 2);
}

TEST_CASE("cli: --list-devices shows the CPU device") {
  auto r = run("--list-devices");
  INFO(r.out);
  CHECK(r.code == 0);
  CHECK(has(r.out, "0: "));
  CHECK(has(r.out, "CPU"));
}

TEST_CASE("cli: an unwritable output path fails before rendering") {
  tof_test::TempDir tmp("cli_unwritable");
  const fs::path dir = tmp.path;
  std::ofstream(dir / "s.pbrt") << "Film \"histogram\" \"string filename\" [\"/nonexistent-dir/o.txt\"]\n"
                                   "SurfaceIntegrator \"tofpath\"\nWorldBegin\nWorldEnd\n";
  auto r = run("--quiet " + (dir / "s.pbrt").string());
  INFO(r.out);
  CHECK(r.code != 0);
  CHECK(has(r.out, "s.pbrt:1:"));
  CHECK(has(r.out, "cannot write the output \"/nonexistent-dir/o.txt\""));
  CHECK_FALSE(has(r.out, "Rendering"));
}

TEST_CASE("check: other estimators of the steady image run as path tracing with a warning; other quantities are errors") {
  tof_test::TempDir dir("estimators");
  auto scene = [&](const std::string& name, const std::string& head) {
    return dir.write(name, head + "\nWorldBegin\nLightSource \"point\" \"point from\" [0 0 0]\n"
                                  "Shape \"sphere\" \"float radius\" [2]\nWorldEnd\n");
  };
  for (const char* integ : {"Integrator \"sppm\" \"integer numiterations\" 256 \"float radius\" .25",
                            "Integrator \"bdpt\" \"integer maxdepth\" [7]", "Integrator \"mlt\" \"integer mutationsperpixel\" 4",
                            "SurfaceIntegrator \"photonmap\" \"integer causticphotons\" [1000]"}) {
    auto r = run("--check --strict " + scene("e.pbrt", integ));
    INFO(integ, r.out);
    CHECK(r.code == 0);
    CHECK(has(r.out, "is rendered with \"path\""));
    CHECK(has(r.out, "light       sampled at up to"));
  }
  auto m = run("--check " + scene("m.pbrt", "Renderer \"metropolis\" \"integer samplesperpixel\" [128]"));
  INFO(m.out);
  CHECK(m.code == 0);
  CHECK(has(m.out, "renderer \"metropolis\" is rendered with \"sampler\""));
  auto ao = run("--check " + scene("ao.pbrt", "Integrator \"ambientocclusion\""));
  INFO(ao.out);
  CHECK(ao.code == 2);
  CHECK(has(ao.out, "ao.pbrt:1:1: error: integrator \"ambientocclusion\" is not supported"));
}

TEST_CASE("cli: several scenes in one process give each scene's own bytes; outputs they share and bad scenes fail") {
  tof_test::TempDir dir("multi");
  // A and C: the same histogram scene (C's output elsewhere), B an image
  // film with the sobol sampler: another program, so the kept programs are
  // looked up by their options.
  const std::string sampler = "Sampler \"random\" \"integer pixelsamples\" [8]";
  auto hist = [&](const std::string& out) {
    return tof_test::corner_scene("Film \"histogram\" \"string filename\" [\"" + dir.file(out) +
                            "\"] \"float range\" [12] \"float binsize\" [0.1]",
                        sampler, "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]", 16);
  };
  const std::string a = dir.write("a.pbrt", hist("a.txt")), c = dir.write("c.pbrt", hist("c.txt"));
  const std::string b = dir.write(
      "b.pbrt", tof_test::corner_scene("Film \"image\" \"string filename\" [\"" + dir.file("b.exr") + "\"]",
                             "Sampler \"sobol\" \"integer pixelsamples\" [8]",
                             "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]", 16));
  auto r = run("--quiet --seed 5 " + a + " " + b + " " + c);
  INFO(r.out);
  REQUIRE(r.code == 0);
  const std::string ma = tof_test::slurp(dir.file("a.txt")), mb = tof_test::slurp(dir.file("b.exr")),
                    mc = tof_test::slurp(dir.file("c.txt"));
  REQUIRE(ma.size() > 16 * 16 * 120);
  CHECK((ma == mc));  // the same scene and seed, its program kept from the first
  // Each against a process of its own.
  REQUIRE(run("--quiet --seed 5 --outfile " + dir.file("a1.txt") + " " + a).code == 0);
  REQUIRE(run("--quiet --seed 5 --outfile " + dir.file("b1.exr") + " " + b).code == 0);
  CHECK((ma == tof_test::slurp(dir.file("a1.txt"))));
  CHECK((mb == tof_test::slurp(dir.file("b1.exr"))));

  // --outfile once per scene, in the scenes' order (the batch tool's form):
  // the same bytes as the films' own names; any other count is refused, and
  // so is one output named twice, before anything renders.
  const std::string x = dir.file("x.txt"), y = dir.file("y.exr"), z = dir.file("z.txt");
  auto w = run("--quiet --seed 5 --outfile " + x + " --outfile " + y + " --outfile " + z + " " + a + " " + b + " " + c);
  INFO(w.out);
  REQUIRE(w.code == 0);
  CHECK((tof_test::slurp(x) == ma));
  CHECK((tof_test::slurp(y) == mb));
  CHECK((tof_test::slurp(z) == mc));
  fs::remove(x);
  auto o = run("--quiet --outfile " + x + " " + a + " " + c);
  CHECK(o.code == 2);
  CHECK(has(o.out, "--outfile is given once for 2 scene files"));
  auto o2 = run("--quiet --outfile " + x + " --outfile " + x + " " + a + " " + c);
  CHECK(o2.code == 2);
  CHECK(has(o2.out, "is given for " + a + " and for " + c));
  CHECK(!fs::exists(x));
  // An unwritable --outfile of a later scene fails before the first renders.
  fs::remove(dir.file("a.txt"));
  auto o4 = run("--quiet --outfile " + dir.file("a.txt") + " --outfile /nonexistent-dir/c.txt " + a + " " + c);
  CHECK(o4.code != 0);
  CHECK(has(o4.out, "cannot write the output \"/nonexistent-dir/c.txt\" (--outfile of " + c + ")"));
  CHECK(!fs::exists(dir.file("a.txt")));
  // Options that name one render take one scene.
  auto o3 = run("--quiet --samples 0:4 --outfile " + dir.file("p.tofpart") + " --outfile " + dir.file("q.tofpart") +
                " " + a + " " + c);
  CHECK(o3.code == 2);
  CHECK(has(o3.out, "--samples takes one scene file (got 2)"));
  CHECK(run("--check " + a + " " + c).code == 2);
  // Two scenes writing one file: the second is refused before it renders.
  auto d = run("--quiet " + a + " " + a);
  CHECK(d.code == 2);
  CHECK(has(d.out, "which " + a + " wrote before in this run"));
  // A bad scene stops the run with its file:line:col; the scenes before it are written.
  fs::remove(dir.file("a.txt"));
  const std::string bad = dir.write("bad.pbrt", "Film \"histogram\"\nShape \"nosuchshape\"\n");
  auto e = run("--quiet --seed 5 " + a + " " + bad + " " + c);
  INFO(e.out);
  CHECK(e.code == 2);
  CHECK(has(e.out, "bad.pbrt:2:"));
  CHECK((tof_test::slurp(dir.file("a.txt")) == ma));
}
