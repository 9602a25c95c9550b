/*
 * Little-endian fields, CRCs and bounded text (see wire.h).  The CRCs use 16-entry
 * tables, two lookups per byte: small enough for the GAP8's L2, fast enough for a frame.
 */
#include "wire.h"

#include "interval.h"

static const uint16_t crc16_nibbles[16] = {
    0x0000, 0x1021, 0x2042, 0x3063, 0x4084, 0x50A5, 0x60C6, 0x70E7,
    0x8108, 0x9129, 0xA14A, 0xB16B, 0xC18C, 0xD1AD, 0xE1CE, 0xF1EF};

static const uint32_t crc32_nibbles[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u, 0x4DB26158u, 0x5005713Cu,
    0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu, 0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu};

uint16_t tauhil_get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

uint32_t tauhil_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

uint64_t tauhil_get_u64(const uint8_t *p) { return (uint64_t)tauhil_get_u32(p) | ((uint64_t)tauhil_get_u32(p + 4) << 32); }

float tauhil_get_f32(const uint8_t *p) { return tauhil_f32_from_bits(tauhil_get_u32(p)); }

void tauhil_put_u16(uint8_t *p, uint16_t value)
{
    p[0] = (uint8_t)value;
    p[1] = (uint8_t)(value >> 8);
}

void tauhil_put_u32(uint8_t *p, uint32_t value)
{
    p[0] = (uint8_t)value;
    p[1] = (uint8_t)(value >> 8);
    p[2] = (uint8_t)(value >> 16);
    p[3] = (uint8_t)(value >> 24);
}

void tauhil_put_u64(uint8_t *p, uint64_t value)
{
    tauhil_put_u32(p, (uint32_t)value);
    tauhil_put_u32(p + 4, (uint32_t)(value >> 32));
}

void tauhil_put_f32(uint8_t *p, float value) { tauhil_put_u32(p, tauhil_f32_bits(value)); }

uint16_t tauhil_crc16(uint16_t crc, const uint8_t *data, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        crc = (uint16_t)((crc << 4) ^ crc16_nibbles[((crc >> 12) ^ (data[i] >> 4)) & 0x0F]);
        crc = (uint16_t)((crc << 4) ^ crc16_nibbles[((crc >> 12) ^ data[i]) & 0x0F]);
    }
    return crc;
}

uint32_t tauhil_crc32(uint32_t crc, const uint8_t *data, size_t n)
{
    size_t i;
    crc = ~crc;
    for (i = 0; i < n; i++) {
        crc = (crc >> 4) ^ crc32_nibbles[(crc ^ data[i]) & 0x0F];
        crc = (crc >> 4) ^ crc32_nibbles[(crc ^ (uint32_t)(data[i] >> 4)) & 0x0F];
    }
    return ~crc;
}

void tauhil_text_add(tauhil_text *text, const char *s)
{
    while (*s && text->length < text->capacity)
        text->data[text->length++] = (uint8_t)*s++;
}

const char *tauhil_u64_decimal(uint64_t value, char digits[TAUHIL_U64_DECIMAL_BYTES])
{
    int i = TAUHIL_U64_DECIMAL_BYTES - 1;
    digits[i] = '\0';
    do {
        digits[--i] = (char)('0' + (int)(value % 10u));
        value /= 10u;
    } while (value && i > 0);
    return digits + i;
}

void tauhil_text_add_u64(tauhil_text *text, uint64_t value)
{
    char digits[TAUHIL_U64_DECIMAL_BYTES];
    tauhil_text_add(text, tauhil_u64_decimal(value, digits));
}

void tauhil_text_add_i64(tauhil_text *text, int64_t value)
{
    if (value < 0) {
        tauhil_text_add(text, "-");
        tauhil_text_add_u64(text, (uint64_t)(-(value + 1)) + 1u);
    } else {
        tauhil_text_add_u64(text, (uint64_t)value);
    }
}
