/*
 * The refinement warp's fixed-point quintic B-spline (hil/kernel_warp.py): Q16.16
 * source coordinates, six Q0.12 weights per axis for the taps at floor - 2 .. floor + 3,
 * a Q8.8 result; out(x) = frame((x - shift) / scale) for a refine pass, at arbitrary
 * points for a homography pass, and curr smoothed by the same kernel at whole pixels.
 */
#ifndef TAUHIL_WARP_H
#define TAUHIL_WARP_H

#include <stdint.h>

#include "interval.h"
#include "kernel.h"

#define TAUHIL_Q16 65536
#define TAUHIL_Q12 4096

/* Q16.16 source coordinate of output index i along an axis of `size`: float32
 * ((i - centre) - shift) / scale + centre, times 2^16, rounded half to even (np.round),
 * then cast to int64 and to int32 as NumPy casts on x86-64 (beyond int64, and NaN, give
 * INT64_MIN, whose low 32 bits are 0; the int32 keeps the low 32 bits). */
int32_t tauhil_source_q16(int i, int size, float scale, float shift);

/* That rounding alone: np.round(coord * 2^16).astype(np.int64).astype(np.int32), from
 * the float's bits (soft float would spend hundreds of instructions on the compares and
 * conversions); inline, for the homography pass's every pixel. */
/* The low 32 bits of np.round(value).astype(np.int64) (half to even; beyond int64, and
 * NaN, give INT64_MIN, as x86-64 casts). */
static inline uint32_t tauhil_rounded_low_bits(float value)
{
    const uint32_t bits = tauhil_f32_bits(value), negative = bits >> 31;
    const int exponent = (int)((bits >> 23) & 0xFF) - 127;
    const uint32_t mantissa = (bits & 0x7FFFFFu) | 0x800000u; /* value = mantissa · 2^(exponent - 23) */
    uint32_t magnitude;
    if (exponent == 128 || exponent >= 63)
        return 0; /* NaN, infinite, or beyond int64: INT64_MIN, whose low 32 bits are 0 */
    if (exponent < -1)
        return 0; /* |value| < 0.5, subnormals included */
    if (exponent >= 23) {
        magnitude = exponent - 23 < 32 ? mantissa << (exponent - 23) : 0u;
    } else {
        const int shift = 23 - exponent; /* 1 .. 24 */
        const uint32_t rest = mantissa & ((1u << shift) - 1u), half = 1u << (shift - 1);
        magnitude = mantissa >> shift;
        if (rest > half || (rest == half && (magnitude & 1u)))
            magnitude++;
    }
    return negative ? 0u - magnitude : magnitude;
}

static inline int32_t tauhil_as_int32(uint32_t low)
{
    return low <= (uint32_t)INT32_MAX ? (int32_t)low : (int32_t)(low - 0x80000000u) + INT32_MIN;
}

/* value · 2^16, exactly (an exponent change) unless it would overflow or is subnormal. */
static inline float tauhil_times_q16(float value)
{
    const uint32_t bits = tauhil_f32_bits(value), field = (bits >> 23) & 0xFF;
    if (field != 0 && field < 255 - 16)
        return tauhil_f32_from_bits(bits + (16u << 23));
    return value * (float)TAUHIL_Q16;
}

static inline int32_t tauhil_q16_of(float coord)
{
    return tauhil_as_int32(tauhil_rounded_low_bits(tauhil_times_q16(coord)));
}


/* The six Q0.12 weights of a fraction u = 0 .. 4096 past the floor (hil/kernel_warp.py's
 * docstring: w0, w5 the B-spline's outer weights rounded, w1, w4 the next ones, and w2,
 * w3 from the sum and the centroid). */
void tauhil_bspline_weights_q12(uint32_t u, uint16_t weights[TAUHIL_TAPS]);

/* Whether a Q16.16 coordinate has all six taps in an axis of `size`: [2, size - 3]. */
static inline int tauhil_inside_q16(int32_t coord_q16, int size)
{
    return coord_q16 >= TAUHIL_WARP_TAP_REACH * TAUHIL_Q16
           && coord_q16 <= (int32_t)(size - 1 - TAUHIL_WARP_TAP_REACH) * TAUHIL_Q16;
}

/* One coordinate's taps (hil.kernel_warp.bspline_taps_q): the first tap's index (the
 * six are first .. first + 5, each to be clamped into the axis) and the weights. */
int tauhil_coordinate_taps(int32_t coord_q16, int size, uint16_t weights[TAUHIL_TAPS]);

/* The taps of every output index along one axis. */
void tauhil_axis_taps(int size, float scale, float shift, tauhil_taps *taps);

/* Output row r of the warped frame, Q8.8, at columns first, first + step, ... (count of
 * them); the prev rows it reads (warp->rows.first[r] .. + 5) must be in `prev`. */
void tauhil_warp_row(const tauhil_warp *warp, const tauhil_rows_view *prev, int width, int height, int r, int first,
                     int count, int step, uint16_t *out);

/* The frame warped at one source point (Q16.16 row and column, each inside its axis:
 * tauhil_inside_q16), Q8.8 (hil.kernel_imu.warp_points_q8, whose clamps do nothing
 * there); the rows it reads must be in `frame`. */
uint16_t tauhil_warp_point(const tauhil_rows_view *frame, int width, int height, int32_t row_q16, int32_t col_q16);

/* Row r of a frame smoothed by the warp's kernel at whole pixels (warp_q8 at the
 * identity: weights 34, 887, 2254, 887, 34 at offsets -2 .. +2 along each axis), Q8.8,
 * at columns first, first + step, ... (all in [2, width - 3]); rows[k] is row r - 2 + k. */
void tauhil_smooth_row(const uint8_t *const rows[5], int first, int count, int step, uint16_t *out);

#endif /* TAUHIL_WARP_H */
