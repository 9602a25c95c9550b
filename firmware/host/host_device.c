/*
 * The device that both host programs run: see host_device.h.
 */
#define _POSIX_C_SOURCE 200809L
#include "host_device.h"

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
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
static int stop_pipe[2] = {-1, -1};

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

int host_device_parse_seed(const char *text, long *seed_out)
{
    char *end;
    const long value = strtol(text, &end, 10);
    if (end == text || *end || value < 0 || value > 0xFFFFFFFFL)
        return -1;
    *seed_out = value;
    return 0;
}

static void on_signal(int sig)
{
    const char byte = 1;
    (void)sig;
    if (write(stop_pipe[1], &byte, 1) < 0) {
        /* nothing more a handler can do */
    }
}

int host_device_stop_pipe(void)
{
    struct sigaction action;
    if (pipe(stop_pipe) != 0)
        return -1;
    memset(&action, 0, sizeof action);
    action.sa_handler = on_signal;
    sigaction(SIGINT, &action, NULL);
    sigaction(SIGTERM, &action, NULL);
    return stop_pipe[0];
}
