// toftracer [options] scene.pbrt — parse, flatten, render, write.
// Exit codes: 0 success, 1 runtime failure (OpenCL, I/O), 2 bad input
// (scene errors, bad options).
#include "cl/runtime.h"
#include "film/atomic_file.h"
#include "film/cwtof.h"
#include "film/film.h"
#include "film/partial_film.h"
#include "flatten/flat_scene.h"
#include "render/kernel_program.h"
#include "render/quantity_format.h"
#include "render/render.h"
#include "scene/scene.h"

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <iostream>

namespace {

std::string param_list(const tof::Entity& e) {
  std::string s;
  for (const auto& p : e.params.params()) {
    s += fmt::format(" \"{} {}\" [", tof::param_type_name(p.type), p.name);
    bool first = true;
    for (double v : p.numbers) {
      s += fmt::format("{}{:g}", first ? "" : " ", v);
      first = false;
    }
    for (const auto& v : p.strings) {
      s += fmt::format("{}\"{}\"", first ? "" : " ", v);
      first = false;
    }
    for (bool v : p.bools) {
      s += fmt::format("{}{}", first ? "" : " ", v ? "true" : "false");
      first = false;
    }
    s += "]";
  }
  return s;
}

void print_summary(const tof::SceneDescription& sd, const tof::FlatScene& fs) {
  auto show = [](const char* what, const tof::Entity& e, const std::string& type) {
    std::printf("%-11s %s%s\n", what, type.c_str(), param_list(e).c_str());
  };
  std::printf("scene       %s (pbrt-v%d syntax, %d file%s)\n", sd.top_file.c_str(), sd.syntax,
              sd.file_count, sd.file_count == 1 ? "" : "s");
  show("camera", sd.camera, fs.camera.type_name);
  show("film", sd.film, fs.film.type_name);
  show("sampler", sd.sampler, fs.sampler.type_name);
  const tof::Entity& integ = sd.integrator.type.empty() ? sd.surface_integrator : sd.integrator;
  show("integrator", integ, fs.integrator.type_name);
  show("renderer", sd.renderer, fs.renderer_name);
  if (!sd.filter.type.empty()) show("filter", sd.filter, sd.filter.type);
  std::printf("output      %s film -> %s\n", tof::film_kind_name(fs.film.kind), fs.film.filename.c_str());
  std::printf("pixels      %zu sampled of %dx%d, %d samples each\n", fs.sampler.pixels.size(),
              fs.film.xres, fs.film.yres, fs.sampler.spp);
  if (fs.features.color_rgb) {
    std::printf("colour      rgb: 3 channels of linear sRGB (--color rgb; lambdamin/lambdamax unused)\n");
  } else {
    std::printf("band        %g-%g nm in %d band%s", fs.integrator.lambda_min_nm, fs.integrator.lambda_max_nm,
                fs.features.nbands, fs.features.nbands == 1 ? "" : "s");
    if (fs.bands.requested != fs.bands.nbands)
      std::printf(" (%d requested; %s)\n", fs.bands.requested, fs.bands.why.c_str());
    else
      std::printf("%s%s%s\n", fs.bands.why.empty() ? "" : " (", fs.bands.why.c_str(), fs.bands.why.empty() ? "" : ")");
  }
  const int nv = fs.integrator.max_depth;
  if (fs.integrator.bidirectional)
    std::printf("light       bidirectional: paths of up to %d surface vertices besides the light\n", nv);
  else if (fs.integrator.kind == tof::IntegratorKind::Path)
    std::printf("light       sampled at up to %d path vertices\n", nv);
  else if (fs.integrator.light_after_specular)
    std::printf("light       sampled at the first hit and along specular chains, up to %d vertices\n", nv);
  else
    std::printf("light       sampled at the first hit only (specular chains followed to %d vertices)\n", nv);
  if (fs.integrator.optical_length)
    std::printf("path length optical (--path-length): a segment inside a dielectric of index eta counts eta x its length%s\n",
                fs.features.optical_length ? "" : " (no dielectric here: the same as geometric)");
  else
    std::printf("path length geometric (--path-length): every segment counts its length, as the original tool\n");
  if (fs.features.mis)
    std::printf("mis         light and BSDF sampling combined (power heuristic) at glossy vertices\n");
  std::printf("shapes      %d (%d triangles, %d vertices, %d analytic quadrics, %d instances)\n",
              fs.stats.shapes, fs.stats.triangles, fs.stats.vertices, fs.stats.quadrics,
              fs.stats.instances);
  int point = 0, other = 0;
  for (const auto& l : sd.lights) (l.type == "point" ? point : other) += 1;
  std::printf("lights      %d (%d point, %d other, %d area light shapes)\n", fs.stats.lights, point,
              other, fs.stats.area_lights);
  std::printf("materials   %d", fs.stats.materials);
  for (const auto& m : fs.material_summaries) std::printf(" [%s]", m.c_str());
  std::printf("\ntextures    %d\n", fs.stats.textures);
  if (!fs.media.empty()) {
    static const char* const kinds[] = {"homogeneous", "box", "grid", "volumegrid", "exponential"};
    std::printf("media       %zu", fs.media.size());
    for (const auto& m : fs.media) std::printf(" [%s g %g]", m.type < 5 ? kinds[m.type] : "?", double(m.g));
    std::printf("; camera in %s (docs/media.md)\n",
                fs.camera_medium < 0 ? "vacuum" : ("medium " + std::to_string(fs.camera_medium + 1)).c_str());
  }
  if (fs.film.kind == tof::FilmKind::Histogram)
    std::printf("film memory %.1f MiB (pixels x range/binsize x 8 bytes)\n",
                tof::histogram_film_bytes(fs) / 1048576.0);
  if (fs.film.kind == tof::FilmKind::CwTof) {
    std::printf("cwtof       %s waveform, %zu phases;", fs.film.waveform.c_str(), fs.film.phases_rad.size());
    for (double f : fs.film.frequencies_hz) std::printf(" %g MHz (unambiguous to %.6g m)", f * 1e-6, 299792458.0 / (2 * f));
    std::printf("\ncwtof range %.6g m unambiguous with all frequencies (c / 2 gcd); unwrapped over [0, %.6g) m\n",
                tof::cwtof_ambiguity_range(fs.film.frequencies_hz), fs.film.unwrap_range_m);
    if (fs.film.electrons > 0)
      std::printf("sensor      %g e- per unit radiance, ambient %g, shot noise %s, read noise %g e-, full well %g e-, ADC %d bits, seed %u\n",
                  fs.film.electrons, fs.film.ambient, fs.film.shot_noise ? "on" : "off", fs.film.read_noise,
                  fs.film.full_well, fs.film.adc_bits, fs.film.noise_seed);
    else
      std::printf("sensor      off (noise-free samples)\n");
  }
  if (fs.film.kind == tof::FilmKind::Gated) {
    std::printf("gates      ");
    for (std::size_t g = 0; g < fs.film.gate_start_m.size(); ++g)
      std::printf(" [%g, %g) m", fs.film.gate_start_m[g], fs.film.gate_start_m[g] + fs.film.gate_width_m[g]);
    std::printf("\n");
  }
  std::printf("bvh         %zu nodes over %zu primitives\n", fs.nodes.size(), fs.prims.size());
  std::printf("units       1 scene unit = %g m (--scene-unit); lengths, range and binsize in metres\n",
              sd.metres_per_unit);
  if (fs.bounds_lo.x <= fs.bounds_hi.x) {
    // Rounding of the recentring leaves ~1e-16 where the scene has 0.
    const double tiny = 1e-9 * std::max(1.0, glm::length(fs.bounds_hi - fs.bounds_lo));
    glm::dvec3 lo = fs.bounds_lo, hi = fs.bounds_hi;
    for (int k = 0; k < 3; ++k) {
      if (std::fabs(lo[k]) < tiny) lo[k] = 0.0;
      if (std::fabs(hi[k]) < tiny) hi[k] = 0.0;
    }
    std::printf("bounds      [%g, %g] x [%g, %g] x [%g, %g] m (%g x %g x %g m)\n", lo.x, hi.x,
                lo.y, hi.y, lo.z, hi.z, hi.x - lo.x, hi.y - lo.y, hi.z - lo.z);
  } else {
    std::printf("bounds      (no shapes)\n");
  }
}

// --profile: where the process's time went (stdout).
void print_profile(const tof::RenderStats& st) {
  const double wall = st.wall_seconds > 0 ? st.wall_seconds : 1.0;
  auto row = [&](const char* name, double sec, const std::string& note) {
    std::printf("%-22s %9.4f s %6.1f %%  %s\n", name, sec, 100.0 * sec / wall, note.c_str());
  };
  // The wavefront's stage names, in the terms.
  auto label = [](const std::string& s) -> std::string {
    if (s == "intersect_closest") return "intersect";
    if (s == "intersect_shadow") return "shadow";
    return s;
  };
  // The fused kernel is one launch for every stage of a batch.
  auto note = [](const tof::StageSeconds& s) {
    std::string n = fmt::format("{} launches", s.launches);
    if (s.stage == "trace_paths" || s.stage == "trace_lanes")
      n += ": generate, intersect, shade and shadow in one kernel (--schedule wavefront times them apart)";
    return n;
  };
  std::printf("profile (OpenCL profiling events; %% of the process's wall time)\n");
  std::printf("%-22s %11s %8s  %s\n", "stage", "time", "share", "");
  row("start-up", st.startup_seconds, "process start (a later scene: its start) to the first kernel launch");
  double kernels = 0.0;
  for (const auto& s : st.stages) {
    kernels += s.seconds;
    row(label(s.stage).c_str(), s.seconds, note(s));
  }
  row("kernels (sum)", kernels, "");
  row("host output", st.output_writer_seconds, "formatting and writing, on the writer thread (overlaps rendering)");
  row("output wait", st.output_blocking_seconds, "the render loop waiting for the output");
  double outside = wall - kernels;
  row("outside kernels", outside, "wall time minus the kernels' time: start-up, host work, waits");
  row("wall", st.wall_seconds, "process start (a later scene: its start) to the end of the render");
}

// The histogram's report of the energy past the range (render and merge
// alike): what "range" asks for, so a note under 5 % (the corner's
// multipath tail past 15 m is 2 %), a warning from 5 % on (a range or a unit
// that is likely wrong).
constexpr double kOutsideWarnFraction = 0.05;
void warn_outside(double total, double outside, bool lower_bound, double range_m) {
  std::fprintf(stderr,
               "toftracer: %s: %s%.3g%% of the energy came from paths of length >= range (%g m) and was dropped%s\n",
               outside / total >= kOutsideWarnFraction ? "warning" : "note", lower_bound ? "at least " : "",
               100.0 * outside / total, range_m,
               lower_bound ? " (paths end at the range; --trace-past-range states the exact fraction)" : "");
}

// toftracer merge -o OUT PART...: film/partial_film.h.
int merge_main(int argc, char** argv) {
  CLI::App app{"toftracer merge: adds the partial films of a split render (--samples, --pixels) and writes the film "
               "byte-identical to the single render"};
  std::string out;
  std::vector<std::string> parts;
  bool quiet = false;
  app.add_option("-o,--output", out, "the film to write; its extension selects the format, as the film's filename does")
      ->required();
  app.add_option("parts", parts, "partial films (.tofpart) covering every sample of every pixel exactly once")
      ->required();
  app.add_flag("--quiet", quiet, "no statistics line");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  tof::install_signal_cleanup();
  try {
    const tof::MergeStats ms = tof::merge_partials(out, parts);
    if (ms.energy_total > 0.0 && ms.energy_outside > 0.0 && std::isfinite(ms.energy_total / ms.energy_outside))
      warn_outside(ms.energy_total, ms.energy_outside, ms.outside_is_lower_bound, ms.range_m);
    if (!quiet) std::fprintf(stderr, "toftracer merge: %zu parts, %zu pixels -> %s\n", ms.parts, ms.pixels, out.c_str());
    return 0;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "toftracer: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "toftracer: error: %s\n", e.what());
    return 1;
  }
}

// Integer options take decimal digits alone, in [lo, hi]: CLI11's own
// conversion also reads "0x10", "0b11", " 16" and "+16".
CLI::Validator decimal_integer(unsigned long long lo, unsigned long long hi) {
  return CLI::Validator(
      [lo, hi](std::string& v) -> std::string {
        if (v.empty() || v.size() > 20 || v.find_first_not_of("0123456789") != std::string::npos)
          return "expected a whole number in decimal digits (" + std::to_string(lo) + " to " + std::to_string(hi) +
                 "), got \"" + v + "\"";
        errno = 0;
        const unsigned long long x = std::strtoull(v.c_str(), nullptr, 10);
        if (errno == ERANGE || x < lo || x > hi)
          return "Value " + v + " not in range " + std::to_string(lo) + " to " + std::to_string(hi);
        return "";
      },
      std::to_string(lo) + ".." + std::to_string(hi));
}

// One output file's name as the several-scene checks compare them
// (absolute, "." and ".." resolved).
std::string output_key(const std::string& path) {
  std::error_code ec;
  return std::filesystem::absolute(path, ec).lexically_normal().string();
}

}  // namespace

