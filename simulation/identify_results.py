"""What `iwp identify` does with an identification (simulation/identify.py's Identification):
the replay that validates it against a log (validate: the identified plant driven by the logged tau
through the project's simulator, NRMSE of q1 and of the wheel speed), the adequacy check, and the
outputs: the plants.toml entry, the replay figure, the report and the stability verdict.
"""
from __future__ import annotations

import dataclasses
import datetime
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import adequacy, open_loop
from .identify import (COULOMB_NAMES, INITIAL_SLOPE_TIME, PHI_MEANING, SYSTEMATIC_BANDWIDTH_RATIO,
                       SYSTEMATIC_WINDOW_RATIO, Identification, StateVariableFilter, plant_coulomb)
from .rig_log import RigLog


# --- validation ------------------------------------------------------------------------------

@dataclass
class Validation:
    source: str
    t: np.ndarray
    q1_measured: np.ndarray
    q1_simulated: np.ndarray
    wheel_speed_measured: np.ndarray
    wheel_speed_simulated: np.ndarray
    tau: np.ndarray
    nrmse_q1: float
    nrmse_wheel_speed: float
    q1_error_filtered: np.ndarray | None = None   # F (simulated - measured) q1: the error without the count toggling


def _nrmse(measured, simulated):
    spread = np.std(measured)
    return float(np.sqrt(np.mean((simulated - measured) ** 2)) / spread) if spread > 0 else math.inf


def validate(result: Identification, log: RigLog, *, gravity=9.81, bandwidth=None, kit=None) -> Validation:
    """Free run of the identified plant under the logged tau, through the same measurement chain."""
    period = log.period
    k = np.rint((log.t - log.t[0]) / period).astype(np.int64)
    n = int(k[-1]) + 1
    held = np.searchsorted(k, np.arange(n), side="right") - 1   # last logged sample at or before
    tau = log.tau[held]
    m = max(3, int(round(INITIAL_SLOPE_TIME / period)))
    m = min(m, log.segments[0][1])
    # the slope at t0 of a least-squares parabola (a chord over 10 ms carried 3e-3 rad of noise into
    # a 0.4 rad/s initial speed error, which the lightly damped pendulum kept through the replay)
    dq0 = np.array([np.polyfit(log.t[:m] - log.t[0], log.q[:m, j], 2)[1] for j in range(2)])
    x0 = (log.q[0, 0], log.q[0, 1], dq0[0], dq0[1])
    sim = open_loop.replay(result.theta, tau, period=period, x0=x0, gravity=gravity, counts=log.counts,
                           coulomb=plant_coulomb(result), kit=kit)
    q_sim = sim["qm"][k]
    svf = StateVariableFilter(bandwidth or result.bandwidth, period)
    speed_meas = np.zeros(len(k))
    speed_sim = np.zeros(len(k))
    for start, stop in log.segments:
        speed_meas[start:stop] = svf.run(log.q[start:stop, 1:2], "first")[1][:, 0]
        speed_sim[start:stop] = svf.run(q_sim[start:stop, 1:2], "first")[1][:, 0]
    error_filtered = np.zeros(len(k))
    for start, stop in log.segments:
        error_filtered[start:stop] = svf.run((q_sim[start:stop, 0] - log.q[start:stop, 0])[:, None], "first")[0][:, 0]
    return Validation(log.source, log.t, log.q[:, 0], q_sim[:, 0], speed_meas, speed_sim, log.tau,
                      _nrmse(log.q[:, 0], q_sim[:, 0]), _nrmse(speed_meas, speed_sim), error_filtered)


# --- outputs ---------------------------------------------------------------------------------

def _list(values, fmt=".6g"):
    return "[" + ", ".join(format(v, fmt) for v in values) + "]"


