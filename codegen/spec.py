"""The one description of a generated controller: a typed spec per controller and precision.

Like acados' JSON problem description, the spec is plain data written beside the C as
generated/<controller>/iwp_<controller>_<precision>.spec.json, and it is what every consumer
reads: the Jinja templates render the header and the source from it (plus the kernels' printed
bodies), c_runtime's controller list and layout tables are rendered from the specs, and the
ctypes binding (simulation/binding.py) builds its structures from the JSON without SymPy.

Contents: the parameters (name, C type, unit, default, valid interval, doc, the config key it
comes from), the constraints between them, the dimension macros, the state and output layouts,
the status bits, the adaptive state, the kernels (paper equations, inputs, outputs, printed C), the
step plan, the fault contract and what else the templates read (math, storage reuse, vector maps,
banner notes). The types, SPEC_VERSION and the loading are codegen/spec_schema.py's (pure: the
binding and the fuzz contract read them without SymPy); this module fills them from derive/.
"""
import math

from derive import measurement, reference

from . import controllers as controllers_module, param_ranges, resources, spec_schema
from .spec_schema import PARAMS_ARGUMENT, SPEC_VERSION

# Status bits every generated step returns; bit values are part of the C ABI (128 is
# PROJECTED_BIT below, declared only with a projection, so FAULT_TICK is 256).
STATUS_BITS = (
    ("STATUS_OK", 0, "the output is the control law's value"),
    ("STATUS_SATURATED", 1, "the output was clamped to +-saturation"),
    ("FAULT_NONFINITE_INPUT", 2, "a NaN or Inf measurement, reference or state: 0 V"),
    ("FAULT_ENCODER_JUMP", 4, "an encoder step above max speed x T: 0 V"),
    ("FAULT_NONFINITE_OUTPUT", 8, "a non-finite law, adaptation rate or estimate: 0 V"),
    ("FAULT_BAD_PARAMS", 16, "init or set_params refused the parameters"),
    ("FAULT_NOT_INITIALISED", 32, "no successful init yet: 0 V"),
    ("FAULT_ANGLE_RANGE", 64, "an encoder reading beyond +-max_angle: 0 V"),
    ("FAULT_TICK", 256, "_step_counts: a tick that did not advance: 0 V"),
    ("FAULT_BUILD_FLAGS", 1024, "_init: this file was compiled with contraction (FMA), reassociation or "
                                "reciprocal math in effect (its probe), which change the bits: rebuild without "
                                "the flag (-ffp-contract=off; no -ffp-contract=fast, -freciprocal-math, "
                                "-funsafe-math-optimizations)"),
    ("STATUS_REPRIMED", 512, "the measurement chain restarted at this reading (the fault contract says when): "
                             "accepted without the jump check, velocity estimates from 0; not a fault"),
)
FAULT_MASK = sum(value for name, value, _ in STATUS_BITS if name.startswith("FAULT_"))
# Reported, and so declared in a spec, only by a controller generated with a projection (beyond
# the paper, off by default: the other specs and their C stay the paper's law byte for byte).
PROJECTED_BIT = ("STATUS_PROJECTED", 128, "an adaptive estimate left its projection box and was clipped "
                 "onto it (not a fault)")

# The measurement parameters whose change by _set_params re-primes _step_counts (the counts
# change meaning: count_position is in the old resolution, from the old zero, modulo the old width).
def count_meaning(channels=controllers_module.IWP_CHANNELS):
    return (*(f"{c}_counts_per_rev" for c in channels), f"{channels[0]}_zero_count", "counter_bits")


COUNT_MEANING = count_meaning()

