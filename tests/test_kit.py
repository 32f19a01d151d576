"""The kit folder (generated/ is the one of configs/paper.toml): self-contained, its Makefile and
CMakeLists.txt, its example mains against the experiment, the README snippets, named configs and
where `make generate` writes. tests/test_install.py does the same from a pip install."""
import hashlib
import json
import math
import re
import shutil
import subprocess

import pytest

from app import cli
from codegen import examples, kit, resources
from codegen import run_protocol as runs
from simulation import experiment

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                                reason="gcc and make are required (make setup installs them)")

PRECISIONS = ("f32", "f64")
PREFIXES = [f"iwp_{c}_{p}" for c in experiment.CONTROLLERS for p in PRECISIONS]
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wmissing-prototypes", "-Wconversion",
          "-Wdouble-promotion", "-Wshadow"]


def parse_example_output(text):
    """(e1 RMS, fault count) from an example main's output."""
    e1 = re.search(r"^e1 RMS over [0-9.]+-[0-9.]+ s: (\S+) rad$", text, re.M)
    faults = re.search(r"^faults: (\d+)$", text, re.M)
    assert e1 and faults, text
    return float(e1.group(1)), int(faults.group(1))


def run_examples(build):
    """{prefix: (e1 RMS, faults)} of the example mains built in build/examples/."""
    out = {}
    for prefix in PREFIXES:
        result = subprocess.run([str(build / "examples" / f"{prefix}_example")], capture_output=True, text=True,
                                check=True)
        out[prefix] = parse_example_output(result.stdout)
    return out


def sequential_rms(log):
    """The e1 RMS of a run summed in time order, as the example main sums it."""
    y = log["y"][runs.in_window(log["t"])]
    total = 0.0
    for v in y:
        total += float(v) * float(v)
    return math.sqrt(total / len(y))


def _tree_digest(root):
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


@pytest.fixture(scope="module")
def kit_copy(repo, tmp_path_factory):
    """generated/ copied alone to a folder outside the repository."""
    copy = tmp_path_factory.mktemp("kit") / "kit"
    shutil.copytree(repo / "generated", copy)
    return copy


