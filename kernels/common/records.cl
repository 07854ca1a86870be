// Record slots of a tofpath path: with emitters a path can hit (area lights,
// an infinite light) two per depth, 2 depth (emission seen) and 2 depth + 1
// (light sample); without, only the light samples, one per depth. The host
// allocates records_per_path = maxdepth x that (host/render/render.cpp).
#ifndef TOF_RECORDS_CL
#define TOF_RECORDS_CL
#if defined(TOF_HAS_AREA_LIGHTS) || defined(TOF_HAS_INFINITE_LIGHT)
#define TOF_EMISSION_RECORDS 1
#define REC_SLOT_EMISSION(depth) (2u * (depth))
#define REC_SLOT_LIGHT(depth) (2u * (depth) + 1u)
#else
#define REC_SLOT_LIGHT(depth) (depth)
#endif
#endif
