// Issue 13, hostile input: values past float range, integer products that
// overflow, degenerate and negative inputs, bad options, interrupted renders,
// non-regular outputs, long file names, parameter-parsing cost, gzip bombs
// and memory bounds. Every case is one the hostile-input review found
// rendering a silent wrong result (exit 0) or failing badly; each now ends in
// a clear message at its file:line:col (exit 2) or in a correct result.
#include "film/cwtof.h"
#include "flatten/flat_scene.h"
#include "scene/scene.h"

#include "cli_support.h"

#include <doctest/doctest.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/types.h>
#include <zlib.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

using namespace tof_test;

namespace {

std::string fmt_num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// The corner-like scene skeleton: a camera at the origin looking down +z, one
// quad at z = 2 and a point light; `film`, `world` and `light` replace parts.
std::string scene_text(const std::string& film, const std::string& world,
                       const std::string& light = "LightSource \"point\" \"point from\" [0 0 1] \"spectrum I\" [400 1 1000 1]\n",
                       const std::string& options = "") {
  return "LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [40]\n" + film +
         "Sampler \"random\" \"integer pixelsamples\" [4]\nSurfaceIntegrator \"tofpath\" \"integer maxdepth\" [1]\n" +
         options + "WorldBegin\n" + light + world + "WorldEnd\n";
}
const char* kFilm = "Film \"histogram\" \"integer xresolution\" [4] \"integer yresolution\" [4] \"float range\" [10] \"float binsize\" [0.5]\n";
const char* kQuad =
    "Shape \"trianglemesh\" \"point P\" [-1 -1 2  1 -1 2  1 1 2  -1 1 2] \"integer indices\" [0 1 2 0 2 3]\n";

// Parses and flattens; returns the SceneError's message ("" if none).
std::string error_of(const std::string& text) {
  try {
    auto sd = tof::parse_scene_string(text, "s.pbrt");
    tof::flatten_scene(sd, tof::FlattenOptions{});
  } catch (const tof::SceneError& e) {
    return e.what();
  }
  return "";
}

// Checks that `text` is refused with `what` at line:col of s.pbrt.
void refused(const std::string& text, const std::string& where, const std::string& what) {
  std::string e = error_of(text);
  INFO("scene:\n" << text << "\nerror: " << e);
  CHECK(has(e, "s.pbrt:" + where + ": error: "));
  CHECK(has(e, what));
}

}  // namespace

TEST_CASE("1: numbers past float range, or below it, are refused where they are written") {
  // Each of these rendered inf bins, all-zero output or a pixel line without bins.
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"spectrum I\" [400 1e39 1000 1e39]\n"), "7:39",
          "number \"1e39\" is past the float range");
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"point from\" [1e39 2 2]\n"), "7:35", "past the float range");
  refused(scene_text(kFilm, "Material \"matte\" \"rgb Kd\" [1e39 1 1]\n" + std::string(kQuad)), "8:28", "past the float range");
  refused(scene_text(kFilm, "Translate 1e39 0 0\n" + std::string(kQuad)), "8:11", "past the float range");
  refused(scene_text(kFilm, "Shape \"trianglemesh\" \"point P\" [0 0 1e39 1 0 2 0 1 2] \"integer indices\" [0 1 2]\n"),
          "8:37", "past the float range");
  refused(scene_text("Film \"histogram\" \"float binsize\" [1e39]\n", kQuad), "3:35", "past the float range");
  // Tiny: 1e-46 is 0 in float, and 0 is refused for both.
  refused(scene_text("Film \"histogram\" \"float range\" [1e-46]\n", kQuad), "3:33", "below the float range");
  refused("Camera \"perspective\" \"float fov\" [1e-46]\nWorldBegin\nWorldEnd\n", "1:35", "below the float range");
  // Values inside float range whose derived quantities are not.
  refused(scene_text(kFilm, "Translate 3e38 0 0\nTranslate 3e38 0 0\n" + std::string(kQuad)), "9:1",
          "Translate makes the current transform leave the float range");
  refused(scene_text(kFilm, "Scale 1e30 1e30 1e30\n" + std::string(kQuad)), "9:1", "a vertex at");
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"spectrum I\" [400 3e38 1000 3e38]\n"), "7:1",
          "its power is past the float range");
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"spectrum I\" [400 3e38 1000 3e38] \"spectrum scale\" [400 10 1000 10]\n"),
          "7:1", "its power is past the float range");
  // Still fine: large and small numbers inside the range.
  CHECK(error_of(scene_text(kFilm, "Scale 1e7 1e7 1e7\n" + std::string(kQuad))) == "");
  CHECK(error_of(scene_text(kFilm, kQuad, "LightSource \"point\" \"point from\" [0 0 1] \"spectrum I\" [400 1e-30 1000 1e-30]\n")) == "");
}

TEST_CASE("2: a range smaller than binsize (no full bin) is refused") {
  refused(scene_text("Film \"histogram\" \"float range\" [0.05] \"float binsize\" [0.1]\n", kQuad), "3:39",
          "\"binsize\" (0.1) is larger than \"range\" (0.05)");
  CHECK(error_of(scene_text("Film \"histogram\" \"float range\" [0.1] \"float binsize\" [0.1]\n", kQuad)) == "");
}

TEST_CASE("3: integer products are checked: stratified samples, film pixels, heightfield sizes") {
  auto strat = [](const std::string& xy) {
    return "Sampler \"stratified\" " + xy + "\nWorldBegin\nWorldEnd\n";
  };
  // 65536^2 gave "0 samples", 65537 x 65535 "-1 samples", 100000^2 1410065408.
  refused(strat("\"integer xsamples\" [65536] \"integer ysamples\" [65536]"), "1:49",
          "65536 x 65536 = 4294967296 samples per pixel is more than 2147483647");
  refused(strat("\"integer xsamples\" [65537] \"integer ysamples\" [65535]"), "1:49", "= 4294967295 samples");
  refused(strat("\"integer xsamples\" [100000] \"integer ysamples\" [100000]"), "1:50", "= 10000000000 samples");
  CHECK(error_of(strat("\"integer xsamples\" [46340] \"integer ysamples\" [46340]")) == "");
  // Film pixel ids are 32-bit: 46341^2 > 2^31 - 1 is refused, 46340^2 accepted.
  refused("Film \"image\" \"integer xresolution\" [46341] \"integer yresolution\" [46341]\nWorldBegin\nWorldEnd\n", "1:44",
          "46341 x 46341 = 2147488281 pixels are more than 2147483647");
  CHECK(error_of("Film \"image\" \"integer xresolution\" [46340] \"integer yresolution\" [46340]\nWorldBegin\nWorldEnd\n") == "");
  // The heightfield's message reported nu*nv = 0 at 65536^2.
  refused("WorldBegin\nShape \"heightfield\" \"integer nu\" [65536] \"integer nv\" [65536] \"float Pz\" [0 0 0 0]\nWorldEnd\n",
          "2:63", "\"Pz\" has 4 values for nu*nv = 4294967296");
}

