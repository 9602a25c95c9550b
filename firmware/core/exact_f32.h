/*
 * float32 operations that hil/kernel_imu.py performs and C's soft float has no exact
 * counterpart for, computed in integers: a correctly rounded square root, a fused
 * multiply-add (the 3x3 float32 products fuse in a fixed order: imu.c), sin and 1 - cos
 * of a float32 angle as float64 rounded to float32 (Python's math.sin and math.cos), and
 * np.round to an integer.
 */
#ifndef TAUHIL_EXACT_F32_H
#define TAUHIL_EXACT_F32_H

#include <stdint.h>

/* sqrt(x) correctly rounded; what F32(math.sqrt(float(x))) gives, since float64 keeps
 * more than twice float32's bits.  NaN and negative x give NaN, +inf gives +inf. */
float tauhil_sqrt_f32(float x);

/* a · b + c with one rounding (fmaf). */
float tauhil_fma_f32(float a, float b, float c);

/* F32(math.sin(x)) and F32(1.0 - math.cos(x)) for 0 <= x < 1: the float64 value rounded
 * to nearest-even, then to float32, from a 128-bit fixed-point series (exact to 2^-123,
 * so the roundings are those of a correctly rounded libm). */
float tauhil_sin_f32(float x);
float tauhil_one_minus_cos_f32(float x);

/* int(np.round(x)) for a float32 x (half to even); 0 with *fits = 0 when x is not
 * finite or |x| >= 2^63. */
int64_t tauhil_round_f32(float x, int *fits);

#endif /* TAUHIL_EXACT_F32_H */
