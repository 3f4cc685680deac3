"""The homogeneous driven gas in MD (experiments.homogeneous): its velocity distribution and the
free-streaming response of a measured F (issue 35)."""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from grainflow.cli import app
from grainflow.errors import GrainflowInputError
from grainflow.experiments.homogeneous import free_streaming_moments, velocity_distribution


def _sonine_samples(dim, a2, size, rng):
    """Reduced squared speeds c^2 of the first-Sonine F = F_M (1 + a2 S2), by rejection from the
    Maxwellian's Gamma(D/2) law (the acceptance 1 + a2 S2 is bounded on c^2 < 12, beyond which
    the Maxwellian has 1e-5 of its weight)."""
    x = rng.gamma(dim / 2, size=size)
    S2 = x * x / 2 - (dim + 2) / 2 * x + dim * (dim + 2) / 8
    weight = np.clip(1 + a2 * S2, 0, None)
    keep = rng.random(size) * weight.max() < weight
    return x[keep]


@pytest.mark.parametrize("dim", [2, 3])
def test_free_streaming_moments_of_known_distributions(dim):
    rng = np.random.default_rng(11)
    maxwell = free_streaming_moments(rng.gamma(dim / 2, size=2_000_000), dim)
    assert maxwell["n1_free_streaming"] == pytest.approx(-1.0, abs=0.01)
    assert abs(maxwell["T1_free_streaming"]) < 0.01
    a2 = -0.08
    c2 = _sonine_samples(dim, a2, 4_000_000, rng)
    sonine = free_streaming_moments(c2, dim)
    # the first-Sonine F's exact limit (kinetics.response): n1/n0 = -(1 + a2) W/T, T1 = a2 W
    assert sonine["T1_free_streaming"] == pytest.approx(a2, abs=0.012)
    assert sonine["distribution_at_rest"] == pytest.approx(1 + a2 * dim * (dim + 2) / 8, abs=0.015)


def test_velocity_distribution_of_a_small_md_gas_is_reproducible():
    kwargs = dict(density=0.05, seeds=[3, 4], equilibrate=50.0, duration=100.0, interval=5.0)
    a = velocity_distribution((30.0, 30.0), **kwargs)
    b = velocity_distribution((30.0, 30.0), **kwargs)
    assert a == b  # a seed reproduces its run bit for bit
    assert a["n_particles"] == 45 and a["dim"] == 2 and len(a["rows"]) == 2
    assert all(r["samples"] == 45 * 20 for r in a["rows"])
    assert a["temperature"] == pytest.approx(1.0, abs=0.15) and abs(a["a2"]) < 0.3
    assert a["T1_free_streaming"] == pytest.approx(-1 - a["n1_free_streaming"], abs=1e-12)
    assert math.isfinite(a["a3_err"]) and a["a2_theory"] == pytest.approx(-0.0528, abs=1e-3)


@pytest.mark.parametrize("kwargs, match", [
    ({"seeds": [1]}, "at least two"),
    ({"duration": 1.0, "interval": 5.0}, "shorter than one interval"),
    ({"equilibrate": -1.0}, "equilibrate"),
    ({"density": -0.1}, "density"),
])
def test_velocity_distribution_refuses_bad_input(kwargs, match):
    options = dict(density=0.05, seeds=[1, 2], duration=10.0) | kwargs
    with pytest.raises(GrainflowInputError, match=match):
        velocity_distribution((30.0, 30.0), **options)


def test_the_distribution_command():
    import json

    result = CliRunner().invoke(app, ["distribution", "--box", "30", "30", "--density", "0.05", "--seeds", "2",
                                      "--duration", "50", "--equilibrate", "20", "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert d["lengths"] == [30.0, 30.0] and d["seeds"] == [0, 1] and "a3" in d
    bad = CliRunner().invoke(app, ["distribution", "--dim", "3", "--box", "30", "30"])
    assert bad.exit_code == 2 and "3 lengths" in bad.output
