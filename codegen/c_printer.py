"""CasADi SX Function -> straight-line C99, in float or double, written by us.

CasADi supplies the algorithm (after common-subexpression elimination); its own code generator
would, with casadi_real=float, still call tanh/sin and print double literals, so a float build
would silently use double math. Here every function name and literal is chosen per precision:
tanhf and 1.5f for float, tanh and 1.5 for double.
"""
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Precision:
    name: str        # "f32" or "f64"
    ctype: str       # "float" or "double"
    suffix: str      # math function suffix: "f" or ""
    literal: str     # literal suffix: "f" or ""
    digits: int      # significant digits that round-trip

    def number(self, value):
        """A literal of this precision that round-trips exactly."""
        value = float(np.float32(value)) if self.ctype == "float" else float(value)
        if not np.isfinite(value):
            raise ValueError(f"non-finite constant {value} in generated code")
        text = f"{value:.{self.digits}g}"
        if not any(c in text for c in ".e"):
            text += ".0"
        return text + self.literal

    def math(self, name):
        return name + self.suffix


FLOAT = Precision("f32", "float", "f", "f", 9)
DOUBLE = Precision("f64", "double", "", "", 17)
PRECISIONS = (FLOAT, DOUBLE)

_BINARY = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_UNARY_MATH = {ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_TANH: "tanh",
               ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_SQRT: "sqrt", ca.OP_FABS: "fabs",
               ca.OP_FLOOR: "floor"}
_COMPARE = {ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "==", ca.OP_NE: "!="}


def function_body(function, precision, input_names, output_names, indent="  ", math_names=None):
    """C statements computing `function`.

    input_names[i][k]: C expression for nonzero k of input i (e.g. "x[0]", "p->kp");
    output_names[j][k]: C lvalue for nonzero k of output j. Returns (lines, work size).
    math_names: {"sin": "iwp_rac_f32_sin", ...} calls those instead of libm (the portable math,
    codegen.portable_math.names); a function missing from it keeps libm's name.
    """
    r = precision
    math_names = math_names or {}

    def math(name):
        return math_names.get(name, r.math(name))

    lines = [f"{indent}{r.ctype} w[{max(function.sz_w(), 1)}];"]
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        ins = function.instruction_input(k)
        outs = function.instruction_output(k)
        o = outs[0] if outs else None
        if op == ca.OP_INPUT:
            lines.append(f"{indent}w[{o}] = {input_names[ins[0]][ins[1]]};")
        elif op == ca.OP_OUTPUT:
            lines.append(f"{indent}{output_names[outs[0]][outs[1]]} = w[{ins[0]}];")
        elif op == ca.OP_CONST:
            lines.append(f"{indent}w[{o}] = {r.number(function.instruction_constant(k))};")
        elif op == ca.OP_ASSIGN:
            lines.append(f"{indent}w[{o}] = w[{ins[0]}];")
        elif op in _BINARY:
            lines.append(f"{indent}w[{o}] = w[{ins[0]}] {_BINARY[op]} w[{ins[1]}];")
        elif op == ca.OP_NEG:
            lines.append(f"{indent}w[{o}] = -w[{ins[0]}];")
        elif op == ca.OP_SQ:
            lines.append(f"{indent}w[{o}] = w[{ins[0]}] * w[{ins[0]}];")
        elif op == ca.OP_TWICE:
            lines.append(f"{indent}w[{o}] = w[{ins[0]}] + w[{ins[0]}];")
        elif op == ca.OP_INV:
            lines.append(f"{indent}w[{o}] = {r.number(1.0)} / w[{ins[0]}];")
        elif op in _UNARY_MATH:
            lines.append(f"{indent}w[{o}] = {math(_UNARY_MATH[op])}(w[{ins[0]}]);")
        elif op == ca.OP_SIGN:
            a = f"w[{ins[0]}]"
            lines.append(f"{indent}w[{o}] = ({a} > {r.number(0)}) ? {r.number(1)} : "
                         f"(({a} < {r.number(0)}) ? {r.number(-1)} : {r.number(0)});")
        elif op in (ca.OP_POW, ca.OP_CONSTPOW):
            lines.append(f"{indent}w[{o}] = {r.math('pow')}(w[{ins[0]}], w[{ins[1]}]);")
        elif op in (ca.OP_FMIN, ca.OP_FMAX):
            name = "fmin" if op == ca.OP_FMIN else "fmax"
            lines.append(f"{indent}w[{o}] = {r.math(name)}(w[{ins[0]}], w[{ins[1]}]);")
        elif op in _COMPARE:
            lines.append(f"{indent}w[{o}] = (w[{ins[0]}] {_COMPARE[op]} w[{ins[1]}]) ? {r.number(1)} : {r.number(0)};")
        elif op == ca.OP_IF_ELSE_ZERO:
            lines.append(f"{indent}w[{o}] = (w[{ins[0]}] != {r.number(0)}) ? w[{ins[1]}] : {r.number(0)};")
        else:
            raise NotImplementedError(f"CasADi operation {op} in {function.name()} has no C translation")
    return lines
