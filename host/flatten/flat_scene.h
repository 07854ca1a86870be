// The flattened scene: plain arrays ready for upload, plus the render settings
// every flatten_<entity>.cpp derived from the parsed scene, and the feature
// set that becomes -D build options.
#pragma once

#include "film/output_format.h"
#include "flatten/spectrum.h"
#include "scene/scene.h"
#include "shared/geometry.h"
#include "shared/medium.h"
#include "shared/render_types.h"
#include "shared/texture_types.h"

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace tof {

struct Float4 {
  float x, y, z, w;
};
struct Float2 {
  float x, y;
};

// Limits of what a scene may ask for (docs/limits.md): pixel ids and sample
// indices are 32-bit signed; coordinates are floats on the device, and
// squared lengths of up to kMaxCoordinate^2 must stay finite.
constexpr std::int64_t kMaxFilmPixels = 2147483647;      // 2^31 - 1
constexpr int kMaxSamplesPerPixel = 2147483647;          // 2^31 - 1
constexpr double kMaxCoordinate = 1e18;                  // metres, after the camera recentring

enum class RendererKind { Sampler, GroundTruth };
enum class FilmKind { Image, Histogram, Signal, GroundTruth, CwTof, Gated };
enum class IntegratorKind { Direct, Path };

struct FilterSettings {
  std::string type = "box";
  float xwidth = 0.5f, ywidth = 0.5f;
  float alpha = 2.0f;  // gaussian
  float b = 1.0f / 3.0f, c = 1.0f / 3.0f;  // mitchell
  float tau = 3.0f;    // sinc
};

// Camera "nlos" (host/flatten/flatten_nlos.cpp): what the capture's output
// records (y-tal's HDF5 fields, docs/nlos.md), in the scene's world
// coordinates (metres, not recentred). Grids are (X, Y, 3), C order:
// [i][j][xyz] for grid point (i, j).
struct NlosCapture {
  bool enabled = false;
  int scan = 0;  // NLOS_SCAN_* (kernels/shared/nlos.h)
  int sx = 0, sy = 0, lx = 0, ly = 0;
  bool devicelegs = false;
  double power = 1.0;
  double hidden_sampling = 0.5;  // the first bounce's share of hidden-geometry samples
  double sensor[3] = {0, 0, 0}, laser[3] = {0, 0, 0};
  std::vector<double> sensor_grid, sensor_normals, laser_grid, laser_normals;
};

struct FilmSettings {
  FilmKind kind = FilmKind::Image;
  std::string type_name;  // as written ("histogram", "groundtruth", ...)
  std::string filename;
  SourceLoc filename_loc;
  OutputFormat format = OutputFormat::Text;  // by the filename's extension
  std::string scene_file;                    // the top-level scene file (output metadata)
  int xres = 640, yres = 480;
  double cropwindow[4] = {0, 1, 0, 1};
  // image (pbrt-v3): RGB scale on output, per-sample luminance clamp
  double image_scale = 1.0, max_sample_luminance = INFINITY;
  // histogram
  double minimum_l = 0.0, range_m = 1.0, binsize_m = 0.1;
  // signal, cwtof
  std::vector<double> frequencies_hz, phases_rad;
  // cwtof (docs/films.md, "cwtof"): waveform table (empty: sine), sensor noise,
  // the depth range unwrapping searches, the multipath error map
  std::string waveform = "sine";
  std::vector<double> waveform_table;
  double electrons = 0.0, ambient = 0.0, read_noise = 0.0, full_well = 0.0;
  bool shot_noise = false;
  int adc_bits = 0;
  std::uint32_t noise_seed = 0;
  double unwrap_range_m = 0.0;
  bool multipath_error = false;
  // gated: gate i covers path lengths [start_i, start_i + width_i) m
  std::vector<double> gate_start_m, gate_width_m;
  // histogram with Camera "nlos": the film's rows are the scan's (sensor
  // rows, then laser points: yres = sy * lx * ly), the .h5 output y-tal's
  NlosCapture nlos;
};

// The pixels a render traces, in raster order: the listed ids of a subrange
// sampler, or a rectangle (the film or its crop window) computed on demand,
// so that a film of 2^31 pixels needs no 8 GiB list (--check included).
struct PixelList {
  std::vector<int> ids;  // explicit (subrange), when !rect
  bool rect = false;
  int x0 = 0, x1 = 0, y0 = 0, y1 = 0, xres = 0;  // the rectangle [x0, x1) x [y0, y1) of a film xres wide
  std::size_t size() const { return rect ? std::size_t(x1 - x0) * std::size_t(y1 - y0) : ids.size(); }
  bool empty() const { return size() == 0; }
  // Raster id of the i-th pixel.
  int operator[](std::size_t i) const {
    if (!rect) return ids[i];
    const std::size_t w = std::size_t(x1 - x0);
    return static_cast<int>((std::size_t(y0) + i / w) * std::size_t(xres) + std::size_t(x0) + i % w);
  }
  static PixelList rectangle(int x0, int x1, int y0, int y1, int xres) {
    PixelList p;
    p.rect = true;
    p.x0 = x0, p.x1 = x1, p.y0 = y0, p.y1 = y1, p.xres = xres;
    return p;
  }
};

struct SamplerSettings {
  std::string type_name = "lowdiscrepancy";
  tof_uint kind = SAMPLER_LOWDISCREPANCY;
  int spp = 4;
  int strata_x = 2, strata_y = 2;
  PixelList pixels;  // raster ids to sample, in raster order
  bool subrange = false;
};

struct IntegratorSettings {
  std::string type_name = "path";
  IntegratorKind kind = IntegratorKind::Path;
  bool tof = false;  // one of the time-of-flight integrators
  int max_depth = 5;  // vertices at which light is sampled (from maxdepth, per syntax)
  bool light_after_specular = false;  // directlighting: light sampled along specular chains too
  bool bidirectional = false;  // tofbipath: bidirectional path tracing (host/render/bdpt.cpp)
  double lambda_min_nm = 400.0, lambda_max_nm = 1000.0;
  int rr_start_depth = 3;
  // --path-length: optical (default) counts a segment inside a dielectric of
  // index eta as eta times its length; geometric as its length (the original
  // tool). FeatureSet::optical_length says whether the scene has a dielectric.
  bool optical_length = true;
};

struct CameraSettings {
  tof_uint type = CAM_PERSPECTIVE;
  std::string type_name = "perspective";
  double fov_deg = 90.0;
  double screen[4] = {0, 0, 0, 0};  // xmin xmax ymin ymax
  double lens_radius = 0.0, focal_distance = 1e6;
  glm::dmat4 camera_to_world{1.0};   // in the recentred world
  glm::dvec3 position{0.0};         // original world position (recentring offset)
  // Camera "nlos": the grids' rectangles and the devices, in the recentred
  // world (flatten_nlos.cpp; its output metadata is FilmSettings::nlos)
  struct Nlos {
    glm::dvec3 laser{0.0}, sensor{0.0}, laserspot{0.0};
    glm::dvec3 corner{0.0}, u{0.0}, v{0.0}, lcorner{0.0}, lu{0.0}, lv{0.0};
  } nlos;
};

struct FeatureSet {
  bool triangles = false, spheres = false, disks = false, cylinders = false;
  bool area_lights = false, infinite_light = false;
  bool light_maps = false, envmap = false;  // goniometric/projection/mapped infinite; the last
  bool textures = false;  // some material has a texture, a bump map or is a mix (TOF_HAS_TEXTURES)
  int tex_stack = 1;      // private slots a texture tree needs (TOF_TEX_STACK)
  bool alpha = false;     // some triangle mesh has an alpha / shadowalpha cut-out (TOF_HAS_ALPHA)
  bool translucent = false;  // a translucent material transmits (TOF_HAS_TRANSLUCENT)
  bool microfacet = false;   // a pbrt-v3 Trowbridge-Reitz lobe (TOF_HAS_MICROFACET)
  bool anisotropic = false;  // ... with alpha_u != alpha_v: the lobe needs dpdu (TOF_HAS_ANISOTROPIC)
  bool mis = false;  // light + BSDF sampling at glossy vertices: a glossy lobe and an area or infinite light (TOF_HAS_MIS)
  bool optical_length = false;  // --path-length optical and a dielectric (glass) to count it in (TOF_OPTICAL_LENGTH)
  bool nlos = false;         // Camera "nlos" (TOF_HAS_NLOS, kernels/common/nlos.cl)
  bool disney = false;       // a pbrt-v3 disney material (TOF_HAS_DISNEY; with microfacet)
  bool media = false;        // participating media (TOF_HAS_MEDIA, kernels/common/medium.cl)
  int nbands = 16;
  bool color_rgb = false;  // --color rgb: 3 bands of linear sRGB (TOF_COLOR_RGB)
  std::vector<std::string> defines() const;
};

// How many bands are traced and why (--check): fewer than requested when
// they give the same result (flatten_scene.cpp, choose_bands).
struct BandChoice {
  int nbands = 16, requested = 16;
  std::string why;
};

struct SceneStats {
  int shapes = 0, triangles = 0, vertices = 0, quadrics = 0, instances = 0;
  int lights = 0, area_lights = 0, materials = 0, textures = 0;
};

struct FlatScene {
  // geometry
  std::vector<Float4> positions, normals;
  std::vector<Float2> uvs;
  std::vector<TriIndex> tris;
  std::vector<Quadric> quadrics;
  std::vector<SurfaceInfo> surfaces;
  std::vector<BvhNode> nodes;      // BVH2 (host/flatten/bvh.h), kept for host-side readers
  std::vector<tof_uint> prims;     // its leaf order
  std::vector<BvhCell> bvh_cells;  // the 4-wide BVH the kernels traverse (build_wide_bvh)
  // appearance
  std::vector<Material> materials;
  std::vector<float> spectra;  // band tables, nbands floats each
  std::vector<Light> lights;
  std::vector<float> light_cdf;
  std::vector<float> light_data;  // light frames, images, sampling tables (flatten_lights.cpp)
  std::vector<TexNode> tex_nodes;  // texture trees (flatten_textures.cpp)
  std::vector<float> tex_data;     // image texels
  std::vector<MatTex> mat_tex;     // per material: its texture-valued parameters
  std::vector<Medium> media;       // participating media (flatten_media.cpp, docs/media.md)
  std::vector<float> medium_data;  // their density grids
  int camera_medium = -1;          // the camera's medium, -1 for vacuum
  tof_uint infinite_light = TOF_NO_SPECTRUM;
  double scene_radius = 1.0;
  glm::dvec3 scene_center{0.0};
  // The shapes' bounding box in the scene's world space, metres (not
  // recentred); lo > hi without shapes.
  glm::dvec3 bounds_lo{1.0}, bounds_hi{-1.0};
  // settings
  RendererKind renderer = RendererKind::Sampler;
  std::string renderer_name = "sampler";
  FilmSettings film;
  SamplerSettings sampler;
  IntegratorSettings integrator;
  CameraSettings camera;
  FilterSettings filter;
  FeatureSet features;
  BandChoice bands;
  SceneStats stats;
  std::vector<std::string> warnings;
  std::vector<std::string> material_summaries;  // for --check
  // The bands the spectra above are given in.
  BandSpace band_space() const {
    return {integrator.lambda_min_nm, integrator.lambda_max_nm, features.nbands, features.color_rgb};
  }
};

struct FlattenOptions {
  int spp_override = 0;          // --spp
  std::string outfile_override;  // --outfile
  int nbands = 16;               // requested; fewer are traced where they are exact (BandChoice)
  bool keep_bands = false;       // --keep-bands: trace all of them
  bool color_rgb = false;        // --color rgb (nbands is then 3)
  bool optical_length = true;    // --path-length optical (default) or geometric
  bool mis = true;               // --mis off: glossy vertices sample the lights only (testing)
};

// The output format of f.filename (its extension) if film f can write it,
// else throws std::invalid_argument saying why and what it writes.
OutputFormat choose_output_format(const FilmSettings& f);

// Turns a parsed scene into flat arrays; throws SceneError at the offending
// directive or parameter. Builds the BVH.
FlatScene flatten_scene(const SceneDescription& scene, const FlattenOptions& opts);

// Internals shared by the flatten_<entity>.cpp files.
namespace flatten_detail {
struct Context {
  const SceneDescription& scene;
  const FlattenOptions& opts;
  FlatScene& out;
  glm::dvec3 origin_shift{0.0};  // subtracted from every world position (camera at 0)
  tof_uint add_spectrum(const std::vector<double>& bands);
  tof_uint add_spectrum(const SpectrumDesc& s, bool illuminant, double scale = 1.0);
  tof_uint add_constant(double v);
  // Throws SceneError at `loc` unless every component of p (a recentred world
  // position) is finite and within kMaxCoordinate.
  void check_position(const glm::dvec3& p, const SourceLoc& loc, const char* what) const;
  // A spectrum parameter as the scene's bands, and their mean.
  std::vector<double> bands(const SpectrumDesc& s, SpectrumUse use) const {
    return spectrum_bands(s, out.band_space(), use);
  }
  double mean(const SpectrumDesc& s, SpectrumUse use) const { return spectrum_mean(s, out.band_space(), use); }
};
void flatten_settings(Context& c);   // flatten_settings.cpp: film, sampler, integrator, renderer, filter
void flatten_camera(Context& c);     // flatten_camera.cpp
void flatten_materials(Context& c);  // flatten_materials.cpp
void flatten_shapes(Context& c);     // flatten_shapes.cpp
void flatten_lights(Context& c);     // flatten_lights.cpp
void flatten_media(Context& c);      // flatten_media.cpp: media, the camera's medium (before flatten_shapes)
tof_uint surface_medium_flags(const Context& c, const ShapeEntity& s);  // flatten_media.cpp: SURF_* medium bits
tof_uint light_medium_flags(const Context& c, int medium);  // flatten_media.cpp: Light.flags' medium bits
void flatten_nlos_camera(Context& c);  // flatten_nlos.cpp: Camera "nlos"'s parameters (from flatten_camera)
void flatten_nlos(Context& c);         // flatten_nlos.cpp: its grids on the surfaces, the laser, the tables
std::string mat_summary(const MaterialEntity& m);
}  // namespace flatten_detail

}  // namespace tof
