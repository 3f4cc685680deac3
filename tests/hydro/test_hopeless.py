"""A hopeless hydro solve fails in seconds (issue 34, item 8): `steady_state` refuses, before
any step, a W whose barometric density exp(-W/T0) the grid cannot resolve
(hydro.steady.unresolved_power above MAX_UNRESOLVED_POWER), and every case that converges
(tests/hydro/test_steady.py, the default grids at the paper's W0 = 2) passes that check."""

import time

import numpy as np
import pytest

from grainflow.errors import GrainflowInputError
from grainflow.experiments.convection import default_hydro_shape
from grainflow.grids import sample_potential
from grainflow.hydro import steady_state
from grainflow.hydro.steady import MAX_UNRESOLVED_POWER, unresolved_power
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.periodic import two_mode_potential

MODEL = DeltaModel(0.85, 0.1643, 0.028)
T0 = MODEL.steady_temperature
BOX = (120.0, 30.0)


def share(w0, shape, box=BOX):
    return unresolved_power(sample_potential(two_mode_potential(box, w0), box, shape), T0)[0]


def test_the_hopeless_solve_fails_in_seconds_and_says_what_would_help():
    """`grainflow hydro --nx 16 --ny 8 --w0 5` stalled for ~3 min before the continuation's
    progress test stopped it; now it is refused at once (measured 0.01 s past the imports)."""
    from typer.testing import CliRunner

    from grainflow.cli import app
    runner = CliRunner()
    runner.invoke(app, ["hydro", "--help"])  # the imports, outside the clock
    start = time.perf_counter()
    r = runner.invoke(app, ["hydro", "--nx", "16", "--ny", "8", "--w0", "5"])
    seconds = time.perf_counter() - start
    assert seconds < 5.0, seconds
    assert r.exit_code == 2, r.output
    message = " ".join(r.output.split())
    for words in ("too strong for the 16 x 8 grid", "mostly along y", "more grid points",
                  "shape = (16, 16) resolves this density", "W0 -> 0.75 W0"):
        assert words in message, (words, message)


def test_steady_state_refuses_before_any_step():
    start = time.perf_counter()
    with pytest.raises(GrainflowInputError, match="too strong for the 16 x 8 grid") as info:
        steady_state(two_mode_potential(BOX, 5.0), BOX, MODEL, n0=0.028, shape=(16, 8), method="march")
    assert time.perf_counter() - start < 2.0
    assert "0.15 of its power" in str(info.value)
    # an array W (no callable to resample): the same refusal, without a grid to suggest
    W = sample_potential(two_mode_potential(BOX, 4.0), BOX, (16, 8))
    with pytest.raises(GrainflowInputError, match="more grid points, or a weaker W"):
        steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8))


@pytest.mark.parametrize(("w0", "shape", "box"), [
    # tests/hydro/test_steady.py's converging solves
    (0.05, (32, 8), BOX), (0.2, (32, 8), BOX), (0.2, (16, 16), (30.0, 30.0)), (0.5, (64, 32), BOX),
    (2.0, (16, 8), BOX), (1.0, (16, 8), BOX), (0.3, (16, 8), BOX), (2.0, (96, 24), BOX), (2.6, (64, 16), BOX),
    # measured to converge on the coarsest grid (120 x 30, 16 x 8): 1.6 - 19 s, 223 s at 3.5
    (1.5, (16, 8), BOX), (2.6, (16, 8), BOX), (3.0, (16, 8), BOX), (3.5, (16, 8), BOX),
    # the CLI's default grid at the paper's W0
    (2.0, (64, 16), BOX),
])
def test_every_converging_case_passes_the_check(w0, shape, box):
    assert share(w0, shape, box) <= MAX_UNRESOLVED_POWER


@pytest.mark.parametrize("aspect", [1.0, 1.6, 2.0, 3.0, 4.0, 0.25])
@pytest.mark.parametrize("ly", [30.0, 60.0, 120.0, 240.0, 480.0])
def test_the_default_grids_at_the_papers_w0_pass_with_a_wide_margin(aspect, ly):
    """Fig. 1's hydro column and Fig. K's boxes (`default_hydro_shape`: 16 points across the
    shorter side): the two-mode W has one wavelength per box, so the share depends on the
    points per side only: 1.2e-6 at W0 = 2, 1e-3 even at W0 = 5."""
    box = (aspect * ly, ly)
    shape = default_hydro_shape(box)
    assert share(2.0, shape, box) < 1e-5
    assert share(5.0, shape, box) < 2e-3


def test_the_threshold_lies_between_the_measured_successes_and_failures():
    # 16 x 8: W0 = 3.5 converges (223 s), W0 = 4 stalls (after 276 s), W0 = 5 stalls (~3 min)
    assert share(3.5, (16, 8)) < MAX_UNRESOLVED_POWER < share(4.0, (16, 8)) < share(5.0, (16, 8))


def test_the_share_of_the_unresolved_power():
    shape = (16, 8)
    assert unresolved_power(np.zeros(shape), 1.0) == (0.0, 0.0, 0.0)
    # a weak single mode along x: the power is on kx = 1 (and its harmonics, ~ (W0/2T)^2 each)
    x = np.arange(16)[:, None] * np.ones(8)[None, :]
    total, along_x, along_y = unresolved_power(1e-3 * np.cos(2 * np.pi * x / 16), 1.0)
    assert total < 1e-12 and along_x < 1e-12 and along_y < 1e-20
    # the two-mode W: separable, so each direction's share is that of exp(a cos) on its own
    # points; with 8 points along y the modes |ky| >= 3 are dropped
    total, along_x, along_y = unresolved_power(sample_potential(two_mode_potential(BOX, 5.0), BOX, shape), T0)
    assert along_y > 100 * along_x and total == pytest.approx(along_x + along_y, rel=0.05)
    # the share grows with W (the refusal's "at most lam times this W" rests on it)
    shares = [share(w0, shape) for w0 in np.linspace(0.5, 6.0, 23)]
    assert all(a < b for a, b in zip(shares, shares[1:], strict=False))
