/*
 * The device that both host programs run: see host_device.h.
 */
#define _POSIX_C_SOURCE 200809L
#include "host_device.h"

#include <stdio.h>
#include <time.h>
#include <unistd.h>

#include "cluster.h"
#include "cpx_serve.h"

#ifndef TAUHIL_MAX_FRAME_BYTES
#define TAUHIL_MAX_FRAME_BYTES (TAUHIL_MAX_SIDE_PX * TAUHIL_MAX_SIDE_PX)
#endif
#define CAPABILITIES (TAUHIL_CAP_THESIS | TAUHIL_CAP_CENTERED | TAUHIL_CAP_REFINE | TAUHIL_CAP_SUMS \
                      | TAUHIL_CAP_CRTP_RESULTS | TAUHIL_CAP_DEROTATE | TAUHIL_CAP_TILTED_PLANE)

static uint64_t memory[TAUHIL_APP_MEMORY_WORDS(TAUHIL_MAX_FRAME_BYTES)];
static tauhil_cluster cluster;
static struct pi_device cluster_device;
static CPXPacket_t rx, tx[TAUHIL_MAX_REPLIES];
static long seed = -1;

static uint32_t microseconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (uint32_t)((uint64_t)t.tv_sec * 1000000u + (uint64_t)t.tv_nsec / 1000u);
}

static uint32_t entropy(void)
{
    struct timespec t;
    if (seed >= 0)
        return (uint32_t)seed;
    clock_gettime(CLOCK_REALTIME, &t); /* a timer read at the first HELLO: differs across boots */
    return (uint32_t)t.tv_nsec ^ (uint32_t)t.tv_sec ^ ((uint32_t)getpid() << 16);
}

int host_device_init(tauhil_app *app, const char *program, long session_seed)
{
    tauhil_platform platform;
    seed = session_seed;
    tauhil_platform_init(&platform, "tauhil-host", memory, TAUHIL_MAX_FRAME_BYTES);
    /* The passes run as the GAP8 runs them: a cluster task each, over the PMSIS stubs. */
    if (tauhil_cluster_start(&cluster, &cluster_device, &platform)) {
        fprintf(stderr, "%s: cannot set up the cluster's L1\n", program);
        return 1;
    }
    platform.capabilities = CAPABILITIES;
    platform.compute_clock = microseconds;
    platform.entropy = entropy;
    tauhil_app_init(app, &platform);
    return 0;
}

void host_device_serve(tauhil_app *app)
{
    tauhil_cpx_serve_forever(app, &rx, tx);
}
