/*
 * RV32 platform services for QEMU virt (see rv32.h), and the few C library functions
 * GCC may call in a freestanding build (memcpy, memmove, memset, memcmp).
 */
#include "rv32.h"

#include "wire.h"

#define UART_BASE 0x10000000u
#define UART_RBR 0
#define UART_THR 0
#define UART_IER 1
#define UART_FCR 2
#define UART_LCR 3
#define UART_LSR 5
#define LSR_DATA_READY 0x01
#define LSR_THR_EMPTY 0x20
#define CLINT_MTIME 0x0200BFF8u
#define CLINT_MTIMECMP 0x02004000u /* hart 0 */
#define MTIME_HZ 10000000u
#define PLIC_BASE 0x0C000000u
#define PLIC_ENABLE_M 0x0C002000u    /* hart 0, machine mode */
#define PLIC_THRESHOLD_M 0x0C200000u
#define PLIC_CLAIM_M 0x0C200004u
#define UART_IRQ 10
#define MIE_MTIE (1u << 7)
#define MIE_MEIE (1u << 11)
#define IER_RX_READY 0x01

#define SYS_OPEN 0x01
#define SYS_CLOSE 0x02
#define SYS_WRITE0 0x04
#define SYS_WRITE 0x05
#define SYS_READ 0x06
#define SYS_GET_CMDLINE 0x15
#define SYS_EXIT 0x18
#define ADP_STOPPED_APPLICATION_EXIT 0x20026
#define ADP_STOPPED_RUN_TIME_ERROR 0x20023
#define STACK_PAINT 0x5AC4C0DEu

extern uint32_t __stack_bottom[];

static volatile uint8_t *uart_register(unsigned offset)
{
    return (volatile uint8_t *)(uintptr_t)(UART_BASE + offset);
}

static volatile uint32_t *word_at(uint32_t address)
{
    return (volatile uint32_t *)(uintptr_t)address;
}

void rv32_uart_init(void)
{
    /* Divisor 1, the fastest rate (QEMU models each character's transmit time from it;
     * its reset value times characters at 9600 baud). */
    *uart_register(UART_LCR) = 0x80; /* DLAB: the divisor latch */
    *uart_register(0) = 1;
    *uart_register(1) = 0;
    *uart_register(UART_LCR) = 0x03; /* 8N1 */
    *uart_register(UART_FCR) = 0xC7; /* FIFOs on, cleared; receive trigger at 14 bytes */
    *uart_register(UART_IER) = IER_RX_READY;
    /* The UART's interrupt and the timer may wake a WFI.  mstatus.MIE stays 0: nothing
     * traps, WFI just returns once one of them is pending (rv32_wait). */
    *word_at(PLIC_BASE + 4u * UART_IRQ) = 1; /* priority */
    *word_at(PLIC_ENABLE_M) = 1u << UART_IRQ;
    *word_at(PLIC_THRESHOLD_M) = 0;
    *word_at(CLINT_MTIMECMP) = 0xFFFFFFFFu;
    *word_at(CLINT_MTIMECMP + 4) = 0xFFFFFFFFu;
    __asm__ volatile("csrs mie, %0" : : "r"(MIE_MTIE | MIE_MEIE));
}

int rv32_uart_ready(void)
{
    return (*uart_register(UART_LSR) & LSR_DATA_READY) != 0;
}

void rv32_wait(uint64_t deadline_us)
{
    const uint64_t ticks = deadline_us * (MTIME_HZ / 1000000u);
    uint32_t claimed;
    *word_at(CLINT_MTIMECMP + 4) = 0xFFFFFFFFu; /* no spurious match while the halves change */
    *word_at(CLINT_MTIMECMP) = (uint32_t)ticks;
    *word_at(CLINT_MTIMECMP + 4) = (uint32_t)(ticks >> 32);
    if (!rv32_uart_ready() && rv32_time_us() < deadline_us)
        __asm__ volatile("wfi");
    claimed = *word_at(PLIC_CLAIM_M); /* acknowledge the UART's interrupt, if it was that */
    if (claimed)
        *word_at(PLIC_CLAIM_M) = claimed;
}

int rv32_uart_read(void)
{
    return (*uart_register(UART_LSR) & LSR_DATA_READY) ? *uart_register(UART_RBR) : -1;
}

void rv32_uart_write(uint8_t byte)
{
    while (!(*uart_register(UART_LSR) & LSR_THR_EMPTY))
        ; /* one character time at divisor 1: 25 µs */
    *uart_register(UART_THR) = byte;
}

