"""The layers only look down (derive/ <- codegen/ <- simulation/ <- app/), no two modules import
each other (directly or around a loop), and a run needs no SymPy and no CasADi.

Read from the sources with ast, so an import inside a function (the kind that hid the
codegen <-> simulation, generate <-> traceability and sweep <-> sweep_report cycles) counts as
much as one at the top.
"""
import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("derive", "codegen", "simulation", "app")  # each may import only those before it


def _module_name(path):
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path):
    """[(line, module)] of every import in a file, relative ones resolved; `from a import b`
    gives both a and a.b (b may be a module or a name in a)."""
    module = _module_name(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - (node.level - 1)])
                source = f"{base}.{node.module}" if node.module else base
            else:
                source = node.module
            found.append((node.lineno, source))
            found += [(node.lineno, f"{source}.{alias.name}") for alias in node.names]
    return found


def imported_packages(path):
    """[(line, top-level package)] of every import in a file, once per line and package."""
    return list(dict.fromkeys((line, name.split(".")[0]) for line, name in imported_modules(path)))


def upward_imports():
    """['file:line imports package'] for every import of a layer above the file's own."""
    problems = []
    for rank, layer in enumerate(LAYERS):
        allowed_above = set(LAYERS[rank + 1:])
        for path in sorted((ROOT / layer).rglob("*.py")):
            for line, package in imported_packages(path):
                if package in allowed_above:
                    problems.append(f"{path.relative_to(ROOT)}:{line} imports {package} (a layer above {layer})")
    return problems


def test_no_layer_imports_one_above_it():
    assert upward_imports() == []


def test_the_check_sees_a_function_level_upward_import(tmp_path, monkeypatch):
    """The check itself: an upward import inside a function of a codegen module is reported."""
    fake = tmp_path / "codegen"
    fake.mkdir()
    (fake / "__init__.py").write_text("")
    (fake / "late.py").write_text("def f():\n    from simulation import binding\n    from . import spec\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert upward_imports() == ["codegen/late.py:2 imports simulation (a layer above codegen)"]


def import_cycles():
    """The groups of modules of the layers that import each other around a loop (Tarjan's strongly
    connected components of the import graph), each sorted."""
    modules = {_module_name(path): path for layer in LAYERS for path in (ROOT / layer).rglob("*.py")}
    graph = {m: {name for _, name in imported_modules(path) if name in modules and name != m}
             for m, path in modules.items()}
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while not group or group[-1] != v:
                group.append(stack.pop())
                on_stack.discard(group[-1])
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return groups


def test_no_modules_import_each_other():
    assert import_cycles() == []


def test_the_check_sees_a_cycle_through_a_function_level_import(tmp_path, monkeypatch):
    fake = tmp_path / "simulation"
    fake.mkdir()
    (fake / "__init__.py").write_text("")
    (fake / "sweep.py").write_text("from .sweep_report import FIGURES\n")
    (fake / "sweep_report.py").write_text("def f():\n    from . import sweep\n")
    (fake / "alone.py").write_text("import numpy\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert import_cycles() == [["simulation.sweep", "simulation.sweep_report"]]


@pytest.mark.usefixtures("c_build")
def test_a_run_loads_neither_sympy_nor_casadi(repo):
    """binding.load + lib.run (the options checked, integrability included) in a fresh process:
    neither SymPy nor CasADi is imported on the way."""
    script = textwrap.dedent("""
        import sys
        from simulation import binding
        lib = binding.load("f64")
        opts = binding.sim_options_from_config("configs/paper.toml")
        log = lib.run("rac", opts, 200)
        assert len(log["t"]) == 200, sorted(log)
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("sympy", "casadi"))
        print("LOADED", loaded)
    """)
    result = subprocess.run([sys.executable, "-c", script], cwd=repo, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "LOADED []" in result.stdout, result.stdout[-2000:]


PURE_MODULES = ("codegen/spec_schema.py", "codegen/sim_abi.py", "codegen/param_sources.py", "codegen/param_table.py")


def test_the_modules_every_reader_shares_import_only_the_standard_library():
    """The spec's types, the simulator's ABI and the parameter table are read by the binding, the
    fuzz contract and the kit: nothing but the standard library (and each other), so reading them
    costs no SymPy, CasADi, NumPy or pydantic."""
    pure = {name.removesuffix(".py").replace("/", ".") for name in PURE_MODULES}
    for name in PURE_MODULES:
        modules = {module for _, module in imported_modules(ROOT / name)}
        others = {m for m in modules if m.split(".")[0] not in sys.stdlib_module_names
                  and m.rpartition(".")[0] not in pure}  # `from a import b` also gives a.b
        assert others <= pure, (name, others - pure)
