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
#include "film/exr_writer.h"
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


// A 12 x 12 view of a floor of material `floor` (its uv 0..4), a wall of
// material `wall` and a sphere of material `sphere`, lit by a point light,
// an emitting sphere and an emitting quad (MIS where a glossy lobe sees
// them); `pre`: texture and named-material statements, `extra`: more
// shapes; v3: pbrt-v3 syntax.
std::string material_room(const std::string& pre, const std::string& floor, const std::string& wall,
                          const std::string& sphere, const std::string& extra, bool v3) {
  const std::string P = v3 ? "\"point3 P\"" : "\"point P\"";
  return std::string("LookAt 2 2 2 0 0.5 1 0 0 1\nCamera \"perspective\" \"float fov\" [60]\n") +
         "Film \"histogram\" \"float range\" [30] \"float binsize\" [0.1] \"integer xresolution\" [12] "
         "\"integer yresolution\" [12]\n" +
         (v3 ? "Integrator \"pathtof\"" : "SurfaceIntegrator \"tofpath\"") +
         " \"integer maxdepth\" [6]\nSampler \"random\" \"integer pixelsamples\" [64]\nWorldBegin\n"
         "LightSource \"point\" " + (v3 ? "\"point3 from\"" : "\"point from\"") + " [2 2 2] \"rgb I\" [3 3 3]\n"
         "AttributeBegin\n  AreaLightSource \"diffuse\" \"rgb L\" [2 2 2]\n  Translate 3 3 4\n"
         "  Shape \"sphere\" \"float radius\" [0.3]\nAttributeEnd\n"
         "AttributeBegin\n  AreaLightSource \"diffuse\" \"rgb L\" [3 3 3]\n  Material \"matte\" \"rgb Kd\" [0 0 0]\n"
         "  Shape \"trianglemesh\" " + P + " [1 3 3  2 3 3  2 4 3  1 4 3] \"integer indices\" [0 2 1 0 3 2]\n"
         "AttributeEnd\n" + pre + "Material " + floor + "\nShape \"trianglemesh\" " + P +
         " [6 0 0 6 6 0 0 6 0 0 0 0] \"integer indices\" [0 1 2 0 2 3] " +
         (v3 ? "\"point2 uv\"" : "\"float uv\"") + " [0 0 4 0 4 4 0 4]\nMaterial " + wall +
         "\nShape \"trianglemesh\" " + P + " [0 0 6 0 0 0 0 6 0 0 6 6] \"integer indices\" [0 1 2 0 2 3] " +
         (v3 ? "\"point2 uv\"" : "\"float uv\"") + " [0 0 4 0 4 4 0 4]\n" + extra + "Material " + sphere +
         "\nTranslate 1 1 0.5\nShape \"sphere\" \"float radius\" [0.4]\nWorldEnd\n";
}

