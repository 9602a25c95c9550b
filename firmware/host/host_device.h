/*
 * The device that both host programs run (main.c on TCP, pty_main.c on a pty): its
 * static storage sized for the largest frame INFO advertises, its clocks, the kernel's
 * cluster on the PMSIS stubs, and the CPX serve loop.  Only the transport differs.
 */
#ifndef TAUHIL_HOST_DEVICE_H
#define TAUHIL_HOST_DEVICE_H

#include "app.h"

/* Open the cluster and initialise ``app`` as "tauhil-host"; ``session_seed`` >= 0 fixes
 * the session ids HELLO draws (tests), else a timer is read.  0, or 1 after one line on
 * stderr naming ``program``. */
int host_device_init(tauhil_app *app, const char *program, long session_seed);

/* Receive APP packets from CPX, answer them, forever. */
void host_device_serve(tauhil_app *app);

/* --session-seed's value: 0 with *seed set, or -1 when text is not an integer in [0, 2^32). */
int host_device_parse_seed(const char *text, long *seed);

/* A pipe that SIGINT and SIGTERM write a byte to, so that the program's poll wakes for
 * them: its read end, or -1. */
int host_device_stop_pipe(void);

#endif
