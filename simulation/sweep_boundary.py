"""Where each controller fails: the adaptive stage of a sweep's report.

    from simulation import sweep_boundary
    found = sweep_boundary.search(study, lib)      # {"margins": ..., "widening": ...}

Two searches, both on the inputs the sweep draws relative to a nominal value (the model errors:
plant theta, ...), whose failure is a distance from the nominal plant:

- margins: one input at a time, every other input at its nominal value (phases 0, the base
  config's NNC seed), the relative deviation is widened from the sweep's own range edge (doubling)
  until the controller's run is lost or the input's domain (or MAX_DEVIATION) is reached, then
  bisected to RESOLUTION: the margin per input and direction, "the plant may be this far off in
  this quantity alone".
- widening: every relative range scaled together by WIDEN factors (x1.5, x2, ...: uniform
  [-0.2, 0.2] becomes [-0.3, 0.3], ...; kept inside the domain) on the first PROBE samples of the
  sweep's own design, until at least one of them is lost: the factor at which the controller first
  fails when all model errors act at once.

Every probe of a round runs in one batch (simulation.sweep.run_chunk). A run is lost by the
sweep's verdict (its thresholds and its wheel-speed limit).
"""
from __future__ import annotations

import numpy as np

from . import binding, experiment, sweep, sweep_design

RESOLUTION = 0.01       # relative deviation the margins are bisected to
MAX_DEVIATION = 4.0     # +400 %: beyond it a margin is reported as "> +400 %"
DOMAIN_GUARD = 0.99     # a relative deviation below -99 % would take a positive quantity to 0
WIDEN = (1.5, 2.0, 3.0, 4.0)
PROBE = 64


def _relative_inputs(study):
    return [(item, dist) for item, dist in study.inputs if dist.relative and item.ordered]


def _nominal_values(study, count):
    """{column: (count,) array} of every input at its nominal value."""
    out = {}
    for item, dist in study.inputs:
        nominal = study.nominal(item)
        if nominal is None:
            nominal = float(study.base.nnc.seed) if item.key == "nnc.v_seed" else 0.0
        out[item.column] = np.full(count, nominal, dtype=np.int64 if item.integer else float)
    return out


def _lost(study, lib, values, controllers, workers):
    """Per run (values[column][k] on controllers[k]): True if lost, False if not, None when the
    run is outside the inputs' domain (a plant or params lib.run refuses: theta1 <= theta5, ...)."""
    n = len(controllers)
    all_jobs = sweep.jobs_from_values(study, lib, range(n), values)
    per = len(study.settings.controllers)
    chosen = [all_jobs[k * per + study.settings.controllers.index(c)] for k, c in enumerate(controllers)]
    valid = []
    for job in chosen:
        try:
            (lib.check_options if hasattr(lib, "check_options") else binding.make_sim_options)(job["options"])
            lib.params(job["controller"], **job["fields"])
            valid.append(True)
        except ValueError:
            valid.append(False)
    runnable = [job for job, ok in zip(chosen, valid) if ok]
    rows = iter(sweep.run_chunk(study.settings.precision, runnable, study.base.timing.steps, workers=workers,
                                lib=lib)[0] if runnable else [])
    return [sweep.verdict(next(rows), study.verdict) == "lost" if ok else None for ok in valid]


def _lower_limit(item):
    """The most negative relative deviation the input's domain allows."""
    return -DOMAIN_GUARD if item.low == 0.0 else -MAX_DEVIATION


def margins(study, lib, workers=None):
    """{controller: {column: (down, up)}}, each {"deviation", "kind"}: kind "lost": the smallest
    relative deviation (negative for down) at which the run is lost; "domain": not lost up to
    `deviation`, beyond which the input leaves its domain (a plant lib.run refuses); "limit": not
    lost up to MAX_DEVIATION (or DOMAIN_GUARD down)."""
    study = study.for_library(lib)
    searches = []
    for c in study.settings.controllers:
        for item, dist in _relative_inputs(study):
            edge = max(abs(x) for x in dist.draw_range()) or 0.1
            for sign in (-1, 1):
                limit = -_lower_limit(item) if sign < 0 else MAX_DEVIATION
                searches.append({"controller": c, "column": item.column, "sign": sign, "ok": 0.0, "lost": None,
                                 "next": min(edge, limit), "limit": limit, "done": False, "kind": "limit"})
    while True:
        active = [s for s in searches if not s["done"]]
        if not active:
            break
        values = _nominal_values(study, len(active))
        for k, s in enumerate(active):
            item = next(i for i, _ in study.inputs if i.column == s["column"])
            values[s["column"]][k] = study.nominal(item) * (1.0 + s["sign"] * s["next"])
        lost = _lost(study, lib, values, [s["controller"] for s in active], workers)
        for s, is_lost in zip(active, lost):
            if is_lost is None:        # outside the domain: it bounds the search like a loss, kind "domain"
                s["lost"], s["kind"] = s["next"], "domain"
            elif is_lost:
                s["lost"], s["kind"] = s["next"], "lost"
            else:
                s["ok"] = s["next"]
            if s["lost"] is None:
                if s["ok"] >= s["limit"]:
                    s["done"] = True
                else:
                    s["next"] = min(2 * s["ok"], s["limit"])
            elif s["lost"] - s["ok"] <= RESOLUTION:
                s["done"] = True
            else:
                s["next"] = 0.5 * (s["ok"] + s["lost"])
    out = {c: {} for c in study.settings.controllers}
    for s in searches:
        pair = out[s["controller"]].setdefault(s["column"], [None, None])
        edge = s["ok"] if s["kind"] != "lost" else s["lost"]
        pair[0 if s["sign"] < 0 else 1] = {"deviation": s["sign"] * edge, "kind": s["kind"]}
    return {c: {col: tuple(p) for col, p in d.items()} for c, d in out.items()}