# The fault contract, stated once; rendered into every header and README's section.
FAULT_CONTRACT = {
    "on_fault": "A step that reports a fault bit outputs tau = 0 V and leaves every state field "
                "(parameters, estimator, adaptive states, counters) as it was, except "
                "consecutive_faults (below).",
    "moves": [{"field": "consecutive_faults",
               "when": "a fault in _step, _step_reference or _step_counts (not _step_full)",
               "why": "it counts the periods since the last committed reading: _step's encoder check allows "
                      "max_speed x T x (1 + consecutive_faults) and its difference quotient divides by that "
                      "time (_step_counts divides by the ticks between its readings instead); once it reaches "
                      "K = reprime_after_faults the next reading re-primes (below); it stops at UINT32_MAX."}],
    "commit": "A step commits its new state (q_prev, dq_est, primed, the adaptive estimates, "
              "consecutive_faults = 0) only once the whole step succeeded; SATURATED and REPRIMED are "
              "not faults.",
    "reference": "A reading that can never be valid (NaN, Inf, beyond +-max_angle) is refused and never "
                 "becomes the estimator's reference q_prev.",
    "reprime": "Faults do not latch: a re-prime restarts the measurement chain at one reading, which is "
               "accepted without the jump check, with the velocity estimates starting again from 0 (the law "
               "runs, the adaptive states are kept) and STATUS_REPRIMED in the status. It happens at the "
               "first reading that can be valid after K = reprime_after_faults consecutive faulted steps "
               "(a persistent encoder offset or a glitched first reading becomes the new position instead "
               "of passing a window that widens with every unanswered period); at a _step_counts tick more "
               "than tick_span periods after the last committed one (a pause the counters cannot resolve: "
               "a breakpoint, a flash erase, a tick counter that went back), where the angles continue by "
               "the counters' shortest differences; and at the first _step_counts reading after a "
               "_set_params that changed {count_meaning}, where the angles are read "
               "from the counters as at the first reading.",
    "recovery": [
        {"bit": "FAULT_NONFINITE_INPUT", "next": "that reading only: the next good reading is accepted, "
         "at once if its step from the last committed one is valid, else re-primed, within K + 1 periods"},
        {"bit": "FAULT_ANGLE_RANGE", "next": "as FAULT_NONFINITE_INPUT: within K + 1 periods"},
        {"bit": "FAULT_ENCODER_JUMP", "next": "a glitch: the next good reading is accepted at once (its step "
         "from the last committed reading is valid); a persistent offset or a glitched first reading: "
         "K faulted periods, then the re-prime, within K + 1 periods"},
        {"bit": "FAULT_NONFINITE_OUTPUT", "next": "nothing was committed and the committed state is finite: "
         "the next reading at which the law and the adaptation are finite is accepted; after K faulted "
         "periods the re-prime evaluates the law with the velocity estimates at 0"},
        {"bit": "FAULT_TICK", "next": "that call only: the next reading whose tick advanced is accepted "
         "(within K + 1 periods, as any fault)"},
        {"bit": "FAULT_NOT_INITIALISED", "next": "every step until a successful _init"},
        {"bit": "FAULT_BAD_PARAMS", "next": "that _init or _set_params only: the state is as it was (after a "
         "refused _set_params the steps run on the previous parameters)"},
        {"bit": "FAULT_BUILD_FLAGS", "next": "every _init of that build: the state stays uninitialised (its steps "
         "report FAULT_NOT_INITIALISED) until the file is rebuilt without the flag"},
    ],
    "counts": "_step_counts keeps its own readings (count_prev, count_position, tick_prev, ref_phase, "
              "counts_primed) and commits them with the rest; after a fault the next reading is "
              "differenced against the last committed one over the ticks between them, and the reference "
              "phase advances by those ticks (a re-prime too: the trajectory keeps its phase).",
    "contexts": "One context per state: no function is reentrant on a state, so call them from one context "
                "at a time (the step from the timer interrupt). To change the parameters from another context "
                "(a task), call _set_params inside a critical section that masks the stepping interrupt (on a "
                "Cortex-M __disable_irq() and __enable_irq(), or that IRQ masked in the NVIC; it holds the "
                "interrupt off for one copy of the params struct and its derived fields), or hand the validated "
                "struct to the interrupt, which calls _set_params before its next step. *out is written during "
                "the step: read it from another context in the same critical section.",
    "params": "_init validates the parameters and copies them into the state; every step uses that "
              "copy, so editing the caller's struct after _init changes nothing. _set_params validates "
              "and swaps in new parameters between steps, keeping the estimator and the adaptive "
              "states; on FAULT_BAD_PARAMS the state is left as it was.",
}


_REPRIME_TEXT = FAULT_CONTRACT["reprime"]
FAULT_CONTRACT["reprime"] = _REPRIME_TEXT.format(count_meaning=", ".join(COUNT_MEANING))  # the IWP's


def fault_contract(channels, moves):
    """FAULT_CONTRACT for a plant's encoder channels, with the state fields a _set_params moves."""
    meaning = count_meaning(channels)
    return {**FAULT_CONTRACT, "reprime": _REPRIME_TEXT.format(count_meaning=", ".join(meaning)),
            "set_params_moves": moves, "count_meaning": list(meaning)}


