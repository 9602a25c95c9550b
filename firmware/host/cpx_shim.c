/*
 * The CPX API on this machine (core/cpx_api.h), as Bitcraze's lib/cpx behaves on the GAP8:
 * each enabled function has a 2-packet queue, receiving blocks until a packet comes,
 * and packets for functions never enabled are dropped.  When a queue is full the ESP32
 * thread stops reading that client (TCP pushes back), as cpx.c's receive task blocks.
 *
 * Taking a packet refills the queue from the ESP32's inbox in the caller's thread, and
 * sends are written from the caller's thread too, so that a frame's packets cost no
 * thread switch each: the ESP32's thread is woken only when it stopped reading, or for
 * bytes the socket did not take.  (Waking it for every packet, as this shim once did,
 * cost 58 thread switches per 160x160 frame in lockstep, and halved the frame rate.)
 *
 * Sends go to the client whose APP packet was received last, through the ESP32's
 * outbox; a GAP8-to-STM32 APP packet (a RESULT asked for over CRTP) is forwarded as
 * the STM32's app would, to the host as CRTP.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cpx_serve.h"
#include "shim.h"

typedef struct {
    int enabled, head, count;
    CPXPacket_t slots[SHIM_QUEUE_SLOTS];
    uint32_t clients[SHIM_QUEUE_SLOTS];
    pthread_cond_t arrived;
} function_queue;

pthread_mutex_t shim_lock = PTHREAD_MUTEX_INITIALIZER;
static function_queue queues[CPX_F_LAST];
static uint32_t app_client; /* the client whose APP packet the application is answering */
static shim_options options = {"127.0.0.1", 5000, 3.0};

void shim_configure(const shim_options *given)
{
    options = *given;
}

void cpxInit(void)
{
    int f;
    for (f = 0; f < CPX_F_LAST; f++)
        pthread_cond_init(&queues[f].arrived, NULL);
    if (esp32_start(&options) != 0) {
        fprintf(stderr, "tauhil-device: cannot listen on tcp://%s:%d\n", options.host, options.port);
        exit(2);
    }
}

void cpxEnableFunction(CPXFunction_t function)
{
    if (function <= 0 || function >= CPX_F_LAST)
        return;
    pthread_mutex_lock(&shim_lock);
    queues[function].enabled = 1;
    pthread_mutex_unlock(&shim_lock);
}

int shim_queue_enabled(CPXFunction_t function)
{
    return function > 0 && function < CPX_F_LAST && queues[function].enabled;
}

int shim_queue_has_room(CPXFunction_t function)
{
    return shim_queue_enabled(function) && queues[function].count < SHIM_QUEUE_SLOTS;
}

int shim_queue_push(CPXFunction_t function, const CPXPacket_t *packet, uint32_t client)
{
    function_queue *q;
    int slot;
    if (!shim_queue_has_room(function))
        return 0;
    q = &queues[function];
    slot = (q->head + q->count) % SHIM_QUEUE_SLOTS;
    q->slots[slot] = *packet;
    q->clients[slot] = client;
    q->count++;
    pthread_cond_signal(&q->arrived);
    return 1;
}

void cpxReceivePacketBlocking(CPXFunction_t function, CPXPacket_t *packet)
{
    function_queue *q = &queues[function];
    int wake;
    pthread_mutex_lock(&shim_lock);
    while (q->count == 0)
        pthread_cond_wait(&q->arrived, &shim_lock);
    *packet = q->slots[q->head];
    if (function == CPX_F_APP)
        app_client = q->clients[q->head];
    q->head = (q->head + 1) % SHIM_QUEUE_SLOTS;
    q->count--;
    wake = esp32_refill(); /* the slot just freed takes the next packet the ESP32 holds back */
    pthread_mutex_unlock(&shim_lock);
    if (wake)
        esp32_wake(); /* it stopped reading for want of room, or has bytes to send */
}

/* The TCP framing: <H length = 2 + data>, the 2-byte header, the data. */
static size_t frame_tcp(const CPXPacket_t *packet, uint8_t *out)
{
    const size_t length = 2u + packet->dataLength;
    out[0] = (uint8_t)length;
    out[1] = (uint8_t)(length >> 8);
    tauhil_put_cpx_header(out + 2, &packet->route);
    memcpy(out + 4, packet->data, packet->dataLength);
    return 2u + length;
}

void cpxSendPacketBlocking(const CPXPacket_t *packet)
{
    static uint8_t bytes[MTU + 2];
    CPXPacket_t forwarded;
    const CPXPacket_t *wire = packet;
    uint32_t client;
    int wake;
    if (packet->dataLength > MTU - CPX_HEADER_SIZE)
        return;
    if (packet->route.destination == CPX_T_STM32) {
        if (!tauhil_stm32_forward(packet, &forwarded))
            return; /* only the app channel's results go on from the STM32 */
        wire = &forwarded;
    } else if (packet->route.destination != CPX_T_WIFI_HOST) {
        return;
    }
    pthread_mutex_lock(&shim_lock);
    client = app_client;
    wake = esp32_send(client, bytes, frame_tcp(wire, bytes));
    pthread_mutex_unlock(&shim_lock);
    if (wake)
        esp32_wake();
}

void cpxInitRoute(const CPXTarget_t source, const CPXTarget_t destination, const CPXFunction_t function,
                  CPXRouting_t *route)
{
    tauhil_cpx_route(source, destination, function, route);
}