@pytest.fixture(scope="module")
def built_examples(kit_copy):
    """The copy's static libraries and examples, built with the C compiler alone (no C++, no Eigen)."""
    result = subprocess.run(["make", "-j2", "-C", str(kit_copy), "all", "examples", "CXX=/nonexistent/g++", "IWP_WERROR=-Werror",
                             "EIGEN_INCLUDE=/nonexistent"], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "warning" not in result.stderr
    return kit_copy / "build"


# --- The folder ------------------------------------------------------------------------------------

def test_every_manifest_path_is_relative_and_inside_the_kit(repo):
    root = repo / "generated"
    manifest = json.loads((root / "manifest.json").read_text())
    paths = [*manifest["hashed_sources"], manifest["config"]["file"], manifest["plant"]["header"],
             manifest["plant"]["source"]]
    for per_precision in manifest["controllers"].values():
        for entry in per_precision.values():
            paths += [entry["header"], entry["source"], entry["example"]]
    for path in paths:
        assert not path.startswith("/") and ".." not in path.split("/"), path
        assert (root / path).is_file(), path
    assert sorted(manifest["controllers"]) == sorted(experiment.CONTROLLERS)
    assert manifest["numerics_flags"] == [flag for flag, _ in kit.NUMERICS_FLAGS]


def test_no_file_of_the_kit_names_the_repository(repo):
    for path in (repo / "generated").rglob("*"):
        if path.is_file():
            assert str(repo) not in path.read_text(), path


def test_the_simulator_sources_are_copies_of_c_runtime(repo):
    for name in resources.C_RUNTIME_FILES:
        assert (repo / "generated/sim" / name).read_bytes() == (repo / "c_runtime" / name).read_bytes(), name


def test_the_config_is_copied_byte_for_byte(repo):
    assert (repo / "generated/config.toml").read_bytes() == (repo / "configs/paper.toml").read_bytes()


def test_make_builds_one_static_library_per_controller_and_precision_without_cxx(built_examples):
    for prefix in PREFIXES:
        assert (built_examples / f"lib{prefix}.a").is_file(), prefix
    assert not list(built_examples.glob("*.so"))


def test_the_numerics_flags_reach_every_compile(kit_copy, built_examples):
    commands = subprocess.run(["make", "-n", "-B", "-C", str(kit_copy), "all", "examples"], capture_output=True,
                              text=True, check=True).stdout
    compiles = [line for line in commands.splitlines() if " -c " in line]
    assert compiles and all(flag in line for line in compiles for flag, _ in kit.NUMERICS_FLAGS)
    mk = (kit_copy / "iwp_numerics.mk").read_text()
    assert re.search(r"^IWP_NUMERICS_CFLAGS := -ffp-contract=off", mk, re.M)


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="arm-none-eabi-gcc is not installed")
def test_make_cross_builds_the_static_libraries(kit_copy, tmp_path):
    """The kit README's cross build, for a Cortex-M4F."""
    result = subprocess.run(["make", "-j2", "-C", str(kit_copy), f"BUILD={tmp_path}", "IWP_WERROR=-Werror", "CC=arm-none-eabi-gcc",
                             "AR=arm-none-eabi-ar", "CFLAGS=-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    objdump = subprocess.run(["arm-none-eabi-objdump", "-f", str(tmp_path / "libiwp_rac_f32.a")], capture_output=True,
                             text=True, check=True).stdout
    assert "elf32-littlearm" in objdump


def test_experiment_on_a_kit_without_its_libraries_says_how_to_build_them(kit_copy, capsys, tmp_path):
    code = cli.main(["experiment", "--config", str(kit_copy / "config.toml"), "--kit", str(kit_copy / "manifest.json"),
                     "--runs", "1", "--out", str(tmp_path / "results")])
    assert code == cli.EXIT_NO_LIBRARY
    err = capsys.readouterr().err
    assert f"{kit_copy / 'build/libiwp_f64.so'} not found: run make -C {kit_copy} sim" in err


def test_experiment_needs_a_config_or_a_kit(capsys):
    assert cli.main(["experiment"]) == cli.EXIT_BAD_CONFIG
    assert "expected --config FILE or --kit DIR" in capsys.readouterr().err


def test_without_a_checkout_the_binding_asks_for_a_kit(monkeypatch, tmp_path):
    from simulation import binding, kit_files
    monkeypatch.setattr(kit_files, "REPO_KIT", tmp_path / "no-checkout" / "generated")
    with pytest.raises(binding.LibraryError, match=r"no kit given: pass --kit DIR on the command line"):
        binding.load("f64")


# --- The examples ------------------------------------------------------------------------------

def test_examples_compile_strictly_on_their_own(kit_copy, tmp_path):
    includes = [f"-I{kit_copy}/{d}" for d in (*experiment.CONTROLLERS, "plant")]
    for prefix in PREFIXES:
        source = kit_copy / examples.example_path(*prefix.split("_", 1)[1].rsplit("_", 1))
        subprocess.run(["gcc", *STRICT, *includes, "-c", str(source), "-o", str(tmp_path / "x.o")], check=True)


@pytest.fixture(scope="module")
def experiment_run_1(c_build, repo):
    """Run 1 of the experiment (the examples' matching run), per precision, on build/'s libraries."""
    return {p: experiment.run_experiment(repo / "configs/paper.toml", runs=1, precision=p) for p in PRECISIONS}


def test_each_example_prints_the_e1_rms_of_the_experiments_run_1(built_examples, experiment_run_1):
    """Matching run: the rig of run 1 of `iwp experiment` for the kit's config and precision (same
    plant, initial state, encoders with run 1's phase offsets, default parameters, so the generated
    V for the NNC, RK4 sub-steps and window), through _step_counts (the embed API) where the
    experiment steps the float _step: the same e1 RMS within 1 % (measured: within 0.4 %, the
    model-based controller in f32; the integer reference phase and the count differences round
    otherwise than the float time and angles), and no fault."""
    printed = run_examples(built_examples)
    for prefix, (e1, faults) in printed.items():
        name, precision = prefix[4:-4], prefix[-3:]
        (run,) = experiment_run_1[precision].results[name]
        assert e1 == pytest.approx(run.e1_rms, rel=1e-2), prefix
        assert faults == run.faults == 0, prefix


def test_each_example_runs_300_s_without_a_fault(built_examples):
    """Issue 19: the kit's loop used the float _step, whose portable sin faults every period from
    t = 160.7 s on (|omega t| > 1607 rad): 39 268 of the last 39 268 periods of a 200 s run. The
    examples embed through _step_counts now: 300 s (3e5 periods), no fault, still tracking."""
    for prefix in PREFIXES:
        result = subprocess.run([str(built_examples / "examples" / f"{prefix}_example"), "300000"],
                                capture_output=True, text=True, check=True)
        assert "300000 periods" in result.stdout, prefix
        e1, faults = parse_example_output(result.stdout)
        assert faults == 0, (prefix, result.stdout)
        assert e1 < 0.1, prefix


def test_an_example_reports_faults(kit_copy, tmp_path):
    """The fault path of the tick: an encoder that jumps every period (the wheel counter off by half a
    turn every other tick) gives faults, counted and printed."""
    source = (kit_copy / "examples/iwp_pid_f64_example.c").read_text()
    broken = source.replace("*wheel_count = encoder_counter(plant_x[1], encoder_counts[1], encoder_phase[1]);",
                            "*wheel_count = encoder_counter(plant_x[1], encoder_counts[1], encoder_phase[1])"
                            " + (int32_t)(tick_count % 2) * 1000;")
    assert broken != source
    (tmp_path / "broken.c").write_text(broken)
    exe = tmp_path / "broken"
    subprocess.run(["gcc", *STRICT, f"-I{kit_copy}/pid", f"-I{kit_copy}/plant", str(tmp_path / "broken.c"),
                    str(kit_copy / "pid/iwp_pid_f64.c"), str(kit_copy / "plant/iwp_plant_f64.c"), "-lm", "-o",
                    str(exe)], check=True)
    e1, faults = parse_example_output(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout)
    assert faults > 1000 and math.isfinite(e1)


# --- The README snippets ------------------------------------------------------------------------

def _c_blocks(markdown):
    return re.findall(r"^```c\n(.*?)^```$", markdown, re.M | re.S)


def _snippet(repo):
    name, precision = examples.README_EXAMPLE
    return examples.snippet((repo / "generated" / examples.example_path(name, precision)).read_text())


@pytest.mark.parametrize("readme", ["docs/c-api.md", "generated/README.md"])
def test_the_readme_snippet_is_the_examples_and_compiles_as_shown(repo, tmp_path, readme):
    snippet = _snippet(repo)
    assert snippet in _c_blocks((repo / readme).read_text()), f"{readme} does not show the example's snippet"
    (tmp_path / "snippet.c").write_text(snippet)
    flags = [flag for flag, _ in kit.NUMERICS_FLAGS]
    subprocess.run(["gcc", *STRICT, *flags, f"-I{repo}/generated/{examples.README_EXAMPLE[0]}", "-c",
                    str(tmp_path / "snippet.c"), "-o", str(tmp_path / "snippet.o")], check=True)


def test_every_function_of_the_kit_readme_is_declared(repo):
    """The C API table of the kit's README names only functions every header declares."""
    text = (repo / "generated/README.md").read_text()
    names = set(re.findall(r"<P>_([a-z_]+)\(", text))
    assert {"init", "step", "step_reference", "step_full", "set_params", "reset"} <= names
    for prefix in PREFIXES:
        header = (repo / "generated" / prefix[4:-4] / f"{prefix}.h").read_text()
        declared = set(re.findall(rf"\b{prefix}_([a-z_]+)\(", header))
        missing = names - declared - ({"adaptive", "set_adaptive"} if "model_based" in prefix else set())
        assert not missing, (prefix, missing)


# --- CMake -------------------------------------------------------------------------------------------

@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is required (make setup installs it)")
def test_cmake_builds_the_kit_and_its_examples(kit_copy, built_examples, tmp_path):
    build = tmp_path / "cmake-build"
    subprocess.run(["cmake", "-S", str(kit_copy), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release"],
                   capture_output=True, text=True, check=True)
    result = subprocess.run(["cmake", "--build", str(build), "-j2"], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    for prefix in PREFIXES:
        assert (build / f"lib{prefix}.a").is_file()
    by_cmake = {p: parse_example_output(subprocess.run([str(build / f"{p}_example")], capture_output=True,
                                                       text=True, check=True).stdout) for p in PREFIXES}
    assert by_cmake == run_examples(built_examples)


# --- Named configs, the CLI, make generate ------------------------------------------------------------

def test_named_configs(tmp_path, capsys):
    assert resources.resolve_config("paper") == resources.CONFIGS_DIR / "paper.toml"
    assert resources.resolve_config("heavy-wheel.toml") == resources.CONFIGS_DIR / "heavy-wheel.toml"
    assert cli.main(["configs"]) == 0
    out = capsys.readouterr().out
    assert all(re.search(rf"^{name} ", out, re.M) for name in ("paper", "heavy-wheel", "spong-2001", "fast-small", "furuta"))
    assert "plants" not in [line.split()[0] for line in out.splitlines() if line.strip()]
    assert "paper-fit" in out


@pytest.mark.parametrize("argument", ["nosuch", "nosuch.toml", "sub/paper.toml"])
def test_an_unknown_config_name_is_a_clear_error(argument, tmp_path, capsys):
    assert cli.main(["generate", "--config", argument, "--out", str(tmp_path / "out")]) == cli.EXIT_BAD_CONFIG
    err = capsys.readouterr().err
    assert f"{argument}: expected an existing config file or the name of a shipped config (" in err
    assert "paper" in err and not (tmp_path / "out").exists()


def test_a_shipped_config_records_the_same_path_from_anywhere(repo, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    assert resources.display_path(resources.resolve_config("paper")) == "configs/paper.toml"
    (tmp_path / "mine.toml").write_text("")
    assert resources.display_path(tmp_path / "mine.toml") == "mine.toml"


def test_make_generate_with_another_config_leaves_generated_untouched(repo):
    """make generate with another config (the Furuta pendulum's: another plant, the user's path for it,
    and a kit of five libraries to build where heavy-wheel's had eighteen) writes its own folder."""
    before = _tree_digest(repo / "generated")
    out = repo / "build/generated-furuta"
    result = subprocess.run(["make", "-s", "generate", "CONFIG=configs/furuta.toml"], cwd=repo,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert _tree_digest(repo / "generated") == before
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["path"] == "configs/furuta.toml"
    assert (out / "build/libfuruta_f64.so").is_file() and (out / "build/libfuruta_model_based_f32.a").is_file()


def test_make_generate_out_and_its_defaults(repo, tmp_path):
    def variables(*args):
        result = subprocess.run(["make", "-s", "--eval", "iwp-print: ; @echo $(OUT) $(RESULTS)", "iwp-print", *args],
                                cwd=repo, capture_output=True, text=True, check=True)
        return dict(zip(("OUT", "RESULTS"), result.stdout.split()))
    assert variables()["OUT"] == "generated" and variables()["RESULTS"] == "results"
    assert variables("CONFIG=configs/heavy-wheel.toml") == {"OUT": "build/generated-heavy-wheel",
                                                            "RESULTS": "build/results-heavy-wheel"}
    assert variables("CONFIG=configs/fast-small.toml", f"OUT={tmp_path}")["OUT"] == str(tmp_path)


CONSUMER_C = """#include <stdio.h>
#include <string.h>
#include "iwp_rac_f32.h"

int main(void)
{
  iwp_rac_f32_params params;
  static iwp_rac_f32_state state;
  iwp_rac_f32_output out;
  uint32_t tick, status = 0u;
  iwp_rac_f32_default_params(&params);
  params.counter_bits = 16u;
  if (iwp_rac_f32_init(&state, &params) != IWP_RAC_F32_STATUS_OK) {
    return 1;
  }
  for (tick = 1u; tick <= 100u; ++tick) {
    status |= iwp_rac_f32_step_counts(&state, -2000 + (int32_t)tick, 0, tick, &out);
  }
  printf("%s %s %u\\n", IWP_CODEGEN_VERSION, IWP_RAC_F32_CONFIG_SHA256, (unsigned)(status & IWP_RAC_F32_FAULT_MASK));
  return 0;
}
"""

CONSUMER_CMAKE = """cmake_minimum_required(VERSION 3.16)
project(consumer C)
find_package(iwp {version} EXACT CONFIG REQUIRED)
add_executable(consumer main.c)
target_link_libraries(consumer PRIVATE iwp::rac_f32)
"""


def test_cmake_install_then_find_package_in_a_consumer_project(kit_copy, tmp_path):
    """The kit as a CMake package: `cmake --install` to a prefix, then a project elsewhere with
    find_package(iwp CONFIG) links iwp::rac_f32 (include dir, flags and libm come along) and sees
    the version and config hash macros that manifest.json records."""
    build, prefix, consumer = tmp_path / "build", tmp_path / "prefix", tmp_path / "consumer"
    for command in (["cmake", "-S", kit_copy, "-B", build, "-DIWP_BUILD_EXAMPLES=OFF"],
                    ["cmake", "--build", build, "-j2"], ["cmake", "--install", build, "--prefix", prefix]):
        subprocess.run([str(c) for c in command], capture_output=True, text=True, check=True)
    manifest = json.loads((kit_copy / "manifest.json").read_text())
    assert (prefix / "lib" / "cmake" / "iwp" / "iwpConfig.cmake").is_file()
    assert (prefix / "include" / "iwp" / "iwp_rac_f32.h").is_file()
    assert json.loads((prefix / "share" / "iwp" / "manifest.json").read_text()) == manifest
    consumer.mkdir()
    (consumer / "main.c").write_text(CONSUMER_C)
    (consumer / "CMakeLists.txt").write_text(CONSUMER_CMAKE.format(version=manifest["generator"]["version"]))
    for command in (["cmake", "-S", consumer, "-B", consumer / "build", f"-DCMAKE_PREFIX_PATH={prefix}",
                     "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"], ["cmake", "--build", consumer / "build"]):
        result = subprocess.run([str(c) for c in command], capture_output=True, text=True)
        assert result.returncode == 0, f"{result.stdout}\n{result.stderr}"
    compile_command = json.loads((consumer / "build" / "compile_commands.json").read_text())[0]["command"]
    assert all(flag in compile_command for flag, _ in kit.NUMERICS_FLAGS) and "-Werror" not in compile_command
    version, config_hash, faults = subprocess.run([str(consumer / "build" / "consumer")], capture_output=True,
                                                  text=True, check=True).stdout.split()
    assert version == manifest["generator"]["version"] and config_hash == manifest["config"]["sha256"]
    assert faults == "0"


def test_werror_only_in_the_kits_own_tests(kit_copy):
    """A consumer's `make` keeps the kit's warnings warnings; IWP_WERROR=-Werror (the tests, the
    repository's make generate) makes them errors."""
    def compiles(*extra):
        out = subprocess.run(["make", "-n", "-B", "-C", str(kit_copy), "all", *extra], capture_output=True, text=True,
                             check=True).stdout
        return [line for line in out.splitlines() if " -c " in line]
    assert compiles() and not any("-Werror" in line for line in compiles())
    assert all("-Werror" in line for line in compiles("IWP_WERROR=-Werror"))


@pytest.mark.parametrize("tool", ["sha256sum", "shasum -a 256", "openssl dgst -sha256 -r",
                                  "python3 -c 'import hashlib,sys; print(hashlib.sha256(sys.stdin.buffer.read()).hexdigest())'"])
def test_the_sources_hash_needs_no_sha256sum(kit_copy, tool):
    """make sim hashes the sources with whichever SHA-256 tool there is: each gives the binding's hash."""
    if shutil.which(tool.split()[0]) is None:
        pytest.skip(f"{tool.split()[0]} is not installed")
    out = subprocess.run(["make", "-s", "-C", str(kit_copy), f"IWP_SHA256={tool}", "--eval",
                          "iwp-hash: ; @echo $(SOURCES_HASH)", "iwp-hash"], capture_output=True, text=True, check=True)
    manifest = json.loads((kit_copy / "manifest.json").read_text())
    from simulation import binding
    assert out.stdout.strip() == binding.sources_hash(kit_copy, manifest["hashed_sources"])


def test_docs_kit_md_table_is_what_the_examples_print(repo, kit_copy, built_examples):
    """Issue 22: the table was made with 10 RK4 sub-steps after the examples moved to 1; `make
    docs` (tests/kit_table.py) rewrites it from the examples' output, checked here."""
    import kit_table
    out = subprocess.run(["make", "-s", "-C", str(kit_copy), "run-examples"], capture_output=True, text=True,
                         check=True).stdout
    text, start, end = kit_table.current(repo / "docs" / "kit.md")
    assert text[start:end] == kit_table.block(kit_table.parse(out)), "run make docs"


def test_every_header_and_the_manifest_carry_the_generator_version_and_config_hash(repo):
    """IWP_CODEGEN_VERSION and a <PREFIX>_CONFIG_SHA256 in every generated header; the manifest
    names the generator, its version and the command that regenerates the kit from anywhere."""
    manifest = json.loads((repo / "generated" / "manifest.json").read_text())
    version, config_hash = manifest["generator"]["version"], manifest["config"]["sha256"]
    assert version == resources.generator_version()
    assert manifest["generator"]["regenerate"] == "iwp generate --config paper --out <this folder>"
    sim_copies = set(resources.C_RUNTIME_FILES)  # c_runtime's hand-written half, copied as is
    headers = [h for h in (repo / "generated").rglob("*.h") if not (h.parent.name == "sim" and h.name in sim_copies)]
    assert len(headers) >= 10
    for header in headers:
        text = header.read_text()
        assert f'#define IWP_CODEGEN_VERSION "{version}"' in text, header
        assert re.search(rf'#define IWP_\w+_CONFIG_SHA256 (\\\n  )?"{config_hash}"', text), header
        assert "regenerate" in text.split("*/", 1)[0] and "iwp generate --config paper" in text.split("*/", 1)[0]