def _interval(p):
    """The valid interval of a field: codegen/param_ranges' (physics, with its reason), else the
    Param's own (an extension's field param_ranges does not name)."""
    known = param_ranges.PARAMETER_INTERVALS.get(p.name)
    if known is None:
        lower, lower_inclusive, upper, upper_inclusive = p.interval
        return {"lower": lower, "lower_inclusive": lower_inclusive, "upper": upper,
                "upper_inclusive": upper_inclusive, "why": ""}
    return {"lower": float(known.low), "lower_inclusive": not known.low_open, "upper": float(known.high),
            "upper_inclusive": not known.high_open, "why": known.why}


def constraints(c, backend):
    """param_ranges' constraints between the fields c has, each with its C text for backend
    (an expression on field[i] holds for every entry: `index_over` names the array, `dims` its
    dimension)."""
    fields = {p.name: p for p in c.params}
    integers = [p.name for p in c.params if p.ctype != "real"]
    out = []
    for k in param_ranges.constraints_for(fields):
        over = k.index_over
        out.append({"expr": k.expr, "why": k.why, "index_over": over,
                    "dims": list(fields[over].dims) if over else [],
                    "c": param_ranges.to_c(k.expr, PARAMS_ARGUMENT, backend.literal, math=backend.math, real=backend.real,
                                           integers=integers,
                                           half_counter=f"{c.c_prefix}{c.name}_{backend.name}_half_counter")})
    return out


def _param(p):
    return {"name": p.name, "ctype": p.ctype, "dims": list(p.dims), "count": p.count, "unit": p.unit,
            "default": [int(v) if p.ctype != "real" else float(v) for v in p.default],
            "interval": _interval(p), "config_key": p.config_key, "doc": p.doc}


def _field(name, ctype, doc, dims=(), count=1):
    return {"name": name, "ctype": ctype, "dims": list(dims), "count": count, "doc": doc}


def _state_field(name, ctype, doc, dims=(), count=1, from_params=False):
    """A state field; from_params: _init and _set_params derive it from the parameters, or (counts_primed)
    _set_params marks it by what the new parameters change (and only those fields may move on a
    successful _set_params: the fault contract's set_params_moves)."""
    return {**_field(name, ctype, doc, dims, count), "from_params": from_params}


def set_params_moves(state):
    """The state fields a successful _set_params may change: the params and what is derived from
    them, read off the layout so a new derived field cannot be left out."""
    return [f["name"] for f in state if f["from_params"]]


def state_layout(c, compensated):
    na = c.n_adaptive
    first = c.channels[0]  # the passive coordinate's encoder: its angle is reduced to the window about b
    fields = [_state_field("params", "params", "the parameters _init validated; every step uses these",
                           from_params=True),
              _state_field("lowpass_gain", "real", "a of the velocity low-pass, from params", from_params=True),
              _state_field("q_prev", "real", "last committed encoder angles q1, q2 (rad)", ("NUM_ENCODERS",), 2),
              _state_field("dq_est", "real", "estimated q1', q2' (rad/s)", ("NUM_ENCODERS",), 2)]
    if na:
        fields.append(_state_field("adaptive", "real", c.adaptive.doc, ("NUM_ADAPTIVE",), na))
        if compensated:
            fields.append(_state_field("adaptive_comp", "real", "Kahan corrections: the last rounding error "
                                       "of each sum (adaptive is the estimate)", ("NUM_ADAPTIVE",), na))
    fields += [_state_field("consecutive_faults", "uint32_t", "faulted steps since the last committed reading"),
               _state_field("count_scale", "real", "2 pi / counts per revolution of each encoder (rad/count), "
                            "from params", ("NUM_ENCODERS",), 2, from_params=True),
               _state_field("count_prev", "uint32_t", "last committed counter readings (_step_counts)",
                            ("NUM_ENCODERS",), 2),
               _state_field("count_position", "uint32_t", "committed angles in counts within one revolution, "
                            "[0, counts per revolution)", ("NUM_ENCODERS",), 2),
               _state_field(f"{first}_window_low", "int32_t", f"the lowest {first} count of the window [b - pi, "
                            "b + pi) q1 is reduced to, from params", from_params=True),
               _state_field(f"{first}_window_shift", "uint32_t", f"(-{first}_window_low) modulo the {first}'s "
                            "counts per revolution: q1's count is ((position + shift) mod counts) + low, from params",
                            from_params=True),
               _state_field("counter_mask", "uint32_t", "2^counter_bits - 1: the counters' modular differences, "
                            "from params", from_params=True),
               _state_field("ref_phase_increment", "uint32_t", "the NCO's phase step per tick, "
                            "round(omega T 2^32 / (2 pi)) in two's complement, from params", from_params=True),
               _state_field("ref_frequency_nco", "real", "the omega the NCO realises, 2 pi increment / (2^32 T) "
                            "(rad/s), from params: qd' and qd'' of _step_counts use it", from_params=True),
               _state_field("tick_span", "uint32_t", "_step_counts' resolvable tick steps: 1 to tick_span (a longer "
                            "step could be half a counter for some encoder: it re-primes), from params", from_params=True),
               _state_field("ref_phase", "uint32_t", "the NCO's phase at the last committed tick (2^32 is one "
                            "cycle of (69), so it wraps exactly)"),
               _state_field("tick_prev", "uint32_t", "the last committed tick (_step_counts)"),
               _state_field("counts_primed", "uint8_t", "0 before _step_counts committed a reading, 1 after; 2, "
                            "from params, when a _set_params changed " + ", ".join(count_meaning(c.channels)) + " (the next "
                            "reading re-primes from the counters)", from_params=True),
               _state_field("initialised", "uint8_t", "1 after a successful _init"),
               _state_field("primed", "uint8_t", "1 once a reading has been committed")]
    return fields


