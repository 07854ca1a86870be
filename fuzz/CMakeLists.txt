# libFuzzer target for the pbrt parser. Two ways in:
#  - from the top level with -DTOF_BUILD_FUZZ=ON and CMAKE_CXX_COMPILER=clang++;
#  - standalone, `cmake -S fuzz -B build-fuzz` (what scripts/fuzz_smoke.sh does),
#    which needs only clang, zlib and glm, not OpenCL or the rest of toflib.
# Either way the host/scene sources are compiled directly into the fuzzer.
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  cmake_minimum_required(VERSION 3.20)
  project(toftracer_fuzz LANGUAGES C CXX)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  set(CMAKE_CXX_EXTENSIONS OFF)
  find_package(ZLIB REQUIRED)
  find_path(GLM_INCLUDE_DIR glm/glm.hpp REQUIRED)
  set(TOF_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter)
  get_filename_component(TOF_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)
else()
  set(TOF_ROOT ${CMAKE_SOURCE_DIR})
endif()

if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzzer needs clang (libFuzzer); got ${CMAKE_CXX_COMPILER_ID}")
endif()

set(TOF_SCENE_SOURCES host/scene/param_set.cpp host/scene/parser.cpp host/scene/plugins.cpp host/scene/tokenizer.cpp)
list(TRANSFORM TOF_SCENE_SOURCES PREPEND ${TOF_ROOT}/)
add_executable(fuzz_parser fuzz_parser.cpp ${TOF_SCENE_SOURCES})
target_include_directories(fuzz_parser PRIVATE ${TOF_ROOT}/host ${GLM_INCLUDE_DIR})
target_compile_definitions(fuzz_parser PRIVATE GLM_FORCE_CXX17)
target_compile_options(fuzz_parser PRIVATE -g -fsanitize=fuzzer,address,undefined
                       -fno-sanitize-recover=undefined ${TOF_WARNINGS})
target_link_options(fuzz_parser PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_parser PRIVATE ZLIB::ZLIB)
