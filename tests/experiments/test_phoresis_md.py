"""Self-phoresis in MD (grainflow.phoresis_md): the held intruder's bookkeeping, the null
tests (no potential, an isotropic one, the Janus force off its axis), the record's
contract and the CLI."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from grainflow.cli import app
from grainflow.errors import GrainflowInputError
from grainflow.experiments.phoresis import cell_potential, measure, taper_to_zero
from grainflow.md import MDConfig, Simulation
from grainflow.potentials import isotropic as isotropic_potential
from grainflow.potentials import janus as janus_potential
from grainflow.potentials import no_potential as zero_potential

SMALL = dict(radius=3.0, box=14.0, alpha=0.85, delta=0.1643, density=0.1)


def within(value, err, sigmas=4.0):
    return abs(value) <= sigmas * err


def test_the_held_intruder_takes_what_the_gas_loses():
    """Newton's third law, exactly: the gas momentum changes by minus the contact impulses
    plus the potential's reaction, with the Janus potential switched on."""
    L, R = 14.0, 3.0
    values = cell_potential(janus_potential(2.0, 1.0, R), lengths=(L, L, L), centre=[L / 2] * 3, radius=R)
    cfg = MDConfig(n_particles=200, lengths=(L, L, L), potential=values,
                   obstacle={"centre": [L / 2] * 3, "radius": R, "rule": "bounce_back"})
    sim = Simulation(cfg, 5)
    p0 = sim.momentum()
    sim.run(200.0, progress=False)
    ob = sim.obstacle()
    np.testing.assert_allclose(sim.momentum() - p0, -(ob["contact_impulse"] + ob["potential_impulse"]), atol=1e-9)
    assert np.abs(ob["potential_impulse"]).max() > 1.0 and ob["hits"] > 100
    # no grain inside the intruder
    st = sim.state()
    d = np.stack([st[a] - L / 2 for a in "xyz"], axis=1)
    d -= L * np.round(d / L)
    assert np.min(np.linalg.norm(d, axis=1)) >= R * (1 - 1e-9)


def test_without_a_potential_the_intruder_does_not_move():
    m = measure(zero_potential(), **SMALL, realisations=2, duration=1500.0, equilibrate=200.0, seed=3, workers=2,
                description="none")
    for k in range(3):
        assert within(m.velocity[k], m.velocity_err[k]), (m.velocity, m.velocity_err)
        assert within(m.force[k], m.force_err[k]), (m.force, m.force_err)
    assert abs(m.temperature - m.temperature_theory) < 0.05
    assert m.fields["n"].dims == ("r", "theta") and np.isfinite(m.fields["n"].values).any()


def test_the_record_has_the_documented_keys():
    m = measure(janus_potential(1.0, 1.0, 3.0), **SMALL, realisations=1, duration=300.0, equilibrate=50.0,
                blocks=2, seed=1, workers=1, description="janus")
    d = m.to_dict()
    for key in ("force", "force_err", "torque", "torque_err", "velocity", "velocity_err", "velocity_theory"):
        assert isinstance(d[key], list) and len(d[key]) == 3, key
    assert d["xi"] > 0 and d["knudsen"] == pytest.approx(d["mean_free_path"] / 3.0)
    assert d["velocity_theory"][2] > 0 and abs(d["velocity_theory"][0]) < 1e-4 * d["velocity_theory"][2]  # along +z
    for key in ("velocity_theory_unbounded", "velocity_fields", "velocity_fields_err", "gas"):
        assert key in d, key
    assert d["gas"] == "enskog" and d["velocity_theory_unbounded"][2] > d["velocity_theory"][2] > 0
    json.dumps(d, allow_nan=False)


@pytest.mark.parametrize("kwargs,match", [
    (dict(boundary="rough"), "boundary"),
    (dict(box=(14.0, 14.0)), "box"),
    (dict(radius=7.0), "fit"),
    (dict(realisations=0), "realisations"),
    (dict(density=-1.0), "density"),
])
def test_bad_arguments_are_refused_before_any_md(kwargs, match):
    args = dict(SMALL, realisations=1, duration=10.0)
    args.update(kwargs)
    with pytest.raises(GrainflowInputError, match=match):
        measure(janus_potential(), **args)


