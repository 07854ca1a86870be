// Split renders and their merge (host/film/partial_film.h): for every film,
// the single render and the merge of its renders split by samples
// (--samples A:B), by pixels (--pixels A:B, raster order) or both are the
// same bytes (the accumulators are exact integers: kernels/shared/fixed_point.h);
// every sampler indexes samples absolutely, so a range starting at A draws
// what the single render drew; and the merge refuses parts that leave a gap,
// overlap, come from another render or are not partial films (exit 2).
//
// Scenes are small (8 x 6 pixels, a few samples): identity is exact, so it
// needs no sample count to be shown.
#include <doctest/doctest.h>

#include "cli_support.h"
#include "scene_texts.h"

#include <fstream>
#include <sstream>

using namespace tof_test;

namespace {

std::string scene(const std::string& film, const std::string& sampler = "Sampler \"random\" \"integer pixelsamples\" [12]",
                  const std::string& integrator = "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [3]") {
  return corner_scene_xy(film, sampler, integrator, 8, 6);
}

// Renders `sc` whole to ref.EXT, then as the parts (each a list of
// options, e.g. "--samples 0:5 --pixels 0:20"), merges them to m.EXT and
// compares the bytes.
void check_identity(const TempDir& dir, const std::string& sc, const std::string& ext,
                    const std::vector<std::string>& parts, const std::string& extra = "") {
  const std::string ref = dir.file("ref." + ext), merged = dir.file("m." + ext);
  auto r = run_tof("--quiet " + extra + " --outfile " + ref + " " + sc);
  REQUIRE_MESSAGE(r.code == 0, r.out);
  std::string list;
  for (std::size_t k = 0; k < parts.size(); ++k) {
    const std::string part = dir.file("part" + std::to_string(k) + ".tofpart");
    auto p = run_tof("--quiet " + extra + " " + parts[k] + " --outfile " + part + " " + sc);
    REQUIRE_MESSAGE(p.code == 0, parts[k] << ": " << p.out);
    list += " " + part;
  }
  auto m = run_tof("merge --quiet -o " + merged + list);
  REQUIRE_MESSAGE(m.code == 0, m.out);
  const std::string a = slurp(ref), b = slurp(merged);
  REQUIRE(a.size() > 100);
  CHECK_MESSAGE(a == b, ext << ": the merge of " << parts.size() << " parts differs from the single render");
}

const std::vector<std::string> kBySamples = {"--samples 0:5", "--samples 5:6", "--samples 6:12"};
const std::vector<std::string> kByPixels = {"--pixels 0:13", "--pixels 13:48"};
const std::vector<std::string> kMixed = {"--pixels 0:20", "--pixels 20:48 --samples 0:7",
                                         "--pixels 20:48 --samples 7:12"};

}  // namespace

TEST_CASE("split/merge: histogram (text, npy, HDF5, EXR) by samples, by pixels and both: byte-identical") {
  TempDir dir("split_hist");
  const std::string sc = dir.write("h.pbrt", scene("Film \"histogram\" \"float range\" [15] \"float binsize\" [0.1]"));
  check_identity(dir, sc, "txt", kBySamples);
  check_identity(dir, sc, "txt", kByPixels);
  check_identity(dir, sc, "txt", kMixed);
  check_identity(dir, sc, "npy", kBySamples);
  check_identity(dir, sc, "h5", kMixed);
  check_identity(dir, sc, "exr", kByPixels);
}

TEST_CASE("split/merge: raw histogram records (binsize 0) keep the single render's order") {
  TempDir dir("split_raw");
  const std::string sc = dir.write("r.pbrt", scene("Film \"histogram\" \"float range\" [15] \"float binsize\" [0]"));
  check_identity(dir, sc, "txt", kMixed);
}

