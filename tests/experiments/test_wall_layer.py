"""The wall layer around the held intruder (issue 36): the engine's sums turned into the force
balance, the fields and the stresses on the control spheres; the diffuse wall; their checks."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from grainflow.cli import app
from grainflow.errors import GrainflowInputError
from grainflow.experiments.phoresis import (
    default_wall_layer,
    heat_flux_sign,
    measure,
    wall_layer_of_store,
)
from grainflow.md import MDConfig, Simulation
from grainflow.potentials import dipole as dipole_potential

SMALL = dict(radius=3.0, box=14.0, alpha=0.85, delta=0.1643, density=0.1)


@pytest.fixture(scope="module")
def dipole_run(tmp_path_factory):
    """A short dipole measurement with the default wall layer, kept in a store."""
    store = tmp_path_factory.mktemp("wall_layer") / "md"
    m = measure(dipole_potential(2.0, 3.0), **SMALL, realisations=2, duration=1200.0, equilibrate=100.0, blocks=4,
                seed=11, workers=2, store=store, description="dipole")
    return m, store.parent


def test_the_force_balance_closes_at_every_control_sphere(dipole_run):
    """F = -oint P.n dS + int_{r > r_c} n grad W dV at every r_c, exactly up to the momentum held
    inside (a few grains' worth over the run), while each term is far larger than F."""
    m, _ = dipole_run
    layer = m.wall_layer
    assert layer is not None and len(layer.balance) == len(layer.radii) + 1
    scale = max(abs(b["reaction_beyond"]) for b in layer.balance)
    assert scale > 1.0  # the dipole's first-order hydrostatic push: large against F
    for b in layer.balance:
        assert abs(b["closure"]) < 0.02 * scale, b
        assert abs(b["total"] - layer.force_axis) <= 3 * b["total_err"] + 1e-3 * scale, b
    # at the wall all of the outflow is the contacts; outside, collisions carry part of it
    assert layer.balance[0]["flux_collisional"] == 0.0
    assert abs(layer.balance[3]["flux_collisional"]) > 0.05 * abs(layer.balance[3]["flux_kinetic"])
    # the bins' split of the flow into P_rr and P_rtheta adds up to the exact axis total, to the bins' width
    for b in layer.balance[1:]:
        split = b["flux_normal"] + b["flux_tangential"]
        exact = b["flux_kinetic"] + b["flux_collisional"]
        assert abs(split - exact) < 0.05 * abs(exact) + 0.05, b
    # the record's force is the obstacle's own measured force
    assert abs(layer.force_axis - m.force[2]) < 1e-9 * max(1.0, abs(m.force[2]))


def test_the_fields_are_the_gas_at_the_wall(dipole_run):
    """The wall layer's density and temperature are the gas's: n follows the dipole's Boltzmann
    factor at the wall (dense at the attractive pole), T is the bulk's within a few per cent, the
    kinetic pressure at the wall is n T and the wall's own pressure agrees with the flux through
    the first sphere."""
    m, _ = dipole_run
    f, s = m.wall_layer.fields, m.wall_layer.surfaces
    n = f["n"].values
    assert n[0, -1] > 2 * n[0, 0]  # W = +2 e^{-1} cos(theta): repelled at theta = 0
    T = f["T"].values[:4]
    assert np.nanmax(np.abs(T / m.temperature - 1)) < 0.15
    p = f["P_rr_kinetic"].values[0] / (n[0] * f["T"].values[0])
    assert np.all(np.abs(p - 1) < 0.2)
    # the mean normal stress on the first sphere (sigma/4 out) is the wall's, to a few per cent
    band = np.sin(s["theta"].values)
    wall = np.sum(s["wall_pressure"].values * band)
    first = np.sum((s["P_rr_kinetic"].values[0] + s["P_rr_collisional"].values[0]) * band)
    assert abs(first / wall - 1) < 0.05


def test_test_a_reports_the_heat_flux_against_the_temperature_gradient(dipole_run):
    m, store = dipole_run
    sign = m.heat_flux_sign
    assert sign is not None and sign["shells"]
    for shell in sign["shells"]:
        assert np.isfinite(shell["projection"]) and shell["projection_err"] > 0
    again = heat_flux_sign(m.wall_layer.fields, within=sign["within"])
    assert again == sign
    layer, sign2 = wall_layer_of_store(store, within=1.0)
    assert layer.balance == m.wall_layer.balance  # the store's realisations are the measurement's
    assert all(s["r"] - 3.0 <= 1.0 for s in sign2["shells"])


def test_cli_wall_layer(dipole_run):
    _, folder = dipole_run
    res = CliRunner().invoke(app, ["phoresis", "wall-layer", str(folder), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["table"].startswith("| r_c |") and len(d["wall_layer"]["balance"]) > 5
    res = CliRunner().invoke(app, ["phoresis", "wall-layer", str(folder / "nowhere")])
    assert res.exit_code != 0 and "no finished realisations" in res.output


def test_the_diffuse_wall_re_emits_at_the_far_gas_temperature():
    """The diffuse wall at the kinetic theory's temperature: the gas keeps its temperature and the
    wall takes little energy (the gas at the wall is a few per cent cooler than far away)."""
    m = measure(dipole_potential(2.0, 3.0), **SMALL, boundary="diffuse", realisations=1, duration=600.0,
                equilibrate=100.0, blocks=2, seed=5, workers=1, wall_layer=False)
    assert m.boundary == "diffuse" and m.wall_temperature == pytest.approx(m.temperature_theory)
    assert abs(m.temperature / m.temperature_theory - 1) < 0.05
    assert m.wall_layer is None and m.heat_flux_sign is None
    assert m.prediction["boundary"] == "diffuse"


@pytest.mark.parametrize("obstacle, match", [
    ({"rule": "diffuse"}, "needs its wall temperature"),
    ({"rule": "bounce_back", "temperature": 1.0}, "diffuse rule only"),
    ({"rule": "diffuse", "temperature": -1.0}, "temperature"),
    ({"wall_layer": {"radii": [2.5, 4.0]}}, "beyond the obstacle's radius"),
    ({"wall_layer": {"radii": [4.0, 3.5]}}, "increasing"),
    ({"wall_layer": {"radii": [4.0, 6.8]}}, "half the box"),
    ({"wall_layer": {"radii": [4.0], "n_theta": 0}}, "n_theta"),
    ({"wall_layer": [4.0]}, "table"),
])
def test_bad_obstacle_tables_are_refused_by_name(obstacle, match):
    ob = {"centre": [7.0] * 3, "radius": 3.0, "rule": "bounce_back", **obstacle}
    with pytest.raises(GrainflowInputError, match=match):
        MDConfig(n_particles=100, lengths=(14.0,) * 3, potential="none", obstacle=ob)


def test_the_wall_layer_needs_an_obstacle_and_survives_a_checkpoint(tmp_path):
    cfg = MDConfig(n_particles=100, lengths=(14.0,) * 3, potential="none")
    sim = Simulation(cfg, 1)
    sim.start_measuring()
    with pytest.raises(GrainflowInputError, match="obstacle"):
        sim.measure_wall_layer([4.0, 5.0])
    wl = default_wall_layer(3.0, (14.0,) * 3)
    cfg = MDConfig(n_particles=100, lengths=(14.0,) * 3, potential="none",
                   obstacle={"centre": [7.0] * 3, "radius": 3.0, "rule": "specular", "wall_layer": wl})
    sim = Simulation(cfg, 2)
    sim.start_measuring()
    sim.run(50.0, progress=False)
    sim.save(tmp_path / "a.ckpt")
    back = Simulation.load(tmp_path / "a.ckpt")
    a, b = sim.wall_layer(), back.wall_layer()
    for k in ("wall", "reaction", "kinetic_flux", "collisional_flux", "moments"):
        np.testing.assert_array_equal(a[k], b[k])
    sim.run(20.0, progress=False)
    back.run(20.0, progress=False)
    np.testing.assert_array_equal(sim.wall_layer()["moments"], back.wall_layer()["moments"])
    # a specular wall takes no tangential impulse
    assert np.all(np.abs(a["wall"][:, 1]) < 1e-9 * np.abs(a["wall"][:, 0]).max())


def test_the_record_carries_the_first_order_theory(dipole_run):
    """The first-order theory is computed with the measurement (before its MD) for the same system:
    heat-flux creep moves the dipole W1 > 0 towards -z (its repulsive pole's side slides forward), the
    O(W^2) theory moves a pure dipole not at all, and the record's total is their sum."""
    from grainflow.theory.phoresis import first_order_velocity

    m, _ = dipole_run
    assert m.first_order is not None and m.velocity_first_order[2] < 0
    direct = first_order_velocity(dipole_potential(2.0, 3.0), **SMALL, boundary="no-slip", taper=tuple(m.taper))
    assert m.velocity_first_order == pytest.approx(direct.velocity)
    assert np.allclose(m.velocity_theory_total, np.add(m.velocity_theory, m.velocity_first_order))
    assert abs(m.velocity_theory[2]) < 1e-3 * abs(m.velocity_first_order[2])
    assert m.ratio_total is not None and m.ratio_total_err > 0
    d = m.to_dict()
    assert d["first_order"]["mechanism"].startswith("heat-flux creep")
    # the wall layer's own slip estimates, one per shell within two sigma of the wall
    shells = [s for s in m.wall_layer.slip if s["r"] != "outer"]
    assert shells and all(s["r"] - 3.0 <= 2.0 for s in shells)
    assert all(np.isfinite(s["velocity_heat_flux"]) and s["velocity_heat_flux_err"] > 0 for s in m.wall_layer.slip)
    quoted = m.wall_layer.slip[-1]
    assert quoted["r"] == "outer" and (quoted["r_min"], quoted["r_max"]) == (4.0, 5.0)


def test_cli_wall_layer_draws_the_layer(dipole_run, tmp_path):
    _, folder = dipole_run
    res = CliRunner().invoke(app, ["phoresis", "wall-layer", str(folder), "--plot", str(tmp_path / "wl.png"), "--json"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "wl.png").stat().st_size > 10_000
