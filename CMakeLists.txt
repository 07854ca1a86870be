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

find_package(OpenCL REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(TIFF REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PNG REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_path(GLM_INCLUDE_DIR glm/glm.hpp REQUIRED)
find_path(RANDOM123_INCLUDE_DIR Random123/philox.h REQUIRED)

set(TOF_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter)

# --- OpenCL sources embedded into the binary -------------------------------
# Every file under kernels/ plus the Random123 headers the kernels include is
# turned into a string table; the host resolves #include from that table, so an
# installed binary needs no kernel directory (--kernel-dir overrides it).
file(GLOB_RECURSE TOF_KERNEL_FILES CONFIGURE_DEPENDS
     ${CMAKE_SOURCE_DIR}/kernels/*.cl ${CMAKE_SOURCE_DIR}/kernels/*.h ${CMAKE_SOURCE_DIR}/kernels/*.def)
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
set(TOF_RGB_TABLE_CPP ${CMAKE_BINARY_DIR}/generated/rgb_spectrum_table.cpp)
add_custom_command(
  OUTPUT ${TOF_RGB_TABLE_CPP}
  COMMAND rgb2spec_opt ${TOF_RGB_TABLE_CPP} ${TOF_RGB_TABLE_RES}
  DEPENDS rgb2spec_opt
  COMMENT "Fitting the RGB -> spectrum table (rgb2spec_opt, resolution ${TOF_RGB_TABLE_RES})"
  VERBATIM)

# --- the library shared by the executable, the tests and the fuzzer --------
file(GLOB_RECURSE TOF_HOST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/host/*.cpp)
list(FILTER TOF_HOST_SOURCES EXCLUDE REGEX ".*/host/main\\.cpp$")
list(FILTER TOF_HOST_SOURCES EXCLUDE REGEX ".*/host/tools/.*")
add_library(toflib STATIC ${TOF_HOST_SOURCES} ${TOF_EMBED_CPP} ${TOF_RGB_TABLE_CPP})
target_include_directories(toflib PUBLIC ${CMAKE_SOURCE_DIR}/host ${CMAKE_SOURCE_DIR}/kernels ${CMAKE_SOURCE_DIR}
                           ${GLM_INCLUDE_DIR} ${RANDOM123_INCLUDE_DIR})
target_compile_definitions(toflib PUBLIC CL_TARGET_OPENCL_VERSION=120 GLM_FORCE_CXX17
                           TOF_VERSION="${PROJECT_VERSION}")
target_compile_options(toflib PRIVATE ${TOF_WARNINGS})
target_link_libraries(toflib PUBLIC OpenCL::OpenCL OpenEXR::OpenEXR fmt::fmt ZLIB::ZLIB PNG::PNG)
target_include_directories(toflib PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(toflib PUBLIC ${HDF5_C_LIBRARIES})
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
