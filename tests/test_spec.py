"""The controller specs (codegen/spec.py) and what is rendered from them: the templates name no
controller, the JSON is the description every consumer reads, and the generated C reads as a
firmware reviewer wants it (scalars, dimension macros, <stdint.h> types, C spelling, 100 columns,
each header about its own controller, no unused macro)."""
import json
import re

import pytest

from codegen import controllers, spec as spec_module

NAMES = controllers.CONTROLLER_NAMES
PRECISIONS = ("f32", "f64")
CASES = [(n, p) for n in NAMES for p in PRECISIONS]


def _spec(repo, name, precision):
    return json.loads((repo / "generated" / name / f"iwp_{name}_{precision}.spec.json").read_text())


def _comments(text):
    return re.findall(r"/\*.*?\*/", text, flags=re.S)


def test_no_template_names_a_controller(repo):
    pattern = re.compile(r"\b(" + "|".join(NAMES) + r")\b", re.I)
    templates = sorted((repo / "codegen/templates").glob("*.j2"))
    assert len(templates) >= 5
    for template in templates:
        for number, line in enumerate(template.read_text().splitlines(), 1):
            assert not pattern.search(line), f"{template.name}:{number} names a controller: {line.strip()}"


def test_the_template_check_can_fail():
    pattern = re.compile(r"\b(" + "|".join(NAMES) + r")\b", re.I)
    assert pattern.search('{% if c.name == "nnc" %}') and not pattern.search("{{ spec.controller }}")


@pytest.mark.parametrize("name,precision", CASES)
def test_every_spec_describes_its_controller(repo, name, precision):
    spec = _spec(repo, name, precision)
    assert spec["spec_version"] == spec_module.SPEC_VERSION
    assert (spec["controller"], spec["precision"], spec["prefix"]) == (name, precision, f"iwp_{name}_{precision}")
    assert spec["real"] == ("float" if precision == "f32" else "double")
    dims = {d["name"]: d["value"] for d in spec["dimensions"]}
    for p in spec["params"]:
        assert set(p) == {"name", "ctype", "dims", "count", "unit", "default", "interval", "config_key", "doc"}
        assert len(p["default"]) == p["count"] and (p["count"] == 1) == (not p["dims"])
        if p["dims"]:
            assert p["count"] == __import__("math").prod(dims[d] for d in p["dims"]), p["name"]
        lo, hi = p["interval"]["lower"], p["interval"]["upper"]
        assert all(lo <= v <= hi for v in p["default"]), p["name"]
        assert p["interval"]["why"], p["name"]
    kernels = {k["name"] for k in spec["kernels"]}
    plan = spec["step_plan"]
    # one step kernel evaluates y, y', s, tau and (adaptive) the increment together
    assert plan["calls"][-1]["results"][:4] == ["y", "dy", "s", "tau"]
    assert {c["kernel"] for c in plan["calls"] if "kernel" in c} <= kernels
    # the element-wise maps use the portable math in float, libm in double (cheaper on x86-64)
    maps = [c["map"] for c in plan["calls"] if "map" in c]
    assert spec["portable_math"] == (maps if spec["real"] == "float" else [])
    assert all(k["equations"] for k in spec["kernels"])
    assert bool(spec["adaptive"]) == (dims["NUM_ADAPTIVE"] > 0) == ("increment" in plan["calls"][-1]["results"])
    assert [b["name"] for b in spec["status_bits"]][0] == "STATUS_OK"


def test_the_spec_json_is_the_header(repo):
    """Every field, dimension and status bit of the header comes from the spec, in order."""
    for name, precision in CASES:
        spec = _spec(repo, name, precision)
        header = (repo / "generated" / name / f"{spec['prefix']}.h").read_text()
        code = re.sub(r"/\*.*?\*/", "", header, flags=re.S)
        for d in spec["dimensions"]:
            assert re.search(rf"#define {spec['macro_prefix']}_{d['name']} {d['value']}u\s", code), d
        for b in spec["status_bits"]:
            assert re.search(rf"#define {spec['macro_prefix']}_{b['name']} {b['value']}u\s", code), b
        for struct in ("params", "state", "output"):
            body = re.search(r"typedef struct \{([^{}]*)\} " + spec["prefix"] + "_" + struct + ";", code).group(1)
            assert re.findall(r"(\w+)(?:\[[^\]]*\])?;", body) == [f["name"] for f in spec[struct]], struct


