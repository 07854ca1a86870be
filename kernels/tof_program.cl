// The whole render program: every stage and reduction, built once per scene
// feature set (-D options) and cached.
#include "stages/generate.cl"
#include "stages/intersect_closest.cl"
#include "stages/shade.cl"
#include "stages/intersect_shadow.cl"
#include "stages/advance.cl"
#include "stages/trace_paths.cl"
#include "stages/trace_lanes.cl"
#include "reduce/film_accumulate.cl"
