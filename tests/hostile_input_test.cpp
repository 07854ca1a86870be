// Hostile input on the newer surface: scene units, huge colours and cold
// blackbodies, damaged or mismatched partial films, partitions of a subrange
// sampler, degenerate film settings, strict integer options and the
// statistics line. Each case rendered a silent wrong result (exit 0) or said
// too little; each now ends in a clear message (a scene error at its
// file:line:col, exit 2) or in a right answer.
#include "render/quantity_format.h"
#include "scene/scene.h"
#include "flatten/flat_scene.h"

#include "cli_support.h"

#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <regex>
#include <string>
#include <vector>

using namespace tof_test;

namespace {

// A camera at the origin looking down +z at a 2 x 2 quad at z = 2, lit by a
// point light at z = 1; `film`, `world`, `light` and `options` replace parts.
std::string scene_text(const std::string& film, const std::string& world,
                       const std::string& light = "LightSource \"point\" \"point from\" [0 0 1] \"spectrum I\" [400 1 1000 1]\n",
                       const std::string& options = "") {
  return "LookAt 0 0 0  0 0 1  0 1 0\nCamera \"perspective\" \"float fov\" [40]\n" + film +
         "Sampler \"random\" \"integer pixelsamples\" [4]\nSurfaceIntegrator \"tofpath\" \"integer maxdepth\" [1]\n" +
         options + "WorldBegin\n" + light + world + "WorldEnd\n";
}
const char* kFilm =
    "Film \"histogram\" \"integer xresolution\" [4] \"integer yresolution\" [4] \"float range\" [10] \"float binsize\" [0.5]\n";
const char* kQuad =
    "Shape \"trianglemesh\" \"point P\" [-1 -1 2  1 -1 2  1 1 2  -1 1 2] \"integer indices\" [0 1 2 0 2 3]\n";

// Parses and flattens; returns the SceneError's message ("" if none).
std::string error_of(const std::string& text, double metres_per_unit = 1.0) {
  try {
    tof::ParseOptions po;
    po.metres_per_unit = metres_per_unit;
    auto sd = tof::parse_scene_string(text, "s.pbrt", po);
    tof::flatten_scene(sd, tof::FlattenOptions{});
  } catch (const tof::SceneError& e) {
    return e.what();
  }
  return "";
}

void refused(const std::string& text, const std::string& where, const std::string& what, double unit = 1.0) {
  const std::string e = error_of(text, unit);
  INFO("scene:\n" << text << "\nerror: " << e);
  CHECK(has(e, "s.pbrt:" + where + ": error: "));
  CHECK(has(e, what));
}

// Every (label, value) pair of a histogram file, pixel by pixel.
std::vector<double> values_of(const std::string& path) {
  std::vector<double> v;
  for (const auto& px : read_histogram(path))
    for (const auto& p : px.pairs) v.push_back(p.second);
  return v;
}

}  // namespace

TEST_CASE("a scene too small for the kernels' float arithmetic is refused; one just above it renders right") {
  // --scene-unit 1e-14 (and down to 1e-38) rendered an all-zero film with
  // exit 0: the ray-triangle distance, a product of three lengths, flushed
  // to zero. The 2-unit quad at 1e-11 m per unit (2.8e-11 m across) was
  // already 1e-3 off; at 1e-10 it is within 1e-7 of the metre scene.
  const std::string text = scene_text(kFilm, kQuad);
  for (double unit : {1e-11, 1e-14, 1e-20, 1e-38})
    refused(text, "8:1", "smaller than the 5.8e-11 m the kernels' float arithmetic resolves", unit);
  CHECK(error_of(text, 1e-10) == "");
  // The metre scene and the same scene at 1e-10 m per unit, its light's
  // intensity and the film's range scaled so that the film is the same
  // (radiance of a point light goes as I / d^2).
  TempDir dir("unit");
  auto render = [&](const std::string& name, const std::string& scene, const std::string& unit) {
    const std::string sp = dir.write(name + ".pbrt", scene), out = dir.file(name + ".txt");
    Run r = run_tof("--quiet --seed 3 --scene-unit " + unit + " --outfile '" + out + "' '" + sp + "'");
    REQUIRE_MESSAGE(r.code == 0, r.out);
    return values_of(out);
  };
  const auto ref = render("m", text, "1");
  const std::string small =
      scene_text("Film \"histogram\" \"integer xresolution\" [4] \"integer yresolution\" [4] \"float range\" [1e-9] "
                 "\"float binsize\" [5e-11]\n",
                 kQuad, "LightSource \"point\" \"point from\" [0 0 1] \"spectrum I\" [400 1e-20 1000 1e-20]\n");
  const auto got = render("small", small, "1e-10");
  REQUIRE(got.size() == ref.size());
  double total = 0, worst = 0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    total += ref[i];
    worst = std::max(worst, std::fabs(got[i] - ref[i]));
  }
  REQUIRE(total > 0.5);  // 16 pixels of about 0.08
  CHECK(worst < 1e-6);
}

