"""simulation/binding.py: loading and its checks, the struct layouts, stepping, run() validation."""
import ctypes
import json
import math
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from codegen import c_printer, controllers, spec_schema
from simulation import binding, library

PRECISIONS = ("f32", "f64")
PAPER = "configs/paper.toml"


@pytest.fixture(scope="module")
def libs(c_build):
    return {p: binding.load(p) for p in PRECISIONS}


@pytest.fixture(scope="module")
def cfg(repo):
    from codegen import config
    return config.load_config(repo / PAPER)


@pytest.fixture
def repo_copy(repo, tmp_path):
    """A copy of the kit generated/: all the binding reads (the kit is self-contained)."""
    kit = tmp_path / "kit"
    shutil.copytree(repo / "generated", kit)
    return kit


# --- Loading -----------------------------------------------------------------------------------

@pytest.mark.parametrize("precision", PRECISIONS)
def test_every_library_loads(libs, precision, c_build):
    lib = libs[precision]
    assert lib.precision == precision and lib.precision_bits == (32 if precision == "f32" else 64)
    assert lib.path == c_build / f"libiwp_{precision}.so"
    assert re.fullmatch(r"[0-9a-f]{64}", lib.sources_hash)
    assert binding.load(precision, c_build).sources_hash == lib.sources_hash


def test_missing_library(tmp_path, c_build):
    with pytest.raises(binding.LibraryError) as error:
        binding.load("f64", tmp_path)
    assert str(tmp_path / "libiwp_f64.so") in str(error.value) and "run make generate" in str(error.value)


def test_precision_mismatch(tmp_path, c_build):
    shutil.copy(c_build / "libiwp_f32.so", tmp_path / "libiwp_f64.so")
    with pytest.raises(binding.LibraryError, match="expected a f64 library.*it is a f32 library"):
        binding.load("f64", tmp_path)


def test_unknown_precision():
    with pytest.raises(ValueError, match="f16"):
        binding.load("f16")


def test_a_faithful_copy_of_the_sources_loads(repo_copy, c_build):
    assert binding.load("f32", c_build, kit=repo_copy).precision == "f32"


def test_stale_library_after_a_source_edit(repo_copy, c_build):
    built = binding.load("f64", c_build).sources_hash
    path = repo_copy / "sim/iwp_build_info.c"
    path.write_text(path.read_text() + "/* edited */\n")
    with pytest.raises(binding.LibraryError) as error:
        binding.load("f64", c_build, kit=repo_copy)
    message = str(error.value)
    manifest = json.loads((repo_copy / "manifest.json").read_text())
    current = binding.sources_hash(repo_copy, manifest["hashed_sources"])
    assert "stale" in message and built in message and current in message and current != built
    assert f"run make -C {repo_copy} sim" in message  # another kit than generated/: its own build


def test_stale_library_after_a_manifest_edit(repo_copy, c_build):
    path = repo_copy / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["hashed_sources"] = manifest["hashed_sources"][::-1]  # same files, another order
    path.write_text(json.dumps(manifest))
    with pytest.raises(binding.LibraryError, match="stale.*run make -C .* sim"):
        binding.load("f32", c_build, kit=repo_copy)


def test_missing_manifest_and_missing_hashed_source(repo_copy, c_build):
    (repo_copy / "sim/iwp_sim.hpp").unlink()
    with pytest.raises(binding.LibraryError, match="iwp_sim.hpp.*missing.*regenerate it: iwp generate --config .*config.toml --out "):
        binding.load("f64", c_build, kit=repo_copy)
    (repo_copy / "manifest.json").unlink()
    with pytest.raises(binding.LibraryError, match="manifest.json not found.*regenerate it: iwp generate --config "):
        binding.load("f64", c_build, kit=repo_copy)


def test_the_repositorys_own_kit_says_make_generate(repo, monkeypatch, tmp_path):
    monkeypatch.setattr(library, "REPO_BUILD", tmp_path)  # no library there
    with pytest.raises(binding.LibraryError, match="libiwp_f64.so not found: run make generate"):
        binding.load("f64")


