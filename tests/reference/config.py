"""Read configs/*.toml (and configs/plants.toml) with tomllib into a flat dict of numbers.

Independent of derive/ and codegen/: only the TOML data files are shared. The dict keys:

    name, plant_set, theta (5-tuple), phi (5-tuple, NOTES' inverse map), g,
    a, w, b                     trajectory (69): qd = a sin(w t) + b
    x0                          (q1, q2, dq1, dq2) at t = 0
    T, duration, n_steps        sampling period (ZOH), run length, round(duration / T)
    kp, kd, ki, alpha, delta    gains
    conditional_integration     PID anti-windup (beyond the paper), pid.conditional_integration, off
    sign_argument               "s" or "y": the argument of sgn() in the model-based law (22)
    gamma, theta_hat0           RAC: diag(Gamma), theta_hat(0) (4-tuples)
    neurons, seed, v_bound      NNC: L, the seed and the bound of V ~ U(-v_bound, v_bound)
    n_gain (L-tuple), kappa     NNC: diag(N), kappa
    theta_hat_box, w_hat_bound  the projection boxes (beyond the paper), None unless
                                rac.projection / nnc.projection
    saturation                  |tau| limit (V)
    ideal                       the config's measurement.ideal
    pendulum_counts, wheel_counts, velocity_cutoff_hz
"""
from __future__ import annotations

import tomllib
from pathlib import Path

from .plant import phi_from_theta

CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs"


def _read(path: Path) -> dict:
    with open(path, "rb") as f:
        return tomllib.load(f)


def load_plants(path: str | Path | None = None) -> dict[str, tuple[float, ...]]:
    """Named plant set -> theta = (theta1..theta5), from configs/plants.toml."""
    path = Path(path) if path is not None else CONFIG_DIR / "plants.toml"
    data = _read(path)
    out = {}
    for name, entry in data.items():
        theta = tuple(float(v) for v in entry["theta"])
        if len(theta) != 5:
            raise ValueError(f"{path}: plant {name!r} needs 5 thetas, got {len(theta)}")
        out[name] = theta
    return out


def _resolve(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.exists():
        return p
    cand = CONFIG_DIR / f"{name_or_path}.toml"
    if cand.exists():
        return cand
    raise FileNotFoundError(f"no config {name_or_path!r} (looked for {p} and {cand})")


def load(name_or_path: str | Path = "paper", plants: str | Path | None = None) -> dict:
    """Config name ("paper", "heavy-wheel", "spong-2001") or path -> flat dict of numbers."""
    path = _resolve(name_or_path)
    c = _read(path)
    if plants is None:
        plants = path.parent / "plants.toml"
    plant_sets = load_plants(plants)
    plant_set = c["plant"]["set"]
    theta = plant_sets[plant_set]
    T = float(c["timing"]["period"])
    duration = float(c["timing"]["duration"])
    nnc = c["nnc"]
    L = int(nnc["neurons"])
    n_gain = nnc["n_gain"]
    n_gain = tuple(float(v) for v in n_gain) if isinstance(n_gain, list) else (float(n_gain),) * L
    if len(n_gain) != L:
        raise ValueError(f"{path}: nnc.n_gain has {len(n_gain)} entries for {L} neurons")
    meas = c["measurement"]
    ini = c["initial"]
    g = c["gains"]
    return {
        "name": c.get("meta", {}).get("name", path.stem),
        "plant_set": plant_set,
        "theta": theta,
        "phi": phi_from_theta(theta),
        "g": float(c["plant"]["gravity"]),
        "a": float(c["trajectory"]["amplitude"]),
        "w": float(c["trajectory"]["frequency"]),
        "b": float(c["trajectory"]["offset"]),
        "x0": (float(ini["q1"]), float(ini["q2"]), float(ini["dq1"]), float(ini["dq2"])),
        "T": T,
        "duration": duration,
        "n_steps": int(round(duration / T)),
        "kp": float(g["kp"]), "kd": float(g["kd"]), "ki": float(g["ki"]),
        "alpha": float(g["alpha"]), "delta": float(g["delta"]),
        "conditional_integration": bool(c.get("pid", {}).get("conditional_integration", False)),
        "sign_argument": str(c.get("model_based", {}).get("sign_argument", "s")),
        "gamma": tuple(float(v) for v in c["rac"]["gamma"]),
        "theta_hat0": tuple(float(v) for v in c["rac"]["theta_hat0"]),
        "neurons": L,
        "seed": int(nnc["seed"]),
        "v_bound": float(nnc["v_bound"]),
        "n_gain": n_gain,
        "kappa": float(nnc["kappa"]),
        "theta_hat_box": (tuple((float(lo), float(hi)) for lo, hi in c["rac"]["theta_hat_box"])
                          if c["rac"].get("projection", False) else None),
        "w_hat_bound": float(nnc["w_hat_bound"]) if nnc.get("projection", False) else None,
        "saturation": float(c["actuator"]["saturation"]),
        "ideal": bool(meas.get("ideal", False)),
        "pendulum_counts": int(meas["pendulum_counts_per_rev"]),
        "wheel_counts": int(meas["wheel_counts_per_rev"]),
        "velocity_cutoff_hz": float(meas["velocity_cutoff_hz"]),
    }
