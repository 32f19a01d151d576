"""The simulator's default RK4 sub-step count is enough: measured against 40 sub-steps."""
import pytest

from codegen import run_protocol as runs
from simulation import accuracy, binding


@pytest.fixture(scope="module")
def lib(c_build):
    return binding.load("f64")


def test_default_substeps_track_forty_substeps(lib):
    """A third of simulation/accuracy.py's matrix (every config, controller and measurement, theta x
    0.8: the fastest plant); `python -m simulation.accuracy` measures all 72 cases."""
    d = accuracy.measure(runs.SUBSTEPS, lib, scales=(0.8,))
    assert d.cases == len(accuracy.CONFIGS) * len(binding.CONTROLLERS) * 2
    assert d.q1 < 1e-9, d            # the bound, far below one count (1.6e-3 rad)
    assert d.q2 < 1e-3 * d.count_q2, d


def test_the_measure_sees_a_coarser_integration(lib):
    """The comparison is not blind: the deviation is there and falls with more sub-steps."""
    coarse = accuracy.measure(1, lib, configs=("configs/paper.toml",), scales=(1.0,), controllers=("pid",))
    assert coarse.q1 > 0.0
    fine = accuracy.measure(4, lib, configs=("configs/paper.toml",), scales=(1.0,), controllers=("pid",))
    assert 0.0 < fine.q1 < coarse.q1 / 10
