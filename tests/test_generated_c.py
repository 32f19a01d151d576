"""The generated C itself: strict compilation, float purity, C/C++ headers, traceability."""
import re
import shutil
import subprocess

import pytest

from codegen import emit
from simulation import binding

STRICT_C = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion",
            "-Wfloat-conversion", "-Wmissing-prototypes", "-Wshadow", "-Werror"]
STRICT_CXX = ["-std=c++17", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
# Every libm function in double; a float object must reference none of them.
DOUBLE_MATH = {"sin", "cos", "tan", "tanh", "exp", "log", "sqrt", "fabs", "floor", "pow", "fmin", "fmax",
               "sincos", "atan2", "ceil", "round", "fmod", "sinh", "cosh", "asin", "acos", "atan"}
CONTROLLERS = binding.CONTROLLERS  # the kit's (generated/manifest.json)
RUNTIME_LAYOUTS = 2  # generated/sim/iwp_layout_{f32,f64}.c

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is required (make setup installs it)")


def _sources(repo, precision=None):
    files = sorted([*(f for folder in (*CONTROLLERS, "plant") for f in (repo / "generated" / folder).glob("*.c")),
                    *(repo / "generated/sim").glob("iwp_layout_*.c")])
    return [f for f in files if precision is None or f.stem.endswith(precision)]


def _compile(source, out, extra=()):
    generated = source.parents[1]
    includes = [f"-I{folder}" for folder in sorted(generated.iterdir()) if folder.is_dir()]
    result = subprocess.run(["gcc", *STRICT_C, *extra, *includes, "-c", str(source), "-o", str(out)],
                            capture_output=True, text=True)
    assert result.returncode == 0, f"{source.name} does not compile warning-free:\n{result.stderr}"
    return out


@pytest.fixture(scope="module")
def objects(repo, tmp_path_factory):
    folder = tmp_path_factory.mktemp("objects")
    return {src.stem: _compile(src, folder / f"{src.stem}.o") for src in _sources(repo)}


def test_every_controller_is_generated_in_both_precisions(repo):
    for name in CONTROLLERS:
        for precision in ("f32", "f64"):
            for ext in ("h", "c"):
                assert (repo / "generated" / name / f"iwp_{name}_{precision}.{ext}").is_file()


def test_every_generated_c_file_compiles_with_the_strict_flags(objects):
    assert len(objects) == 2 * len(CONTROLLERS) + 1 + RUNTIME_LAYOUTS  # + the plant


def _undefined(obj):
    out = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


@pytest.mark.parametrize("name", CONTROLLERS)
def test_float_objects_reference_no_double_math(objects, name):
    symbols = _undefined(objects[f"iwp_{name}_f32"])
    assert not symbols & DOUBLE_MATH, f"float build of {name} calls double math: {symbols & DOUBLE_MATH}"
    assert symbols <= {s + "f" for s in DOUBLE_MATH}, f"unexpected references {symbols}"
    # and the double build really is the double one
    assert not _undefined(objects[f"iwp_{name}_f64"]) & {s + "f" for s in DOUBLE_MATH}


def test_the_symbol_check_can_fail(tmp_path):
    """The purity test detects a double call in float code (so it is not vacuous)."""
    src = tmp_path / "impure.c"
    src.write_text("#include <math.h>\nfloat impure(float x);\nfloat impure(float x) { return (float)sin((double)x); }\n")
    obj = tmp_path / "impure.o"
    subprocess.run(["gcc", "-std=c99", "-O2", "-c", str(src), "-o", str(obj)], check=True)
    assert "sin" in _undefined(obj)


_DOUBLE_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:e[-+]?\d+)?|\d+e[-+]?\d+)(?![\w.])(?!f)")


@pytest.mark.parametrize("name", CONTROLLERS)
def test_float_sources_have_no_double_literal_or_type(repo, name):
    text = (repo / "generated" / name / f"iwp_{name}_f32.c").read_text()
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    assert "double" not in code
    assert not _DOUBLE_LITERAL.findall(code), _DOUBLE_LITERAL.findall(code)[:5]
    assert re.search(r"\d\.\d*f", code), "expected float literals"


@pytest.mark.parametrize("header", [f"{n}/iwp_{n}_{p}.h" for n in CONTROLLERS for p in ("f32", "f64")]
                         + ["plant/iwp_plant_f64.h"])
def test_headers_compile_as_c_and_as_cpp(repo, header, tmp_path):
    path = repo / "generated" / header
    src = f'#include "{path}"\n'
    for compiler, flags, lang in (("gcc", STRICT_C, "c"), ("g++", STRICT_CXX, "c++")):
        result = subprocess.run([compiler, *flags, "-x", lang, "-fsyntax-only", "-"], input=src,
                                capture_output=True, text=True)
        assert result.returncode == 0, f"{header} as {lang}:\n{result.stderr}"


