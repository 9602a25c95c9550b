/*
 * The IMU path's estimate (hil.kernel_imu.estimate; see imu.h): the de-rotated,
 * tilted-plane single pass, or the homography passes with v updated in float32, the
 * stopping rule on the corners' move, and θ at t_ref.  Every float32 operation is one C
 * operation, in Python's order.
 */
#include "imu.h"
#include "solve.h"

/* v + δu + (dt/n_z) v (n·δu), δu = (-δθx, -δθy, δθz) (hil.kernel_imu.updated). */
static void update(float v[3], const float residual[3], const tauhil_imu *imu)
{
    const float *n = imu->normal;
    const float du[3] = {-residual[0], -residual[1], residual[2]};
    const float along = (n[0] * du[0] + n[1] * du[1]) + n[2] * du[2];
    const float per = imu->dt_s / n[2];
    int i;
    for (i = 0; i < 3; i++)
        v[i] = (v[i] + du[i]) + (per * v[i]) * along;
}

/* How far the residual moves the corner pixels along one axis [px] (largest_move_px). */
static float largest_move(const tauhil_kernel *kernel, const float d[3], const tauhil_imu *imu)
{
    const float f = imu->f_px, dt = imu->dt_s, *n = imu->normal;
    const float half_w = (float)(kernel->config.width_px - 1) * 0.5f;
    const float half_h = (float)(kernel->config.height_px - 1) * 0.5f;
    float moved = 0.0f;
    int i, j;
    for (i = 0; i < 2; i++)
        for (j = 0; j < 2; j++) {
            const float x = i ? half_w : -half_w, y = j ? half_h : -half_h;
            const float w = 1.0f + (n[0] * x + n[1] * y) / (n[2] * f);
            const float dx = (dt * w) * (f * d[0] + x * d[2]), dy = (dt * w) * (f * d[1] + y * d[2]);
            const float ax = dx < 0.0f ? -dx : dx, ay = dy < 0.0f ? -dy : dy; /* abs: NaN stays NaN */
            if (ax > moved) /* Python's max(): a NaN never wins */
                moved = ax;
            if (ay > moved)
                moved = ay;
        }
    return moved;
}

/* θ at t_ref from v at curr (hil.kernel_imu.theta_at): the centred scheme's t_ref = 1/2. */
static void theta_at(const tauhil_kernel *kernel, float v[3], const tauhil_imu *imu, float theta[3])
{
    if (kernel->config.scheme == TAUHIL_SCHEME_CENTERED) {
        const float back = imu->dt_s * 0.5f, *n = imu->normal;
        float half[3][3], n_ref[3], turned[3], scale;
        int i;
        tauhil_rotation_f32(imu->gyro, back, half);
        tauhil_rotate_f32((const float(*)[3])half, imu->normal, n_ref);
        tauhil_rotate_f32((const float(*)[3])half, v, turned);
        scale = n_ref[2] / (n[2] + ((n[0] * v[0] + n[1] * v[1]) + n[2] * v[2]) * back);
        for (i = 0; i < 3; i++)
            v[i] = turned[i] * scale;
    }
    theta[0] = -v[0] + 0.0f; /* + 0: as NumPy's "+ F32(0)", -0 becomes +0 */
    theta[1] = -v[1] + 0.0f;
    theta[2] = v[2] + 0.0f;
}

static void invalid(tauhil_estimate_result *result)
{
    result->theta[0] = result->theta[1] = result->theta[2] = tauhil_nan_f32();
    result->valid = 0;
}

tauhil_status tauhil_imu_estimate(const tauhil_kernel *kernel, const uint8_t *prev, const uint8_t *curr,
                                  const tauhil_interval *interval, const tauhil_imu *imu,
                                  tauhil_pass_runner runner, void *runner_context, tauhil_estimate_result *result)
{
    tauhil_pass pass;
    tauhil_homography homography;
    int64_t sums[TAUHIL_N_SUMS];
    float v[3] = {0.0f, 0.0f, 0.0f}, residual[3];
    int done;
    tauhil_status status;
    pass.kernel = kernel;
    pass.prev = prev;
    pass.curr = curr;
    pass.motion = 0;
    pass.warp = 0;
    pass.imu = imu;
    pass.homography = 0;
    result->passes = 0;
    invalid(result);
    if (!imu->ok)
        return TAUHIL_OK;
    if (!kernel->config.refine) {
        status = runner(runner_context, &pass, sums);
        if (status == TAUHIL_OK)
            result->valid = tauhil_solve_sums(sums, kernel->d, interval->q8_scale, result->theta);
        return status;
    }
    pass.homography = &homography;
    for (done = 0; done <= kernel->config.refine; done++) { /* the rotation's pass, then `refine` more at most */
        float scale;
        if (!tauhil_homography_of(imu, v, &homography))
            return TAUHIL_OK;
        status = runner(runner_context, &pass, sums);
        if (status != TAUHIL_OK)
            return status;
        if (!tauhil_solve_sums(sums, kernel->d, interval->q8_scale_f32, residual))
            return TAUHIL_OK;
        update(v, residual, imu);
        scale = 1.0f + v[2] * imu->dt_s;
        if (!(tauhil_finite3(v) && scale > TAUHIL_SCALE_MIN && scale < TAUHIL_SCALE_MAX))
            return TAUHIL_OK;
        if (done == kernel->config.refine || (done && largest_move(kernel, residual, imu) <= TAUHIL_STOP_SHIFT_PX)) {
            theta_at(kernel, v, imu, result->theta);
            result->valid = 1;
            return TAUHIL_OK;
        }
        result->passes = done + 1;
    }
    return TAUHIL_OK;
}
