/*
 * One pass of the integer kernel over a band of lattice rows (hil.kernel.Kernel's
 * passes): for each lattice row, the rows it reads (from whole frames, or from a band in
 * faster memory), the warp of a refine pass, then tauhil_row_sums (rows.c); the IMU's
 * passes go to imu_rows.c.
 *
 * Which rows a pass reads (tauhil_pass_spans), for lattice rows r:
 *   first pass, thesis:   curr r-1..r+1 (gradients), prev r (dI)
 *   first pass, centred:  prev and curr r-1..r+1 (gradients of prev + curr)
 *   IMU single pass:      the same
 *   refine, thesis:       curr r-2..r+2 (gradients, and curr smoothed by the warp's
 *                         kernel); prev rows first(r) .. first(r)+5 of the warp
 *   refine, centred:      the same, for warped rows r-1..r+1
 *   homography pass:      curr r-2..r+2, and any row of prev
 * A refine pass leaves out a sample outside [2, size-3] on either axis (its smoothing is
 * not whole) or whose 3x3 neighbourhood left the warped frame, and its dI is smoothed
 * curr minus warped prev, both Q8.8.
 */
#include "band.h"
#include "warp.h"

#define ALIGN4(n) (((n) + 3u) & ~(size_t)3u)
#define RING TAUHIL_RING

/* The layout of the per-core scratch; returns its size.  scratch may be NULL.  Only a
 * configuration that may use the IMU has the rows of inside flags. */
static size_t layout(const tauhil_kernel_config *config, void *scratch, tauhil_pass_scratch *out)
{
    const size_t cols = (size_t)tauhil_lattice(config->width_px, config->stride).count;
    const size_t width = config->width_px;
    const size_t gradient_bytes = ALIGN4(cols * sizeof(int16_t)), mask_bytes = ALIGN4(cols);
    const size_t warped_bytes = ALIGN4(width * sizeof(uint16_t)), grey_bytes = ALIGN4(width);
    const size_t inside_bytes = (config->derotate || config->tilted_plane) ? ALIGN4(width) : 0;
    const size_t ring_bytes = warped_bytes + grey_bytes + inside_bytes;
    const size_t total = 2 * gradient_bytes + mask_bytes + RING * ring_bytes + warped_bytes;
    if (scratch && out) {
        unsigned char *base = (unsigned char *)scratch;
        int k;
        out->gx = (int16_t *)(void *)base;
        out->gy = (int16_t *)(void *)(base + gradient_bytes);
        out->col_ok = base + 2 * gradient_bytes;
        base += 2 * gradient_bytes + mask_bytes;
        for (k = 0; k < RING; k++) {
            unsigned char *slot = base + (size_t)k * ring_bytes;
            out->warped[k] = (uint16_t *)(void *)slot;
            out->grey[k] = slot + warped_bytes;
            out->inside[k] = inside_bytes ? slot + warped_bytes + grey_bytes : 0;
        }
        out->smooth = (uint16_t *)(void *)(base + RING * ring_bytes);
    }
    return total;
}

size_t tauhil_pass_scratch_bytes(const tauhil_kernel_config *config)
{
    return config ? layout(config, NULL, NULL) : 0;
}

void tauhil_pass_spans(const tauhil_pass *pass, int i0, int i1, tauhil_span *prev_rows, tauhil_span *curr_rows)
{
    const tauhil_axis rows = pass->kernel->rows;
    const int r_first = rows.first + i0 * rows.step, r_last = rows.first + (i1 - 1) * rows.step;
    const int centered = pass->kernel->config.scheme == TAUHIL_SCHEME_CENTERED;
    const int height = pass->kernel->config.height_px, refining = pass->warp || (pass->imu && pass->homography);
    /* A refine pass smooths curr over rows r-2..r+2, for the rows in [2, size-3] only. */
    curr_rows->first = refining ? (r_first - 2 < 0 ? 0 : r_first - 2) : r_first - 1;
    curr_rows->last = refining ? (r_last + 2 > height - 1 ? height - 1 : r_last + 2) : r_last + 1;
    if (refining && !pass->warp) { /* a homography moves a row anywhere */
        prev_rows->first = 0;
        prev_rows->last = height - 1;
    } else if (!pass->warp) {
        prev_rows->first = centered ? r_first - 1 : r_first;
        prev_rows->last = centered ? r_last + 1 : r_last;
    } else {
        /* The source rows of every warped row the band needs (the taps move monotonically
         * for ordinary motion, but an absurd shift wraps the Q16.16 coordinate: take them all). */
        const int16_t *first = pass->warp->rows.first;
        const int from = centered ? r_first - 1 : r_first, to = centered ? r_last + 1 : r_last;
        int r, low = first[from], high = first[from];
        for (r = from; r <= to; r++) {
            low = first[r] < low ? first[r] : low;
            high = first[r] > high ? first[r] : high;
        }
        prev_rows->first = low < 0 ? 0 : low;
        prev_rows->last = high + TAUHIL_TAPS - 1 > height - 1 ? height - 1 : high + TAUHIL_TAPS - 1;
    }
}

