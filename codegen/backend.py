"""The C backend of one precision: one object owns the printer, the types and the templates.

Modelled on SymForce's per-backend config object (CppConfig): whatever differs between a float
and a double build (literals, math names, the real type) is asked of `CBackend`, never spelled
in a template. `kernel_source` turns one controllers.Kernel into one static C function: CasADi
supplies the algorithm (cse), c_printer the statements, this module the signature and the
comment (the kernel's expressions in C spelling, wrapped at 100 columns).
"""
from dataclasses import dataclass, replace
import functools
import re
import textwrap
from pathlib import Path

import casadi as ca
import jinja2
import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter

from . import c_printer, escape, resources, spec_schema, sympy_to_casadi, template_cache

INTEGER_LIMITS = {"uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1), "uint8_t": (0, 255)}
TEMPLATES = Path(__file__).resolve().parent / "templates"
WIDTH = 100                 # columns of every generated comment line
EXPRESSION_CHARS = 600      # a longer expression is shown up to here (at a token boundary)


def c_comment(text):
    """text safe inside a C block comment (codegen/escape.py: also newlines, trigraphs, non-ASCII)."""
    return escape.c_comment(text)


def wrap(text, indent, first=None, width=WIDTH):
    """Comment lines of at most `width` columns, broken between words only (never in a name)."""
    return list(_wrapped(str(text), indent, indent if first is None else first, width))


@functools.lru_cache(maxsize=None)  # 4 in 5 calls of an `iwp generate` repeat one (f32 and f64 share them)
def _wrapped(text, indent, first, width):
    return tuple(textwrap.wrap(c_comment(text), width=width, initial_indent=first, subsequent_indent=indent,
                               break_long_words=False, break_on_hyphens=False) or [first.rstrip()])


def comment(text, indent, first, width=WIDTH):
    """A whole C comment: wrap()'s lines with " */" closing the last (on its own line if need be)."""
    lines = wrap(text, indent, first, width)
    if len(lines[-1]) + 3 <= width:
        lines[-1] += " */"
    else:
        lines.append(indent.rstrip()[:-1] + "*/")
    return lines


def prototype(text, width=WIDTH):
    """A C declaration `head(arg, arg, ...)rest` broken after commas within width."""
    head, _, rest = text.partition("(")
    arguments, _, tail = rest.rpartition(")")
    lines = _signature(head + "(", [a.strip() for a in arguments.split(",")], width)
    lines[-1] += tail
    return lines


def fold_long_lines(text, width=WIDTH):
    """Code lines longer than width broken after their last fitting ", " or before their last
    fitting " && " (else at the last fitting space), the continuation indented by 4 more;
    comment and preprocessor lines are wrapped where they are written."""
    out = []
    for line in text.split("\n"):
        base = " " * (len(line) - len(line.lstrip()))
        floor = len(base)
        while len(line) > width and not line.lstrip().startswith(("/*", "*", "#")):
            comma, conj = line.rfind(", ", 0, width - 1), line.rfind(" && ", 0, width - 3)
            if max(comma, conj) <= floor and '"' not in line:  # else any space (never inside a name)
                conj = line.rfind(" ", 0, width)
            if max(comma, conj) <= floor:
                break
            floor = len(base) + 4
            if comma > conj:
                out.append(line[:comma + 1])
                line = base + "    " + line[comma + 2:]
            else:
                out.append(line[:conj])
                line = base + "    " + line[conj + 1:]
        out.append(line)
    return "\n".join(out)


def fold_comment_lines(text, width=WIDTH):
    """Comment lines (" * ..." or "/* ...") longer than width broken at their last fitting space,
    the rest continued as " *   ..." (for blocks written by other generators: the portable math)."""
    out = []
    for line in text.split("\n"):
        stripped = line.lstrip()
        indent = line[:len(line) - len(stripped)]
        cont = indent + (" *   " if stripped.startswith("/*") else "*   ")
        while len(line) > width and stripped.startswith(("/*", "*")):
            cut = line.rfind(" ", 0, width)
            if cut <= len(cont):
                break
            out.append(line[:cut].rstrip())
            line = cont + line[cut + 1:]
        out.append(line)
    return "\n".join(out)


def shorten(text, limit=EXPRESSION_CHARS):
    """text cut at the last space before `limit` characters, marked with ' ...'."""
    if len(text) <= limit:
        return text
    return text[:text.rfind(" ", 0, limit)] + " ..."


class _CommentPrinter(C99CodePrinter):
    """C spelling for comments: x*x for squares, sgn() for SymPy's sign, the build's math names."""

    def _print_Pow(self, expr):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 2 <= int(exp) <= 3:
            factor = self.parenthesize(base, 100)
            return "*".join([factor] * int(exp))
        return super()._print_Pow(expr)

    def _print_sign(self, expr):
        return f"sgn({self._print(expr.args[0])})"


@functools.lru_cache(maxsize=None)  # one per precision: doprint keeps no state between calls
def _comment_printer(alias):
    return _CommentPrinter({"type_aliases": {real: alias}})


# The templates' one Jinja Environment: each template is compiled once per process (a new
# Environment per render compiled them 50 times in an `iwp generate`, half its warm CPU). The
# backend-specific filters read the rendering backend from the context (CBackend.render passes it).
@jinja2.pass_context
def _literal_filter(context, value, spec_type="real"):
    return context["backend"].literal(value, spec_type)


@jinja2.pass_context
def _ctype_filter(context, spec_type):
    return context["backend"].ctype(spec_type)


@jinja2.pass_context
def _math_filter(context, name):
    return context["backend"].math(name)


@functools.lru_cache(maxsize=None)
def environment():
    options = dict(undefined=jinja2.StrictUndefined, keep_trailing_newline=True, trim_blocks=True,
                   lstrip_blocks=True)
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), **options,
                             bytecode_cache=template_cache.bytecode_cache(**options))
    env.filters["literal"] = _literal_filter
    env.filters["ctype"] = _ctype_filter
    env.filters["math"] = _math_filter
    env.filters["wrap"] = lambda text, indent=" * ", first=None: "\n".join(wrap(text, indent, first))
    env.filters["comment"] = lambda text, indent, first: "\n".join(comment(text, indent, first))
    env.filters["prototype"] = lambda text: "\n".join(prototype(" ".join(text.split()))) + "\n"
    env.globals["codegen_version"] = resources.generator_version()
    return env


