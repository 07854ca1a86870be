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
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;TOF_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache")
endforeach()

find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/python)
  add_test(NAME python_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest -q ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python_tests PROPERTIES ENVIRONMENT
    "TOF_BINARY=$<TARGET_FILE:toftracer>;TOF_EXRTOTIFF=$<TARGET_FILE:exrtotiff>;TOF_SOURCE_DIR=${CMAKE_SOURCE_DIR};TOF_SHARED_DIR=${TOF_SHARED_DIR};POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;TOF_CACHE_DIR=${CMAKE_BINARY_DIR}/kernel-cache")
endif()
