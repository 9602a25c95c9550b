/*
 * Exact float32 operations in integers (see exact_f32.h).  A value is taken apart as
 * m · 2^e with an integer m; results are rounded once, to nearest with ties to even,
 * from an exact integer or from one whose lowest bit is a sticky bit standing for
 * nonzero bits shifted out (two or more bits below the rounding position).
 */
#include "exact_f32.h"

#include "interval.h"

#define LOW_MASK(n) (((uint64_t)1 << (n)) - 1)
#define INF_BITS 0x7F800000u

typedef struct {
    uint32_t negative, m; /* m: 0 for zero */
    int e;                /* value = m · 2^e */
} parts;

static parts apart(float x)
{
    const uint32_t bits = tauhil_f32_bits(x), field = (bits >> 23) & 0xFF;
    parts p;
    p.negative = bits >> 31;
    p.m = field ? (bits & 0x7FFFFFu) | 0x800000u : bits & 0x7FFFFFu;
    p.e = field ? (int)field - 150 : -149;
    return p;
}

static int top_bit(uint64_t m) /* m > 0 */
{
    int bit = 63;
    while (!(m >> bit))
        bit--;
    return bit;
}

static uint64_t shift_round(uint64_t m, int shift) /* 1 <= shift <= 63 */
{
    const uint64_t rest = m & LOW_MASK(shift), half = (uint64_t)1 << (shift - 1);
    uint64_t kept = m >> shift;
    if (rest > half || (rest == half && (kept & 1)))
        kept++;
    return kept;
}

/* (-1)^negative · m · 2^e rounded to float32 (m > 0), with overflow and subnormals. */
static float to_f32(uint32_t negative, uint64_t m, int e)
{
    const int top = top_bit(m);
    int lead = top + e, shift;
    uint64_t kept;
    uint32_t bits;
    if (lead >= -126) {
        shift = top - 23;
        kept = shift > 0 ? shift_round(m, shift) : m << -shift;
        if (kept == ((uint64_t)1 << 24)) {
            kept >>= 1;
            lead++;
        }
        bits = lead > 127 ? INF_BITS : ((uint32_t)(lead + 127) << 23) | ((uint32_t)kept & 0x7FFFFFu);
    } else {
        shift = -149 - e; /* to units of 2^-149 */
        if (shift > 64)
            kept = 0;
        else if (shift == 64)
            kept = m > ((uint64_t)1 << 63);
        else
            kept = shift > 0 ? shift_round(m, shift) : m << -shift;
        bits = (uint32_t)kept; /* 2^23 is the smallest normal, as it should be */
    }
    return tauhil_f32_from_bits(bits | negative << 31);
}

float tauhil_sqrt_f32(float x)
{
    const uint32_t bits = tauhil_f32_bits(x);
    parts p = apart(x);
    uint64_t radicand, root = 0;
    int bit;
    if ((bits & 0x7FFFFFFFu) == 0 || bits == INF_BITS || ((bits & INF_BITS) == INF_BITS && (bits & 0x7FFFFFu)))
        return x; /* ±0, +inf, NaN */
    if (p.negative)
        return tauhil_f32_from_bits(0x7FC00000u);
    while (p.m < 0x800000u) { /* a subnormal: normalise */
        p.m <<= 1;
        p.e--;
    }
    radicand = (uint64_t)p.m << ((p.e & 1) ? 29 : 28); /* an even exponent left: the radicand in [2^51, 2^53) */
    p.e -= (p.e & 1) ? 29 : 28;
    for (bit = 26; bit >= 0; bit--) {
        const uint64_t trial = root | ((uint64_t)1 << bit);
        if (trial * trial <= radicand)
            root = trial;
    }
    return to_f32(0, (root << 2) | (root * root != radicand), p.e / 2 - 2);
}

float tauhil_fma_f32(float a, float b, float c)
{
    const parts pa = apart(a), pb = apart(b), pc = apart(c);
    const uint32_t product_negative = pa.negative ^ pb.negative;
    uint64_t big, small;
    int big_e, small_e, d;
    uint32_t negative;
    if ((tauhil_f32_bits(a) & INF_BITS) == INF_BITS || (tauhil_f32_bits(b) & INF_BITS) == INF_BITS)
        return a * b + c; /* an infinite or NaN factor: the unfused result is the fused one */
    if ((tauhil_f32_bits(c) & INF_BITS) == INF_BITS)
        return c;
    if (!pa.m || !pb.m) /* an exact zero product: c, with IEEE's rule for the sign of 0 + 0 */
        return tauhil_f32_from_bits(product_negative << 31) + c;
    big = (uint64_t)pa.m * pb.m;
    big_e = pa.e + pb.e;
    if (!pc.m)
        return to_f32(product_negative, big, big_e);
    /* Both magnitudes with their top bit at bit 62; the smaller is shifted down. */
    d = 62 - top_bit(big);
    big <<= d;
    big_e -= d;
    small = (uint64_t)pc.m << (62 - top_bit(pc.m));
    small_e = pc.e - (62 - top_bit(pc.m));
    negative = product_negative;
    if (small_e > big_e || (small_e == big_e && small > big)) {
        const uint64_t t = big;
        const int te = big_e;
        big = small;
        big_e = small_e;
        small = t;
        small_e = te;
        negative = pc.negative;
    }
    d = big_e - small_e;
    if (d >= 63)
        small = 1;
    else if (d > 0)
        small = (small >> d) | ((small & LOW_MASK(d)) != 0);
    if (product_negative == pc.negative)
        return to_f32(negative, big + small, big_e);
    if (big == small)
        return 0.0f; /* an exact cancellation is +0 when rounding to nearest */
    return to_f32(negative, big - small, big_e);
}

int64_t tauhil_round_f32(float x, int *fits)
{
    const parts p = apart(x);
    uint64_t magnitude;
    *fits = 1;
    if ((tauhil_f32_bits(x) & INF_BITS) == INF_BITS || (p.m && p.e + top_bit(p.m) >= 63)) {
        *fits = 0;
        return 0;
    }
    if (!p.m || p.e < -25)
        return 0; /* below one half */
    magnitude = p.e >= 0 ? (uint64_t)p.m << p.e : shift_round(p.m, -p.e);
    return p.negative ? -(int64_t)magnitude : (int64_t)magnitude;
}