def test_cli_phoresis_md_json():
    out = CliRunner().invoke(app, ["phoresis", "md", "--potential", "none", "--radius", "3", "--box", "14",
                                   "--density", "0.1", "--realisations", "1", "--duration", "200",
                                   "--equilibrate", "20", "--workers", "1", "--json"])
    assert out.exit_code == 0, out.output
    d = json.loads(out.stdout)
    assert d["boundary"] == "no-slip" and len(d["velocity"]) == 3 and d["potential"] == "none"
    bad = CliRunner().invoke(app, ["phoresis", "md", "--potential", "sphere", "--json"])
    assert bad.exit_code == 2 and "--potential" in bad.stderr


@pytest.mark.slow
@pytest.mark.parametrize("boundary", ["no-slip", "slip"])
def test_null_tests_isotropic_potential_and_janus_off_axis(boundary):
    """An isotropic W(r) gives no velocity; the Janus intruder none perpendicular to its axis."""
    iso = measure(isotropic_potential(3.0, 3.0), **SMALL, boundary=boundary, realisations=4, duration=1e4,
                  seed=7, workers=2)
    for k in range(3):
        assert within(iso.velocity[k], iso.velocity_err[k]), (iso.velocity, iso.velocity_err)
    jan = measure(janus_potential(3.0, 1.0, 3.0), **SMALL, boundary=boundary, realisations=4, duration=1e4,
                  seed=8, workers=2)
    for k in (0, 1):
        assert within(jan.velocity[k], jan.velocity_err[k]), (jan.velocity, jan.velocity_err)
        assert math.isfinite(jan.torque_err[2]) and jan.torque_err[2] > 0
        assert within(jan.torque[2], jan.torque_err[2]), (jan.torque, jan.torque_err)


def test_the_taper_makes_w_periodic_and_the_theory_sees_it_too():
    """W is cut off smoothly before the box faces (a W that jumps across the periodic faces
    is a second, spurious source), and the record says where."""
    W = taper_to_zero(janus_potential(3.0, 1.0, 3.0), inner=4.5, outer=6.0)
    r = np.array([3.0, 4.5, 5.25, 6.0, 7.0])
    values = W(r, 0.0 * r, 0.0 * r)
    raw = janus_potential(3.0, 1.0, 3.0)(r, 0.0 * r, 0.0 * r)
    assert values[0] == raw[0] and values[1] == raw[1] and values[3] == 0.0 and values[4] == 0.0
    assert values[2] == pytest.approx(0.5 * raw[2])
    L = 14.0
    cells = cell_potential(W, lengths=(L, L, L), centre=[L / 2] * 3, radius=3.0)
    for axis in range(3):  # zero on every face: continuous across the periodic boundary
        assert np.all(np.take(cells, 0, axis=axis) == 0.0) and np.all(np.take(cells, -1, axis=axis) == 0.0)
    with pytest.raises(GrainflowInputError, match="taper"):
        measure(janus_potential(), **SMALL, realisations=1, duration=10.0, taper=(2.0, 6.0))


@pytest.mark.slow
def test_in_equilibrium_no_potential_moves_the_intruder():
    """The equilibrium control: elastic grains without injection (alpha = 1, delta = 0) obey
    detailed balance, so no W moves the held intruder's gas; predict says 0 exactly."""
    from grainflow.potentials import dipole as dipole_potential

    m = measure(dipole_potential(2.0, 3.0), **dict(SMALL, alpha=1.0, delta=0.0), realisations=4, duration=2e4,
                equilibrate=300.0, seed=21, workers=2)
    assert m.xi is None  # no screened response in an equilibrium gas
    for k in range(3):
        assert within(m.velocity[k], m.velocity_err[k]), (m.velocity, m.velocity_err)
    assert abs(m.temperature - 1.0) < 0.05
