/*
 * One estimate from two frames (hil.kernel.Kernel.estimate): the first pass and its
 * float32 solve, then warp-and-refine passes whose residual motion is composed with the
 * motion so far (hil.kernel.Kernel.refine_pass), until one moves no pixel by more than
 * TAUHIL_STOP_SHIFT_PX or `refine` have run; or, when the configuration and FRAME's IMU
 * fields ask for it, the IMU path (imu.h).  The sums reported are the plain first pass's.
 *
 * Scratch: the frame's state (a refine pass's taps, or the IMU's constants), then one
 * pass's scratch for the sequential runner.
 */
#include "kernel.h"
#include "imu.h"
#include "interval.h"
#include "solve.h"

#define ALIGN8(n) (((n) + 7u) & ~(size_t)7u)

size_t tauhil_estimate_scratch_bytes(const tauhil_kernel_config *config)
{
    return config ? ALIGN8(sizeof(tauhil_frame_state)) + tauhil_pass_scratch_bytes(config) : 0;
}

tauhil_status tauhil_run_pass_sequential(void *context, const tauhil_pass *pass, int64_t sums[TAUHIL_N_SUMS])
{
    const tauhil_scratch *scratch = (const tauhil_scratch *)context;
    const tauhil_kernel_config *config = &pass->kernel->config;
    tauhil_rows_view prev, curr;
    if (pass->warp)
        tauhil_warp_taps(pass, 0, 1);
    prev.data = pass->prev;
    curr.data = pass->curr;
    prev.first_row = curr.first_row = 0;
    prev.n_rows = curr.n_rows = config->height_px;
    return tauhil_pass_sums_rows(pass, &prev, &curr, 0, pass->kernel->rows.count, scratch->scratch,
                                 scratch->scratch_bytes, sums);
}

static void set_nan(float theta[3])
{
    theta[0] = theta[1] = theta[2] = tauhil_nan_f32();
}

static float magnitude(float value)
{
    return tauhil_f32_from_bits(tauhil_f32_bits(value) & 0x7FFFFFFFu);
}

/* How far a refine pass's update (its residual motion) moves a pixel [px]: the larger of
 * |s - 1| (size - 1)/2 + |t| along the two axes (Python's max: a NaN second never wins). */
static float moved_px(const tauhil_kernel_config *config, const float residual_motion[3])
{
    const float spread = magnitude(residual_motion[0] - 1.0f);
    const float along_x = spread * ((float)(config->width_px - 1) * 0.5f) + magnitude(residual_motion[1]);
    const float along_y = spread * ((float)(config->height_px - 1) * 0.5f) + magnitude(residual_motion[2]);
    return along_y > along_x ? along_y : along_x;
}

/* One refine pass: theta is replaced by the refined estimate; returns validity, and how
 * far the update moved a pixel. */
static int refine_once(const tauhil_kernel *kernel, const tauhil_interval *interval, tauhil_pass *pass,
                       tauhil_warp *warp, tauhil_pass_runner runner, void *context, float theta[3],
                       float *moved, tauhil_status *status)
{
    const int centered = kernel->config.scheme == TAUHIL_SCHEME_CENTERED;
    float motion[3], residual[3], residual_motion[3], composed[3];
    int64_t sums[TAUHIL_N_SUMS];
    tauhil_motion warp_motion;
    tauhil_motion_from_theta(theta, interval, centered, motion);
    if (!(motion[0] > TAUHIL_SCALE_MIN && motion[0] < TAUHIL_SCALE_MAX)) {
        set_nan(theta);
        return 0;
    }
    warp_motion.scale = motion[0];
    warp_motion.shift_x_px = motion[1];
    warp_motion.shift_y_px = motion[2];
    pass->motion = &warp_motion;
    pass->warp = warp;
    *status = runner(context, pass, sums);
    pass->motion = 0; /* it pointed into this frame */
    if (*status != TAUHIL_OK || !tauhil_solve_sums(sums, kernel->d, interval->q8_scale, residual)) {
        set_nan(theta);
        return 0;
    }
    tauhil_motion_from_theta(residual, interval, centered, residual_motion);
    composed[0] = residual_motion[0] * motion[0];
    composed[1] = residual_motion[0] * motion[1] + residual_motion[1];
    composed[2] = residual_motion[0] * motion[2] + residual_motion[2];
    *moved = moved_px(&kernel->config, residual_motion);
    tauhil_theta_from_motion(composed, interval, centered, theta);
    return 1;
}

