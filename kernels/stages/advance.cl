// One work-item: moves the wavefront to the next depth (the next stage reads
// the queue the shade stage just filled), empties the queues it will fill, and
// counts the rays traced at this depth.
#include "common/args.cl"

__kernel void advance(STAGE_PARAMS) {
  if (get_global_id(0) != 0) return;
  uint depth = counters[Q_DEPTH];
  uint traced = counters[(depth & 1u) ? Q_RAYS_B : Q_RAYS_A] + counters[Q_SHADOW];
  uint lo = counters[Q_TOTAL_LO];
  uint nlo = lo + traced;
  counters[Q_TOTAL_LO] = nlo;
  if (nlo < lo) counters[Q_TOTAL_HI] += 1u;
  depth += 1u;
  counters[Q_DEPTH] = depth;
  counters[(depth & 1u) ? Q_RAYS_A : Q_RAYS_B] = 0;  // the next shade's output queue
  counters[Q_SHADOW] = 0;
}