def widening(study, lib, workers=None):
    """{controller: {"factor", "lost", "probes"} or None}: the first WIDEN factor at which at
    least one of the first PROBE samples (every relative range scaled by it) is lost; None if none
    is lost up to the last factor."""
    study = study.for_library(lib)
    relative = {item.column for item, _ in _relative_inputs(study)}
    n = min(PROBE, max(1, study.settings.runs))
    out, pending = {}, list(study.settings.controllers)
    u = sweep_design.unit_draws(study.settings, len(study.inputs), 0, n)
    for factor in WIDEN:
        if not pending:
            break
        values = {}
        for d, (item, dist) in enumerate(study.inputs):
            x = sweep_design.transform(dist, u[:, d])
            if item.column in relative:
                x = np.clip(x * factor, _lower_limit(item), MAX_DEVIATION)
                x = study.nominal(item) * (1.0 + x)
            elif dist.relative:
                x = study.nominal(item) * (1.0 + x)
            values[item.column] = np.rint(x).astype(np.int64) if item.integer else x.astype(float)
        tiled = {k: np.tile(v, len(pending)) for k, v in values.items()}
        found = _lost(study, lib, tiled, [c for c in pending for _ in range(n)], workers)
        lost = np.array([x is True for x in found]).reshape(len(pending), n)
        valid = np.array([x is not None for x in found]).reshape(len(pending), n)
        for c, row, ok in zip(list(pending), lost, valid):
            if row.any():
                out[c] = {"factor": factor, "lost": int(row.sum()), "probes": int(ok.sum())}
                pending.remove(c)
    for c in pending:
        out[c] = None
    return out


def search(study, lib, workers=None):
    """{"margins": margins(), "widening": widening()}; empty when no input is drawn relative."""
    study = study.for_library(lib)
    if not _relative_inputs(study):
        return {"margins": {}, "widening": {}}
    return {"margins": margins(study, lib, workers), "widening": widening(study, lib, workers)}


def _dev(edge):
    x = 100 * edge["deviation"]
    if edge["kind"] == "lost":
        return f"{x:+.0f} %"
    return f"none to {x:+.0f} %" + (" (domain)" if edge["kind"] == "domain" else "")


def markdown(study, found):
    """The report's section on the failure boundaries (lines)."""
    relative = _relative_inputs(study)
    if not relative:
        return ["## Failure boundaries", "", "No input is drawn relative to a nominal value: nothing to widen."]
    widest = max(max(abs(x) for x in dist.draw_range()) for _, dist in relative)
    lines = ["## Failure boundaries", "",
             "Margin per input: the relative deviation of that input alone (every other input nominal: encoder "
             "phases 0, the base config's NNC seed) at which the controller's run is first lost, down / up, "
             f"bisected to {100 * RESOLUTION:.0f} %; `none to x`: not lost up to x, the end of the search "
             f"(-{100 * DOMAIN_GUARD:.0f} % or +{100 * MAX_DEVIATION:.0f} %) or, marked (domain), of the plants the "
             "simulator accepts (theta1 > theta5, ...). Widening: every relative range scaled together until at least "
             "one of "
             f"the first {PROBE} samples of the design is lost (the sweep itself spans +-{100 * widest:.0f} %).", "",
             "| controller | " + " | ".join(f"`{item.column}`" for item, _ in relative) + " | widening |",
             "|---|" + "---|" * (len(relative) + 1)]
    for c in study.settings.controllers:
        cells = []
        for item, _ in relative:
            down, up = found["margins"][c][item.column]
            cells.append(f"{_dev(down)} / {_dev(up)}")
        w = found["widening"].get(c)
        cells.append(f"x{w['factor']:g} (+-{100 * widest * w['factor']:.0f} %): {w['lost']} of {w['probes']} lost"
                     if w else f"none lost up to x{WIDEN[-1]:g} (+-{100 * widest * WIDEN[-1]:.0f} %)")
        lines.append(f"| {experiment.title(c)} | " + " | ".join(cells) + " |")
    return lines


def write_figure(study, found, path):
    """Bars of each controller's margins (down and up) per input."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    relative = _relative_inputs(study)
    controllers = study.settings.controllers
    with matplotlib.rc_context({"font.size": 8}):
        fig = Figure(figsize=(7.5, 1.2 + 0.5 * max(1, len(relative))))
        ax = fig.subplots()
        height = 0.8 / max(1, len(controllers))
        for j, c in enumerate(controllers):
            for i, (item, _) in enumerate(relative):
                down, up = found["margins"][c][item.column]
                y = i + (j - (len(controllers) - 1) / 2) * height
                lo, hi = 100 * down["deviation"], 100 * up["deviation"]
                ax.barh(y, hi - lo, left=lo, height=height * 0.9, color=f"C{j}",
                        label=experiment.title(c) if i == 0 else None, alpha=0.8,
                        hatch=None if down["kind"] == up["kind"] == "lost" else "//")
        ax.set_yticks(range(len(relative)), [item.column for item, _ in relative])
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("relative deviation of the input alone that the controller survives (%); hatched: an end "
                      "not reached")
        ax.set_xscale("symlog", linthresh=100)
        ax.legend(fontsize=7, loc="lower right")
        ax.grid(True, axis="x", lw=0.4, alpha=0.6)
        fig.tight_layout()
        fig.savefig(path, dpi=100, format="png", metadata={"Software": None, "Title": "margins per input"})
    return path