TEST_CASE("split/merge: signal, groundtruth, cwtof and gated films") {
  TempDir dir("split_films");
  const std::string sig =
      dir.write("s.pbrt", scene("Film \"signal\" \"float frequencies\" [2e7 5e7] \"float phases\" [0 1.5707963]"));
  check_identity(dir, sig, "txt", kMixed);
  // Tiles of 16 pixels (--memory-budget 0.004): --pixels 0:20 ends on a
  // short tile, whose part stored the first pixels' values shifted (only
  // the tile's own accumulators are read now).
  check_identity(dir, sig, "txt", kMixed, "--memory-budget 0.004");
  const std::string gt = dir.write("g.pbrt", scene("Film \"groundtruth\""));
  check_identity(dir, gt, "txt", kMixed);
  // With the sensor model: its noise is keyed by pixel, so the merge draws it alike.
  const std::string cw = dir.write(
      "c.pbrt", scene("Film \"cwtof\" \"float frequencies\" [2e7 1e8] \"float electrons\" [1e4] \"bool shotnoise\" "
                      "[\"true\"] \"float readnoise\" [3] \"integer noiseseed\" [7] \"bool multipatherror\" [\"true\"]"));
  check_identity(dir, cw, "exr", kMixed);
  const std::string ga = dir.write("ga.pbrt", scene("Film \"gated\" \"float gatestart\" [4 5.5] \"float gatewidth\" [1.5 3]"));
  check_identity(dir, ga, "npy", kMixed);
}

TEST_CASE("split/merge: image film (a 2-pixel Gaussian filter gathers from neighbours) by samples and pixels") {
  TempDir dir("split_image");
  const std::string sc = dir.write(
      "i.pbrt", "PixelFilter \"gaussian\" \"float xwidth\" [2] \"float ywidth\" [2]\n" + scene("Film \"image\""));
  check_identity(dir, sc, "exr", kMixed);
  check_identity(dir, sc, "png", kByPixels);
  // Tiles of a few pixels (--memory-budget 0.0088: 13 pixels a band for the
  // single render, whose EXR output's buffers take 4.7 KiB of it; 28 for the
  // parts, whose partial films are not charged), shared by the parts' pixel
  // ranges as by the single render.
  check_identity(dir, sc, "exr", kMixed, "--memory-budget 0.0088");
  // --pixels 0:13 gathers row 0 and 5 pixels of row 1: it traces rows 0..3
  // (the halo of 2), 8 x 4 pixels, not the whole film.
  auto r = run_tof("--pixels 0:13 --outfile " + dir.file("p.tofpart") + " " + sc);
  REQUIRE_MESSAGE(r.code == 0, r.out);
  CHECK_MESSAGE(r.out.find(" 384 samples") != std::string::npos, r.out);  // 8 x 4 x 12
}

TEST_CASE("split/merge: every sampler draws sample A..B-1 as the single render does") {
  TempDir dir("split_samplers");
  const char* samplers[] = {
      "Sampler \"stratified\" \"integer xsamples\" [3] \"integer ysamples\" [4]",
      "Sampler \"lowdiscrepancy\" \"integer pixelsamples\" [12]",
      "Sampler \"halton\" \"integer pixelsamples\" [12]",
      "Sampler \"sobol\" \"integer pixelsamples\" [12]",
      "Sampler \"subrange\" \"integer pixelsamples\" [12] \"integer xcoordinates\" [1 6] \"integer ycoordinates\" [2 4]"};
  int k = 0;
  for (const char* s : samplers) {
    INFO(s);
    const std::string sc = dir.write("s" + std::to_string(k++) + ".pbrt",
                                     scene("Film \"histogram\" \"float range\" [15] \"float binsize\" [0.1]", s));
    check_identity(dir, sc, "txt", kMixed, "--seed 5");
  }
}

TEST_CASE("split/merge: tofbipath splits the same way") {
  TempDir dir("split_bdpt");
  const std::string sc = dir.write("b.pbrt", scene("Film \"histogram\" \"float range\" [15] \"float binsize\" [0.1]",
                                                   "Sampler \"random\" \"integer pixelsamples\" [12]",
                                                   "SurfaceIntegrator \"tofbipath\" \"integer maxdepth\" [3]"));
  check_identity(dir, sc, "txt", kMixed);
}