OUTPUT_LAYOUT = (
    _field("tau", "real", "applied voltage, |tau| <= saturation; 0 on a fault"),
    _field("tau_unsaturated", "real", "the control law's value before saturation"),
    _field("y", "real", "y = qd - q1 (19)"),
    _field("dy", "real", "y'"),
    _field("s", "real", "s = alpha y + y'"),
    _field("x", "real", "the full state the law was evaluated at", ("NUM_STATE",), 6),
)


def _kernel(k, source):
    dims = controllers_module.ARG_DIMENSIONS

    def args(pairs):
        out = []
        for name, items in pairs:
            kind = spec_schema.argument_kind(name, len(items), dims)
            out.append({"name": name, "kind": kind} if kind != "array" else
                       {"name": name, "kind": kind, "dim": dims[name], "count": len(items)})
        return out
    returns = spec_schema.returned_output([(n, len(e)) for n, e in k.outputs], dims)
    return {"name": k.name, "equations": k.equations, "doc": k.doc, "inputs": args(k.inputs),
            "outputs": args(k.outputs), "returns": returns, "inline": bool(k.inline or k.force_inline),
            "source": source}


def _projection(projection):
    """The box the estimates are clipped to after each update, or None (the paper's law)."""
    if projection is None:
        return None
    bound = lambda b: {"param": b.param, "indexed": b.indexed, "negate": b.negate}  # noqa: E731
    return {"config_key": projection.config_key, "lower": bound(projection.lower),
            "upper": bound(projection.upper), "status_bit": PROJECTED_BIT[0], "doc": projection.doc}


def _call(call):
    if isinstance(call, controllers_module.Map):
        return {"map": call.function, "arg": call.arg, "result": call.result, "dim": call.dim}
    return {"kernel": call.kernel, "args": list(call.args), "results": list(call.results)}


PHASE_BITS = reference.PHASE_BITS


def nco_factors(c):
    """reference.nco_phase_step_factors as the C's operands, in order: {"param": name} for a
    controller parameter, {"value": v} for a constant."""
    by_symbol = {p.symbols[0]: p.name for p in c.params if len(p.symbols) == 1}
    return [{"param": by_symbol[f]} if f in by_symbol else {"value": float(f)}
            for f in reference.nco_phase_step_factors()]


def nco_phase_step(factors, values, real):
    """The signed phase step the C's _init/_set_params derives: the factors (nco_factors; a
    parameter's value from values) multiplied left to right in `real` ("float" or "double"),
    each product rounded, then rounded half away from zero."""
    import numpy as np
    f = np.float32 if real == "float" else np.float64
    scaled = None
    for factor in factors:
        v = f(values[factor["param"]] if "param" in factor else factor["value"])
        scaled = v if scaled is None else f(scaled * v)
    return int(f(scaled + f(0.5))) if scaled >= 0 else -int(f(f(0.5) - scaled))