def plant_entry(result: Identification, name, *, date, validations=(), adequacy_verdict=None):
    """The plants.toml entry (theta, the Coulomb levels when fitted, description, provenance) with phi,
    the errors and the adequacy verdict as comments."""
    logs = ", ".join(Path(s).name for s in result.sources)
    fit = "; ".join(f"{Path(v.source).name}: NRMSE q1 {v.nrmse_q1:.3g}, wheel speed {v.nrmse_wheel_speed:.3g}"
                    for v in validations)
    lines = [
        f"# Written by `iwp identify` from {logs} on {date}.",
        f"# phi (Table 1) = {_list(result.phi)}",
        f"# standard errors of phi = {_list(result.phi_se, '.2g')}",
        f"# standard errors of theta = {_list(result.theta_se, '.2g')}",
    ]
    if result.coulomb_fitted:
        lines.append(f"# Coulomb levels (V, pendulum then wheel) = {_list(result.coulomb)} +- "
                     f"{_list(result.coulomb_se, '.2g')}")
    else:
        lines.append("# fitted in the paper's class (viscous friction only, --no-coulomb)")
    lines.append(f"# condition number {result.condition_number:.4g}, {result.samples} filtered samples, "
                 f"lambda = {result.bandwidth:g} rad/s" + (f"; replay fit: {fit}" if fit else ""))
    if adequacy_verdict is not None and not adequacy_verdict.adequate:
        lines.append("# WARNING: " + adequacy_verdict.summary())
    lines += [
        f"[{name}]",
        f"theta = {_list(result.theta, '.7g')}",
    ]
    if result.coulomb_fitted:
        lines.append(f"coulomb = {_list(plant_coulomb(result), '.7g')}")
    lines += [
        f'description = "identified from {logs} on {date}"',
        f'provenance = "Identified by iwp identify (least squares on both rows of (1), state-variable filter'
        f'{", Coulomb terms" if result.coulomb_fitted else ""}) from {logs}; relative standard errors of theta up '
        f'to {max(result.relative_se()):.2%}; a fit to the logs, not a measurement of the parts."',
    ]
    return "\n".join(lines) + "\n"


def figure(validation: Validation, path, floor=None):
    """Measured q1 and wheel speed, each with the replay's error (simulated - measured; for q1 through
    F(s), which removes the toggling of a count between two encoders with other edges) in its own
    panel beside the noise floor (a band of +-1 floor RMS), and tau: an error a person can read,
    not two coinciding curves."""
    from matplotlib.figure import Figure  # Agg through Figure.savefig, no pyplot state
    # measured and replayed curves coincide to the eye on a good fit: each gets a residual panel
    # (replayed - measured) below it, on its own scale, against the log's noise floor
    fig = Figure(figsize=(8.5, 9.0))
    axes = fig.subplots(5, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.4, 3, 1.4, 2]})
    t = validation.t
    e_q1 = (validation.q1_error_filtered if validation.q1_error_filtered is not None
            else validation.q1_simulated - validation.q1_measured)
    e_w = validation.wheel_speed_simulated - validation.wheel_speed_measured
    axes[0].plot(t, validation.q1_measured - math.pi, lw=0.8, label="measured")
    axes[0].plot(t, validation.q1_simulated - math.pi, lw=0.8, ls="--", label="replayed (identified plant)")
    axes[0].set_ylabel("$q_1 - \\pi$ (rad)")
    axes[1].plot(t, e_q1, lw=0.6, color="C3", label="replayed - measured (filtered)")
    axes[1].set_ylabel("$\\Delta q_1$ (rad)")
    axes[2].plot(t, validation.wheel_speed_measured, lw=0.8, label="measured")
    axes[2].plot(t, validation.wheel_speed_simulated, lw=0.8, ls="--", label="replayed (identified plant)")
    axes[2].set_ylabel("$\\dot q_2$ (rad/s)")
    axes[3].plot(t, e_w, lw=0.6, color="C3", label="replayed - measured")
    axes[3].set_ylabel("$\\Delta \\dot q_2$ (rad/s)")
    if floor is not None:
        for ax, level in ((axes[1], floor.q1 * np.std(validation.q1_measured)),
                          (axes[3], floor.wheel_speed * np.std(validation.wheel_speed_measured))):
            ax.axhspan(-level, level, color="0.8", lw=0, label="noise floor (+-1 RMS)")
    axes[4].plot(t, validation.tau, lw=0.5, color="k", label="logged input")
    axes[4].set_ylabel("$\\tau$ (V)")
    axes[4].set_xlabel("time $t$ (s)")
    title = (f"{Path(validation.source).name}: replay NRMSE $q_1$ {validation.nrmse_q1:.3g}, wheel speed "
             f"$\\dot q_2$ {validation.nrmse_wheel_speed:.3g}")
    if floor is not None:
        title += f" ({floor.ratio_q1:.3g}x, {floor.ratio_wheel_speed:.3g}x the noise floor)"
    axes[0].set_title(title, fontsize=9)
    for ax in axes:
        ax.grid(True, lw=0.3)
        ax.legend(loc="upper right", fontsize=9, framealpha=0.85)
    fig.align_ylabels(axes)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png", metadata={"Software": None})
    return Path(path)