TEST_CASE("5: a projective Transform or ConcatTransform is refused with its place") {
  refused("WorldBegin\nTransform [1 0 0 0  0 1 0 0  0 0 1 1  0 0 0 0]\nWorldEnd\n", "2:1",
          "Transform is projective: its bottom row (numbers 4, 8, 12, 16) is [0 0 1 0]");
  refused("WorldBegin\nConcatTransform [2 0 0 0  0 2 0 0  0 0 2 0  0 0 0 2]\nWorldEnd\n", "2:1", "is projective");
  CHECK(error_of("WorldBegin\nConcatTransform [2 0 0 0  0 2 0 0  0 0 2 0  1 2 3 1]\nWorldEnd\n") == "");
}

TEST_CASE("6: degenerate input: a spot light with from = to, an empty screen window, a zero normal") {
  refused(scene_text(kFilm, kQuad, "LightSource \"spot\" \"point from\" [0 0 1] \"point to\" [0 0 1]\n"), "7:41",
          "spot light: \"from\" and \"to\" coincide");
  refused("Camera \"perspective\" \"float screenwindow\" [0 0 0 0]\nWorldBegin\nWorldEnd\n", "1:22",
          "\"screenwindow\" [0 0 0 0] is empty");
  refused(scene_text(kFilm, "Shape \"trianglemesh\" \"point P\" [0 0 2 1 0 2 0 1 2] \"integer indices\" [0 1 2] "
                            "\"normal N\" [0 0 -1 0 0 0 0 0 -1]\n"),
          "8:78", "normal 1 of \"N\" is (0, 0, 0)");
  // A flipped window mirrors the image, as in pbrt.
  CHECK(error_of("Camera \"perspective\" \"float screenwindow\" [1 -1 -1 1]\nWorldBegin\nWorldEnd\n") == "");
}

TEST_CASE("7: negative physical quantities are refused where they are written") {
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"spectrum I\" [400 -1 1000 1]\n"), "7:21",
          "a spectrum value must be >= 0 (got -1");
  refused(scene_text(kFilm, "Material \"matte\" \"rgb Kd\" [0.5 -0.1 0.5]\n" + std::string(kQuad)), "8:18",
          "an rgb component must be >= 0");
  refused(scene_text(kFilm, "AreaLightSource \"diffuse\" \"rgb L\" [-1 -1 -1]\n" + std::string(kQuad)), "8:27",
          "an rgb component must be >= 0");
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"blackbody I\" [0 1]\n"), "7:21",
          "blackbody temperature must be > 0 K");
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"blackbody I\" [-5000]\n"), "7:21",
          "blackbody temperature must be > 0 K");
  refused(scene_text(kFilm, "Material \"glass\" \"float index\" [0]\n" + std::string(kQuad)), "8:18",
          "\"index\" (index of refraction) must be > 0");
  refused(scene_text(kFilm, "Material \"glass\" \"float index\" [-1.5]\n" + std::string(kQuad)), "8:18", "must be > 0");
  refused(scene_text(kFilm, "Material \"uber\" \"rgb opacity\" [-0.5 -0.5 -0.5]\n" + std::string(kQuad)), "8:17",
          "an rgb component must be >= 0");
  refused(scene_text(kFilm, "Material \"uber\" \"float opacity\" [-0.5]\n" + std::string(kQuad)), "8:17",
          "\"opacity\" must be in [0, 1]");
  refused(scene_text(kFilm, "Material \"plastic\" \"float roughness\" [-0.1]\n" + std::string(kQuad)), "8:20",
          "\"roughness\" must be >= 0");
  refused(scene_text(kFilm, "Material \"matte\" \"float sigma\" [-10]\n" + std::string(kQuad)), "8:18",
          "\"sigma\" must be >= 0");
}

