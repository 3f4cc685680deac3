"""The quiescent-state test of Eq. (stat3) on the paper's examples."""

import numpy as np
import pytest

from grainflow.errors import GrainflowInputError
from grainflow.grids import mesh
from grainflow.theory.periodic import two_mode_potential
from grainflow.theory.quiescent import CASE_ANY, CASE_GENERIC, CASE_POSSIBLE, assess


def bounded_grid(n=101, dim=2):
    x = np.linspace(-5.0, 5.0, n)
    return np.meshgrid(*([x] * dim), indexing="ij"), x[1] - x[0]


def two_mode_grid(lx, ly, shape=(64, 32)):
    return two_mode_potential((lx, ly))(*mesh((lx, ly), shape)), (lx / shape[0], ly / shape[1])


def test_gravity_admits_a_quiescent_state():
    (X, Y), h = bounded_grid()
    v = assess(3.0 * Y + 0.5 * X, h, periodic=False)  # a tilted uniform field
    assert v.possible and v.case == CASE_POSSIBLE
    assert v.level_set_spread < 1e-9 and v.collinearity_defect < 1e-9
    # With gravity along a wall the insulated box keeps rho = rho(y): no flow source.
    assert assess(3.0 * Y, h, periodic=False, xi=2.0).linear_flow_source < 1e-12
    # Tilted, the insulating walls themselves break the symmetry (bounded-box physics).
    assert assess(3.0 * Y + 0.5 * X, h, periodic=False, xi=2.0).linear_flow_source > 1e-3


@pytest.mark.parametrize("dim", [2, 3])
def test_isotropic_harmonic_well_admits_a_quiescent_state(dim):
    X, h = bounded_grid(n=101 if dim == 2 else 41, dim=dim)
    W = 0.7 * sum(c**2 for c in X)
    v = assess(W, h, periodic=False)
    assert v.possible, v
    assert v.level_set_spread < 1e-8


def test_anisotropic_harmonic_well_excludes_generic_models():
    (X, Y), h = bounded_grid()
    v = assess(X**2 + 3.0 * Y**2, h, periodic=False, xi=1.0)
    assert not v.possible and v.case == CASE_GENERIC
    assert v.level_set_spread > 0.1           # |grad W|^2 varies along ellipses ...
    assert v.collinearity_defect < 1e-9        # ... but lap W is constant: points on a line


def test_two_mode_rectangle_excludes_every_model():
    W, h = two_mode_grid(120.0, 30.0)
    v = assess(W, h, xi=3.0)
    assert not v.possible and v.any_model_excluded and v.case == CASE_ANY
    assert v.collinearity_defect > 0.1
    assert v.linear_flow_source > 1e-2


def test_two_mode_square_is_too_symmetric_at_linear_order():
    W, h = two_mode_grid(30.0, 30.0, (48, 48))
    v = assess(W, h, xi=3.0)
    assert not v.possible and v.case == CASE_GENERIC
    assert v.level_set_spread > 0.1
    assert v.collinearity_defect < 1e-8       # lap W = -(2 pi/L)^2 W: constant on level sets
    assert v.linear_flow_source < 1e-12        # no O(W^2) flow: Fig. C's weakest flow


def test_isotropic_gaussian_well_on_a_periodic_box():
    L, n = 40.0, 128
    X, Y = mesh((L, L), (n, n))
    r2 = (X - L / 2) ** 2 + (Y - L / 2) ** 2
    assert assess(-np.exp(-r2 / 4), L / n).possible
    assert not assess(-np.exp(-((X - L / 2) ** 2 + 2 * (Y - L / 2) ** 2) / 4), L / n).possible


def test_constant_potential_is_trivially_quiescent():
    v = assess(np.ones((16, 16)), 1.0, xi=1.0)
    assert v.possible and v.level_set_spread == 0.0


def test_verdict_is_scale_free():
    W, h = two_mode_grid(120.0, 30.0)
    a = assess(W, h, xi=3.0)
    b = assess(7.0 * W + 2.0, tuple(3.0 * s for s in h), xi=9.0)  # same shape: W scaled, lengths x3
    assert b.level_set_spread == pytest.approx(a.level_set_spread, rel=1e-9)
    assert b.collinearity_defect == pytest.approx(a.collinearity_defect, rel=1e-9)
    assert b.linear_flow_source == pytest.approx(a.linear_flow_source, rel=1e-9)


@pytest.mark.parametrize("args,match", [
    ((np.zeros(10), 1.0), "2 or 3-dimensional"),
    ((np.full((8, 8), np.inf), 1.0), "non-finite"),
    ((np.zeros((8, 8)), -1.0), "spacing"),
    ((np.zeros((8, 8)), (1.0, 1.0, 1.0)), "spacing has 3 entries"),
])
def test_bad_input(args, match):
    with pytest.raises(GrainflowInputError, match=match):
        assess(*args)
