"""The kit's example mains: one per controller and precision (examples/<prefix>_example.c).

Each is the shape of a firmware loop (setup, a timer tick reading the encoders, fault handling,
writing the voltage) closed on the generated plant, and reproduces run 1 of the experiment of
section 6 (simulation/experiment.py) for the config: the same plant, initial state, encoders with
run 1's phase offsets (codegen/run_protocol.py), the generated default parameters (the NNC's run 1 uses
the generated V), the same number of periods, RK4 sub-steps and RMS window. The experiment's
simulator (sim/iwp_sim.hpp) and the examples integrate with the same generated
iwp_plant_f64_rk4_period, so both see the same trajectory and print the same e1 RMS.

The lines between the "iwp-example-snippet" markers are the firmware part; the kit's README and
docs/c-api.md show them (tests/test_kit.py checks that they are copied exactly and
compile on their own).
"""
from . import backend as backends, run_protocol as runs

SNIPPET_BEGIN = "/* iwp-example-snippet: begin */\n"
SNIPPET_END = "/* iwp-example-snippet: end */\n"
README_EXAMPLE = ("rac", "f32")  # the example whose firmware part the READMEs show


def example_path(controller_name, precision_name, c_prefix="iwp_"):
    return f"examples/{c_prefix}{controller_name}_{precision_name}_example.c"


def _backend(spec):
    return {b.name: b for b in backends.BACKENDS}[spec["precision"]]


def controller_context(spec):
    """What an example needs to know of one controller in one precision, from its spec
    (codegen/spec.py): its names, real type and description."""
    return dict(prefix=spec["prefix"], upper=spec["macro_prefix"], real=spec["real"], precision=spec["precision"],
                title=spec["title"], equations=spec["equations"], zero=_backend(spec).literal(0.0))


def _c_double(value):
    text = repr(float(value))  # round-trips: the C compiler reads back the same double
    return text if any(ch in text for ch in ".en") else text + ".0"


def run_context(cfg, c_prefix="iwp_"):
    """Run 1 of the experiment for cfg, as C literals."""
    phases = runs.encoder_phases(1)[0]
    init, meas = cfg.initial, cfg.measurement
    channels = tuple(getattr(cfg, "channels", ("pendulum", "wheel")))
    counts = [getattr(meas, f"{c}_counts_per_rev") for c in channels]
    period = float(cfg.timing.period)
    rate = 1.0 / period
    return dict(
        theta=[_c_double(v) for v in cfg.plant.theta], gravity=_c_double(cfg.plant.gravity),
        coulomb=[_c_double(v) for v in cfg.plant.coulomb],
        period=_c_double(period), period_text=f"{period * 1e3:g} ms",
        rate=f"{rate / 1e3:g} kHz" if rate >= 1e3 else f"{rate:g} Hz",
        steps=cfg.timing.steps, substeps=runs.SUBSTEPS,
        x0=[_c_double(v) for v in (init.q1, init.q2, init.dq1, init.dq2)],
        channels=channels, counts=[_c_double(n) for n in counts], counts_text=[f"{n:g}" for n in counts],
        plant_prefix=c_prefix,
        phases=[_c_double(v) for v in phases],
        window=[_c_double(v) for v in runs.WINDOW], window_eps=_c_double(runs.WINDOW_EPS),
        window_text=f"{runs.WINDOW[0]:g}-{runs.WINDOW[1]:g} s", plant_name=cfg.plant.name)


def example_files(cfg, specs, c_prefix="iwp_"):
    run = run_context(cfg, c_prefix)
    return [(example_path(s["controller"], s["precision"], c_prefix),
             _backend(s).render("kit/example.c.j2", c=controller_context(s), run=run,
                                regenerate=s["config"]["regenerate"])) for s in specs]


def snippet(example_text):
    """The firmware part of an example (between the markers, without them)."""
    head, sep, rest = example_text.partition(SNIPPET_BEGIN)
    body, sep2, _ = rest.partition(SNIPPET_END)
    if not sep or not sep2:
        raise ValueError("example without its snippet markers")
    return body
