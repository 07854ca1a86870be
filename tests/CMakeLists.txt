# Every tests/*_test.cpp is its own doctest executable, registered with ctest.
# Tests that need the reference material get TOF_SHARED_DIR (../shared); they
# skip themselves when it is absent. Python tests run through pytest.
find_package(doctest REQUIRED)
add_library(tof_doctest_main STATIC doctest_main.cpp)
target_link_libraries(tof_doctest_main PUBLIC doctest::doctest)

get_filename_component(TOF_SHARED_DIR ${CMAKE_SOURCE_DIR}/../shared ABSOLUTE)
file(GLOB TOF_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${TOF_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE toflib tof_doctest_main)
  target_compile_options(${name} PRIVATE ${TOF_WARNINGS})
  target_compile_definitions(${name} PRIVATE
    TOF_SOURCE_DIR="${CMAKE_SOURCE_DIR}" TOF_SHARED_DIR="${TOF_SHARED_DIR}"
    TOF_BINARY="$<TARGET_FILE:toftracer>" TOF_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
  add_dependencies(${name} toftracer)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;TOF_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;TOF_KERNEL_LOG=${CMAKE_BINARY_DIR}/kernel-builds.log")
  list(APPEND TOF_ALL_TESTS ${name})
endforeach()

find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set(TOF_PY_ENV
    "TOF_BINARY=$<TARGET_FILE:toftracer>;TOF_EXRTOTIFF=$<TARGET_FILE:exrtotiff>;TOF_SOURCE_DIR=${CMAKE_SOURCE_DIR};TOF_SHARED_DIR=${TOF_SHARED_DIR};POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;TOF_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache;TOF_KERNEL_LOG=${CMAKE_BINARY_DIR}/kernel-builds.log")
  list(APPEND TOF_ALL_TESTS python_tests)
  # The Slurm tests (a real Slurm started on localhost) run as their own ctest entry.
  add_test(NAME python_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest -q ${CMAKE_CURRENT_SOURCE_DIR}/python
                   --ignore=${CMAKE_CURRENT_SOURCE_DIR}/python/test_slurm.py)
  set_tests_properties(python_tests PROPERTIES ENVIRONMENT "${TOF_PY_ENV}")
  add_test(NAME slurm_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -rs ${CMAKE_CURRENT_SOURCE_DIR}/python/test_slurm.py)
  set_tests_properties(slurm_tests PROPERTIES ENVIRONMENT "${TOF_PY_ENV}" LABELS "slurm")
endif()

# GPU portability without a GPU: every kernel program the shipped and test scenes build,
# compiled by clang's OpenCL C front end for NVIDIA and AMD targets, with a private-memory
# check (tests/gpu_compile_check.py). Skipped (77) where clang cannot target them.
find_program(TOF_CLANG NAMES clang-14 clang)
if(Python3_FOUND AND TOF_CLANG)
  add_test(NAME gpu_compile_check
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/gpu_compile_check.py
                   --toftracer $<TARGET_FILE:toftracer> --source-dir ${CMAKE_SOURCE_DIR} --clang ${TOF_CLANG}
                   --build-log ${CMAKE_BINARY_DIR}/kernel-builds.log)
  # After the other tests (when they run too), so their kernel builds are in the log.
  set_tests_properties(gpu_compile_check PROPERTIES SKIP_RETURN_CODE 77 LABELS "gpu_compile" DEPENDS "${TOF_ALL_TESTS}")
endif()