TEST_CASE("an RGB colour whose upsampled spectrum leaves the float range is refused at its place") {
  // [3e38 0 0] rendered an all-zero film in the spectral mode: the
  // upsampling's scale 2 max(r, g, b) overflowed float, and the bands were NaN.
  refused(scene_text(kFilm, "Material \"matte\" \"rgb Kd\" [3e38 0 0]\n" + std::string(kQuad)), "8:18",
          "the rgb colour (3e+38, 0, 0) upsampled to a spectrum has the value NaN");
  refused(scene_text(kFilm, "Material \"matte\" \"rgb Kd\" [3e38 3e38 3e38]\n" + std::string(kQuad)), "8:18",
          "past the float range");
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"rgb I\" [3e38 1 1]\n"), "7:21", "upsampled to a spectrum");
  CHECK(error_of(scene_text(kFilm, "Material \"matte\" \"rgb Kd\" [1e30 0 0]\n" + std::string(kQuad))) == "");
}

TEST_CASE("a cold blackbody: black in the peak-normalised form, a clear error in pbrt-v2's form") {
  // "blackbody I" [1 1] was refused as "spectrum value -nan is past the float
  // range" (inf / inf in Planck's law). Relative to 555 nm, pbrt-v2's
  // normalisation, a 1 K body's 830 nm value is 10^(8587 / ln 10) = 1e3729
  // times larger: that cannot be rendered; the peak-normalised form is black.
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"blackbody I\" [1 1]\n"), "7:21",
          "blackbody [1 1]: this pbrt-v2 form is Planck's law relative to its value at 555 nm, and at 1 K its value at "
          "830 nm is 1e3729 times that");
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"blackbody I\" [1 1]\n"), "7:21",
          "the pbrt-v3 form \"blackbody\" [1], normalised to its peak, renders a cold body black");
  // 10 K: 1e372 (c2 / T (1/555 - 1/830) / ln 10, less 5 log10(830 / 555)).
  refused(scene_text(kFilm, kQuad, "LightSource \"point\" \"blackbody I\" [10 2]\n"), "7:21", "is 1e372 times that");
  TempDir dir("cold");
  for (const char* bb : {"[1]", "[1e-30]"}) {
    const std::string sp = dir.write("bb.pbrt", scene_text(kFilm, kQuad, std::string("LightSource \"point\" \"blackbody I\" ") + bb + "\n"));
    Run r = run_tof("--quiet --outfile '" + dir.file("bb.txt") + "' '" + sp + "'");
    INFO(bb << ": " << r.out);
    REQUIRE(r.code == 0);
    const auto v = values_of(dir.file("bb.txt"));
    REQUIRE(v.size() == 16 * 20);
    for (double x : v) CHECK(x == 0.0);
  }
  // A warm body still renders light (5000 K, peak-normalised).
  const std::string sp = dir.write("warm.pbrt", scene_text(kFilm, kQuad, "LightSource \"point\" \"blackbody I\" [5000]\n"));
  Run r = run_tof("--quiet --outfile '" + dir.file("warm.txt") + "' '" + sp + "'");
  REQUIRE_MESSAGE(r.code == 0, r.out);
  double total = 0;
  for (double x : values_of(dir.file("warm.txt"))) total += x;
  CHECK(total > 0.1);
}

