"""Thermal creep: the first-order (in W) candidate for what moves the MD intruder
(`theory.phoresis.creep_velocity`, `phoresis_md.creep_from_profiles`)."""

import json

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from grainflow.boundaries import BOUNDARIES
from grainflow.cli import app
from grainflow.errors import GrainflowInputError
from grainflow.experiments import phoresis as pmd
from grainflow.theory.phoresis import creep_velocity, surface_dipole


def test_surface_dipole_keeps_only_l1():
    a = np.array([0.3, -0.2, 0.7])

    def field(theta, phi):
        n = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
        l2 = 0.5 * (3 * np.cos(theta) ** 2 - 1) + np.sin(theta) ** 2 * np.cos(2 * phi)
        return 1.5 + np.einsum("k,k...->...", a, n) + 0.9 * l2
    assert np.allclose(surface_dipole(field), a, atol=1e-12)
    assert np.allclose(surface_dipole(a), a)


def test_creep_velocity_is_minus_the_surface_mean_of_the_slip():
    """V = -<u_s> with u_s = c_T nu grad_s T1 / T, the surface gradient taken by finite
    differences on a quadrature of the sphere: shares nothing with the closed form's 2/3."""
    R, eta, rho, T, c = 3.0, 0.4, 0.25, 1.3, 0.75
    a = np.array([0.02, -0.01, 0.05])

    def T1(theta, phi):
        return a[0] * np.sin(theta) * np.cos(phi) + a[1] * np.sin(theta) * np.sin(phi) + a[2] * np.cos(theta)
    mu, wmu = np.polynomial.legendre.leggauss(40)
    theta = np.arccos(mu)
    phi = 2 * np.pi * np.arange(81) / 81
    Th, Ph = np.meshgrid(theta, phi, indexing="ij")
    h = 1e-5
    dth = (T1(Th + h, Ph) - T1(Th - h, Ph)) / (2 * h)
    dph = (T1(Th, Ph + h) - T1(Th, Ph - h)) / (2 * h)
    e_th = np.stack([np.cos(Th) * np.cos(Ph), np.cos(Th) * np.sin(Ph), -np.sin(Th)])
    e_ph = np.stack([-np.sin(Ph), np.cos(Ph), np.zeros_like(Ph)])
    grad_s = (dth * e_th + dph / np.sin(Th) * e_ph) / R
    u_s = c * (eta / rho) * grad_s / T
    w = np.outer(wmu, np.full(81, 2 * np.pi / 81)) / (4 * np.pi)
    V_direct = -np.einsum("kij,ij->k", u_s, w)
    res = creep_velocity(T1, radius=R, eta=eta, mass_density=rho, temperature=T, boundary="no-slip")
    assert np.allclose(res.velocity, V_direct, rtol=1e-7, atol=1e-14)
    assert np.allclose(res.velocity, -(2 / 3) * c * eta * a / (rho * T * R))


def test_creep_moves_the_sphere_to_its_cold_side_and_not_on_a_specular_wall():
    hot_top = np.array([0.0, 0.0, 0.1])  # T1 = 0.1 cos(theta): hot at +z
    V = creep_velocity(hot_top, radius=1.0, eta=1.0, mass_density=1.0, temperature=1.0).velocity
    assert V[2] < 0 and V[0] == V[1] == 0
    assert BOUNDARIES["slip"].creep_coefficient == 0 and BOUNDARIES["slip"].engine_rule == "specular"
    assert np.all(creep_velocity(hot_top, radius=1.0, eta=1.0, mass_density=1.0, temperature=1.0,
                                 boundary="slip").velocity == 0)
    # linear in T1: odd in the potential that makes T1
    V2 = creep_velocity(-2 * hot_top, radius=1.0, eta=1.0, mass_density=1.0, temperature=1.0).velocity
    assert np.allclose(V2, -2 * V)


