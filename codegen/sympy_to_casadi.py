"""SymPy expressions -> CasADi SX, node by node.

Only the operations derive/ produces are accepted; anything else is an error naming the node,
so a new construct in derive/ cannot slip into generated C untranslated.
"""
import casadi as ca
import sympy as sp

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.tanh: ca.tanh, sp.exp: ca.exp,
    sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign, sp.floor: ca.floor, sp.sqrt: ca.sqrt,
}


class UnsupportedExpression(TypeError):
    pass


def to_casadi(expr, symbols):
    """Translate `expr`; `symbols` maps every free SymPy symbol to a CasADi SX scalar."""
    expr = sp.sympify(expr)
    missing = expr.free_symbols - set(symbols)
    if missing:
        raise UnsupportedExpression(f"no CasADi input for symbols {sorted(map(str, missing))} in {expr}")
    memo = {}

    def go(node):
        if node in memo:
            return memo[node]
        if node.is_Symbol:
            out = symbols[node]
        elif node.is_Number or node in (sp.pi, sp.E):
            out = ca.SX(float(node))
        elif node.is_Add:
            out = go(node.args[0])
            for arg in node.args[1:]:
                out = out + go(arg)
        elif node.is_Mul:
            out = go(node.args[0])
            for arg in node.args[1:]:
                out = out * go(arg)
        elif node.is_Pow:
            base, exponent = node.args
            if exponent == 2:
                b = go(base)
                out = b * b
            elif exponent == -1:
                out = 1 / go(base)
            elif exponent == sp.Rational(1, 2):
                out = ca.sqrt(go(base))
            elif exponent.is_Integer:
                out = ca.constpow(go(base), float(exponent))
            else:
                out = ca.power(go(base), go(exponent))
        elif node.func in _UNARY and len(node.args) == 1:
            out = _UNARY[node.func](go(node.args[0]))
        else:
            raise UnsupportedExpression(f"cannot translate {node.func.__name__} node {node} to CasADi")
        memo[node] = out
        return out

    return go(expr)


def sx_function(name, inputs, outputs, symbols):
    """A CasADi Function with common-subexpression elimination.

    inputs: list of (input name, list of SymPy symbols); outputs: list of (name, list of exprs).
    """
    sx = {}
    ca_inputs = []
    for input_name, syms in inputs:
        vector = ca.SX.sym(input_name, len(syms))
        for i, s in enumerate(syms):
            sx[s] = vector[i]
        ca_inputs.append(vector)
    sx.update(symbols or {})
    ca_outputs = [ca.vertcat(*[to_casadi(e, sx) for e in exprs]) for _, exprs in outputs]
    return ca.Function(name, ca_inputs, ca_outputs, [n for n, _ in inputs], [n for n, _ in outputs],
                       {"cse": True})
