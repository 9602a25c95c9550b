/*
 * The tauhil firmware on the AI-deck's GAP8 (docs/HARDWARE.md builds and flashes it).
 *
 * main hands over to PMSIS and FreeRTOS; start() opens the cluster, takes its L1, sets
 * up Bitcraze's CPX (the user's lib/cpx, GPL-3.0, linked at build time), enables
 * CPX_F_APP only (WIFI_CTRL is never enabled, so its notices are dropped and can never
 * stall CPX receive), and starts the receive task.  That task is the whole
 * application: each APP packet goes to the core (firmware/core/cpx_serve.c), and the
 * answers go back with cpxSendPacketBlocking (never cpxSendPacket(..., timeout), which
 * sends nothing upstream).  Each frame's passes run on the 8 cluster cores
 * (cluster.c).  Bitcraze's com.c pads every SPI transfer to a multiple of 4 bytes,
 * never 0.  Everything but these PMSIS and CPX calls is core code, tested on the host.
 *
 * Memory (L2, 512 KB): two frames of 324x244 (the camera's QVGA) and their byte map,
 * about 200 KB with the kernel's scratch, the warp's weight tables and the CPX packets;
 * TXQ_SIZE (Makefile) keeps lib/cpx's transmit queue at 8 packets, 8 KB, instead of its
 * 80 KB default.
 */
#include "pmsis.h"
#include "bsp/bsp.h"

#include "cluster.h"
#include "cpx_api.h"
#include "cpx_serve.h"

#ifndef TAUHIL_MAX_FRAME_BYTES
#define TAUHIL_MAX_FRAME_BYTES (324 * 244)
#endif
#define CAPABILITIES (TAUHIL_CAP_THESIS | TAUHIL_CAP_CENTERED | TAUHIL_CAP_REFINE | TAUHIL_CAP_SUMS \
                      | TAUHIL_CAP_CRTP_RESULTS | TAUHIL_CAP_DEROTATE | TAUHIL_CAP_TILTED_PLANE)
#define FC_HZ 250000000u

static uint64_t memory[TAUHIL_APP_MEMORY_WORDS(TAUHIL_MAX_FRAME_BYTES)];
static tauhil_app app;
static tauhil_cluster cluster;
static struct pi_device cluster_device;
static CPXPacket_t rx, tx[TAUHIL_MAX_REPLIES];

static uint32_t microseconds(void)
{
    return (uint32_t)pi_time_get_us();
}

static void receive_task(void *parameters)
{
    (void)parameters;
    tauhil_cpx_serve_forever(&app, &rx, tx);
}

static void start(void)
{
    tauhil_platform platform;
    pi_bsp_init();
    pi_freq_set(PI_FREQ_DOMAIN_FC, FC_HZ);
    tauhil_platform_init(&platform, "tauhil-gap8", memory, TAUHIL_MAX_FRAME_BYTES);
    if (tauhil_cluster_start(&cluster, &cluster_device, &platform))
        pmsis_exit(-1);
    platform.capabilities = CAPABILITIES;
    platform.compute_clock = microseconds;
    platform.entropy = microseconds; /* a timer read at the first HELLO */
    tauhil_app_init(&app, &platform);
    cpxInit();
    cpxEnableFunction(CPX_F_APP);
    /* The task decodes, assembles and runs the estimate's serial part: its deepest
     * message took 2,180 B of stack on RV32, refining with the IMU (bench/firmware.py); this
     * leaves room. */
    if (xTaskCreate(receive_task, "tauhil", configMINIMAL_STACK_SIZE * 8, NULL, tskIDLE_PRIORITY + 1, NULL)
        != pdPASS)
        pmsis_exit(-1);
}

int main(void)
{
    /* pmsis_kickoff takes its entry as a void *; ISO C has no cast from a function
     * pointer to one, so the pointer goes through a union. */
    union {
        void (*function)(void);
        void *pointer;
    } entry;
    entry.function = start;
    return pmsis_kickoff(entry.pointer);
}
