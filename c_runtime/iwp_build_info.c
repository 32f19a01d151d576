/* SPDX-License-Identifier: BSD-3-Clause */
/* Build identification of one shared library, compiled once per precision (C99):
 * -DIWP_PRECISION=32|64 and -DIWP_SOURCES_HASH="<sha256>", the sha256 of the concatenated bytes
 * of generated/manifest.json's "hashed_sources" as the Makefile computed them at build time.
 * simulation/binding.py compares both with what it expects, to refuse a stale or wrong library. */
#include "iwp_runtime.h"

#ifndef IWP_PRECISION
#error "compile iwp_build_info.c with -DIWP_PRECISION=32 or -DIWP_PRECISION=64"
#endif
#ifndef IWP_SOURCES_HASH
#error "compile iwp_build_info.c with -DIWP_SOURCES_HASH=\"<sha256 of the hashed sources>\""
#endif

#if IWP_PRECISION == 32
int iwp_f32_precision_bits(void)
{
  return 32;
}

const char *iwp_f32_sources_hash(void)
{
  return IWP_SOURCES_HASH;
}
#elif IWP_PRECISION == 64
int iwp_f64_precision_bits(void)
{
  return 64;
}

const char *iwp_f64_sources_hash(void)
{
  return IWP_SOURCES_HASH;
}
#else
#error "IWP_PRECISION must be 32 or 64"
#endif
