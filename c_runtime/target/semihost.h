/* The harness's I/O, the same calls on the target (ARM semihosting through QEMU, semihost.c)
 * and on the host (stdio, io_host.c), so both sides run one harness source. */
#ifndef IWP_SEMIHOST_H
#define IWP_SEMIHOST_H

#include <stddef.h>

/* mode: 0 read, 1 write (binary). Returns a handle >= 0, or -1. */
int iwp_io_open(const char *path, int mode);
/* Returns the bytes transferred. */
size_t iwp_io_read(int handle, void *buffer, size_t size);
size_t iwp_io_write(int handle, const void *buffer, size_t size);
void iwp_io_close(int handle);
void iwp_io_print(const char *text);
void iwp_io_exit(int code);

#endif /* IWP_SEMIHOST_H */
