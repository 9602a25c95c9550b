/*
 * The application's messages and sessions (docs/PROTOCOL.md §3): HELLO starts or resumes
 * a session, CONFIG sets up (and resets) its estimator; frames are app_frames.c's.
 */
#include "app.h"

#include "interval.h"
#include "solve.h"

void tauhil_platform_init(tauhil_platform *platform, const char *name, uint64_t *memory, uint32_t max_frame_bytes)
{
    static const tauhil_platform none = {0};
    uint8_t *frames = (uint8_t *)(memory + TAUHIL_KERNEL_SCRATCH_WORDS);
    *platform = none;
    platform->kernel_scratch = memory;
    platform->kernel_scratch_bytes = TAUHIL_KERNEL_SCRATCH_WORDS * sizeof *memory;
    platform->frames[0] = frames;
    platform->frames[1] = frames + max_frame_bytes;
    platform->byte_map = frames + 2 * (size_t)max_frame_bytes;
    platform->max_frame_bytes = max_frame_bytes;
    platform->name = name;
}

void tauhil_app_init(tauhil_app *app, const tauhil_platform *platform)
{
    int i;
    app->platform = *platform;
    app->has_session = app->ids_started = 0;
    app->session_id = app->next_session = 0;
    app->configured = app->fresh = app->assembling = app->has_prev = app->has_last = 0;
    app->prev = 0;
    app->last.count = 0;
    app->frames_computed = app->sessions_started = 0;
    for (i = 0; i < 16; i++)
        app->errors[i] = 0;
}

void tauhil_app_error(tauhil_app *app, uint8_t code, uint32_t seq, const tauhil_text *text, tauhil_replies *out)
{
    tauhil_reply *reply = &out->reply[out->count++];
    reply->length = (uint16_t)tauhil_encode_error(reply->data, code, seq, text->data, text->length);
    reply->over_crtp = 0;
    app->errors[code & 15]++;
}

static void say(tauhil_app *app, uint8_t code, uint32_t seq, const char *what, tauhil_replies *out)
{
    uint8_t buffer[TAUHIL_MAX_ERROR_TEXT_BYTES];
    tauhil_text text = {0, 0, TAUHIL_MAX_ERROR_TEXT_BYTES};
    text.data = buffer;
    tauhil_text_add(&text, what);
    tauhil_app_error(app, code, seq, &text, out);
}

/* Forget the estimator: no filter, no previous frame, nothing assembled, no last answer. */
static void reset_estimation(tauhil_app *app)
{
    app->configured = app->assembling = app->has_prev = app->has_last = 0;
    app->prev = 0;
}

static void hello(tauhil_app *app, uint32_t session, tauhil_replies *out)
{
    const int resumed = app->has_session && session != 0 && session == app->session_id;
    tauhil_reply *reply = &out->reply[out->count++];
    if (!resumed) {
        if (!app->ids_started) { /* a timer read now differs from boot to boot */
            const uint32_t seed = app->platform.entropy ? app->platform.entropy() : 1u;
            app->next_session = seed % 0xFFFFFFFFu + 1u;
            app->ids_started = 1;
        }
        app->session_id = app->next_session;
        app->next_session = app->next_session % 0xFFFFFFFFu + 1u; /* counts up, skipping 0 */
        app->has_session = 1;
        app->sessions_started++;
        reset_estimation(app);
    }
    reply->length = (uint16_t)tauhil_encode_info(reply->data, app->platform.capabilities, TAUHIL_MAX_SIDE_PX,
                                                 TAUHIL_MAX_SIDE_PX, app->platform.max_frame_bytes,
                                                 app->session_id, resumed, app->platform.name);
    reply->over_crtp = 0;
}

static int finite(float value)
{
    return (tauhil_f32_bits(value) & 0x7F800000u) != 0x7F800000u;
}

static void kernel_config(const tauhil_config_message *c, tauhil_kernel_config *kc)
{
    kc->f_px = c->f_px;
    kc->width_px = c->width;
    kc->height_px = c->height;
    kc->stride = c->stride;
    kc->scheme = c->scheme;
    kc->refine = c->refine;
    kc->derotate = (c->flags & TAUHIL_CONFIG_DEROTATE) != 0;
    kc->tilted_plane = (c->flags & TAUHIL_CONFIG_TILTED_PLANE) != 0;
}

