"""The experiment's figures: the paper's Figures 5-10 from the best run of each controller (PNG
and SVG, matplotlib), their captions and plain-text titles.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import experiment


# --- Figures -----------------------------------------------------------------------------------

# The paper's panel order (Figures 5-7: NNC, RAC, PID); the kit's other controllers (the model-based
# one, not in the paper's experiment, says so) follow in the kit's order.
PAPER_PANEL_ORDER = ("nnc", "rac", "pid")
MATH_TITLES = {**experiment.TITLES, "model_based": "model-based (22), not in the paper's experiment"}
# Persistent excitation (erratum 8 of docs/paper_notes.md). The paper claims only that the estimates stay
# bounded ("the boundedness of ... the estimated parameters is verified in Figures 8-9", section 6).
PE_NOTE = ("the estimates need not converge to the true values without persistent excitation: a single "
           "sinusoid excites only the combination 100 theta1 - g theta4 (erratum 8 of docs/paper_notes.md); the "
           "paper claims, and its analysis gives, only that they stay bounded")

_CAPTIONS = {
    "fig5_position.png": ("Figure 5", r"pendulum angle $q_1(t)$ and desired trajectory $q_d(t)$, best run of "
                                      r"each controller"),
    "fig6_error.png": ("Figure 6", r"tracking error $e_1(t) = y(t) = q_d - q_1$, best run of each controller"),
    "fig7_voltage.png": ("Figure 7", r"applied control voltage $\tau(t) = v(t)$, best run of each controller"),
    "fig8_nnc_weights.png": ("Figure 8", r"NNC output weights $\hat{W}(t)$ ($L$ lines), best NNC run"),
    "fig9_rac_parameters.png": ("Figure 9", r"RAC estimates $\hat{\theta}(t)$ and the plant's $\theta$, best RAC run"),
    "fig10_rms_per_run.png": ("Figure 10", r"$e_1$ RMS over $5 \leq t \leq 10$ s of every run of each controller"),
}
# Plain-text captions (PNG Title chunks, results.md alt text): the same words without mathtext.
_PLAIN = {"$q_1(t)$": "q1(t)", "$q_d(t)$": "qd(t)", "$e_1(t) = y(t) = q_d - q_1$": "e1(t) = y(t) = qd - q1",
          r"$\tau(t) = v(t)$": "tau(t) = v(t)", r"$\hat{W}(t)$": "W_hat(t)", "($L$ lines)": "(L lines)",
          r"$\hat{\theta}(t)$": "theta_hat(t)", r"$\theta$": "theta", "$e_1$": "e1",
          r"$5 \leq t \leq 10$": "5 <= t <= 10"}
WINDOW_LABEL = "RMS window of Table 2 (5-10 s)"
_COLOURS = {"pid": "tab:red", "model_based": "tab:gray", "rac": "tab:blue", "nnc": "tab:green"}
_OTHER_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:orange")
_MARKERS = {"pid": "o", "model_based": "D", "rac": "s", "nnc": "^"}


def _colour(exp, ctl):
    others = [c for c in exp.controllers if c not in _COLOURS]
    return _COLOURS.get(ctl) or _OTHER_COLOURS[others.index(ctl) % len(_OTHER_COLOURS)]


def _math_title(ctl):
    return MATH_TITLES.get(ctl, experiment.title(ctl))
_DPI = 100
_LEGEND = dict(fontsize=8.5, framealpha=0.9)


def _plain(caption):
    for math_text, text in _PLAIN.items():
        caption = caption.replace(math_text, text)
    return caption


def _panel_order(exp):
    paper = tuple(c for c in PAPER_PANEL_ORDER if c in exp.results)
    return paper + tuple(c for c in exp.controllers if c not in paper)


def _figure(exp, name, n_panels, height_per_panel=2.0, sharex=True):
    from matplotlib.figure import Figure  # Agg through Figure.savefig; no pyplot, no global state
    fig = Figure(figsize=(9.5, 1.4 + height_per_panel * n_panels))
    axes = fig.subplots(n_panels, 1, sharex=sharex, squeeze=False)[:, 0]
    number, caption = _CAPTIONS[name]
    fig.suptitle(f"{number} (as in the paper): {caption}", fontsize=10)
    fig.text(0.5, 0.005, exp.provenance_short, ha="center", va="bottom", fontsize=8, style="italic")
    return fig, axes


def _shade_window(ax, label=True):
    ax.axvspan(*experiment.WINDOW, color="0.92", zorder=0, lw=0, label=WINDOW_LABEL if label else None)


def _outside_legend(ax, **kwargs):
    """The legend right of the axes, where it hides no curve."""
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **(_LEGEND | kwargs))


def _save(fig, path, exp):
    """PNG and SVG, deterministic: no matplotlib version, no date (svg.hashsalt is set by the caller);
    the PNG's Title and Description text chunks carry the caption and the plant's provenance."""
    number, caption = _CAPTIONS[Path(path).name]
    fig.tight_layout(rect=(0, 0.025, 1, 0.97))
    title = f"{number}: {_plain(caption)}"
    fig.savefig(path, dpi=_DPI, format="png",
                metadata={"Software": None, "Title": title, "Description": exp.provenance_short})
    fig.savefig(Path(path).with_suffix(".svg"), format="svg",
                metadata={"Creator": None, "Date": None, "Title": title, "Description": exp.provenance_short})


def _per_controller(exp, name, plot, ylabel):
    order = _panel_order(exp)
    fig, axes = _figure(exp, name, len(order))
    for k, (ax, ctl) in enumerate(zip(axes, order)):
        run = exp.best(ctl)
        _shade_window(ax)
        plot(ax, ctl, run)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{_math_title(ctl)}, run {run.index}", fontsize=9, loc="left")
        ax.grid(True, lw=0.4, alpha=0.6)
        _outside_legend(ax)
    axes[-1].set_xlabel("$t$ (s)")
    axes[-1].set_xlim(0, exp.config.timing.duration)
    return fig


def _fig5(exp, path):
    def plot(ax, ctl, run):
        log = run.log
        ax.plot(log["t"], log["qd"], color="k", lw=0.9, ls="--", label="$q_d$")
        ax.plot(log["t"], log["q"][:, 0], color=_colour(exp, ctl), lw=0.9, label="$q_1$")
    _save(_per_controller(exp, "fig5_position.png", plot, "angle (rad)"), path, exp)


def _fig6(exp, path):
    def plot(ax, ctl, run):
        ax.plot(run.log["t"], run.log["y"], color=_colour(exp, ctl), lw=0.8, label="$e_1$")
        ax.axhline(0, color="k", lw=0.5)
        ax.plot([], [], ls="none", label=f"$e_1$ RMS (5-10 s)\n= {run.e1_rms:.4f} rad")
    _save(_per_controller(exp, "fig6_error.png", plot, "$e_1$ (rad)"), path, exp)


def _fig7(exp, path):
    sat = exp.config.actuator.saturation

    def plot(ax, ctl, run):
        ax.plot(run.log["t"], run.log["tau"], color=_colour(exp, ctl), lw=0.5, label=r"$\tau$")
        ax.axhline(sat, color="k", lw=0.7, ls=":", label=rf"$\pm{sat:g}$ V output limit")
        ax.axhline(-sat, color="k", lw=0.7, ls=":")
        ax.set_ylim(-1.15 * sat, 1.15 * sat)
        ax.plot([], [], ls="none", label=rf"$\tau$ RMS (5-10 s)" f"\n= {run.tau_rms:.3f} V")
    _save(_per_controller(exp, "fig7_voltage.png", plot, r"$\tau$ (V)"), path, exp)


def _fig8(exp, path):
    fig, (ax,) = _figure(exp, "fig8_nnc_weights.png", 1, height_per_panel=4.5)
    _shade_window(ax)
    if "nnc" in exp.results:
        run = exp.best("nnc")
        w = run.log["adaptive"]
        for i in range(w.shape[1]):
            ax.plot(run.log["t"], w[:, i], lw=0.9, label=rf"$\hat{{w}}_{{{i + 1}}}$")
        ax.set_title(f"{MATH_TITLES['nnc']}, run {run.index} (V seed {run.v_seed})", fontsize=9, loc="left")
    _outside_legend(ax, ncol=1)
    ax.set_xlabel("$t$ (s)")
    ax.set_ylabel(r"$\hat{W}$ (V)")
    ax.set_xlim(0, exp.config.timing.duration)
    ax.grid(True, lw=0.4, alpha=0.6)
    _save(fig, path, exp)


_THETA_UNITS = (r"V s$^2$/rad", "V s/rad", "V s/rad", r"V s$^2$/m")


def _fig9(exp, path):
    fig, axes = _figure(exp, "fig9_rac_parameters.png", 4, height_per_panel=1.7)
    theta = exp.config.plant.theta
    if "rac" in exp.results:
        run = exp.best("rac")
        t, est = run.log["t"], run.log["adaptive"]
        from matplotlib.ticker import FormatStrFormatter
        for i, ax in enumerate(axes):
            ax.plot(t, est[:, i], color=_COLOURS["rac"], lw=1.0, label=rf"$\hat{{\theta}}_{{{i + 1}}}(t)$")
            ax.axhline(theta[i], color="k", lw=0.8, ls="--", label=rf"$\theta_{{{i + 1}}}$ = {theta[i]:g} (plant, fitted)")
            lo, hi = min(est[:, i].min(), theta[i]), max(est[:, i].max(), theta[i])
            pad = 0.08 * (hi - lo or 1.0)
            ax.set_ylim(lo - pad, hi + pad)
            span = float(np.ptp(est[:, i]))
            if span < 0.15 * (hi - lo):  # the estimate would look flat at the scale of theta: zoom on it
                inset = ax.inset_axes((0.30, 0.22, 0.40, 0.56))
                inset.plot(t, est[:, i], color=_COLOURS["rac"], lw=0.9)
                inset.set_xlim(0, exp.config.timing.duration)
                inset.tick_params(labelsize=7)
                inset.yaxis.set_major_formatter(FormatStrFormatter("%.1e"))
                inset.set_title(rf"$\hat{{\theta}}_{{{i + 1}}}(t)$ on its own scale", fontsize=7.5, pad=2)
                inset.grid(True, lw=0.3, alpha=0.6)
            ax.set_ylabel(rf"$\theta_{{{i + 1}}}$" f"\n({_THETA_UNITS[i]})", fontsize=9)
            _outside_legend(ax)
            ax.grid(True, lw=0.4, alpha=0.6)
        axes[0].set_title(f"{MATH_TITLES['rac']}, run {run.index}: without persistent excitation "
                          r"$\hat{\theta}$ need not converge to $\theta$; the paper claims only boundedness",
                          fontsize=9, loc="left")
    axes[-1].set_xlabel("$t$ (s)")
    axes[-1].set_xlim(0, exp.config.timing.duration)
    _save(fig, path, exp)


def _fig10(exp, path):
    fig, (ax,) = _figure(exp, "fig10_rms_per_run.png", 1, height_per_panel=4.5)
    runs = np.arange(1, exp.runs + 1)
    for ctl in _panel_order(exp):
        values = [r.e1_rms for r in exp.results[ctl]]
        ax.plot(runs, values, ls="none", marker=_MARKERS.get(ctl, "v"), color=_colour(exp, ctl), ms=7, label=_math_title(ctl))
        if ctl in experiment.PAPER_TABLE2:
            ax.axhline(experiment.PAPER_TABLE2[ctl][0], color=_colour(exp, ctl), lw=0.8, ls="--",
                       label=f"{experiment.title(ctl)}: the paper's best run")
    from matplotlib.ticker import FormatStrFormatter
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
    ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
    ax.set_xticks(runs)
    ax.set_xlim(0.5, exp.runs + 0.5)
    ax.set_xlabel("run")
    ax.set_ylabel(r"$e_1$ RMS over 5-10 s (rad)")
    _outside_legend(ax)
    ax.grid(True, which="both", lw=0.4, alpha=0.6)
    _save(fig, path, exp)


_WRITERS = dict(zip(experiment.FIGURES, (_fig5, _fig6, _fig7, _fig8, _fig9, _fig10)))


def write_figures(exp, out_dir):
    """The six figures as PNG and SVG; the paths written."""
    import matplotlib
    matplotlib.use("Agg")
    out_dir = Path(out_dir)
    paths = []
    with matplotlib.rc_context({"svg.hashsalt": "iwp", "svg.fonttype": "path", "path.simplify": True,
                                "font.size": 9}):
        for name, writer in _WRITERS.items():
            writer(exp, out_dir / name)
            paths += [out_dir / name, (out_dir / name).with_suffix(".svg")]
    return paths


