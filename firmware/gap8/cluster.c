/*
 * One pass on the cluster (see cluster.h).  L1 holds, in this order: the warp's taps
 * (refine passes), then per core its pass scratch and its band buffer.  Every core sums
 * its own rows; core 0 adds the cores' sums, which are exact integers, so the split
 * changes nothing in the result.
 */
#include "cluster.h"

#define ALIGN8(n) (((n) + 7u) & ~(size_t)7u)

typedef struct {
    tauhil_cluster *cluster;
    tauhil_pass pass;          /* with the warp in L1 */
    size_t scratch_bytes, band_bytes;
    int cores;
    int64_t sums[TAUHIL_CLUSTER_CORES][TAUHIL_N_SUMS];
    tauhil_status status[TAUHIL_CLUSTER_CORES];
} cluster_job;

int tauhil_cluster_init(tauhil_cluster *cluster, struct pi_device *device)
{
    cluster->device = device;
    cluster->l1_bytes = TAUHIL_CLUSTER_L1_BYTES;
    cluster->l1 = (uint8_t *)pi_cl_l1_malloc(device, TAUHIL_CLUSTER_L1_BYTES);
    cluster->cores = TAUHIL_CLUSTER_CORES;
    return cluster->l1 ? 0 : -1;
}

int tauhil_cluster_start(tauhil_cluster *cluster, struct pi_device *device, tauhil_platform *platform)
{
    struct pi_cluster_conf conf;
    pi_cluster_conf_init(&conf);
    conf.id = 0;
    pi_open_from_conf(device, &conf);
    if (pi_cluster_open(device))
        return -1;
    pi_freq_set(PI_FREQ_DOMAIN_CL, TAUHIL_CLUSTER_HZ);
    if (tauhil_cluster_init(cluster, device))
        return -1;
    platform->runner = tauhil_cluster_run_pass_from_fc;
    platform->runner_context = cluster;
    return 0;
}

static uint8_t *core_memory(const cluster_job *job, int core)
{
    const size_t warp = job->pass.warp ? ALIGN8(sizeof(tauhil_warp)) : 0;
    return job->cluster->l1 + warp + (size_t)core * (job->scratch_bytes + job->band_bytes);
}

static void compute_taps(void *arg)
{
    const cluster_job *job = (const cluster_job *)arg;
    tauhil_warp_taps(&job->pass, pi_core_id(), job->cores);
}

/* Copy frame rows [first, last] into L1 at `local`, and describe them. */
static void fetch_rows(const uint8_t *frame, int width, int first, int last, uint8_t *local, tauhil_rows_view *view)
{
    pi_cl_dma_cmd_t command;
    const uint32_t bytes = (uint32_t)(last - first + 1) * (uint32_t)width;
    pi_cl_dma_cmd((uintptr_t)(frame + (size_t)first * width), (uintptr_t)local, bytes, PI_CL_DMA_DIR_EXT2LOC,
                  &command);
    pi_cl_dma_cmd_wait(&command);
    view->data = local;
    view->first_row = first;
    view->n_rows = last - first + 1;
}

static void sum_rows(void *arg)
{
    cluster_job *job = (cluster_job *)arg;
    const int core = pi_core_id(), width = job->pass.kernel->config.width_px;
    uint8_t *scratch = core_memory(job, core), *band = scratch + job->scratch_bytes;
    int64_t *total = job->sums[core], part[TAUHIL_N_SUMS];
    int i0, i1, k;
    tauhil_core_rows(job->pass.kernel->rows.count, core, job->cores, &i0, &i1);
    for (k = 0; k < TAUHIL_N_SUMS; k++)
        total[k] = 0;
    job->status[core] = TAUHIL_OK;
    while (i0 < i1) {
        int end = tauhil_band_end(&job->pass, i0, i1, job->band_bytes);
        tauhil_span prev_span, curr_span;
        tauhil_rows_view prev, curr;
        if (end > i0) {
            tauhil_pass_spans(&job->pass, i0, end, &prev_span, &curr_span);
            fetch_rows(job->pass.prev, width, prev_span.first, prev_span.last, band, &prev);
            fetch_rows(job->pass.curr, width, curr_span.first, curr_span.last,
                       band + (size_t)prev.n_rows * width, &curr);
        } else { /* a row whose warp reads more rows than the band holds: read it from L2, slowly */
            end = i0 + 1;
            prev.data = job->pass.prev;
            curr.data = job->pass.curr;
            prev.first_row = curr.first_row = 0;
            prev.n_rows = curr.n_rows = job->pass.kernel->config.height_px;
        }
        job->status[core] = tauhil_pass_sums_rows(&job->pass, &prev, &curr, i0, end, scratch, job->scratch_bytes,
                                                  part);
        if (job->status[core] != TAUHIL_OK)
            return;
        for (k = 0; k < TAUHIL_N_SUMS; k++)
            total[k] = tauhil_wrapping_add(total[k], (uint64_t)part[k]);
        i0 = end;
    }
}

