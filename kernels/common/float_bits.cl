// nextafter(v, +INFINITY) by an integer step on the bits (pbrt's
// NextFloatUp), for any float type: the same values as the library's
// nextafter, which PoCL does not inline — in offset_ray_origin it cost 13 %
// of the corner frame's process time. -0 steps from +0 (to the smallest
// subnormal, as nextafter does); +inf and NaN are returned unchanged.
//   TOF_NEXT_FLOAT_UP_FN(name, float type, int type, as_<int type>, as_<float type>)
#ifndef TOF_FLOAT_BITS_CL
#define TOF_FLOAT_BITS_CL

#define TOF_NEXT_FLOAT_UP_FN(NAME, F, I, AS_I, AS_F)                    \
  inline F NAME(F v) {                                                  \
    I b = AS_I(v);                                                      \
    b = select(b, (I)(0), b == (I)((int)0x80000000));                   \
    I r = select(b - (I)(1), b + (I)(1), b >= (I)(0));                  \
    return select(AS_F(r), v, isnan(v) || v == (F)(INFINITY));         \
  }

TOF_NEXT_FLOAT_UP_FN(next_float_up, float, int, as_int, as_float)
TOF_NEXT_FLOAT_UP_FN(next_float_up3, float3, int3, as_int3, as_float3)
// nextafter(v, -INFINITY) per component.
inline float3 next_float_down3(float3 v) { return -next_float_up3(-v); }

#endif
