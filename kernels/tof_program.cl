// The whole render program: every stage and reduction, built once per scene
// feature set (-D options) and cached.
// With -DTOF_LANES_PROGRAM (a render in lanes, host/render/kernel_program.cpp)
// the lanes kernel is the only stage.
#ifndef TOF_LANES_PROGRAM
#include "stages/generate.cl"
#include "stages/intersect_closest.cl"
#include "stages/shade.cl"
#include "stages/intersect_shadow.cl"
#include "stages/advance.cl"
#include "stages/trace_paths.cl"
#endif
#include "stages/trace_lanes.cl"
#include "reduce/film_accumulate.cl"
