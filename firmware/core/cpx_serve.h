/*
 * The application behind the CPX API, the same on every platform: an APP packet for the
 * GAP8 goes to tauhil_app_handle, and its answers become CPX packets to send.  A RESULT
 * the host asked to receive over CRTP goes to the STM32, whose app forwards it to the
 * host on the CRTP app channel (docs/PROTOCOL.md §6); tauhil_stm32_forward is that
 * forwarding, for the platforms that play the STM32 too (host, RV32).
 */
#ifndef TAUHIL_CPX_SERVE_H
#define TAUHIL_CPX_SERVE_H

#include "app.h"
#include "cpx_api.h"

/* The packets to send in answer to `in` (at most TAUHIL_MAX_REPLIES); returns their number. */
int tauhil_cpx_serve(tauhil_app *app, const CPXPacket_t *in, CPXPacket_t out[TAUHIL_MAX_REPLIES]);

/* A device's application loop: receive each APP packet for the GAP8 and send its answers,
 * forever; rx and tx are the platform's storage (3 KB, more than a task's stack should
 * hold).  Inline, so that only a device's program calls the CPX API: the core's sources
 * call no CPX function, and the Python extension built from them has no CPX. */
static inline void tauhil_cpx_serve_forever(tauhil_app *app, CPXPacket_t *rx, CPXPacket_t tx[TAUHIL_MAX_REPLIES])
{
    for (;;) {
        int i, n;
        cpxReceivePacketBlocking(CPX_F_APP, rx);
        n = tauhil_cpx_serve(app, rx, tx);
        for (i = 0; i < n; i++)
            cpxSendPacketBlocking(&tx[i]);
    }
}

/* WIFI_CTRL data "32 01" (a client connected) or "32 00" (it left): 1, 0, or -1 for other data. */
int tauhil_wifi_client_notice(const CPXPacket_t *in);

/* What the STM32's app sends the host for an APP packet from the GAP8: CRTP, data = the
 * app-channel header byte (port 13, channel 2) then the payload.  Returns 0 when `in` is
 * not a GAP8-to-STM32 APP packet or would not fit one CRTP packet. */
int tauhil_stm32_forward(const CPXPacket_t *in, CPXPacket_t *out);

/* A route as cpxInitRoute sets one: version 0, the last packet.  The core calls no CPX
 * function; the host's and RV32's CPX implementations define cpxInitRoute with this. */
void tauhil_cpx_route(CPXTarget_t source, CPXTarget_t destination, CPXFunction_t function, CPXRouting_t *route);

/* CPX's 2-byte header on the wire (docs/PROTOCOL.md §1), for the host's and RV32's CPX
 * framings: byte 0 lastPacket, source and destination, byte 1 version and function. */
void tauhil_put_cpx_header(uint8_t *header, const CPXRouting_t *route);
void tauhil_get_cpx_header(const uint8_t *header, CPXRouting_t *route);

#endif /* TAUHIL_CPX_SERVE_H */
