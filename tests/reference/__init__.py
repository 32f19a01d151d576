"""Independent numpy reference simulator of the inertia wheel pendulum experiment.

The "second opinion" against which the generated C is cross-checked. It is written straight
from the paper (Moreno-Valenzuela et al. 2016, section 6 and equations (1)-(69)), the team's notes
on it (docs/paper_notes.md) and the runtime contract of the generated C; it deliberately imports NOTHING from derive/,
codegen/ or generated/ (it reads configs/*.toml itself with tomllib).

Modules:
    config       configs/*.toml -> a flat dict of plain numbers (``load``)
    plant        the IWP dynamics (NOTES "Model") and classic RK4 under a zero-order hold
    measurement  quantising encoders and the backward-difference + low-pass velocity estimator
    controllers  PID (67), model-based (22), RAC (51)+(63 corrected), NNC (39)-(40)+(43), one
                 step each; ``one_step`` is the vectorised batch API for cross-checks
    simulate     the closed loop, ``simulate(controller, params, n_steps, ideal=...)``
"""
from .config import load, load_plants, CONFIG_DIR
from .plant import phi_from_theta, deriv, rk4_step, integrate_zoh, energy
from .measurement import Encoder, VelocityEstimator, quantize
from .controllers import CONTROLLERS, adaptive_size, initial_adaptive, one_step, nn_weights, prepare
from .simulate import simulate, rms

__all__ = [
    "load", "load_plants", "CONFIG_DIR",
    "phi_from_theta", "deriv", "rk4_step", "integrate_zoh", "energy",
    "Encoder", "VelocityEstimator", "quantize",
    "CONTROLLERS", "adaptive_size", "initial_adaptive", "one_step", "nn_weights", "prepare",
    "simulate", "rms",
]
