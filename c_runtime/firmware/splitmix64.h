/* splitmix64: the random arguments of mathcheck.c and refcheck.c (seeded by their callers). */
#ifndef IWP_TESTS_SPLITMIX64_H
#define IWP_TESTS_SPLITMIX64_H
#include <stdint.h>

static uint64_t rng_state;
static uint64_t next_random(void)
{
  uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}
#endif