TEST_CASE("10: parsing is linear in the parameter count: 100,000 camera parameters") {
  // This took 383 s (quadratic: each parameter was compared with every
  // earlier one); a regression shows as a ctest timeout, not an assertion.
  std::string text = "Camera \"perspective\"";
  for (int i = 0; i < 100000; ++i) text += " \"float p" + std::to_string(i) + "\" [1]";
  text += " \"float p7\" [2]\nWorldBegin\nWorldEnd\n";
  auto t0 = std::chrono::steady_clock::now();
  auto sd = tof::parse_scene_string(text, "s.pbrt");
  auto warnings = tof::report_unused(sd, false);
  MESSAGE("100k parameters parsed and reported in "
          << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s");
  CHECK(sd.camera.params.params().size() == 100000);
  CHECK(warnings.size() == 100000);
  // A repeated name still replaces the earlier value, in its place.
  CHECK(sd.camera.params.get_float("p7", 0) == 2.0);
  CHECK(sd.camera.params.params()[7].name == "p7");
  CHECK_THROWS_WITH_AS(tof::report_unused(sd, true), doctest::Contains("s.pbrt:1:22: error: unused parameter \"float p0\""),
                       tof::SceneError);
}

TEST_CASE("11: a gzip bomb is refused before it fills memory") {
  TempDir dir("gzbomb");
  // 300 MiB of spaces pack into about 300 KiB: past the 256 MiB floor and 64x.
  const std::string path = dir.file("bomb.pbrt.gz");
  gzFile f = gzopen(path.c_str(), "wb9");
  REQUIRE(f != nullptr);
  std::string chunk(1 << 20, ' ');
  for (int i = 0; i < 300; ++i) REQUIRE(gzwrite(f, chunk.data(), unsigned(chunk.size())) == int(chunk.size()));
  gzclose(f);
  CHECK_THROWS_WITH_AS(tof::parse_scene_file(path),
                       doctest::Contains("unpacks to more than 256 MiB, 64 times its packed size: a corrupt file or a gzip bomb"),
                       tof::SceneError);
  // An ordinary .gz still reads.
  const std::string ok = dir.file("ok.pbrt.gz");
  f = gzopen(ok.c_str(), "wb");
  const std::string text = "WorldBegin\nWorldEnd\n";
  gzwrite(f, text.data(), unsigned(text.size()));
  gzclose(f);
  CHECK(tof::parse_scene_file(ok).file_count == 1);
}

TEST_CASE("17: a missing scene file and an Include of a folder or FIFO say what they are") {
  TempDir dir("include_kinds");
  Run r = run_tof("--check '" + dir.file("missing.pbrt") + "'");
  CHECK(r.code == 2);
  CHECK(has(r.out, dir.file("missing.pbrt") + ": error: cannot read scene file"));
  CHECK(!has(r.out, "<unknown>"));
  fs::create_directories(dir.path / "sub");
  REQUIRE(mkfifo(dir.file("fifo").c_str(), 0600) == 0);
  dir.write("a.pbrt", "WorldBegin\nInclude \"sub\"\nWorldEnd\n");
  dir.write("b.pbrt", "WorldBegin\nInclude \"fifo\"\nWorldEnd\n");
  r = run_tof("--check '" + dir.file("a.pbrt") + "'");
  CHECK(r.code == 2);
  CHECK(has(r.out, "a.pbrt:2:9: error: Include file \"sub\" is a folder"));
  r = run_tof("--check '" + dir.file("b.pbrt") + "'");
  CHECK(r.code == 2);
  CHECK(has(r.out, "b.pbrt:2:9: error: Include file \"fifo\" is not a regular file"));
}

TEST_CASE("15, 16, 17: bad options exit 2 with a short message") {
  TempDir dir("badopts");
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  struct Case {
    std::string args, message;
  };
  fs::create_directories(dir.path / "empty");
  const Case cases[] = {
      {"--outfile ''", "--outfile is empty"},
      {"--memory-budget nan", "--memory-budget takes a number of MiB"},
      {"--memory-budget inf", "--memory-budget takes a number of MiB"},
      {"--memory-budget -3", "--memory-budget takes a number of MiB"},
      {"--kernel-dir '" + dir.file("nowhere") + "'", "is not a folder"},
      {"--kernel-dir '" + dir.file("empty") + "'", "holds no kernels"},
      {"--device abc", "--device \"abc\": expected cpu, gpu or an index"},
      {"--device -1", "--device \"-1\": expected cpu, gpu or an index"},
      {"--device 99", "--device 99: expected cpu, gpu or an index"},
      {"--spp 0", "Value 0 not in range 1 to 2147483647"},
  };
  for (const auto& c : cases) {
    Run r = run_tof("--quiet " + c.args + " --outfile '" + dir.file("o.txt") + "' '" + sp + "'");
    if (c.args == "--outfile ''") r = run_tof("--quiet --outfile '' '" + sp + "'");
    INFO(c.args << ":\n" << r.out);
    CHECK(r.code == 2);
    CHECK(has(r.out, c.message));
    CHECK(r.out.size() < 400);  // --spp 0 printed a 300-digit range
  }
}

namespace {

// Starts toftracer with `args` in the background (stdout and stderr to
// /dev/null); returns its pid.
pid_t spawn_tof(const std::vector<std::string>& args) {
  pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(TOF_BINARY));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    FILE* null = std::fopen("/dev/null", "w");
    if (null) {
      dup2(fileno(null), 1);
      dup2(fileno(null), 2);
    }
    execv(TOF_BINARY, argv.data());
    _exit(127);
  }
  return pid;
}

std::vector<std::string> temp_files(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (has(e.path().filename().string(), ".tmp-")) out.push_back(e.path().filename().string());
  return out;
}

// --check of `scene` under a 1 GiB address-space limit (ulimit -v: the shell
// applies it to the binary alone) exits 0.
void check_under_1gib(const std::string& scene) {
  std::string cmd = "bash -c \"ulimit -v 1048576; '" + std::string(TOF_BINARY) + "' --check '" + scene + "'\" 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (p && fgets(buf, sizeof buf, p)) out += buf;
  int st = p ? pclose(p) : -1;
  CHECK_MESSAGE(WIFEXITED(st), out);
  CHECK_MESSAGE(WEXITSTATUS(st) == 0, out);
}

// Starts a render, waits for its temporary output, lets it run 1.5 s more
// (several tiles: a film held whole would be allocated by then) and
// returns its peak resident memory (VmHWM, KiB; -1 if unread); then
// interrupts it (SIGTERM removes the temporary).
long peak_kib_while_rendering(const TempDir& dir, const std::vector<std::string>& args) {
  pid_t pid = spawn_tof(args);
  bool seen = false;
  for (int i = 0; i < 600 && !seen; ++i) {
    seen = !temp_files(dir.path).empty();
    if (!seen) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  long hwm_kib = -1;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) hwm_kib = std::stol(line.substr(6));
  kill(pid, SIGTERM);
  int st = 0;
  waitpid(pid, &st, 0);
  CHECK(seen);
  CHECK(WIFEXITED(st));
  CHECK(temp_files(dir.path).empty());
  return hwm_kib;
}

// A histogram render that takes a while (many samples) and keeps its
// temporary output open from the start.
std::string slow_scene() {
  return scene_text("Film \"histogram\" \"integer xresolution\" [32] \"integer yresolution\" [32] \"float range\" [10] \"float binsize\" [0.5]\n",
                    kQuad);
}

}  // namespace

