/*
 * One frame's IMU constants (hil.kernel_imu.Imu; see imu.h).  The float32 operations
 * are C's, one at a time in Python's order (build with -ffp-contract=off); Python's
 * float64 ones are wide.h's; math.sqrt, sin and cos of a float32 are exact_f32.h's.
 *
 * The 3x3 float32 products fuse multiplies and adds in a fixed order: each entry of a
 * matrix product is fma(a_i2, b_2j, fma(a_i1, b_1j, fma(a_i0, b_0j, 0))), and a
 * matrix-vector product's rows 0 and 1 are 0 + ((a_0 v_0 + a_1 v_1) + a_2 v_2), row 2
 * 0 + fma(a_22, v_2, fma(a_20, v_0, a_21 v_1)): the order of OpenBLAS's Haswell and
 * SkylakeX kernels for most entries.  NumPy's @ is not the specification: its roundings
 * follow the BLAS kernel a CPU selects (AMD Zen's differ), and even the Haswell kernel
 * rounds some rows otherwise, so hil.kernel_imu computes these products itself in this
 * order (fma_f32, rotate_f32, rotation_f32), and tests/test_firmware_arithmetic.py holds
 * the C to it.
 */
#include "imu.h"

#include "exact_f32.h"
#include "wide.h"

#define W_ONE_Q14 16384

int tauhil_tilt_q30(const float normal[3], float f_px, int64_t *p_q30, int64_t *q_q30)
{
    const float denominator = (2.0f * normal[2]) * f_px;
    int p_fits, q_fits;
    *p_q30 = tauhil_round_f32((normal[0] / denominator) * 1073741824.0f, &p_fits);
    *q_q30 = tauhil_round_f32((normal[1] / denominator) * 1073741824.0f, &q_fits);
    return p_fits && q_fits;
}

void tauhil_rotate_f32(const float r[3][3], const float v[3], float out[3])
{
    out[0] = 0.0f + ((r[0][0] * v[0] + r[0][1] * v[1]) + r[0][2] * v[2]);
    out[1] = 0.0f + ((r[1][0] * v[0] + r[1][1] * v[1]) + r[1][2] * v[2]);
    out[2] = 0.0f + tauhil_fma_f32(r[2][2], v[2], tauhil_fma_f32(r[2][0], v[0], r[2][1] * v[1]));
}

void tauhil_rotation_f32(const float gyro[3], float dt, float rotation[3][3])
{
    const float r[3] = {gyro[0] * dt, gyro[1] * dt, gyro[2] * dt};
    const float angle = tauhil_sqrt_f32((r[0] * r[0] + r[1] * r[1]) + r[2] * r[2]);
    float k[3], cross[3][3], sine, versine;
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            rotation[i][j] = i == j ? 1.0f : 0.0f;
    if (angle == 0.0f || !(angle < 1.0f)) /* no rotation; or one the IMU's checks refuse */
        return;
    for (i = 0; i < 3; i++)
        k[i] = r[i] / angle;
    cross[0][0] = cross[1][1] = cross[2][2] = 0.0f;
    cross[0][1] = -k[2];
    cross[0][2] = k[1];
    cross[1][0] = k[2];
    cross[1][2] = -k[0];
    cross[2][0] = -k[1];
    cross[2][1] = k[0];
    sine = tauhil_sin_f32(angle);
    versine = tauhil_one_minus_cos_f32(angle);
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) {
            const float squared = tauhil_fma_f32(cross[i][2], cross[2][j], tauhil_fma_f32(
                cross[i][1], cross[1][j], tauhil_fma_f32(cross[i][0], cross[0][j], 0.0f)));
            rotation[i][j] = (rotation[i][j] + sine * cross[i][j]) + versine * squared;
        }
}

/* |ω| dt <= TAUHIL_MAX_TURN_RAD, as float(np.linalg.norm(ω)) · float(dt) in float64. */
static int turn_allowed(const float gyro[3], float dt)
{
    tauhil_f64 square[3], norm;
    int i;
    for (i = 0; i < 3; i++)
        square[i] = tauhil_f64_mul(tauhil_f64_from_f32(gyro[i]), tauhil_f64_from_f32(gyro[i]));
    norm = tauhil_f64_sqrt(tauhil_f64_add(tauhil_f64_add(square[0], square[1]), square[2]));
    return tauhil_f64_compare(tauhil_f64_mul(norm, tauhil_f64_from_f32(dt)),
                              tauhil_f64_scaled(tauhil_f64_from_u64(1), -1)) <= 0; /* 0.5 rad */
}

