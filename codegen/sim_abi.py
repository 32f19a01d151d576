"""The simulator's ABI structs (c_runtime/iwp_runtime.h: iwp_sim_options, _log, _summary) as data.

Declared once here, field by field in the header's order, for any plant: a field's count is a
number or one of the plant's dimensions (NTHETA, NX, NQ, NENC of plant.spec.json), and a name in
braces is one field per plant channel ({channel}), per constant ({constant}) or of the actuated
coordinate's channel ({actuated}); `sim_structs(plant)` resolves them for one plant (a
`PlantShape`), SIM_STRUCTS for the IWP. The layout table of each precision
(generated/sim/iwp_layout_P.c, codegen/render.py) lists every field's offset and size with
offsetof, so a field this table names and the header lacks fails the kit's build; the binding
(simulation/structs.py) builds its ctypes structures from the same rows and compares them with
the library's table at load, field by field, as it does the controllers'. The options' rules
are here too (OPTION_RULES). Pure Python.
"""
from dataclasses import dataclass


@dataclass(frozen=True)
class PlantShape:
    """What the simulator's ABI depends on of a plant (plant.spec.json's prefix, dims and names)."""
    c_prefix: str
    dims: dict                 # NQ, NX, NTHETA, NENC
    channels: tuple            # the encoder channels' names, in order
    constants: tuple           # the constants' C names (their config keys' last part)
    actuated_channel: str      # the channel on the actuated coordinate

    @classmethod
    def of_spec(cls, spec):
        """From plant.spec.json's parsed dict."""
        actuated = {c["q"]["name"] for c in spec["coordinates"] if c["role"] == "actuated"}
        return cls(spec["c_prefix"], dict(spec["dims"]), tuple(c["name"] for c in spec["channels"]),
                   tuple(k["config_key"].rsplit(".", 1)[-1] for k in spec["constants"]),
                   next(c["name"] for c in spec["channels"] if c["coordinate"] in actuated))


# the paper's plant (derive/plants/iwp.py; tests/test_plant_model.py checks its plant.spec.json agrees)
IWP = PlantShape("iwp_", {"NQ": 2, "NX": 4, "NTHETA": 5, "NENC": 2}, ("pendulum", "wheel"), ("gravity",), "wheel")

# (struct, ((field, C type, count), ...)); a pointer's count is 1 (what it points to is the caller's)
SIM_FIELDS = (
    ("sim_options", (("theta", "double", "NTHETA"), ("{constant}", "double", 1), ("x0", "double", "NX"),
                     ("period", "double", 1), ("substeps", "int", 1), ("ideal_measurement", "int", 1),
                     ("{channel}_counts", "double", 1),
                     ("encoder_phase", "double", "NENC"), ("t0", "double", 1), ("coulomb", "double", "NQ"),
                     ("{channel}_noise", "double", 1), ("delay", "double", 1), ("jitter", "double", 1),
                     ("seed", "uint64_t", 1))),
    ("sim_log", (("t", "double *", 1), ("q", "double *", 1), ("dq", "double *", 1), ("qd", "double *", 1),
                 ("y", "double *", 1), ("tau", "double *", 1), ("adaptive", "double *", 1),
                 ("status", "uint32_t *", 1))),
    ("sim_summary", (("window", "double", 2), ("y_window", "double *", 1), ("tau_window", "double *", 1),
                     ("window_count", "long *", 1), ("e1_max", "double *", 1),
                     ("{actuated}_speed_peak", "double *", 1), ("saturated", "long *", 1),
                     ("faults", "long *", 1), ("finite", "uint8_t *", 1))),
)


def expand(name, plant):
    """The field names a declared name stands for on plant (one, or one per channel/constant)."""
    if "{channel}" in name:
        return [name.replace("{channel}", c) for c in plant.channels]
    if "{constant}" in name:
        return [name.replace("{constant}", c) for c in plant.constants]
    return [name.replace("{actuated}", plant.actuated_channel)]


def count_of(count, plant):
    return plant.dims[count] if isinstance(count, str) else count


def sim_structs(plant=IWP):
    """(struct C name, ((field, C type, count), ...)) of plant's simulator ABI."""
    return tuple((f"{plant.c_prefix}{struct}",
                  tuple((name, ctype, count_of(count, plant)) for declared, ctype, count in fields
                        for name in expand(declared, plant)))
                 for struct, fields in SIM_FIELDS)


SIM_STRUCTS = sim_structs(IWP)
LAYOUT_FUNCTION = "iwp_{precision}_layout_sim"  # its rows: structure = the struct's C name

