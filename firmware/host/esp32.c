/*
 * The ESP32's part on this machine: a TCP server by docs/PROTOCOL.md §5.  One client
 * holds the device; up to 8 more wait, and a waiting client's HELLO hears ERROR BUSY
 * with the holder's idle time; a client that completes no packet for the idle limit is
 * dropped; sockets never block, and a client whose unread answers pass 256 KB is
 * dropped; the loop wakes at least every 0.1 s.  The GAP8 hears WIFI_CTRL "32 01" and
 * "32 00" when a holder comes and goes, as from Bitcraze's ESP32.
 *
 * At about 360 lines it is longer than most files here: it is one poll loop and the
 * client table it serves, and the rules above (the holder, the queue, the idle limit,
 * the back-pressure) act on the same table, so they read best together.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <stdio.h>
#include <stddef.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "cpx_serve.h"
#include "protocol.h"
#include "shim.h"

#define MAX_CLIENTS (1 + SHIM_MAX_QUEUED_CLIENTS)
/* A whole 160x160 frame's 27 packets fit one read; the GAP8's queues refill from here
 * in the application's own thread (esp32_refill), so packets cross no thread per packet. */
#define INBOX_BYTES (64 * 1024)

typedef struct {
    int fd;
    uint32_t id;
    short revents;
    int closing, overflowed;
    double last_packet_s; /* when a whole packet last arrived: the idle clock */
    size_t in_start, in_length, out_length; /* in[in_start..in_length) is still to decode */
    uint8_t in[INBOX_BYTES];
    uint8_t out[SHIM_OUTBOX_BYTES]; /* last: accept_client clears all before it */
} client;

static client clients[MAX_CLIENTS]; /* clients[0] holds the device */
static int n_clients, listener = -1, wake_pipe[2] = {-1, -1};
static volatile int stopping;
static uint32_t next_id = 1;
static shim_options opts;
static shim_counters counters;
static pthread_t thread;

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

shim_counters esp32_counters(void) { return counters; }

void esp32_wake(void)
{
    const char byte = 1;
    if (wake_pipe[1] >= 0 && write(wake_pipe[1], &byte, 1) < 0 && errno != EAGAIN)
        perror("tauhil-device: wake");
}

