/*
 * The tauhil firmware on this machine over a pty: the core application behind the CPX
 * API of rv32/cpx_uart.c (the UART framing with FF 00 flow control of docs/PROTOCOL.md
 * §1 and §5, as the RV32 build speaks it), on a pseudo-terminal (pty_uart.c), with the
 * kernel's passes on firmware/gap8/cluster.c over PMSIS stubs.  One thread.
 *
 *   tauhil-device-pty [--listen pty] [--stop-with-stdin] [--session-seed N]
 *
 * It prints "pty PATH" once it serves (a host opens PATH: serial://PATH), and a
 * "stopped: ..." line when SIGINT or SIGTERM (or, with --stop-with-stdin, the end of
 * standard input) stops it.  The UART's idle limit is cpx_uart.c's 3 s.  Bad arguments:
 * one line on stderr, exit 2.
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "cpx_api.h"
#include "host_device.h"
#include "pty_uart.h"

static tauhil_app app;
static long session_seed = -1;

static void on_stop(void)
{
    printf("stopped: sessions %u, frames computed %u\n", app.sessions_started, app.frames_computed);
    fflush(stdout);
    _exit(0);
}

static void usage(const char *why)
{
    fprintf(stderr, "tauhil-device-pty: %s; usage: tauhil-device-pty [--listen pty] [--stop-with-stdin] "
                    "[--session-seed N]\n", why);
    exit(2);
}

static void parse(int argc, char **argv, int *stop_with_stdin)
{
    int i;
    for (i = 1; i < argc; i++) {
        const int has_value = i + 1 < argc;
        if (strcmp(argv[i], "--stop-with-stdin") == 0)
            *stop_with_stdin = 1;
        else if (strcmp(argv[i], "--listen") == 0 && has_value) {
            if (strcmp(argv[++i], "pty") != 0)
                usage("--listen must be pty (tauhil-device serves TCP)");
        } else if (strcmp(argv[i], "--session-seed") == 0 && has_value) {
            if (host_device_parse_seed(argv[++i], &session_seed))
                usage("--session-seed must be an integer in [0, 2^32)");
        } else
            usage("unknown or incomplete option");
    }
}

int main(int argc, char **argv)
{
    const char *path;
    int stop_fd, stop_with_stdin = 0;
    parse(argc, argv, &stop_with_stdin);
    stop_fd = host_device_stop_pipe();
    if (stop_fd < 0)
        return 1;
    if (host_device_init(&app, "tauhil-device-pty", session_seed))
        return 1;
    path = pty_uart_open(stop_fd, stop_with_stdin, on_stop);
    if (path == NULL) {
        fprintf(stderr, "tauhil-device-pty: cannot open a pseudo-terminal\n");
        return 1;
    }
    printf("pty %s\n", path);
    fflush(stdout);
    cpxInit();
    cpxEnableFunction(CPX_F_APP);
    host_device_serve(&app);
}