TEST_CASE("12: SIGINT, SIGTERM and SIGHUP remove the temporary output and exit 130, 143, 129") {
  TempDir dir("signals");
  const std::string sp = dir.write("s.pbrt", slow_scene());
  for (auto [sig, code] : {std::pair<int, int>{SIGINT, 130}, {SIGTERM, 143}, {SIGHUP, 129}}) {
    const std::string out = dir.file("out.txt");
    pid_t pid = spawn_tof({"--quiet", "--spp", "100000000", "--outfile", out, sp});
    // Wait (at most a minute) until the temporary file exists, then signal.
    bool seen = false;
    for (int i = 0; i < 600 && !seen; ++i) {
      seen = !temp_files(dir.path).empty();
      if (!seen) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    REQUIRE_MESSAGE(seen, "no temporary file appeared");
    REQUIRE(kill(pid, sig) == 0);
    int st = 0;
    REQUIRE(waitpid(pid, &st, 0) == pid);
    INFO("signal " << sig);
    REQUIRE(WIFEXITED(st));
    CHECK(WEXITSTATUS(st) == code);
    CHECK(temp_files(dir.path).empty());
    CHECK(!fs::exists(out));
  }
}

TEST_CASE("13: an output at a device node or a FIFO is written in place, never replaced") {
  TempDir dir("special_out");
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  Run r = run_tof("--quiet --outfile /dev/null '" + sp + "'");
  CHECK_MESSAGE(r.code == 0, r.out);
  struct stat st{};
  REQUIRE(stat("/dev/null", &st) == 0);
  CHECK(S_ISCHR(st.st_mode));
  // A FIFO: a reader gets the histogram text; the FIFO stays a FIFO.
  const std::string fifo = dir.file("pipe");
  REQUIRE(mkfifo(fifo.c_str(), 0600) == 0);
  std::string got;
  std::thread reader([&] {
    std::ifstream in(fifo);
    got.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  });
  r = run_tof("--quiet --outfile '" + fifo + "' '" + sp + "'");
  if (r.code != 0) {
    // It never opened the FIFO: open it for writing once so the reader ends.
    std::ofstream unblock(fifo);
  }
  reader.join();
  CHECK_MESSAGE(r.code == 0, r.out);
  REQUIRE(stat(fifo.c_str(), &st) == 0);
  CHECK(S_ISFIFO(st.st_mode));
  CHECK(has(got, "# 0 0 "));
  CHECK(has(got, "# 3 3 "));
  CHECK(temp_files(dir.path).empty());
}

TEST_CASE("14: a valid 250-byte file name works (its temporary name is shortened)") {
  TempDir dir("longname");
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  const std::string name = std::string(246, 'n') + ".txt";  // 250 bytes
  Run r = run_tof("--quiet --outfile '" + dir.file(name) + "' '" + sp + "'");
  CHECK_MESSAGE(r.code == 0, r.out);
  CHECK(read_histogram(dir.file(name)).size() == 16);
  CHECK(temp_files(dir.path).empty());
}

TEST_CASE("8, 9: memory bounds: large films are streamed or refused before they allocate") {
  TempDir dir("membounds");
  // --check of a 46340^2 histogram listed every pixel (11.7 GB at 65536^2);
  // now it takes no per-pixel memory. Run under a 1 GiB address-space limit.
  const std::string big = dir.write(
      "big.pbrt", scene_text("Film \"histogram\" \"integer xresolution\" [46340] \"integer yresolution\" [46340] \"float range\" [10] \"float binsize\" [0.5]\n", kQuad));
  Run r = run_tof("--check '" + big + "'");
  CHECK_MESSAGE(r.code == 0, r.out);
  CHECK(has(r.out, "pixels      2147395600 sampled of 46340x46340"));
  check_under_1gib(big);  // the same under ulimit -v
  {
    // Rendering that film with --memory-budget 64 streams tiles: sampled
    // 1.5 s into the render, the peak resident memory stays far below
    // the 8 GiB the per-pixel list took (then the render is interrupted).
    const std::string gt = dir.write(
        "gt.pbrt", scene_text("Film \"groundtruth\" \"integer xresolution\" [46340] \"integer yresolution\" [46340]\n", kQuad));
    const long hwm_kib = peak_kib_while_rendering(dir, {"--quiet", "--memory-budget", "64", "--outfile", dir.file("gt.txt"), gt});
    MESSAGE("46340^2 groundtruth film, --memory-budget 64: peak resident " << hwm_kib / 1024 << " MiB");
    CHECK(hwm_kib > 0);
    CHECK(hwm_kib < 1536 * 1024);
  }
  // A traced pixel with a raster id near 2^31 (2147395599) on that film.
  const std::string corner = dir.write(
      "corner.pbrt",
      "LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [40]\n"
      "Film \"histogram\" \"integer xresolution\" [46340] \"integer yresolution\" [46340] \"float range\" [10] \"float binsize\" [0.5]\n"
      "Sampler \"subrange\" \"integer pixelsamples\" [4] \"integer xcoordinates\" [23170 46339] \"integer ycoordinates\" [23170 46339]\n"
      "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [1]\nWorldBegin\n"
      "LightSource \"point\" \"point from\" [0 0 1] \"spectrum I\" [400 1 1000 1]\n" + std::string(kQuad) + "WorldEnd\n");
  r = run_tof("--quiet --memory-budget 64 --outfile '" + dir.file("c.txt") + "' '" + corner + "'");
  REQUIRE_MESSAGE(r.code == 0, r.out);
  auto px = read_histogram(dir.file("c.txt"));
  REQUIRE(px.size() == 2);
  CHECK(px[0].x == 23170);
  CHECK(px[0].y == 23170);
  CHECK(px[0].total() > 0.0);  // the centre pixel sees the quad
  CHECK(px[1].x == 46339);
  CHECK(px[1].y == 46339);
  // The image film is rendered in tiles traced with the filter's halo, in
  // bands of rows: 46340^2 (2.1e9 pixels, 172 GB of exact accumulators)
  // with a gaussian filter passes --check under a 1 GiB address-space limit,
  // and its render with --memory-budget 64 (bands of 9 rows) stays far below
  // the film's size (then the render is interrupted).
  const std::string image = dir.write(
      "image.pbrt",
      scene_text("PixelFilter \"gaussian\"\nFilm \"image\" \"integer xresolution\" [46340] \"integer yresolution\" [46340]\n",
                 kQuad));
  check_under_1gib(image);
  {
    const long hwm_kib =
        peak_kib_while_rendering(dir, {"--quiet", "--memory-budget", "64", "--outfile", dir.file("i.exr"), image});
    MESSAGE("46340^2 image film, --memory-budget 64: peak resident " << hwm_kib / 1024 << " MiB");
    CHECK(hwm_kib > 0);
    CHECK(hwm_kib < 1536 * 1024);
  }
  // 9: a signal film of 100,000 frequencies x 100 phases (76 MiB a pixel)
  // died with std::bad_alloc; it is sized against the budget and refused.
  std::string freqs;
  for (int i = 0; i < 100000; ++i) freqs += std::to_string(1e6 + i) + " ";
  std::string phases;
  for (int i = 0; i < 100; ++i) phases += std::to_string(0.01 * i) + " ";
  const std::string sig = dir.write(
      "sig.pbrt", scene_text("Film \"signal\" \"integer xresolution\" [4] \"integer yresolution\" [4] \"float frequencies\" [" +
                                 freqs + "] \"float phases\" [" + phases + "]\n",
                             kQuad));
  r = run_tof("--quiet --memory-budget 64 --outfile '" + dir.file("s.txt") + "' '" + sig + "'");
  CHECK(r.code == 2);
  // 10^5 x 100 exact accumulators of 16 bytes, on the device and in three
  // host tiles: 6.4e8 bytes = 610.4 MiB.
  CHECK_MESSAGE(has(r.out, "the signal film needs 610.4 MiB of accumulators per pixel"), r.out);
  CHECK_MESSAGE(has(r.out, "more than the memory budget of 64.0 MiB"), r.out);
  CHECK(!fs::exists(dir.file("s.txt")));
}

namespace {

// Total radiance of the single traced pixel of a histogram render.
double render_total(const TempDir& dir, const std::string& name, const std::string& scene) {
  const std::string sp = dir.write(name + ".pbrt", scene), out = dir.file(name + ".txt");
  Run r = run_tof("--quiet --outfile '" + out + "' '" + sp + "'");
  REQUIRE_MESSAGE(r.code == 0, r.out);
  auto px = read_histogram(out);
  REQUIRE(px.size() == 1);
  return px[0].total();
}

}  // namespace

TEST_CASE("18: a point light 1e-6 of the scene size behind a surface is blocked; just in front it lights as without it") {
  // A camera at z = 0.5 looks up at a receiver at z = 1 (facing down); a
  // 10 m floor at z = 0 (facing up) lies between the receiver and a light
  // right under it. Shadow rays ended a relative 1e-4 short of the light, so a
  // light within ~3e-4 x the scene size behind the floor shone through it.
  TempDir dir("leak");
  auto scene = [](double light_z, bool floor) {
    std::string s =
        "LookAt 0 0 0.5  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [10]\n"
        "Film \"histogram\" \"integer xresolution\" [1] \"integer yresolution\" [1] \"float range\" [10] \"float binsize\" [0.1]\n"
        "Sampler \"random\" \"integer pixelsamples\" [16]\nSurfaceIntegrator \"tofdirect\"\nWorldBegin\n"
        "LightSource \"point\" \"point from\" [0 0 " + std::to_string(light_z) + "] \"spectrum I\" [400 1 1000 1]\n"
        "Material \"matte\" \"spectrum Kd\" [400 0.5 1000 0.5]\n"
        "Shape \"trianglemesh\" \"point P\" [-1 -1 1  1 -1 1  1 1 1  -1 1 1] \"integer indices\" [0 2 1 0 3 2]\n";
    if (floor)
      s += "Shape \"trianglemesh\" \"point P\" [-5 -5 0  5 -5 0  5 5 0  -5 5 0] \"integer indices\" [0 1 2 0 2 3]\n";
    return s + "WorldEnd\n";
  };
  // 1e-6 x the 10 m scene = 1e-5 m.
  const double open_below = render_total(dir, "open_below", scene(-1e-5, false));
  const double blocked = render_total(dir, "blocked", scene(-1e-5, true));
  // Kd / pi * I / d^2 at d = 1 m, nearly straight below the receiver.
  CHECK(open_below == doctest::Approx(0.5 / 3.14159265358979 / (1.00001 * 1.00001)).epsilon(2e-3));
  CHECK(blocked == 0.0);
  // The light 1e-5 m in front of the floor: the floor changes nothing.
  const double open_above = render_total(dir, "open_above", scene(1e-5, false));
  const double contact = render_total(dir, "contact", scene(1e-5, true));
  CHECK(contact == doctest::Approx(open_above).epsilon(1e-6));
}

TEST_CASE("19: the corner scaled by s = 1e-6 ... 1e7 keeps path lengths within 1e-4 and radiance within 1e-3") {
  // Same seed, same samples: at every decade each record's length / s and
  // radiance * s^2 (a point light: 1 / d^2) must match the unscaled render.
  // tofpath with maxdepth 2 has no Russian roulette, so the paths are the
  // same ones; raw records (binsize 0) give every length exactly.
  TempDir dir("scale");
  auto scene = [&](double s) {
    auto f = [&](double v) { return fmt_num(v * s); };
    return "LookAt " + f(2) + " " + f(2) + " " + f(2) + "  0 " + f(0.5) + " " + f(1) + "  0 0 1\n"
           "Camera \"perspective\" \"float fov\" [60]\n"
           "Film \"histogram\" \"integer xresolution\" [100] \"integer yresolution\" [100] \"float range\" [" + f(15) +
           "] \"float binsize\" [0]\n"
           "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [2]\n"
           "Sampler \"subrange\" \"integer pixelsamples\" [64] \"integer xcoordinates\" [50] \"integer ycoordinates\" [50]\n"
           "WorldBegin\nLightSource \"point\" \"point from\" [" + f(2) + " " + f(2) + " " + f(2) + "] "
           "\"spectrum I\" [620 0 630 .5 632 1 634 .5 644 0] \"spectrum scale\" [400 20 1000 20]\n"
           "Material \"matte\" \"spectrum Kd\" [400 1 1000 1]\n"
           "Scale " + fmt_num(s) + " " + fmt_num(s) + " " + fmt_num(s) + "\n"
           "Include \"" TOF_SOURCE_DIR "/scenes/corner/geometry/room_geometry.pbrt\"\nWorldEnd\n";
  };
  auto records = [&](double s) {
    const std::string sp = dir.write("c.pbrt", scene(s)), out = dir.file("c.txt");
    Run r = run_tof("--quiet --outfile '" + out + "' '" + sp + "'");
    REQUIRE_MESSAGE(r.code == 0, r.out);
    auto px = read_histogram(out);
    REQUIRE(px.size() == 1);
    return px[0].pairs;
  };
  const auto ref = records(1.0);
  REQUIRE(ref.size() > 64);  // direct and one-bounce records
  for (int e = -6; e <= 7; ++e) {
    if (e == 0) continue;
    const double s = std::pow(10.0, e);
    const auto got = records(s);
    CAPTURE(s);
    REQUIRE(got.size() == ref.size());
    double worst_len = 0, worst_l = 0;
    for (std::size_t i = 0; i < ref.size(); ++i) {
      worst_len = std::max(worst_len, std::fabs(got[i].first / s / ref[i].first - 1.0));
      worst_l = std::max(worst_l, std::fabs(got[i].second * s * s / ref[i].second - 1.0));
    }
    MESSAGE("s = " << s << ": worst relative length error " << worst_len << ", radiance " << worst_l);
    CHECK(worst_len < 1e-4);
    CHECK(worst_l < 1e-3);
  }
}

// Robustness, round three (crashes, hangs and broken promises on the outputs,
// the films and the kernel cache).
namespace {

// Runs `body` in a forked child that must exit 0 within `seconds`; what it
// writes to the pipe's fd comes back. A hang is killed and reported.
struct ChildResult {
  bool finished = false;
  int code = -1;
  std::string out;
};
template <class F>
ChildResult run_child(F body, int seconds) {
  int fds[2];
  REQUIRE(pipe(fds) == 0);
  pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    close(fds[0]);
    body(fds[1]);
    _exit(0);
  }
  close(fds[1]);
  ChildResult r;
  const auto t0 = std::chrono::steady_clock::now();
  int st = 0;
  for (;;) {
    pollfd p{fds[0], POLLIN, 0};
    if (poll(&p, 1, 100) > 0) {
      char buf[4096];
      const ssize_t n = read(fds[0], buf, sizeof buf);
      if (n > 0) r.out.append(buf, std::size_t(n));
    }
    if (waitpid(pid, &st, WNOHANG) == pid) {
      r.finished = true;
      break;
    }
    if (std::chrono::steady_clock::now() - t0 > std::chrono::seconds(seconds)) {
      kill(pid, SIGKILL);
      waitpid(pid, &st, 0);
      break;
    }
  }
  char buf[4096];
  ssize_t n;
  while ((n = read(fds[0], buf, sizeof buf)) > 0) r.out.append(buf, std::size_t(n));
  close(fds[0]);
  r.code = r.finished && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

}  // namespace

TEST_CASE("cwtof sensor: huge electrons or ambient with shot noise end, with the right mean") {
  // std::poisson_distribution<long long> looped without end for a mean of
  // about 1e30: the film's post-processing never finished.
  struct Case {
    double electrons, ambient, acc_i;
  };
  for (const Case c : {Case{1e30, 0.0, 1.0}, Case{1.0, 1e30, 1.0}, Case{1e10, 0.0, 3.0}, Case{1e4, 0.0, 3.0}}) {
    CAPTURE(c.electrons);
    CAPTURE(c.ambient);
    const std::string text = scene_text("Film \"cwtof\" \"integer xresolution\" [1] \"integer yresolution\" [1] \"float frequencies\" [2e7] "
                                        "\"float electrons\" [" + fmt_num(c.electrons) + "] \"float ambient\" [" + fmt_num(c.ambient) +
                                            "] \"bool shotnoise\" \"true\"\n",
                                        kQuad);
    auto sd = tof::parse_scene_string(text, "s.pbrt");
    const tof::FlatScene fs = tof::flatten_scene(sd, tof::FlattenOptions{});
    const tof::CwTofCamera cam(fs.film);
    // I = acc_i, correlations acc_i * cos(phase): q_k = 0.5 (I + C_k) + ambient.
    std::vector<double> acc = {c.acc_i};
    for (double ph : fs.film.phases_rad) acc.push_back(c.acc_i * std::cos(ph));
    acc.push_back(0.0);
    acc.push_back(0.0);
    std::vector<double> out(cam.channels().size());
    ChildResult r = run_child(
        [&](int fd) {
          cam.pixel(0, acc.data(), 1.0, out.data());
          const ssize_t n = write(fd, out.data(), out.size() * sizeof(double));
          (void)n;
        },
        20);
    REQUIRE_MESSAGE(r.finished, "the sensor model did not finish within 20 s");
    REQUIRE(r.code == 0);
    REQUIRE(r.out.size() == out.size() * sizeof(double));
    std::memcpy(out.data(), r.out.data(), r.out.size());
    // The samples: the last nphase channels. Each is N / electrons with N a
    // Poisson count of mean mu = electrons * q: within 6 sigma of q.
    const std::size_t np = fs.film.phases_rad.size();
    for (std::size_t k = 0; k < np; ++k) {
      const double q = 0.5 * (acc[0] + acc[1 + k]) + c.ambient;
      const double v = out[out.size() - np + k];
      const double sigma = std::sqrt(c.electrons * q) / c.electrons;
      CAPTURE(k);
      CHECK(std::isfinite(v));
      CHECK(std::fabs(v - q) <= 6.0 * sigma + 1e-12 * q);
    }
  }
}

TEST_CASE("an error exit while the OpenCL platform starts never crashes: 60 gated films of too many gates") {
  // The error came while the OpenCL platform's background start-up was in
  // the ICD loader's dlopen of PoCL (LLVM's static constructors), and exit's
  // destructors crashed it (rc 139): on a 2-core host about one run in ten
  // where parsing the gates takes as long as that start-up (70,000 to
  // 100,000 gates). The gate counts vary, so that on other machines too some
  // errors land inside it.
  TempDir dir("gates_exit");
  int crashes = 0, runs = 0;
  for (int k = 0; k < 60; ++k) {
    std::string starts;
    const int n = 40000 + 2000 * k;
    starts.reserve(std::size_t(n) * 8);
    for (int i = 0; i < n; ++i) starts += std::to_string(i) + "e-3 ";
    const std::string sp =
        dir.write("g.pbrt", "Film \"gated\" \"float gatestart\" [" + starts + "] \"float gatewidth\" [0.001]\nWorldBegin\nWorldEnd\n");
    Run r = run_tof("--quiet '" + sp + "'");
    ++runs;
    if (r.code != 2) ++crashes;
    INFO(n << " gates: exit " << r.code << "\n" << r.out);
    CHECK(r.code == 2);
    CHECK(has(r.out, "g.pbrt:1:14: error: at most 4096 gates"));
  }
  MESSAGE(crashes << " of " << runs << " error exits failed");
}

TEST_CASE("an output name past NAME_MAX is refused before rendering") {
  // A 300-byte name rendered the whole scene, then failed at the rename.
  TempDir dir("toolong");
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  const std::string name = std::string(296, 'n') + ".txt";
  // Not --quiet: the progress bar would show a render.
  Run r = run_tof("--outfile '" + dir.file(name) + "' '" + sp + "'");
  INFO(r.out);
  CHECK(r.code == 1);
  CHECK(has(r.out, "cannot write the output"));
  CHECK(has(r.out, "the file name is 300 bytes long; the file system of " + dir.path.string() + " allows 255"));
  CHECK(!has(r.out, "Rendering"));
  CHECK(temp_files(dir.path).empty());
}

namespace {

// A 64 KiB tmpfs at `dir`/disk (needs root; none where mount fails), filled
// up to `free_bytes` free by a file named fill; unmounted at the end.
struct SmallDisk {
  std::string at;
  bool mounted = false;
  explicit SmallDisk(const TempDir& dir) : at(dir.file("disk")) {
    fs::create_directories(at);
    mounted = run_command("mount -t tmpfs -o size=64k tmpfs '" + at + "' 2>&1").code == 0;
  }
  ~SmallDisk() {
    if (mounted) run_command("umount '" + at + "' 2>&1");
  }
  void leave_free(long free_bytes) {
    for (const auto& e : fs::directory_iterator(at)) fs::remove_all(e.path());
    struct statvfs sv{};
    REQUIRE(statvfs(at.c_str(), &sv) == 0);
    const long avail = long(sv.f_bavail) * long(sv.f_frsize);
    std::ofstream(at + "/fill", std::ios::binary) << std::string(std::size_t(std::max(0L, avail - free_bytes)), '\0');
  }
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(at)) out.push_back(e.path().filename().string());
    return out;
  }
};

}  // namespace

