// The tofbipath program (bidirectional path tracing with ToF records): its
// three kernels and the film reductions, built apart from tof_program.cl so
// the unidirectional stages are untouched by it.
#include "bdpt/bdpt_kernels.cl"
#include "reduce/film_accumulate.cl"
