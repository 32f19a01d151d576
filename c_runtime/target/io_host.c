/* The harness's I/O on the host: stdio (the target side is semihost.c). */
#include <stdio.h>
#include <stdlib.h>

#include "semihost.h"

#define MAX_FILES 8
static FILE *files[MAX_FILES];

int iwp_io_open(const char *path, int mode)
{
  int i;
  for (i = 0; i < MAX_FILES; ++i) {
    if (files[i] == NULL) {
      files[i] = fopen(path, mode == 0 ? "rb" : "wb");
      return files[i] == NULL ? -1 : i;
    }
  }
  return -1;
}

size_t iwp_io_read(int handle, void *buffer, size_t size)
{
  return fread(buffer, 1, size, files[handle]);
}

size_t iwp_io_write(int handle, const void *buffer, size_t size)
{
  return fwrite(buffer, 1, size, files[handle]);
}

void iwp_io_close(int handle)
{
  (void)fclose(files[handle]);
  files[handle] = NULL;
}

void iwp_io_print(const char *text)
{
  (void)fputs(text, stdout);
}

void iwp_io_exit(int code)
{
  exit(code);
}