/* Write what the outbox holds, as far as the socket takes it now; 0 if the socket failed. */
static int flush_outbox(client *c)
{
    const ssize_t sent = send(c->fd, c->out, c->out_length, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (sent < 0)
        return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    memmove(c->out, c->out + sent, c->out_length - (size_t)sent);
    c->out_length -= (size_t)sent;
    return 1;
}

/* Called with shim_lock held.  The answer goes out from the caller's thread when the
 * socket takes it (the ESP32's thread is woken only for what is left, or a failure). */
int esp32_send(uint32_t id, const uint8_t *bytes, size_t n)
{
    int i;
    for (i = 0; i < n_clients; i++) {
        client *c = &clients[i];
        if (c->id != id)
            continue;
        if (i != 0) { /* a client that lost the device does not hear its answers */
            counters.stray_answers++;
            return 0;
        }
        if (c->out_length + n > sizeof c->out) {
            c->overflowed = 1;
            return 1;
        }
        memcpy(c->out + c->out_length, bytes, n);
        c->out_length += n;
        return !flush_outbox(c) || c->out_length != 0;
    }
    counters.stray_answers++;
    return 0;
}

static void queue_bytes(client *c, const uint8_t *bytes, size_t n)
{
    if (c->out_length + n > sizeof c->out)
        c->overflowed = 1;
    else {
        memcpy(c->out + c->out_length, bytes, n);
        c->out_length += n;
    }
}

/* An APP message from the GAP8 to this client, framed for TCP. */
static void queue_message(client *c, const uint8_t *message, size_t n)
{
    uint8_t bytes[4 + TAUHIL_MAX_REPLY_BYTES];
    bytes[0] = (uint8_t)(n + 2);
    bytes[1] = (uint8_t)((n + 2) >> 8);
    bytes[2] = (uint8_t)((1 << 6) | (CPX_T_GAP8 << 3) | CPX_T_WIFI_HOST);
    bytes[3] = CPX_F_APP;
    memcpy(bytes + 4, message, n);
    queue_bytes(c, bytes, 4 + n);
}

static void notify_gap8(int connected)
{
    CPXPacket_t notice;
    memset(&notice, 0, sizeof notice);
    notice.route.destination = CPX_T_GAP8;
    notice.route.source = CPX_T_ESP32;
    notice.route.function = CPX_F_WIFI_CTRL;
    notice.route.lastPacket = true;
    notice.data[0] = 0x32;
    notice.data[1] = (uint8_t)(connected ? 1 : 0);
    notice.dataLength = 2;
    if (!shim_queue_push(CPX_F_WIFI_CTRL, &notice, 0))
        counters.dropped_packets++; /* WIFI_CTRL never enabled (or not drained): dropped */
}

static void drop(int index, const char *why)
{
    int i;
    (void)why;
    close(clients[index].fd);
    for (i = index; i + 1 < n_clients; i++)
        clients[i] = clients[i + 1];
    n_clients--;
    if (index == 0) {
        notify_gap8(0);
        if (n_clients) { /* the longest-waiting client takes the device, afresh */
            clients[0].in_start = clients[0].in_length = 0;
            clients[0].last_packet_s = now_s();
            notify_gap8(1);
        }
    }
}

static void answer_busy(client *c, double holder_idle_s)
{
    uint8_t message[TAUHIL_MAX_REPLY_BYTES];
    char text[TAUHIL_MAX_ERROR_TEXT_BYTES + 1];
    const int n = snprintf(text, sizeof text, "queued: the device is held by another client, idle %.1f s "
                           "(idle limit %.1f s)", holder_idle_s, opts.idle_timeout_s);
    queue_message(c, message, tauhil_encode_error(message, TAUHIL_ERR_BUSY, 0, (const uint8_t *)text,
                                                  n < 0 ? 0 : (size_t)n));
    counters.busy_answers++;
}

/* Decode the complete packets in a client's inbox.  Returns 0 when the stream broke. */
static int take_packets(int index, double now)
{
    client *c = &clients[index];
    size_t at = c->in_start;
    int ok = 1;
    while (c->in_length - at >= 2) {
        const size_t length = (size_t)c->in[at] | ((size_t)c->in[at + 1] << 8);
        CPXPacket_t packet;
        if (length < 2 || length > MTU) {
            uint8_t message[TAUHIL_MAX_REPLY_BYTES];
            static const char why[] = "bad CPX length; closing the connection";
            queue_message(c, message, tauhil_encode_error(message, TAUHIL_ERR_MALFORMED, 0, (const uint8_t *)why,
                                                          sizeof why - 1));
            counters.broken_streams++;
            c->closing = 1;
            at = c->in_length;
            ok = 0;
            break;
        }
        if (c->in_length - at < 2 + length)
            break;
        tauhil_get_cpx_header(c->in + at + 2, &packet.route);
        packet.dataLength = (uint16_t)(length - 2);
        if (index == 0 && packet.route.destination == CPX_T_GAP8 && shim_queue_enabled(packet.route.function)
            && !shim_queue_has_room(packet.route.function)) {
            c->last_packet_s = now; /* the GAP8's queue is full: the rest waits in the inbox, as cpx.c's */
            break;                  /* receive task would; the client is not idle meanwhile */
        }
        memcpy(packet.data, c->in + at + 4, packet.dataLength);
        at += 2 + length;
        c->last_packet_s = now;
        if (index != 0) {
            if (packet.route.function == CPX_F_APP && packet.dataLength && packet.data[0] == TAUHIL_MSG_HELLO)
                answer_busy(c, now - clients[0].last_packet_s);
        } else if (packet.route.destination != CPX_T_GAP8 || packet.route.version != CPX_VERSION
                   || !shim_queue_push(packet.route.function, &packet, c->id)) {
            counters.dropped_packets++; /* for the STM32 (none here), or a function never enabled */
        }
    }
    c->in_start = at; /* no copy per packet: the inbox is compacted once per read (inbox_room) */
    if (c->in_start == c->in_length)
        c->in_start = c->in_length = 0;
    return ok;
}

/* Called with shim_lock held, from the application's thread once it took a packet:
 * decode what the holder's inbox still holds into the GAP8's queues, as cpx.c's receive
 * task would.  Returns 1 when the ESP32's thread must run: its inbox was full (it stopped
 * reading), or there is something to send or close. */
int esp32_refill(void)
{
    client *c = &clients[0];
    int was_full;
    if (n_clients == 0 || c->closing)
        return 0;
    was_full = c->in_length - c->in_start == sizeof c->in;
    if (!take_packets(0, now_s()))
        c->in_start = c->in_length = 0;
    return was_full || c->closing || c->out_length != 0;
}

/* Move what is still to decode to the front of the inbox; returns the room after it. */
static size_t inbox_room(client *c)
{
    if (c->in_start) {
        memmove(c->in, c->in + c->in_start, c->in_length - c->in_start);
        c->in_length -= c->in_start;
        c->in_start = 0;
    }
    return sizeof c->in - c->in_length;
}

static void accept_client(double now)
{
    const int fd = accept(listener, NULL, NULL);
    const int one = 1, send_buffer = 64 * 1024; /* an ESP32 buffers little: a non-reader shows at once */
    if (fd < 0)
        return;
    counters.connections++;
    if (n_clients >= MAX_CLIENTS) {
        counters.refused++;
        close(fd);
        return;
    }
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &send_buffer, sizeof send_buffer);
    memset(&clients[n_clients], 0, offsetof(client, out));
    clients[n_clients].fd = fd;
    clients[n_clients].id = next_id++;
    clients[n_clients].last_packet_s = now;
    if (++n_clients == 1)
        notify_gap8(1);
}

