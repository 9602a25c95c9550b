/*
 * The CPX API over the virt machine's 16550 UART, in CPX UART framing with its flow
 * control (docs/PROTOCOL.md §1 and §5), for a single-threaded firmware:
 *
 *   0xFF, length (header + data, 2..100), header, data, XOR of every byte before.
 *   The receiver answers FF 00 for each packet it takes (and for one with a bad
 *   checksum, which it discards); a sender waits for FF 00 before its next packet.
 *   Until the host echoes it, the device sends FF 00 every 100 ms.
 *
 * cpxReceivePacketBlocking services the UART (bytes in, acks and queued packets out,
 * the beacon, the idle reset) until a packet of that function arrives.  At most 64
 * packets wait for the host's FF 00; more, or a host silent for the idle limit, reset
 * the link (outbox cleared, beacon again); the application's session survives.
 * Packets the GAP8 sends the STM32 (RESULTs asked for over CRTP) go to the host as the
 * STM32 forwards them, on the CRTP app channel.
 */
#include "cpx_serve.h"
#include "rv32.h"

#define UART_START 0xFF
#define UART_MTU 100
#define OUTBOX_PACKETS 64
#define FRAME_BYTES (UART_MTU + 3)
#define BEACON_US 100000u
#define IDLE_RESET_US 3000000u

typedef struct {
    uint8_t bytes[FRAME_BYTES];
    uint8_t length;
} uart_frame;

static uint8_t inbox[2 * FRAME_BYTES];
static int inbox_length;
static uart_frame outbox[OUTBOX_PACKETS];
static int out_head, out_count;
static int in_sync, host_ready = 1, enabled[CPX_F_LAST];
static uint64_t last_beacon_us, last_packet_us;

static void write_bytes(const uint8_t *bytes, int n)
{
    int i;
    for (i = 0; i < n; i++)
        rv32_uart_write(bytes[i]);
}

static void ack(void)
{
    static const uint8_t flow[2] = {UART_START, 0x00};
    write_bytes(flow, 2);
}

static void reset_link(void)
{
    out_head = out_count = 0;
    in_sync = 0;
    host_ready = 1;
}

static void flush(void)
{
    while (out_count && in_sync && host_ready) {
        write_bytes(outbox[out_head].bytes, outbox[out_head].length);
        out_head = (out_head + 1) % OUTBOX_PACKETS;
        out_count--;
        host_ready = 0;
    }
}

static void on_ack(void)
{
    if (in_sync && host_ready && !out_count)
        ack(); /* an FF 00 we did not wait for: a host (re)starting its sync */
    in_sync = host_ready = 1;
}

/* Take one frame from the inbox, if a whole one is there: 1 and the packet, or 0. */
static int take_frame(CPXPacket_t *packet, int *got_packet)
{
    int length, i;
    uint8_t check = 0;
    *got_packet = 0;
    while (inbox_length && inbox[0] != UART_START) { /* garbage: resynchronise on 0xFF */
        for (i = 1; i < inbox_length; i++)
            inbox[i - 1] = inbox[i];
        inbox_length--;
    }
    if (inbox_length < 2)
        return 0;
    length = inbox[1];
    if (length == 0) {
        on_ack();
    } else if (length < CPX_HEADER_SIZE || length > UART_MTU) {
        length = -2; /* not a length: drop the 0xFF */
    } else if (inbox_length < length + 3) {
        return 0;
    } else {
        for (i = 0; i < length + 2; i++)
            check ^= inbox[i];
        if (check != inbox[length + 2]) {
            ack(); /* as Bitcraze's receivers do, so the sender goes on */
            length = -2;
        } else {
            ack();
            in_sync = 1;
            tauhil_get_cpx_header(inbox + 2, &packet->route);
            packet->dataLength = (uint16_t)(length - CPX_HEADER_SIZE);
            for (i = 0; i < packet->dataLength; i++)
                packet->data[i] = inbox[4 + i];
            *got_packet = 1;
            length += 1; /* and the checksum */
        }
    }
    length = length < 0 ? 1 : length + 2; /* bytes to consume */
    for (i = length; i < inbox_length; i++)
        inbox[i - length] = inbox[i];
    inbox_length -= length;
    last_packet_us = rv32_time_us();
    return 1;
}