TEST_CASE("integer options take decimal digits alone") {
  // --spp 0x10 and --spp " 16" rendered 16 samples (CLI11 reads hex, binary,
  // a sign and spaces).
  TempDir dir("intopts");
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  struct Case {
    std::string args, message;
  };
  const Case cases[] = {
      {"--spp 0x10", "--spp: expected a whole number in decimal digits (1 to 2147483647), got \"0x10\""},
      {"--spp ' 16'", "got \" 16\""},
      {"--spp '16 '", "got \"16 \""},
      {"--spp +16", "got \"+16\""},
      {"--spp 2147483648", "Value 2147483648 not in range 1 to 2147483647"},
      {"--seed 0x10", "--seed: expected a whole number in decimal digits"},
      {"--seed -1", "--seed: expected a whole number in decimal digits"},
      {"--seed 4294967296", "Value 4294967296 not in range 0 to 4294967295"},
      {"--nbands 0x10", "--nbands: expected a whole number"},
      {"--local-size ' 8'", "--local-size: expected a whole number"},
      {"--batch-paths 0x100", "--batch-paths: expected a whole number"},
  };
  for (const auto& c : cases) {
    Run r = run_tof("--check " + c.args + " '" + sp + "'");
    INFO(c.args << ":\n" << r.out);
    CHECK(r.code == 2);
    CHECK(has(r.out, c.message));
  }
  for (const char* ok : {"--spp 16", "--seed 4294967295", "--nbands 8", "--spp 007"}) {
    Run r = run_tof(std::string("--check ") + ok + " '" + sp + "'");
    INFO(ok << ":\n" << r.out);
    CHECK(r.code == 0);
  }
}

TEST_CASE("the statistics line gives rays per second with a unit that fits, and sizes in bytes that say something") {
  CHECK(tof::format_si(465.0, "rays/s") == "465 rays/s");
  CHECK(tof::format_si(0.5, "rays/s") == "0.5 rays/s");
  CHECK(tof::format_si(2460.0, "rays/s") == "2.46 krays/s");
  CHECK(tof::format_si(99960.0, "rays/s") == "100 krays/s");
  CHECK(tof::format_si(999700.0, "rays/s") == "1.00 Mrays/s");
  CHECK(tof::format_si(1.234e9, "rays/s") == "1.23 Grays/s");
  CHECK(tof::format_bytes(16.0) == "16 bytes");
  CHECK(tof::format_bytes(1.0) == "1 byte");
  CHECK(tof::format_bytes(0.25 * 1048576) == "256.0 KiB");
  CHECK(tof::format_bytes(305.2 * 1048576) == "305.2 MiB");
  CHECK(tof::format_bytes(1.5 * 1048576) == "1.50 MiB");
  CHECK(tof::format_bytes(3.0 * 1073741824.0) == "3.00 GiB");
  // A 4 x 4 render traces 128 rays: it read "0.00 Mrays/s".
  TempDir dir("stats");
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  Run r = run_tof("--outfile '" + dir.file("o.txt") + "' '" + sp + "'");
  REQUIRE_MESSAGE(r.code == 0, r.out);
  INFO(r.out);
  CHECK(has(r.out, "64 samples, 128 rays, "));
  CHECK(!has(r.out, "0.00 Mrays/s"));
  std::smatch m;
  const std::string out = r.out;
  REQUIRE(std::regex_search(out, m, std::regex(R"(128 rays, ([0-9.]+) ([kMG]?)rays/s, 1 tile, peak memory ([0-9.]+) (MiB|GiB) )")));
  const double rate = std::stod(m[1].str()) * (m[2] == "k" ? 1e3 : m[2] == "M" ? 1e6 : m[2] == "G" ? 1e9 : 1.0);
  CHECK(rate > 0.0);
}

namespace {

// Renders `args` of scene file `sp` into `out`; requires success.
void render_part(const std::string& sp, const std::string& args, const std::string& out) {
  Run r = run_tof("--quiet " + args + " --outfile '" + out + "' '" + sp + "'");
  REQUIRE_MESSAGE(r.code == 0, args << ": " << r.out);
}

}  // namespace