TEST_CASE("an HDF5 output on a full disk fails cleanly: render and merge, every fill level") {
  // "HDF5 write failed", then a crash at exit (rc 139 in H5F__close_cb from
  // H5_term_library): the file id a failed close left open.
  TempDir dir("fulldisk");
  SmallDisk disk(dir);
  if (!disk.mounted) {
    MESSAGE("skipped: cannot mount a tmpfs here (not root?)");
    return;
  }
  // 32x32 pixels of 1000 bins: about 32 KB of compressed HDF5.
  const std::string film = "Film \"histogram\" \"integer xresolution\" [32] \"integer yresolution\" [32] \"float range\" [10] \"float binsize\" [0.01]\n";
  const std::string sp = dir.write("s.pbrt", scene_text(film, kQuad));
  Run r = run_tof("--quiet --samples 0:2 --outfile '" + dir.file("a.tofpart") + "' '" + sp + "'");
  REQUIRE_MESSAGE(r.code == 0, r.out);
  r = run_tof("--quiet --samples 2:4 --outfile '" + dir.file("b.tofpart") + "' '" + sp + "'");
  REQUIRE_MESSAGE(r.code == 0, r.out);
  const std::string out = disk.at + "/o.h5";
  int failed = 0;
  for (long free_bytes : {30000L, 16000L, 12000L, 8000L, 4000L, 2000L}) {
    for (const bool merge : {false, true}) {
      disk.leave_free(free_bytes);
      r = merge ? run_tof("merge --quiet -o '" + out + "' '" + dir.file("a.tofpart") + "' '" + dir.file("b.tofpart") + "'")
                : run_tof("--quiet --outfile '" + out + "' '" + sp + "'");
      INFO(std::string(merge ? "merge, " : "render, ") << free_bytes << " bytes free: exit " << r.code << "\n" << r.out);
      CHECK((r.code == 0 || r.code == 1));  // never a crash
      CHECK(!has(r.out, "HDF5-DIAG"));     // the library's own error stack is not printed
      const auto names = disk.names();
      if (r.code == 1) {
        ++failed;
        CHECK(has(r.out, "cannot write " + out + ": HDF5 "));
        CHECK(names == std::vector<std::string>{"fill"});  // nothing half written
      }
    }
  }
  CHECK(failed >= 8);  // most fill levels are too full for the file
}

