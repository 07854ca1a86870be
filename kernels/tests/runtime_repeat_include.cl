// The include expansion leaves out a repeat only where it is certainly empty
// (host/cl/runtime.cpp): the guarded runtime_inc.h twice at file level, once
// expanded; runtime_inc2.h twice in one branch (once expanded), again in the
// other branch and after the #endif (expanded: either branch may be dropped).
// probe() returns 3.5 + 0.25 with or without PROBE_A.
#include "tests/runtime_inc.h"
#include "tests/runtime_inc.h"
#ifdef PROBE_A
#include "tests/runtime_inc2.h"
#include "tests/runtime_inc2.h"
#else
#include "tests/runtime_inc2.h"
#endif
#include "tests/runtime_inc2.h"

__kernel void probe(__global float* y) { y[get_global_id(0)] = probe_value() + probe_value2(); }