def test_config_edited_after_generation(repo_copy, c_build):
    path = repo_copy / "config.toml"
    path.write_text(path.read_text().replace("neurons = 10", "neurons = 12"))
    with pytest.raises(binding.LibraryError, match="config.toml changed since .* was generated.*regenerate"):
        binding.load("f64", c_build, kit=repo_copy)


def test_kit_given_by_its_manifest_path(repo_copy, c_build):
    assert binding.load("f64", c_build, kit=repo_copy / "manifest.json").kit == repo_copy


def _swapped(spec, struct, a, b):
    """A copy of spec whose struct lists fields a and b the other way round."""
    spec = spec_schema.to_dict(spec)
    fields = spec[struct]
    i, j = [next(k for k, f in enumerate(fields) if f["name"] == n) for n in (a, b)]
    fields[i], fields[j] = fields[j], fields[i]
    return spec


def test_a_wrong_layout_is_refused_field_by_field(libs):
    lib = libs["f64"]
    kind = lib.kind("rac")
    rows = kind.layout_rows()
    binding.check_layout("lib", kind.spec, binding.structures(kind.spec), rows)  # the true one passes
    # same sizes, another order: a sizeof check would accept it
    wrong = _swapped(kind.spec, "params", "kp", "kd")
    with pytest.raises(binding.LibraryError, match=r"iwp_rac_f64_params\.kd is at offset \d+ .* in C, at offset"):
        binding.check_layout("lib", wrong, binding.structures(wrong), rows)
    narrow = spec_schema.to_dict(kind.spec)
    next(f for f in narrow["state"] if f["name"] == "consecutive_faults")["ctype"] = "uint8_t"
    with pytest.raises(binding.LibraryError, match="consecutive_faults"):
        binding.check_layout("lib", narrow, binding.structures(narrow), rows)
    missing = spec_schema.to_dict(kind.spec)
    missing["output"] = [f for f in missing["output"] if f["name"] != "s"]
    with pytest.raises(binding.LibraryError, match=r"iwp_rac_f64_output\.s is missing from the spec"):
        binding.check_layout("lib", missing, binding.structures(missing), rows)


def test_load_refuses_a_spec_that_disagrees_with_the_library(c_build, monkeypatch):
    true_read = binding.read_specs

    def read_swapped(root, manifest, precision):
        specs = true_read(root, manifest, precision)
        specs["nnc"] = _swapped(specs["nnc"], "state", "q_prev", "dq_est")
        return specs

    monkeypatch.setattr(library, "read_specs", read_swapped)
    with pytest.raises(binding.LibraryError, match=r"iwp_nnc_f32_state\.dq_est is at offset"):
        binding.load("f32", c_build)


