"""`iwp sweep` end to end: the runs (simulation.sweep), the failure boundaries
(simulation.sweep_boundary) and the report (simulation.sweep_report) into one folder.

    from simulation import sweep_spec, sweep_study
    study = sweep_spec.load_sweep("configs/sweeps/robustness.toml", runs=1000)
    dataset = sweep_study.run(study, "results/sweep")    # runs/, sweep.json, boundaries.json, sweep.md, PNGs

The boundaries run locally (a few hundred runs, whatever the sweep's size) and are written to
boundaries.json; the report streams the dataset. Run again on a finished sweep, it runs no chunk
and writes the boundaries and the report again.
"""
from __future__ import annotations

from pathlib import Path

from . import binding, sweep, sweep_boundary, sweep_report


def run(study, out_dir, *, scheduler=None, workers=None, progress=True, fmt=None, lib=None, command=None):
    """sweep.run_sweep, then the boundaries and the report; the dataset folder."""
    lib = lib if lib is not None else binding.load(study.settings.precision)
    if lib.precision == study.settings.precision:  # else run_sweep refuses it
        study = study.for_library(lib)
    dataset = sweep.run_sweep(study, out_dir, scheduler=scheduler, workers=workers, progress=progress, fmt=fmt, lib=lib)
    boundaries = sweep_boundary.search(study, lib, workers)
    sweep.write_json(Path(out_dir) / "boundaries.json", boundaries)
    sweep_report.write_report(study, dataset, out_dir, command=command, sources_hash=lib.sources_hash,
                              boundaries=boundaries)
    return dataset
