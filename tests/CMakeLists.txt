# Every tests/<name>_test.cpp is its own doctest executable, registered with
# ctest under one or more labels:
#   unit    seconds each, no rendering (parser, flattening, BVH, writers,
#           kernel probes)
#   render  renders scenes with the toftracer binary and checks the numbers
#   slow    tens of seconds each on 2 cores: many renders or seeds, a 10^8-record
#           reduction, a million-primitive BVH
#   opencl  (with unit) runs OpenCL in-process: left out of the sanitizer run
# `ctest -L unit` is the quick check (scripts/run_tests.sh --fast); every test
# runs by default. Tests that need the reference material get TOF_SHARED_DIR
# (../shared); they skip themselves when it is absent. Python tests run
# through pytest.
find_package(doctest REQUIRED)
add_library(tof_doctest_main STATIC doctest_main.cpp)
target_link_libraries(tof_doctest_main PUBLIC doctest::doctest)

get_filename_component(TOF_SHARED_DEFAULT ${CMAKE_SOURCE_DIR}/../shared ABSOLUTE)
set(TOF_SHARED_DIR ${TOF_SHARED_DEFAULT} CACHE PATH "The reference material some tests compare with (skipped when absent)")
set(TOF_TEST_ENV "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;TOF_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;TOF_KERNEL_LOG=${CMAKE_BINARY_DIR}/kernel-builds.log;TOF_KERNEL_CACHE_MODE=source")

# The test drivers' own code is compiled at -O1 in optimised builds: what they
# test (toflib, the binary, the kernels) keeps the build type's flags, and -O1
# compiles a test file in about 55 % of -O3's time (scene_parser_test 7.4 ->
# 4.0 s, tof_films_test 13.4 -> 8.7 s, measured) while loops in the tests
# themselves (the 10^8-record reference sum) stay fast.
set(TOF_TEST_OPT $<$<CONFIG:Release,RelWithDebInfo>:-O1>)
target_compile_options(tof_doctest_main PRIVATE ${TOF_TEST_OPT})

# tof_test(NAME LABELS... [SLOW_CASES PATTERN]): tests/NAME.cpp, linked with
# toflib, one ctest entry with LABELS; with SLOW_CASES the doctest cases
# matching PATTERN are a second entry NAME_slow labelled `slow` and left out of
# the first.
function(tof_test name)
  cmake_parse_arguments(T "" "SLOW_CASES" "" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE toflib tof_doctest_main)
  target_compile_options(${name} PRIVATE ${TOF_WARNINGS} ${TOF_TEST_OPT})
  target_compile_definitions(${name} PRIVATE
    TOF_SOURCE_DIR="${CMAKE_SOURCE_DIR}" TOF_SHARED_DIR="${TOF_SHARED_DIR}"
    TOF_BINARY="$<TARGET_FILE:toftracer>" TOF_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
  # The binary, for the tests that run it. The unit tests without opencl do
  # not: the sanitizer build (scripts/run_tests.sh) builds only them, and the
  # binary would load PoCL, which is not sanitizer-clean (a unit test that runs
  # the binary is labelled opencl, as cli_check_test is).
  if(NOT T_UNPARSED_ARGUMENTS STREQUAL "unit")
    add_dependencies(${name} toftracer)
  endif()
  if(T_SLOW_CASES)
    add_test(NAME ${name} COMMAND ${name} "--test-case-exclude=${T_SLOW_CASES}")
    add_test(NAME ${name}_slow COMMAND ${name} "--test-case=${T_SLOW_CASES}")
    set_tests_properties(${name}_slow PROPERTIES ENVIRONMENT "${TOF_TEST_ENV}" LABELS "slow")
  else()
    add_test(NAME ${name} COMMAND ${name})
  endif()
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "${TOF_TEST_ENV}" LABELS "${T_UNPARSED_ARGUMENTS}")
  # gpu_compile_check runs after every test (their kernel builds are in the log).
  set(names ${name})
  if(T_SLOW_CASES)
    list(APPEND names ${name}_slow)
  endif()
  set(TOF_ALL_TESTS ${TOF_ALL_TESTS} ${names} PARENT_SCOPE)
endfunction()
set(TOF_ALL_TESTS "")

# unit: no rendering.
tof_test(scene_tokenizer_test unit)
tof_test(scene_parser_test unit)
tof_test(scene_params_test unit)
tof_test(scene_errors_test unit)
tof_test(scene_reference_test unit)
tof_test(spectrum_test unit)
tof_test(mesh_loaders_test unit)
tof_test(bvh_test unit SLOW_CASES "*million*")
tof_test(exr_test unit)
tof_test(image_io_test unit)
tof_test(text_format_test unit)
tof_test(image_tiles_test unit)
# unit, but they run OpenCL in-process (probe kernels on PoCL, the binary's
# --list-devices).
tof_test(cli_check_test unit opencl)
tof_test(cl_runtime_test unit opencl)
tof_test(intersect_test unit opencl)
tof_test(bsdf_test unit opencl)
tof_test(fast_mod_test unit opencl)
tof_test(layout_test unit opencl)
tof_test(reduce_precision_test opencl slow)
# render: the binary renders scenes.
tof_test(tof_analytic_test render)
tof_test(mis_path_length_test render)
tof_test(tof_films_test render)
tof_test(tof_memory_test render)
tof_test(materials_test render)
tof_test(alpha_test render)
tof_test(textures_test render)
tof_test(lights_test render slow)
tof_test(render_image_test render slow)
tof_test(bdpt_test render slow)
tof_test(robustness_test render)
tof_test(device_fallback_test render)
tof_test(multi_device_test render)
tof_test(schedule_test render)
tof_test(colour_test render)
tof_test(units_test render)
tof_test(split_merge_test render)
tof_test(hostile_input_test render)
tof_test(media_test render)

