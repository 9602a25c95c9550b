/*
 * The application's stack on RV32 (bench_main.c's last line): HELLO, CONFIG (refine 3,
 * SUMS, the IMU flags) and two frames, the second with FRAME's IMU fields, in chunks
 * through tauhil_app_handle, with the deepest stack any message reached:
 *   app frames F results R stack_app B
 */
#include "app.h"
#include "bench.h"
#include "rv32.h"

/* A camera pitching at 0.5 rad/s, tilted 20°: the homography passes run. */
static const float imu_gyro[3] = {0.0f, 0.5f, 0.0f}, imu_normal[3] = {0.0f, 0.34202f, 0.93969f};
static uint64_t app_memory[TAUHIL_APP_MEMORY_WORDS(MAX_FRAME_BYTES)];
static tauhil_app app;
static uint8_t message[1024];

static size_t sealed(size_t body)
{
    tauhil_put_u16(message + body, tauhil_crc16(0xFFFF, message, body));
    return body + 2;
}

static size_t config_message(const uint8_t *header)
{
    message[0] = TAUHIL_MSG_CONFIG;
    message[1] = TAUHIL_PROTOCOL_VERSION;
    tauhil_put_u32(message + 2, u32_at(header + 20)); /* f_px */
    tauhil_put_u16(message + 6, u16_at(header + 8));
    tauhil_put_u16(message + 8, u16_at(header + 10));
    message[10] = 1;                         /* stride */
    message[11] = TAUHIL_SCHEME_THESIS;
    message[12] = 3;                         /* refine */
    message[13] = TAUHIL_CONFIG_REPORT_SUMS | TAUHIL_CONFIG_DEROTATE | TAUHIL_CONFIG_TILTED_PLANE;
    tauhil_put_f32(message + 14, 0.5f);
    tauhil_put_f32(message + 18, 10.0f);
    return sealed(22);
}

static size_t frame_message(uint32_t seq, uint64_t t_us, int width, int height, const uint8_t *pixels)
{
    uint8_t fields[20];
    int i;
    tauhil_put_u32(fields, seq);
    tauhil_put_u64(fields + 4, t_us);
    tauhil_put_u16(fields + 12, (uint16_t)width);
    tauhil_put_u16(fields + 14, (uint16_t)height);
    tauhil_put_u32(fields + 16, (uint32_t)(width * height));
    message[0] = TAUHIL_MSG_FRAME;
    message[1] = TAUHIL_PROTOCOL_VERSION;
    for (i = 0; i < 20; i++)
        message[2 + i] = fields[i];
    tauhil_put_u32(message + 22, tauhil_crc32(tauhil_crc32(0, fields, 20), pixels, (size_t)(width * height)));
    message[26] = seq ? TAUHIL_FRAME_HAS_GYRO | TAUHIL_FRAME_HAS_NORMAL : 0; /* the IMU path from the second */
    for (i = 0; i < 3; i++) {
        tauhil_put_f32(message + 27 + 4 * i, seq ? imu_gyro[i] : 0.0f);
        tauhil_put_f32(message + 39 + 4 * i, seq ? imu_normal[i] : 0.0f);
    }
    return sealed(51);
}

static size_t chunk_message(uint32_t seq, uint32_t offset, const uint8_t *bytes, size_t n)
{
    size_t i;
    message[0] = TAUHIL_MSG_CHUNK;
    message[1] = TAUHIL_PROTOCOL_VERSION;
    tauhil_put_u32(message + 2, seq);
    tauhil_put_u32(message + 6, offset);
    for (i = 0; i < n; i++)
        message[10 + i] = bytes[i];
    return sealed(10 + n);
}

static size_t deepest;

static void handle(size_t length, int *results)
{
    tauhil_replies replies;
    uint32_t top = 0;
    size_t used;
    int i;
    rv32_stack_paint();
    tauhil_app_handle(&app, message, length, &replies);
    used = rv32_stack_used_below(&top);
    deepest = used > deepest ? used : deepest;
    for (i = 0; i < replies.count; i++)
        *results += replies.reply[i].data[0] == TAUHIL_MSG_RESULT;
}

void bench_measure_app(const uint8_t *header, const uint8_t *frames)
{
    const int width = u16_at(header + 8), height = u16_at(header + 10), bytes = width * height;
    tauhil_platform platform;
    int seq, results = 0;
    tauhil_platform_init(&platform, "bench", app_memory, MAX_FRAME_BYTES);
    tauhil_app_init(&app, &platform);
    message[0] = TAUHIL_MSG_HELLO;
    message[1] = TAUHIL_PROTOCOL_VERSION;
    tauhil_put_u32(message + 2, 0);
    handle(sealed(6), &results);
    handle(config_message(header), &results);
    for (seq = 0; seq < 2; seq++) {
        const uint8_t *pixels = frames + (size_t)seq * bytes;
        int offset;
        handle(frame_message((uint32_t)seq, (uint64_t)seq * u32_at(header + 16), width, height, pixels), &results);
        for (offset = 0; offset < bytes; offset += 1008)
            handle(chunk_message((uint32_t)seq, (uint32_t)offset, pixels + offset,
                                 (size_t)(bytes - offset < 1008 ? bytes - offset : 1008)), &results);
    }
    rv32_print("app frames 2");
    bench_field("results", (uint64_t)results);
    bench_field("stack_app", deepest);
    rv32_print("\n");
}

