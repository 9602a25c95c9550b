/*
 * One lattice row of an IMU pass (hil.kernel_imu's weighted_terms, derotated_d_q8,
 * source_q16, warp_points_q8 and homography_pass; see imu.h).  Sums are int64, kept in
 * uint64 so that they wrap as NumPy's do rather than overflow.
 *
 * A homography pass needs, for each sample, whether the sources of its 3x3
 * neighbourhood lie inside prev, and prev warped at the sample (the thesis scheme) or
 * at the neighbourhood (the centred one, whose gradients come from it): the ring keeps
 * those of rows r-1, r and r+1, each computed once per band.
 */
#include "band.h"
#include "imu.h"
#include "warp.h"

#define RING TAUHIL_RING

typedef struct {
    uint64_t s[TAUHIL_N_SUMS];
} wide_sums;

/* Add one sample's a'' = (u, v, w) and dI to the sums (SUM_NAMES order), wrapping. */
static void add_sample(wide_sums *acc, uint64_t u, uint64_t v, uint64_t w, uint64_t d)
{
    acc->s[0] += u * u;
    acc->s[1] += u * v;
    acc->s[2] += u * w;
    acc->s[3] += v * v;
    acc->s[4] += v * w;
    acc->s[5] += w * w;
    acc->s[6] += u * d;
    acc->s[7] += v * d;
    acc->s[8] += w * d;
}

static void fold(const wide_sums *acc, int64_t sums[TAUHIL_N_SUMS])
{
    int k;
    for (k = 0; k < TAUHIL_N_SUMS; k++)
        sums[k] = tauhil_wrapping_add(sums[k], acc->s[k]);
}

/* (gx, gy) weighed by the tilt w at (x2, y2), and G2w: the terms of a''. */
static void weighted(int64_t p_q30, int64_t q_q30, int32_t x2, int32_t y2, int32_t gx, int32_t gy, uint64_t terms[3])
{
    const int64_t w = tauhil_weight_q14(p_q30, q_q30, x2, y2);
    const int64_t gxw = tauhil_floor_shift((int64_t)((uint64_t)gx * (uint64_t)w + (1u << 13)), 14);
    const int64_t gyw = tauhil_floor_shift((int64_t)((uint64_t)gy * (uint64_t)w + (1u << 13)), 14);
    terms[0] = (uint64_t)gxw;
    terms[1] = (uint64_t)gyw;
    terms[2] = (uint64_t)x2 * (uint64_t)gxw + (uint64_t)y2 * (uint64_t)gyw;
}

/* (du, dv): the rotational shift over dt at (x2, y2), Q16.16 px (rotational_shift_q16). */
static void rotational_shift(const tauhil_imu *imu, uint64_t x2, uint64_t y2, int64_t *du, int64_t *dv)
{
    const uint64_t across = (uint64_t)imu->dy_q32 * x2 * x2 - (uint64_t)imu->dx_q32 * x2 * y2;
    const uint64_t along = (uint64_t)imu->dx_q32 * y2 * y2 - (uint64_t)imu->dy_q32 * x2 * y2;
    *du = tauhil_as_int64(0 - (uint64_t)imu->b_q16 - (uint64_t)tauhil_floor_shift(tauhil_as_int64(across), 16)
                          + (uint64_t)imu->c_q16 * y2);
    *dv = tauhil_as_int64((uint64_t)imu->a_q16 + (uint64_t)tauhil_floor_shift(tauhil_as_int64(along), 16)
                          - (uint64_t)imu->c_q16 * x2);
}

/* The single pass: de-rotated dI (Q8) and the weights of the normal at t_ref. */
static void single_row(tauhil_band *b, int r, wide_sums *acc)
{
    const tauhil_kernel *k = b->pass->kernel;
    const tauhil_imu *imu = b->pass->imu;
    const int width = k->config.width_px, centered = k->config.scheme == TAUHIL_SCHEME_CENTERED;
    const int shift = centered ? 12 : 11; /* gx is 8 Ex (twice that, centred); dI goes from Q16.16 px to Q8 */
    const int64_t y2 = 2 * r - (k->config.height_px - 1);
    const uint8_t *curr[3], *prev[3];
    int i, j, c;
    for (i = 0; i < 3; i++) {
        curr[i] = tauhil_view_row(b->curr, width, r - 1 + i);
        prev[i] = centered ? tauhil_view_row(b->prev, width, r - 1 + i) : curr[i];
    }
    if (!centered)
        prev[1] = tauhil_view_row(b->prev, width, r);
    tauhil_row_gradients(centered ? prev : curr, centered ? curr : 0, &k->cols, b->s.gx, b->s.gy);
    for (j = 0, c = k->cols.first; j < k->cols.count; j++, c += k->cols.step) {
        const int64_t x2 = 2 * c - (width - 1), gx = b->s.gx[j], gy = b->s.gy[j];
        const int32_t grey = (int32_t)curr[1][c] - (int32_t)prev[1][c];
        int64_t du, dv;
        uint64_t terms[3], moved;
        rotational_shift(imu, (uint64_t)x2, (uint64_t)y2, &du, &dv);
        moved = (uint64_t)gx * (uint64_t)du + (uint64_t)gy * (uint64_t)dv + ((uint64_t)1 << (shift - 1));
        weighted(imu->p_ref_q30, imu->q_ref_q30, (int32_t)x2, (int32_t)y2, (int32_t)gx, (int32_t)gy, terms);
        add_sample(acc, terms[0], terms[1], terms[2],
                   (uint64_t)(int64_t)grey * 256u + (uint64_t)tauhil_floor_shift(tauhil_as_int64(moved), shift));
    }
}