TEST_CASE("kernel build warnings never reach the terminal; --verbose shows them, KEY.log keeps them") {
  // "275 warnings generated." was printed by the first render (PoCL's clang
  // writes the count to the process's stderr), --quiet or not. The kernels
  // here carry a #warning, and fresh caches make both renders compile (with
  // --schedule fused: the program without the lanes kernel, 2.3 CPU-s a cold
  // build and first launch instead of 4; every program is built by the same call).
  TempDir dir("buildwarn");
  fs::copy(TOF_SOURCE_DIR "/kernels", dir.path / "kernels", fs::copy_options::recursive);
  const std::string main_file = (dir.path / "kernels" / "tof_program.cl").string();
  const std::string text = slurp(main_file);
  std::ofstream(main_file, std::ios::binary) << "#warning \"a probe warning " << getpid() << "\"\n" << text;
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  auto env = [&](const std::string& tag) {
    // Source mode (as ctest sets it): PoCL keeps no binary, the build is one compile.
    return "TOF_KERNEL_CACHE_MODE=source TOF_CACHE_DIR='" + dir.file("cache_" + tag) + "' POCL_CACHE_DIR='" +
           dir.file("pocl_" + tag) + "'";
  };
  const std::string args = "--schedule fused --kernel-dir '" + dir.file("kernels") + "' --outfile '" + dir.file("o.txt") + "' '" + sp + "'";
  Run r = run_tof_env(env("plain"), args);
  INFO(r.out);
  CHECK(r.code == 0);
  CHECK(!has(r.out, "warning"));
  CHECK(has(r.out, "building kernels"));  // it did compile
  int logs = 0;
  for (const auto& e : fs::directory_iterator(dir.file("cache_plain")))
    if (e.path().extension() == ".log") {
      CHECK(has(slurp(e.path().string()), "a probe warning"));
      ++logs;
    }
  CHECK(logs == 1);
  r = run_tof_env(env("verbose"), "--verbose " + args);
  CHECK(r.code == 0);
  CHECK(has(r.out, "kernel build messages"));
  CHECK(has(r.out, "a probe warning"));
}

