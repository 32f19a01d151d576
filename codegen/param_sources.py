"""Where a config holds each C parameter field: the one table of parameter <-> config key.

Read by config validation (codegen/config.py: the values it checks the constraints on, the keys its
messages name), by the controllers (codegen/controllers.py: Param.config_key, hence the spec's
config_key) and by the binding (simulation/params.py: params_from_config reads a config at the
spec's config_key through value_at). The units, intervals and reasons are codegen/param_ranges.py's,
by the same names. Pure Python (dataclasses only): a run imports it.
"""
from dataclasses import dataclass


@dataclass(frozen=True)
class FieldSource:
    """Where a loaded config holds one C parameter field (or config-only constraint name)."""
    path: str                # the attribute path of a Config: "gains.kp", "plant.theta[0:4]" (a slice),
    #                          "nnc.n_diag" (a property), "nnc.input_weights()" (drawn: no config value)
    key: str | None = None   # the key a user writes in the file, named in messages (default: path)
    # False: config validation checks the field with messages of its own (the RAC's box, per entry
    # in the file's [low, high] pairs), so the field-wise constraints leave it out
    in_constraints: bool = True

    @property
    def shown(self):
        return self.key or self.path


# max_angle is a code constant, in no row.
PARAMETER_SOURCES = {
    "period": FieldSource("timing.period"), "saturation": FieldSource("actuator.saturation"),
    "gravity": FieldSource("plant.gravity"), "ref_amplitude": FieldSource("trajectory.amplitude"),
    "ref_frequency": FieldSource("trajectory.frequency"), "ref_offset": FieldSource("trajectory.offset"),
    **{name: FieldSource(f"measurement.{name}") for name in (
        "velocity_cutoff_hz", "max_pendulum_speed", "max_wheel_speed", "pendulum_counts_per_rev",
        "wheel_counts_per_rev", "pendulum_zero_count", "counter_bits", "reprime_after_faults")},
    **{name: FieldSource(f"gains.{name}") for name in ("kp", "kd", "ki", "alpha", "delta", "conditional_integration",
                                                           "wheel_regulation")},
    "theta": FieldSource("plant.theta[0:4]", "plant theta"), "coulomb": FieldSource("plant.coulomb"),
    "gamma": FieldSource("rac.gamma"), "theta_hat0": FieldSource("rac.theta_hat0"),
    "theta_hat_min": FieldSource("rac.theta_hat_min", "rac.theta_hat_box", in_constraints=False),
    "theta_hat_max": FieldSource("rac.theta_hat_max", "rac.theta_hat_box", in_constraints=False),
    "kappa": FieldSource("nnc.kappa"), "n_gain": FieldSource("nnc.n_diag", "nnc.n_gain"),
    "v": FieldSource("nnc.input_weights()", "nnc.v_bound"),
    "w_hat_bound": FieldSource("nnc.w_hat_bound"), "mu": FieldSource("nnc.mu"),
    "dq1": FieldSource("initial.dq1"), "dq2": FieldSource("initial.dq2"),
}
MISSING = object()  # value_at: the config has nothing at that path


def value_at(cfg, path):
    """What a config (a Config, or a dict of validated sections) holds at a FieldSource path;
    MISSING where it has no such section or attribute."""
    path, _, window = path.partition("[")
    call = path.endswith("()")
    section, *rest = path.removesuffix("()").split(".")
    obj = cfg.get(section, MISSING) if isinstance(cfg, dict) else getattr(cfg, section, MISSING)
    for part in rest:
        if obj is None or obj is MISSING or not hasattr(obj, part):
            return MISSING
        obj = getattr(obj, part)
    if obj is None or obj is MISSING:
        return MISSING
    if call:
        obj = obj()
    if window:
        lo, hi = window.rstrip("]").split(":")
        obj = obj[int(lo):int(hi)]
    return obj