@pytest.mark.parametrize("kwargs, word", [
    (dict(boundary="rough"), "boundary"), (dict(radius=0.0), "radius"), (dict(eta=-1.0), "eta"),
    (dict(temperature=float("nan")), "temperature"), (dict(mass_density=0.0), "mass_density"),
    (dict(coefficient=float("inf")), "coefficient")])
def test_creep_velocity_refuses_bad_input_by_name(kwargs, word):
    args = dict(radius=1.0, eta=1.0, mass_density=1.0, temperature=1.0)
    args.update(kwargs)
    with pytest.raises(GrainflowInputError, match=word):
        creep_velocity([0.0, 0.0, 0.1], **args)


def test_surface_dipole_refuses_bad_fields():
    with pytest.raises(GrainflowInputError, match="surface_field"):
        surface_dipole([1.0, 2.0])
    with pytest.raises(GrainflowInputError, match="finite"):
        surface_dipole(lambda t, p: np.full(3, 1.0))
    with pytest.raises(GrainflowInputError, match="finite"):
        surface_dipole(lambda t, p: np.nan * t)


def _profiles(a, boundary="no-slip"):
    r = np.array([6.5, 7.5])
    T = np.array([[1.0, 1.0], [a, 0.5 * a]])
    return xr.Dataset({"T": (("l", "r"), T), "T_err": (("l", "r"), np.full((2, 2), 1e-4)),
                       "T1_theory": (("l", "r"), 0.3 * T)}, coords={"l": [0, 1], "r": r},
                      attrs={"boundary": boundary, "radius": 6.0})


def test_creep_from_profiles_uses_the_wall_shell_and_its_error():
    c = pmd.creep_from_profiles(_profiles(-0.02), eta=0.2, density=0.2, temperature=1.0)
    expect = -(2 / 3) * 0.75 * (0.2 / 0.2) * (-0.02) / (1.0 * 6.0)
    assert c["velocity_z"] == pytest.approx(expect)
    assert c["velocity_z_err"] == pytest.approx(abs(expect) * 1e-4 / 0.02)
    assert c["velocity_z_theory"] == pytest.approx(0.3 * expect)
    assert pmd.creep_from_profiles(_profiles(-0.02), eta=0.2, density=0.2, temperature=1.0,
                                   shell=1)["velocity_z"] == pytest.approx(0.5 * expect)
    assert pmd.creep_from_profiles(_profiles(-0.02, "slip"), eta=0.2, density=0.2, temperature=1.0)["velocity_z"] == 0
    with pytest.raises(GrainflowInputError, match="shell"):
        pmd.creep_from_profiles(_profiles(-0.02), eta=0.2, density=0.2, temperature=1.0, shell=2)
    with pytest.raises(GrainflowInputError, match="boundary"):
        pmd.creep_from_profiles(_profiles(-0.02, "rough"), eta=0.2, density=0.2, temperature=1.0)


def cli(*args):
    return CliRunner().invoke(app, list(args))


def test_cli_creep_reads_a_measurement_folder(tmp_path):
    _profiles(-0.02).to_netcdf(tmp_path / "profiles.nc")
    (tmp_path / "measurement.json").write_text(json.dumps(
        {"eta": 0.2, "density": 0.2, "temperature": 1.0, "velocity": [0, 0, -1e-4], "velocity_err": [0, 0, 1e-5],
         "velocity_theory": [0, 0, 0], "potential": "dipole 3", "boundary": "no-slip"}))
    out = cli("phoresis", "creep", str(tmp_path), "--json")
    assert out.exit_code == 0, out.output
    d = json.loads(out.stdout)
    assert d["velocity_z"] == pytest.approx(-(2 / 3) * 0.75 * (-0.02) / 6.0)
    assert d["velocity_md_z"] == -1e-4
    (tmp_path / "measurement.json").write_text("{")
    bad = cli("phoresis", "creep", str(tmp_path))
    assert bad.exit_code != 0 and "measurement.json" in bad.output