# The rules a run's options must meet, declared once as data: the binding evaluates them in
# Python (simulation/sim_options.py, one run or a batch's columns) and the simulator in C++ (the
# IWP_SIM_OPTIONS_VALID macro rendered into sim/iwp_controllers.h, which iwp_sim.hpp's
# valid_options expands).
@dataclass(frozen=True)
class OptionRule:
    what: str                     # what a value must be, in the messages
    finite: bool = True           # finite in every run (else only where the range binds)
    low: float | None = None      # the range, finite values only; None: unbounded
    low_inclusive: bool = True
    high: float | None = None
    high_inclusive: bool = True
    encoders_only: bool = False   # the range binds only runs with encoders (ideal_measurement 0)

    def c_conditions(self, v, opt, finite="finite"):
        """C conditions that all hold for a valid double v of the options pointer opt."""
        out = [f"{finite}({v})"] if self.finite else []
        bounds = [f"{v} {'>=' if self.low_inclusive else '>'} {self.low!r}"] if self.low is not None else []
        bounds += [f"{v} {'<=' if self.high_inclusive else '<'} {self.high!r}"] if self.high is not None else []
        if not self.finite:
            bounds.insert(0, f"{finite}({v})")
        if bounds:
            both = " && ".join(bounds)
            out.append(f"({opt}->ideal_measurement || ({both}))" if self.encoders_only else f"({both})")
        return out


OPTION_RULES = {
    "finite": OptionRule("a finite number"),
    "positive": OptionRule("a positive finite number", low=0.0, low_inclusive=False),
    "count": OptionRule("a finite number >= 1", finite=False, low=1.0, encoders_only=True),
    "phase": OptionRule("a number in [0, 1)", low=0.0, high=1.0, high_inclusive=False, encoders_only=True),
    "nonnegative": OptionRule("a finite number >= 0", low=0.0),
    "delay": OptionRule("a fraction of a period in [0, 1]", low=0.0, high=1.0),
    "jitter": OptionRule("a fraction of a period in [0, 0.5)", low=0.0, high=0.5, high_inclusive=False),
}
# the real-valued options of iwp_sim_options: (option, entries or None for a number, rule)
REAL_FIELDS = (("theta", "NTHETA", "finite"), ("{constant}", None, "finite"), ("x0", "NX", "finite"),
               ("period", None, "positive"), ("t0", None, "finite"), ("encoder_phase", "NENC", "phase"),
               ("{channel}_counts", None, "count"),
               ("coulomb", "NQ", "nonnegative"), ("{channel}_noise", None, "nonnegative"), ("delay", None, "delay"),
               ("jitter", None, "jitter"))
# The measurement and timing disturbances (0: none, today's loop to the bit): encoder noise (a
# Gaussian error of each reading, standard deviation in counts), computation delay (tau applied
# `delay` periods after its sample) and sampling jitter (each sample `jitter` periods early or
# late at most, uniformly; the controller still sees the nominal tick t0 + k T); their draws come
# from `seed` (uint64, one stream per run). A new tau must reach the plant before the next sample:
# delay + 2 jitter <= 1 (DISTURBANCE_RULE). Only the IWP simulator (iwp_sim.hpp) models them; a
# plant-generic simulator (plant_sim.hpp) refuses any but 0.
DISTURBANCES = ("{channel}_noise", "delay", "jitter")
DISTURBANCE_RULE = "delay + 2 jitter <= 1 (the new tau reaches the plant before the next sample)"
SEED_MAX = 2**64 - 1


def real_options(plant=IWP):
    """REAL_FIELDS resolved for plant: (option, entries or None, rule)."""
    return tuple((name, None if entries is None else count_of(entries, plant), rule)
                 for declared, entries, rule in REAL_FIELDS for name in expand(declared, plant))


REAL_OPTIONS = real_options(IWP)
SUBSTEPS_MIN = 1  # RK4 sub-steps per period, an int of at least this


def options_conditions(finite="finite", opt="(o)", plant=IWP, disturbances=True):
    """The C conditions that all hold for valid options of plant (a pointer expression opt, a
    finite(x) predicate given): one per value in real_options' order, then the sub-steps' bound
    and the disturbances' (DISTURBANCE_RULE; disturbances=False: a simulator that models none
    requires each to be 0)."""
    terms = []
    for key, entries, rule in real_options(plant):
        for v in ([f"{opt}->{key}[{i}]" for i in range(entries)] if entries else [f"{opt}->{key}"]):
            terms += OPTION_RULES[rule].c_conditions(v, opt, finite)
    if disturbances:
        extra = [f"{opt}->delay + 2.0 * {opt}->jitter <= 1.0"]
    else:
        extra = [f"{opt}->{name} == 0.0" for declared in DISTURBANCES for name in expand(declared, plant)]
    return [*terms, f"{opt}->substeps >= {SUBSTEPS_MIN}", *extra]