/* -- a band of rows ---------------------------------------------------------------- */

const uint8_t *tauhil_view_row(const tauhil_rows_view *view, int width, int r)
{
    return view->data + (size_t)(r - view->first_row) * (size_t)width;
}

int tauhil_own_index(int index, int size)
{
    return index >= TAUHIL_WARP_TAP_REACH && index <= size - 1 - TAUHIL_WARP_TAP_REACH;
}

int64_t tauhil_wrapping_add(int64_t a, uint64_t b)
{
    const uint64_t sum = (uint64_t)a + b;
    return sum <= (uint64_t)INT64_MAX ? (int64_t)sum : -(int64_t)(~sum) - 1;
}

void tauhil_band_smooth(tauhil_band *b, int r)
{
    const tauhil_kernel *k = b->pass->kernel;
    const int width = k->config.width_px, last = k->cols.first + (k->cols.count - 1) * k->cols.step;
    const uint8_t *rows[5];
    int i, first = k->cols.first, count = k->cols.count;
    for (i = 0; i < 5; i++)
        rows[i] = tauhil_view_row(b->curr, width, r - 2 + i);
    /* Only the lattice's first and last columns can lie outside [2, size-3]: they count 0. */
    if (!tauhil_own_index(first, width)) {
        b->s.smooth[first] = 0;
        first += k->cols.step;
        count--;
    }
    if (count > 0 && !tauhil_own_index(last, width)) {
        b->s.smooth[last] = 0;
        count--;
    }
    if (count > 0)
        tauhil_smooth_row(rows, first, count, k->cols.step, b->s.smooth);
}

static int holds(const tauhil_rows_view *view, const tauhil_span *span)
{
    return view && view->data && span->first >= view->first_row
           && span->last < view->first_row + view->n_rows;
}

/* Warped row r (and its grey levels, for the centred scheme), computed once per band. */
static int warped_slot(tauhil_band *b, int r)
{
    const tauhil_kernel *k = b->pass->kernel;
    const tauhil_warp *warp = b->pass->warp;
    const int slot = r % RING, width = k->config.width_px, height = k->config.height_px;
    const int centered = k->config.scheme == TAUHIL_SCHEME_CENTERED;
    if (b->ring_row[slot] != r) {
        uint16_t *out = b->s.warped[slot];
        if (centered) { /* the columns the 3x3 gradients touch: c-1, c, c+1 of each sample */
            const int step = k->cols.step, count = k->cols.count;
            int offset, j;
            if (step < 3) { /* they cover the row: one run */
                const int first = k->cols.first - 1, n = (count - 1) * step + 3;
                tauhil_warp_row(warp, b->prev, width, height, r, first, n, 1, out);
                for (j = first; j < first + n; j++)
                    b->s.grey[slot][j] = (uint8_t)((out[j] + 128) >> 8);
            } else {
                for (offset = -1; offset <= 1; offset++) {
                    tauhil_warp_row(warp, b->prev, width, height, r, k->cols.first + offset, count, step, out);
                    for (j = 0; j < count; j++) {
                        const int c = k->cols.first + j * step + offset;
                        b->s.grey[slot][c] = (uint8_t)((out[c] + 128) >> 8);
                    }
                }
            }
        } else {
            tauhil_warp_row(warp, b->prev, width, height, r, k->cols.first, k->cols.count, k->cols.step, out);
        }
        b->ring_row[slot] = r;
    }
    return slot;
}