/* -- homography passes ------------------------------------------------------------- */

/* y ≈ 2^63 / m, at or below it, with m the top 32 bits of den in [2^32, 2^63); returns
 * k = 71 - s, s den's leading zeros (hil.kernel_imu.reciprocal_q).  The seed y0 is within
 * 2^-15 of 2^63 / m, so |e| <= 2^48 and (y0 >> 8) (e >> 17) <= 2^24 · 2^31 fits int64.
 * __builtin_clz is GCC's (one p.fl1 on the GAP8's cores, a libgcc call on RV32IMC). */
static int reciprocal_q(uint64_t den, uint32_t *y)
{
    const int s = __builtin_clz((uint32_t)(den >> 32));
    const uint32_t m = (uint32_t)((den << s) >> 32);
    const uint64_t y0 = (uint64_t)(0xFFFFFFFFu / (m >> 16)) << 15;
    const int64_t e = tauhil_as_int64(((uint64_t)1 << 63) - (uint64_t)m * y0);
    const int64_t y1 = (int64_t)y0 + tauhil_floor_shift((int64_t)(y0 >> 8) * tauhil_floor_shift(e, 17), 38);
    *y = y1 > (int64_t)UINT32_MAX ? UINT32_MAX : (uint32_t)y1;
    return 71 - s;
}

/* num = c0 X2 + c1 Y2 + c2 over den, Q16.16 px, from den's reciprocal: |num| y / 2^k
 * rounded half away from zero, clipped to 2^30 (hil.kernel_imu.offset_q16). */
static int32_t offset_q16(int64_t num, uint32_t y, int k)
{
    const uint64_t size = num < 0 ? 0u - (uint64_t)num : (uint64_t)num;
    const uint64_t top = (size >> 32) * y + (((size & 0xFFFFFFFFu) * y) >> 32);
    uint64_t t = (top + ((uint64_t)1 << (k - 33))) >> (k - 32);
    if (t > (uint64_t)1 << 30)
        t = (uint64_t)1 << 30;
    return num < 0 ? -(int32_t)t : (int32_t)t;
}

/* A ring row's share of the homography's three sums: c1 Y2 + c2 of den, col and row. */
typedef struct {
    int64_t den, col, row;
} row_terms;

static row_terms row_terms_of(const tauhil_homography *h, int row, int height)
{
    const int64_t y2 = 2 * row - (height - 1);
    row_terms t;
    t.den = h->den[1] * y2 + h->den[2];
    t.col = h->col[1] * y2 + h->col[2];
    t.row = h->row[1] * y2 + h->row[2];
    return t;
}

/* Pixel col of a ring row: its source in prev, Q16.16; returns whether it is inside
 * (hil.kernel_imu.source_q16: in integers from the pass's homography). */
static int source_of(const tauhil_band *b, const row_terms *t, int col, int32_t *row_q16, int32_t *col_q16)
{
    const tauhil_homography *h = b->pass->homography;
    const tauhil_kernel_config *config = &b->pass->kernel->config;
    const int64_t x2 = 2 * col - (config->width_px - 1);
    const int64_t den = h->den[0] * x2 + t->den;
    uint32_t y;
    int k;
    if (den < TAUHIL_DEN_MIN_Q40)
        return 0; /* behind the camera, or beyond any frame */
    k = reciprocal_q((uint64_t)den, &y);
    *col_q16 = (int32_t)(config->width_px - 1) * (1 << 15) + offset_q16(h->col[0] * x2 + t->col, y, k);
    *row_q16 = (int32_t)(config->height_px - 1) * (1 << 15) + offset_q16(h->row[0] * x2 + t->row, y, k);
    return tauhil_inside_q16(*row_q16, config->height_px) && tauhil_inside_q16(*col_q16, config->width_px);
}