def nco(c, backend):
    """The tick NCO as the C computes it from c's default parameters (the factors multiplied left
    to right, each product rounded in the build's precision, no contraction; then rounded half
    away from zero): the phase increment and the realised frequency (derive/reference.py, which
    the C's nco_frequency kernel evaluates too) against the configured one."""
    values = {p.name: p.default[0] for p in c.params if p.count == 1}
    omega, period = values["ref_frequency"], values["period"]
    factors = nco_factors(c)
    n = nco_phase_step(factors, values, backend.real)
    realised = float(reference.nco_realised_frequency().subs({reference.phase_step: n, measurement.period: period}))
    return {"phase_bits": PHASE_BITS, "factors": factors, "increment": n % 2 ** PHASE_BITS, "increment_signed": n,
            "frequency": omega, "realised_frequency": realised, "frequency_error": realised - omega,
            "quantisation_bound": math.pi / (2.0 ** PHASE_BITS * period),
            "drift_per_day": (realised - omega) * 86400.0}


def build(cfg, c, backend, config_path, math, kernel_sources, storage_reuse=None, vector_maps=(),
          banner_notes=()):
    """The typed spec (spec_schema.Spec) of controller c (a controllers.Controller of cfg) in
    backend's precision; math: which elementary functions the C calls (spec_schema.Math's keys);
    kernel_sources: each kernel's printed C function, in c.kernels' order; storage_reuse,
    vector_maps, banner_notes: what the templates read besides (spec_schema.Spec)."""
    prefix = spec_schema.symbol_prefix(c.name, backend.name, c.c_prefix)
    compensated = backend.real == "float" and c.n_adaptive > 0
    adaptive = None
    projected = c.adaptive is not None and c.adaptive.projection is not None
    if c.adaptive is not None:
        a = c.adaptive
        adaptive = {"name": a.name, "doc": a.doc, "dim": a.dim, "count": c.n_adaptive,
                    "initial": {"param": a.initial_param, "value": None if a.initial_param else 0.0},
                    "discretisation": "forward Euler at T: a[k+1] = a[k] + T rate(x[k], a[k])",
                    "compensated": compensated,
                    "compensation_note": a.compensation_note if compensated else "",
                    "hold_param": a.hold_param, "projection": _projection(a.projection)}
    dims = [{"name": n, "value": v, "doc": d} for n, v, d in (*c.common_dimensions, *c.dimensions)]
    state = state_layout(c, compensated)
    return spec_schema.from_dict({
        "spec_version": SPEC_VERSION,
        "controller": c.name,
        "precision": backend.name,
        "real": backend.real,
        "prefix": prefix,
        "macro_prefix": prefix.upper(),
        "title": c.title,
        "equations": c.equations,
        "config": {"path": config_path, "sha256": cfg.content_hash,
                   "regenerate": resources.regenerate_command(cfg.source)},
        "code_keys": [{"key": k, "value": v, "fixes": what} for k, v, what in c.code_keys],
        "dimensions": dims,
        "params": [_param(p) for p in c.params],
        "constraints": constraints(c, backend),
        "state": state,
        "output": list(OUTPUT_LAYOUT),
        "status_bits": [{"name": n, "value": v, "doc": d}
                        for n, v, d in (*STATUS_BITS, *((PROJECTED_BIT,) if projected else ()))],
        "fault_mask": FAULT_MASK,
        "adaptive": adaptive,
        "kernels": [_kernel(k, source) for k, source in zip(c.kernels, kernel_sources, strict=True)],
        "portable_math": list(c.portable_functions(backend.real)),
        "step_plan": {"calls": [_call(x) for x in c.law],
                      "locals": [{"name": n, "dim": d} for n, d in c.locals]},
        "fault_contract": fault_contract(c.channels, set_params_moves(state)),
        "math": math,
        "reference_nco": nco(c, backend),
        "notes": list(c.notes),
        "storage_reuse": storage_reuse or {},
        "vector_maps": list(vector_maps),
        "banner_notes": list(banner_notes),
    }, f"the spec of {prefix}")


def to_json(spec):
    """The spec's file text (spec_schema.Spec.to_json)."""
    return spec.to_json()
