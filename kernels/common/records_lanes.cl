// A record's value at the lane width LW (common/lanes.h): the band mean of
// a contribution of w c[b] per band (record_value, LW 1, and the lanes
// kernel's records and bins). Included once per width (the includer sets LW
// and includes common/lanes.h first).
#if (LW == 1 && !defined(TOF_RECORDS_LANES_1)) || (LW != 1 && !defined(TOF_RECORDS_LANES_PK))
#if LW == 1
#define TOF_RECORDS_LANES_1
#else
#define TOF_RECORDS_LANES_PK
#endif
inline lane_f LN(record_value)(const lane_f* c, float w) {
  lane_f sum = (lane_f)(0.0f);
  for (int b = 0; b < TOF_NBANDS; ++b) {
    const lane_f v = c[b] * w;  // its own statement: rounded before the sum, never contracted into it
    sum += v;
  }
  return sum * (1.0f / TOF_NBANDS);
}
#endif