uint64_t rv32_instructions(void)
{
    uint32_t high, low, again;
    do {
        __asm__ volatile("csrr %0, minstreth" : "=r"(high));
        __asm__ volatile("csrr %0, minstret" : "=r"(low));
        __asm__ volatile("csrr %0, minstreth" : "=r"(again));
    } while (high != again);
    return ((uint64_t)high << 32) | low;
}

uint64_t rv32_time_us(void)
{
    const volatile uint32_t *mtime = (const volatile uint32_t *)(uintptr_t)CLINT_MTIME;
    uint32_t high, low;
    do {
        high = mtime[1];
        low = mtime[0];
    } while (high != mtime[1]);
    return (((uint64_t)high << 32) | low) / (MTIME_HZ / 1000000u);
}

void rv32_print(const char *text)
{
    rv32_semihost(SYS_WRITE0, (void *)(uintptr_t)text);
}

void rv32_print_u64(uint64_t value)
{
    char digits[TAUHIL_U64_DECIMAL_BYTES];
    rv32_print(tauhil_u64_decimal(value, digits));
}

static size_t length_of(const char *text)
{
    size_t n = 0;
    while (text[n] && n < 4096)
        n++;
    return n;
}

int rv32_open(const char *path, int write)
{
    uintptr_t block[3];
    block[0] = (uintptr_t)path;
    block[1] = write ? 5u : 1u; /* "wb" or "rb" */
    block[2] = length_of(path);
    return (int)rv32_semihost(SYS_OPEN, block);
}

long rv32_read(int handle, void *buffer, size_t bytes)
{
    uintptr_t block[3];
    block[0] = (uintptr_t)handle;
    block[1] = (uintptr_t)buffer;
    block[2] = bytes;
    return (long)bytes - rv32_semihost(SYS_READ, block); /* the call returns what it did not read */
}

long rv32_write(int handle, const void *buffer, size_t bytes)
{
    uintptr_t block[3];
    block[0] = (uintptr_t)handle;
    block[1] = (uintptr_t)buffer;
    block[2] = bytes;
    return (long)bytes - rv32_semihost(SYS_WRITE, block);
}

void rv32_close(int handle)
{
    uintptr_t block[1];
    block[0] = (uintptr_t)handle;
    rv32_semihost(SYS_CLOSE, block);
}

size_t rv32_command_line(char *buffer, size_t bytes)
{
    uintptr_t block[2];
    block[0] = (uintptr_t)buffer;
    block[1] = bytes;
    if (!bytes || rv32_semihost(SYS_GET_CMDLINE, block) != 0)
        return 0;
    return block[1] < bytes ? block[1] : bytes - 1;
}

void rv32_exit(int status)
{
    /* 32-bit semihosting's SYS_EXIT takes the reason itself: QEMU exits 0 for
     * "application exit" and 1 for anything else. */
    rv32_semihost(SYS_EXIT, (void *)(uintptr_t)(status == 0 ? ADP_STOPPED_APPLICATION_EXIT
                                                             : ADP_STOPPED_RUN_TIME_ERROR));
    for (;;)
        ;
}

void rv32_stack_paint(void)
{
    uint32_t here = 0;
    volatile uint32_t *word = __stack_bottom;
    const uintptr_t limit = (uintptr_t)&here - 256; /* leave this frame and its callee room */
    while ((uintptr_t)word < limit)
        *word++ = STACK_PAINT;
}

size_t rv32_stack_used_below(const void *top)
{
    const volatile uint32_t *word = __stack_bottom;
    while ((const void *)word < top && *word == STACK_PAINT)
        word++;
    return (size_t)((const uint8_t *)top - (const uint8_t *)word);
}

void *memcpy(void *destination, const void *source, size_t n)
{
    uint8_t *d = (uint8_t *)destination;
    const uint8_t *s = (const uint8_t *)source;
    while (n--)
        *d++ = *s++;
    return destination;
}

void *memmove(void *destination, const void *source, size_t n)
{
    uint8_t *d = (uint8_t *)destination;
    const uint8_t *s = (const uint8_t *)source;
    if (d < s) {
        while (n--)
            *d++ = *s++;
    } else {
        while (n--)
            d[n] = s[n];
    }
    return destination;
}

void *memset(void *destination, int value, size_t n)
{
    uint8_t *d = (uint8_t *)destination;
    while (n--)
        *d++ = (uint8_t)value;
    return destination;
}

int memcmp(const void *a, const void *b, size_t n)
{
    const uint8_t *x = (const uint8_t *)a, *y = (const uint8_t *)b;
    for (; n; n--, x++, y++)
        if (*x != *y)
            return *x < *y ? -1 : 1;
    return 0;
}