TEST_CASE("a FIFO output: text, .npy and .png stream into it byte for byte; .exr and .h5 are refused before rendering") {
  // An image film into a FIFO exited 1 ("ftello: Illegal seek") after the
  // render, and fifo.exr and fifo.h5 failed the same way.
  TempDir dir("fifo_formats");
  const std::string hist = dir.write("h.pbrt", scene_text(kFilm, kQuad));
  const std::string image =
      dir.write("i.pbrt", scene_text("Film \"image\" \"integer xresolution\" [4] \"integer yresolution\" [4]\n", kQuad));
  const std::string gated = dir.write(
      "g.pbrt", scene_text("Film \"gated\" \"integer xresolution\" [4] \"integer yresolution\" [4] \"float gatestart\" [1 2] "
                           "\"float gatewidth\" [1]\n",
                           kQuad));
  struct Case {
    std::string scene, fifo, regular;  // the FIFO's name, and the regular file holding the same format
  };
  // A render into a new FIFO with a reader on the other end: its run and what the reader got.
  auto into_fifo = [&](const Case& c, const std::string& flags, std::string* got) {
    const std::string fifo = dir.file(c.fifo);
    fs::remove(fifo);
    REQUIRE(mkfifo(fifo.c_str(), 0600) == 0);
    std::thread reader([&] {
      std::ifstream in(fifo, std::ios::binary);
      got->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    });
    Run r = run_tof(flags + " --outfile '" + fifo + "' '" + c.scene + "'");
    // Where it never opened the FIFO, a writer that comes and goes ends the
    // reader (fails with ENXIO where the reader is done already).
    const int unblock = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
    if (unblock >= 0) ::close(unblock);
    reader.join();
    struct stat st{};
    REQUIRE(stat(fifo.c_str(), &st) == 0);
    CHECK(S_ISFIFO(st.st_mode));
    return r;
  };
  // Streamed: the FIFO's reader gets the bytes the regular file holds.
  for (const Case& c : {Case{hist, "p", "r.txt"}, Case{hist, "p.txt", "r.txt"}, Case{hist, "p.npy", "r.npy"},
                        Case{image, "q", "r.npy"}, Case{image, "q.npy", "r.npy"}, Case{image, "q.png", "r.png"}}) {
    CAPTURE(c.scene);
    CAPTURE(c.fifo);
    const std::string regular = dir.file(c.regular);
    Run r = run_tof("--quiet --outfile '" + regular + "' '" + c.scene + "'");
    REQUIRE_MESSAGE(r.code == 0, r.out);
    std::string got;
    r = into_fifo(c, "--quiet", &got);
    CHECK_MESSAGE(r.code == 0, r.out);
    CHECK(!got.empty());
    CHECK(got == slurp(regular));
  }
  // Refused before rendering: the FIFO is never opened.
  for (const Case& c : {Case{image, "e.exr", ".exr"}, Case{image, "e.h5", ".h5"}, Case{hist, "e2.h5", ".h5"},
                        Case{hist, "e2.exr", ".exr"}, Case{gated, "e3.png", ".png"}}) {
    CAPTURE(c.fifo);
    std::string got;
    Run r = into_fifo(c, "", &got);
    CHECK(r.code == 2);
    CHECK(has(r.out, "\"" + dir.file(c.fifo) + "\" is a FIFO that cannot seek"));
    CHECK(has(r.out, "(or write " + c.regular + " to a regular file)"));
    CHECK(!has(r.out, "Rendering"));
    CHECK(got.empty());
  }
}

