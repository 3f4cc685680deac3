"""The Rust cell grid seen from Python (grainflow._core via grainflow.md)."""

import numpy as np
import pytest

from grainflow import _core
from grainflow.errors import GrainflowInputError
from grainflow.md import CellGrid, discretise_potential
from grainflow.theory.periodic import two_mode_potential


def test_grid_shape_and_centres_follow_conventions():
    g = CellGrid(120.0, 30.0)
    assert g.shape == (120, 30)
    xc, yc = g.centres()
    assert xc[0] == 0.5 and xc[-1] == 119.5 and yc.shape == (30,)
    assert CellGrid(12.0, 6.0, cell_size=1.5).shape == (8, 4)


@pytest.mark.parametrize("kwargs,match", [
    (dict(lx=10.0, ly=6.0, cell_size=1.5), "does not divide lx"),
    (dict(lx=10.0, ly=6.0, cell_size=0.5), "smaller than the particle diameter"),
    (dict(lx=0.0, ly=6.0), "lx must be finite and positive"),
])
def test_bad_grids_are_rejected(kwargs, match):
    with pytest.raises(GrainflowInputError, match=match):
        CellGrid(**kwargs)


def test_two_mode_potential_sampled_at_cell_centres_and_steps():
    g = CellGrid(40.0, 10.0, cell_size=2.0)
    values = discretise_potential(two_mode_potential((40.0, 10.0), 2.0), g)
    assert values.shape == (20, 5)
    assert values[3, 1] == pytest.approx(-2.0 * (np.cos(2 * np.pi * 7 / 40) + np.cos(2 * np.pi * 3 / 10)))
    east, north = g.steps(values)
    assert np.allclose(east, np.roll(values, -1, axis=0) - values)
    assert np.allclose(north, np.roll(values, -1, axis=1) - values)
    # going once around the periodic box the steps add up to zero
    assert np.allclose(east.sum(axis=0), 0.0) and np.allclose(north.sum(axis=1), 0.0)


def test_bad_cell_values_are_rejected():
    g = CellGrid(4.0, 4.0)
    with pytest.raises(GrainflowInputError, match="shape"):
        discretise_potential(np.zeros((4, 3)), g)
    bad = np.zeros((4, 4))
    bad[1, 2] = np.nan
    with pytest.raises(GrainflowInputError, match="non-finite"):
        discretise_potential(bad, g)


@pytest.mark.parametrize("vn,du", [(2.0, 1.5), (-1.3, -0.4), (0.1, -3.0)])
def test_crossing_conserves_energy(vn, du):
    crossed, v = _core.cross_step(vn, du, 1.0)
    assert crossed and np.sign(v) == np.sign(vn)
    assert 0.5 * v * v + du == pytest.approx(0.5 * vn * vn, rel=1e-14)


def test_insufficient_energy_reflects():
    assert _core.cross_step(1.0, 0.5000001, 1.0) == (False, -1.0)
    with pytest.raises(ValueError, match="mass"):
        _core.cross_step(1.0, 0.1, 0.0)
