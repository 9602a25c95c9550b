/*
 * The firmware core's kernel (firmware/core/) as the Python emulator calls it, through
 * ctypes (hil/native_kernel.py).  Two entry points over the core:
 *
 *   tauhil_kernel_sums  the first pass of hil.kernel.Kernel.pass_sums: the nine sums
 *                       over whole frames, the lattice (and optional masks) given;
 *   tauhil_py_estimate  tauhil_estimate on two whole frames, for the tests that hold
 *                       the C kernel to hil/kernel.py bit for bit.
 *
 * Both trust the caller for the frames' sizes (hil/native_kernel.py checks every array)
 * and check everything else.  Scratch lives on the stack: the emulator and the host may
 * call from two threads at once.
 */
#include <stddef.h>
#include <stdint.h>

#include "kernel.h"

#define ABI 4
#define SCRATCH_WORDS ((TAUHIL_ESTIMATE_SCRATCH_MAX_BYTES + 7) / 8)

int tauhil_kernel_abi(void) { return ABI; }

static int lattice_fits(int size, int first, int count, int stride)
{
    return stride >= 1 && count >= 1 && count <= TAUHIL_MAX_SIDE_PX - 2 && first >= 1
           && first + (count - 1) * stride <= size - 2;
}

/* Returns 0, or -1 for a frame or lattice the kernel does not take (out untouched). */
int tauhil_kernel_sums(int width, int height, const uint8_t *a, const uint8_t *b, const uint8_t *curr,
                       const uint8_t *prev, int row0, int n_rows, int col0, int n_cols, int stride,
                       const uint8_t *row_ok, const uint8_t *col_ok, int64_t out[TAUHIL_N_SUMS])
{
    tauhil_kernel kernel;
    tauhil_row_inputs in;
    int16_t gx[TAUHIL_MAX_SIDE_PX], gy[TAUHIL_MAX_SIDE_PX];
    int64_t sums[TAUHIL_N_SUMS] = {0};
    int i, k;
    if (width < TAUHIL_MIN_SIDE_PX || width > TAUHIL_MAX_SIDE_PX || height < TAUHIL_MIN_SIDE_PX
        || height > TAUHIL_MAX_SIDE_PX || !lattice_fits(width, col0, n_cols, stride)
        || !lattice_fits(height, row0, n_rows, stride) || !a || !curr || !prev || !out)
        return -1;
    kernel.config.width_px = (uint16_t)width;
    kernel.config.height_px = (uint16_t)height;
    kernel.cols.first = col0;
    kernel.cols.count = n_cols;
    kernel.cols.step = stride;
    for (i = 0; i < n_rows; i++) {
        const int r = row0 + i * stride;
        const size_t up = (size_t)(r - 1) * (size_t)width, mid = up + (size_t)width, down = mid + (size_t)width;
        if (row_ok && !row_ok[i])
            continue;
        in.a[0] = a + up;
        in.a[1] = a + mid;
        in.a[2] = a + down;
        in.b[0] = b ? b + up : NULL;
        in.b[1] = b ? b + mid : NULL;
        in.b[2] = b ? b + down : NULL;
        in.curr = curr + mid;
        in.prev = prev + mid;
        in.prev_q8 = in.curr_q8 = NULL;
        in.col_ok = col_ok;
        in.row = r;
        tauhil_row_sums(&kernel, &in, gx, gy, sums);
    }
    for (k = 0; k < TAUHIL_N_SUMS; k++)
        out[k] = sums[k];
    return 0;
}

/* The kernel of these CONFIG fields (config_flags: bits 2 and 3 count): TAUHIL_BAD_ARGUMENT
 * for a value wider than its CONFIG field, else tauhil_kernel_init's status. */
static tauhil_status kernel_for(float f_px, int width, int height, int stride, int scheme, int refine, int config_flags,
                                 tauhil_kernel *kernel)
{
    tauhil_kernel_config config;
    if (width < 0 || width > 0xFFFF || height < 0 || height > 0xFFFF || stride < 0 || stride > 255 || scheme < 0
        || scheme > 255 || refine < 0 || refine > 255)
        return TAUHIL_BAD_ARGUMENT;
    config.f_px = f_px;
    config.width_px = (uint16_t)width;
    config.height_px = (uint16_t)height;
    config.stride = (uint8_t)stride;
    config.scheme = (uint8_t)scheme;
    config.refine = (uint8_t)refine;
    config.derotate = (config_flags & TAUHIL_CONFIG_DEROTATE) != 0;
    config.tilted_plane = (config_flags & TAUHIL_CONFIG_TILTED_PLANE) != 0;
    return tauhil_kernel_init(kernel, &config);
}

/* One estimate; returns a tauhil_status.  config_flags: CONFIG's (bits 2 and 3 count);
 * imu_flags, gyro, normal: FRAME's IMU fields (gyro and normal may be NULL with
 * imu_flags 0).  theta: 3 float32; sums: 9 int64; passes: the refinement passes run. */
