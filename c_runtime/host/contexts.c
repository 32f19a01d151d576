/* Two contexts on one state, as firmware has them (issue 19), interleaved deterministically: the
 * main context (the writer task) changes the parameters while the x86-64 trap flag single-steps
 * it, and the SIGTRAP handler after every one of its instructions is the timer interrupt: it runs
 * one period (the pattern's _take_params, then _step_counts) and checks that the parameters the
 * state holds are one whole set, the old or the new, never a mix. So every instruction boundary of
 * the writer (between every field and byte it writes) gets a period, synchronised on the traps,
 * not on a timer. Hand-written host harness, not firmware; selected as counts_loop.c
 * (-D_GNU_SOURCE for REG_EFL -DIWP_CONTROLLER=rac -DIWP_PRECISION_TAG=f32 -DIWP_FAULT_MASK=...
 * -include iwp_rac_f32.h).
 *
 * contexts MODE ROUNDS
 *   slot      _stage_params of set B, then A, ... ROUNDS times, the handler calls _take_params
 *             before each step; one round stages a set _check_params refuses
 *   critical  _set_params inside a critical section (a flag the handler honours as a masked IRQ:
 *             the period waits until the section ends, as a pended interrupt does)
 *   unmasked  _set_params with no critical section: the harness's own check (tears expected)
 * Prints "periods N", "inside N" (periods that preempted the writer while the slot was odd, or
 * inside _set_params), "torn N" (periods whose parameters mixed two sets), "faults N", "stale N"
 * (the first period after a writer returned not running on the set it left), "refused N" (writer
 * calls refused), "kept N" (periods after a refused stage still on the old set). */
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <ucontext.h>

#include "controller_select.h"

#define TRAP_FLAG 0x100

enum mode { SLOT, CRITICAL, UNMASKED };

static IWP_PARAMS set_a, set_b, set_bad;
static IWP_STATE state;
static enum mode mode;
static uint32_t tick;
static volatile sig_atomic_t stepping, masked, pending, in_writer;
static long periods, inside, torn, faults, stale, refused, kept;
static const IWP_PARAMS *old_set, *new_set;

static void set_trap_flag(void)
{
  __asm__ volatile("pushfq\n\torq $0x100, (%%rsp)\n\tpopfq" ::: "memory", "cc");
}

static void clear_trap_flag(void)
{
  __asm__ volatile("pushfq\n\tandq $-257, (%%rsp)\n\tpopfq" ::: "memory", "cc");
}

/* one period of the timer interrupt */
static void period(void)
{
  IWP_OUTPUT out;
  uint32_t status = 0u;
  if (mode == SLOT) {
    status = IWP_TAKE_PARAMS(&state);
  }
  if (in_writer && ((mode != SLOT) || ((state.staged_sequence & 1u) != 0u))) {
    ++inside;
  }
  if (memcmp(&state.params, old_set, sizeof *old_set) != 0 && memcmp(&state.params, new_set, sizeof *new_set) != 0) {
    ++torn;
  }
  /* a hanging pendulum, the wheel at rest: every step is a good reading */
  status |= IWP_STEP_COUNTS(&state, (int32_t)(state.params.pendulum_counts_per_rev / 2u), 0, tick, &out);
  tick += 1u;
  if ((status & IWP_FAULT_MASK) != 0u) {
    ++faults;
  }
  ++periods;
}

static void on_trap(int signal_number, siginfo_t *info, void *context)
{
  ucontext_t *uc = context;
  (void)signal_number;
  (void)info;
  if (!stepping) {
    uc->uc_mcontext.gregs[REG_EFL] &= ~(greg_t)TRAP_FLAG;
    return;
  }
  if (masked) {
    pending = 1; /* the interrupt is held off; it runs when the section ends */
    return;
  }
  period();
}

/* the writer's call, single-stepped: a period after each of its instructions */
static uint32_t write_params(const IWP_PARAMS *next)
{
  uint32_t status;
  in_writer = 1;
  stepping = 1;
  set_trap_flag();
  if (mode == SLOT) {
    status = IWP_STAGE_PARAMS(&state, next);
  } else if (mode == CRITICAL) {
    masked = 1; /* __disable_irq() */
    status = IWP_SET_PARAMS(&state, next);
    masked = 0; /* __enable_irq() */
  } else {
    status = IWP_SET_PARAMS(&state, next);
  }
  clear_trap_flag();
  stepping = 0;
  in_writer = 0;
  if (pending) {
    pending = 0;
    period();
  }
  return status;
}

int main(int argc, char **argv)
{
  long rounds = argc > 2 ? atol(argv[2]) : 4;
  long r;
  struct sigaction action;
  if (argc < 2 || (strcmp(argv[1], "slot") != 0 && strcmp(argv[1], "critical") != 0 &&
                   strcmp(argv[1], "unmasked") != 0)) {
    fprintf(stderr, "usage: contexts slot|critical|unmasked [ROUNDS]\n");
    return 2;
  }
  mode = strcmp(argv[1], "slot") == 0 ? SLOT : strcmp(argv[1], "critical") == 0 ? CRITICAL : UNMASKED;
  IWP_DEFAULT_PARAMS(&set_a);
  IWP_DEFAULT_PARAMS(&set_b);
  /* set B: every field that is not a count's meaning changed where its interval allows (the check
   * compares whole sets byte for byte), and the pendulum's counts per revolution (a re-prime) */
  set_b.saturation = set_a.saturation * (IWP_REAL)0.5;
  set_b.max_angle = set_a.max_angle * (IWP_REAL)0.5;
  set_b.velocity_cutoff_hz = set_a.velocity_cutoff_hz * (IWP_REAL)0.5;
  set_b.pendulum_counts_per_rev = set_a.pendulum_counts_per_rev * 2u;
  set_b.reprime_after_faults = set_a.reprime_after_faults + 1u;
  set_bad = set_b;
  set_bad.saturation = -set_b.saturation; /* check_params refuses it */
  if (IWP_INIT(&state, &set_a) != 0u || IWP_INIT(&state, &set_b) != 0u || IWP_INIT(&state, &set_a) != 0u) {
    fprintf(stderr, "contexts: init refused the parameters\n");
    return 3;
  }
  memset(&action, 0, sizeof action);
  action.sa_sigaction = on_trap;
  action.sa_flags = SA_SIGINFO;
  sigemptyset(&action.sa_mask);
  sigaction(SIGTRAP, &action, NULL);
  old_set = &set_a;
  new_set = &set_a;
  period(); /* the first reading */
  for (r = 0; r < rounds; ++r) {
    const IWP_PARAMS *next = (r % 2 == 0) ? &set_b : &set_a;
    uint32_t status;
    new_set = next;
    status = write_params(next);
    if (status != 0u) {
      fprintf(stderr, "contexts: the writer's call returned %u\n", (unsigned)status);
      return 3;
    }
    period(); /* the next period runs on the set the writer left */
    if (memcmp(&state.params, next, sizeof *next) != 0) {
      ++stale;
    }
    old_set = next;
    if (mode == SLOT && r == 0) {
      /* a refused set: nothing staged, the periods keep the set they run on */
      new_set = old_set;
      if (write_params(&set_bad) != 0u) {
        ++refused;
      }
      period();
      if (memcmp(&state.params, old_set, sizeof *old_set) == 0) {
        ++kept;
      }
    }
  }
  printf("periods %ld\ninside %ld\ntorn %ld\nfaults %ld\nstale %ld\nrefused %ld\nkept %ld\n", periods, inside, torn,
         faults, stale, refused, kept);
  return 0;
}
