"""How the experiment of section 6 draws and measures its runs, declared once.

simulation/experiment.py runs every controller `runs` times with these; the kit's example mains
(codegen/examples.py) reproduce its run 1 in C, so both read them from here (numpy only, so the
binding can import it without SymPy or codegen):

* SUBSTEPS: RK4 sub-steps per sampling period (the plant is integrated in double, input held);
* encoder_phases(runs): the encoder phase offsets (pendulum, wheel) in [0, 1) counts, row i for
  run i + 1 of every controller, drawn from numpy.random.default_rng(PHASE_SEED);
* WINDOW, WINDOW_EPS: the metrics (Table 2) are taken over the samples t_k with
  WINDOW[0] <= t_k <= WINDOW[1], widened by WINDOW_EPS because t_k = k T in floating point
  (5000 x 0.001 may land a hair below 5).
"""
import numpy as np

SUBSTEPS = 10
PHASE_SEED = 0
WINDOW = (5.0, 10.0)  # s
WINDOW_EPS = 1e-9


def encoder_phases(runs, phase_seed=PHASE_SEED):
    """(runs, 2) encoder phase offsets in [0, 1) counts: row i for run i + 1 of every controller."""
    return np.random.default_rng(phase_seed).uniform(0.0, 1.0, size=(runs, 2))


def in_window(t):
    """The samples the metrics are taken over (t: a numpy array of sample times)."""
    return (t >= WINDOW[0] - WINDOW_EPS) & (t <= WINDOW[1] + WINDOW_EPS)