int main(int argc, char** argv) {
  tof::seconds_since_process_start();  // the fallback clock starts here
  // Every return waits for the OpenCL platform's background start-up
  // (runtime.h finish_platform_init): exiting inside it crashed.
  struct PlatformInitJoin {
    ~PlatformInitJoin() { tof::cl::finish_platform_init(); }
  } platform_init_join;
  if (argc >= 2 && std::string(argv[1]) == "merge") return merge_main(argc - 1, argv + 1);
  CLI::App app{"toftracer: a time-of-flight path tracer for pbrt-v2/v3 scenes (OpenCL)"};
  std::vector<std::string> scene_paths;
  std::string device, kernel_dir;
  std::vector<std::string> outfiles;
  bool check = false, list = false, quiet = false, strict = false, version = false, profile = false;
  int spp = 0, nbands = 16;
  std::uint32_t seed = 0;
  std::size_t local_size = 0, capacity = 0;
  app.add_option("scene", scene_paths,
                 "pbrt scene file (.pbrt or .pbrt.gz); several are rendered in turn by one process, which starts the "
                 "OpenCL devices once and keeps the kernels built for the scenes before (a batch's scenes)");
  app.add_flag("--check", check, "parse and validate the scene, print a summary, render nothing");
  app.add_flag("--list-devices", list, "list OpenCL devices");
  app.add_option("--device", device, "OpenCL device: an index from --list-devices, cpu or gpu (default: first GPU, else CPU); all, or a list such as 0,2, splits the render over those devices (same output as the first alone)");
  // CLI::PositiveNumber would print its range up to DBL_MAX (300 digits).
  app.add_option("--spp", spp, "samples per pixel (overrides the sampler's)")->check(decimal_integer(1, 2147483647));
  app.add_option("--outfile", outfiles,
                 "output file (overrides the film's filename); with several scenes, give it once per scene, in the "
                 "scenes' order")
      ->expected(1)
      ->allow_extra_args(false)
      ->take_all();
  app.add_option("--seed", seed, "random seed; the same seed reproduces a render bit for bit")
      ->check(decimal_integer(0, 4294967295ull));
  app.add_flag("--quiet", quiet, "no progress bar and no statistics line");
  bool verbose = false;
  app.add_flag("--verbose", verbose,
               "print the compiler's messages of a kernel build (kept as KEY.log in the kernel cache folder); not with "
               "--quiet");
  app.add_flag("--strict", strict, "unused scene parameters are errors");
  bool past_range = false;
  std::string layout = "auto";
  app.add_option("--layout", layout, "per-path band arrays: auto (band-major on GPUs), path or band (testing; results do not change)")
      ->check(CLI::IsMember({"auto", "path", "band"}));
  std::string path_length = "optical";
  app.add_option("--path-length", path_length,
                 "optical (default: a segment inside a dielectric of index eta counts eta times its length, the time "
                 "light takes) or geometric (its length, as the original tool)")
      ->check(CLI::IsMember({"optical", "geometric"}));
  std::string mis = "on";
  app.add_option("--mis", mis,
                 "on (default: light and BSDF sampling combined at glossy vertices) or off (light sampling alone, "
                 "testing: the same expected image, more noise on near-specular surfaces)")
      ->check(CLI::IsMember({"on", "off"}));
  std::string schedule = "auto";
  app.add_option("--schedule", schedule,
                 "tofpath/tofdirect kernels: auto (on CPUs lanes where the scene allows, else fused; wavefront on GPUs), "
                 "wavefront (a kernel per stage and depth: --profile times each stage), fused (one work-item per path "
                 "through every depth; the same bytes as wavefront) or lanes (16 paths a work-item, CPUs only: every "
                 "tofpath and tofdirect scene, see docs/options.md; the same results to rounding); tofbipath has its "
                 "own kernels")
      ->check(CLI::IsMember({"auto", "wavefront", "fused", "lanes"}));
  double budget_mib = 0.0;
  app.add_option("--memory-budget", budget_mib,
                 "MiB for what scales with the film: its accumulators on the device and in the host's tiles in flight (default: a third of the available memory); the film is rendered in pixel tiles that fit (docs/memory.md)")
      ->check(CLI::Validator(
          [](std::string& v) -> std::string {
            // PositiveNumber lets "nan" and "inf" through.
            char* end = nullptr;
            const double x = std::strtod(v.c_str(), &end);
            if (end == v.c_str() || *end != '\0' || !std::isfinite(x) || !(x > 0.0) || x > 1e12)
              return "--memory-budget takes a number of MiB in (0, 1e12], got \"" + v + "\"";
            // Below one byte it rounded to 0, which means no budget at all.
            if (x * 1048576.0 < 1.0)
              return "--memory-budget " + v + " is less than one byte (1 byte = 9.5e-7 MiB)";
            return "";
          },
          "MiB"));
  app.add_flag("--trace-past-range", past_range,
               "histogram: trace paths past the range too, so the out-of-range warning states the exact fraction (slower)");
  auto* nbands_opt =
      app.add_option("--nbands", nbands, "spectral bands over [lambdamin, lambdamax] (default 16)")->check(decimal_integer(1, 256));
  bool keep_bands = false;
  app.add_flag("--keep-bands", keep_bands,
               "trace all --nbands bands even where fewer give the same result (testing)");
  std::string color = "spectral";
  app.add_option("--color", color,
                 "spectral (default: bands, RGB upsampled as pbrt-v4) or rgb (3-channel RGB arithmetic, as pbrt-v3's default build)")
      ->check(CLI::IsMember({"spectral", "rgb"}));
  std::string scene_unit = "m";
  app.add_option("--scene-unit", scene_unit,
                 "length unit of the scene: m (default), cm, mm, km or metres per unit; every length becomes metres");
  app.add_option("--kernel-dir", kernel_dir, "read kernels from this folder instead of the embedded copy (development)");
  app.add_option("--local-size", local_size,
                 "OpenCL work-group size (default: on CPUs 64 work-items, 1 for the lanes kernel, fewer where private "
                 "memory needs; on GPUs the driver's choice)")
      ->check(decimal_integer(0, 1ull << 32));
  app.add_option("--batch-paths", capacity, "paths traced per batch (default: from the device)")
      ->check(decimal_integer(0, 1ull << 40));
  std::string kernel_source, kernel_target = "gpu";
  app.add_option("--kernel-source", kernel_source,
                 "write the scene's OpenCL program (includes expanded) to this file, print its build options, render "
                 "nothing (portability checks)");
  app.add_option("--kernel-target", kernel_target, "--kernel-source: the options for a gpu (default) or a cpu device")
      ->check(CLI::IsMember({"gpu", "cpu"}));
  app.add_flag("--profile", profile,
               "print a table of the time per stage (OpenCL profiling events), host output and start-up");
  std::string samples_range, pixels_range;
  app.add_option("--samples", samples_range,
                 "A:B: render samples [A, B) of every pixel and write a partial film to --outfile PART.tofpart "
                 "(toftracer merge adds the parts)");
  app.add_option("--pixels", pixels_range,
                 "A:B: render the pixels with raster ids y * xres + x in [A, B) and write a partial film, as --samples");
  app.add_flag("--version", version, "print the version");
  app.footer(
      "toftracer merge -o OUT PART... adds the partial films of a split render (toftracer merge --help).\n"
      "Kernel binaries are cached in $TOF_CACHE_DIR, else $XDG_CACHE_HOME/toftracer, else "
      "~/.cache/toftracer; delete that folder to clear the cache.\nExit codes: 0 ok, 1 runtime "
      "error, 2 bad scene or options.");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  if (version) {
    std::printf("toftracer %s\n", TOF_VERSION);
    return 0;
  }
  auto bad_option = [](const std::string& msg) {
    std::fprintf(stderr, "toftracer: error: %s\n", msg.c_str());
    return 2;
  };
  for (const std::string& o : outfiles)
    if (o.empty()) return bad_option("--outfile is empty");
  if (app.count("--kernel-dir")) {
    std::error_code ec;
    if (kernel_dir.empty() || !std::filesystem::is_directory(kernel_dir, ec))
      return bad_option("--kernel-dir \"" + kernel_dir + "\" is not a folder");
    if (!std::filesystem::is_regular_file(std::filesystem::path(kernel_dir) / "tof_program.cl", ec))
      return bad_option("--kernel-dir \"" + kernel_dir + "\" holds no kernels (tof_program.cl is missing)");
  }
  if (app.count("--device")) {
    // cpu, gpu, auto, all, a device index or a list of indices ("0,2"); the
    // indices are checked against the devices when they are chosen.
    const bool indices = !device.empty() && device.find_first_not_of("0123456789,") == std::string::npos &&
                         device.front() != ',' && device.back() != ',' && device.find(",,") == std::string::npos &&
                         device.size() < 200;
    if (!(device == "cpu" || device == "gpu" || device == "auto" || device == "all" || indices))
      return bad_option("--device \"" + device +
                        "\": expected cpu, gpu or an index from --list-devices, all, or a list of indices such as 0,2");
  }
  // An interrupted render removes its temporary output file (exit 130, 143, 129).
  tof::install_signal_cleanup();
  try {
    if (!kernel_dir.empty()) tof::cl::set_kernel_dir(kernel_dir);
    if (list) {
      for (const auto& d : tof::cl::list_devices())
        std::printf("%d: %s | %s | %s | %s | %.1f GiB%s\n", d.index, d.device_name.c_str(),
                    d.platform_name.c_str(), d.is_gpu ? "GPU" : "CPU", d.version.c_str(),
                    d.global_mem_bytes / 1073741824.0, d.has_fp64 ? " | fp64" : "");
      if (scene_paths.empty()) return 0;
    }
    if (scene_paths.empty()) {
      std::fprintf(stderr, "toftracer: error: no scene file given (see --help)\n");
      return 2;
    }
    // Several scenes: each writes its own film's output, so nothing that
    // names one output or one render applies.
    if (!outfiles.empty() && outfiles.size() != scene_paths.size())
      throw tof::OptionError("--outfile is given " +
                             (outfiles.size() == 1 ? std::string("once") : std::to_string(outfiles.size()) + " times") +
                             " for " + std::to_string(scene_paths.size()) +
                             " scene files: give it once per scene (in the scenes' order) or not at all");
    if (outfiles.size() > 1) {
      // Several scenes' outputs: each named once and each writable, checked
      // before the first scene renders (a single scene's is checked as it sets up).
      std::map<std::string, std::size_t> seen;
      for (std::size_t i = 0; i < outfiles.size(); ++i) {
        auto [it, fresh] = seen.emplace(output_key(outfiles[i]), i);
        if (!fresh)
          throw tof::OptionError("--outfile " + outfiles[i] + " is given for " + scene_paths[it->second] + " and for " +
                                 scene_paths[i] + ": give each scene its own output");
        std::string why;
        if (!tof::can_write_file(outfiles[i], &why))
          throw std::runtime_error("cannot write the output \"" + outfiles[i] + "\" (--outfile of " + scene_paths[i] +
                                   "): " + why);
      }
    }
    if (scene_paths.size() > 1) {
      for (const char* one : {"--samples", "--pixels", "--kernel-source", "--check"})
        if (app.count(one))
          throw tof::OptionError(std::string(one) + " takes one scene file (got " + std::to_string(scene_paths.size()) +
                                 ")");
    }
    const tof::Schedule schedule_opt = schedule == "wavefront" ? tof::Schedule::Wavefront
                                       : schedule == "fused"   ? tof::Schedule::Fused
                                       : schedule == "lanes"   ? tof::Schedule::Lanes
                                                               : tof::Schedule::Auto;
    std::map<std::string, std::string> written;  // several scenes: each output path and the scene that wrote it
    // Several scenes: a scene's output is committed (fsync, rename into
    // place) while the next one renders (RenderOptions::defer_commit), and
    // its FlatScene lives until then. Unwinding joins the commit.
    std::unique_ptr<tof::FlatScene> pending_scene;
    std::shared_ptr<tof::PendingCommit> pending;
    for (std::size_t scene_index = 0; scene_index < scene_paths.size(); ++scene_index) {
      const std::string& scene_path = scene_paths[scene_index];
      const double scene_start = scene_index == 0 ? 0.0 : tof::seconds_since_process_start();
      const bool last_scene = scene_index + 1 == scene_paths.size();
      const std::string outfile = outfiles.empty() ? std::string() : outfiles[scene_index];
      tof::ParseOptions po;
      po.strict = strict;
      try {
        po.metres_per_unit = tof::parse_scene_unit(scene_unit);
      } catch (const std::invalid_argument& e) {
        throw tof::OptionError(e.what());
      }
      // The OpenCL drivers load while the scene is parsed and flattened.
      if (!check && kernel_source.empty()) tof::cl::start_platform_init();
      tof::SceneDescription sd = tof::parse_scene_file(scene_path, po);
      // A split render writes a partial film to --outfile, not the film's output.
      const bool partial = !samples_range.empty() || !pixels_range.empty();
      if (partial && tof::output_extension(outfile) != "tofpart")
        throw tof::OptionError("--samples and --pixels write a partial film: name it with --outfile PART.tofpart" +
                               std::string(outfile.empty() ? "" : " (got \"" + outfile + "\")"));
      tof::FlattenOptions fo;
      fo.spp_override = spp;
      if (!partial) fo.outfile_override = outfile;
      fo.nbands = nbands;
      fo.keep_bands = keep_bands;
      fo.optical_length = path_length == "optical";
      fo.mis = mis == "on";
      if (color == "rgb") {
        if (nbands_opt->count() > 0 && nbands != 3)
          throw tof::OptionError("--color rgb renders 3 channels; --nbands does not apply");
        fo.color_rgb = true;
        fo.nbands = 3;
      }
      auto fs_owned = std::make_unique<tof::FlatScene>(tof::flatten_scene(sd, fo));
      tof::FlatScene& fs = *fs_owned;
      for (const auto& w : sd.warnings) std::fprintf(stderr, "%s\n", w.c_str());
      for (const auto& w : fs.warnings) std::fprintf(stderr, "%s\n", w.c_str());
      for (const auto& w : tof::report_unused(sd, strict)) std::fprintf(stderr, "%s\n", w.c_str());
      if (schedule != "auto" && fs.integrator.bidirectional)
        std::fprintf(stderr, "toftracer: note: --schedule %s is for tofpath and tofdirect: %s renders with tofbipath's own kernels\n",
                     schedule.c_str(), scene_path.c_str());
      if (check) {
        print_summary(sd, fs);
        return 0;
      }
      if (scene_paths.size() > 1) {
        auto [it, fresh] = written.emplace(output_key(fs.film.filename), scene_path);
        if (!fresh)
          throw tof::OptionError(scene_path + " writes " + fs.film.filename + ", which " + it->second +
                                 " wrote before in this run: give each scene its own film filename");
      }
      if (!kernel_source.empty()) {
        // What Context::build hands the driver; fp64 is the device's, so it is
        // left to the caller (-DTOF_HAS_FP64 where cl_khr_fp64 is present).
        const int lay = layout == "auto" ? -1 : layout == "band" ? 1 : 0;
        const tof::KernelProgram kp = tof::kernel_program(fs, kernel_target == "gpu", lay, schedule_opt);
        const std::string src = tof::cl::program_source(kp.main_file);
        tof::write_file_atomic(kernel_source, [&](std::FILE* f) {
          if (std::fwrite(src.data(), 1, src.size(), f) != src.size()) throw std::runtime_error("short write");
        });
        std::printf("program %s\noptions %s", kp.main_file.c_str(), tof::cl::kClStd);
        for (const auto& d : kp.defines) std::printf(" %s", d.c_str());
        std::printf("\n");
        return 0;
      }
      tof::RenderOptions ro;
      ro.device = device;
      ro.seed = seed;
      ro.quiet = quiet;
      ro.verbose = verbose;
      ro.local_size = local_size;
      ro.trace_past_range = past_range;
      ro.layout = layout == "auto" ? -1 : layout == "band" ? 1 : 0;
      ro.schedule = schedule_opt;
      ro.memory_budget = static_cast<std::size_t>(budget_mib * 1048576.0);
      ro.path_capacity = capacity;
      ro.profile = profile;
      ro.leave_devices_to_exit = last_scene;
      ro.reuse_devices = scene_paths.size() > 1;
      ro.clock_origin_seconds = scene_start;
      ro.defer_commit = !last_scene;
      if (partial) {
        try {
          if (!samples_range.empty()) {
            const tof::IndexRange r = tof::parse_index_range(samples_range, "--samples", std::uint64_t(fs.sampler.spp));
            ro.sample_begin = r.begin;
            ro.sample_end = r.end;
          }
          if (!pixels_range.empty()) {
            const tof::IndexRange r =
                tof::parse_index_range(pixels_range, "--pixels", std::uint64_t(fs.film.xres) * std::uint64_t(fs.film.yres));
            ro.pixel_begin = r.begin;
            ro.pixel_end = r.end;
          }
        } catch (const std::invalid_argument& e) {
          throw tof::OptionError(e.what());
        }
        ro.partial_path = outfile;
      }
      tof::RenderStats st = tof::render_scene(fs, ro);
      if (profile) print_profile(st);
      if (st.energy_total > 0.0 && st.energy_outside > 0.0 && std::isfinite(st.energy_total / st.energy_outside)) {
        const double frac = st.energy_outside / st.energy_total;
        warn_outside(st.energy_total, st.energy_outside, st.outside_is_lower_bound, fs.film.range_m);
        if (frac > 0.5) {
          const glm::dvec3 size = fs.bounds_hi - fs.bounds_lo;
          std::fprintf(stderr,
                       "toftracer: warning: most of the light lies past the film's \"range\" (%g m): raise \"range\", or, if "
                       "the scene is not modelled in metres, give its unit with --scene-unit (e.g. --scene-unit mm); the "
                       "scene is %.3g m across at 1 unit = %g m\n",
                       fs.film.range_m, fs.bounds_lo.x <= fs.bounds_hi.x ? glm::length(size) : 0.0, sd.metres_per_unit);
        }
      }
      // Several devices: each one's share of the samples (and its tiles).
      std::string on = st.device_name;
      if (st.devices.size() > 1) {
        on += " (";
        for (std::size_t i = 0; i < st.devices.size(); ++i) {
          const auto& d = st.devices[i];
          char part[512];
          std::snprintf(part, sizeof(part), "%s%d %s: %.1f%% of the samples, %d tile%s", i ? "; " : "", d.index,
                        d.name.c_str(), st.samples ? 100.0 * double(d.samples) / double(st.samples) : 0.0, d.tiles,
                        d.tiles == 1 ? "" : "s");
          on += part;
        }
        on += ")";
      }
      if (!quiet)
        std::fprintf(stderr,
                     "toftracer: %.2f s (kernel build %.2f s) on %s, %llu samples, %llu rays, %s, %d tile%s, peak memory %s -> %s\n",
                     st.seconds, st.build_seconds, on.c_str(),
                     static_cast<unsigned long long>(st.samples), static_cast<unsigned long long>(st.rays),
                     // the rate over the render itself: a first run's kernel build is no ray
                     st.seconds - st.build_seconds > 0
                         ? tof::format_si(double(st.rays) / (st.seconds - st.build_seconds), "rays/s").c_str()
                         : "- rays/s",
                     st.tiles, st.tiles == 1 ? "" : "s", tof::format_bytes(double(st.peak_rss_bytes)).c_str(),
                     partial ? ro.partial_path.c_str() : fs.film.filename.c_str());
      if (pending) {  // the scene before this one: its output is in place (or its error thrown)
        pending->wait();
        pending.reset();
        pending_scene.reset();
      }
      if (st.pending_commit) {
        pending = std::move(st.pending_commit);
        pending_scene = std::move(fs_owned);
      }
    }
    return 0;
  } catch (const tof::SceneError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const tof::OptionError& e) {
    std::fprintf(stderr, "toftracer: error: %s\n", e.what());
    return 2;
  } catch (const tof::cl::ClError& e) {
    // A --device index past the devices is bad input, not a runtime failure.
    const bool bad_device = e.code() == CL_INVALID_DEVICE && std::string(e.what()).rfind("--device", 0) == 0;
    std::fprintf(stderr, "toftracer: %s: %s\n", bad_device ? "error" : "OpenCL error", e.what());
    return bad_device ? 2 : 1;
  } catch (const std::exception& e) {
    std::string m = e.what();
    std::fprintf(stderr, "%s%s\n", m.find(": error: ") == std::string::npos ? "toftracer: error: " : "", m.c_str());
    return 1;
  }
}
