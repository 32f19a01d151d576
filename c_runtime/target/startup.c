/* Minimal Cortex-M startup for the QEMU boards: vector table, FPU on, .data copied, .bss zeroed,
 * main's return value reported through semihosting. */
#include <stdint.h>

#include "semihost.h"

extern uint32_t __stack_top__;
extern uint32_t __data_load__;
extern uint32_t __data_start__;
extern uint32_t __data_end__;
extern uint32_t __bss_start__;
extern uint32_t __bss_end__;

int main(void);
void iwp_reset_handler(void);
void iwp_fault_handler(void);

__attribute__((section(".vectors"), used)) static const uintptr_t vectors[16] = {
  (uintptr_t)&__stack_top__, (uintptr_t)iwp_reset_handler, (uintptr_t)iwp_fault_handler,
  (uintptr_t)iwp_fault_handler, (uintptr_t)iwp_fault_handler, (uintptr_t)iwp_fault_handler,
  (uintptr_t)iwp_fault_handler, 0u, 0u, 0u, 0u, (uintptr_t)iwp_fault_handler, (uintptr_t)iwp_fault_handler, 0u,
  (uintptr_t)iwp_fault_handler, (uintptr_t)iwp_fault_handler};

void iwp_reset_handler(void)
{
  const uint32_t *from = &__data_load__;
  uint32_t *to;
  /* CP10 and CP11 full access (CPACR), before any floating-point instruction */
  *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
  __asm__ volatile("dsb\n\tisb" ::: "memory");
  for (to = &__data_start__; to < &__data_end__; ++to) {
    *to = *from++;
  }
  for (to = &__bss_start__; to < &__bss_end__; ++to) {
    *to = 0u;
  }
  iwp_io_exit(main());
}

void iwp_fault_handler(void)
{
  iwp_io_print("iwp: hard fault\n");
  iwp_io_exit(99);
}
