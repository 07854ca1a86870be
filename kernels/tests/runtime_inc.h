// Included by runtime_cond_include.cl.
#ifndef TOF_RUNTIME_INC_H
#define TOF_RUNTIME_INC_H
inline float probe_value(void) { return 3.5f; }
#endif
