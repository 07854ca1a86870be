# toftracer: a time-of-flight path tracer on OpenCL (PoCL on CPUs, vendor OpenCL on GPUs).
cmake_minimum_required(VERSION 3.20)
project(toftracer VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TOF_BUILD_TESTS "Build the doctest suite" ON)
option(TOF_BUILD_BENCH "Build the benchmarks (needs Embree)" OFF)
option(TOF_BUILD_FUZZ "Build the libFuzzer target (needs clang)" OFF)
option(TOF_WERROR "Treat compiler warnings as errors" OFF)
set(TOF_SANITIZE "" CACHE STRING "Sanitizers for every target, e.g. address,undefined (-fsanitize=...)")

find_package(OpenCL REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(TIFF REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PNG REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)  # SHA-256 fingerprints of split renders
find_path(GLM_INCLUDE_DIR glm/glm.hpp REQUIRED)
find_path(RANDOM123_INCLUDE_DIR Random123/philox.h REQUIRED)

set(TOF_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter)
if(TOF_WERROR)
  list(APPEND TOF_WARNINGS -Werror)
endif()
if(TOF_SANITIZE)
  # For every target, the tests included (scripts/run_tests.sh runs the unit
  # tests this way in build-sanitize/). UBSan findings abort instead of
  # printing and going on, so a test fails on them.
  add_compile_options(-fsanitize=${TOF_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${TOF_SANITIZE})
endif()

# --- OpenCL sources embedded into the binary -------------------------------
# Every file under kernels/ plus the Random123 headers the kernels include is
# turned into a string table; the host resolves #include from that table, so an
# installed binary needs no kernel directory (--kernel-dir overrides it).
# Explicit lists: a new file is added here (and the embedded table is
# regenerated when any of them changes).
set(TOF_KERNEL_FILES
    kernels/tof_program.cl
    kernels/bdpt_program.cl
    kernels/bdpt/bdpt_common.cl
    kernels/bdpt/bdpt_kernels.cl
    kernels/common/alpha.cl
    kernels/common/args.cl
    kernels/common/bvh.cl
    kernels/common/camera.cl
    kernels/common/camera_lanes.cl
    kernels/common/float_bits.cl
    kernels/common/interaction.cl
    kernels/common/intersect.cl
    kernels/common/lanes.h
    kernels/common/ld_lanes.cl
    kernels/common/light.cl
    kernels/common/light_lanes.cl
    kernels/common/material.cl
    kernels/common/medium.cl
    kernels/common/mis.cl
    kernels/common/nlos.cl
    kernels/common/packets.cl
    kernels/common/microfacet_lanes.cl
    kernels/common/phase_lanes.cl
    kernels/common/queue.cl
    kernels/common/ray_offset.cl
    kernels/common/ray_offset_lanes.cl
    kernels/common/records.cl
    kernels/common/records_lanes.cl
    kernels/common/rng.cl
    kernels/common/rng_lanes.cl
    kernels/common/sampling.cl
    kernels/common/sampling_lanes.cl
    kernels/common/scene.cl
    kernels/common/texture.cl
    kernels/common/texture_eval.cl
    kernels/common/tri_lanes.cl
    kernels/common/vertex.cl
    kernels/common/xform.cl
    kernels/reduce/film_accumulate.cl
    kernels/reduce/fixed_point.cl
    kernels/reduce/histogram_bin.cl
    kernels/shared/bdpt_types.h
    kernels/shared/compat.h
    kernels/shared/fast_mod.h
    kernels/shared/filter_params.h
    kernels/shared/fixed_point.h
    kernels/shared/geometry.h
    kernels/shared/image_tile.h
    kernels/shared/layout.h
    kernels/shared/medium.h
    kernels/shared/nlos.h
    kernels/shared/path_state.h
    kernels/shared/render_types.h
    kernels/shared/rgb_spectrum.h
    kernels/shared/scene_buffers.h
    kernels/shared/texture_types.h
    kernels/stages/advance.cl
    kernels/stages/generate.cl
    kernels/stages/intersect_closest.cl
    kernels/stages/intersect_shadow.cl
    kernels/stages/shade.cl
    kernels/stages/trace_paths.cl
    kernels/stages/trace_lanes.cl
    # probe kernels of the unit tests
    kernels/tests/bsdf_probe.cl
    kernels/tests/fast_mod_probe.cl
    kernels/tests/intersect_probe.cl
    kernels/tests/layout_probe.cl
    kernels/tests/runtime_broken.cl
    kernels/tests/runtime_cond_include.cl
    kernels/tests/runtime_inc.h
    kernels/tests/runtime_inc2.h
    kernels/tests/runtime_repeat_include.cl
    kernels/tests/runtime_probe.cl)
list(TRANSFORM TOF_KERNEL_FILES PREPEND ${CMAKE_SOURCE_DIR}/)
set(TOF_R123_FILES
    ${RANDOM123_INCLUDE_DIR}/Random123/philox.h
    ${RANDOM123_INCLUDE_DIR}/Random123/array.h
    ${RANDOM123_INCLUDE_DIR}/Random123/features/compilerfeatures.h
    ${RANDOM123_INCLUDE_DIR}/Random123/features/openclfeatures.h
    ${RANDOM123_INCLUDE_DIR}/Random123/features/sse.h)
set(TOF_EMBED_CPP ${CMAKE_BINARY_DIR}/generated/embedded_kernels.cpp)
string(REPLACE ";" "|" TOF_KERNEL_LIST "${TOF_KERNEL_FILES}")
string(REPLACE ";" "|" TOF_R123_LIST "${TOF_R123_FILES}")
add_custom_command(
  OUTPUT ${TOF_EMBED_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${TOF_EMBED_CPP} -DKERNEL_ROOT=${CMAKE_SOURCE_DIR}
          -DR123_ROOT=${RANDOM123_INCLUDE_DIR}
          "-DKERNELS=${TOF_KERNEL_LIST}" "-DR123=${TOF_R123_LIST}"
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_kernels.cmake
  DEPENDS ${TOF_KERNEL_FILES} ${CMAKE_SOURCE_DIR}/cmake/embed_kernels.cmake
  COMMENT "Embedding OpenCL kernel sources"
  VERBATIM)

# --- the RGB -> spectrum table, computed at build time ----------------------
# host/tools/rgb2spec_opt.cpp fits Jakob-Hanika sigmoid polynomials to a
# TOF_RGB_TABLE_RES^3 x 3 grid of sRGB colours (a few seconds) and writes them
# as a C++ source that toflib compiles.
set(TOF_RGB_TABLE_RES 32 CACHE STRING "Resolution of the RGB -> spectrum table")
add_executable(rgb2spec_opt host/tools/rgb2spec_opt.cpp host/flatten/spectrum_data.cpp)
target_include_directories(rgb2spec_opt PRIVATE ${CMAKE_SOURCE_DIR}/host ${CMAKE_SOURCE_DIR}/kernels ${GLM_INCLUDE_DIR})
target_compile_options(rgb2spec_opt PRIVATE ${TOF_WARNINGS})
find_package(Threads REQUIRED)
target_link_libraries(rgb2spec_opt PRIVATE Threads::Threads)
# A build tool: optimised and without sanitizers in every build type. Its fit
# takes about 4 CPU-seconds at -O2 and 106 under Debug + ASan/UBSan (measured),
# which the sanitizer build of scripts/run_tests.sh paid every run. The table is
# the same: its -O0 + ASan, -O2 and -O3 builds write identical bytes (checked).
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(rgb2spec_opt PRIVATE -O2)
  if(TOF_SANITIZE)
    target_compile_options(rgb2spec_opt PRIVATE -fno-sanitize=all)
    target_link_options(rgb2spec_opt PRIVATE -fno-sanitize=all)
  endif()
endif()
set(TOF_RGB_TABLE_CPP ${CMAKE_BINARY_DIR}/generated/rgb_spectrum_table.cpp)
add_custom_command(
  OUTPUT ${TOF_RGB_TABLE_CPP}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/generated
  COMMAND rgb2spec_opt ${TOF_RGB_TABLE_CPP} ${TOF_RGB_TABLE_RES}
  DEPENDS rgb2spec_opt
  COMMENT "Fitting the RGB -> spectrum table (rgb2spec_opt, resolution ${TOF_RGB_TABLE_RES})"
  VERBATIM)

# --- the library shared by the executable, the tests and the fuzzer --------
set(TOF_HOST_SOURCES
    host/cl/runtime.cpp
    host/film/atomic_file.cpp
    host/film/cwtof.cpp
    host/film/exr_writer.cpp
    host/film/film.cpp
    host/film/film_cwtof.cpp
    host/film/film_gated.cpp
    host/film/film_groundtruth.cpp
    host/film/film_histogram.cpp
    host/film/film_image.cpp
    host/film/film_signal.cpp
    host/film/film_writer.cpp
    host/film/fixed_point.cpp
    host/film/partial_film.cpp
    host/film/text_format.cpp
    host/film/writer_exr.cpp
    host/film/writer_hdf5.cpp
    host/film/writer_npy.cpp
    host/film/writer_png.cpp
    host/film/writer_text.cpp
    host/flatten/bvh.cpp
    host/flatten/flatten_camera.cpp
    host/flatten/flatten_nlos.cpp
    host/flatten/flatten_lights.cpp
    host/flatten/flatten_media.cpp
    host/flatten/flatten_materials.cpp
    host/flatten/flatten_scene.cpp
    host/flatten/flatten_settings.cpp
    host/flatten/flatten_shapes.cpp
    host/flatten/flatten_textures.cpp
    host/flatten/mesh.cpp
    host/flatten/mesh_ply.cpp
    host/flatten/mesh_subdiv.cpp
    host/flatten/spectrum.cpp
    host/flatten/spectrum_data.cpp
    host/image/image_io.cpp
    host/render/bdpt.cpp
    host/render/film_output.cpp
    host/render/image_tiles.cpp
    host/render/kernel_program.cpp
    host/render/render.cpp
    host/render/render_setup.cpp
    host/render/tile_driver.cpp
    host/scene/param_set.cpp
    host/scene/parser.cpp
    host/scene/plugins.cpp
    host/scene/tokenizer.cpp)
add_library(toflib STATIC ${TOF_HOST_SOURCES} ${TOF_EMBED_CPP} ${TOF_RGB_TABLE_CPP})
# -DCMAKE_UNITY_BUILD=ON (the sanitizer build of scripts/run_tests.sh) compiles
# toflib in batches of 8 sources: at -O0 with ASan a batch costs about 60 % of
# its files compiled one by one (measured), as the headers are parsed once.
# These define names in an anonymous namespace that another file of the
# namespace defines too (kPi; bdpt.cpp's kONE, kBANDS, kRECORDS), so they are
# compiled alone. A new file that clashes so goes on this list.
set_source_files_properties(host/render/bdpt.cpp host/flatten/flatten_materials.cpp host/flatten/flatten_lights.cpp
                            host/flatten/mesh_subdiv.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
# host/ and kernels/ (for shared/*.h) are the library's interface; nothing
# includes files by a path from the repository root.
target_include_directories(toflib PUBLIC ${CMAKE_SOURCE_DIR}/host ${CMAKE_SOURCE_DIR}/kernels ${GLM_INCLUDE_DIR})
target_compile_definitions(toflib PUBLIC CL_TARGET_OPENCL_VERSION=120 GLM_FORCE_CXX17
                           TOF_VERSION="${PROJECT_VERSION}")
target_compile_options(toflib PRIVATE ${TOF_WARNINGS})
target_link_libraries(toflib PUBLIC OpenCL::OpenCL OpenEXR::OpenEXR fmt::fmt ZLIB::ZLIB PNG::PNG OpenSSL::Crypto)
# libhdf5 is loaded when an .h5 film is written (host/film/writer_hdf5.cpp
# says why), by its soname: libhdf5_serial.so.103 from .../libhdf5_serial.so.103.3.1.
target_include_directories(toflib PRIVATE ${HDF5_INCLUDE_DIRS})
set(TOF_HDF5_LIB "${HDF5_C_LIBRARY_hdf5}")
if(NOT TOF_HDF5_LIB)
  foreach(lib ${HDF5_C_LIBRARIES})
    if(lib MATCHES "hdf5[^/]*$" AND NOT TOF_HDF5_LIB)
      set(TOF_HDF5_LIB "${lib}")
    endif()
  endforeach()
endif()
get_filename_component(TOF_HDF5_REAL "${TOF_HDF5_LIB}" REALPATH)
get_filename_component(TOF_HDF5_NAME "${TOF_HDF5_REAL}" NAME)
string(REGEX MATCH "^.*\\.so\\.[0-9]+" TOF_HDF5_SONAME "${TOF_HDF5_NAME}")
if(NOT TOF_HDF5_SONAME)
  set(TOF_HDF5_SONAME "${TOF_HDF5_REAL}")
endif()
set_source_files_properties(host/film/writer_hdf5.cpp PROPERTIES
                            COMPILE_DEFINITIONS "TOF_HDF5_SONAME=\"${TOF_HDF5_SONAME}\"")
target_link_libraries(toflib PUBLIC ${CMAKE_DL_LIBS})
set_target_properties(toflib PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(toftracer host/main.cpp)
target_compile_options(toftracer PRIVATE ${TOF_WARNINGS})
target_link_libraries(toftracer PRIVATE toflib CLI11::CLI11)

add_executable(exrtotiff host/tools/exrtotiff.cpp)
target_compile_options(exrtotiff PRIVATE ${TOF_WARNINGS})
target_link_libraries(exrtotiff PRIVATE OpenEXR::OpenEXR TIFF::TIFF CLI11::CLI11 fmt::fmt)

include(GNUInstallDirs)
install(TARGETS toftracer exrtotiff RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS scripts/tofplot.py scripts/tofplot_batch.py scripts/autogenerate.py scripts/tofvideo.py
        DESTINATION ${CMAKE_INSTALL_BINDIR})

if(TOF_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TOF_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(TOF_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