def test_both_precisions_of_every_controller_link_into_one_program(repo, objects, tmp_path):
    includes = [f"#include \"{repo}/generated/{n}/iwp_{n}_{p}.h\"" for n in CONTROLLERS for p in ("f32", "f64")]
    calls = []
    for n in CONTROLLERS:
        for p in ("f32", "f64"):
            prefix = f"iwp_{n}_{p}"
            calls.append(f"  {{ {prefix}_params p; {prefix}_state s; {prefix}_output o; {prefix}_default_params(&p);"
                         f" if ({prefix}_init(&s, &p)) return 1; (void){prefix}_step(&s, 3.1f, 0.0f, 0.0f, &o);"
                         f" if (o.tau != o.tau) return 2; }}")
    main = tmp_path / "main.c"
    main.write_text("\n".join(includes) + "\nint main(void)\n{\n" + "\n".join(calls) + "\n  return 0;\n}\n")
    objs = [str(objects[f"iwp_{n}_{p}"]) for n in CONTROLLERS for p in ("f32", "f64")]
    exe = tmp_path / "main"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", str(main), *objs, "-lm", "-o", str(exe)], check=True)
    assert subprocess.run([str(exe)]).returncode == 0


@pytest.mark.parametrize("path", ["pid/iwp_pid_f32.c", "pid/iwp_pid_f64.h", "rac/iwp_rac_f32.c",
                                  "nnc/iwp_nnc_f64.c", "model_based/iwp_model_based_f32.h",
                                  "plant/iwp_plant_f64.c"])
def test_files_carry_config_and_a_valid_content_hash(repo, path):
    text = (repo / "generated" / path).read_text()
    assert re.search(r"Config: configs/paper.toml\n \*   \(sha256 [0-9a-f]{64}\)", text)
    assert emit.content_hash_is_valid(text)
    assert not emit.content_hash_is_valid(text.replace("w[0]", "w[1]", 1) if "w[0]" in text else text + " ")


@pytest.mark.parametrize("name,equations", [("pid", ["(67)", "(69)"]), ("model_based", ["(22)", "(69)"]),
                                            ("rac", ["(51)", "(63)", "(59)"]), ("nnc", ["(39)", "(40)", "(43)"])])
def test_each_generated_function_names_its_paper_equations(repo, name, equations):
    text = (repo / "generated" / name / f"iwp_{name}_f64.c").read_text()
    chunks = re.split(r"\nstatic (?:void|float|double|uint32_t) ", text)
    assert len(chunks) > 3
    for before, after in zip(chunks, chunks[1:]):
        function = after.split("(")[0]
        if not re.search(r"^  (float|double) w\[", after.split("\n}\n")[0], re.M):
            continue  # runtime helpers; the kernels (one per equation) hold a CasADi work array
        comment = before[before.rindex("/*"):]
        assert before.rstrip().endswith("*/") and re.match(r"/\* (\(\d+\)|NOTES\.md)", comment), \
            f"{function} lacks a comment naming its equation"
    for eq in equations:
        assert eq in text


def test_no_heap_no_globals_no_recursion(repo):
    for src in _sources(repo):
        code = re.sub(r"/\*.*?\*/", "", src.read_text(), flags=re.S)
        assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", code), src.name
        # file-scope variables must be const (the defaults tables)
        for line in code.splitlines():
            if re.match(r"^(static\s+)?(float|double|int|unsigned)\s+\w+\s*(\[|=|;)", line):
                pytest.fail(f"{src.name}: mutable global: {line}")
        functions = re.findall(r"^\w[\w\s\*]*\b(\w+)\(([^;]*?)\)\s*\{(.*?)^\}", code, flags=re.S | re.M)
        for name, _, body in functions:
            assert not re.search(rf"\b{name}\s*\(", body), f"{src.name}: {name} is recursive"


def test_storage_reuse_follows_the_kernels_instruction_order():
    """The NNC's increment may take the activations' array (sigma, in z) because its step kernel
    reads every sigma before it writes an increment; a kernel whose output comes before a read
    (the same law, outputs swapped so the increment's instructions come first) gets no reuse."""
    import dataclasses

    from codegen import config as config_module, controllers, generate
    from pathlib import Path
    cfg = config_module.load_config(Path(__file__).resolve().parents[1] / "configs" / "paper.toml")
    built = {c.name: c for c in controllers.all_controllers(cfg)}
    assert generate.storage_reuse(built["nnc"]) == {"increment": {"name": "sigma", "storage": "z"}}
    assert all(generate.storage_reuse(built[n]) == {} for n in ("pid", "model_based", "rac"))
    nnc = built["nnc"]
    step = nnc.law[-1].kernel
    kernels = tuple(dataclasses.replace(k, outputs=tuple(reversed(k.outputs))) if k.name == step else k
                    for k in nnc.kernels)
    assert generate.storage_reuse(dataclasses.replace(nnc, kernels=kernels)) == {}
