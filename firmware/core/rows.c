/*
 * One lattice row of a pass (tauhil_row_sums): the Sobel gradients at the lattice
 * columns into two int16 rows, then one loop that forms dI and G2 and accumulates the
 * nine sums (hil.kernel.Kernel.sobel and sums).  At stride 1 the Sobel is separable and
 * rolling: the vertical [1 2 1] sum and the vertical difference of each column are
 * formed once and reused by the three samples that need them.  The per-row int32
 * partial sums are those kernel.h's bounds allow.
 */
#include "kernel.h"

/* -- gradients ------------------------------------------------------------------- */

/* Row pointers of one source row triple (up, mid, down) offset to the column left of
 * the first lattice column; b is the second source of the centred scheme. */
typedef struct {
    const uint8_t *a[3], *b[3];
} source_rows;

/* The vertical [1 2 1] sum and the vertical difference (down - up) of column c of the
 * source: a, or a + b with pair. */
static inline void column_sums(const source_rows *rows, int pair, int c, int *sum, int *difference)
{
    const int up = pair ? rows->a[0][c] + rows->b[0][c] : rows->a[0][c];
    const int mid = pair ? rows->a[1][c] + rows->b[1][c] : rows->a[1][c];
    const int down = pair ? rows->a[2][c] + rows->b[2][c] : rows->a[2][c];
    *sum = up + 2 * mid + down;
    *difference = down - up;
}

/* gx, gy of one source row triple at stride 1 (separable, rolling); the source is a, or
 * a + b with pair.  Both calls pass pair as a constant and the function is inlined into
 * each, so neither loop tests it per sample. */
static inline void sobel_rolling(const uint8_t *const a[3], const uint8_t *const *b, int pair, int first, int count,
                                 int16_t *gx, int16_t *gy)
{
    const int c = first - 1;
    const source_rows rows = {{a[0] + c, a[1] + c, a[2] + c},
                              {pair ? b[0] + c : 0, pair ? b[1] + c : 0, pair ? b[2] + c : 0}};
    int j, v_left, d_left, v_mid, d_mid;
    column_sums(&rows, pair, 0, &v_left, &d_left);
    column_sums(&rows, pair, 1, &v_mid, &d_mid);
    for (j = 0; j < count; j++) {
        int v_right, d_right;
        column_sums(&rows, pair, j + 2, &v_right, &d_right);
        gx[j] = (int16_t)(v_right - v_left);
        gy[j] = (int16_t)(d_left + 2 * d_mid + d_right);
        v_left = v_mid;
        v_mid = v_right;
        d_left = d_mid;
        d_mid = d_right;
    }
}

static int source(const uint8_t *a, const uint8_t *b, int c)
{
    return b ? a[c] + b[c] : a[c];
}

/* gx, gy at a strided lattice (any stride; b may be NULL). */
static void sobel_strided(const uint8_t *const a[3], const uint8_t *const b[3], const tauhil_axis *cols,
                          int16_t *gx, int16_t *gy)
{
    const uint8_t *bu = b ? b[0] : 0, *bm = b ? b[1] : 0, *bd = b ? b[2] : 0;
    int j, c = cols->first;
    for (j = 0; j < cols->count; j++, c += cols->step) {
        const int ul = source(a[0], bu, c - 1), uc = source(a[0], bu, c), ur = source(a[0], bu, c + 1);
        const int ml = source(a[1], bm, c - 1), mr = source(a[1], bm, c + 1);
        const int dl = source(a[2], bd, c - 1), dc = source(a[2], bd, c), dr = source(a[2], bd, c + 1);
        gx[j] = (int16_t)((ur - ul) + 2 * (mr - ml) + (dr - dl));
        gy[j] = (int16_t)((dl - ul) + 2 * (dc - uc) + (dr - ur));
    }
}

