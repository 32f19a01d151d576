"""`python -m tests.measure_seam`: the files of the existing layers that still hard-code the IWP;
`python -m tests.measure_seam --plant furuta`: the files a plant needed outside its own places.

The measure issue 25 asks for: a second plant needs every listed file touched (or generalised).
A file counts when it names the IWP's bodies, prefix, parameter count, fixed state size or
reference: the regular expression IWP below (the project's own name, iwp-codegen, and its cache
variable IWP_CACHE_DIR are not the plant and are removed first). The plant seam's own modules
(derive/plants/, plant_model, lagrangian, io_linearisation) are left out.
"""
import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LAYERS = ("derive", "codegen", "simulation", "c_runtime", "app", "Makefile")
IWP = re.compile(r"wheel|iwp_|\bIWP\b|inertia.wheel|theta5|theta\[5\]|THETA5|Vec4|x0\[4\]|\(69\)")
NOT_THE_PLANT = re.compile(r"iwp-codegen|iwp_codegen|IWP_CACHE_DIR")
SEAM = ("derive/plants/", "derive/plant_model.py", "derive/lagrangian.py", "derive/io_linearisation.py")


def files(layer):
    listed = subprocess.run(["git", "ls-files", layer], cwd=REPO, capture_output=True, text=True, check=True)
    return [p for p in listed.stdout.split() if (REPO / p).is_file() and not p.startswith(SEAM)]


def hard_coded(path):
    text = NOT_THE_PLANT.sub("", (REPO / path).read_text(errors="replace"))
    return bool(IWP.search(text))


def report():
    lines, total, hits = [], 0, []
    for layer in LAYERS:
        paths = files(layer)
        found = [p for p in paths if hard_coded(p)]
        total += len(paths)
        hits += found
        name = f"{layer}/" if (REPO / layer).is_dir() else layer
        lines.append(f"- {name}: {len(found)} of {len(paths)} files")
    lines.append(f"- all: {len(hits)} of {total} files")
    return "\n".join(lines) + "\n\nFiles:\n\n" + "\n".join(f"- `{p}`" for p in hits) + "\n"


# What a plant of its own may hold: its package, its configs, tests and docs, its golden kit. Anything
# else naming it is a file the plant needed outside them (the seam's goal: none).
OWN = ("configs/", "tests/", "docs/", "results/", "README.md")


def _code_only(path, text):
    """The text without comments and docstrings (a mention there is an example, not a need)."""
    if path.endswith(".py"):
        import ast
        import io
        import tokenize
        docstrings = {(n.body[0].value.lineno, n.body[0].value.col_offset) for n in ast.walk(ast.parse(text))
                      if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                      and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)
                      and isinstance(n.body[0].value.value, str)}
        return " ".join(t.string for t in tokenize.generate_tokens(io.StringIO(text).readline)
                        if t.type != tokenize.COMMENT and not (t.type == tokenize.STRING and t.start in docstrings))
    if path.endswith((".c", ".h", ".cpp", ".hpp", ".j2")):
        return re.sub(r"//[^\n]*", "", re.sub(r"/\*.*?\*/", "", text, flags=re.S))
    return re.sub(r"(?m)#.*$", "", text)


def plant_mentions(plant):
    """(in code, in comments only): the files outside the plant's own places (derive/plants/<plant>/,
    generated-<plant>/, OWN) that name it, case-insensitively."""
    own = (f"derive/plants/{plant}/", f"generated-{plant}/", *OWN)
    listed = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()
    name = re.compile(re.escape(plant), re.I)
    code, comments = [], []
    for path in listed:
        if path.startswith(own) or not (REPO / path).is_file():
            continue
        text = (REPO / path).read_text(errors="replace")
        if name.search(text):
            (code if name.search(_code_only(path, text)) else comments).append(path)
    return code, comments


def plant_report(plant):
    code, comments = plant_mentions(plant)
    lines = [f"Files outside derive/plants/{plant}/, generated-{plant}/, configs/, tests/, docs/, results/ and README.md that "
             f"name the {plant} plant: {len(code)} in code, {len(comments)} in comments or docstrings only."]
    lines += ["", "In code:", ""] + [f"- `{p}`" for p in code] if code else ["", "In code: none."]
    lines += ["", "In comments only (examples):", ""] + [f"- `{p}`" for p in comments] if comments else []
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    import sys
    if len(sys.argv) == 3 and sys.argv[1] == "--plant":
        print(plant_report(sys.argv[2]), end="")
    else:
        print(report(), end="")
