/*
 * The device kernel: hil/kernel.py in portable C99.
 *
 * Integer Sobel (without the 1/8) on uint8 frames, int32 products, int64 sums (int32
 * per-row partial sums where the bounds below allow), a float32 3x3 solve, a
 * fixed-point quintic warp for the refine passes, which run until one moves no pixel
 * by more than TAUHIL_STOP_SHIFT_PX, and, with CONFIG flags 2 and 3, the IMU path of
 * hil/kernel_imu.py (imu.h).  hil/kernel.py, hil/kernel_warp.py and hil/kernel_imu.py
 * are the readable specification; this code equals them bit for bit
 * (tests/test_firmware_kernel.py).
 *
 * Rules: caller-owned buffers, no allocation, no VLAs, no double, no OS calls, every
 * loop bounded by an argument, a status code as the return value, and the scratch size
 * a separate query.  Frames are row-major uint8, row 0 at the top.
 *
 * Bounds (hil/kernel.py's module docstring, for frames up to 324x324):
 *   |gx|, |gy| <= 2,040 (int16); |G2| <= 1,317,840 (int32); |dI| <= 255, or 65,280 in Q8.
 *   Per lattice row (at most 322 samples): gx^2, gx gy, gy^2 sum to <= 1.34e9 and gx dI,
 *   gy dI (grey levels) to <= 1.68e8, so those five row sums are int32.  gx G2, gy G2
 *   and G2^2 need int64 products, and so does G2 dI; in Q8 passes gx dI and gy dI row
 *   sums reach 4.3e10 and are summed in int64 too.
 */
#ifndef TAUHIL_KERNEL_H
#define TAUHIL_KERNEL_H

#include <stddef.h>
#include <stdint.h>

#include "tauhil_constants.h"

typedef enum {
    TAUHIL_OK = 0,
    TAUHIL_BAD_ARGUMENT = 1, /* a NULL pointer, or a view that does not hold the rows a pass reads */
    TAUHIL_BAD_CONFIG = 2,   /* outside the limits of tauhil_constants.h */
    TAUHIL_SCRATCH_TOO_SMALL = 3
} tauhil_status;

enum { TAUHIL_N_SUMS = 9 }; /* Σgx², Σgx·gy, Σgx·G2, Σgy², Σgy·G2, ΣG2², Σgx·dI, Σgy·dI, ΣG2·dI */

/* What CONFIG sets (hil.kernel.KernelConfig). */
typedef struct {
    float f_px;
    uint16_t width_px, height_px;
    uint8_t stride;
    uint8_t scheme; /* TAUHIL_SCHEME_THESIS or TAUHIL_SCHEME_CENTERED */
    uint8_t refine;       /* at most this many refinement passes */
    uint8_t derotate;     /* CONFIG flag 2: de-rotate with FRAME's gyro */
    uint8_t tilted_plane; /* CONFIG flag 3: solve for the tilted plane with FRAME's normal */
} tauhil_kernel_config;

/* The centred stride lattice along one axis: first, first + step, ... (count indices). */
typedef struct {
    int first, count, step;
} tauhil_axis;

/* One configuration, validated, with what every frame shares. */
typedef struct {
    tauhil_kernel_config config;
    tauhil_axis rows, cols;
    float d[3]; /* D = diag(f_px, f_px, 1/2) / (8 · 255 · k), k = 2 for the centred scheme */
} tauhil_kernel;

enum { TAUHIL_TAPS = 2 * TAUHIL_WARP_TAP_REACH + 2 }; /* the quintic warp's taps per axis */

/* Quintic B-spline taps along one axis (hil.kernel_warp.bspline_taps_q), for every
 * output index: the six source indices first .. first + 5 (each clamped into the frame)
 * and their Q0.12 weights. */
typedef struct {
    int16_t first[TAUHIL_MAX_SIDE_PX];               /* floor(clamped coordinate) - 2; < 0 only under 7 px */
    uint16_t weight[TAUHIL_TAPS][TAUHIL_MAX_SIDE_PX]; /* Q0.12, 0 .. 4096, summing to 4096 */
    uint8_t inside[TAUHIL_MAX_SIDE_PX];              /* 1 where the coordinate lies in [2, size - 3] */
} tauhil_taps;

