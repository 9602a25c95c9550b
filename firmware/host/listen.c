/*
 * The ESP32's listening socket: a numeric IPv4 or IPv6 address (port 0 picks a free
 * one), non-blocking, announced as "listening on tcp://HOST:PORT" on standard output.
 * getaddrinfo turns either family's address into the socket address bind takes, and
 * getnameinfo reads back the port bound.
 */
#define _POSIX_C_SOURCE 200809L
#include <fcntl.h>
#include <netdb.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "shim.h"

#define BACKLOG (2 + SHIM_MAX_QUEUED_CLIENTS)

/* A socket bound to host:port and listening, or -1. */
static int bound(const char *host, int port, int *v6)
{
    struct addrinfo hints, *found;
    char service[8];
    const int one = 1;
    int fd;
    memset(&hints, 0, sizeof hints);
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    hints.ai_flags = AI_NUMERICHOST | AI_NUMERICSERV | AI_PASSIVE;
    snprintf(service, sizeof service, "%d", port);
    if (getaddrinfo(host, service, &hints, &found) != 0)
        return -1;
    *v6 = found->ai_family == AF_INET6;
    fd = socket(found->ai_family, found->ai_socktype, found->ai_protocol);
    if (fd >= 0) {
        setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
        if (bind(fd, found->ai_addr, found->ai_addrlen) != 0 || listen(fd, BACKLOG) != 0) {
            close(fd);
            fd = -1;
        }
    }
    freeaddrinfo(found);
    return fd;
}

int shim_listen(const char *host, int port)
{
    struct sockaddr_storage address;
    socklen_t size = sizeof address;
    char bound_port[8] = "?";
    int v6, fd = bound(host, port, &v6);
    if (fd < 0)
        return -1;
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
    if (getsockname(fd, (struct sockaddr *)&address, &size) == 0)
        getnameinfo((struct sockaddr *)&address, size, NULL, 0, bound_port, sizeof bound_port, NI_NUMERICSERV);
    printf(v6 ? "listening on tcp://[%s]:%s\n" : "listening on tcp://%s:%s\n", host, bound_port);
    fflush(stdout);
    return fd;
}