/* The plain refinement: up to `refine` passes, the last one the first that moves no
 * pixel by more than the stopping shift. */
static tauhil_status refine(const tauhil_kernel *kernel, const tauhil_interval *interval, tauhil_pass *pass,
                            tauhil_warp *warp, tauhil_pass_runner runner, void *context,
                            tauhil_estimate_result *result)
{
    tauhil_status status = TAUHIL_OK;
    while (result->passes < kernel->config.refine && result->valid) {
        float moved = 0.0f;
        result->valid = refine_once(kernel, interval, pass, warp, runner, context, result->theta, &moved, &status);
        result->passes++;
        if (status != TAUHIL_OK)
            return status;
        if (result->valid && moved <= TAUHIL_STOP_SHIFT_PX)
            break;
    }
    return status;
}

tauhil_status tauhil_estimate(const tauhil_kernel *kernel, const uint8_t *prev, const uint8_t *curr, uint64_t dt_us,
                              const tauhil_imu_input *imu, void *scratch, size_t scratch_bytes,
                              tauhil_pass_runner runner, void *runner_context, tauhil_estimate_result *result)
{
    static const float no_rotation[3] = {0.0f, 0.0f, 0.0f}, along_axis[3] = {0.0f, 0.0f, 1.0f};
    tauhil_interval interval;
    tauhil_pass pass;
    tauhil_scratch sequential;
    tauhil_frame_state *state;
    tauhil_status status;
    int use_gyro, use_normal;
    if (!kernel || !prev || !curr || !scratch || !result || dt_us == 0 || ((uintptr_t)scratch & 7u))
        return TAUHIL_BAD_ARGUMENT;
    if (scratch_bytes < tauhil_estimate_scratch_bytes(&kernel->config))
        return TAUHIL_SCRATCH_TOO_SMALL;
    state = (tauhil_frame_state *)scratch;
    sequential.scratch = (unsigned char *)scratch + ALIGN8(sizeof(tauhil_frame_state));
    sequential.scratch_bytes = scratch_bytes - ALIGN8(sizeof(tauhil_frame_state));
    if (!runner) {
        runner = tauhil_run_pass_sequential;
        runner_context = &sequential;
    }
    interval = tauhil_interval_from_us(dt_us, kernel->config.f_px);
    pass.kernel = kernel;
    pass.prev = prev;
    pass.curr = curr;
    pass.motion = 0;
    pass.warp = 0;
    pass.imu = 0;
    pass.homography = 0;
    result->passes = 0;
    status = runner(runner_context, &pass, result->sums);
    if (status != TAUHIL_OK)
        return status;
    use_gyro = imu && kernel->config.derotate && (imu->flags & TAUHIL_FRAME_HAS_GYRO);
    use_normal = imu && kernel->config.tilted_plane && (imu->flags & TAUHIL_FRAME_HAS_NORMAL);
    if (use_gyro || use_normal) {
        tauhil_imu_init(&state->imu, kernel, &interval, use_gyro ? imu->gyro_rad_s : no_rotation,
                        use_normal ? imu->normal : along_axis);
        return tauhil_imu_estimate(kernel, prev, curr, &interval, &state->imu, runner, runner_context, result);
    }
    result->valid = tauhil_solve_sums(result->sums, kernel->d, interval.grey_scale, result->theta);
    return refine(kernel, &interval, &pass, &state->warp, runner, runner_context, result);
}
