/*
 * The tauhil firmware on this machine: the core application behind the CPX API, which
 * firmware/host/cpx_shim.c serves over loopback TCP as an AI-deck's ESP32 would, with
 * the kernel's passes on firmware/gap8/cluster.c over PMSIS stubs.
 *
 *   tauhil-device [--listen tcp://HOST:PORT] [--allow-remote] [--idle-timeout S]
 *                 [--stop-with-stdin] [--session-seed N]
 *
 * It prints "listening on tcp://HOST:PORT" once it serves (port 0 picks one), and a
 * "stopped: ..." line when SIGINT or SIGTERM (or, with --stop-with-stdin, the end of
 * standard input) stops it, within 0.5 s.  Bad arguments: one line on stderr, exit 2.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "cpx_serve.h"
#include "host_device.h"
#include "shim.h"

static tauhil_app app;
static CPXPacket_t wifi_rx;
static long session_seed = -1;
static uint32_t wifi_connects, wifi_disconnects;

static void *app_task(void *unused)
{
    (void)unused;
    host_device_serve(&app);
    return NULL;
}

static void *wifi_task(void *unused) /* drains WIFI_CTRL: an enabled function never drained stalls CPX */
{
    (void)unused;
    for (;;) {
        int notice;
        cpxReceivePacketBlocking(CPX_F_WIFI_CTRL, &wifi_rx);
        notice = tauhil_wifi_client_notice(&wifi_rx);
        if (notice == 1)
            wifi_connects++;
        else if (notice == 0)
            wifi_disconnects++;
    }
    return NULL;
}

static void usage(const char *why)
{
    fprintf(stderr, "tauhil-device: %s; usage: tauhil-device [--listen tcp://HOST:PORT] [--allow-remote] "
                    "[--idle-timeout S] [--stop-with-stdin] [--session-seed N]\n", why);
    exit(2);
}

/* tcp://HOST:PORT, HOST numeric (IPv6 in brackets); the host part is written into host. */
static void parse_listen(const char *url, char *host, size_t host_bytes, int *port, int allow_remote)
{
    const char *rest, *colon;
    char *end;
    long value;
    size_t n;
    if (strncmp(url, "tcp://", 6) != 0)
        usage("--listen must be tcp://HOST:PORT");
    rest = url + 6;
    if (*rest == '[') {
        const char *close = strchr(rest, ']');
        if (!close || close[1] != ':')
            usage("--listen: an IPv6 address goes in brackets, tcp://[::1]:PORT");
        n = (size_t)(close - rest - 1);
        colon = close + 1;
        rest++;
    } else {
        colon = strrchr(rest, ':');
        if (!colon)
            usage("--listen must be tcp://HOST:PORT");
        n = (size_t)(colon - rest);
    }
    if (n == 0 || n >= host_bytes)
        usage("--listen: bad host");
    memcpy(host, rest, n);
    host[n] = '\0';
    if (strcmp(host, "localhost") == 0)
        strcpy(host, "127.0.0.1");
    errno = 0;
    value = strtol(colon + 1, &end, 10);
    if (errno || *end || end == colon + 1 || value < 0 || value > 65535)
        usage("--listen: the port must be 0..65535");
    *port = (int)value;
    if (!allow_remote && strcmp(host, "127.0.0.1") != 0 && strcmp(host, "::1") != 0)
        usage("--listen: the device binds to loopback only; pass --allow-remote");
}

static double parse_seconds(const char *text)
{
    char *end;
    const double value = strtod(text, &end);
    if (*end || end == text || !(value >= 0.05 && value <= 3600.0))
        usage("--idle-timeout must be seconds in [0.05, 3600]");
    return value;
}

static void parse(int argc, char **argv, shim_options *options, int *stop_with_stdin)
{
    static char host[64] = "127.0.0.1";
    const char *listen = "tcp://127.0.0.1:5000";
    int i, allow_remote = 0;
    options->host = host;
    options->port = 5000;
    options->idle_timeout_s = 3.0;
    for (i = 1; i < argc; i++) {
        const int has_value = i + 1 < argc;
        if (strcmp(argv[i], "--allow-remote") == 0)
            allow_remote = 1;
        else if (strcmp(argv[i], "--stop-with-stdin") == 0)
            *stop_with_stdin = 1;
        else if (strcmp(argv[i], "--listen") == 0 && has_value)
            listen = argv[++i];
        else if ((strcmp(argv[i], "--idle-timeout") == 0 || strcmp(argv[i], "--idle-timeout-s") == 0) && has_value)
            options->idle_timeout_s = parse_seconds(argv[++i]);
        else if (strcmp(argv[i], "--session-seed") == 0 && has_value) {
            if (host_device_parse_seed(argv[++i], &session_seed))
                usage("--session-seed must be an integer in [0, 2^32)");
        } else
            usage("unknown or incomplete option");
    }
    parse_listen(listen, host, sizeof host, &options->port, allow_remote);
}

/* Until SIGINT or SIGTERM (a byte on stop_fd), or, with stop_with_stdin, the end of standard input. */
static void wait_for_stop(int stop_fd, int stop_with_stdin)
{
    struct pollfd fds[2];
    char sink[256];
    fds[0].fd = stop_fd;
    fds[0].events = POLLIN;
    fds[1].fd = stop_with_stdin ? STDIN_FILENO : -1;
    fds[1].events = POLLIN;
    for (;;) {
        if (poll(fds, 2, -1) < 0) {
            if (errno == EINTR)
                continue; /* a signal: its byte is in the pipe now */
            return;
        }
        if (fds[0].revents & POLLIN)
            return;
        if (fds[1].revents & (POLLIN | POLLHUP)) {
            const ssize_t n = read(STDIN_FILENO, sink, sizeof sink);
            if (n <= 0)
                return; /* the owner closed our standard input */
        }
    }
}

int main(int argc, char **argv)
{
    shim_options options;
    shim_counters counts;
    pthread_t app_thread, wifi_thread;
    int stop_fd, stop_with_stdin = 0;
    parse(argc, argv, &options, &stop_with_stdin);
    stop_fd = host_device_stop_pipe();
    if (stop_fd < 0)
        return 1;
    signal(SIGPIPE, SIG_IGN);
    if (host_device_init(&app, "tauhil-device", session_seed))
        return 1;
    shim_configure(&options);
    cpxInit();
    cpxEnableFunction(CPX_F_APP);
    cpxEnableFunction(CPX_F_WIFI_CTRL);
    if (pthread_create(&app_thread, NULL, app_task, NULL) || pthread_create(&wifi_thread, NULL, wifi_task, NULL))
        return 1;
    wait_for_stop(stop_fd, stop_with_stdin);
    esp32_stop();
    counts = esp32_counters();
    printf("stopped: connections %u, refused %u, busy answers %u, dropped idle %u, dropped not reading %u, "
           "broken streams %u, packets dropped %u, stray answers %u, wifi notices %u/%u, sessions %u, "
           "frames computed %u\n", counts.connections, counts.refused, counts.busy_answers, counts.dropped_idle,
           counts.dropped_not_reading, counts.broken_streams, counts.dropped_packets, counts.stray_answers,
           wifi_connects, wifi_disconnects, app.sessions_started, app.frames_computed);
    fflush(stdout);
    _exit(0); /* the application's thread is blocked in CPX receive: end without waiting for it */
}
