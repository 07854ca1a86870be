// Lets one header describe a struct for OpenCL C and for C++.
// Shared structs use only scalar types and arrays (no float3: it is 16 bytes in
// OpenCL C and 12 in C++), so both sides agree on sizeof and offsetof.
#ifndef TOF_COMPAT_H
#define TOF_COMPAT_H
#ifdef __OPENCL_C_VERSION__
#define TOF_ALIGN(n) __attribute__((aligned(n)))
// OpenCL C 1.2 has no static_assert: an array of negative size fails the
// build instead, so every device compiler (PoCL, the GPU drivers, clang for
// nvptx64/amdgcn in tests/gpu_compile_check.py) checks the layout the host has.
#define TOF_SA_CAT2(a, b) a##b
#define TOF_SA_CAT(a, b) TOF_SA_CAT2(a, b)
#define TOF_STATIC_ASSERT(c, m) typedef char TOF_SA_CAT(tof_static_assert_, __COUNTER__)[(c) ? 1 : -1]
typedef uint tof_uint;
typedef int tof_int;
#else
#include <cstdint>
#define TOF_ALIGN(n) alignas(n)
#define TOF_STATIC_ASSERT(c, m) static_assert(c, m)
typedef std::uint32_t tof_uint;
typedef std::int32_t tof_int;
#endif
#endif
