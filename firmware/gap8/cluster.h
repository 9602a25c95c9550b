/*
 * The kernel's passes on the GAP8 cluster: rows split over the cores, each core's rows
 * brought into L1 in bands by DMA, and a refine pass's warp taps shared out too.  The
 * same code runs on this machine over firmware/host's PMSIS stubs.
 */
#ifndef TAUHIL_GAP8_CLUSTER_H
#define TAUHIL_GAP8_CLUSTER_H

#include <stddef.h>
#include <stdint.h>

#include "pmsis.h"
#include "app.h"

#define TAUHIL_CLUSTER_CORES 8
#define TAUHIL_CLUSTER_L1_BYTES (40 * 1024) /* of the 64 KB: the rest holds the cores' stacks */
#define TAUHIL_CLUSTER_HZ 175000000u /* the cluster's clock, which tauhil_cluster_start sets */

typedef struct {
    struct pi_device *device;
    uint8_t *l1;
    size_t l1_bytes;
    int cores;
} tauhil_cluster;

/* Take TAUHIL_CLUSTER_L1_BYTES of L1 from the opened cluster `device`; 0 on success. */
int tauhil_cluster_init(tauhil_cluster *cluster, struct pi_device *device);
/* Open cluster 0 at TAUHIL_CLUSTER_HZ, take its L1 (tauhil_cluster_init), and make it the
 * platform's pass runner from the fabric controller: the set-up of the GAP8's firmware,
 * and of the host's, which runs the same over the PMSIS stubs.  0, or -1 when the
 * cluster or its L1 cannot be had. */
int tauhil_cluster_start(tauhil_cluster *cluster, struct pi_device *device, tauhil_platform *platform);
/* A tauhil_pass_runner for code on the cluster's master core: context is a tauhil_cluster. */
tauhil_status tauhil_cluster_run_pass(void *context, const tauhil_pass *pass, int64_t sums[TAUHIL_N_SUMS]);
/* The same for code on the fabric controller: each pass goes to the cluster as a task
 * (pi_cluster_send_task_to_cl), whose master core forks it over the cores. */
tauhil_status tauhil_cluster_run_pass_from_fc(void *context, const tauhil_pass *pass, int64_t sums[TAUHIL_N_SUMS]);

#define TAUHIL_CLUSTER_MASTER_STACK_BYTES 2048 /* bench/firmware.py: one pass needs 892 B */
#define TAUHIL_CLUSTER_SLAVE_STACK_BYTES 1536 /* the same pass, with a third to spare */

#endif /* TAUHIL_GAP8_CLUSTER_H */