void tauhil_row_gradients(const uint8_t *const a[3], const uint8_t *const *b, const tauhil_axis *cols, int16_t *gx,
                          int16_t *gy)
{
    if (cols->step != 1)
        sobel_strided(a, b, cols, gx, gy);
    else if (b)
        sobel_rolling(a, b, 1, cols->first, cols->count, gx, gy);
    else
        sobel_rolling(a, 0, 0, cols->first, cols->count, gx, gy);
}

/* -- sums ------------------------------------------------------------------------ */

/* dI at column c: curr - prev in grey levels, or, with q8, curr_q8 - prev_q8 in Q8. */
static inline int32_t delta(const tauhil_row_inputs *in, int q8, int c)
{
    return q8 ? (int32_t)in->curr_q8[c] - (int32_t)in->prev_q8[c] : (int32_t)in->curr[c] - (int32_t)in->prev[c];
}

/* One row's nine sums, dI = curr - prev in grey levels or, with q8, curr_q8 - prev_q8 in
 * Q8.  In grey levels the row sums of gx dI and gy dI fit int32 (kernel.h's bounds), as
 * gx², gx gy and gy² do; in Q8 they reach 4.3e10 and take int64.  Both calls pass q8 as a
 * constant and the function is inlined into each, so each has a loop of its own widths
 * and no test per sample. */
static inline void accumulate(const int16_t *gx, const int16_t *gy, const tauhil_row_inputs *in, int q8,
                              const tauhil_axis *cols, int32_t x2, int32_t y2, int64_t sums[TAUHIL_N_SUMS])
{
    const int step = cols->step, count = cols->count;
    const int32_t x2_step = 2 * step;
    int32_t xx = 0, xy = 0, yy = 0, xt_grey = 0, yt_grey = 0;
    int64_t xg = 0, yg = 0, gg = 0, gt = 0, xt_q8 = 0, yt_q8 = 0;
    int j;
    for (j = 0; j < count; j++) {
        const int32_t u = gx[j], v = gy[j], t = delta(in, q8, cols->first + j * step);
        const int32_t w = x2 * u + y2 * v;
        x2 += x2_step;
        xx += u * u;
        xy += u * v;
        yy += v * v;
        if (q8) {
            xt_q8 += u * t; /* |u t| <= 2,040 · 65,280: an int32 product, an int64 sum */
            yt_q8 += v * t;
        } else {
            xt_grey += u * t;
            yt_grey += v * t;
        }
        xg += (int64_t)u * w;
        yg += (int64_t)v * w;
        gg += (int64_t)w * w;
        gt += (int64_t)w * t;
    }
    sums[0] += xx; sums[1] += xy; sums[2] += xg; sums[3] += yy; sums[4] += yg; sums[5] += gg;
    sums[6] += q8 ? xt_q8 : xt_grey;
    sums[7] += q8 ? yt_q8 : yt_grey;
    sums[8] += gt;
}

static void apply_mask(const uint8_t *col_ok, int count, int16_t *gx, int16_t *gy)
{
    int j;
    for (j = 0; j < count; j++)
        if (!col_ok[j])
            gx[j] = gy[j] = 0;
}

void tauhil_row_sums(const tauhil_kernel *kernel, const tauhil_row_inputs *in, int16_t *gx, int16_t *gy,
                     int64_t sums[TAUHIL_N_SUMS])
{
    const tauhil_axis *cols = &kernel->cols;
    const int32_t x2 = 2 * cols->first - (kernel->config.width_px - 1);
    const int32_t y2 = 2 * in->row - (kernel->config.height_px - 1);
    tauhil_row_gradients(in->a, in->b[0] ? in->b : 0, cols, gx, gy);
    if (in->col_ok)
        apply_mask(in->col_ok, cols->count, gx, gy);
    if (in->prev_q8)
        accumulate(gx, gy, in, 1, cols, x2, y2, sums);
    else
        accumulate(gx, gy, in, 0, cols, x2, y2, sums);
}

