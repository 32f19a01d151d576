/* Linker script for QEMU's mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7): code and
 * constants in the 4 MB SSRAM1 at 0 (the vector table first: the core reads SP and PC from it
 * at reset), data, bss and the stack in the 4 MB SSRAM2/3 at 0x20000000 (.data copied at reset). */
MEMORY
{
  CODE (rx) : ORIGIN = 0x00000000, LENGTH = 4M
  RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(iwp_reset_handler)
SECTIONS
{
  .text :
  {
    KEEP(*(.vectors))
    *(.text*)
    *(.rodata*)
    . = ALIGN(4);
  } > CODE
  .ARM.exidx : { *(.ARM.exidx*) } > CODE
  .data :
  {
    __data_start__ = .;
    *(.data*)
    . = ALIGN(4);
    __data_end__ = .;
  } > RAM AT > CODE
  __data_load__ = LOADADDR(.data);
  .bss (NOLOAD) :
  {
    __bss_start__ = .;
    *(.bss*)
    *(COMMON)
    . = ALIGN(4);
    __bss_end__ = .;
  } > RAM
  __stack_top__ = ORIGIN(RAM) + LENGTH(RAM);
}
