# Benchmarks (not tests): ray throughput of the OpenCL traversal against Embree 3.
# Enabled with -DTOF_BUILD_BENCH=ON; see BENCHMARKS.md for the command and results.
find_package(embree 3 REQUIRED)
add_executable(rays_bench rays_bench.cpp)
target_compile_options(rays_bench PRIVATE ${TOF_WARNINGS})
target_link_libraries(rays_bench PRIVATE toflib embree)
