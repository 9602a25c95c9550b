/*
 * The tauhil firmware on QEMU's RISC-V virt machine: the core application behind the
 * CPX API, which cpx_uart.c speaks over the 16550 UART (QEMU's -serial exposes it as a
 * TCP socket: the qemu:// device URL, hil/qemu.py).  One core runs the kernel; RESULT's
 * compute field counts the instructions the frame took (minstret, exact under QEMU's
 * -icount shift=0), and says so with RESULT flag bit 4.
 *
 * Buffers: two frames of RV32_MAX_FRAME_BYTES (324x244, the camera's QVGA frame, by
 * default) and their byte map, all within the 512 KB RAM of firmware/rv32/link.ld.
 */
#include "cpx_serve.h"
#include "rv32.h"

#ifndef TAUHIL_MAX_FRAME_BYTES
#define TAUHIL_MAX_FRAME_BYTES (324 * 244)
#endif
#define CAPABILITIES (TAUHIL_CAP_THESIS | TAUHIL_CAP_CENTERED | TAUHIL_CAP_REFINE | TAUHIL_CAP_SUMS \
                      | TAUHIL_CAP_CRTP_RESULTS | TAUHIL_CAP_COUNTS_INSTRUCTIONS \
                      | TAUHIL_CAP_DEROTATE | TAUHIL_CAP_TILTED_PLANE)

static uint64_t memory[TAUHIL_APP_MEMORY_WORDS(TAUHIL_MAX_FRAME_BYTES)];
static tauhil_app app;
static CPXPacket_t rx, tx[TAUHIL_MAX_REPLIES];

static uint32_t instructions(void)
{
    return (uint32_t)rv32_instructions();
}

static uint32_t timer(void)
{
    return (uint32_t)rv32_time_us(); /* read at the first HELLO: where session ids start */
}

int main(void)
{
    tauhil_platform platform;
    tauhil_platform_init(&platform, "tauhil-rv32", memory, TAUHIL_MAX_FRAME_BYTES);
    platform.capabilities = CAPABILITIES;
    platform.compute_clock = instructions;
    platform.compute_counts_instructions = 1;
    platform.entropy = timer;
    tauhil_app_init(&app, &platform);
    cpxInit();
    cpxEnableFunction(CPX_F_APP);
    tauhil_cpx_serve_forever(&app, &rx, tx);
    return 0; /* not reached: the application serves until QEMU stops */
}
