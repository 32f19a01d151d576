"""The Furuta pendulum's kit (generated-furuta/, from configs/furuta.toml) on the controller side: its
config is checked against the plant's declaration, its stability gate is the plant package's, and its
examples build strictly and close the loop on the generated plant through _step_counts with no fault.
The plant side (the simulator, the cross-check against tests/reference/furuta.py) is tests/test_plant_*."""
import json
import shutil
import subprocess

import pytest

from app import cli
from codegen import config

from test_kit import parse_example_output

KIT = "generated-furuta"
PREFIXES = [f"furuta_{c}_{p}" for c in ("pid", "model_based") for p in ("f32", "f64")]
ENCODER_COUNT = 2 * 3.141592653589793 / 2048  # one QUBE-Servo 2 encoder count (rad)


@pytest.fixture(scope="module")
def examples_output(repo):
    """generated-furuta/'s examples built with the C compiler only, -Werror, into build/golden/generated-furuta
    (the folder make golden and the plant side's furuta_build build it in: up to date, nothing is
    recompiled), and run; each one's (e1 RMS, faults)."""
    if shutil.which("gcc") is None or shutil.which("make") is None:
        pytest.skip("gcc and make are required (make setup installs them)")
    build = repo / "build" / "golden" / KIT
    result = subprocess.run(["make", "-j2", "-C", str(repo / KIT), f"BUILD={build}", "run-examples",
                             "IWP_WERROR=-Werror", "CXX=/nonexistent/g++"], capture_output=True, text=True)
    assert result.returncode == 0 and "warning" not in result.stderr, result.stdout + result.stderr
    blocks = result.stdout.split("_example: ")[1:]
    printed = {}
    for prefix in PREFIXES:
        exe = build / "examples" / f"{prefix}_example"
        assert exe.is_file(), prefix
    for block, prefix in zip(blocks, PREFIXES):
        printed[prefix] = parse_example_output(block)
    return printed


def test_the_examples_close_the_loop_without_a_fault(examples_output):
    """10 s of qd = 0.25 sin(5 t) about hanging through the encoders: no fault; (22) tracks within two
    encoder counts (the PD part alone is ~0.07 rad, docs/furuta.md), its f32 and f64 within 1 %."""
    assert sorted(examples_output) == sorted(PREFIXES)
    assert all(faults == 0 for _, faults in examples_output.values()), examples_output
    model_based = [examples_output[f"furuta_model_based_{p}"][0] for p in ("f32", "f64")]
    assert max(model_based) < 2 * ENCODER_COUNT
    assert abs(model_based[0] - model_based[1]) < 0.01 * model_based[1]
    pid = examples_output["furuta_pid_f64"][0]
    assert 5 * max(model_based) < pid < 0.25


def test_the_manifest_and_stability_md_state_the_gate_per_controller(repo):
    manifest = json.loads((repo / KIT / "manifest.json").read_text())
    gate = {name: (entry["gate"], entry["generated"]) for name, entry in manifest["stability"].items()}
    assert gate == {"pid": ("none derived", True), "model_based": ("partly derived", True),
                    "rac": ("none derived", False), "nnc": ("none derived", False)}
    assert sorted(manifest["controllers"]) == ["model_based", "pid"] and manifest["plant"]["model"] == "furuta"
    table = (repo / KIT / "stability.md").read_text()
    assert "| (46) | model_based |" in table and "| (50) | model_based |" in table
    assert "| rac | none derived |" in table and "| nnc | none derived |" in table


def test_no_file_of_the_kit_names_the_checkout(repo):
    for path in (repo / KIT).rglob("*"):
        if path.is_file():
            assert str(repo) not in path.read_text(), path


def test_the_furuta_config_is_checked_against_the_plant_declaration(repo, tmp_path):
    text = (repo / "configs" / "furuta.toml").read_text()
    cfg = config.load_config_text(text, "furuta.toml")
    assert cfg.channels == ("pendulum", "arm") and cfg.c_prefix == "furuta_" and len(cfg.plant.theta) == 6
    bad = (text.replace("theta = [0.026625599999999996,", "theta = [-1.0,")
           .replace("arm_counts_per_rev = 2048", "wheel_counts_per_rev = 2048")
           .replace('model = "furuta"', 'model = "furuta"\nphi = [1, 2]'))
    with pytest.raises(config.ConfigError) as error:
        config.load_config_text(bad, "bad.toml")
    message = str(error.value)
    assert "bad.toml: plant.theta: expected theta1 a positive number in [0, 1000]" in message
    assert "plant.phi: expected one of plant.model, plant.theta, plant.gravity, plant.coulomb" in message
    assert "measurement.wheel_counts_per_rev" in message and "arm_counts_per_rev" in message
    with pytest.raises(config.ConfigError, match=r"plant.model: expected one of the plant models iwp, furuta"):
        config.load_config_text(text.replace('model = "furuta"', 'model = "furuta2"'), "bad.toml")


def test_a_controller_not_derived_for_the_plant_is_refused_by_name(tmp_path, capsys):
    code = cli.main(["generate", "--config", "furuta", "--out", str(tmp_path / "out"), "--controllers", "pid,rac"])
    assert code == cli.EXIT_BAD_CONFIG and not (tmp_path / "out").exists()
    err = capsys.readouterr().err
    assert "--controllers: expected some of pid, model_based for the Furuta pendulum" in err
    assert "got rac, not derived for it (rac: U' of (61)" in err


def test_the_committed_plant_declaration_is_the_derivation(repo):
    """derive/plants/furuta/plant.spec.json (what config loading and the kit read, no SymPy) is the
    PlantModel's JSON: regenerate it with `python -m derive.plants furuta > derive/plants/furuta/plant.spec.json`."""
    from derive import plants
    assert plants.DECLARATIONS["furuta"].read_text() == plants.load("furuta").to_json()
    assert (repo / KIT / "plant.spec.json").read_text() == plants.DECLARATIONS["furuta"].read_text()


def test_the_derived_conditions_gate_the_model_based_law_only(repo, tmp_path, capsys):
    bad = tmp_path / "fast.toml"
    bad.write_text((repo / "configs" / "furuta.toml").read_text().replace("alpha = 2.0", "alpha = 20.0"))
    assert cli.main(["generate", "--config", str(bad), "--out", str(tmp_path / "out")]) == cli.EXIT_UNSTABLE
    err = capsys.readouterr().err
    assert "(46) (model_based): alpha < sqrt(k_p)/sqrt(theta_y)" in err and "alpha = 20 must be < 13.3631" in err
    assert "these conditions do not concern pid" in err and not (tmp_path / "out").exists()
