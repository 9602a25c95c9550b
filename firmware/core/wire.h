/*
 * Bytes on the wire: little-endian fields, the CRC-16 that ends every message, the
 * CRC-32 of a frame, and a bounded text builder for ERROR messages (docs/PROTOCOL.md §2).
 */
#ifndef TAUHIL_WIRE_H
#define TAUHIL_WIRE_H

#include <stddef.h>
#include <stdint.h>

uint16_t tauhil_get_u16(const uint8_t *p);
uint32_t tauhil_get_u32(const uint8_t *p);
uint64_t tauhil_get_u64(const uint8_t *p);
float tauhil_get_f32(const uint8_t *p);
void tauhil_put_u16(uint8_t *p, uint16_t value);
void tauhil_put_u32(uint8_t *p, uint32_t value);
void tauhil_put_u64(uint8_t *p, uint64_t value);
void tauhil_put_f32(uint8_t *p, float value);

/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), continued from crc: start at 0xFFFF. */
uint16_t tauhil_crc16(uint16_t crc, const uint8_t *data, size_t n);
/* zlib's CRC-32, continued from crc: start at 0 (as zlib.crc32(data, crc)). */
uint32_t tauhil_crc32(uint32_t crc, const uint8_t *data, size_t n);

/* A uint64's decimal digits, NUL-terminated, written at the end of `digits`: returns
 * the first (ERROR's texts here, the RV32 console in firmware/rv32/rv32.c). */
enum { TAUHIL_U64_DECIMAL_BYTES = 21 }; /* 20 digits and the NUL */
const char *tauhil_u64_decimal(uint64_t value, char digits[TAUHIL_U64_DECIMAL_BYTES]);

/* Text into a fixed buffer, truncated at its capacity (never NUL-terminated). */
typedef struct {
    uint8_t *data;
    size_t length, capacity;
} tauhil_text;

void tauhil_text_add(tauhil_text *text, const char *s);
void tauhil_text_add_u64(tauhil_text *text, uint64_t value);
void tauhil_text_add_i64(tauhil_text *text, int64_t value);

#endif /* TAUHIL_WIRE_H */
