"""The experiment's written results: results.csv, the Table 2 comparison and per-run tables, and
results.md around them and the figures (write_results writes them all).
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from codegen import escape, stability
from codegen import run_protocol as runs_module

from . import experiment
from .experiment_figures import _CAPTIONS, PE_NOTE, _plain, write_figures


# --- Tables ------------------------------------------------------------------------------------

CSV_COLUMNS = ("kind", "controller", "run", "e1_rms_rad", "tau_rms_V", "e1_max_rad", "wheel_speed_peak_rad_s",
               "paper_e1_rms_rad", "paper_tau_rms_V", "encoder_phase_pendulum", "encoder_phase_wheel", "v_seed",
               "saturated_fraction", "faults")


def _g(x, digits=6):
    return "" if x is None else f"{x:.{digits}g}"


def csv_rows(exp):
    """Rows of results.csv: per controller a `best` row (the best run, with Table 2's values), a
    `mean` row (the mean of the runs, every metric), then one `run` row each."""
    rows = []
    for name in exp.controllers:
        best = exp.best(name)
        paper = experiment.PAPER_TABLE2.get(name, (None, None))
        rows.append(dict(kind="best", controller=name, run=best.index, e1_rms_rad=_g(best.e1_rms),
                         tau_rms_V=_g(best.tau_rms), e1_max_rad=_g(best.e1_max),
                         wheel_speed_peak_rad_s=_g(best.wheel_speed_peak), paper_e1_rms_rad=_g(paper[0]),
                         paper_tau_rms_V=_g(paper[1]), encoder_phase_pendulum=_g(best.encoder_phase[0]),
                         encoder_phase_wheel=_g(best.encoder_phase[1]), v_seed=_g(best.v_seed),
                         saturated_fraction=_g(best.saturated_fraction), faults=best.faults))
        rows.append(dict(kind="mean", controller=name, run="", e1_rms_rad=_g(exp.mean(name, "e1_rms")),
                         tau_rms_V=_g(exp.mean(name, "tau_rms")), e1_max_rad=_g(exp.mean(name, "e1_max")),
                         wheel_speed_peak_rad_s=_g(exp.mean(name, "wheel_speed_peak")), paper_e1_rms_rad="",
                         paper_tau_rms_V="", encoder_phase_pendulum="", encoder_phase_wheel="", v_seed="",
                         saturated_fraction=_g(exp.mean(name, "saturated_fraction")),
                         faults=sum(r.faults for r in exp.results[name])))
    for name in exp.controllers:
        for r in exp.results[name]:
            rows.append(dict(kind="run", controller=name, run=r.index, e1_rms_rad=_g(r.e1_rms),
                             tau_rms_V=_g(r.tau_rms), e1_max_rad=_g(r.e1_max),
                             wheel_speed_peak_rad_s=_g(r.wheel_speed_peak), paper_e1_rms_rad="", paper_tau_rms_V="",
                             encoder_phase_pendulum=_g(r.encoder_phase[0]), encoder_phase_wheel=_g(r.encoder_phase[1]),
                             v_seed=_g(r.v_seed), saturated_fraction=_g(r.saturated_fraction), faults=r.faults))
    return rows


def results_csv(exp):
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(csv_rows(exp))
    return buffer.getvalue()


def _f(x, digits=4):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _reduction(value, pid):
    return f"{100.0 * (1.0 - value / pid):.1f} %"


def table_markdown(exp):
    """The side-by-side table with Table 2 of the paper."""
    n = exp.runs
    lines = [f"| controller | e1 RMS (rad), best of {n} | e1 RMS (rad), mean of {n} | paper e1 RMS (rad) "
             f"| tau RMS (V), best run | tau RMS (V), mean of {n} | paper tau RMS (V) "
             f"| peak \\|q2'\\| (rad/s), best run / max of {n} |",
             "|---|---|---|---|---|---|---|---|"]
    for name in exp.controllers:
        best = exp.best(name)
        paper = experiment.PAPER_TABLE2.get(name)
        pe, pt = (_f(paper[0]), _f(paper[1])) if paper else ("not in the paper", "not in the paper")
        lines.append(f"| {experiment.title(name)} | {_f(best.e1_rms)} | {_f(exp.mean(name, 'e1_rms'))} | {pe} "
                     f"| {_f(best.tau_rms)} | {_f(exp.mean(name, 'tau_rms'))} | {pt} "
                     f"| {best.wheel_speed_peak:.1f} / {exp.max(name, 'wheel_speed_peak'):.1f} |")
    return "\n".join(lines) + "\n"


def reduction_markdown(exp):
    """e1 RMS of RAC and NNC below the PID's (best runs), ours and the paper's (85.66 %, 87.02 %)."""
    if "pid" not in exp.results:
        return ""
    pid = exp.best("pid").e1_rms
    lines = ["| best e1 RMS below the PID's | this simulation | paper |", "|---|---|---|"]
    for name in exp.controllers:
        if name != "pid":
            paper = _reduction(experiment.PAPER_TABLE2[name][0], experiment.PAPER_TABLE2["pid"][0]) if name in experiment.PAPER_TABLE2 else "not in the paper"
            lines.append(f"| {experiment.title(name)} | {_reduction(exp.best(name).e1_rms, pid)} | {paper} |")
    return "\n".join(lines) + "\n"


def nnc_v_markdown(exp):
    """The NNC with V redrawn per run beside V fixed across its runs: best, mean, range of e1 RMS
    and the range of the PID's e1 RMS over it (the paper's "times below the PID")."""
    if not exp.nnc_fixed_v:
        return ""
    cfg = exp.config
    pid = exp.best("pid").e1_rms if "pid" in exp.results else None
    lines = ["| NNC (39), V of the 5 x L input weights | V seeds | best e1 RMS (rad) | mean e1 RMS (rad) | "
             "e1 RMS range (rad) | best PID e1 RMS / NNC e1 RMS |", "|---|---|---|---|---|---|"]
    for label, rows in (("redrawn for every run (above)", exp.results["nnc"]),
                        ("fixed: the generated default V for every run", exp.nnc_fixed_v)):
        e1 = [r.e1_rms for r in rows]
        seeds = sorted({r.v_seed for r in rows})
        seed_text = str(seeds[0]) if len(seeds) == 1 else f"{seeds[0]}..{seeds[-1]}"
        ratio = "" if pid is None else f"{pid / max(e1):.2f}-{pid / min(e1):.2f}x"
        lines.append(f"| {label} | {seed_text} | {_f(min(e1))} | {_f(float(np.mean(e1)))} | "
                     f"{_f(min(e1))}-{_f(max(e1))} | {ratio} |")
    return ("The paper's Figure 10 calls its five runs of each controller reliable, which reads as one network "
            "run five times. Redrawing V for every run (the rows above) makes the NNC's best of "
            f"{exp.runs} the best of {exp.runs} networks; with V fixed (seed nnc.seed = {cfg.nnc.seed}, the "
            "generated default) only the encoder phases differ between runs:\n\n" + "\n".join(lines) + "\n")


def runs_markdown(exp):
    lines = ["| controller | run | encoder phases (counts) | V seed | e1 RMS (rad) | tau RMS (V) | max \\|e1\\| (rad), 5-10 s "
             "| peak \\|q2'\\| (rad/s) | saturated | faults |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name in exp.controllers:
        best = exp.best(name).index
        for r in exp.results[name]:
            mark = " (best)" if r.index == best else ""
            lines.append(f"| {experiment.title(name)} | {r.index}{mark} | {r.encoder_phase[0]:.3f}, {r.encoder_phase[1]:.3f} "
                         f"| {'' if r.v_seed is None else r.v_seed} | {r.e1_rms:.5f} | {r.tau_rms:.4f} | {r.e1_max:.5f} "
                         f"| {r.wheel_speed_peak:.1f} | {100 * r.saturated_fraction:.1f} % | {r.faults} |")
    return "\n".join(lines) + "\n"


# --- results.md --------------------------------------------------------------------------------

def _unstable_markdown(exp):
    """A run allowed despite violated stability conditions (--allow-unstable) says so first."""
    lines = stability.unstable_lines(exp.config, exp.controllers)
    if not lines:
        return []
    return ["**WARNING: run with `--allow-unstable`: the config breaks stability conditions of the paper**, so "
            "these controllers carry no stability guarantee on this plant:\n",
            *(f"- {escape.md_text(line)}" for line in lines), ""]


def results_markdown(exp):
    cfg = exp.config
    meas = cfg.measurement
    chain = ("ideal (the controllers get the true state; no encoders)" if exp.ideal else
             f"encoders of {meas.pendulum_counts_per_rev} (pendulum) and {meas.wheel_counts_per_rev} (wheel) "
             f"counts/rev, velocities by backward difference and a {meas.velocity_cutoff_hz:g} Hz first-order "
             f"low-pass, output limited to +-{cfg.actuator.saturation:g} V")
    th = ", ".join(f"{v:g}" for v in cfg.plant.theta)
    headline = ("The plant parameters are fitted, not measured" if exp.fitted
                else "The plant parameters are not measured on the paper's rig")
    parts = [
        "# The experiment of section 6, simulated\n",
        f"**{headline}.** {escape.md_text(exp.provenance)} The paper publishes no "
        "parameters of its rig; these numbers come from a simulation of the generated C controllers on that "
        "plant, not from the rig.\n",
        "Regenerate with `make experiment` (or "
        + escape.md_code(f"iwp experiment --config {exp.config_path} --out results --precision {exp.precision} "
                         f"--runs {exp.runs}") + ").\n",
        *_unstable_markdown(exp),
        "## Setup\n",
        f"- Config {escape.md_code(exp.config_path)} (sha256 {cfg.content_hash[:16]}...), plant "
        f"{escape.md_code(cfg.plant.name)}, "
        f"theta = ({th}).",
        f"- Controllers: the generated C in {exp.precision}, one closed-loop `lib.run` per run "
        f"(plant in double, RK4 with {runs_module.SUBSTEPS} sub-step(s) per {cfg.timing.period * 1e3:g} ms ZOH period), "
        f"{cfg.timing.duration:g} s from q1 = {cfg.initial.q1:.4f} rad; library sources sha256 "
        f"{exp.sources_hash[:16]}....",
        f"- Measurement chain: {chain}.",
        f"- {exp.runs} runs per controller. Run i has its own encoder phase offsets (pendulum, wheel) in [0, 1) "
        f"counts, row i of numpy.random.default_rng({exp.phase_seed}).uniform(size=({exp.runs}, 2)), the same for "
        "every controller; NNC run i also has its own V (5 x L, uniform in "
        f"[-{cfg.nnc.v_bound:g}, {cfg.nnc.v_bound:g}]) drawn with seed nnc.seed + i - 1 = "
        f"{cfg.nnc.seed}..{cfg.nnc.seed + exp.runs - 1}.",
        "- RMS over the samples 5 <= t <= 10 s, as Table 2. The best run is the one with the lowest e1 RMS; "
        "its tau RMS is the one shown as \"best run\".",
        "- The model-based controller (22) is not in the paper's experiment (it needs the true theta, which "
        "it is given here: the fitted plant's); it has no Table 2 values.\n",
        "## Table 2, side by side\n",
        table_markdown(exp),
        reduction_markdown(exp),
        nnc_v_markdown(exp),
        "The voltages of the RAC and the NNC depend on what the paper does not give (theta_hat(0), the draw "
        "of V, unmodelled friction and the rig's real parameters): they are reported, not tuned to.\n",
        "## Every run\n",
        runs_markdown(exp),
        "## Figures (the paper's Figures 5-10, best run of each controller)\n",
    ]
    whose = ("whose parameters are fitted, not measured" if exp.fitted
             else "whose parameters are not measured on the paper's rig")
    parts.append("Panels follow the paper's order (NNC, RAC, PID); the model-based controller, not in the paper's "
                 "experiment, comes last. The grey band in every time plot is the RMS window of Table 2 "
                 f"(5 <= t <= 10 s); the dotted lines of Figure 7 are the +-{cfg.actuator.saturation:g} V output "
                 "limit. Each figure is also written as SVG beside the PNG.\n")
    for name in experiment.FIGURES:
        number, caption = _CAPTIONS[name]
        more = f" Note: {PE_NOTE}." if name.startswith("fig9") else ""
        parts.append(f"![{number}: {_plain(caption)}]({name})\n\n*{number}: {caption}.{more} Simulation on plant "
                     f"'{escape.md_text(cfg.plant.name)}', {whose}.* "
                     f"([SVG]({Path(name).with_suffix('.svg').name}))\n")
    return "\n".join(parts)


def write_results(exp, out_dir):
    """results.md, results.csv and the six figures (PNG and SVG) into out_dir (created); the paths written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in (("results.md", results_markdown(exp)), ("results.csv", results_csv(exp))):
        (out_dir / name).write_text(text)
        paths.append(out_dir / name)
    return paths + write_figures(exp, out_dir)
