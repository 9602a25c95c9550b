/*
 * The device kernel's integer pass in C: Sobel, frame difference and the nine sums.
 *
 * The emulator loads this with ctypes when pip could build it (hil/native_kernel.py);
 * without it, hil/kernel.py computes the same numbers in NumPy.  The two agree bit for
 * bit (tests/test_native_kernel.py).  The 3x3 float32 solve stays in hil/kernel.py.
 *
 * Definitions (hil/kernel.py's module docstring bounds every value for frames up to
 * 324x324):
 *   s(r, c)  the gradient source: a(r, c), or a(r, c) + b(r, c) for the centred scheme
 *   gx       (s[r-1][c+1] - s[r-1][c-1]) + 2 (s[r][c+1] - s[r][c-1]) + (s[r+1][c+1] - s[r+1][c-1])
 *   gy       (s[r+1][c-1] - s[r-1][c-1]) + 2 (s[r+1][c] - s[r-1][c]) + (s[r+1][c+1] - s[r-1][c+1])
 *   X2, Y2   2c - (W - 1), 2r - (H - 1): doubled coordinates from the image centre
 *   G2       X2 gx + Y2 gy
 *   dI       curr - prev (grey levels), or (curr << 8) - prev_q8 (Q8, the refine passes)
 *   out      S_xx S_xy S_xg S_yy S_yg S_gg S_xt S_yt S_gt over the sample lattice: rows
 *            row0 + i*stride (i < n_rows), columns col0 + j*stride (j < n_cols); a sample
 *            whose row_ok[i] or col_ok[j] is 0 contributes nothing (NULL: all count).
 *
 * Arithmetic: gradients in int16 as on the device.  Firmware accumulates the products
 * in int64; here each row's products are summed in double, which is exact: every value
 * is an integer, and a row's largest partial sum, 322 samples of G2^2 <= (646 * 4080)^2,
 * is 2.2e15 < 2^53.  Each row's sums then go into int64.  Exact integer sums do not
 * depend on their order, so the compiler may vectorise them.
 */
#include <stddef.h>
#include <stdint.h>

#define MAX_SIDE 324

int tauhil_kernel_abi(void) { return 1; }

/* Row r of the gradient source as int16: a[r] (+ b[r]). */
static void source_row(int16_t *restrict s, const uint8_t *restrict a, const uint8_t *restrict b, int width)
{
    if (b)
        for (int c = 0; c < width; c++) s[c] = (int16_t)(a[c] + b[c]);
    else
        for (int c = 0; c < width; c++) s[c] = a[c];
}

/* Returns 0, or -1 for a frame wider than MAX_SIDE (then out is untouched). */
int tauhil_kernel_sums(int width, int height, const uint8_t *a, const uint8_t *b,
                       const uint8_t *curr, const uint8_t *prev, const uint16_t *prev_q8,
                       int row0, int n_rows, int col0, int n_cols, int stride,
                       const uint8_t *row_ok, const uint8_t *col_ok, int64_t out[9])
{
    if (width > MAX_SIDE || height > MAX_SIDE || n_cols > MAX_SIDE)
        return -1;
    int16_t up_row[MAX_SIDE], mid_row[MAX_SIDE], down_row[MAX_SIDE], gx_row[MAX_SIDE], gy_row[MAX_SIDE];
    double gx[MAX_SIDE], gy[MAX_SIDE], d[MAX_SIDE], x2[MAX_SIDE];
    int64_t total[9] = {0};
    for (int j = 0; j < n_cols; j++)
        x2[j] = 2 * (col0 + j * stride) - (width - 1);
    for (int i = 0; i < n_rows; i++) {
        if (row_ok && !row_ok[i])
            continue;
        const int r = row0 + i * stride;
        const double y2 = 2 * r - (height - 1);
        const size_t up = (size_t)(r - 1) * width, mid = (size_t)r * width, down = (size_t)(r + 1) * width;
        source_row(up_row, a + up, b ? b + up : NULL, width);
        source_row(mid_row, a + mid, b ? b + mid : NULL, width);
        source_row(down_row, a + down, b ? b + down : NULL, width);
        for (int c = 1; c < width - 1; c++) {
            gx_row[c] = (int16_t)((up_row[c + 1] - up_row[c - 1]) + 2 * (mid_row[c + 1] - mid_row[c - 1])
                                  + (down_row[c + 1] - down_row[c - 1]));
            gy_row[c] = (int16_t)((down_row[c - 1] - up_row[c - 1]) + 2 * (down_row[c] - up_row[c])
                                  + (down_row[c + 1] - up_row[c + 1]));
        }
        const uint8_t *curr_row = curr + mid;
        for (int j = 0; j < n_cols; j++) {
            const int c = col0 + j * stride;
            const double keep = (!col_ok || col_ok[j]) ? 1.0 : 0.0;
            gx[j] = keep * gx_row[c];
            gy[j] = keep * gy_row[c];
            d[j] = prev_q8 ? (double)(((int32_t)curr_row[c] << 8) - (int32_t)prev_q8[mid + c])
                           : (double)((int32_t)curr_row[c] - (int32_t)prev[mid + c]);
        }
        double s0 = 0, s1 = 0, s2 = 0, s3 = 0, s4 = 0, s5 = 0, s6 = 0, s7 = 0, s8 = 0;
        for (int j = 0; j < n_cols; j++) {
            const double u = gx[j], v = gy[j], w = x2[j] * u + y2 * v, t = d[j];
            s0 += u * u; s1 += u * v; s2 += u * w; s3 += v * v; s4 += v * w; s5 += w * w;
            s6 += u * t; s7 += v * t; s8 += w * t;
        }
        total[0] += (int64_t)s0; total[1] += (int64_t)s1; total[2] += (int64_t)s2;
        total[3] += (int64_t)s3; total[4] += (int64_t)s4; total[5] += (int64_t)s5;
        total[6] += (int64_t)s6; total[7] += (int64_t)s7; total[8] += (int64_t)s8;
    }
    for (int k = 0; k < 9; k++)
        out[k] = total[k];
    return 0;
}