@pytest.mark.parametrize("name,precision", CASES)
def test_generated_c_reads_as_a_firmware_reviewer_wants(repo, name, precision):
    prefix = f"iwp_{name}_{precision}"
    header = (repo / "generated" / name / f"{prefix}.h").read_text()
    source = (repo / "generated" / name / f"{prefix}.c").read_text()
    for text, what in ((header, "h"), (source, "c")):
        long_lines = [line for line in text.splitlines() if len(line) > 100]
        assert not long_lines, (what, long_lines[:2])
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
        # status words and counters are <stdint.h> types; no plain int/unsigned in the interface
        assert not re.search(r"\bunsigned\b", code), what
        assert not re.search(r"\bi < \d+", code), what
        assert not re.search(r"(const )?(float|double) \w+\[1\]", code), "one-element arrays: " + what
        for comment in _comments(text):  # C spellings in comments
            assert not re.search(r"\bk_[pdi]\b|\*\*|\bAbs\(|\bsign\(", comment), comment[:120]
    # dimensions come from the header's macros: no number sizes an array (the kernels' CasADi
    # work arrays w[] aside); numbers index, never size
    assert not re.search(r"\[\d+\]", re.sub(r"/\*.*?\*/", "", header, flags=re.S))
    code = re.sub(r"/\*.*?\*/", "", source, flags=re.S)
    assert not re.search(r"(float|double|uint32_t) (?!w\[)\w+\[\d+\]", code)


def test_each_header_is_about_its_own_controller(repo):
    others = {"pid": ("theta_hat", "W_hat", "Gamma"), "model_based": ("theta_hat", "W_hat", "Gamma"),
              "rac": ("W_hat", "neurons"), "nnc": ("theta_hat", "Gamma")}
    for name, precision in CASES:
        header = (repo / "generated" / name / f"iwp_{name}_{precision}.h").read_text()
        for word in others[name]:
            assert word not in header, (name, precision, word)


def test_every_macro_of_a_header_is_used(repo):
    # the C sources only (c_runtime/fuzz holds corpus files; c_runtime/host the counts loop), not
    # the checking tools' own C (c_runtime/firmware: mathcheck.c, refcheck.c)
    runtime = "".join(p.read_text() for p in (repo / "c_runtime").rglob("*")
                      if p.is_file() and p.suffix in {".c", ".h", ".cpp", ".hpp"} and "firmware" not in p.parts)
    for name, precision in CASES:
        prefix = f"iwp_{name}_{precision}"
        header = (repo / "generated" / name / f"{prefix}.h").read_text()
        source = (repo / "generated" / name / f"{prefix}.c").read_text()
        body = re.sub(r"#define \w+", "", header) + source
        upper = prefix.upper() + "_"
        for macro in re.findall(r"#define (\w+)", header):
            if macro == f"{upper}H" or macro in ("IWP_CODEGEN_VERSION", f"{upper}CONFIG_SHA256"):
                continue  # the guard; what the header was generated from, for the firmware's own build
            generic = "UPPER##_" + macro[len(upper):]  # c_runtime's traits name them by pasting
            assert macro in body or generic in runtime, macro


def test_reset_is_not_init(repo):
    for name, precision in CASES:
        header = (repo / "generated" / name / f"iwp_{name}_{precision}.h").read_text()
        assert re.search(rf"uint32_t iwp_{name}_{precision}_reset\(iwp_{name}_{precision}_state \*s\);", header)


def test_pyflakes_finds_nothing(repo):
    """No unused import, no undefined name, no dead assignment in the Python of the repo."""
    import io
    from pyflakes import api, reporter
    out, err = io.StringIO(), io.StringIO()
    count = api.checkRecursive([str(repo / d) for d in ("derive", "codegen", "simulation", "app", "tests")],
                                    reporter.Reporter(out, err))
    assert count == 0, out.getvalue() + err.getvalue()


def test_set_params_moves_are_the_fields_derived_from_params(repo):
    """The fault contract's set_params_moves is read off the state layout (from_params), so a new
    derived field cannot be left out of it (the fuzzer found one that was: ref_frequency_nco)."""
    import json
    for spec_path in sorted((repo / "generated").glob("*/iwp_*_f*.spec.json")):
        spec = json.loads(spec_path.read_text())
        derived = [f["name"] for f in spec["state"] if f["from_params"]]
        assert spec["fault_contract"]["set_params_moves"] == derived, spec_path.name
        assert "params" in derived and "q_prev" not in derived and "adaptive" not in derived
        # every field whose doc says it is derived from the params is flagged, and only those
        assert derived == [f["name"] for f in spec["state"] if f["name"] == "params" or "from params" in f["doc"]]
