// Lets one header describe a struct for OpenCL C and for C++.
// Shared structs use only scalar types and arrays (no float3: it is 16 bytes in
// OpenCL C and 12 in C++), so both sides agree on sizeof and offsetof.
//
// Each shared struct states its layout once, next to its definition, as
//   #define TOF_LAYOUT_Name(S, F) S(Name, sizeof) F(Name, field, offsetof) ...
//   TOF_CHECK_LAYOUT(Name)
// listing every field. TOF_CHECK_LAYOUT turns it into static assertions that
// the host compiler and every device compiler check (the kernel build fails
// on a mismatch); kernels/shared/layout.h lists the structs, and
// tests/layout_test.cpp compares what a device reports at run time
// (kernels/tests/layout_probe.cl) with the host's sizeof and offsetof.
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
#define TOF_OFFSETOF(type, field) __builtin_offsetof(type, field)
// Hot helpers forced inline: PoCL's inliner otherwise keeps some (the
// triangle test, the ray offsets, trace_lanes' lobe evaluators) as calls
// whose arguments and outputs go through memory.
#define TOF_HOT inline __attribute__((always_inline))
typedef uint tof_uint;
typedef int tof_int;
#else
#include <cstddef>
#include <cstdint>
#define TOF_ALIGN(n) alignas(n)
#define TOF_STATIC_ASSERT(c, m) static_assert(c, m)
#define TOF_OFFSETOF(type, field) offsetof(type, field)
typedef std::uint32_t tof_uint;
typedef std::int32_t tof_int;
#endif
#define TOF_CHECK_SIZE(type, bytes) TOF_STATIC_ASSERT(sizeof(type) == (bytes), #type " size");
#define TOF_CHECK_OFFSET(type, field, bytes) \
  TOF_STATIC_ASSERT(TOF_OFFSETOF(type, field) == (bytes), #type "." #field " offset");
#define TOF_CHECK_LAYOUT(type) TOF_LAYOUT_##type(TOF_CHECK_SIZE, TOF_CHECK_OFFSET)
#endif