TEST_CASE("a partial film carries a checksum: a flipped bit in its data is refused by merge, nothing written") {
  TempDir dir("flip");
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  const std::string a = dir.file("a.tofpart"), b = dir.file("b.tofpart"), out = dir.file("m.txt");
  render_part(sp, "--samples 0:2", a);
  render_part(sp, "--samples 2:4", b);
  Run ok = run_tof("merge --quiet -o '" + out + "' '" + a + "' '" + b + "'");
  REQUIRE_MESSAGE(ok.code == 0, ok.out);
  const std::string good = slurp(b);
  // 16 pixels x (20 bins + the energy past the range) x 16 bytes of data,
  // each after its u32 raster id, then "TOFEND\0\0", the count and 32 bytes.
  const std::size_t data = 16 * (4 + 21 * 16), trailer = 16 + 32;
  REQUIRE(good.size() > data + trailer);
  const std::size_t first = good.size() - trailer - data;
  for (std::size_t at : {first + 4, first + data / 2, first + data - 1, good.size() - 40, good.size() - 1}) {
    for (int bit : {0, 6}) {
      std::string bad = good;
      bad[at] = char(bad[at] ^ (1 << bit));
      const std::string flipped = dir.write("flip.tofpart", bad);
      fs::remove(out);
      Run r = run_tof("merge -o '" + out + "' '" + a + "' '" + flipped + "'");
      INFO("byte " << at << " of " << good.size() << ", bit " << bit << ": " << r.out);
      CHECK(r.code == 2);
      CHECK(has(r.out, "flip.tofpart: the partial film's data does not match its checksum (SHA-256)"));
      CHECK(!fs::exists(out));
    }
  }
  // A part from before the checksum (format version 1) says so.
  std::string old = good;
  old[8] = 1;
  const std::string v1 = dir.write("v1.tofpart", old);
  Run r = run_tof("merge -o '" + out + "' '" + a + "' '" + v1 + "'");
  INFO(r.out);
  CHECK(r.code == 2);
  CHECK(has(r.out, "v1.tofpart: partial film format version 1, this toftracer reads version 2 (from version 2 on a "
                   "part carries a checksum of its data): render the part again"));
}

TEST_CASE("parts from the lanes kernel and from the per-path kernels do not merge") {
  // They merged with exit 0 into a film that matched neither single render
  // (the lanes kernel agrees with the others to rounding only). The fused
  // and wavefront schedules give the same bytes (schedule_test), so their
  // parts do merge.
  TempDir dir("kernels");
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  const std::string lanes = dir.file("lanes.tofpart"), fused_a = dir.file("fused_a.tofpart"),
                    fused_b = dir.file("fused_b.tofpart"), out = dir.file("m.txt"), single = dir.file("single.txt");
  render_part(sp, "--samples 0:2 --schedule lanes", lanes);
  render_part(sp, "--samples 0:2 --schedule fused", fused_a);
  render_part(sp, "--samples 2:4 --schedule fused", fused_b);
  Run r = run_tof("merge -o '" + out + "' '" + lanes + "' '" + fused_b + "'");
  INFO(r.out);
  CHECK(r.code == 2);
  CHECK(has(r.out, "are not parts of one render: rendered by the lanes kernel (--schedule lanes) and by the per-path "
                   "kernels (--schedule fused or wavefront), whose results agree to rounding, not bit for bit"));
  CHECK(!fs::exists(out));
  Run m = run_tof("merge --quiet -o '" + out + "' '" + fused_a + "' '" + fused_b + "'");
  REQUIRE_MESSAGE(m.code == 0, m.out);
  render_part(sp, "--schedule fused", single);
  CHECK(slurp(out) == slurp(single));
}

