// Queue appends aggregated per work-group. A global atomic per path made the
// queue counters' cache line bounce between the CPU cores: in the shade stage
// of the 128-spp corner frame the two `lock xadd`s and the counter reads
// behind them were 40 % of the kernel's samples (perf annotate). Here each
// work-item takes its place in the group with a local atomic and one item
// reserves the group's block of each queue with one global atomic, so a
// group's entries stay together and in order.
//
// Every work-item of the group must call these (they have barriers). The ray
// counts below are one atomic per work-item instead, at its end: a barrier
// makes PoCL keep every value live across it in per-work-item context
// arrays, which cost the path kernels 8-9 % (BENCHMARKS.md, "Where the lanes kernel's time goes").
#ifndef TOF_QUEUE_CL
#define TOF_QUEUE_CL

// __local words wg_append2 needs for n queues (a kernel declares them at its
// top level, as OpenCL C 1.2 asks).
#define WG_QUEUE_WORDS(n) (2 * (n))

// What shade_path asks to be appended to: the other ray queue (the path
// goes on) and the shadow queue (a light sample to test).
#define SHADE_CONTINUE 1u
#define SHADE_SHADOW 2u

// Appends `value` to queue q0 (count counters[c0]) where p0 and to q1
// (counters[c1]) where p1.
inline void wg_append2(__local volatile uint* w, __global volatile uint* counters, uint value, bool p0, uint c0,
                       __global uint* q0, bool p1, uint c1, __global uint* q1) {
  const bool first = get_local_id(0) == 0;
  if (first) {
    w[0] = 0u;
    w[1] = 0u;
  }
  barrier(CLK_LOCAL_MEM_FENCE);
  uint s0 = p0 ? atomic_inc(&w[0]) : 0u;
  uint s1 = p1 ? atomic_inc(&w[1]) : 0u;
  barrier(CLK_LOCAL_MEM_FENCE);
  if (first) {
    w[2] = w[0] ? atomic_add(&counters[c0], w[0]) : 0u;
    w[3] = w[1] ? atomic_add(&counters[c1], w[1]) : 0u;
  }
  barrier(CLK_LOCAL_MEM_FENCE);
  if (p0) q0[w[2] + s0] = value;
  if (p1) q1[w[3] + s1] = value;
}

// *counter += n: one global atomic per work-item, without a barrier (see
// count_rays).
inline void add_count(__global volatile uint* counter, uint n) {
  if (n) atomic_add(counter, n);
}

// Adds n to the 64-bit ray count counters[Q_TOTAL_LO, HI]: one global atomic
// per work-item (trace_paths: a path each; trace_lanes: many). No barrier: PoCL then compiles the kernel as one parallel
// region, with no per-work-item context arrays for the state live across a
// barrier (BENCHMARKS.md, "Where the lanes kernel's time goes").
inline void count_rays(__global volatile uint* counters, uint n) {
  if (n) {
    uint old = atomic_add(&counters[Q_TOTAL_LO], n);
    if (old + n < old) atomic_inc(&counters[Q_TOTAL_HI]);
  }
}

#endif
