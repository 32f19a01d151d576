/* ARM semihosting (bkpt 0xab), the subset the harness needs; QEMU serves it with
 * -semihosting-config enable=on,target=native. */
#include <stdint.h>

#include "semihost.h"

enum { SYS_OPEN = 0x01, SYS_CLOSE = 0x02, SYS_WRITE0 = 0x04, SYS_WRITE = 0x05, SYS_READ = 0x06,
       SYS_EXIT_EXTENDED = 0x20 };

static int32_t semihost(int32_t op, const void *argument)
{
  register int32_t r0 __asm__("r0") = op;
  register const void *r1 __asm__("r1") = argument;
  __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

static size_t length(const char *text)
{
  size_t n = 0u;
  while (text[n] != '\0') {
    ++n;
  }
  return n;
}

int iwp_io_open(const char *path, int mode)
{
  uintptr_t block[3];
  block[0] = (uintptr_t)path;
  block[1] = (mode == 0) ? 1u : 5u; /* "rb" : "wb" */
  block[2] = length(path);
  return (int)semihost(SYS_OPEN, block);
}

size_t iwp_io_read(int handle, void *buffer, size_t size)
{
  uintptr_t block[3];
  block[0] = (uintptr_t)handle;
  block[1] = (uintptr_t)buffer;
  block[2] = size;
  return size - (size_t)semihost(SYS_READ, block); /* returns the bytes not read */
}

size_t iwp_io_write(int handle, const void *buffer, size_t size)
{
  uintptr_t block[3];
  block[0] = (uintptr_t)handle;
  block[1] = (uintptr_t)buffer;
  block[2] = size;
  return size - (size_t)semihost(SYS_WRITE, block);
}

void iwp_io_close(int handle)
{
  uintptr_t block[1];
  block[0] = (uintptr_t)handle;
  (void)semihost(SYS_CLOSE, block);
}

void iwp_io_print(const char *text)
{
  (void)semihost(SYS_WRITE0, text);
}

void iwp_io_exit(int code)
{
  uintptr_t block[2];
  block[0] = 0x20026u; /* ADP_Stopped_ApplicationExit */
  block[1] = (uintptr_t)code;
  (void)semihost(SYS_EXIT_EXTENDED, block);
  for (;;) {
  }
}