def report_markdown(result, name, entry, validations, figure_paths, *, date, stability_table=None,
                    adequacy_verdict=None, stability_verdict=None):
    rel_t, rel_p = result.relative_se("theta"), result.relative_se("phi")
    title = f"# Plant `{name}`: identified from {', '.join(Path(s).name for s in result.sources)} on {date}"
    lines = [title, ""]
    if adequacy_verdict is not None and not adequacy_verdict.adequate:
        lines += [f"> **WARNING: {adequacy_verdict.summary()}.** "
                  f"{adequacy_verdict.advice(result.coulomb_fitted)}.", ""]
    lines += ["Least squares on both rows of the model (1) written in phi (Table 1)"
              + (", with the Coulomb levels of `derive/friction.py`" if result.coulomb_fitted
                 else " (the paper's class: viscous friction only)")
              + ", the regressor from `derive/identification.py`, both sides filtered by lambda^3/(s + lambda)^3 "
              f"(lambda = {result.bandwidth:g} rad/s), the scale fixed by the row holding tau.", "",
              "## Logs", ""]
    lines += [f"- `{Path(s).name}`: {timing}" for s, timing in zip(result.sources, result.timings)]
    lines += ["", "## Parameters", "",
              "| parameter | estimate | standard error | relative |", "|---|---|---|---|"]
    for i in range(5):
        lines.append(f"| phi{i + 1} ({PHI_MEANING[i]}) | {result.phi[i]:.6g} | {result.phi_se[i]:.2g} | {rel_p[i]:.2%} |")
    for i in range(5):
        lines.append(f"| theta{i + 1} | {result.theta[i]:.6g} | {result.theta_se[i]:.2g} | {rel_t[i]:.2%} |")
    if result.coulomb_fitted:
        rel_c = result.relative_se("coulomb")
        for i in range(2):
            lines.append(f"| {COULOMB_NAMES[i]} | {result.coulomb[i]:.6g} | {result.coulomb_se[i]:.2g} | "
                         f"{rel_c[i]:.2%} |")
    lines += ["", "The standard errors are the Newey-West ones with the shifts of the refits in quadrature "
              f"(lambda x {SYSTEMATIC_BANDWIDTH_RATIO:g}"
              + (f", the speed window x {SYSTEMATIC_WINDOW_RATIO:g}" if result.coulomb_fitted else "")
              + "): they describe the scatter within the model class; the adequacy check below says whether "
              "the class explains the log."]
    lines += ["", f"Condition number of the column-scaled regression: {result.condition_number:.4g}; "
              f"{result.samples} filtered samples; residual RMS of row 1 {result.residual_rms[0]:.3g}, "
              f"row 2 {result.residual_rms[1]:.3g} (V). Constant terms (nuisance: encoder zero, amplifier "
              f"offset): row 1 {result.offsets[0]:.3g} +- {result.offsets_se[0]:.2g}, row 2 "
              f"{result.offsets[1]:.3g} +- {result.offsets_se[1]:.2g} (V).", "",
              "## Validation: free run of the identified plant under the logged tau", "",
              "| log | NRMSE q1 | NRMSE wheel speed | noise floor q1 | noise floor wheel speed |",
              "|---|---|---|---|---|"]
    floors = adequacy_verdict.floors if adequacy_verdict is not None else [None] * len(validations)
    for v, f in zip(validations, floors):
        extra = (f"{f.q1:.4f} ({f.ratio_q1:.3g}x) | {f.wheel_speed:.2g} ({f.ratio_wheel_speed:.3g}x)"
                 if f is not None else "- | -")
        lines.append(f"| `{Path(v.source).name}` | {v.nrmse_q1:.4f} | {v.nrmse_wheel_speed:.4f} | {extra} |")
    lines += ["", "NRMSE = RMS(simulated - measured) / standard deviation of the measured signal; the wheel "
              "speed of both is s F q2 of the encoder angles; the noise floor is the NRMSE the log's own noise "
              "(simulation/adequacy.py) allows.", ""]
    if adequacy_verdict is not None:
        lines += ["## Model adequacy", "", adequacy_verdict.summary() + ".", ""]
    lines += [f"![replay errors: {Path(p).name}]({Path(p).name})" for p in figure_paths]
    lines += ["", "## Entry for a plants file", "", "```toml", entry.rstrip(), "```", ""]
    if stability_verdict:
        lines += ["## Stability verdict", "", stability_verdict, ""]
    if stability_table:
        lines += ["## Stability conditions for the config's gains on the identified plant", "", stability_table]
    return "\n".join(lines).rstrip() + "\n"