int tauhil_py_estimate(float f_px, int width, int height, int stride, int scheme, int refine, int config_flags,
                       const uint8_t *prev, const uint8_t *curr, uint64_t dt_us, int imu_flags, const float *gyro,
                       const float *normal, float theta[3], int64_t sums[TAUHIL_N_SUMS], int *valid, int *passes)
{
    uint64_t scratch[SCRATCH_WORDS];
    tauhil_imu_input imu;
    tauhil_kernel kernel;
    tauhil_estimate_result result;
    tauhil_status status;
    int k;
    if (!theta || !sums || !valid || !passes || (imu_flags && (!gyro || !normal)))
        return TAUHIL_BAD_ARGUMENT;
    status = kernel_for(f_px, width, height, stride, scheme, refine, config_flags, &kernel);
    if (status != TAUHIL_OK)
        return status;
    imu.flags = (uint8_t)imu_flags;
    for (k = 0; k < 3; k++) {
        imu.gyro_rad_s[k] = imu_flags ? gyro[k] : 0.0f;
        imu.normal[k] = imu_flags ? normal[k] : 0.0f;
    }
    status = tauhil_estimate(&kernel, prev, curr, dt_us, &imu, scratch, sizeof scratch, NULL, NULL, &result);
    if (status != TAUHIL_OK)
        return status;
    for (k = 0; k < 3; k++)
        theta[k] = result.theta[k];
    for (k = 0; k < TAUHIL_N_SUMS; k++)
        sums[k] = result.sums[k];
    *valid = result.valid;
    *passes = result.passes;
    return TAUHIL_OK;
}

/* -- the application, for the tests that hold it to hil/firmware.py ------------------ */

#include <stdlib.h>
#include <string.h>

#include "app.h"

typedef struct {
    tauhil_app app;
    uint64_t *memory; /* TAUHIL_APP_MEMORY_WORDS(max_frame_bytes) */
} py_app;

/* A device application with buffers for max_frame_bytes, whose first session id is
 * first_session (nonzero); NULL if memory ran out.  Free it with tauhil_py_app_free. */
void *tauhil_py_app_new(uint32_t max_frame_bytes, uint32_t first_session, uint16_t capabilities)
{
    py_app *p = (py_app *)calloc(1, sizeof *p);
    tauhil_platform platform;
    if (!p)
        return NULL;
    p->memory = (uint64_t *)calloc(TAUHIL_APP_MEMORY_WORDS(max_frame_bytes), sizeof *p->memory);
    if (!p->memory) {
        free(p);
        return NULL;
    }
    tauhil_platform_init(&platform, "tauhil-test", p->memory, max_frame_bytes);
    platform.capabilities = capabilities;
    tauhil_app_init(&p->app, &platform);
    p->app.ids_started = 1;
    p->app.next_session = first_session;
    return p;
}

void tauhil_py_app_free(void *handle)
{
    py_app *p = (py_app *)handle;
    if (p) {
        free(p->memory);
        free(p);
    }
}

/* Handle one payload; the replies go to out as [u16 length][u8 over_crtp][bytes]...;
 * returns their number, or -1 when out (capacity bytes) is too small. */
int tauhil_py_app_handle(void *handle, const uint8_t *payload, size_t length, uint8_t *out, size_t capacity)
{
    py_app *p = (py_app *)handle;
    tauhil_replies replies;
    size_t at = 0;
    int i;
    tauhil_app_handle(&p->app, payload, length, &replies);
    for (i = 0; i < replies.count; i++) {
        const tauhil_reply *r = &replies.reply[i];
        if (at + 3u + r->length > capacity)
            return -1;
        out[at] = (uint8_t)r->length;
        out[at + 1] = (uint8_t)(r->length >> 8);
        out[at + 2] = r->over_crtp;
        memcpy(out + at + 3, r->data, r->length);
        at += 3u + r->length;
    }
    return replies.count;
}

/* -- one IMU pass, for the tests that hold its sums to hil/kernel_imu.py ------------- */

#include "imu.h"

#define IMU_CONFIG_FLAGS (TAUHIL_CONFIG_DEROTATE | TAUHIL_CONFIG_TILTED_PLANE) /* CONFIG flags 2 and 3 */

/* The sums of one IMU pass: the single pass (velocity NULL) or a homography pass at
 * velocity; *ok: whether the frame's IMU reading and the pass's homography are possible
 * (the sums are otherwise 0).
 * Returns a tauhil_status. */
int tauhil_py_imu_pass(float f_px, int width, int height, int stride, int scheme, int refine, const uint8_t *prev,
                       const uint8_t *curr, uint64_t dt_us, const float gyro[3], const float normal[3],
                       const float *velocity, int64_t sums[TAUHIL_N_SUMS], int *ok)
{
    static tauhil_imu imu; /* too large for some threads' stacks; the tests call from one thread */
    uint64_t scratch[SCRATCH_WORDS];
    tauhil_kernel kernel;
    tauhil_interval interval;
    tauhil_scratch sequential;
    tauhil_pass pass;
    tauhil_homography homography;
    tauhil_status status;
    int k;
    if (stride < 1 || scheme < 0 || scheme > 1 || dt_us == 0 || !prev || !curr || !gyro || !normal || !sums || !ok)
        return TAUHIL_BAD_ARGUMENT;
    status = kernel_for(f_px, width, height, stride, scheme, refine, IMU_CONFIG_FLAGS, &kernel);
    if (status != TAUHIL_OK)
        return status;
    interval = tauhil_interval_from_us(dt_us, f_px);
    tauhil_imu_init(&imu, &kernel, &interval, gyro, normal);
    for (k = 0; k < TAUHIL_N_SUMS; k++)
        sums[k] = 0;
    *ok = imu.ok && (!velocity || tauhil_homography_of(&imu, velocity, &homography));
    if (!*ok)
        return TAUHIL_OK;
    pass.kernel = &kernel;
    pass.prev = prev;
    pass.curr = curr;
    pass.motion = 0;
    pass.warp = 0;
    pass.imu = &imu;
    pass.homography = velocity ? &homography : 0;
    sequential.scratch = scratch;
    sequential.scratch_bytes = sizeof scratch;
    return tauhil_run_pass_sequential(&sequential, &pass, sums);
}

#include "warp.h"

/* warp.h's inline tauhil_inside_q16, for the tests. */
int tauhil_py_inside_q16(int32_t coord_q16, int size)
{
    return tauhil_inside_q16(coord_q16, size);
}