/* Whether the tilt weight lies in (0, 2) at the four corners. */
static int corners_inside(int64_t p_q30, int64_t q_q30, int width, int height)
{
    int sx, sy;
    for (sx = -1; sx <= 1; sx += 2)
        for (sy = -1; sy <= 1; sy += 2) {
            const int64_t w = tauhil_weight_q14(p_q30, q_q30, sx * (width - 1), sy * (height - 1));
            if (!(w > 0 && w < 2 * W_ONE_Q14))
                return 0;
        }
    return 1;
}

/* A, B, C, Dx, Dy (imu.h) and whether the bound on the rotational shift holds: Python's
 * float64 arithmetic, from ω dt in float32. */
static int shift_constants(tauhil_imu *imu, const float turn[3], int width, int height)
{
    const tauhil_f64 f = tauhil_f64_from_f32(imu->f_px);
    const tauhil_f64 wx = tauhil_f64_from_f32(turn[0]), wy = tauhil_f64_from_f32(turn[1]);
    const tauhil_f64 wz = tauhil_f64_from_f32(turn[2]);
    /* x_max = (width - 1)/2: x_max² + y_max² + x_max y_max in quarters, exactly. */
    const uint64_t w1 = (uint64_t)width - 1, h1 = (uint64_t)height - 1;
    const tauhil_f64 corners = tauhil_f64_scaled(tauhil_f64_from_u64(w1 * w1 + h1 * h1 + w1 * h1), -2);
    const tauhil_f64 half_side = tauhil_f64_scaled(tauhil_f64_from_u64(w1 > h1 ? w1 : h1), -1);
    const tauhil_f64 larger = tauhil_f64_compare(wx, wy) >= 0 ? wx : wy;
    tauhil_f64 bound;
    int fits[5];
    if (!tauhil_finite3(turn))
        return 0;
    bound = tauhil_f64_add(tauhil_f64_add(tauhil_f64_mul(f, larger),
                                          tauhil_f64_div(tauhil_f64_mul(tauhil_f64_add(wx, wy), corners), f)),
                           tauhil_f64_mul(wz, half_side));
    if (tauhil_f64_compare(bound, tauhil_f64_from_u64(TAUHIL_MAX_ROTATION_SHIFT_PX)) > 0)
        return 0;
    imu->a_q16 = tauhil_f64_round(tauhil_f64_scaled(tauhil_f64_mul(f, wx), 16), turn[0] < 0.0f, &fits[0]);
    imu->b_q16 = tauhil_f64_round(tauhil_f64_scaled(tauhil_f64_mul(f, wy), 16), turn[1] < 0.0f, &fits[1]);
    imu->c_q16 = tauhil_f64_round(tauhil_f64_scaled(wz, 15), turn[2] < 0.0f, &fits[2]);
    imu->dx_q32 = tauhil_f64_round(tauhil_f64_div(tauhil_f64_scaled(wx, 32), tauhil_f64_scaled(f, 2)),
                                   turn[0] < 0.0f, &fits[3]);
    imu->dy_q32 = tauhil_f64_round(tauhil_f64_div(tauhil_f64_scaled(wy, 32), tauhil_f64_scaled(f, 2)),
                                   turn[1] < 0.0f, &fits[4]);
    return fits[0] && fits[1] && fits[2] && fits[3] && fits[4];
}

/* How a homography coefficient scales its float32 value g: Python's round() of
 * 2^k g, of 2^k g f or of 2^k g / f, each product or quotient one float64 operation
 * (2^k g f is exact). */
enum { PLAIN, TIMES_F, OVER_F };