def test_importing_the_binding_imports_neither_sympy_nor_casadi(repo):
    """A step and a closed-loop run (its plant checked by the config's rules, its RK4 sub-step by
    the plant's printed coefficient form) with numpy alone: no SymPy, CasADi or pydantic."""
    options = binding.sim_options_from_config(repo / "configs/paper.toml")
    code = ("import sys; from simulation import binding; lib = binding.load('f64'); "
            "lib.controller('nnc').step(3.14, 0.0, 0.0); binding.CONTROLLERS; "
            f"lib.run('rac', {options!r}, 500); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('sympy', 'casadi', 'pydantic', 'codegen', 'derive')))")
    result = subprocess.run([sys.executable, "-c", code], cwd=repo, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    # of codegen/ only pure-Python modules: the ranges (the constraints' evaluator), the parameter
    # table (the plant's theta read from its plant.spec.json as JSON), the plant's
    # coefficient form (the sub-step check), the config keys, the run protocol (the default
    # sub-steps), the simulator's structs and the spec's types (the specs are read typed) and the plant's
    # rules (value_rules: the config's checks without pydantic)
    assert result.stdout.strip() == ("['codegen', 'codegen.param_ranges', 'codegen.param_sources', "
                                     "'codegen.param_table', 'codegen.plant_coefficients', 'codegen.run_protocol', 'codegen.sim_abi', "
                                     "'codegen.spec_schema', 'codegen.value_rules']")


# --- Struct layouts ----------------------------------------------------------------------------------

def _c_struct_fields(header, type_name):
    """(C type, field, count) of `typedef struct { ... } type_name;` in a generated header, the
    dimension macros resolved with the header's own #defines."""
    macros = {m.group(1): int(m.group(2)) for m in re.finditer(r"#define (\w+) (\d+)u?\b", header)}
    body = re.search(r"typedef struct \{([^{}]*)\} " + type_name + ";", header).group(1)
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    fields = []
    for m in re.finditer(r"(\w+)\s+(\w+)(?:\[([\w\s*]+)\])?;", body):
        count = math.prod(macros[d.strip()] for d in m.group(3).split("*")) if m.group(3) else 1
        fields.append((m.group(1), m.group(2), count))
    return fields


C_TYPES = {ctypes.c_float: "float", ctypes.c_double: "double", ctypes.c_uint32: "uint32_t", ctypes.c_uint8: "uint8_t",
           ctypes.c_int32: "int32_t"}


@pytest.mark.parametrize("precision", PRECISIONS)
def test_ctypes_structs_match_the_generated_headers(libs, repo, cfg, precision):
    lib = libs[precision]
    for controller in controllers.all_controllers(cfg):
        kind = lib.kind(controller.name)
        header = (repo / f"generated/{controller.name}/{kind.prefix}.h").read_text()
        names = {kind.Params: f"{kind.prefix}_params"}
        for struct, suffix in ((kind.Params, "params"), (kind.State, "state"), (kind.Output, "output")):
            ours = []
            for name, t in struct._fields_:
                base = t._type_ if issubclass(t, ctypes.Array) else t
                ours.append((names.get(base) or C_TYPES[base], name, getattr(t, "_length_", 1)))
            assert ours == _c_struct_fields(header, f"{kind.prefix}_{suffix}"), (kind.prefix, suffix)
        assert [name for name, _ in kind.Params._fields_] == [p.name for p in controller.params]


@pytest.mark.parametrize("precision", PRECISIONS)
def test_default_params_are_the_config(libs, cfg, precision):
    lib = libs[precision]
    prec = next(p for p in c_printer.PRECISIONS if p.name == precision)
    for controller in controllers.all_controllers(cfg):
        params = binding.struct_to_dict(lib.default_params(controller.name))
        for p in controller.params:
            want = np.array(p.default, dtype=np.float32 if prec.ctype == "float" else np.float64)
            assert np.array_equal(np.atleast_1d(params[p.name]), want), (controller.name, p.name)


def test_params_overrides(libs):
    lib = libs["f64"]
    params = lib.params("rac", kp=12.0, gamma=[1, 2, 3, 4], theta_hat0=0.5)
    assert params.kp == 12.0 and list(params.gamma) == [1, 2, 3, 4] and list(params.theta_hat0) == [0.5] * 4
    with pytest.raises(ValueError, match="no field 'ki'"):
        lib.params("rac", ki=1.0)
    with pytest.raises(ValueError, match="unknown controller 'lqr'"):
        lib.default_params("lqr")
    assert lib.num_adaptive("model_based") == 0 and lib.num_adaptive("nnc") == 10


# --- Stepping ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("name", binding.CONTROLLERS)
def test_each_controller_steps(libs, precision, name):
    lib = libs[precision]
    ctl = lib.controller(name)
    na = lib.num_adaptive(name)
    assert ctl.adaptive().shape == (na,)
    ref = ctl.reference(0.0)
    assert np.allclose(ref, [math.pi, 0.25 * 10.0, 0.0], atol=1e-6)
    tau, status, out = ctl.step(math.pi, 0.0, 0.0)
    assert status == binding.STATUS_OK and math.isfinite(tau) and abs(tau) <= 10
    assert set(out) == {"tau", "tau_unsaturated", "y", "dy", "s", "x"} and out["x"].shape == (6,)
    for k in range(1, 20):
        tau, status, out = ctl.step(math.pi + 1e-3 * k, 0.0, 1e-3 * k)
        assert status & binding.FAULT_MASK == 0 and abs(tau) <= 10
    assert out["x"][1] != 0.0  # the estimated pendulum velocity
    tau, status, out = ctl.step_full([math.pi, 0.0, 0.0, *ref])
    assert status == binding.STATUS_OK and np.allclose(out["x"], [math.pi, 0, 0, *ref])
    tau, status, out = ctl.step_reference(math.pi, 0.0, ref)
    assert status & binding.FAULT_MASK == 0
    tau, status, _ = ctl.step(float("nan"), 0.0, 0.0)
    assert status & binding.FAULT_NONFINITE_INPUT and tau == 0.0
    ctl.init()
    assert np.array_equal(ctl.adaptive(), np.zeros(na))
    with pytest.raises(ValueError, match="expected 6 real numbers"):
        ctl.step_full([0.0] * 5)


def test_controllers_are_independent(libs):
    lib = libs["f64"]
    a, b = lib.controller("nnc"), lib.controller("nnc")
    for k in range(50):
        a.step_full([math.pi + 0.1, 0.0, 0.0, math.pi, 2.5, -10.0])
    assert np.any(a.adaptive() != 0) and np.all(b.adaptive() == 0)


def test_bad_params_are_named(libs):
    lib = libs["f32"]
    with pytest.raises(ValueError, match=r"kp = -1 must be > 0"):
        lib.controller("pid", lib.params("pid", kp=-1.0))
    with pytest.raises(ValueError, match=r"Nyquist"):
        lib.controller("rac", lib.params("rac", velocity_cutoff_hz=600.0))
    with pytest.raises(TypeError, match="iwp_rac_f32_params"):
        lib.controller("rac", lib.default_params("nnc"))
    assert lib.check_params("pid", lib.params("pid", ki=-1.0)) == binding.FAULT_BAD_PARAMS


# --- run() ------------------------------------------------------------------------------------------

def test_run_returns_the_documented_arrays(libs):
    log = libs["f32"].run("nnc", binding.sim_options_from_config(PAPER), 25)
    shapes = {k: v.shape for k, v in log.items()}
    assert shapes == {"t": (25,), "q": (25, 2), "dq": (25, 2), "qd": (25,), "y": (25,), "tau": (25,),
                      "adaptive": (25, 10), "status": (25,)}
    assert log["status"].dtype == np.uint32 and log["t"].dtype == np.float64
    assert libs["f64"].run("pid", binding.sim_options_from_config(PAPER), 0)["q"].shape == (0, 2)


def test_sim_options_from_config(repo, cfg):
    options = binding.sim_options_from_config(cfg, substeps=4, phase=(0.5, 0.25))
    assert options == binding.sim_options_from_config(repo / PAPER, substeps=4, phase=(0.5, 0.25))
    assert options["theta"] == tuple(cfg.plant.theta) and options["x0"] == (math.pi, 0.0, 0.0, 0.0)
    assert options["period"] == 1e-3 and options["substeps"] == 4 and options["ideal_measurement"] is False
    assert options["pendulum_counts"] == 4000 and options["wheel_counts"] == 2000
    assert options["encoder_phase"] == (0.5, 0.25)
    assert binding.sim_options_from_config(cfg, ideal=True)["ideal_measurement"] is True
    assert binding.steps_from_config(cfg) == 10_000


BAD_OPTIONS = [
    ({"substeps": 0}, "substeps"),
    ({"substeps": 2.5}, "substeps"),
    ({"period": 0.0}, "period"),
    ({"period": float("nan")}, "period"),
    ({"theta": (1.0, 2.0)}, "theta"),
    ({"theta": (0.377, 0.005, float("inf"), 2.356, 0.00754)}, "theta"),
    ({"x0": (0.0, 0.0, "a", 0.0)}, "x0"),
    ({"gravity": None}, "gravity"),
    ({"pendulum_counts": 0}, "pendulum_counts"),
    ({"wheel_counts": float("nan")}, "wheel_counts"),
    ({"encoder_phase": (0.0, 1.0)}, "encoder_phase"),
    ({"t0": float("inf")}, "t0"),
    ({"ideal_measurement": "yes"}, "ideal_measurement"),
    ({"substep": 4}, "unknown option.*'substep'"),
]


@pytest.mark.parametrize("change, named", BAD_OPTIONS)
def test_run_rejects_bad_options_naming_them(libs, change, named):
    options = {**binding.sim_options_from_config(PAPER), **change}
    with pytest.raises(ValueError, match=named):
        libs["f64"].run("rac", options, 10)


def test_run_rejects_missing_options_bad_steps_and_bad_params(libs):
    lib = libs["f64"]
    options = binding.sim_options_from_config(PAPER)
    with pytest.raises(ValueError, match="missing option.*'theta'"):
        lib.run("pid", {k: v for k, v in options.items() if k != "theta"}, 10)
    with pytest.raises(ValueError, match="n_steps"):
        lib.run("pid", options, -1)
    with pytest.raises(ValueError, match="n_steps"):
        lib.run("pid", options, 10.0)
    with pytest.raises(ValueError, match="gamma\\[2\\] = 0 must be > 0"):
        lib.run("rac", options, 10, params=lib.params("rac", gamma=[1, 1, 0, 1]))
    # the counts are only needed with encoders
    ideal = {**options, "ideal_measurement": True, "pendulum_counts": 0, "wheel_counts": 0}
    assert lib.run("pid", ideal, 10)["t"].shape == (10,)
    minimal = {k: options[k] for k in ("theta", "gravity", "x0", "period")}
    assert lib.run("pid", {**minimal, "ideal_measurement": True}, 10)["t"].shape == (10,)


# --- run() refuses parameters that do not belong to the options or the library ----------------------

@pytest.mark.parametrize("precision", PRECISIONS)
def test_run_refuses_a_period_other_than_the_options(libs, precision):
    lib = libs[precision]
    options = binding.sim_options_from_config(PAPER)
    assert options["period"] == 0.001
    with pytest.raises(ValueError, match=r"params\.period = 0\.002\d* s but options\['period'\] = 0\.001 s"):
        lib.run("rac", options, 10, params=lib.params("rac", period=0.002))
    assert lib.run("rac", {**options, "period": 0.002}, 10, params=lib.params("rac", period=0.002))["t"][1] == 0.002


def test_run_refuses_params_of_another_precision_or_neurons_count(libs, repo, tmp_path):
    f32, f64 = libs["f32"], libs["f64"]
    options = binding.sim_options_from_config(PAPER)
    with pytest.raises(ValueError, match="iwp_rac_f32_params, of precision f32, but the library is f64"):
        f64.run("rac", options, 10, params=f32.default_params("rac"))
    spec = spec_schema.to_dict(f64.spec("nnc"))
    for d in spec["dimensions"]:
        if d["name"] in ("NUM_NEURONS", "NUM_ADAPTIVE"):
            d["value"] = 5
    for p in spec["params"]:
        if "NUM_NEURONS" in p["dims"]:
            p["count"] //= 2
    smaller = binding.structures(spec)[0]()
    with pytest.raises(ValueError, match="NUM_ADAPTIVE = 5, the library's iwp_nnc_f64 has NUM_ADAPTIVE = 10"):
        f64.run("nnc", options, 10, params=smaller)


def test_params_edited_after_init_change_nothing_until_set_params(libs):
    lib = libs["f64"]
    ctl = lib.controller("pid")
    first = lib.controller("pid")
    ctl.params.kp = float("nan")  # the C state holds the copy init validated
    assert ctl.step(3.0, 0.0, 0.0)[:2] == first.step(3.0, 0.0, 0.0)[:2]
    with pytest.raises(ValueError, match="kp = nan is not finite"):
        ctl.set_params(ctl.params)
    ctl.set_params(lib.params("pid", kp=20.0))
    assert ctl.step(3.0, 0.0, 1e-3)[0] != first.step(3.0, 0.0, 1e-3)[0]


@pytest.mark.parametrize("config", ["configs/heavy-wheel.toml", "configs/fast-small.toml"])
def test_params_from_config_reads_the_keys_the_spec_names(libs, repo, config):
    """Without SymPy, from the spec's config keys: the same values codegen's defaults would be."""
    from codegen import config as config_module
    other = config_module.load_config(repo / config)
    for precision in PRECISIONS:
        lib = libs[precision]
        for controller in controllers.all_controllers(other):
            if controller.name == "nnc" and other.nnc.neurons != lib.num_adaptive("nnc"):
                continue
            got = binding.struct_to_dict(lib.params_from_config(controller.name, other))
            for p in controller.params:
                want = np.array(p.default, dtype=np.float32 if precision == "f32" else np.float64)
                assert np.array_equal(np.atleast_1d(got[p.name]), want), (config, controller.name, p.name)


def test_the_simulators_structs_are_checked_field_by_field(libs, monkeypatch):
    """iwp_sim_options, _log and _summary (codegen/sim_abi.py) against the library's
    iwp_P_layout_sim table: the true structures pass at load, a reordered or missing field is
    refused naming it."""
    from simulation import structs
    lib = libs["f64"]
    layout = lib._dll.iwp_f64_layout_sim
    layout.restype, layout.argtypes = ctypes.c_long, [ctypes.POINTER(ctypes.POINTER(structs.LayoutRow))]
    rows_ptr = ctypes.POINTER(structs.LayoutRow)()
    rows = [rows_ptr[i] for i in range(layout(ctypes.byref(rows_ptr)))]
    assert {r.structure.decode() for r in rows} == {"iwp_sim_options", "iwp_sim_log", "iwp_sim_summary"}
    structs.check_sim_layout("lib", rows)
    fields = dict(structs.sim_abi.SIM_STRUCTS)
    swapped = list(fields["iwp_sim_options"])
    swapped[4], swapped[5] = swapped[5], swapped[4]  # substeps <-> ideal_measurement: same sizes
    monkeypatch.setitem(structs.SIM_STRUCTURES, "iwp_sim_options", structs._sim_structure("iwp_sim_options", swapped))
    with pytest.raises(binding.LibraryError, match=r"iwp_sim_options\.ideal_measurement is at offset \d+ with 4 "
                                                   r"bytes in C, at offset \d+ .* in codegen/sim_abi.py's ctypes"):
        structs.check_sim_layout("lib", rows)
    fewer = [f for f in fields["iwp_sim_summary"] if f[0] != "finite"]
    monkeypatch.setitem(structs.SIM_STRUCTURES, "iwp_sim_summary", structs._sim_structure("iwp_sim_summary", fewer))
    monkeypatch.setitem(structs.SIM_STRUCTURES, "iwp_sim_options", structs._sim_structure("iwp_sim_options",
                                                                                         fields["iwp_sim_options"]))
    with pytest.raises(binding.LibraryError, match=r"iwp_sim_summary\.finite is missing from codegen/sim_abi.py's"):
        structs.check_sim_layout("lib", rows)


TRUNCATED_LOAD = """
import sys
from simulation import binding
try:
    binding.load("f64", sys.argv[1])
except binding.LibraryError as error:
    print(error)
    sys.exit(7)
"""


@pytest.mark.parametrize("keep", [0.05, 0.5, 0.99])
def test_a_truncated_library_is_refused_not_a_sigbus(tmp_path, c_build, keep):
    """Issue 22: dlopen of a truncated libiwp_f64.so mapped pages past the file's end and killed
    Python with SIGBUS; the binding reads the ELF headers first and refuses it (in a child
    process, so a crash would fail this test rather than end the session)."""
    data = (c_build / "libiwp_f64.so").read_bytes()
    (tmp_path / "libiwp_f64.so").write_bytes(data[:int(len(data) * keep)])
    result = subprocess.run([sys.executable, "-c", TRUNCATED_LOAD, str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 7, (result.returncode, result.stderr)
    assert "truncated or damaged" in result.stdout and "run make generate" in result.stdout, result.stdout


def test_a_file_that_is_not_elf_is_refused(tmp_path, c_build):
    (tmp_path / "libiwp_f64.so").write_text("not a library\n")
    with pytest.raises(binding.LibraryError, match="not a little-endian ELF file"):
        binding.load("f64", tmp_path)
