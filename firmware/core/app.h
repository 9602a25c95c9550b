/*
 * The device application (hil/firmware.py in C): sessions, CONFIG, frame assembly, the
 * kernel, the EMA filter, and every answer of docs/PROTOCOL.md version 2.
 *
 * tauhil_app_handle takes one APP payload and writes the answers (at most two: RESULT
 * and SUMS) into caller-owned replies; it never fails on bad input, which is answered
 * with ERROR.  All memory is the platform's (tauhil_platform): two frame buffers and a
 * bit map sized for the largest frame INFO advertises, and the kernel's scratch.
 */
#ifndef TAUHIL_APP_H
#define TAUHIL_APP_H

#include <stddef.h>
#include <stdint.h>

#include "assembly.h"
#include "kernel.h"
#include "protocol.h"

enum { TAUHIL_MAX_REPLIES = 2 };

typedef struct {
    uint8_t data[TAUHIL_MAX_REPLY_BYTES];
    uint16_t length;
    uint8_t over_crtp; /* a RESULT the host asked to receive as CRTP (CONFIG flag bit 1) */
} tauhil_reply;

typedef struct {
    tauhil_reply reply[TAUHIL_MAX_REPLIES];
    int count;
} tauhil_replies;

/* What a platform gives the application. */
typedef struct {
    uint8_t *frames[2];       /* two buffers of max_frame_bytes: the frame being assembled, the previous one */
    uint8_t *byte_map;        /* (max_frame_bytes + 7) / 8 bytes */
    uint32_t max_frame_bytes; /* what INFO advertises; CONFIG refuses larger frames */
    void *kernel_scratch;     /* 8-byte aligned, kernel_scratch_bytes long */
    size_t kernel_scratch_bytes;
    tauhil_pass_runner runner; /* NULL: the sequential runner */
    void *runner_context;
    uint16_t capabilities;    /* INFO's */
    const char *name;         /* INFO's, at most 16 characters */
    uint32_t (*compute_clock)(void); /* µs, or instructions retired (compute_counts_instructions) */
    int compute_counts_instructions;
    uint32_t (*entropy)(void); /* read at the first HELLO: where session ids start */
} tauhil_platform;

typedef struct {
    float alpha, clamp_max_s, value; /* value: NaN until the first finite sample */
} tauhil_ema;

typedef struct {
    tauhil_platform platform;
    /* the session */
    int has_session, ids_started;
    uint32_t session_id, next_session;
    /* its estimator, once configured */
    int configured, fresh;
    tauhil_config_message config;
    tauhil_kernel kernel;
    tauhil_ema ema;
    int assembling;
    tauhil_frame_message header; /* of the frame being assembled */
    tauhil_assembly assembly;
    int has_prev;
    uint32_t prev_seq;
    uint64_t prev_t_us;
    const uint8_t *prev;
    int has_last;
    uint32_t last_seq;
    tauhil_replies last; /* the last answer, repeated for a FRAME or QUERY of last_seq */
    /* counts, for a platform's log */
    uint32_t frames_computed, sessions_started, errors[16];
} tauhil_app;

/* The largest kernel scratch any accepted CONFIG needs (8-byte aligned: declare it uint64_t). */
#define TAUHIL_KERNEL_SCRATCH_BYTES TAUHIL_ESTIMATE_SCRATCH_MAX_BYTES
#define TAUHIL_KERNEL_SCRATCH_WORDS ((TAUHIL_KERNEL_SCRATCH_BYTES + 7) / 8)

/* The memory a platform gives the application for frames of up to max_frame_bytes, in
 * 8-byte words: the kernel's scratch, then two frame buffers and their byte map.  A
 * constant for a constant max_frame_bytes, so that a platform can declare it static. */
#define TAUHIL_APP_MEMORY_WORDS(max_frame_bytes) \
    (TAUHIL_KERNEL_SCRATCH_WORDS + (2 * (size_t)(max_frame_bytes) + ((size_t)(max_frame_bytes) + 7) / 8 + 7) / 8)

/* A platform named `name` whose memory is `memory`, TAUHIL_APP_MEMORY_WORDS(max_frame_bytes)
 * words; the rest is 0 (the sequential runner, no clocks, no capabilities) for the
 * platform to set before tauhil_app_init.  Every platform lays its memory out so. */
void tauhil_platform_init(tauhil_platform *platform, const char *name, uint64_t *memory, uint32_t max_frame_bytes);
void tauhil_app_init(tauhil_app *app, const tauhil_platform *platform);
void tauhil_app_handle(tauhil_app *app, const uint8_t *payload, size_t length, tauhil_replies *out);

/* app_frames.c: FRAME, CHUNK, QUERY, and the estimate (for a configured session). */
void tauhil_app_frame(tauhil_app *app, const tauhil_frame_message *frame, tauhil_replies *out);
void tauhil_app_chunk(tauhil_app *app, uint32_t seq, uint32_t offset, const uint8_t *data, size_t n,
                      tauhil_replies *out);
void tauhil_app_query(tauhil_app *app, uint32_t seq, tauhil_replies *out);
void tauhil_app_error(tauhil_app *app, uint8_t code, uint32_t seq, const tauhil_text *text, tauhil_replies *out);
float tauhil_ema_update(tauhil_ema *ema, float tau_s);

#endif /* TAUHIL_APP_H */