// A sphere of material `mat` at (x, y, z), radius r, for material_room's extra.
std::string ball(const std::string& mat, const std::string& at, const std::string& r) {
  return "AttributeBegin\n  Material " + mat + "\n  Translate " + at + "\n  Shape \"sphere\" \"float radius\" [" + r +
         "]\nAttributeEnd\n";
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

// The lanes kernel (kernels/stages/trace_lanes.cl) computes shade_path's
// operations for Lambertian materials per component in vector types, and
// calls shade_path's own vertex (shade_vertex) lane by lane for the other
// materials, with the same random numbers: its results are the scalar
// kernels' to rounding. Float32 rounding differs by ~1e-7 an operation and a
// path takes a few hundred, so a pixel's total may differ by 1e-5
// (relative); a record whose length lies within rounding of a bin edge may
// land in the neighbouring bin, which the looser bound on the bins allows
// (measured: 3e-8 on these 12 x 12 films, 1.2e-4 on the 100 x 100 corner).
TEST_CASE("lanes: scenes of every material kind agree with the scalar kernels to rounding") {
  TempDir dir("schedule_lanes");
  const std::string hist = "Film \"histogram\" \"float range\" [20] \"float binsize\" [0.1]";
  const std::string path = "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]";
  struct Case {
    std::string name, scene;
    bool auto_lanes = false;  // also: --schedule auto picks lanes on this CPU (resolve_schedule)
  };
  std::string coloured = corner_scene(hist, "Sampler \"stratified\" \"integer xsamples\" [8] \"integer ysamples\" [8]",
                                      path, 12);
  const std::string grey = "\"spectrum Kd\" [400 1 1000 1]";
  REQUIRE(coloured.find(grey) != std::string::npos);
  coloured.replace(coloured.find(grey), grey.size(), "\"spectrum Kd\" [400 0.3 700 0.9 1000 0.5]");  // 16 bands
  // The corner's point light as a spot aimed at the corner, its cone and
  // falloff edge inside the picture.
  std::string spot = corner_scene(hist, "Sampler \"random\" \"integer pixelsamples\" [64]", path, 12);
  const std::string point = "LightSource \"point\" \"point from\" [2 2 2]";
  REQUIRE(spot.find(point) != std::string::npos);
  spot.replace(spot.find(point), point.size(),
               "LightSource \"spot\" \"point from\" [2 2 2] \"point to\" [0 0.5 1] \"float coneangle\" [20] "
               "\"float conedeltaangle\" [8]");
  // The point light beside a black spherical area light (emission records,
  // two lights: light_sample lane by lane, with its numbers).
  std::string lit = corner_scene(hist, "Sampler \"random\" \"integer pixelsamples\" [64]", path, 12);
  REQUIRE(lit.find("WorldEnd") != std::string::npos);
  lit.replace(lit.find("WorldEnd"), 8,
              "AttributeBegin\n  AreaLightSource \"diffuse\" \"spectrum L\" [400 3 1000 3]\n"
              "  Material \"matte\" \"spectrum Kd\" [400 0 1000 0]\n  Translate 1.2 1.5 0.8\n"
              "  Shape \"sphere\" \"float radius\" [0.25]\nAttributeEnd\nWorldEnd");
  // Emitting triangles (lanes_area_light_sample): a two-sided quad beside the
  // point light (a packet's lanes pick either: in lanes and lane by lane),
  // and a one-sided quad as the only light (every lane in lanes).
  const std::string quad =
      "AttributeBegin\n  AreaLightSource \"diffuse\" \"spectrum L\" [400 4 1000 4] \"bool twosided\" [BOTHSIDES]\n"
      "  Material \"matte\" \"spectrum Kd\" [400 0 1000 0]\n"
      "  Shape \"trianglemesh\" \"point P\" [1 1 2.5  2 1 2.5  2 2 2.5  1 2 2.5] \"integer indices\" [0 2 1 0 3 2]\n"
      "AttributeEnd\nWorldEnd";
  auto with_quad = [&](bool twosided) {
    std::string q = quad;
    q.replace(q.find("BOTHSIDES"), 9, twosided ? "\"true\"" : "\"false\"");
    std::string sc = corner_scene(hist, "Sampler \"random\" \"integer pixelsamples\" [64]", path, 12);
    REQUIRE(sc.find("WorldEnd") != std::string::npos);
    sc.replace(sc.find("WorldEnd"), 8, q);
    return sc;
  };
  const std::string quad_point = with_quad(true);
  std::string quad_only = with_quad(false);
  const std::size_t light_at = quad_only.find(point), light_end = quad_only.find("\nMaterial", light_at);
  REQUIRE(light_end != std::string::npos);
  quad_only.erase(light_at, light_end - light_at);  // the point light and its spectra
  // A thin lens (camera_sample lane by lane, at each batch's pixel offset).
  std::string lens = corner_scene(hist, "Sampler \"random\" \"integer pixelsamples\" [64]", path, 12);
  const std::string cam = "Camera \"perspective\" \"float fov\" [60]";
  REQUIRE(lens.find(cam) != std::string::npos);
  lens.replace(lens.find(cam), cam.size(), cam + " \"float lensradius\" [0.05] \"float focaldistance\" [3]");
  // A rough metal floor and a plastic wall (Trowbridge-Reitz lobes): those
  // lanes take bsdf_eval / bsdf_sample lane by lane, the matte wall's stay in
  // vectors, the three in one packet.
  std::string glossy = corner_scene(hist, "Sampler \"random\" \"integer pixelsamples\" [64]", path, 12);
  {
    const std::string shape = "Shape \"trianglemesh\"";
    const std::size_t floor_at = glossy.find(shape), wall_at = glossy.find(shape, floor_at + 1),
                      matte_at = glossy.find(shape, wall_at + 1);
    REQUIRE(matte_at != std::string::npos);
    glossy.insert(matte_at, "Material \"matte\" \"spectrum Kd\" [400 0.8 1000 0.8]\n");
    glossy.insert(wall_at, "Material \"plastic\" \"float roughness\" [0.2]\n");
    glossy.insert(floor_at, "Material \"metal\" \"float roughness\" [0.1]\n");
  }
  // The same in pbrt-v3 syntax: pbrt-v3's Trowbridge-Reitz metal and plastic.
  std::string glossy_v3 = glossy;
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"SurfaceIntegrator \"tofpath\"", "Integrator \"pathtof\""},
                                 std::pair<std::string, std::string>{"\"point P\"", "\"point3 P\""}}) {
    REQUIRE(glossy_v3.find(from) != std::string::npos);
    for (std::size_t at = glossy_v3.find(from); at != std::string::npos; at = glossy_v3.find(from, at + to.size()))
      glossy_v3.replace(at, from.size(), to);
  }
  // Textured reflectances (material_at lane by lane): a matte 2D
  // checkerboard with black checks on the back wall (those lanes end, as a
  // black material), a plastic side wall whose Kd and Ks are a 3D
  // checkerboard of spectra through a mix texture (bsdf_eval / bsdf_sample
  // with the textured values), beside the untextured rough metal floor.
  std::string textured = corner_scene(hist, "Sampler \"random\" \"integer pixelsamples\" [64]", path, 12);
  {
    const std::string shape = "Shape \"trianglemesh\"";
    const std::size_t floor_at = textured.find(shape), wall_at = textured.find(shape, floor_at + 1),
                      side_at = textured.find(shape, wall_at + 1);
    REQUIRE(side_at != std::string::npos);
    textured.insert(side_at,
                    "Texture \"c3\" \"float\" \"checkerboard\" \"integer dimension\" [3] \"float tex1\" [0.3] "
                    "\"float tex2\" [0.9]\nTexture \"k\" \"spectrum\" \"mix\" \"spectrum tex1\" [400 0.1 1000 0.9] "
                    "\"spectrum tex2\" [400 0.8 1000 0.2] \"texture amount\" \"c3\"\n"
                    "Material \"plastic\" \"texture Kd\" \"k\" \"texture Ks\" \"k\" \"float roughness\" [0.2]\n");
    textured.insert(wall_at,
                    "Texture \"c\" \"spectrum\" \"checkerboard\" \"float uscale\" [4] \"float vscale\" [4] "
                    "\"spectrum tex1\" [400 0.7 1000 0.7] \"spectrum tex2\" [400 0 1000 0]\n"
                    "Material \"matte\" \"texture Kd\" \"c\"\n");
    textured.insert(floor_at, "Material \"metal\" \"float roughness\" [0.1]\n");
  }
  // Every other light kind, two scenes (two kernel feature sets; the first's
  // fused program is the one lights_test's mapped infinite lights build),
  // the camera turned to look out of the corner so that its rays escape and
  // see the sky (shade_path's escaped specular rays; escaped bounces see
  // nothing, no MIS). "maps": an environment map (its light samples and the
  // sky seen), a goniometric and a projection light (their texels: light
  // maps) and a distant light beside the point light; "sky": a uniform
  // infinite light, a distant light, and area lights on a disk and a
  // cylinder (light_sample lane by lane). Each light is a share of the
  // film: without it, the histogram moves by a relative L2 of 0.047
  // (projection, the least) to 0.92 (the map); another seed moves it by
  // 0.48 ("maps") and 0.21 ("sky"), the Monte Carlo noise. Lanes and the
  // scalar kernels use the same numbers: they agree to rounding (measured
  // 6e-9 and 2e-11), far inside both, so the bound below fails if a kind is
  // missed or mis-weighted in lanes.
  {
    std::vector<tof::ExrChannel> sky(3), map(3);
    const char* names[] = {"R", "G", "B"};
    const float texels[8][3] = {{1, 0.5f, 0.2f}, {0.2f, 1, 0.5f}, {0.5f, 0.2f, 1}, {1, 1, 1},
                                {2, 2, 2},       {0.5f, 0.5f, 0.5f}, {0.1f, 0.1f, 0.1f}, {3, 1, 1}};
    for (int c = 0; c < 3; ++c) {
      sky[c].name = map[c].name = names[c];
      for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 8; ++x) sky[c].data.push_back(c == 0 ? 0.2f + 0.1f * x : c == 1 ? 0.6f - 0.1f * y : 0.3f);
      sky[c].data[1 * 8 + 2] = 4.0f - float(c);  // a bright texel
      for (const auto& t : texels) map[c].data.push_back(t[c]);
    }
    tof::write_exr(dir.file("sky.exr"), 8, 4, sky);
    tof::write_exr(dir.file("map.exr"), 4, 2, map);
  }
  auto outwards = [&](const std::string& lights) {
    std::string sc = corner_scene(hist, "Sampler \"random\" \"integer pixelsamples\" [64]", path, 12);
    const std::string look = "LookAt 2 2 2 0 0.5 1 0 0 1", after_lights = "\nMaterial";
    REQUIRE(sc.find(look) == 0);
    sc.replace(0, look.size(), "LookAt 2 2 1.5  5 5 1.8  0 0 1");
    REQUIRE(sc.find(after_lights) != std::string::npos);
    sc.insert(sc.find(after_lights) + 1, lights);
    return sc;
  };
  const std::string maps = outwards(
      "LightSource \"infinite\" \"string mapname\" \"sky.exr\" \"spectrum L\" [400 1 1000 1]\n"
      "AttributeBegin\n  Translate 3 3 2\n"
      "  LightSource \"goniometric\" \"string mapname\" \"map.exr\" \"spectrum I\" [400 4 1000 4]\nAttributeEnd\n"
      "LightSource \"projection\" \"string mapname\" \"map.exr\" \"float fov\" [40] \"point from\" [2 2 2] "
      "\"point to\" [4 4 0] \"spectrum I\" [400 8 1000 8]\n"
      "LightSource \"distant\" \"point from\" [1 2 3] \"point to\" [0 0 0] \"spectrum L\" [400 1 1000 1]\n");
  const std::string sky = outwards(
      "LightSource \"infinite\" \"spectrum L\" [400 1 1000 1]\n"
      "LightSource \"distant\" \"point from\" [1 2 3] \"point to\" [0 0 0] \"spectrum L\" [400 4 1000 4]\n"
      "AttributeBegin\n  AreaLightSource \"diffuse\" \"spectrum L\" [400 8 1000 8]\n"
      "  Material \"matte\" \"spectrum Kd\" [400 0 1000 0]\n  Translate 3.5 3 0.8\n  Rotate 30 1 0 0\n"
      "  Shape \"disk\" \"float radius\" [0.3]\nAttributeEnd\n"
      "AttributeBegin\n  AreaLightSource \"diffuse\" \"spectrum L\" [400 1 1000 1] \"bool twosided\" \"true\"\n"
      "  Material \"matte\" \"spectrum Kd\" [400 0 1000 0]\n  Translate 3 4 0.2\n"
      "  Shape \"cylinder\" \"float radius\" [0.2] \"float zmin\" [0] \"float zmax\" [0.6]\nAttributeEnd\n");
  // Every other material kind: the lanes of those materials are
  // shade_vertex's (kernels/common/vertex.cl), lane by lane, with the fused
  // kernel's numbers, so they too agree to rounding (measured: pixel totals
  // within 4e-6, the bins' relative L2 difference 5e-7; with other numbers
  // they would differ by the noise, several per cent a pixel at 64
  // samples). One pbrt-v3 scene, one program each way: a plastic floor of
  // textured roughness under the two area lights and a uniform sky (MIS:
  // its light samples and the emitters its BSDF rays hit, the sky its
  // escaped BSDF rays see, weighted), a wall mixing matte and
  // plastic by a checkerboard, a rough glass sphere (microfacet
  // transmission, the optical path length inside), a mirror, an uber sphere
  // of opacity 0.5, a translucent and a substrate sphere, a bump-mapped
  // Oren-Nayar one, an anisotropic metal one (dpdu), a disney one with
  // spectrans, and a quad with checkerboard cut-outs above them (alpha:
  // the packet traversal drops the rejected candidates of camera, bounce
  // and shadow rays).
  const std::string pre =
      "LightSource \"infinite\" \"rgb L\" [0.5 0.5 0.5]\n"
      "Texture \"cut\" \"float\" \"checkerboard\" \"float uscale\" [4] \"float vscale\" [4] \"float tex1\" [0] "
      "\"float tex2\" [1]\n"
      "Texture \"ck\" \"spectrum\" \"checkerboard\" \"float uscale\" [4] \"float vscale\" [4]\n"
      "Texture \"bmp\" \"float\" \"checkerboard\" \"float uscale\" [8] \"float vscale\" [8] \"float tex1\" [0] "
      "\"float tex2\" [0.02]\nTexture \"rg\" \"float\" \"checkerboard\" \"float uscale\" [4] \"float vscale\" [4] "
      "\"float tex1\" [0.02] \"float tex2\" [0.3]\n"
      "MakeNamedMaterial \"a\" \"string type\" [\"matte\"] \"rgb Kd\" [0.8 0.2 0.2]\n"
      "MakeNamedMaterial \"b\" \"string type\" [\"plastic\"] \"float roughness\" [0.1]\n";
  const std::string extra =
      ball("\"mirror\"", "0.4 2.2 0.5", "0.3") +
      ball("\"uber\" \"rgb Kd\" [0.3 0.3 0.3] \"rgb Ks\" [0.2 0.2 0.2] \"rgb opacity\" [0.5 0.5 0.5]", "1.6 0.4 0.35",
           "0.3") +
      ball("\"translucent\" \"rgb Kd\" [0.4 0.4 0.4] \"rgb Ks\" [0.2 0.2 0.2] \"rgb reflect\" [0.5 0.5 0.5] "
           "\"rgb transmit\" [0.5 0.5 0.5]",
           "0.3 0.6 1.2", "0.25") +
      ball("\"substrate\" \"rgb Kd\" [0.5 0.5 0.5] \"rgb Ks\" [0.1 0.1 0.1]", "1.0 2.0 0.3", "0.3") +
      ball("\"matte\" \"rgb Kd\" [0.6 0.6 0.6] \"float sigma\" [20] \"texture bumpmap\" \"bmp\"", "0.5 0.4 0.3", "0.3") +
      ball("\"metal\" \"float uroughness\" [0.05] \"float vroughness\" [0.3]", "1.8 1.2 0.3", "0.3") +
      ball("\"disney\" \"float spectrans\" [0.8]", "0.4 1.3 1.0", "0.25") +
      "AttributeBegin\n  Material \"matte\" \"rgb Kd\" [0.7 0.7 0.7]\n  Shape \"trianglemesh\" \"point3 P\" "
      "[0.2 1.5 1.4  1.4 1.5 1.4  1.4 2.7 1.4  0.2 2.7 1.4] \"integer indices\" [0 1 2 0 2 3] \"point2 uv\" "
      "[0 0 1 0 1 1 0 1] \"texture alpha\" \"cut\"\nAttributeEnd\n";
  const std::string materials =
      material_room(pre, "\"plastic\" \"rgb Kd\" [0.3 0.3 0.3] \"rgb Ks\" [0.5 0.5 0.5] \"texture roughness\" \"rg\"",
                    "\"mix\" \"string namedmaterial1\" [\"a\"] \"string namedmaterial2\" [\"b\"] \"texture amount\" \"ck\"",
                    "\"glass\" \"float uroughness\" [0.1] \"float vroughness\" [0.1]", extra, true);
  // The same room under pbrt-v3's directlighting (light samples at the first
  // hit and at the ends of specular chains, a glossy vertex's BSDF ray
  // looking for emitters only): every vertex shade_vertex's, the program the
  // room's (the integrator is a parameter).
  std::string direct = materials;
  const std::string pathtof = "Integrator \"pathtof\"";
  REQUIRE(direct.find(pathtof) != std::string::npos);
  direct.replace(direct.find(pathtof), pathtof.size(), "Integrator \"directlighting\"");
  const Case cases[] = {
      {"maps", maps, true},
      {"sky", sky, true},
      {"materials", materials, true},
      {"direct", direct, true},
      {"textured", textured},
      {"glossy", glossy},
      {"glossy_v3", glossy_v3},
      {"spot", spot},
      {"lens", lens},
      {"area", lit},
      {"quad_point", quad_point},
      {"quad_only", quad_only},
      {"random", corner_scene(hist, "Sampler \"random\" \"integer pixelsamples\" [64]", path, 12)},
      {"sobol", corner_scene(hist, "Sampler \"sobol\" \"integer pixelsamples\" [64]", path, 12)},
      {"coloured", coloured},
  };
  for (const Case& c : cases) {
    const std::string sc = dir.write(c.name + ".pbrt", c.scene);
    std::vector<PixelHist> h[2];
    int k = 0;
    for (const std::string& how : {std::string("fused"), std::string("lanes")}) {
      const std::string out = dir.file(c.name + "_" + how + ".txt");
      Run r = run_tof("--quiet --profile --seed 4 --schedule " + how + " --outfile " + out + " " + sc);
      INFO(c.name << " " << how << ": " << r.out);
      REQUIRE(r.code == 0);
      h[k++] = read_histogram(out);
      // Lanes bins its records into the histogram itself (no reduction
      // launch); with TOF_LANES_RECORDS=1 it writes them for the reduction
      // instead. Fixed-point sums do not depend on the order: the same bytes.
      CHECK(has(r.out, "\nreduce ") == (how == "fused"));
      if (how == "lanes") {
        const std::string rec = dir.file(c.name + "_records.txt");
        Run q = run_tof_env("TOF_LANES_RECORDS=1", "--quiet --profile --seed 4 --schedule lanes --outfile " + rec + " " + sc);
        INFO(q.out);
        REQUIRE(q.code == 0);
        CHECK(has(q.out, "\nreduce "));
        CHECK(slurp(rec) == slurp(out));
        // Batches of 48 pixels with all their samples (--batch-paths: 64
        // pixels' worth): each batch bins at its offset in the tile.
        const std::string runs = dir.file(c.name + "_runs.txt");
        Run b = run_tof("--quiet --profile --seed 4 --batch-paths 4096 --schedule lanes --outfile " + runs + " " + sc);
        INFO(b.out);
        REQUIRE(b.code == 0);
        CHECK_FALSE(has(b.out, "\nreduce "));
        CHECK(has(b.out, "3 launches"));
        CHECK(slurp(runs) == slurp(out));
        if (c.auto_lanes) {
          Run a = run_tof("--quiet --profile --seed 4 --outfile " + dir.file(c.name + "_auto.txt") + " " + sc);
          INFO(a.out);
          REQUIRE(a.code == 0);
          CHECK(has(a.out, "trace_lanes"));
        }
      }
    }
    INFO(c.name);
    REQUIRE(h[0].size() == 144);
    REQUIRE(h[1].size() == h[0].size());
    double d2 = 0.0, n2 = 0.0, total = 0.0;
    for (std::size_t p = 0; p < h[0].size(); ++p) {
      REQUIRE(h[1][p].pairs.size() == h[0][p].pairs.size());
      CHECK(h[1][p].total() == doctest::Approx(h[0][p].total()).epsilon(1e-5));
      for (std::size_t b = 0; b < h[0][p].pairs.size(); ++b) {
        const double a = h[0][p].pairs[b].second, l = h[1][p].pairs[b].second;
        d2 += (a - l) * (a - l);
        n2 += a * a;
      }
      total += h[0][p].total();
    }
    CHECK(total > 0.1);  // the film is lit (the spot: 0.34; the point light: 3.5)
    CHECK(std::sqrt(d2 / n2) < 1e-3);
  }
  // The groundtruth film's d and L, with tofpath (Lambertian lanes in
  // vectors) and tofdirect (every vertex shade_vertex's, which writes them).
  const std::string gtd = dir.write(
      "gtd.pbrt", corner_scene("Film \"groundtruth\"", "Sampler \"random\" \"integer pixelsamples\" [16]",
                               "SurfaceIntegrator \"tofdirect\" \"integer maxdepth\" [1]", 12));
  const std::string gtp = dir.write(
      "gtp.pbrt", corner_scene("Film \"groundtruth\"", "Sampler \"random\" \"integer pixelsamples\" [16]", path, 12));
  for (const std::string& sc : {gtd, gtp}) {
    std::vector<PixelHist> g[2];
    int k = 0;
    for (const std::string& how : {std::string("fused"), std::string("lanes")}) {
      const std::string out = dir.file("gt_" + how + ".txt");
      Run r = run_tof("--quiet --seed 4 --schedule " + how + " --outfile " + out + " " + sc);
      INFO(sc << " " << how << ": " << r.out);
      REQUIRE(r.code == 0);
      g[k++] = read_histogram(out);  // "# x y d L": one pair (d, L)
    }
    INFO(sc);
    REQUIRE(g[0].size() == 144);
    double lit_sum = 0.0;
    for (std::size_t p = 0; p < g[0].size(); ++p) {
      REQUIRE(g[0][p].pairs.size() == 1);
      REQUIRE(g[1][p].pairs.size() == 1);
      CHECK(g[1][p].pairs[0].first == doctest::Approx(g[0][p].pairs[0].first).epsilon(1e-5));
      CHECK(g[1][p].pairs[0].second == doctest::Approx(g[0][p].pairs[0].second).epsilon(1e-5));
      lit_sum += g[0][p].pairs[0].second;
    }
    CHECK(lit_sum > 0.0);
  }
}