TEST_CASE("merge refuses a gap, an overlap, another render's part and a file that is not a part (exit 2)") {
  TempDir dir("merge_errors");
  const std::string film = "Film \"histogram\" \"float range\" [15] \"float binsize\" [0.1]";
  const std::string sc = dir.write("h.pbrt", scene(film));
  auto part = [&](const std::string& name, const std::string& opts, const std::string& s) {
    auto r = run_tof("--quiet " + opts + " --outfile " + dir.file(name) + " " + s);
    REQUIRE_MESSAGE(r.code == 0, r.out);
    return dir.file(name);
  };
  const std::string a = part("a.tofpart", "--samples 0:6", sc), b = part("b.tofpart", "--samples 6:12", sc);
  const std::string b2 = part("b2.tofpart", "--samples 4:12", sc);
  const std::string p = part("p.tofpart", "--samples 6:12 --pixels 0:40", sc);
  const std::string seed = part("seed.tofpart", "--samples 6:12 --seed 2", sc);
  std::string other_scene = scene(film);
  other_scene.replace(other_scene.find("[400 1 1000 1]"), 14, "[400 0.5 1000 0.5]");  // another Kd
  // The same scene path with other contents, then the same contents under another path.
  dir.write("h.pbrt", other_scene);
  const std::string other = part("other.tofpart", "--samples 6:12", sc);
  dir.write("h.pbrt", scene(film));
  const std::string moved = part("moved.tofpart", "--samples 6:12", dir.write("moved.pbrt", scene(film)));
  const std::string spp = part("spp.tofpart", "--samples 6:12 --spp 16", sc);
  const std::string out = dir.file("m.txt");
  auto merge = [&](const std::string& parts) { return run_tof("merge -o " + out + " " + parts); };

  auto gap = merge(a + " " + p);
  CHECK(gap.code == 2);
  CHECK_MESSAGE(has(gap.out, "a gap: no part holds samples [6, 12) of the pixels [40, 48)"), gap.out);
  auto overlap = merge(a + " " + b2);
  CHECK(overlap.code == 2);
  CHECK_MESSAGE(has(overlap.out, "overlap: both hold samples [4, 6) of the pixels [0, 48)"), overlap.out);
  auto s = merge(a + " " + seed);
  CHECK(s.code == 2);
  CHECK_MESSAGE(has(s.out, "not parts of one render: seeds 0 and 2"), s.out);
  auto o = merge(a + " " + other);
  CHECK(o.code == 2);
  CHECK_MESSAGE(has(o.out, "different scenes, film or integrator settings"), o.out);
  auto mv = merge(a + " " + moved);
  CHECK(mv.code == 2);
  CHECK_MESSAGE(has(mv.out, "render every part with the same scene path"), mv.out);
  auto n = merge(a + " " + spp);
  CHECK(n.code == 2);
  CHECK_MESSAGE(has(n.out, "12 and 16 samples per pixel"), n.out);
  auto wrong = merge(a + " " + sc);
  CHECK(wrong.code == 2);
  CHECK_MESSAGE(has(wrong.out, "not a partial film"), wrong.out);
  // A part cut short (an interrupted copy).
  const std::string whole = slurp(b);
  const std::string cut = dir.write("cut.tofpart", whole.substr(0, whole.size() / 2));
  auto c = merge(a + " " + cut);
  CHECK(c.code == 2);
  CHECK_MESSAGE(has(c.out, "cut short"), c.out);
  CHECK(!fs::exists(out));  // nothing half-written
  // The parts together merge.
  CHECK(merge(a + " " + b).code == 0);

  // Bad ranges and a partial film without a .tofpart name are bad options.
  auto r1 = run_tof("--quiet --samples 6:13 --outfile " + dir.file("x.tofpart") + " " + sc);
  CHECK(r1.code == 2);
  CHECK_MESSAGE(has(r1.out, "--samples 6:13: the range [A, B) must satisfy 0 <= A < B <= 12"), r1.out);
  auto r2 = run_tof("--quiet --pixels 5:5 --outfile " + dir.file("x.tofpart") + " " + sc);
  CHECK(r2.code == 2);
  auto r3 = run_tof("--quiet --samples 0:6 --outfile " + dir.file("x.txt") + " " + sc);
  CHECK(r3.code == 2);
  CHECK_MESSAGE(has(r3.out, "--outfile PART.tofpart"), r3.out);
}