/* Sleep until a byte comes, or the beacon or the idle reset is due. */
static void wait_for_work(void)
{
    uint64_t deadline = last_packet_us + IDLE_RESET_US;
    if (!in_sync && last_beacon_us + BEACON_US < deadline)
        deadline = last_beacon_us + BEACON_US;
    rv32_wait(deadline);
}

/* Bytes in, frames decoded, acks and queued packets out; 1 when `packet` was filled. */
static int service(CPXPacket_t *packet)
{
    const uint64_t now = rv32_time_us();
    int byte, got = 0;
    while (inbox_length < (int)sizeof inbox && (byte = rv32_uart_read()) >= 0)
        inbox[inbox_length++] = (uint8_t)byte;
    while (!got && take_frame(packet, &got))
        ;
    if (!in_sync && now - last_beacon_us >= BEACON_US) {
        ack();
        last_beacon_us = now;
    }
    if (now > last_packet_us && now - last_packet_us > IDLE_RESET_US && (in_sync || out_count)) {
        reset_link(); /* a host silent this long is gone: the next one syncs afresh */
        last_packet_us = now;
    }
    flush();
    return got;
}

void cpxInit(void)
{
    rv32_uart_init();
    reset_link();
    last_packet_us = rv32_time_us();
}

void cpxEnableFunction(CPXFunction_t function)
{
    if (function > 0 && function < CPX_F_LAST)
        enabled[function] = 1;
}

void cpxReceivePacketBlocking(CPXFunction_t function, CPXPacket_t *packet)
{
    for (;;) {
        if (!service(packet)) {
            wait_for_work(); /* service took every whole frame: wait for more bytes */
            continue;
        }
        if (packet->route.destination == CPX_T_GAP8 && packet->route.function == function
            && packet->route.version == CPX_VERSION && enabled[function])
            return;
        /* for the STM32, or a function never enabled: dropped, as cpx.c drops it */
    }
}

void cpxSendPacketBlocking(const CPXPacket_t *packet)
{
    CPXPacket_t forwarded;
    const CPXPacket_t *wire = packet;
    uart_frame *frame;
    uint8_t check = 0;
    int i;
    if (packet->route.destination == CPX_T_STM32) {
        if (!tauhil_stm32_forward(packet, &forwarded))
            return;
        wire = &forwarded;
    }
    if (wire->dataLength > UART_MTU - CPX_HEADER_SIZE)
        return; /* every answer fits one UART packet (docs/PROTOCOL.md §2) */
    if (out_count == OUTBOX_PACKETS) {
        reset_link(); /* the host takes nothing: start the link afresh */
        return;
    }
    frame = &outbox[(out_head + out_count++) % OUTBOX_PACKETS];
    frame->bytes[0] = UART_START;
    frame->bytes[1] = (uint8_t)(wire->dataLength + CPX_HEADER_SIZE);
    tauhil_put_cpx_header(frame->bytes + 2, &wire->route);
    for (i = 0; i < wire->dataLength; i++)
        frame->bytes[4 + i] = wire->data[i];
    for (i = 0; i < 4 + wire->dataLength; i++)
        check ^= frame->bytes[i];
    frame->bytes[4 + wire->dataLength] = check;
    frame->length = (uint8_t)(5 + wire->dataLength);
    flush();
}

void cpxInitRoute(const CPXTarget_t source, const CPXTarget_t destination, const CPXFunction_t function,
                  CPXRouting_t *route)
{
    tauhil_cpx_route(source, destination, function, route);
}