@dataclass(frozen=True)
class CBackend:
    precision: c_printer.Precision
    # the symbol prefix of the portable math this build calls (codegen/portable_math.py); None: libm
    math_prefix: str | None = None

    def portable(self, prefix):
        """This backend calling the portable math emitted under prefix (config codegen.math)."""
        return replace(self, math_prefix=prefix)

    def math_names(self):
        """{libm name: the C function called} for the portable math; {} for libm."""
        from . import portable_math  # it renders through emit, which imports this module
        return portable_math.names(self.math_prefix) if self.math_prefix else {}

    @property
    def name(self):
        return self.precision.name

    @property
    def real(self):
        return self.precision.ctype

    def ctype(self, spec_type):
        """The C type of a spec field type: "real" is this build's float or double."""
        return self.real if spec_type == "real" else spec_type

    def literal(self, value, spec_type="real"):
        if spec_type == "real":
            return self.precision.number(value)
        if spec_type == "int32_t":
            return "(-2147483647 - 1)" if int(value) == -2**31 else f"{int(value)}"
        return f"{int(value)}u"

    @staticmethod
    def within_type(value, spec_type):
        """True if a bound says nothing beyond the C type (a check would always hold: -Wtype-limits)."""
        limits = INTEGER_LIMITS.get(spec_type)
        return limits is not None and (value <= limits[0] or value >= limits[1])

    def math(self, name):
        return self.math_names().get(name, self.precision.math(name))

    def comment_expression(self, expr):
        text = _comment_printer(float32 if self.real == "float" else float64).doprint(expr)
        return re.sub(r"(\d)F\b", r"\1f", text)

    def render(self, template, **context):
        text = environment().get_template(template).render(backend=self, real=self.real, **context)
        return fold_long_lines(text) if template.endswith((".c.j2", ".h.j2")) else text

    # --- kernels -------------------------------------------------------------------------------

    def kernel_source(self, kernel, params, prefix, params_type, arg_dims):
        """One static C function for one kernel: scalars as scalars, arrays sized by the header's
        dimension macros (arg_dims: argument name -> macro), a single scalar output returned."""
        symbol_to_c, param_comment, symbol_to_comment = {}, {}, {}
        for param in params:
            for symbol, c_name, shown in zip(param.symbols, param.c_names(), param.comment_names()):
                symbol_to_c[symbol] = c_name
                param_comment[symbol] = sp.Symbol(shown)
        def kind(arg, items):
            try:
                return spec_schema.argument_kind(arg, len(items), arg_dims)
            except spec_schema.SpecError as e:
                raise KeyError(f"kernel {kernel.name}: {e}") from None

        for arg, symbols in kernel.inputs:  # comments name what the kernel's own arguments hold
            for symbol in symbols:
                if kind(arg, symbols) == "params":
                    symbol_to_comment[symbol] = param_comment.get(symbol, symbol)
                elif kind(arg, symbols) == "scalar":
                    symbol_to_comment[symbol] = sp.Symbol(arg)
        real_t = self.real
        inputs, input_names, signature = [], [], []
        for arg, symbols in kernel.inputs:
            inputs.append((arg, list(symbols)))
            if kind(arg, symbols) == "params":
                missing = [s for s in symbols if s not in symbol_to_c]
                if missing:
                    raise KeyError(f"kernel {kernel.name}: no parameter field for {missing}")
                input_names.append([symbol_to_c[s] for s in symbols])
                signature.append(f"const {params_type} *{arg}")
            elif kind(arg, symbols) == "scalar":
                input_names.append([arg])
                signature.append(f"{real_t} {arg}")
            else:
                input_names.append([f"{arg}[{i}]" for i in range(len(symbols))])
                signature.append(f"const {real_t} {arg}[{arg_dims[arg]}]")
        outputs = [(arg, list(exprs)) for arg, exprs in kernel.outputs]
        returns = spec_schema.returned_output([(arg, len(exprs)) for arg, exprs in outputs], arg_dims) is not None
        output_names = []
        for arg, exprs in outputs:
            if returns:
                output_names.append([arg])
            elif arg not in arg_dims:
                output_names.append([f"*{arg}"])
                signature.append(f"{real_t} *{arg}")
            else:
                output_names.append([f"{arg}[{i}]" for i in range(len(exprs))])
                signature.append(f"{real_t} {arg}[{arg_dims[arg]}]")
        function = sympy_to_casadi.sx_function(kernel.name, inputs, outputs, None)
        body = c_printer.function_body(function, self.precision, input_names, output_names,
                                       math_names=self.math_names())
        if returns:
            body = body[:1] + [f"  {real_t} {outputs[0][0]};"] + body[1:] + [f"  return {outputs[0][0]};"]
        used = {function.instruction_input(k)[0] for k in range(function.n_instructions())
                if function.instruction_id(k) == ca.OP_INPUT}
        unused = [f"  (void){arg};" for i, (arg, _) in enumerate(kernel.inputs) if i not in used]
        lines = wrap(f"{kernel.equations}: {kernel.doc}", " *   ", "/* ")
        for (arg, exprs), names in zip(outputs, output_names):
            for e, name in zip(exprs, names):
                shown = self.comment_expression(sp.sympify(e).xreplace(symbol_to_comment))
                lines += wrap(f"{name.lstrip('*')} = {shorten(shown)}", " *     ", " *   ")
        for (arg, symbols), c_names in zip(kernel.inputs, input_names):
            if arg == spec_schema.PARAMS_ARGUMENT:
                continue
            if arg in arg_dims:
                shown = ", ".join(str(s) for s in symbols)
                lines += wrap(f"where {arg} = [{shorten(shown, 300)}]", " *     ", " *   ")
        lines.append(f" * {function.n_instructions()} CasADi instructions after common-subexpression elimination.")
        lines.append(" */")
        result = real_t if returns else "void"
        storage = "static IWP_INLINE " if kernel.force_inline else ("static inline " if kernel.inline else "static ")
        head = f"{storage}{result} {prefix}_{kernel.name}("
        lines += _signature(head, signature)
        lines += ["{"] + body[:1] + unused + body[1:] + ["}"]
        return "\n".join(lines)


def _signature(head, arguments, width=WIDTH):
    """head + arguments, broken after a comma with a 4-space continuation within width."""
    lines, current = [], head
    for i, argument in enumerate(arguments):
        piece = argument + (", " if i + 1 < len(arguments) else ")")
        if len(current) + len(piece.rstrip()) > width and current.strip() != head.strip():
            lines.append(current.rstrip())
            current = "    "
        current += piece
    lines.append(current)
    return lines


FLOAT = CBackend(c_printer.FLOAT)
DOUBLE = CBackend(c_printer.DOUBLE)
BACKENDS = (FLOAT, DOUBLE)


def of(precision):
    """The backend of a c_printer.Precision (or a backend itself)."""
    if isinstance(precision, CBackend):
        return precision
    return next(b for b in BACKENDS if b.name == precision.name)