static int lattice_row(const tauhil_axis *rows, int r)
{
    return r >= rows->first && r <= rows->first + (rows->count - 1) * rows->step && (r - rows->first) % rows->step == 0;
}

/* One pixel of a ring row: inside, and the warp where a sample will read it. */
static void ring_pixel(tauhil_band *b, int slot, const row_terms *t, int col, int warp_here)
{
    const tauhil_kernel_config *config = &b->pass->kernel->config;
    int32_t row_q16, col_q16;
    const int inside = source_of(b, t, col, &row_q16, &col_q16);
    uint16_t warped = 0;
    b->s.inside[slot][col] = (uint8_t)inside;
    if (inside && warp_here)
        warped = tauhil_warp_point(b->prev, config->width_px, config->height_px, row_q16, col_q16);
    b->s.warped[slot][col] = warped;
    b->s.grey[slot][col] = (uint8_t)((warped + 128) >> 8);
}

/* Ring row `row`: its pixels at the columns the samples' neighbourhoods touch. */
static int ring_slot(tauhil_band *b, int row)
{
    const tauhil_kernel *k = b->pass->kernel;
    const int slot = row % RING, centered = k->config.scheme == TAUHIL_SCHEME_CENTERED;
    const int samples_here = lattice_row(&k->rows, row);
    row_terms t;
    int j, offset;
    if (b->ring_row[slot] == row)
        return slot;
    t = row_terms_of(b->pass->homography, row, k->config.height_px);
    if (k->cols.step < 3) { /* the neighbourhoods cover the row: one run */
        const int first = k->cols.first - 1, last = k->cols.first + (k->cols.count - 1) * k->cols.step + 1;
        int c;
        for (c = first; c <= last; c++)
            ring_pixel(b, slot, &t, c, centered || (samples_here && (c - k->cols.first) % k->cols.step == 0
                                                      && c > first && c < last));
    } else {
        for (j = 0; j < k->cols.count; j++)
            for (offset = -1; offset <= 1; offset++)
                ring_pixel(b, slot, &t, k->cols.first + j * k->cols.step + offset,
                           centered || (samples_here && offset == 0));
    }
    b->ring_row[slot] = row;
    return slot;
}

static void homography_row(tauhil_band *b, int r, wide_sums *acc)
{
    const tauhil_kernel *k = b->pass->kernel;
    const tauhil_imu *imu = b->pass->imu;
    const int width = k->config.width_px, centered = k->config.scheme == TAUHIL_SCHEME_CENTERED;
    const int32_t y2 = 2 * r - (k->config.height_px - 1);
    const uint8_t *curr[3], *grey[3];
    int slots[3], i, j, c;
    if (!tauhil_own_index(r, k->config.height_px))
        return; /* the sample's smoothing is not whole */
    for (i = 0; i < 3; i++) {
        slots[i] = ring_slot(b, r - 1 + i);
        curr[i] = tauhil_view_row(b->curr, width, r - 1 + i);
        grey[i] = b->s.grey[slots[i]];
    }
    tauhil_row_gradients(centered ? grey : curr, centered ? curr : 0, &k->cols, b->s.gx, b->s.gy);
    tauhil_band_smooth(b, r);
    for (j = 0, c = k->cols.first; j < k->cols.count; j++, c += k->cols.step) {
        int ok = tauhil_own_index(c, width);
        uint64_t terms[3];
        for (i = 0; i < 3 && ok; i++)
            ok = b->s.inside[slots[i]][c - 1] & b->s.inside[slots[i]][c] & b->s.inside[slots[i]][c + 1];
        if (!ok)
            continue;
        weighted(imu->p_q30, imu->q_q30, 2 * c - (width - 1), y2, b->s.gx[j], b->s.gy[j], terms);
        add_sample(acc, terms[0], terms[1], terms[2],
                   (uint64_t)((int64_t)b->s.smooth[c] - (int64_t)b->s.warped[slots[1]][c]));
    }
}

void tauhil_imu_row_sums(tauhil_band *b, int r, int64_t sums[TAUHIL_N_SUMS])
{
    wide_sums acc;
    int k;
    for (k = 0; k < TAUHIL_N_SUMS; k++)
        acc.s[k] = 0;
    if (b->pass->homography)
        homography_row(b, r, &acc);
    else
        single_row(b, r, &acc);
    fold(&acc, sums);
}