namespace {

// Runs toftracer to the end; its peak resident memory in MiB (wait4's
// ru_maxrss), -1 on a failed run.
double peak_mib_of_run(const std::vector<std::string>& args) {
  pid_t pid = spawn_tof(args);
  int st = 0;
  struct rusage ru{};
  REQUIRE(wait4(pid, &st, 0, &ru) == pid);
  if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) return -1;
  return double(ru.ru_maxrss) / 1024.0;
}

}  // namespace

TEST_CASE("--memory-budget bounds the film's memory over the fixed base, its output's buffers included; below one byte it is refused") {
  // The budget counted one host copy of a tile's accumulators, but up to
  // three are in flight (written, queued, spare): a 48 MiB budget peaked at
  // about 80 MiB over the fixed base (a 1-pixel film of the same bins).
  TempDir dir("budget");
  auto film = [](int res) {
    return "Film \"histogram\" \"integer xresolution\" [" + std::to_string(res) + "] \"integer yresolution\" [" +
           std::to_string(res) + "] \"float range\" [10] \"float binsize\" [0.001]\n";
  };
  const std::string base_scene = dir.write("base.pbrt", scene_text(film(1), kQuad));
  const std::string scene = dir.write("s.pbrt", scene_text(film(32), kQuad));  // 164 MB of accumulators
  const double base = peak_mib_of_run({"--quiet", "--spp", "1", "--outfile", dir.file("b.npy"), base_scene});
  const double peak = peak_mib_of_run({"--quiet", "--spp", "1", "--memory-budget", "48", "--outfile", dir.file("o.npy"), scene});
  MESSAGE("fixed base " << base << " MiB; 32x32 x 10^4 bins under --memory-budget 48: peak " << peak << " MiB");
  REQUIRE(base > 0);
  REQUIRE(peak > 0);
  CHECK(peak - base <= 48.0 + 8.0);  // 8 MiB: the writer's rows and the allocator's slack
  CHECK(fs::file_size(dir.file("o.npy")) == 128 + 32u * 32u * 10000u * 4u);
  // The output's buffers count too. A 4x4 film of 2*10^5 bins as text
  // (12.2 MiB of accumulators a pixel, 1.9 MB of text a pixel) under 16 MiB:
  // its table of bin labels (8 MB), its channel names (twice 6.4 MB), its
  // line's buffer and a pixel's values sat outside the budget: 28 MiB over
  // the base (12 MiB now). Under 13 MiB, one pixel's accumulators and the output's
  // 1.6 MB of values do not fit: refused, with the total.
  const std::string wide_film =
      "Film \"histogram\" \"integer xresolution\" [4] \"integer yresolution\" [4] \"float range\" [200] "
      "\"float binsize\" [0.001]\n";
  const std::string wide = dir.write("w.pbrt", scene_text(wide_film, kQuad));
  const std::string tiny = dir.write(
      "t.pbrt", scene_text("Film \"histogram\" \"integer xresolution\" [1] \"integer yresolution\" [1] "
                           "\"float range\" [10] \"float binsize\" [1]\n",
                           kQuad));
  const double tiny_base = peak_mib_of_run({"--quiet", "--spp", "1", "--outfile", dir.file("t0.txt"), tiny});
  const double wide_peak =
      peak_mib_of_run({"--quiet", "--spp", "1", "--memory-budget", "16", "--outfile", dir.file("w.txt"), wide});
  MESSAGE("fixed base " << tiny_base << " MiB; 4x4 x 2*10^5 bins as text under --memory-budget 16: peak " << wide_peak
                        << " MiB");
  REQUIRE(tiny_base > 0);
  REQUIRE(wide_peak > 0);
  CHECK(wide_peak - tiny_base <= 16.0 + 4.0);  // 4 MiB: the text's 1 MiB blocks (and their growth) and slack
  CHECK(fs::file_size(dir.file("w.txt")) > 16u * 200000u * 2u);
  Run w = run_tof("--quiet --memory-budget 13 --outfile '" + dir.file("w13.txt") + "' '" + wide + "'");
  CHECK(w.code == 2);
  CHECK_MESSAGE(has(w.out, "12.2 MiB of accumulators per pixel (on the device and in the host's tiles in flight) and "
                           "1.53 MiB for its output's buffers, 13.7 MiB in all, more than the memory budget of 13.0 MiB"),
                w.out);
  CHECK(!fs::exists(dir.file("w13.txt")));
  // One byte is 9.5e-7 MiB: 1e-7 rounded to no budget at all.
  Run r = run_tof("--quiet --memory-budget 1e-7 --outfile '" + dir.file("t.txt") + "' '" + base_scene + "'");
  CHECK(r.code == 2);
  CHECK(has(r.out, "--memory-budget 1e-7 is less than one byte"));
  CHECK(!fs::exists(dir.file("t.txt")));
}
