"""A model plant's simulator (simulation/plant_sim.py) as the library `iwp sweep` runs on
(simulation/sweep.py): the base options and params fields of a config, params from fields, and the
outcomes of a batch of closed loops in one C call per controller, under the names sweep.OUTCOMES
uses (wheel_speed_peak is the actuated joint's peak speed: the Furuta's arm).

    lib = plant_sweep.SweepLibrary(kit)            # a kit of the sweep's base config, built here
    sweep.run_sweep(study, out_dir, lib=lib)
"""
import hashlib
import json
from pathlib import Path

import numpy as np

from codegen import run_protocol

from . import plant_build


class SweepLibrary:
    """The PlantSimulator of a kit, with what simulation.sweep asks of a library."""

    def __init__(self, kit, precision="f64", build_dir=None, sim=None):
        """sim: the kit's PlantSimulator if already built (else built into build_dir here)."""
        self.kit = Path(kit)
        self.precision = precision
        self.sim = sim if sim is not None else plant_build.load_kit(self.kit, build_dir)
        manifest = json.loads((self.kit / "manifest.json").read_text())
        digest = hashlib.sha256()
        for name in sorted(manifest.get("hashed_sources", [])) or sorted(p.name for p in self.kit.glob("*/*.[ch]")):
            path = self.kit / name
            if path.is_file():
                digest.update(name.encode() + b"\0" + path.read_bytes())
        self.sources_hash = digest.hexdigest()
        self.shape = self.sim.shape
        # the kit's controllers at this precision, in its spec files' order (Sweep.for_library reads them)
        self.controllers = tuple(c for c, p in self.sim.controllers if p == precision)

    # --- what sweep.jobs_from_values reads ------------------------------------------------------
    def base_options(self, cfg):
        """The options of a run of cfg, as a dict the sweep's inputs edit (theta, encoder_phase, counts)."""
        options = {"theta": tuple(cfg.plant.theta), "x0": (cfg.initial.q1, cfg.initial.q2, cfg.initial.dq1,
                                                           cfg.initial.dq2),
                   "period": cfg.timing.period, "encoder_phase": (0.0,) * len(self.shape.channels),
                   "coulomb": tuple(getattr(cfg.plant, "coulomb", (0.0, 0.0))), "gravity": cfg.plant.gravity,
                   "ideal": bool(cfg.measurement.ideal)}
        for c in self.shape.channels:
            options[f"{c}_counts"] = float(getattr(cfg.measurement, f"{c}_counts_per_rev"))
        return options

    def config_fields(self, cfg, controller):
        """Every params field of controller from cfg: the kit's defaults (the kit is cfg's)."""
        params = self.sim.default_params(controller, self.precision)
        out = {}
        for name, _ctype in params._fields_:
            value = getattr(params, name)
            out[name] = np.array(value[:]) if hasattr(value, "__len__") else value
        return out

    def params(self, controller, **fields):
        params = self.sim.default_params(controller, self.precision)
        for name, value in fields.items():
            if hasattr(getattr(params, name), "__len__"):
                getattr(params, name)[:] = [float(v) for v in value]
            else:
                setattr(params, name, type(getattr(params, name))(value))
        return params

    # --- what sweep.run_chunk calls -------------------------------------------------------------
    def _options(self, o):
        counts = None if o["ideal"] else {c: o[f"{c}_counts"] for c in self.shape.channels}
        return self.sim.options(theta=o["theta"], x0=o["x0"], period=o["period"], counts=counts,
                                phase=o["encoder_phase"], coulomb=o["coulomb"], gravity=o["gravity"])

    def check_options(self, options):
        """ValueError if a run of these options would be refused (sweep_boundary's domain test)."""
        self._options(options)

    def run_outcomes(self, controller, params, options, n_steps):
        """sweep.OUTCOMES of each run (options[i], params[i] or one params for all): one C call."""
        opts = [self._options(o) for o in options]
        params = params if isinstance(params, list) else [params] * len(opts)
        out = self.sim.run_many(controller, opts, n_steps, params, self.precision, logs=False,
                                window=run_protocol.WINDOW)
        return {"e1_rms": out["e1_rms"], "e1_max": out["e1_max"], "tau_rms": out["tau_rms"],
                "saturated_fraction": out["saturated"] / max(int(n_steps), 1),
                "wheel_speed_peak": out["actuated_speed_peak"], "faults": out["faults"], "finite": out["finite"]}




def library_for(study, kit=None):
    """The SweepLibrary of a sweep on a model plant: the kit `kit` (one generated from the sweep's
    base config), else that kit generated now (plant_build.kit_simulator)."""
    sim = plant_build.kit_simulator(study.base.source, kit, study.settings.controllers)
    return SweepLibrary(sim.path.parent.parent if kit is None else kit, study.settings.precision, sim=sim)