/* The warp of one refine pass: prev moved by a scale and a shift. */
typedef struct {
    tauhil_taps cols, rows;
} tauhil_warp;

/* The frame-to-frame motion a refine pass warps prev by: out(x) = prev((x - shift) / scale). */
typedef struct {
    float scale, shift_x_px, shift_y_px;
} tauhil_motion;

/* FRAME's IMU fields (docs/PROTOCOL.md): flags bit 0 the gyro, bit 1 the normal. */
typedef struct {
    uint8_t flags;
    float gyro_rad_s[3]; /* [rad/s], camera frame */
    float normal[3];     /* the ceiling's normal in the camera frame, any length */
} tauhil_imu_input;

/* One frame's IMU constants (hil.kernel_imu.Imu), for the IMU passes; imu.c makes them. */
typedef struct {
    int ok;                       /* 0: the reading is impossible, and the estimate invalid */
    float f_px, dt_s;
    float gyro[3], normal[3];     /* normal: normalised */
    float rotation[3][3];         /* exp([ω]× dt) */
    int64_t a_q16, b_q16, c_q16;  /* the single pass's rotational shift (imu.h) */
    int64_t dx_q32, dy_q32;
    int64_t p_q30, q_q30;         /* the tilt weight of normal (refinement passes) */
    int64_t p_ref_q30, q_ref_q30; /* and of the normal at t_ref (the single pass) */
} tauhil_imu;

/* A homography pass's map from curr to prev, in fixed point (hil.kernel_imu.homography_q;
 * imu.h): at curr's doubled coordinates (X2, Y2), P0z = den[0] X2 + den[1] Y2 + den[2]
 * in Q40, and f P0x, f P0y likewise from col[] and row[] in Q32 px. */
typedef struct {
    int64_t den[3], col[3], row[3];
} tauhil_homography;

/* What an estimate keeps beside its passes: a refine pass's taps, or the IMU's constants. */
typedef union {
    tauhil_warp warp;
    tauhil_imu imu;
} tauhil_frame_state;

/* One pass of the integer kernel over two whole frames (caller's memory).
 *   first pass:       motion, warp and imu NULL: dI in grey levels;
 *   refine pass:      a motion and a warp, whose taps the runner fills (tauhil_warp_taps)
 *                     before any rows are summed: the taps cost hundreds of soft-float
 *                     instructions per index, so a parallel runner shares them out too;
 *   IMU single pass:  imu, no homography: de-rotated dI and tilt-weighted gradients (Q8);
 *   homography pass:  imu and a homography: prev warped point by point (imu_rows.c). */
typedef struct {
    const tauhil_kernel *kernel;
    const uint8_t *prev, *curr;
    const tauhil_motion *motion;
    tauhil_warp *warp;
    const tauhil_imu *imu;
    const tauhil_homography *homography;
} tauhil_pass;

/* Rows [first_row, first_row + n_rows) of a frame, contiguous, each width_px bytes:
 * the whole frame, or a band copied into faster memory. */
typedef struct {
    const uint8_t *data;
    int first_row, n_rows;
} tauhil_rows_view;

/* Frame rows [first, last] (inclusive) that a pass reads. */
typedef struct {
    int first, last;
} tauhil_span;

/* One lattice row r of a pass, as rows of the caller's frames. */
typedef struct {
    const uint8_t *a[3];     /* gradient source rows r-1, r, r+1 */
    const uint8_t *b[3];     /* a second source added to a (centred scheme), or NULLs */
    const uint8_t *curr;     /* row r of curr */
    const uint8_t *prev;     /* row r of prev: dI = curr - prev, in grey levels */
    const uint16_t *prev_q8; /* or row r of the warped prev, Q8.8: dI = curr_q8 - prev_q8, in Q8 */
    const uint16_t *curr_q8; /* with prev_q8: curr smoothed by the warp's kernel at row r, Q8.8 */
    const uint8_t *col_ok;   /* per lattice column, 0 leaves the sample out; NULL: all count */
    int row;                 /* r */
} tauhil_row_inputs;

