/* QEMU TCG plugin: the instructions each call of one or more functions executes, from the entry
 * to the return into the caller's address range, written one line per call ("<entry index>
 * <instructions>") to out=PATH. Used by c_runtime/firmware/firmware.py to count every period of a
 * closed loop of 10^4+ calls: the per-instruction exec log does the same for a handful of calls
 * but writes a line per instruction (flushed), which is minutes for a long loop.
 *
 *   qemu-system-arm ... -plugin count_plugin.so,out=calls.txt,caller=0x100:0x180,entry=0x400,entry=0x520
 *
 * A translation block is counted whole when it executes (qemu_plugin_tb_n_insns): a call starts
 * with the block at the entry (a bl's target begins a block) and ends at the first block that
 * begins inside the caller (the return address begins one); an instruction skipped by its
 * condition counts as executed, as it does in the per-instruction log (firmware.py checks both
 * methods agree on the short runs). One vCPU (mps2): no locking.
 *
 * profile=K (optional) also writes, after the counts, the blocks the K-th call (0-based, of any
 * entry) executed: "block <vaddr> <instructions> <times>", to attribute one call's instructions to
 * source lines (firmware.py profile_call).
 *
 * Debian's QEMU exports the plugin API but ships no qemu-plugin.h, so the few declarations used are
 * written here; they follow the plugin API of QEMU_PLUGIN_VERSION 1 (QEMU 4.2 to 8.x). */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_CB_R_REGS, QEMU_PLUGIN_CB_RW_REGS };
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
uint64_t qemu_plugin_tb_vaddr(const struct qemu_plugin_tb *tb);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
void qemu_plugin_register_vcpu_tb_exec_cb(struct qemu_plugin_tb *tb, qemu_plugin_vcpu_udata_cb_t cb,
                                          enum qemu_plugin_cb_flags flags, void *userdata);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void *userdata);

__attribute__((visibility("default"))) int qemu_plugin_version = 1;

#define MAX_ENTRIES 8

typedef struct {
  uint64_t vaddr;
  uint64_t insns;
} block;

static uint64_t entries[MAX_ENTRIES];
static int n_entries;
static uint64_t caller_start, caller_end;
static FILE *out;
static int active = -1; /* the entry being counted, -1 between calls */
static uint64_t count;
static uint64_t calls;              /* calls finished so far */
static uint64_t profiled = UINT64_MAX; /* the call whose blocks are recorded */

#define MAX_PROFILE 4096
typedef struct {
  const block *b;
  uint64_t times;
} profile_entry;
static profile_entry profile[MAX_PROFILE];
static int n_profile;

static void record_block(const block *b)
{
  for (int i = 0; i < n_profile; ++i) {
    if (profile[i].b == b) {
      profile[i].times += 1u;
      return;
    }
  }
  if (n_profile < MAX_PROFILE) {
    profile[n_profile].b = b;
    profile[n_profile].times = 1u;
    ++n_profile;
  }
}

static void on_exec(unsigned int vcpu, void *userdata)
{
  const block *b = userdata;
  (void)vcpu;
  if (active >= 0) {
    if (b->vaddr >= caller_start && b->vaddr < caller_end) {
      fprintf(out, "%d %" PRIu64 "\n", active, count);
      active = -1;
      calls += 1u;
    } else {
      count += b->insns;
      if (calls == profiled) {
        record_block(b);
      }
    }
    return;
  }
  for (int i = 0; i < n_entries; ++i) {
    if (b->vaddr == entries[i]) {
      active = i;
      count = b->insns;
      if (calls == profiled) {
        record_block(b);
      }
      return;
    }
  }
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
  block *b = malloc(sizeof *b); /* one per translation: a few thousand blocks per run */
  (void)id;
  if (b == NULL) {
    abort();
  }
  b->vaddr = qemu_plugin_tb_vaddr(tb);
  b->insns = qemu_plugin_tb_n_insns(tb);
  qemu_plugin_register_vcpu_tb_exec_cb(tb, on_exec, QEMU_PLUGIN_CB_NO_REGS, b);
}

static void on_plugin_exit(qemu_plugin_id_t id, void *userdata)
{
  (void)id;
  (void)userdata;
  if (active >= 0) {
    fprintf(out, "%d unfinished\n", active);
  }
  for (int i = 0; i < n_profile; ++i) {
    fprintf(out, "block %#" PRIx64 " %" PRIu64 " %" PRIu64 "\n", profile[i].b->vaddr, profile[i].b->insns,
            profile[i].times);
  }
  fclose(out);
}

__attribute__((visibility("default"))) int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info,
                                                               int argc, char **argv);
__attribute__((visibility("default"))) int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info,
                                                               int argc, char **argv)
{
  const char *path = NULL;
  (void)info;
  for (int i = 0; i < argc; ++i) {
    if (strncmp(argv[i], "out=", 4) == 0) {
      path = argv[i] + 4;
    } else if (strncmp(argv[i], "entry=", 6) == 0 && n_entries < MAX_ENTRIES) {
      entries[n_entries++] = strtoull(argv[i] + 6, NULL, 0);
    } else if (strncmp(argv[i], "profile=", 8) == 0) {
      profiled = strtoull(argv[i] + 8, NULL, 0);
    } else if (strncmp(argv[i], "caller=", 7) == 0) {
      char *end;
      caller_start = strtoull(argv[i] + 7, &end, 0);
      caller_end = *end == ':' ? strtoull(end + 1, NULL, 0) : 0;
    } else {
      fprintf(stderr, "count_plugin: unknown argument %s (expected out=, caller=START:END, entry=, profile=)\n",
              argv[i]);
      return -1;
    }
  }
  if (path == NULL || n_entries == 0 || caller_end <= caller_start) {
    fprintf(stderr, "count_plugin: expected out=PATH, caller=START:END and at least one entry=ADDR\n");
    return -1;
  }
  out = fopen(path, "w");
  if (out == NULL) {
    fprintf(stderr, "count_plugin: cannot write %s\n", path);
    return -1;
  }
  qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
  qemu_plugin_register_atexit_cb(id, on_plugin_exit, NULL);
  return 0;
}