TEST_CASE("a subrange sampler's partition: a --pixels range without sampled pixels is an empty part that merges") {
  // --pixels 0:9 was refused ("holds none of the pixels the sampler
  // selects"), and merging the other parts was refused as a gap: the
  // partition could never merge.
  TempDir dir("subrange");
  const std::string text = scene_text(kFilm, kQuad);
  const std::string sub = std::regex_replace(
      text, std::regex(R"(Sampler "random" "integer pixelsamples" \[4\])"),
      "Sampler \"subrange\" \"integer pixelsamples\" [4] \"integer xcoordinates\" [1 2] \"integer ycoordinates\" [2 3]");
  REQUIRE(sub != text);
  const std::string sp = dir.write("sub.pbrt", sub);  // pixels (1, 2) and (2, 3): raster ids 9 and 14
  const std::string single = dir.file("single.txt"), out = dir.file("m.txt");
  render_part(sp, "", single);
  const std::string p0 = dir.file("p0.tofpart"), p1 = dir.file("p1.tofpart"), p2 = dir.file("p2.tofpart"),
                    p3 = dir.file("p3.tofpart");
  render_part(sp, "--pixels 0:9", p0);  // empty
  render_part(sp, "--pixels 9:10", p1);
  render_part(sp, "--pixels 10:14", p2);  // empty
  render_part(sp, "--pixels 14:16", p3);
  Run m = run_tof("merge -o '" + out + "' '" + p0 + "' '" + p1 + "' '" + p2 + "' '" + p3 + "'");
  REQUIRE_MESSAGE(m.code == 0, m.out);
  CHECK(has(m.out, "4 parts, 2 pixels"));
  CHECK(slurp(out) == slurp(single));
  REQUIRE(read_histogram(out).size() == 2);
  // Without the empty parts it is still a gap.
  Run g = run_tof("merge -o '" + dir.file("g.txt") + "' '" + p1 + "' '" + p3 + "'");
  CHECK(g.code == 2);
  CHECK(has(g.out, "a gap: no part holds samples [0, 4) of the pixels [0, 9)"));
}

TEST_CASE("messages: degenerate cwtof phases at their place, the groundtruth warning's place, a budget in bytes") {
  // Phases equal or pi apart modulo 2 pi exited 1 without a place
  // ("film \"cwtof\": the phases do not determine amplitude and phase").
  const std::string cw = "Film \"cwtof\" \"integer xresolution\" [4] \"integer yresolution\" [4] \"float frequencies\" [2e7] ";
  for (const char* phases : {"[0 3.14159265358979 0]", "[1 1 1]", "[0 3.14159265358979 6.28318530717959 9.42477796076938]"})
    refused(scene_text(cw + "\"float phases\" " + phases + "\n", kQuad), "3:92",
            "film \"cwtof\": these \"phases\" do not determine amplitude and phase (they are equal, or pi apart, modulo 2 pi)");
  CHECK(error_of(scene_text(cw + "\"float phases\" [0 1 2]\n", kQuad)) == "");
  CHECK(error_of(scene_text(cw + "\n", kQuad)) == "");
  // The groundtruth film implies the renderer: its warning about tofpath
  // was located at "<unknown>:".
  TempDir dir("messages");
  const std::string gt = dir.write(
      "gt.pbrt", scene_text("Film \"groundtruth\" \"integer xresolution\" [4] \"integer yresolution\" [4]\n", kQuad));
  Run r = run_tof("--check '" + gt + "'");
  INFO(r.out);
  CHECK(r.code == 0);
  CHECK(has(r.out, gt + ":3:1: warning: the groundtruth renderer is meant for \"tofdirect\""));
  CHECK(!has(r.out, "<unknown>"));
  // With a Renderer line it is that line's.
  const std::string gt2 = dir.write("gt2.pbrt", "Renderer \"groundtruth\"\n" + scene_text(kFilm, kQuad));
  Run r2 = run_tof("--check '" + gt2 + "'");
  CHECK(has(r2.out, gt2 + ":1:1: warning: the groundtruth renderer is meant for \"tofdirect\""));
  // "needs 0.0 MiB of accumulators per pixel ... more than the memory budget
  // of 0.0 MiB": 21 values x 64 bytes (a 16-byte accumulator on the device
  // and in three host copies of the tiles in flight), and the text output's
  // 20 bins x 48 bytes (a label of 40 bytes and a value of 8).
  const std::string sp = dir.write("s.pbrt", scene_text(kFilm, kQuad));
  Run b = run_tof("--quiet --memory-budget 0.0001 --outfile '" + dir.file("o.txt") + "' '" + sp + "'");
  INFO(b.out);
  CHECK(b.code == 2);
  CHECK(has(b.out, "the histogram film needs 1.31 KiB of accumulators per pixel (on the device and in the host's "
                   "tiles in flight) and 960 bytes for its output's buffers, 2.25 KiB in all, more than the memory "
                   "budget of 104 bytes"));
}