TEST_CASE("auto: lanes for the corner, the room and tofdirect on a CPU") {
  TempDir dir("schedule_auto");
  const std::string corner = dir.write(
      "c.pbrt", corner_scene("Film \"histogram\" \"float range\" [20] \"float binsize\" [0.1]",
                             "Sampler \"random\" \"integer pixelsamples\" [4]",
                             "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]", 8));
  const std::string rm = dir.write("r.pbrt", room("Film \"histogram\" \"float range\" [30] \"float binsize\" [0.1]",
                                                  "SurfaceIntegrator \"tofpath\" \"integer maxdepth\" [5]"));
  const std::string direct = dir.write("d.pbrt", room("Film \"histogram\" \"float range\" [30] \"float binsize\" [0.1]",
                                                      "SurfaceIntegrator \"tofdirect\" \"integer maxdepth\" [5]"));
  Run a = run_command(std::string(TOF_BINARY) + " --quiet --profile --outfile " + dir.file("c.txt") + " " + corner +
                      " 2>/dev/null");
  Run b = run_command(std::string(TOF_BINARY) + " --quiet --profile --outfile " + dir.file("r.txt") + " " + rm +
                      " 2>/dev/null");
  Run c = run_command(std::string(TOF_BINARY) + " --quiet --profile --outfile " + dir.file("d.txt") + " " + direct +
                      " 2>/dev/null");
  INFO(a.out << b.out << c.out);
  CHECK(has(a.out, "trace_lanes"));
  CHECK(has(b.out, "trace_lanes"));  // the glass sphere and the emitting sphere: shade_vertex's lanes
  CHECK(has(c.out, "trace_lanes"));  // every vertex shade_vertex's (a direct-lighting integrator)
  CHECK_FALSE(has(c.out, "trace_paths"));
}
