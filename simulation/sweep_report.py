"""The report of a sweep: DIR/sweep.md and its figures, streamed from the dataset of runs.

What is exact over every row (read part by part, a few columns at a time, so the memory does not
grow with the runs): per controller the share of runs per verdict, of runs over the wheel-speed
limit, with a fault, non-finite, each with its Wilson 95 % interval (simulation.sweep_stats).

What comes from the first PREFIX samples (every sample of a smaller sweep): the outcome quantiles,
the paired comparisons between controllers (win rate with its Wilson interval, the median
log-ratio of e1 RMS with a bootstrap interval), the Spearman rank correlation of every sampled
input (and, for one drawn relative to a nominal value, of its distance from it) with e1 RMS and
with being lost, the first-order Sobol index of each input (SALib's RBD-FAST on the samples) and
the figures (a sample of at most PREFIX points per controller, never every row). With the
"sobol" design the prefix of 2^k samples is itself a balanced design.

The failure boundaries (simulation.sweep_boundary: each controller's margin per input and the
widening of the sweep's ranges until it fails) are run by the caller and shown when given.
Figures (FIGURES): e1 RMS per controller (box plot, log scale, the verdict thresholds drawn), e1
RMS against each controller's most influential input, the runs over the two different inputs that
explain the losses best, the paired comparisons, and the margins.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from codegen import run_protocol as runs

from . import experiment, sweep_table
from .sweep_spec import OUTCOMES, VERDICTS
from .sweep_stats import INDEX_RESAMPLES, INDEX_SAMPLES, first_order, paired, ranks, spearman, wilson  # noqa: F401

FIGURES = ("sweep_e1_rms.png", "sweep_e1_vs_input.png", "sweep_lost_map.png", "sweep_paired.png")
BOUNDARY_FIGURE = "sweep_margins.png"
PREFIX = 8192  # samples behind the quantiles, correlations, indices, pairs and figures
QUANTILES = (0.05, 0.5, 0.95)
SIDE_OUTCOMES = ("tau_rms", "saturated_fraction", "wheel_speed_peak")  # their top input is reported too
_VERDICT_COLOURS = {"tracked": "tab:green", "degraded": "tab:orange", "lost": "tab:red"}
_LABELS = {"e1_rms": "e1 RMS (rad)", "e1_max": "max |e1| (rad)", "tau_rms": "tau RMS (V)",
           "saturated_fraction": "time saturated (share)", "wheel_speed_peak": "peak |q2'| (rad/s)",
           "faults": "faulted periods", "finite": "finite"}
_COUNTED = ("controller", "verdict", "faults", "finite", "wheel_speed_peak")


def counts(study, parts):
    """Per controller {runs, verdict counts, faulted, nonfinite, over_speed}: exact, from an
    iterable of tables (of at least the _COUNTED columns), one at a time."""
    limit = study.verdict.wheel_speed_limit
    out = {c: {"runs": 0, **{v: 0 for v in VERDICTS}, "faulted": 0, "nonfinite": 0, "over_speed": 0}
           for c in study.settings.controllers}
    for t in parts:
        for c, d in out.items():
            rows = t["controller"] == c
            d["runs"] += int(rows.sum())
            for v in VERDICTS:
                d[v] += int(np.sum(t["verdict"][rows] == v))
            d["faulted"] += int(np.sum(t["faults"][rows] > 0))
            d["nonfinite"] += int(np.sum(~t["finite"][rows]))
            if limit is not None:
                d["over_speed"] += int(np.sum(~(t["wheel_speed_peak"][rows] <= limit)))
    return out


def gather(study, dataset):
    """(counts over every row, the table of the first PREFIX samples) of a dataset folder."""
    kinds = sweep_table.schema(study)
    total = counts(study, sweep_table.read_parts(dataset, kinds, _COUNTED))
    return total, sweep_table.read_table(dataset, kinds, stop_run=PREFIX)


def _inputs(study):
    """The inputs with an order (a seed has none: it enters only through explained_share)."""
    return [(item, dist) for item, dist in study.inputs if item.ordered]


def features(study, table, rows):
    """[(name, values)] the rank correlations look at: every ordered input, and for an input drawn
    relative to a nominal value also its distance from it, |x - nominal| (a model error hurts both
    ways: a monotone rank correlation misses a V-shaped effect)."""
    out = []
    for item, dist in _inputs(study):
        x = table[item.column][rows].astype(float)
        out.append((item.column, x))
        if dist.relative:
            out.append((f"|{item.column} - nominal|", np.abs(x - study.nominal(item))))
    return out


def explained_share(study, table, controller):
    """R^2 of log e1 RMS fitted linearly on the ranks of the ordered inputs that vary: how much
    of the spread the plant, encoder, ... inputs explain; the rest is the seeds' (V's draw) and
    what a linear fit in ranks misses. nan with fewer runs than inputs + 2."""
    rows = table["controller"] == controller
    y = np.log(np.maximum(table["e1_rms"][rows].astype(float), 1e-12))
    cols = [ranks(x) for _, x in features(study, table, rows) if np.ptp(x) > 0]
    if len(y) < len(cols) + 2 or not np.all(np.isfinite(y)) or np.ptp(y) == 0:
        return float("nan")
    a = np.column_stack([np.ones(len(y)), *cols])
    residual = y - a @ np.linalg.lstsq(a, y, rcond=None)[0]
    return float(1.0 - residual.var() / y.var())


def influence(study, table, controller, target="e1_rms"):
    """[(feature, rho)] of the features that vary, largest |rho| first; target an outcome or "lost"."""
    rows = table["controller"] == controller
    y = (table["verdict"][rows] == "lost").astype(float) if target == "lost" else table[target][rows]
    out = []
    for name, x in features(study, table, rows):
        rho = spearman(x, y)
        if np.isfinite(rho):
            out.append((name, rho))
    return sorted(out, key=lambda p: -abs(p[1]))


def _base_column(feature):
    """The input column a feature is made of ("|x - nominal|" is x's)."""
    return feature[1:].split(" - nominal|")[0] if feature.startswith("|") else feature


def attribution(study, table, controller):
    """{target: {input column: (S1, half interval)} or None}: first-order Sobol indices of the
    ordered inputs that vary, for log e1 RMS and for being lost (where some runs are lost and some
    are not)."""
    rows = table["controller"] == controller
    cols = [(item.column, table[item.column][rows].astype(float)) for item, _ in _inputs(study)]
    cols = [(n, x) for n, x in cols if len(x) and np.ptp(x) > 0]
    if not cols:
        return {"e1_rms": None, "lost": None}
    x = np.column_stack([v for _, v in cols])
    names = [n for n, _ in cols]
    lost = (table["verdict"][rows] == "lost").astype(float)
    return {"e1_rms": first_order(names, x, np.log(np.maximum(table["e1_rms"][rows].astype(float), 1e-12))),
            "lost": first_order(names, x, lost) if 0 < lost.sum() < len(lost) else None}


def comparisons(study, table):
    """[(a, b, sweep_stats.paired)] for every pair of the sweep's controllers, on the samples both ran."""
    e1 = {}
    for c in study.settings.controllers:
        rows = table["controller"] == c
        e1[c] = dict(zip(table["run"][rows].tolist(), table["e1_rms"][rows].tolist()))
    out = []
    cs = study.settings.controllers
    for i, a in enumerate(cs):
        for b in cs[i + 1:]:
            common = sorted(e1[a].keys() & e1[b].keys())
            out.append((a, b, paired([e1[a][r] for r in common], [e1[b][r] for r in common])))
    return out


def summary(study, table, total=None):
    """Per controller: {runs, shares and their Wilson intervals (of `total`, the counts of every
    row; default: the table's), outcome quantiles, influences, Sobol indices}: what sweep.md shows."""
    total = total if total is not None else counts(study, [table])
    out = {}
    for c in study.settings.controllers:
        rows = table["controller"] == c
        d = total[c]
        n = d["runs"]
        shares = {v: d[v] / n if n else float("nan") for v in VERDICTS}
        intervals = {v: wilson(d[v], n) for v in (*VERDICTS, "over_speed", "faulted")}
        verdicts = table["verdict"][rows]
        quantiles = {k: tuple(float(np.quantile(table[k][rows].astype(float), q)) if rows.any() else float("nan")
                              for q in QUANTILES) for k in OUTCOMES if k not in ("finite",)}
        out[c] = dict(runs=n, shares=shares, intervals=intervals, lost=d["lost"], faulted_runs=d["faulted"],
                      nonfinite_runs=d["nonfinite"], over_speed=d["over_speed"], sampled=int(rows.sum()),
                      quantiles=quantiles, influence=influence(study, table, c),
                      explained=explained_share(study, table, c),
                      side_influence={k: influence(study, table, c, k) for k in SIDE_OUTCOMES},
                      lost_influence=influence(study, table, c, "lost")
                      if np.any(verdicts == "lost") and not np.all(verdicts == "lost") else [])
    return out


def _fmt(x, kind):
    if kind == "saturated_fraction":
        return f"{100 * x:.1f} %"
    if kind in ("wheel_speed_peak",):
        return f"{x:.0f}"
    if kind == "faults":
        return f"{x:.0f}"
    return f"{x:.3g}" if kind != "tau_rms" else f"{x:.2f}"


def _distribution_text(dist):
    if dist.uniform is not None:
        text = f"uniform [{dist.uniform[0]:g}, {dist.uniform[1]:g}]"
    elif dist.normal is not None:
        text = f"normal (mean {dist.normal[0]:g}, std {dist.normal[1]:g})"
        if dist.clip is not None:
            text += f" clipped to [{dist.clip[0]:g}, {dist.clip[1]:g}]"
    elif dist.integers is not None:
        text = f"integers {dist.integers[0]}..{dist.integers[1]}"
    else:
        text = f"fixed {dist.value:g}"
    return text + (", relative: nominal x (1 + draw)" if dist.relative else "")


def _cell(text):
    """Text for a Markdown table cell (a | would end the cell, even in code)."""
    return text.replace("|", "\\|")


def _title(c):
    return experiment.title(c)


def _pct(share):
    return f"{100 * share:.1f} %"


def _share_text(k, n, interval):
    """'19.2 % [16.9, 21.8]' (the Wilson 95 % interval, in %)."""
    lo, hi = interval
    return f"{_pct(k / n) if n else '-'} [{100 * lo:.1f}, {100 * hi:.1f}]"


def markdown(study, table, command=None, sources_hash=None, total=None, boundaries=None, info=None, pairs=None):
    s, v, cfg = study.settings, study.verdict, study.base
    info = info if info is not None else summary(study, table, total)
    n_rows = sum(d["runs"] for d in info.values())
    sampled = max((d["sampled"] for d in info.values()), default=0)
    meas = cfg.measurement
    plant = cfg.plant
    lines = [f"# Robustness sweep `{study.source.name}`", ""]
    if command:
        lines += [f"Regenerate with `{command}`.", ""]
    speed = (f", a peak wheel speed above {v.wheel_speed_limit:g} rad/s" if v.wheel_speed_limit is not None else "")
    lines += [
        "## Setup", "",
        f"- Sweep file `{study.source.as_posix()}` (sha256 {study.content_hash[:16]}...), base config "
        f"`{Path(os.path.normpath(cfg.source)).as_posix()}` (sha256 {cfg.content_hash[:16]}...).",
        f"- Plant `{plant.name}`, theta = ({', '.join(f'{x:g}' for x in plant.theta)}): {plant.provenance}",
        f"- {s.runs} samples ({s.sampling}, seed {s.seed}), each run on {', '.join(s.controllers)}: {n_rows} "
        f"closed loops of {cfg.timing.duration:g} s ({cfg.timing.steps} periods of {cfg.timing.period * 1e3:g} ms), "
        f"the generated C in {s.precision}, plant in double (RK4, {runs.SUBSTEPS} sub-step(s) per period)"
        + (f"; library sources sha256 {sources_hash[:16]}...." if sources_hash else "."),
        f"- Unless sampled: encoders of "
        f"{'/'.join(str(getattr(meas, f'{c}_counts_per_rev')) for c in getattr(cfg, 'channels', ('pendulum', 'wheel')))}"
        " counts/rev, a "
        f"{meas.velocity_cutoff_hz:g} Hz velocity low-pass, +-{cfg.actuator.saturation:g} V, the controllers' "
        "model and initial estimates of the base config (the model-based controller is given the nominal theta, "
        "whatever plant it meets).",
        f"- Verdict (e1 over {experiment.WINDOW[0]:g} <= t <= {experiment.WINDOW[1]:g} s): **tracked** if e1 RMS "
        f"<= {v.tracked_e1_rms:g} rad; **lost** if e1 RMS > {v.lost_e1_rms:g} rad, max |e1| > {v.lost_e1_max:g} "
        f"rad{speed}, a fault or a non-finite signal; **degraded** otherwise.",
        "- Shares are of every run, with their Wilson 95 % interval in brackets (in %). Quantiles, comparisons, "
        f"correlations, indices and figures are of the first {sampled} samples"
        + (" (every sample)." if sampled >= s.runs else f" (of {s.runs}; a {s.sampling} prefix)."), "",
        "| input | distribution | nominal |", "|---|---|---|"]
    for item, dist in study.inputs:
        nominal = study.nominal(item)
        lines.append(f"| `{item.column}` ({item.doc}) | {_distribution_text(dist)} | "
                     f"{'-' if nominal is None else f'{nominal:g}'} |")
    over = f" | over {v.wheel_speed_limit:g} rad/s" if v.wheel_speed_limit is not None else ""
    lines += ["", "## Verdicts", "", f"| controller | runs | tracked | degraded | lost{over} | runs with a fault |",
              "|---|---|---|---|---|---|" + ("---|" if over else "")]
    for c, d in info.items():
        n, iv = d["runs"], d["intervals"]
        cells = [_share_text(d["shares"][k] * n, n, iv[k]) for k in VERDICTS]
        if over:
            cells.append(_share_text(d["over_speed"], n, iv["over_speed"]))
        lines.append(f"| {_title(c)} | {n} | " + " | ".join(cells) + f" | {d['faulted_runs']} |")
    if over:
        lines += ["", f"A run over {v.wheel_speed_limit:g} rad/s counts as lost whatever its e1: the wheel's motor "
                  "could not follow it."]
    pairs = pairs if pairs is not None else comparisons(study, table)
    if pairs:
        lines += ["", "## Paired comparisons (the same plants)", "",
                  "A beats B on a sample when its e1 RMS is lower; the log-ratio is log(e1 RMS of B / e1 RMS of A) "
                  "(> 0: A tracks better; 0.69 = half the error), its median with a percentile bootstrap 95 % "
                  "interval (1000 resamples of the samples).", "",
                  "| A | B | samples | A beats B | median log(e1 B / e1 A) |", "|---|---|---|---|---|"]
        for a, b, p in pairs:
            lo, hi = p["log_ratio_ci"]
            lines.append(f"| {_title(a)} | {_title(b)} | {p['n']} | {_share_text(p['wins'], p['n'], p['win_ci'])} | "
                         f"{p['log_ratio']:+.3f} [{lo:+.3f}, {hi:+.3f}] |")
    kinds = [k for k in OUTCOMES if k not in ("finite",)]
    lines += ["", "## Outcomes: median [5 %, 95 %]", "",
              "| controller | " + " | ".join(_cell(_LABELS[k]) for k in kinds) + " |",
              "|---|" + "---|" * len(kinds)]
    for c, d in info.items():
        cells = []
        for k in kinds:
            lo, med, hi = d["quantiles"][k]
            cells.append(f"{_fmt(med, k)} [{_fmt(lo, k)}, {_fmt(hi, k)}]")
        lines.append(f"| {_title(c)} | " + " | ".join(cells) + " |")
    lines += ["", "## Which input matters", "",
              "First-order Sobol index S1 of each sampled input (the share of the variance it explains alone; "
              f"SALib's RBD-FAST on the first {min(sampled, INDEX_SAMPLES)} samples, +- its 95 % bootstrap "
              f"half-width over {INDEX_RESAMPLES} resamples) for log e1 RMS and for being lost "
              "(where some runs of the controller are lost and some are not), the largest first; an index below "
              "about twice its half-width is noise.", "",
              "| controller | S1 for log e1 RMS | S1 for lost |", "|---|---|---|"]
    for c in info:
        att = attribution(study, table, c)
        cells = []
        for target in ("e1_rms", "lost"):
            idx = att[target]
            if idx is None:
                cells.append("-" if target == "e1_rms" else ("none lost" if info[c]["lost"] == 0 else "-"))
                continue
            top = sorted(idx.items(), key=lambda p: -p[1][0])[:3]
            cells.append(", ".join(f"`{_cell(n)}` {s1:.2f} +- {conf:.2f}" for n, (s1, conf) in top))
        lines.append(f"| {_title(c)} | " + " | ".join(cells) + " |")
    lines += ["", "Spearman rank correlation of each sampled input (and of |x - nominal|, its distance from the "
              "nominal value, for one drawn relative to it) with the run's e1 RMS and with being lost; the largest "
              "|rho| first. R^2: the share of the spread of log e1 RMS that a linear fit in the ranks of these inputs "
              "explains; the rest comes from the seeds (which have no order: "
              f"{', '.join(f'`{i.column}`' for i, _ in study.inputs if not i.ordered) or 'none here'}) and from what "
              "the fit misses.", "",
              "| controller | with e1 RMS | R^2 | with lost |", "|---|---|---|---|"]
    for c, d in info.items():
        top = ", ".join(f"`{_cell(col)}` {rho:+.2f}" for col, rho in d["influence"][:3]) or "-"
        lost = ", ".join(f"`{_cell(col)}` {rho:+.2f}" for col, rho in d["lost_influence"][:3]) or \
            ("none lost" if d["lost"] == 0 else "all lost")
        lines.append(f"| {_title(c)} | {top} | {d['explained']:.2f} | {lost} |")
    lines += ["", "The input each other outcome follows most (largest |rho|):", "",
              "| controller | " + " | ".join(_cell(_LABELS[k]) for k in SIDE_OUTCOMES) + " |",
              "|---|" + "---|" * len(SIDE_OUTCOMES)]
    for c, d in info.items():
        cells = []
        for k in SIDE_OUTCOMES:
            top = d["side_influence"][k]
            cells.append(f"`{_cell(top[0][0])}` {top[0][1]:+.2f}" if top else "-")
        lines.append(f"| {_title(c)} | " + " | ".join(cells) + " |")
    if boundaries is not None:
        from . import sweep_boundary
        lines += ["", *sweep_boundary.markdown(study, boundaries)]
    lines += ["", "## Figures", "",
              "![e1 RMS per controller](sweep_e1_rms.png)", "",
              "![e1 RMS against the most influential input](sweep_e1_vs_input.png)", "",
              "![runs over the two inputs that explain the losses best](sweep_lost_map.png)", "",
              "![paired comparisons](sweep_paired.png)", ""]
    if boundaries is not None:
        lines += ["![margins per input](sweep_margins.png)", ""]
    return "\n".join(lines)


def _save(fig, path, title):
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png", metadata={"Software": None, "Title": title})


def _panels(n):
    from matplotlib.figure import Figure
    cols = min(n, 2)
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(4.2 * cols, 3.2 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def _scatter_by_verdict(ax, x, y, verdicts):
    for v in VERDICTS:
        m = verdicts == v
        if m.any():
            ax.scatter(x[m], y[m], s=6 if v != "lost" else 14, marker="o" if v != "lost" else "x",
                       color=_VERDICT_COLOURS[v], label=f"{v} ({int(m.sum())})", alpha=0.7, linewidths=0.8)


def map_axes(ranking):
    """The two features of the lost-runs map: the best and the next best made of another input
    (never an input against its own distance from nominal); None with fewer than two inputs."""
    if not ranking:
        return None
    first = ranking[0][0]
    other = next((name for name, _ in ranking[1:] if _base_column(name) != _base_column(first)), None)
    return None if other is None else (first, other)


def write_figures(study, table, out_dir, total=None, info=None, pairs=None):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    out_dir = Path(out_dir)
    controllers = study.settings.controllers
    info = info if info is not None else summary(study, table, total)
    v = study.verdict
    with matplotlib.rc_context({"path.simplify": True, "font.size": 8}):
        fig = Figure(figsize=(7.5, 4.0))
        ax = fig.subplots()
        data = [np.maximum(table["e1_rms"][table["controller"] == c], 1e-6) for c in controllers]
        ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops={"markersize": 2})
        ax.set_xticks(range(1, len(controllers) + 1), [_title(c) for c in controllers])
        ax.set_yscale("log")
        for y, name, colour in ((v.tracked_e1_rms, "tracked", "tab:green"), (v.lost_e1_rms, "lost", "tab:red")):
            ax.axhline(y, color=colour, lw=0.8, ls="--", label=f"{name} threshold {y:g} rad")
        ax.set_ylabel("e1 RMS over 5-10 s (rad)")
        n = max((d["sampled"] for d in info.values()), default=0)
        ax.set_title(f"e1 RMS per controller, {n} sampled plants (whiskers 5-95 %)", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(True, axis="y", lw=0.4, alpha=0.6)
        _save(fig, out_dir / FIGURES[0], "e1 RMS per controller")

        fig, axes = _panels(len(controllers))
        for ax, c in zip(axes, controllers):
            rows = table["controller"] == c
            ax.set_title(_title(c), fontsize=9, loc="left")
            if not info[c]["influence"]:
                ax.text(0.5, 0.5, "no input varies", ha="center", transform=ax.transAxes)
                continue
            col, rho = info[c]["influence"][0]
            x = dict(features(study, table, rows))[col]
            _scatter_by_verdict(ax, x, np.maximum(table["e1_rms"][rows], 1e-6), table["verdict"][rows])
            ax.set_yscale("log")
            ax.set_xlabel(f"{col} (Spearman rho {rho:+.2f})")
            ax.set_ylabel("e1 RMS (rad)")
            ax.legend(fontsize=6, loc="best")
            ax.grid(True, lw=0.4, alpha=0.6)
        _save(fig, out_dir / FIGURES[1], "e1 RMS against the most influential input")

        fig, axes = _panels(len(controllers))
        for ax, c in zip(axes, controllers):
            rows = table["controller"] == c
            ranking = info[c]["lost_influence"] or info[c]["influence"]
            why = "by losses" if info[c]["lost_influence"] else "by e1 RMS"
            ax.set_title(f"{_title(c)}: {info[c]['lost']} lost; inputs ranked {why}", fontsize=9, loc="left")
            pair = map_axes(ranking)
            if pair is None:
                ax.text(0.5, 0.5, "fewer than two inputs vary", ha="center", transform=ax.transAxes)
                continue
            values = dict(features(study, table, rows))
            cx, cy = pair
            _scatter_by_verdict(ax, values[cx], values[cy], table["verdict"][rows])
            ax.set_xlabel(cx)
            ax.set_ylabel(cy)
            ax.legend(fontsize=6, loc="best")
            ax.grid(True, lw=0.4, alpha=0.6)
        _save(fig, out_dir / FIGURES[2], "runs over the two inputs that explain the losses best")

        pairs = pairs if pairs is not None else comparisons(study, table)
        fig = Figure(figsize=(7.5, 0.9 + 0.35 * max(1, len(pairs))))
        ax = fig.subplots()
        for k, (a, b, p) in enumerate(pairs):
            lo, hi = p["log_ratio_ci"]
            ax.errorbar([p["log_ratio"]], [k], xerr=[[p["log_ratio"] - lo], [hi - p["log_ratio"]]], fmt="o",
                        color="tab:blue", capsize=3, ms=4)
            ax.text(1.01, k, f"{100 * p['win_share']:.0f} % wins", transform=ax.get_yaxis_transform(), va="center",
                    fontsize=7)
        ax.set_yticks(range(len(pairs)), [f"{_title(a)} vs {_title(b)}" for a, b, _ in pairs])
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("median log(e1 RMS of B / e1 RMS of A) on the same plants, bootstrap 95 % (> 0: A better)")
        ax.grid(True, axis="x", lw=0.4, alpha=0.6)
        _save(fig, out_dir / FIGURES[3], "paired comparisons")
    return [out_dir / f for f in FIGURES]


def write_report(study, source, out_dir, command=None, sources_hash=None, boundaries=None):
    """sweep.md and the figures into out_dir; the paths written. source: the dataset folder of
    the runs (streamed: see the module docstring) or a table {column: array} already in memory;
    sources_hash: of the library the runs used (shown in sweep.md); boundaries: of
    simulation.sweep_boundary.search (its section and figure)."""
    out_dir = Path(out_dir)
    if isinstance(source, dict):
        table, total = source, None
    else:
        total, table = gather(study, source)
    if command is None:
        command = (f"iwp sweep --config {study.source.as_posix()} --runs {study.settings.runs} "
                   f"--out {out_dir.as_posix()}")
    info, pairs = summary(study, table, total), comparisons(study, table)
    (out_dir / "sweep.md").write_text(markdown(study, table, command, sources_hash, total, boundaries, info, pairs))
    written = [out_dir / "sweep.md", *write_figures(study, table, out_dir, total, info, pairs)]
    if boundaries is not None:
        from . import sweep_boundary
        written.append(sweep_boundary.write_figure(study, boundaries, out_dir / BOUNDARY_FIGURE))
    return written
