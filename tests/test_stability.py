"""The stability-condition table and the refusal of configs that break it."""
import math
from pathlib import Path

import pytest

from codegen import config
from codegen import stability


def _load(repo, name):
    return config.load_config(repo / "configs" / name)


def _by_equation(cfg):
    return {c.equation: c for c in stability.conditions(cfg)}


def test_paper_config_holds_every_condition(repo):
    cfg = _load(repo, "paper.toml")
    rows = _by_equation(cfg)
    assert all(c.holds for c in rows.values())
    # Numbers worked by hand from the bounds (theta1 = 0.377, kp = 10, kd = 3, alpha = 2).
    assert rows["(46)"].bound == pytest.approx(math.sqrt(10 / 0.377), rel=1e-12)
    assert rows["(50)/(66)"].bound == pytest.approx(30 / (3.77 + 2.25), rel=1e-12)
    assert rows["(49)/(50)"].bound == pytest.approx(3 / 0.377, rel=1e-12)
    assert rows["(48)"].bound == pytest.approx(0.05 + 0.1 / 4, rel=1e-12)
    assert stability.require_stable(cfg)


def test_spong_2001_is_refused_naming_the_violated_condition(repo):
    cfg = _load(repo, "spong-2001.toml")
    with pytest.raises(stability.StabilityError) as info:
        stability.require_stable(cfg)
    message = str(info.value)
    assert "spong-2001.toml" in message
    assert "(50)/(66)" in message and "alpha = 2 must be < 1.34348" in message
    assert "theta1 = 2.008" in message and "--allow-unstable" in message
    assert "(46)" not in message  # sqrt(kp/theta1) = 2.23 still holds
    assert {c.equation for c in info.value.violated} == {"(50)/(66)", "(49)/(50)"}


def test_explicit_override_lets_an_unstable_config_through(repo):
    cfg = _load(repo, "spong-2001.toml")
    rows = stability.require_stable(cfg, allow_unstable=True)
    assert any(not c.holds for c in rows)


def test_table_lists_equation_bound_value_margin_and_verdict(repo):
    table = stability.table_markdown(_load(repo, "spong-2001.toml"))
    assert "| equation | controllers | condition | value | bound | margin | holds |" in table
    assert "| (50)/(66) |" in table and "< 1.34348 | -48.9% | **NO** |" in table
    assert "configs/spong-2001.toml" in table and "LOW confidence" in table


def test_nnc_robust_gain_condition_48_is_checked(repo):
    text = (repo / "configs" / "paper.toml").read_text().replace("delta = 0.1", "delta = 0.06")
    cfg = config.load_config_text(text, "low-delta.toml")
    violated = stability.violated(cfg)
    assert [c.equation for c in violated] == ["(48)"]
    assert "delta = 0.06 must be > 0.075" in str(stability.StabilityError(cfg.source, violated))


def test_alpha_on_the_bound_is_refused(repo):
    """The conditions are strict: alpha equal to the bound is not enough."""
    bound = _by_equation(_load(repo, "paper.toml"))["(46)"].bound  # sqrt(kp/theta1), not alpha's
    assert bound == pytest.approx(math.sqrt(10 / 0.377), rel=1e-12)
    text = (repo / "configs" / "paper.toml").read_text().replace("alpha = 2.0", f"alpha = {bound!r}")
    cfg = config.load_config_text(text, "edge.toml")
    row = _by_equation(cfg)["(46)"]
    assert row.value == row.bound == bound
    assert not row.holds and "(46)" in {c.equation for c in stability.violated(cfg)}
    below = math.nextafter(bound, 0.0)
    cfg = config.load_config_text(text.replace(f"alpha = {bound!r}", f"alpha = {below!r}"), "below.toml")
    assert _by_equation(cfg)["(46)"].holds


def test_sign_argument_y_is_flagged_in_the_table(repo):
    text = (repo / "configs" / "paper.toml").read_text().replace('sign_argument = "s"', 'sign_argument = "y"')
    cfg = config.load_config_text(text, "sgn-y.toml")
    assert "not covered" in stability.table_markdown(cfg)


def test_trajectory_condition_9_refuses_an_offset_off_the_vertical(repo):
    """qd = a sin(w t) + b with b not a multiple of pi: int sin(qd) grows without bound, and with it
    eta2 of (35), i.e. the wheel speed (the wheel has no net damping under exact compensation)."""
    text = (repo / "configs" / "paper.toml").read_text().replace("offset = 3.141592653589793", "offset = 3.0")
    cfg = config.load_config_text(text, "tilted.toml")
    (bad,) = stability.violated(cfg)
    assert bad.equation == "(9)"
    assert bad.value == pytest.approx(abs(math.sin(3.0)) * 0.98443593, rel=1e-6)  # |sin b| J0(0.25)
    assert "drifts by" in str(stability.StabilityError(cfg.source, [bad]))


@pytest.mark.parametrize("offset", [0.0, math.pi, 2 * math.pi])
def test_trajectory_condition_9_holds_about_either_vertical(repo, offset):
    text = (repo / "configs" / "paper.toml").read_text().replace("offset = 3.141592653589793", f"offset = {offset!r}")
    cfg = config.load_config_text(text, "vertical.toml")
    assert "(9)" not in {c.equation for c in stability.violated(cfg)}


def test_every_row_of_the_markdown_table_has_the_header_s_cells():
    """A '|' inside a cell (once: |mean sin(qd)|) splits it and shifts the columns."""
    for name in ("paper.toml", "spong-2001.toml", "heavy-wheel.toml"):
        cfg = config.load_config(Path(__file__).resolve().parents[1] / "configs" / name)
        rows = [line for line in stability.table_markdown(cfg).splitlines() if line.startswith("|")]
        widths = {len(row.replace("\\|", "").split("|")) for row in rows}
        assert len(rows) > 3 and len(widths) == 1, (name, widths)