def today():
    return datetime.datetime.now(datetime.timezone.utc).date().isoformat()


def with_plant(cfg, result: Identification, name, description):
    """The config with its plant replaced by the identified one (for the stability table)."""
    from codegen import config as config_module
    plant = config_module.Plant.from_theta(result.theta, name=name, gravity=cfg.plant.gravity,
                                           description=description,
                                           provenance=f"{description} by iwp identify",
                                           coulomb=plant_coulomb(result))
    return dataclasses.replace(cfg, plant=plant)


def stability_verdict(cfg, result: Identification, name):
    """One line: whether the config's gains meet every stability condition on the identified plant."""
    from codegen import stability
    bad = stability.violated(with_plant(cfg, result, name, "identified"))
    if not bad:
        return f"stability: the config's gains meet every condition of sections 3-5 on the identified plant `{name}`"
    return (f"stability: the config's gains VIOLATE {len(bad)} condition(s) on the identified plant `{name}`: "
            + "; ".join(f"{c.equation} {c.statement} ({c.quantity} = {c.value:.6g}, bound {c.bound:.6g})"
                        for c in bad))


def check_adequacy(result: Identification, logs, validations):
    """simulation.adequacy's verdict, with the speed filter of each log's replay (validate)."""
    filters = [StateVariableFilter(result.bandwidth, log.period) for log in logs]
    return adequacy.check(result, logs, validations, filters)


@dataclass(frozen=True)
class Outputs:
    paths: list
    validations: list
    adequacy: "adequacy.Adequacy"
    stability: str | None     # the stability verdict line, None without a config


def write_outputs(result, logs, out, *, name="identified", date=None, config=None, gravity=9.81, kit=None) -> Outputs:
    """plant.toml (the entry), <stem>.md (the report) and <stem>_fit[_i].png beside it."""
    from codegen import stability
    date = date or today()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    validations = [validate(result, log, gravity=gravity, kit=kit) for log in logs]
    verdict = check_adequacy(result, logs, validations)
    entry = plant_entry(result, name, date=date, validations=validations, adequacy_verdict=verdict)
    out.write_text(entry)
    figures = []
    for i, (v, f) in enumerate(zip(validations, verdict.floors)):
        suffix = "" if len(validations) == 1 else f"_{i + 1}"
        figures.append(figure(v, out.with_name(f"{out.stem}_fit{suffix}.png"), f))
    table = stable = None
    if config is not None:
        logs_named = ", ".join(Path(s).name for s in result.sources)
        table = stability.table_markdown(with_plant(config, result, name, f"identified from {logs_named} on {date}"))
        stable = stability_verdict(config, result, name)
    report = out.with_suffix(".md")
    report.write_text(report_markdown(result, name, entry, validations, figures, date=date, stability_table=table,
                                      adequacy_verdict=verdict, stability_verdict=stable))
    return Outputs([out, report, *figures], validations, verdict, stable)
