"""First order in W: heat-flux creep at the intruder's wall (theory.phoresis.first_order)."""

import math

import numpy as np
import pytest

from grainflow.errors import GrainflowInputError
from grainflow.potentials import dipole, isotropic, janus
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.phoresis import first_order_velocity, heat_potential, kinetic_heat_share
from grainflow.theory.phoresis.system import GASES, intruder_system

GAS = dict(radius=6.0, box=24.0, alpha=0.85, delta=0.1643, density=0.2)


@pytest.fixture(scope="module")
def dipole3():
    return first_order_velocity(dipole(3.0, 6.0), **GAS, boundary="no-slip", periodic=False)


def test_first_order_is_linear_and_odd_in_w(dipole3):
    half = first_order_velocity(dipole(1.5, 6.0), **GAS, boundary="no-slip", periodic=False)
    minus = first_order_velocity(dipole(-3.0, 6.0), **GAS, boundary="no-slip", periodic=False)
    assert dipole3.velocity[2] == pytest.approx(2 * half.velocity[2], rel=1e-9)
    assert minus.velocity[2] == pytest.approx(-dipole3.velocity[2], rel=1e-9)
    assert abs(dipole3.velocity[0]) < 1e-12 and abs(dipole3.velocity[1]) < 1e-12
    # the Janus W0 e^{-r/R}(1 + p cos theta) moves by its dipole part p W0 alone: the monopole has no l = 1
    jan = first_order_velocity(janus(3.0, 1.0, 6.0), **GAS, boundary="no-slip", periodic=False)
    assert jan.velocity[2] == pytest.approx(dipole3.velocity[2], rel=1e-6)
    iso = first_order_velocity(isotropic(3.0, 6.0), **GAS, boundary="no-slip", periodic=False)
    assert np.max(np.abs(iso.velocity)) < 1e-9 * abs(dipole3.velocity[2])


def test_the_specular_wall_takes_no_tangential_momentum_and_does_not_creep(dipole3):
    slip = first_order_velocity(dipole(3.0, 6.0), **GAS, boundary="slip", periodic=False)
    assert slip.velocity == [0.0, 0.0, 0.0] and slip.slip_coefficient == 0.0
    diffuse = first_order_velocity(dipole(3.0, 6.0), **GAS, boundary="diffuse", periodic=False)
    assert diffuse.velocity == pytest.approx(dipole3.velocity) and dipole3.slip_coefficient == 0.2


def test_the_surface_identity_against_a_direct_tangential_gradient(dipole3):
    """<q_t> = C <grad_s rho> = C (2/R) <rho n>: checked against grad_s rho by central differences
    in theta on the sphere (no use of the identity), the dipole's rho being axisymmetric."""
    R, lengths, N, free, inner, outer, Wt = intruder_system(dipole(3.0, 6.0), 6.0, 24.0, 0.2, 1.0, None)
    state = DeltaModel(0.85, 0.1643, N / free, dim=3, **GASES["enskog"]).reference_state()
    heat = heat_potential(Wt, radius=R, xi=state.xi, gamma=state.gamma, r_max=outer)
    theta = np.linspace(1e-3, math.pi - 1e-3, 4001)
    centre = np.array(lengths) / 2

    def rho(th):
        pts = centre + R * np.stack([np.sin(th), np.zeros_like(th), np.cos(th)], -1)
        values = heat.at(pts, centre)
        if heat.hat:
            values = values - heat.gamma * Wt(np.full(th.shape, R), th, np.zeros_like(th))
        return values

    h = 1e-5
    d_theta = (rho(theta + h) - rho(theta - h)) / (2 * h)
    # <grad_s rho . e_z> = (1/(4 pi R^2)) int (1/R) d_theta rho (e_theta . e_z) 2 pi R^2 sin theta dtheta
    avg_z = np.trapezoid(d_theta / R * (-np.sin(theta)) * np.sin(theta), theta) / 2
    C = dipole3.heat_modulus_over_p_T * dipole3.kinetic_share
    assert C * avg_z == pytest.approx(dipole3.surface_heat_flux[2], rel=2e-3)
    # and the velocity is the slip law's: V = (1/5) <q_t> / (n0 T0)
    assert dipole3.velocity[2] == pytest.approx(0.2 * dipole3.surface_heat_flux[2] / dipole3.pressure, rel=1e-12)


def test_in_the_fourier_gas_heat_flux_creep_is_maxwells_thermal_creep():
    """With q = -kappa grad T and kappa = 15 eta/(4 m) (Chapman-Enskog), u_s = -(1/5) q_t/p is
    u_s = (3/4) (eta/(rho T)) grad_t T: the two slip laws' constants agree."""
    from grainflow.theory.phoresis import creep_velocity

    eta, n, T, R = 0.37, 0.2, 1.3, 6.0
    kappa = 15 * eta / 4
    a = np.array([0.0, 0.0, 0.01])  # T1 = a . n on the surface
    # grad_s T1 = (a - (a.n) n)/R, <.> = (2/3) a / R; q_t = -kappa grad_s T1
    V_heat_flux = 0.2 * (-kappa * (2 / 3) * a / R) / (n * T)
    V_creep = creep_velocity(a, radius=R, eta=eta, mass_density=n, temperature=T, boundary="no-slip").velocity
    np.testing.assert_allclose(V_heat_flux, V_creep, rtol=1e-12)


def test_the_dense_gas_carries_the_kinetic_share_of_q():
    share = kinetic_heat_share(0.2, "enskog")
    assert 0.5 < share < 0.9
    assert kinetic_heat_share(0.2, "ideal") == 1.0
    # at vanishing density the Enskog gas is the dilute one
    assert kinetic_heat_share(1e-6, "enskog") == pytest.approx(1.0, abs=1e-4)


def test_bad_arguments_are_refused_by_name():
    with pytest.raises(GrainflowInputError, match="boundary"):
        first_order_velocity(dipole(3.0, 6.0), **GAS, boundary="sticky")
    with pytest.raises(GrainflowInputError, match="gas"):
        first_order_velocity(dipole(3.0, 6.0), **GAS, boundary="no-slip", gas="vdw")
    with pytest.raises(GrainflowInputError, match="radius"):
        first_order_velocity(dipole(3.0, 6.0), **dict(GAS, radius=13.0), boundary="no-slip")