/* Read, decode, write, and drop what must go; returns 0 if the client was dropped. */
static int serve_client(int i, double now)
{
    client *c = &clients[i];
    if ((c->revents & (POLLIN | POLLHUP | POLLERR)) && c->in_length - c->in_start < sizeof c->in) {
        const size_t room = inbox_room(c);
        const ssize_t got = recv(c->fd, c->in + c->in_length, room, MSG_DONTWAIT);
        if (got == 0 || (got < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
            drop(i, "left");
            return 0;
        }
        if (got > 0)
            c->in_length += (size_t)got;
    }
    if (!c->closing && !take_packets(i, now))
        c->in_start = c->in_length = 0;
    if (c->out_length && !flush_outbox(c)) {
        drop(i, "send failed");
        return 0;
    }
    if (c->overflowed) {
        counters.dropped_not_reading++;
        drop(i, "does not read its answers");
    } else if (c->closing && !c->out_length) {
        drop(i, "closed by the device");
    } else if (now - c->last_packet_s > opts.idle_timeout_s) {
        counters.dropped_idle++;
        drop(i, "idle");
    } else {
        return 1;
    }
    return 0;
}

static void step(void)
{
    struct pollfd fds[2 + MAX_CLIENTS];
    int i, n;
    double now;
    char sink[64];
    fds[0].fd = listener;
    fds[0].events = POLLIN;
    fds[1].fd = wake_pipe[0];
    fds[1].events = POLLIN;
    pthread_mutex_lock(&shim_lock);
    for (i = 0; i < n_clients; i++) {
        fds[2 + i].fd = clients[i].fd;
        fds[2 + i].events = (short)((clients[i].in_length - clients[i].in_start < sizeof clients[i].in ? POLLIN : 0)
                                    | (clients[i].out_length ? POLLOUT : 0));
    }
    n = n_clients;
    pthread_mutex_unlock(&shim_lock);
    if (poll(fds, (nfds_t)(2 + n), (int)(SHIM_WAKE_S * 1000)) < 0 && errno != EINTR)
        return;
    if (fds[1].revents & POLLIN)
        while (read(wake_pipe[0], sink, sizeof sink) > 0)
            ;
    now = now_s();
    pthread_mutex_lock(&shim_lock);
    for (i = 0; i < n; i++)
        clients[i].revents = fds[2 + i].revents;
    if (fds[0].revents & POLLIN)
        accept_client(now);
    for (i = 0; i < n_clients;)
        i += serve_client(i, now);
    pthread_mutex_unlock(&shim_lock);
}

static void *serve(void *unused)
{
    (void)unused;
    while (!stopping)
        step();
    pthread_mutex_lock(&shim_lock);
    while (n_clients)
        drop(0, "stopping");
    pthread_mutex_unlock(&shim_lock);
    close(listener);
    return NULL;
}

int esp32_start(const shim_options *options)
{
    opts = *options;
    if (pipe(wake_pipe) != 0)
        return -1;
    fcntl(wake_pipe[0], F_SETFL, fcntl(wake_pipe[0], F_GETFL) | O_NONBLOCK);
    fcntl(wake_pipe[1], F_SETFL, fcntl(wake_pipe[1], F_GETFL) | O_NONBLOCK);
    listener = shim_listen(opts.host, opts.port);
    if (listener < 0)
        return -1;
    return pthread_create(&thread, NULL, serve, NULL) == 0 ? 0 : -1;
}

void esp32_stop(void)
{
    stopping = 1;
    esp32_wake();
    pthread_join(thread, NULL);
}
