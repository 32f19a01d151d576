// SPDX-License-Identifier: BSD-3-Clause
// `make bench` section 1: one batch of closed-loop runs as run_many makes it (iwp_P_run_batch_C,
// the Table 2 summary, no log), for callgrind to split into the controller step, the plant and the
// rest. Reads the run's iwp_sim_options and params structs as bytes (written by
// tests/bench/closed_loop.py from the binding), so the run is the binding's to the bit.
//   closed_loop LIBRARY PRECISION CONTROLLER INPUTS N_STEPS
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <dlfcn.h>

#include "iwp_runtime.h"

using run_batch_fn = long (*)(const iwp_sim_options *, const void *, long, long, long,
                              const iwp_sim_log *, const iwp_sim_summary *, long *);

int main(int argc, char **argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: closed_loop LIBRARY PRECISION CONTROLLER INPUTS N_STEPS\n");
    return 2;
  }
  void *lib = dlopen(argv[1], RTLD_NOW);
  if (lib == nullptr) {
    std::fprintf(stderr, "closed_loop: %s\n", dlerror());
    return 1;
  }
  char name[128];
  std::snprintf(name, sizeof name, "iwp_%s_run_batch_%s", argv[2], argv[3]);
  auto run_batch = reinterpret_cast<run_batch_fn>(dlsym(lib, name));
  FILE *in = std::fopen(argv[4], "rb");
  if (run_batch == nullptr || in == nullptr) {
    std::fprintf(stderr, "closed_loop: no %s in %s or no %s\n", name, argv[1], argv[4]);
    return 1;
  }
  iwp_sim_options opt;
  std::vector<unsigned char> params(1 << 16);
  const bool read = std::fread(&opt, sizeof opt, 1, in) == 1 && std::fread(params.data(), 1, params.size(), in) > 0;
  std::fclose(in);
  const long n = std::atol(argv[5]);
  std::vector<double> y(static_cast<size_t>(n)), tau(static_cast<size_t>(n));
  long count = 0, saturated = 0, faults = 0, code = 0;
  double e1_max = 0.0, wheel = 0.0;
  uint8_t finite = 0;
  const iwp_sim_summary summary = {{5.0, 10.0}, y.data(), tau.data(), &count, &e1_max, &wheel,
                                   &saturated, &faults, &finite};
  if (!read || run_batch(&opt, params.data(), 0, 1, n, nullptr, &summary, &code) != 1 || code != n) {
    std::fprintf(stderr, "closed_loop: the run failed (%ld)\n", code);
    return 1;
  }
  std::printf("%ld periods, e1_max %.6g, faults %ld\n", n, e1_max, faults);
  return 0;
}