/* Why the device cannot run this CONFIG (hil.firmware.check_config and KernelConfig), or 0. */
static int refuse_config(const tauhil_app *app, const tauhil_config_message *c, tauhil_text *why)
{
    tauhil_kernel_config kc;
    tauhil_kernel kernel;
    if (c->scheme != TAUHIL_SCHEME_THESIS && c->scheme != TAUHIL_SCHEME_CENTERED) {
        tauhil_text_add(why, "unknown scheme code ");
        tauhil_text_add_u64(why, c->scheme);
    } else if (!(c->ema_alpha >= 0.0f && c->ema_alpha <= 1.0f)) {
        tauhil_text_add(why, "ema_alpha must be in [0, 1]");
    } else if (!(finite(c->tau_clamp_max_s) && c->tau_clamp_max_s >= 0.0f)) {
        tauhil_text_add(why, "the tau clamp must be finite and >= 0");
    } else if (c->width < TAUHIL_MIN_SIDE_PX || c->width > TAUHIL_MAX_SIDE_PX || c->height < TAUHIL_MIN_SIDE_PX
               || c->height > TAUHIL_MAX_SIDE_PX) {
        tauhil_text_add(why, "frame size must be 3..324 px per side, got ");
        tauhil_text_add_u64(why, c->width);
        tauhil_text_add(why, "x");
        tauhil_text_add_u64(why, c->height);
    } else if ((uint32_t)c->width * c->height > app->platform.max_frame_bytes) {
        tauhil_text_add(why, "a frame of ");
        tauhil_text_add_u64(why, (uint32_t)c->width * c->height);
        tauhil_text_add(why, " B exceeds this device's buffers (");
        tauhil_text_add_u64(why, app->platform.max_frame_bytes);
        tauhil_text_add(why, " B)");
    } else if (c->stride < 1 || c->stride > TAUHIL_MAX_STRIDE) {
        tauhil_text_add(why, "stride must be 1..64, got ");
        tauhil_text_add_u64(why, c->stride);
    } else if (c->refine > TAUHIL_MAX_REFINE) {
        tauhil_text_add(why, "refine must be 0..8, got ");
        tauhil_text_add_u64(why, c->refine);
    } else {
        kernel_config(c, &kc);
        if (tauhil_kernel_init(&kernel, &kc) != TAUHIL_OK)
            tauhil_text_add(why, "f_px must be finite and positive");
        else if (tauhil_estimate_scratch_bytes(&kc) > app->platform.kernel_scratch_bytes)
            tauhil_text_add(why, "the kernel's scratch is too small for this frame");
    }
    return why->length != 0;
}

static void configure(tauhil_app *app, const tauhil_config_message *c, tauhil_replies *out)
{
    uint8_t buffer[TAUHIL_MAX_ERROR_TEXT_BYTES];
    tauhil_text why = {0, 0, TAUHIL_MAX_ERROR_TEXT_BYTES};
    tauhil_kernel_config kc;
    tauhil_reply *reply;
    why.data = buffer;
    if (!app->has_session) {
        say(app, TAUHIL_ERR_NOT_CONFIGURED, 0, "send HELLO first", out);
        return;
    }
    if (refuse_config(app, c, &why)) {
        tauhil_app_error(app, TAUHIL_ERR_BAD_CONFIG, 0, &why, out);
        return;
    }
    reset_estimation(app);
    kernel_config(c, &kc);
    tauhil_kernel_init(&app->kernel, &kc);
    app->config = *c;
    app->ema.alpha = c->ema_alpha;
    app->ema.clamp_max_s = c->tau_clamp_max_s;
    app->ema.value = tauhil_nan_f32();
    app->configured = app->fresh = 1;
    reply = &out->reply[out->count++];
    reply->length = (uint16_t)tauhil_encode_configured(reply->data, c);
    reply->over_crtp = 0;
}

static const char *kind_name(uint8_t type)
{
    switch (type) {
    case TAUHIL_MSG_INFO: return "Info is not for the device";
    case TAUHIL_MSG_CONFIGURED: return "Configured is not for the device";
    case TAUHIL_MSG_MISSING: return "Missing is not for the device";
    case TAUHIL_MSG_RESULT: return "Result is not for the device";
    case TAUHIL_MSG_SUMS: return "Sums is not for the device";
    default: return "Error is not for the device";
    }
}

void tauhil_app_handle(tauhil_app *app, const uint8_t *payload, size_t length, tauhil_replies *out)
{
    uint8_t buffer[TAUHIL_MAX_ERROR_TEXT_BYTES];
    tauhil_text why = {0, 0, TAUHIL_MAX_ERROR_TEXT_BYTES};
    tauhil_message m;
    int code;
    why.data = buffer;
    out->count = 0;
    code = tauhil_decode(payload, length, &m, &why);
    if (code) {
        tauhil_app_error(app, (uint8_t)code, 0, &why, out);
        return;
    }
    switch (m.type) {
    case TAUHIL_MSG_HELLO:
        hello(app, m.session, out);
        return;
    case TAUHIL_MSG_CONFIG:
        configure(app, &m.config, out);
        return;
    case TAUHIL_MSG_FRAME:
    case TAUHIL_MSG_CHUNK:
    case TAUHIL_MSG_QUERY:
        break;
    default:
        say(app, TAUHIL_ERR_UNKNOWN_TYPE, 0, kind_name(m.type), out);
        return;
    }
    if (!app->configured) {
        if (m.type != TAUHIL_MSG_CHUNK) /* one ERROR for the FRAME is enough; its chunks are dropped */
            say(app, TAUHIL_ERR_NOT_CONFIGURED, m.seq, "send HELLO and CONFIG first", out);
        return;
    }
    if (m.type == TAUHIL_MSG_FRAME)
        tauhil_app_frame(app, &m.frame, out);
    else if (m.type == TAUHIL_MSG_CHUNK)
        tauhil_app_chunk(app, m.seq, m.offset, m.data, m.data_length, out);
    else
        tauhil_app_query(app, m.seq, out);
}