/* One coefficient of hil.kernel_imu.homography_q, and whether its magnitude is below limit. */
static int coefficient(float g, int k, int how, float f, int64_t limit, int64_t *out)
{
    tauhil_f64 value = tauhil_f64_scaled(tauhil_f64_from_f32(g), k);
    int fits;
    if (how == TIMES_F)
        value = tauhil_f64_mul(value, tauhil_f64_from_f32(f));
    else if (how == OVER_F)
        value = tauhil_f64_div(value, tauhil_f64_from_f32(f));
    *out = tauhil_f64_round(value, g < 0.0f, &fits);
    return fits && *out < limit && *out > -limit;
}

int tauhil_homography_of(const tauhil_imu *imu, const float v[3], tauhil_homography *h)
{
    const float *n = imu->normal, f = imu->f_px;
    const float m[3] = {n[0] / n[2], n[1] / n[2], 1.0f};
    const float u[3] = {imu->dt_s * v[0], imu->dt_s * v[1], imu->dt_s * v[2]};
    const int64_t linear = TAUHIL_HOMOGRAPHY_LINEAR_LIMIT, constant = TAUHIL_HOMOGRAPHY_CONSTANT_LIMIT;
    float ru[3], g[3][3];
    int i, j;
    tauhil_rotate_f32((const float(*)[3])imu->rotation, u, ru);
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++)
            g[i][j] = imu->rotation[i][j] + ru[i] * m[j];
        if (!tauhil_finite3(g[i]))
            return 0;
    }
    return coefficient(g[2][0], 39, OVER_F, f, linear, &h->den[0])
           && coefficient(g[2][1], 39, OVER_F, f, linear, &h->den[1])
           && coefficient(g[2][2], 40, PLAIN, f, constant, &h->den[2])
           && coefficient(g[0][0], 31, PLAIN, f, linear, &h->col[0])
           && coefficient(g[0][1], 31, PLAIN, f, linear, &h->col[1])
           && coefficient(g[0][2], 32, TIMES_F, f, constant, &h->col[2])
           && coefficient(g[1][0], 31, PLAIN, f, linear, &h->row[0])
           && coefficient(g[1][1], 31, PLAIN, f, linear, &h->row[1])
           && coefficient(g[1][2], 32, TIMES_F, f, constant, &h->row[2]);
}

void tauhil_imu_init(tauhil_imu *imu, const tauhil_kernel *kernel, const tauhil_interval *interval,
                     const float gyro[3], const float normal[3])
{
    const int width = kernel->config.width_px, height = kernel->config.height_px;
    const float length = tauhil_sqrt_f32((normal[0] * normal[0] + normal[1] * normal[1]) + normal[2] * normal[2]);
    const float turn[3] = {gyro[0] * interval->dt_s, gyro[1] * interval->dt_s, gyro[2] * interval->dt_s};
    int i;
    imu->f_px = kernel->config.f_px;
    imu->dt_s = interval->dt_s;
    for (i = 0; i < 3; i++) {
        imu->gyro[i] = gyro[i];
        imu->normal[i] = length > 0.0f ? normal[i] / length : normal[i];
    }
    imu->ok = tauhil_finite3(imu->gyro) && tauhil_finite3(imu->normal) && imu->normal[2] > 0.0f
              && tauhil_tilt_q30(imu->normal, imu->f_px, &imu->p_q30, &imu->q_q30)
              && corners_inside(imu->p_q30, imu->q_q30, width, height) && turn_allowed(imu->gyro, imu->dt_s)
              && shift_constants(imu, turn, width, height);
    if (!imu->ok)
        return;
    tauhil_rotation_f32(imu->gyro, imu->dt_s, imu->rotation);
    imu->p_ref_q30 = imu->p_q30;
    imu->q_ref_q30 = imu->q_q30;
    if (kernel->config.scheme == TAUHIL_SCHEME_CENTERED && !kernel->config.refine) {
        /* The single pass weighs by the normal at t_ref = 1/2, turned back half a frame
         * (where Python's int() of an infinite P would raise, the estimate is invalid). */
        float half[3][3], at_ref[3];
        tauhil_rotation_f32(imu->gyro, imu->dt_s * 0.5f, half);
        tauhil_rotate_f32((const float(*)[3])half, imu->normal, at_ref);
        imu->ok = tauhil_tilt_q30(at_ref, imu->f_px, &imu->p_ref_q30, &imu->q_ref_q30);
    }
}
