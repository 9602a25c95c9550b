/*
 * APP packets in, answers out, through the CPX API's types (see cpx_serve.h).
 */
#include "cpx_serve.h"

#define CRTP_APP_HEADER ((TAUHIL_CRTP_APP_PORT << 4) | (3 << 2) | TAUHIL_CRTP_APP_CHANNEL)

void tauhil_cpx_route(CPXTarget_t source, CPXTarget_t destination, CPXFunction_t function, CPXRouting_t *route)
{
    route->source = source;
    route->destination = destination;
    route->function = function;
    route->version = CPX_VERSION;
    route->lastPacket = true;
}

void tauhil_put_cpx_header(uint8_t *header, const CPXRouting_t *route)
{
    header[0] = (uint8_t)(((route->lastPacket ? 1 : 0) << 6) | ((route->source & 7) << 3) | (route->destination & 7));
    header[1] = (uint8_t)(((route->version & 3) << 6) | (route->function & 0x3F));
}

void tauhil_get_cpx_header(const uint8_t *header, CPXRouting_t *route)
{
    route->destination = (CPXTarget_t)(header[0] & 7);
    route->source = (CPXTarget_t)((header[0] >> 3) & 7);
    route->lastPacket = (header[0] >> 6) & 1;
    route->function = (CPXFunction_t)(header[1] & 0x3F);
    route->version = (uint8_t)(header[1] >> 6);
}

int tauhil_cpx_serve(tauhil_app *app, const CPXPacket_t *in, CPXPacket_t out[TAUHIL_MAX_REPLIES])
{
    tauhil_replies replies;
    int i, j;
    if (in->route.function != CPX_F_APP || in->route.destination != CPX_T_GAP8)
        return 0;
    tauhil_app_handle(app, in->data, in->dataLength, &replies);
    for (i = 0; i < replies.count; i++) {
        const tauhil_reply *reply = &replies.reply[i];
        tauhil_cpx_route(CPX_T_GAP8, reply->over_crtp ? CPX_T_STM32 : CPX_T_WIFI_HOST, CPX_F_APP, &out[i].route);
        for (j = 0; j < reply->length; j++)
            out[i].data[j] = reply->data[j];
        out[i].dataLength = reply->length;
    }
    return replies.count;
}

int tauhil_wifi_client_notice(const CPXPacket_t *in)
{
    if (in->route.function != CPX_F_WIFI_CTRL || in->dataLength < 2 || in->data[0] != 0x32)
        return -1;
    return in->data[1] ? 1 : 0;
}

int tauhil_stm32_forward(const CPXPacket_t *in, CPXPacket_t *out)
{
    int i;
    if (in->route.function != CPX_F_APP || in->route.destination != CPX_T_STM32
        || in->dataLength > TAUHIL_CRTP_MAX_PAYLOAD_BYTES)
        return 0;
    tauhil_cpx_route(CPX_T_STM32, CPX_T_WIFI_HOST, CPX_F_CRTP, &out->route);
    out->data[0] = CRTP_APP_HEADER;
    for (i = 0; i < in->dataLength; i++)
        out->data[1 + i] = in->data[i];
    out->dataLength = (uint16_t)(in->dataLength + 1);
    return 1;
}