static void column_mask(const tauhil_kernel *k, const tauhil_warp *warp, uint8_t *col_ok)
{
    int j, c = k->cols.first;
    for (j = 0; j < k->cols.count; j++, c += k->cols.step)
        col_ok[j] = (uint8_t)(warp->cols.inside[c - 1] & warp->cols.inside[c] & warp->cols.inside[c + 1]
                              & tauhil_own_index(c, k->config.width_px));
}

static void band_row(tauhil_band *b, int r, int64_t sums[TAUHIL_N_SUMS])
{
    const tauhil_kernel *k = b->pass->kernel;
    const int width = k->config.width_px, centered = k->config.scheme == TAUHIL_SCHEME_CENTERED;
    tauhil_row_inputs in;
    const uint8_t *curr[3];
    int i;
    for (i = 0; i < 3; i++) {
        curr[i] = tauhil_view_row(b->curr, width, r - 1 + i);
        in.b[i] = 0;
    }
    in.row = r;
    in.curr = curr[1];
    in.prev = 0;
    in.prev_q8 = in.curr_q8 = 0;
    in.col_ok = 0;
    if (!b->pass->warp) { /* gradients of curr, or of prev + curr; dI in grey levels */
        for (i = 0; i < 3; i++) {
            in.a[i] = centered ? tauhil_view_row(b->prev, width, r - 1 + i) : curr[i];
            in.b[i] = centered ? curr[i] : 0;
        }
        in.prev = tauhil_view_row(b->prev, width, r);
    } else { /* gradients of curr, or of the warped prev (grey) + curr; dI in Q8 */
        for (i = 0; i < 3; i++) {
            in.a[i] = centered ? b->s.grey[warped_slot(b, r - 1 + i)] : curr[i];
            in.b[i] = centered ? curr[i] : 0;
        }
        in.prev_q8 = b->s.warped[warped_slot(b, r)];
        tauhil_band_smooth(b, r);
        in.curr_q8 = b->s.smooth;
        in.col_ok = b->s.col_ok;
    }
    tauhil_row_sums(k, &in, b->s.gx, b->s.gy, sums);
}

tauhil_status tauhil_pass_sums_rows(const tauhil_pass *pass, const tauhil_rows_view *prev, const tauhil_rows_view *curr,
                                    int i0, int i1, void *scratch, size_t scratch_bytes,
                                    int64_t sums[TAUHIL_N_SUMS])
{
    tauhil_band b;
    tauhil_span prev_span, curr_span;
    int i, k;
    if (!pass || !pass->kernel || !sums || !scratch || ((uintptr_t)scratch & 3u))
        return TAUHIL_BAD_ARGUMENT;
    if (scratch_bytes < layout(&pass->kernel->config, NULL, NULL))
        return TAUHIL_SCRATCH_TOO_SMALL;
    for (k = 0; k < TAUHIL_N_SUMS; k++)
        sums[k] = 0;
    if (i0 < 0 || i1 > pass->kernel->rows.count || i0 > i1)
        return TAUHIL_BAD_ARGUMENT;
    if (i0 == i1)
        return TAUHIL_OK;
    tauhil_pass_spans(pass, i0, i1, &prev_span, &curr_span);
    if (!holds(prev, &prev_span) || !holds(curr, &curr_span))
        return TAUHIL_BAD_ARGUMENT;
    b.pass = pass;
    b.prev = prev;
    b.curr = curr;
    layout(&pass->kernel->config, scratch, &b.s);
    for (k = 0; k < RING; k++)
        b.ring_row[k] = -1;
    if (pass->warp)
        column_mask(pass->kernel, pass->warp, b.s.col_ok);
    for (i = i0; i < i1; i++) {
        const int r = pass->kernel->rows.first + i * pass->kernel->rows.step;
        if (pass->imu) {
            tauhil_imu_row_sums(&b, r, sums);
            continue;
        }
        if (pass->warp && !(pass->warp->rows.inside[r - 1] & pass->warp->rows.inside[r]
                            & pass->warp->rows.inside[r + 1] & tauhil_own_index(r, pass->kernel->config.height_px)))
            continue; /* the sample's smoothing is not whole, or its rows left the warped frame */
        band_row(&b, r, sums);
    }
    return TAUHIL_OK;
}
