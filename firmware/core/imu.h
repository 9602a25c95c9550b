/*
 * The IMU path (hil/kernel_imu.py in C): with CONFIG flag 2 and FRAME's gyro the kernel
 * removes the rotational flow, with flag 3 and FRAME's normal it weighs the samples by
 * the known-attitude tilted plane (docs/MODEL.md, "A camera that rotates").
 *
 * Per frame (imu.c), in float32 and a few float64 operations done in integers (wide.h):
 * the normal normalised; the tilt weight w = 1 + p X2 + q Y2, P = round(p 2^30),
 * Q = round(q 2^30), must lie in (0, 2) at the corners; |ω| dt <= TAUHIL_MAX_TURN_RAD;
 * R = exp([ω]× dt) by Rodrigues' formula; the rotational shift's constants A, B, C, Dx,
 * Dy and the bound on the shift, <= TAUHIL_MAX_ROTATION_SHIFT_PX.
 *
 * Per sample (imu_rows.c), in integers: w in Q2.14, gxw = (gx w_q + 2^13) >> 14,
 * G2w = X2 gxw + Y2 gyw; the single pass's dI_q8 = (dI << 8) + ((gx du + gy dv +
 * 2^(k-1)) >> k) with (du, dv) the Q16.16 rotational shift; a homography pass's source
 * in prev, P0 = G (x̄, ȳ, 1) with G = R (I + dt v nᵀ/n_z), from the pass's fixed-point
 * homography (tauhil_homography_of): P0z in Q40 and f P0x, f P0y in Q32 px, each
 * affine in the pixel's doubled coordinates, x0 = f P0x / P0z in Q16.16 by a reciprocal
 * of P0z (a 16-bit seed from one 32-bit division and a Newton step) and a 96-bit
 * product, then the six-by-six quintic warp there.  The nine sums are int64, with
 * NumPy's wrapping where a reading is absurd enough to leave the stated bounds.
 *
 * The estimate (imu_estimate.c): the single pass; or a pass on prev warped by the
 * rotation alone, then up to `refine` more, v updated in float32 each time, stopping
 * after a pass whose update moves no corner pixel by more than TAUHIL_STOP_SHIFT_PX.
 */
#ifndef TAUHIL_IMU_H
#define TAUHIL_IMU_H

#include "interval.h"
#include "kernel.h"

/* Whether the three floats of v are finite (neither infinite nor NaN): a reading's
 * check in imu.c, and the updated velocity's in imu_estimate.c. */
static inline int tauhil_finite3(const float v[3])
{
    int i;
    for (i = 0; i < 3; i++)
        if ((tauhil_f32_bits(v[i]) & 0x7F800000u) == 0x7F800000u)
            return 0;
    return 1;
}

/* The frame's constants from the gyro and normal the estimate uses (a field whose flag
 * is clear: no rotation, or the normal along the optical axis); imu->ok says whether
 * the reading is possible. */
void tauhil_imu_init(tauhil_imu *imu, const tauhil_kernel *kernel, const tauhil_interval *interval,
                     const float gyro_rad_s[3], const float normal[3]);

/* The limits on a homography's coefficients (|X2|, |Y2| < 2^10 keeps each pixel's sums
 * inside int64) and on the P0z whose source counts (hil/limits.py). */
#define TAUHIL_HOMOGRAPHY_LINEAR_LIMIT ((int64_t)1 << TAUHIL_HOMOGRAPHY_LINEAR_BITS)
#define TAUHIL_HOMOGRAPHY_CONSTANT_LIMIT ((int64_t)1 << TAUHIL_HOMOGRAPHY_CONSTANT_BITS)
#define TAUHIL_DEN_MIN_Q40 ((int64_t)1 << TAUHIL_DEN_MIN_Q40_BITS)

/* The homography of a pass at velocity v [1/s] (hil.kernel_imu.homography_q): G in
 * float32, each coefficient rounded from float64; returns 0 when one is not finite or
 * leaves its limit, and the pass is then invalid. */
int tauhil_homography_of(const tauhil_imu *imu, const float v[3], tauhil_homography *h);

/* exp([ω]× dt) in float32 (hil.kernel_imu.rotation_f32). */
void tauhil_rotation_f32(const float gyro_rad_s[3], float dt_s, float rotation[3][3]);

/* R v, as NumPy's float32 matrix-vector product computes it on this machine. */
void tauhil_rotate_f32(const float rotation[3][3], const float v[3], float out[3]);

/* P = round(p 2^30), Q = round(q 2^30) of a normal (hil.kernel_imu.weight_q14);
 * returns 0 when they do not fit an int64 (an absurd normal). */
int tauhil_tilt_q30(const float normal[3], float f_px, int64_t *p_q30, int64_t *q_q30);

/* x >> k rounded down, for any int64 x (an arithmetic shift); inline, as the weight
 * below, because the IMU passes take them at every sample. */
static inline int64_t tauhil_floor_shift(int64_t x, int k)
{
    return x >= 0 ? x >> k : -1 - ((-1 - x) >> k);
}

/* The int64 whose bits are x's: NumPy's wrapping, without an implementation-defined cast. */
static inline int64_t tauhil_as_int64(uint64_t x)
{
    return x <= (uint64_t)INT64_MAX ? (int64_t)x : -(int64_t)(~x) - 1;
}

/* w at doubled coordinates, Q2.14: 16384 + ((P X2 + Q Y2 + 2^15) >> 16), with int64 wrapping. */
static inline int64_t tauhil_weight_q14(int64_t p_q30, int64_t q_q30, int64_t x2, int64_t y2)
{
    const uint64_t sum = (uint64_t)p_q30 * (uint64_t)x2 + (uint64_t)q_q30 * (uint64_t)y2 + (1u << 15);
    return tauhil_as_int64((uint64_t)tauhil_floor_shift(tauhil_as_int64(sum), 16) + 16384u);
}

/* imu_estimate.c: θ from the IMU path; result->sums are left as they are. */
tauhil_status tauhil_imu_estimate(const tauhil_kernel *kernel, const uint8_t *prev, const uint8_t *curr,
                                  const tauhil_interval *interval, const tauhil_imu *imu,
                                  tauhil_pass_runner runner, void *runner_context, tauhil_estimate_result *result);

#endif /* TAUHIL_IMU_H */