typedef struct {
    float theta[3]; /* [1/s]: OFx, OFy, 1/tau; NaN when not valid */
    int valid;
    int passes;                  /* refinement passes run */
    int64_t sums[TAUHIL_N_SUMS]; /* the plain first pass's, with or without the IMU */
} tauhil_estimate_result;

/* Caller-owned scratch memory: 4-byte aligned, scratch_bytes long. */
typedef struct {
    void *scratch;
    size_t scratch_bytes;
} tauhil_scratch;

/* Runs one pass and writes its nine sums; returns a status.  NULL selects the
 * sequential runner (tauhil_run_pass_sequential); a platform may split the rows over
 * cores (firmware/gap8/cluster.c). */
typedef tauhil_status (*tauhil_pass_runner)(void *context, const tauhil_pass *pass, int64_t sums[TAUHIL_N_SUMS]);

/* kernel_config.c */
tauhil_status tauhil_kernel_init(tauhil_kernel *kernel, const tauhil_kernel_config *config);
tauhil_axis tauhil_lattice(int size, int stride);
int32_t tauhil_n_samples(const tauhil_kernel *kernel);

/* warp.c: the taps of output indices part, part + parts, ... along both axes. */
void tauhil_warp_taps(const tauhil_pass *pass, int part, int parts);

/* rows.c */
void tauhil_row_gradients(const uint8_t *const a[3], const uint8_t *const *b, const tauhil_axis *cols, int16_t *gx,
                          int16_t *gy); /* Sobel of a (+ b, or NULL) at the lattice columns */

/* passes.c */
size_t tauhil_pass_scratch_bytes(const tauhil_kernel_config *config);
void tauhil_pass_spans(const tauhil_pass *pass, int i0, int i1, tauhil_span *prev_rows, tauhil_span *curr_rows);
void tauhil_row_sums(const tauhil_kernel *kernel, const tauhil_row_inputs *row, int16_t *gx, int16_t *gy,
                     int64_t sums[TAUHIL_N_SUMS]); /* adds row's sums; gx, gy: n_cols each */
tauhil_status tauhil_pass_sums_rows(const tauhil_pass *pass, const tauhil_rows_view *prev, const tauhil_rows_view *curr,
                                    int i0, int i1, void *scratch, size_t scratch_bytes,
                                    int64_t sums[TAUHIL_N_SUMS]);
/* a + b with int64 wrapping, as NumPy's int64 sums wrap (an IMU pass's, for absurd
 * readings only): adding partial sums never overflows undefinedly. */
int64_t tauhil_wrapping_add(int64_t a, uint64_t b);

/* bands.c: for runners that copy each band of rows into faster memory first. */
size_t tauhil_band_bytes(const tauhil_pass *pass, int i0, int i1); /* prev and curr rows of [i0, i1) */
int tauhil_band_end(const tauhil_pass *pass, int i0, int i1, size_t budget_bytes); /* largest end that fits; i0: none */
void tauhil_core_rows(int n_rows, int core, int cores, int *i0, int *i1); /* one core's share of the rows */

/* estimate.c */
size_t tauhil_estimate_scratch_bytes(const tauhil_kernel_config *config);
/* The largest scratch any configuration needs: what a platform reserves. */
#define TAUHIL_PASS_SCRATCH_MAX_BYTES (20u * TAUHIL_MAX_SIDE_PX + 64u)
#define TAUHIL_ESTIMATE_SCRATCH_MAX_BYTES (sizeof(tauhil_frame_state) + 8u + TAUHIL_PASS_SCRATCH_MAX_BYTES)
/* The sequential runner: every lattice row in one call; context: a tauhil_scratch of at
 * least tauhil_pass_scratch_bytes. */
tauhil_status tauhil_run_pass_sequential(void *context, const tauhil_pass *pass, int64_t sums[TAUHIL_N_SUMS]);
/* imu: FRAME's IMU fields, or NULL; they count only where the configuration asks for them. */
tauhil_status tauhil_estimate(const tauhil_kernel *kernel, const uint8_t *prev, const uint8_t *curr, uint64_t dt_us,
                              const tauhil_imu_input *imu, void *scratch, size_t scratch_bytes,
                              tauhil_pass_runner runner, void *runner_context, tauhil_estimate_result *result);

#endif /* TAUHIL_KERNEL_H */
