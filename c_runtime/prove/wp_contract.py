"""The ACSL contract of one generated controller's `_step_counts`, written from its spec JSON, for
Frama-C's WP (prove.py --modes contract): the relational half of the output contract, which Eva's
non-relational domains cannot keep (driver.RELATIONAL). Not part of make prove yet: on pid f32
WP's goal generation did not end within 3 CPU minutes (docs/proof.md).

For every state with valid, separate `s` and `out` (any state, not only the reachable ones, and
any parameters): on any fault bit, every state element but those the spec's fault_contract.moves
names is what it was before the step, and tau is 0; without a fault bit,
-saturation <= tau <= saturation of the parameters in force.

WP reads the step's body with every static function of the source inlined (-inline-calls) and
its fixed-count loops unrolled (-ulevel): no callee needs a contract of its own and no loop an
invariant. WP assumes the absence of run-time errors (its "Missing RTE guards"), which Eva proves
for the reachable states and the accepted parameters (prove.py).
"""
import re
from pathlib import Path

import driver

# the names of the contract's properties, as ACSL labels (their prefixes are driver.PROPERTIES')
PROPERTIES = ("fault_unchanged", "fault_tau_zero", "tau_bounded")
# above every fixed loop count of the step and its callees (the largest: the NNC's hidden layer
# and parameter arrays), so every loop unrolls completely
UNROLL = 128


def render(spec):
    """The contract's C file: the header and a declaration of _step_counts carrying the contract
    (Frama-C merges it into the definition's)."""
    prefix, upper = spec["prefix"], spec["macro_prefix"]
    zero = "0.0f" if spec["real"] == "float" else "0.0"
    fault = f"(\\result & {upper}_FAULT_MASK) != 0"
    ensures = [f"    ensures {name}: {fault} ==> s->{lvalue} == \\old(s->{lvalue});"
               for name, lvalue in driver.unchanged_assertions(spec)]
    ensures.append(f"    ensures fault_tau_zero: {fault} ==> out->tau == {zero};")
    ensures.append(f"    ensures tau_bounded: (\\result & {upper}_FAULT_MASK) == 0 ==>\n"
                   "      -s->params.saturation <= out->tau <= s->params.saturation;")
    return "\n".join([
        f"/* Written by c_runtime/prove/wp_contract.py from {prefix}.spec.json; do not edit. */",
        f'#include "{prefix}.h"',
        "",
        "/*@ requires \\valid(s) && \\valid(out) && \\separated(s, out);",
        *ensures,
        "*/",
        f"uint32_t {prefix}_step_counts({prefix}_state *s, int32_t pendulum_count, int32_t wheel_count,",
        f"    uint32_t tick, {prefix}_output *out);",
        "",
    ])


def static_functions(source, prefix):
    """The static functions a generated source defines (the ones -inline-calls inlines)."""
    pattern = r"^static\s+(?:inline\s+|IWP_INLINE\s+)?[\w ]+?\**\s*(" + re.escape(prefix) + r"_\w+)\("
    return sorted(set(re.findall(pattern, Path(source).read_text(), re.M)))


def write(generated, controller, precision, out_dir):
    """Writes the contract file into out_dir; returns its path and the static functions to inline."""
    spec, _ = driver.load_spec(generated, controller, precision)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{spec['prefix']}_contract.c"
    path.write_text(render(spec))
    source = Path(generated) / controller / f"{spec['prefix']}.c"
    return path, static_functions(source, spec["prefix"])
