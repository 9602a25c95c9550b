/*
 * The refinement warp in fixed point (see warp.h and hil/kernel_warp.py's docstring):
 * Q16.16 source coordinates, Q0.12 quintic B-spline weights, a Q8.8 warped frame.  Every
 * weight is non-negative, so a sum of six taps along a row is <= 255 · 4,096 and the
 * sum of six of those down a column <= 4,278,190,080: uint32.
 */
#include "warp.h"

#include "bspline_table.h"
#include "interval.h"

#define Q16 TAUHIL_Q16
#define Q12 TAUHIL_Q12
#define REACH TAUHIL_WARP_TAP_REACH
#define SMOOTH_OUTER 34 /* the quintic's weights at u = 0: 34, 887, 2254, 887, 34, 0 */
#define SMOOTH_NEXT 887
#define SMOOTH_CENTRE 2254

int32_t tauhil_source_q16(int i, int size, float scale, float shift)
{
    const float centre = (float)(size - 1) * 0.5f;
    return tauhil_q16_of((((float)i - centre) - shift) / scale + centre);
}

void tauhil_bspline_weights_q12(uint32_t u, uint16_t weights[TAUHIL_TAPS])
{
    /* w0, w1 from E, N of 4096 - u and w5, w4 from E, N of u (bspline_table.h: their int64
     * formulas cost about 240 RV32 instructions a coordinate); w3, w2 from the centroid
     * and the sum. */
    const int32_t w0 = tauhil_end_weight_q12[Q12 - u], w1 = tauhil_next_weight_q12[Q12 - u];
    const int32_t w5 = tauhil_end_weight_q12[u], w4 = tauhil_next_weight_q12[u];
    const int32_t w3 = (int32_t)u + 2 * w0 + w1 - 2 * w4 - 3 * w5;
    weights[0] = (uint16_t)w0;
    weights[1] = (uint16_t)w1;
    weights[2] = (uint16_t)(Q12 - w0 - w1 - w3 - w4 - w5);
    weights[3] = (uint16_t)w3;
    weights[4] = (uint16_t)w4;
    weights[5] = (uint16_t)w5;
}

int tauhil_coordinate_taps(int32_t coord_q16, int size, uint16_t weights[TAUHIL_TAPS])
{
    /* Frames under 7 px have no coordinate whose samples count; the clamp still gives
     * taps, as NumPy's does, so that the warp runs. */
    const int32_t low = REACH * Q16, high = (int32_t)(size - 1 - REACH > REACH ? size - 1 - REACH : REACH) * Q16;
    const int32_t clamped = coord_q16 < low ? low : (coord_q16 > high ? high : coord_q16);
    int32_t lower = clamped / Q16, u;
    if (lower > size - 2 - REACH)
        lower = size - 2 - REACH;
    u = (clamped - lower * Q16) / 16; /* non-negative: the top 12 fractional bits */
    tauhil_bspline_weights_q12((uint32_t)(u > Q12 ? Q12 : u), weights);
    return lower - REACH;
}

static void axis_taps(int size, float scale, float shift, int part, int parts, tauhil_taps *taps)
{
    int i, k;
    for (i = part; i < size && i < TAUHIL_MAX_SIDE_PX; i += parts) {
        const int32_t coord = tauhil_source_q16(i, size, scale, shift);
        uint16_t weights[TAUHIL_TAPS];
        taps->first[i] = (int16_t)tauhil_coordinate_taps(coord, size, weights);
        taps->inside[i] = (uint8_t)tauhil_inside_q16(coord, size);
        for (k = 0; k < TAUHIL_TAPS; k++)
            taps->weight[k][i] = weights[k];
    }
}

void tauhil_axis_taps(int size, float scale, float shift, tauhil_taps *taps)
{
    axis_taps(size, scale, shift, 0, 1, taps);
}

void tauhil_warp_taps(const tauhil_pass *pass, int part, int parts)
{
    const tauhil_kernel_config *config = &pass->kernel->config;
    if (!pass->motion || !pass->warp || parts < 1 || part < 0 || part >= parts)
        return;
    axis_taps(config->width_px, pass->motion->scale, pass->motion->shift_x_px, part, parts, &pass->warp->cols);
    axis_taps(config->height_px, pass->motion->scale, pass->motion->shift_y_px, part, parts, &pass->warp->rows);
}

static int clamp_index(int index, int size)
{
    /* A tap beyond the frame reads its edge, as NumPy's clipped indices do; only an
     * axis under 7 px, or a clamped coordinate, puts a tap there. */
    return index < 0 ? 0 : (index >= size ? size - 1 : index);
}