/* How many cores the L1 budget feeds with a scratch each and room for a band of 3 rows. */
static int cores_that_fit(const tauhil_cluster *cluster, size_t warp_bytes, size_t scratch_bytes, int width)
{
    const size_t per_core = scratch_bytes + ALIGN8((size_t)8 * width);
    int cores = cluster->cores;
    while (cores > 1 && warp_bytes + (size_t)cores * per_core > cluster->l1_bytes)
        cores--;
    return warp_bytes + per_core <= cluster->l1_bytes ? cores : 0;
}

tauhil_status tauhil_cluster_run_pass(void *context, const tauhil_pass *pass, int64_t sums[TAUHIL_N_SUMS])
{
    static cluster_job job; /* in L2: the cores read only its pass and write their own sums */
    tauhil_cluster *cluster = (tauhil_cluster *)context;
    const size_t warp_bytes = pass->warp ? ALIGN8(sizeof(tauhil_warp)) : 0;
    int core, k;
    job.cluster = cluster;
    job.pass = *pass;
    job.scratch_bytes = ALIGN8(tauhil_pass_scratch_bytes(&pass->kernel->config));
    job.cores = cores_that_fit(cluster, warp_bytes, job.scratch_bytes, pass->kernel->config.width_px);
    if (!job.cores || job.cores > TAUHIL_CLUSTER_CORES)
        return TAUHIL_SCRATCH_TOO_SMALL;
    job.band_bytes = ALIGN8((cluster->l1_bytes - warp_bytes) / (size_t)job.cores - job.scratch_bytes) - 8u;
    if (pass->warp) {
        job.pass.warp = (tauhil_warp *)(void *)cluster->l1; /* the taps live in L1, where every core reads them */
        pi_cl_team_fork(job.cores, compute_taps, &job);
    }
    pi_cl_team_fork(job.cores, sum_rows, &job);
    for (k = 0; k < TAUHIL_N_SUMS; k++)
        sums[k] = 0;
    for (core = 0; core < job.cores; core++) {
        if (job.status[core] != TAUHIL_OK)
            return job.status[core];
        for (k = 0; k < TAUHIL_N_SUMS; k++)
            sums[k] = tauhil_wrapping_add(sums[k], (uint64_t)job.sums[core][k]);
    }
    return TAUHIL_OK;
}

typedef struct {
    tauhil_cluster *cluster;
    const tauhil_pass *pass;
    int64_t *sums;
    tauhil_status status;
} fc_request;

static void on_master(void *arg)
{
    fc_request *request = (fc_request *)arg;
    request->status = tauhil_cluster_run_pass(request->cluster, request->pass, request->sums);
}

tauhil_status tauhil_cluster_run_pass_from_fc(void *context, const tauhil_pass *pass, int64_t sums[TAUHIL_N_SUMS])
{
    tauhil_cluster *cluster = (tauhil_cluster *)context;
    struct pi_cluster_task task;
    fc_request request;
    request.cluster = cluster;
    request.pass = pass;
    request.sums = sums;
    request.status = TAUHIL_BAD_ARGUMENT;
    pi_cluster_task(&task, on_master, &request);
    task.stack_size = TAUHIL_CLUSTER_MASTER_STACK_BYTES;
    task.slave_stack_size = TAUHIL_CLUSTER_SLAVE_STACK_BYTES;
    if (pi_cluster_send_task_to_cl(cluster->device, &task) != 0)
        return TAUHIL_BAD_ARGUMENT;
    return request.status;
}
