/* Bare-metal start for the STM32F405 (Cortex-M4F) under QEMU: the vector
   table, .data and .bss, the FPU on, newlib's semihosting stdio, main, exit. */
#include <stdint.h>
#include <stdlib.h>

extern uint32_t _estack, _sidata, _sdata, _edata, _sbss, _ebss;
extern int main(void);
extern void initialise_monitor_handles(void);
extern void __libc_init_array(void);
void reset_handler(void);
void fault_handler(void);

__attribute__((section(".isr_vector"), used))
static const void *const vectors[16] = {
    &_estack, (void *)reset_handler, (void *)fault_handler, (void *)fault_handler,
    (void *)fault_handler, (void *)fault_handler, (void *)fault_handler, 0, 0, 0, 0,
    (void *)fault_handler, (void *)fault_handler, 0, (void *)fault_handler,
    (void *)fault_handler,
};

void fault_handler(void) { exit(3); }

/* No C++ constructors here: what crti.o and crtn.o would give newlib. */
void _init(void);
void _fini(void);
void _init(void) {}
void _fini(void) {}

void reset_handler(void) {
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;) *dst++ = 0;
    /* CPACR: full access to CP10 and CP11, the FPU. */
    *(volatile uint32_t *)0xE000ED88 |= 0xFu << 20;
    __asm volatile("dsb\n isb");
    initialise_monitor_handles();
    __libc_init_array();
    exit(main());
}
