/*
 * The PMSIS cluster, on this machine (see include/pmsis.h): the team's cores run one
 * after another, each seeing its own pi_core_id(); L1 is a 64 KB arena that refuses
 * what does not fit, as the deck's does; DMA copies at once.
 */
#include <string.h>

#include "pmsis.h"

static unsigned char l1_arena[TAUHIL_HOST_L1_BYTES];
static size_t l1_used;
static int current_core;

void pi_cluster_conf_init(struct pi_cluster_conf *conf) { conf->id = 0; }

void pi_open_from_conf(struct pi_device *device, void *conf)
{
    device->config = conf;
    device->data = 0;
}

int pi_cluster_open(struct pi_device *device)
{
    (void)device;
    l1_used = 0;
    return 0;
}

void pi_cluster_close(struct pi_device *device) { (void)device; }

/* This machine's clocks are its own: a frequency asked for is taken as set. */
int pi_freq_set(pi_freq_domain_e domain, uint32_t frequency_hz)
{
    (void)domain;
    (void)frequency_hz;
    return 0;
}

struct pi_cluster_task *pi_cluster_task(struct pi_cluster_task *task, void (*entry)(void *), void *arg)
{
    memset(task, 0, sizeof *task);
    task->entry = entry;
    task->arg = arg;
    return task;
}

int pi_cluster_send_task_to_cl(struct pi_device *device, struct pi_cluster_task *task)
{
    (void)device;
    current_core = 0; /* the master core runs the task */
    task->entry(task->arg);
    return 0;
}

void pi_cl_team_fork(int nb_cores, void (*entry)(void *), void *arg)
{
    const int master = current_core;
    int core;
    for (core = 0; core < nb_cores; core++) {
        current_core = core;
        entry(arg);
    }
    current_core = master;
}

int pi_core_id(void) { return current_core; }

int pi_cl_cluster_nb_cores(void) { return 8; }

void *pi_cl_l1_malloc(struct pi_device *device, uint32_t size)
{
    const size_t aligned = ((size_t)size + 7u) & ~(size_t)7u;
    void *chunk;
    (void)device;
    if (aligned > sizeof l1_arena - l1_used)
        return 0;
    chunk = l1_arena + l1_used;
    l1_used += aligned;
    return chunk;
}

void pi_cl_l1_free(struct pi_device *device, void *chunk, uint32_t size)
{
    const size_t aligned = ((size_t)size + 7u) & ~(size_t)7u;
    (void)device;
    if ((unsigned char *)chunk + aligned == l1_arena + l1_used) /* the last allocation: as a stack */
        l1_used -= aligned;
}

void pi_cl_dma_cmd(uintptr_t ext, uintptr_t loc, uint32_t size, pi_cl_dma_dir_e dir, pi_cl_dma_cmd_t *cmd)
{
    if (dir == PI_CL_DMA_DIR_EXT2LOC)
        memcpy((void *)loc, (const void *)ext, size);
    else
        memcpy((void *)ext, (const void *)loc, size);
    cmd->id = 0;
}

void pi_cl_dma_cmd_wait(pi_cl_dma_cmd_t *cmd) { (void)cmd; }