/* Σ_k weight[k] · row[col_k] over six taps from `left` (Q12, <= 1,044,480). */
static uint32_t along_row(const uint8_t *row, int left, int width, const uint16_t weight[TAUHIL_TAPS])
{
    uint32_t sum = 0;
    int k;
    if (left >= 0 && left + TAUHIL_TAPS <= width) {
        const uint8_t *p = row + left;
        return (uint32_t)p[0] * weight[0] + (uint32_t)p[1] * weight[1] + (uint32_t)p[2] * weight[2]
               + (uint32_t)p[3] * weight[3] + (uint32_t)p[4] * weight[4] + (uint32_t)p[5] * weight[5];
    }
    for (k = 0; k < TAUHIL_TAPS; k++)
        sum += (uint32_t)row[clamp_index(left + k, width)] * weight[k];
    return sum;
}

void tauhil_warp_row(const tauhil_warp *warp, const tauhil_rows_view *prev, int width, int height, int r, int first,
                     int count, int step, uint16_t *out)
{
    const uint8_t *rows[TAUHIL_TAPS];
    uint32_t row_weight[TAUHIL_TAPS];
    int j, k, c = first;
    for (k = 0; k < TAUHIL_TAPS; k++) {
        const int source = clamp_index(warp->rows.first[r] + k, height);
        rows[k] = prev->data + (size_t)(source - prev->first_row) * (size_t)width;
        row_weight[k] = warp->rows.weight[k][r];
    }
    for (j = 0; j < count; j++, c += step) {
        uint16_t col_weight[TAUHIL_TAPS];
        uint32_t acc = 0;
        for (k = 0; k < TAUHIL_TAPS; k++)
            col_weight[k] = warp->cols.weight[k][c];
        for (k = 0; k < TAUHIL_TAPS; k++)
            acc += along_row(rows[k], warp->cols.first[c], width, col_weight) * row_weight[k];
        out[c] = (uint16_t)((acc + (1u << 15)) >> 16);
    }
}

/* tauhil_coordinate_taps of a coordinate in [2, size - 3] (tauhil_inside_q16), where
 * the clamp does nothing: the floor, at most size - 4 (the last coordinate then takes
 * the whole fraction), and the fraction's top 12 bits. */
static int inside_taps(int32_t coord_q16, int size, uint16_t weights[TAUHIL_TAPS])
{
    int32_t lower = coord_q16 >> 16, u;
    if (lower > size - 2 - REACH)
        lower = size - 2 - REACH;
    u = (coord_q16 - lower * Q16) >> 4;
    tauhil_bspline_weights_q12((uint32_t)(u > Q12 ? Q12 : u), weights);
    return lower - REACH;
}

uint16_t tauhil_warp_point(const tauhil_rows_view *frame, int width, int height, int32_t row_q16, int32_t col_q16)
{
    uint16_t row_weight[TAUHIL_TAPS], col_weight[TAUHIL_TAPS];
    const int top = inside_taps(row_q16, height, row_weight);
    const uint8_t *p = frame->data + (size_t)(top - frame->first_row) * (size_t)width
                       + inside_taps(col_q16, width, col_weight);
    uint32_t acc = 0;
    int k;
    for (k = 0; k < TAUHIL_TAPS; k++, p += width)
        acc += ((uint32_t)p[0] * col_weight[0] + (uint32_t)p[1] * col_weight[1] + (uint32_t)p[2] * col_weight[2]
                + (uint32_t)p[3] * col_weight[3] + (uint32_t)p[4] * col_weight[4] + (uint32_t)p[5] * col_weight[5])
               * row_weight[k];
    return (uint16_t)((acc + (1u << 15)) >> 16);
}

static uint32_t smooth_along(const uint8_t *row, int c)
{
    return SMOOTH_OUTER * ((uint32_t)row[c - 2] + row[c + 2]) + SMOOTH_NEXT * ((uint32_t)row[c - 1] + row[c + 1])
           + SMOOTH_CENTRE * (uint32_t)row[c];
}

void tauhil_smooth_row(const uint8_t *const rows[5], int first, int count, int step, uint16_t *out)
{
    int j, c = first;
    for (j = 0; j < count; j++, c += step) {
        const uint32_t acc = SMOOTH_OUTER * (smooth_along(rows[0], c) + smooth_along(rows[4], c))
                             + SMOOTH_NEXT * (smooth_along(rows[1], c) + smooth_along(rows[3], c))
                             + SMOOTH_CENTRE * smooth_along(rows[2], c);
        out[c] = (uint16_t)((acc + (1u << 15)) >> 16);
    }
}