find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set(TOF_PY_ENV
    "TOF_BINARY=$<TARGET_FILE:toftracer>;TOF_EXRTOTIFF=$<TARGET_FILE:exrtotiff>;TOF_SOURCE_DIR=${CMAKE_SOURCE_DIR};TOF_SHARED_DIR=${TOF_SHARED_DIR};${TOF_TEST_ENV}")
  # One ctest entry per test file (python_test_NAME), so that ctest -j spreads
  # them over the cores; the Slurm tests (a real Slurm started on localhost)
  # are slurm_tests.
  file(GLOB TOF_PY_TEST_FILES ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
  foreach(f ${TOF_PY_TEST_FILES})
    get_filename_component(n ${f} NAME_WE)
    if(n STREQUAL "test_slurm")
      continue()
    endif()
    string(REGEX REPLACE "^test_" "python_test_" n ${n})
    add_test(NAME ${n} COMMAND ${Python3_EXECUTABLE} -m pytest -q ${f})
    set_tests_properties(${n} PROPERTIES ENVIRONMENT "${TOF_PY_ENV}" LABELS "render")
    list(APPEND TOF_ALL_TESTS ${n})
  endforeach()
  add_test(NAME slurm_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -rs ${CMAKE_CURRENT_SOURCE_DIR}/python/test_slurm.py)
  set_tests_properties(slurm_tests PROPERTIES ENVIRONMENT "${TOF_PY_ENV}" LABELS "slurm")
  # In the list gpu_compile_check waits for, so that ctest -j ranks it with the
  # others and its COST starts it first: it mostly waits for its daemons.
  list(APPEND TOF_ALL_TESTS slurm_tests)
endif()

# GPU portability without a GPU: every kernel program the shipped and test scenes build,
# compiled by clang's OpenCL C front end for NVIDIA and AMD targets, with a private-memory
# check (tests/gpu_compile_check.py). Skipped (77) where clang cannot target them.
# ctest -j starts the tests of highest COST first; without costs (a fresh
# build folder has no Testing/Temporary/CTestCostData.txt) it takes them in the
# order above and the long ones that come last stretch the run. CPU-seconds
# (user + sys, children included) of each test run alone, in this order, with
# the kernel caches shared and cold at the start (docs/testing.md), rounded;
# slurm_tests (18 CPU-s) mostly waits for its daemons, so it gets the most and
# starts first.
foreach(c slurm_tests:500 schedule_test:64 mis_path_length_test:50 python_test_autogenerate:46
          render_image_test:39 robustness_test:26 bdpt_test:14 python_test_tofplot:18 tof_memory_test:14
          lights_test:16 split_merge_test:17 textures_test:12 bsdf_test:13 colour_test:11 tof_films_test:10
          python_test_outputs:9 python_test_nlos:8 python_test_tofvideo:6 multi_device_test:6 materials_test:6
          device_fallback_test:4 alpha_test:5 cl_runtime_test:7 cli_check_test:4 intersect_test:4
          python_test_cwtof:5 python_test_slurm_scripts:4 tof_analytic_test:2 hostile_input_test:3
          python_test_media:72 media_test:3)
  string(REPLACE ":" ";" c ${c})
  list(GET c 0 t)
  list(GET c 1 cost)
  if(TEST ${t})
    set_tests_properties(${t} PROPERTIES COST ${cost})
  endif()
endforeach()

# Tests whose renders are tiny, so that cold kernel builds are most of their
# time, build the kernels unoptimised (TOF_KERNEL_OPT=0, -cl-opt-disable: a cold
# PoCL build in about half the CPU time, renders about 4x slower, the same
# bytes, so what they check does not change; docs/testing.md, "Unoptimised
# kernel builds"). The tests whose renders are larger (bsdf_test, media,
# films, split/merge, memory) keep optimised kernels: they take longer
# unoptimised. The list shares its programs: mis_path_length_test's scenes
# are those of schedule_test and bdpt_test. python_test_autogenerate is not
# in it: its renders with the real binary are 100 x 100 frames of the corner,
# whose programs the optimised tests build too (48 -> 40 CPU-s warm).
foreach(t schedule_test mis_path_length_test render_image_test bdpt_test materials_test colour_test
          lights_test alpha_test device_fallback_test slurm_tests textures_test python_test_nlos)
  if(TEST ${t})
    get_test_property(${t} ENVIRONMENT env)
    set_tests_properties(${t} PROPERTIES ENVIRONMENT "${env};TOF_KERNEL_OPT=0")
  endif()
endforeach()

find_program(TOF_CLANG NAMES clang-14 clang)
if(Python3_FOUND AND TOF_CLANG)
  add_test(NAME gpu_compile_check
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/gpu_compile_check.py
                   --toftracer $<TARGET_FILE:toftracer> --source-dir ${CMAKE_SOURCE_DIR} --clang ${TOF_CLANG}
                   --build-log ${CMAKE_BINARY_DIR}/kernel-builds.log)
  # After the other tests (when they run too), so their kernel builds are in the log.
  set_tests_properties(gpu_compile_check PROPERTIES SKIP_RETURN_CODE 77 LABELS "gpu_compile" DEPENDS "${TOF_ALL_TESTS}")
endif()
