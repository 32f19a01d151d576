"""The derivation report: every checked equation, proof and erratum, rendered to Markdown.

`render(trace)` adds, when codegen passes it (codegen.traceability.trace), for every equation
the C function and the generated file that hold it, and what the C adds beyond the paper; derive/
itself knows nothing of codegen/.
"""
from pathlib import Path
import re

import jinja2
import sympy as sp

from . import checks, errata as errata_module, lyapunov
from . import cache
from .cache import source_fingerprint

TEMPLATES = Path(__file__).resolve().parent / "templates"
MODULE_OF = {}  # filled lazily: derive function name -> module name


def _module_of(name):
    if not MODULE_OF:
        from . import closed_loop, control_laws, internal_dynamics, model, output_dynamics, parameters
        from . import reference
        for module in (model, parameters, output_dynamics, control_laws, closed_loop, internal_dynamics,
                       lyapunov, reference):
            for attr in dir(module):
                MODULE_OF.setdefault(attr, module.__name__.split(".")[-1])
    return MODULE_OF.get(name, "?")


_DOTTED = re.compile(r"^(dd|d)(q|qd|y|w_tilde|theta_tilde)(\d*)$")
_ACCENTED = re.compile(r"^(w|theta)_(hat|tilde)(\d+)$")


def _latex_name(symbol):
    r"""Paper notation for the plain symbols: dq1 -> \dot q_1, theta_hat2 -> \hat\theta_2 ..."""
    name = symbol.name
    match = _DOTTED.match(name)
    if match:
        order, base, index = match.groups()
        dot = r"\ddot" if order == "dd" else r"\dot"
        if base in ("w_tilde", "theta_tilde"):
            core = r"\tilde{w}" if base == "w_tilde" else r"\tilde{\theta}"
        else:
            core = {"q": "q", "qd": "q", "y": "y"}[base]
        sub = "d" if base == "qd" else index
        return rf"{dot}{{{core}}}_{{{sub}}}" if sub else rf"{dot}{{{core}}}"
    match = _ACCENTED.match(name)
    if match:
        base, accent, index = match.groups()
        core = r"\theta" if base == "theta" else "w"
        return rf"\{accent}{{{core}}}_{{{index}}}"
    if name == "qd":
        return "q_{d}"
    return None


def _latex(expr):
    if expr is None:
        return None
    if isinstance(expr, (tuple, list)):
        return r",\quad ".join(_latex(e) for e in expr)
    expr = sp.sympify(expr)
    names = {s: n for s in expr.free_symbols if isinstance(s, sp.Symbol) and (n := _latex_name(s))}
    return sp.latex(expr, symbol_names=names)


TYPED = ("(22)", "(39)", "(43)", "(51)", "(63)", "(67)", "(69)")  # design inputs: typed in derive/, not derived


@cache.cached  # its LaTeX printing was a fifth of a warm `iwp generate`; a pure function of derive/
def _shown_checks():
    proven = checks.equation_checks(checks.PROOF_NEURONS)
    small = {c.number: c for c in checks.equation_checks(checks.SHOWN_NEURONS)}
    shown = []
    for c in proven:
        display = small[c.number] if c.number in checks.NNC_NUMBERS else c
        shown.append(dict(number=c.number, title=c.title, name=c.name, module=_module_of(c.name),
                          derived=_latex(display.derived), printed=_latex(display.printed),
                          corrected=_latex(display.corrected), corrected_agrees=c.corrected_agrees,
                          erratum=c.erratum, agrees=c.agrees, note=c.note, typed=c.number in TYPED))
    return shown


def _silent(message):
    pass


def render(trace=None, progress=_silent):
    """The report as Markdown. trace: codegen.traceability.trace(cfg) (or a function returning it,
    called once the checks are done), or None (no C column);
    progress(message) is told each slow step (cached in derive.cache.cache_dir() after the first run)."""
    progress(f"derive: checking every equation against the paper's printed form (cached in {cache.cache_dir()})")
    equation_checks = checks.equation_checks()
    progress("derive: proofs (normal form, Lyapunov derivatives, bounds)")
    proofs = checks.proofs()
    progress("derive: the errata of NOTES.md and their evidence")
    errata = errata_module.errata()
    progress("derive: the NNC identities at L = 2 for display")
    if callable(trace):
        trace = trace()
    bounds = lyapunov.weight_matrix_bounds() + lyapunov.dissipation_matrix_bounds()
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True)
    disagreeing = [c for c in equation_checks if not c.agrees]
    return env.get_template("derivation_report.md.j2").render(
        fingerprint=source_fingerprint()[:16], sympy_version=sp.__version__,
        checks=equation_checks, shown=_shown_checks(), proofs=proofs, errata=errata,
        agree_count=sum(c.agrees for c in equation_checks), errata_count=len(disagreeing),
        errata_numbers=", ".join(c.number for c in disagreeing),
        proofs_holding=sum(p.holds for p in proofs), errata_holding=sum(e.holds for e in errata),
        proof_neurons=checks.PROOF_NEURONS, shown_neurons=checks.SHOWN_NEURONS,
        bounds=[dict(matrix=b.matrix, minor=sp.latex(b.minor), bound=sp.latex(b.bound)) for b in bounds],
        p_bound=sp.latex(lyapunov.eq46_alpha_bound()), q_bound=sp.latex(lyapunov.q_alpha_bound()),
        q22_bound=sp.latex(lyapunov.q22_alpha_bound()), delta_bound=sp.latex(lyapunov.eq48_delta_bound()),
        trace=trace, typed_numbers=", ".join(TYPED),
    )


def write(path, trace=None):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = render(trace)
    path.write_text(text)
    return path
