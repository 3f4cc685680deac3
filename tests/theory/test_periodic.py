"""Physics of grainflow.theory.periodic: closed forms, symmetries, limits,
an independent mode-sum evaluation of the baroclinic source, and 3D."""

import itertools
import math

import numpy as np
import pytest

from conftest import band_limited_field
from grainflow.errors import GrainflowInputError, ResolutionWarning
from grainflow.grids import mesh, wavenumbers
from grainflow.theory import periodic as P
from grainflow.theory.state import HomogeneousState


def two_mode(Lx, Ly, shape, xi, gamma=1.0, eta0=1.0, W0=1.0, **kw):
    return P.solve(P.two_mode_potential((Lx, Ly), W0), (Lx, Ly), shape=shape, xi=xi, gamma=gamma,
                   eta0=eta0, **kw)


@pytest.mark.parametrize("Lx,Ly,xi,gamma,eta0,W0", [
    (120.0, 30.0, 3.0, 1.0, 1.0, 1.0),
    (48.0, 30.0, 0.7, -2.5, 0.3, 2.0),
    (30.0, 75.0, 12.0, 0.8, 1.7, 0.5),   # Lx < Ly: the flow reverses
    (10.0, 7.0, 100.0, 1.0, 1.0, 1.0),
])
def test_two_mode_closed_forms_to_round_off(Lx, Ly, xi, gamma, eta0, W0):
    ds = two_mode(Lx, Ly, (24, 20), xi, gamma, eta0, W0)
    expected = P.two_mode_ukin(Lx, Ly, xi, gamma, eta0, W0)
    assert ds.attrs["u_kin"] == pytest.approx(expected, rel=1e-12)
    assert ds.attrs["K_over_m_n0"] == pytest.approx(0.5 * Lx * Ly * expected**2, rel=1e-12)
    X, Y = mesh((Lx, Ly), (24, 20))
    ux, uy = P.two_mode_flow(X, Y, Lx, Ly, xi, gamma, eta0, W0)
    scale = np.abs(ux).max()
    assert np.abs(ds.ux.values - ux).max() < 1e-12 * scale
    assert np.abs(ds.uy.values - uy).max() < 1e-12 * scale
    # u_kin is the RMS of the returned field (Eq. ukin).
    assert math.sqrt(float((ds.ux**2 + ds.uy**2).mean())) == pytest.approx(expected, rel=1e-12)


def test_band_limited_result_is_grid_independent():
    a = two_mode(90.0, 30.0, (4, 4), 3.0)  # the product modes (+-2) alias on 4 points without padding
    b = two_mode(90.0, 30.0, (96, 64), 3.0)
    assert a.attrs["u_kin"] == pytest.approx(b.attrs["u_kin"], rel=1e-12)


def test_square_box_two_mode_has_no_flow():
    ds = two_mode(30.0, 30.0, (32, 32), 3.0)
    assert ds.attrs["u_kin"] < 1e-15
    assert P.two_mode_ukin(30.0, 30.0, 3.0, 1.0, 1.0) == 0.0


def test_flow_equations_hold_pointwise():
    """Check Eqs. (heatlin), (vortexPoisson), (vorticity), (stream) on the output."""
    L, shape, xi, gamma, eta0 = (50.0, 20.0), (32, 16), 2.0, 1.3, 0.7
    W = band_limited_field(shape, 3, seed=1)  # products (|alpha| <= 6 < 16/2) fit: spectral checks exact
    ds = P.solve(W, L, xi=xi, gamma=gamma, eta0=eta0)
    kx, ky = wavenumbers(L, shape)
    k2 = kx**2 + ky**2
    F = lambda f: np.fft.fft2(f)  # noqa: E731
    lap = lambda f: np.fft.ifft2(-k2 * F(f)).real  # noqa: E731
    ddx = lambda f: np.fft.ifft2(1j * kx * F(f)).real  # noqa: E731
    ddy = lambda f: np.fft.ifft2(1j * ky * F(f)).real  # noqa: E731
    rho, om, S, ux, uy = (ds[v].values for v in ("rho", "omega", "stream", "ux", "uy"))
    assert np.abs(xi**2 * lap(rho) - rho - gamma * W).max() < 1e-12 * np.abs(gamma * W).max()
    B = (ddx(rho) * ddy(W) - ddy(rho) * ddx(W)) / eta0
    assert np.abs(ds.B.values - B).max() < 1e-12 * np.abs(B).max()
    assert np.abs(lap(om) - B).max() < 1e-10 * np.abs(B).max()
    assert np.abs(ddx(uy) - ddy(ux) - om).max() < 1e-10 * np.abs(om).max()
    assert np.abs(ux + ddy(S)).max() < 1e-12 * np.abs(ux).max()
    assert np.abs(ddx(ux) + ddy(uy)).max() < 1e-12 * np.abs(ddx(ux)).max()


def direct_mode_sum(W, L, xi, gamma, eta0):
    """Baroclinic source and u_kin by the explicit double sum over modes
    (Eq. Bnm with the cross-product coupling nu(beta-mu) - mu(alpha-nu)):
    shares no code with the pseudo-spectral solver."""
    nx, ny = W.shape
    c = np.fft.fft2(W) / W.size  # W = sum_k c_k exp(i k.x)
    ax = np.rint(np.fft.fftfreq(nx, 1.0 / nx)).astype(int)
    ay = np.rint(np.fft.fftfreq(ny, 1.0 / ny)).astype(int)
    modes = {}
    for (i, a), (j, b) in itertools.product(enumerate(ax), enumerate(ay)):
        # An even grid's Nyquist coefficient is a real cosine: half at +n/2, half at -n/2.
        for a2, fa in ([(a, 0.5), (-a, 0.5)] if 2 * abs(a) == nx else [(a, 1.0)]):
            for b2, fb in ([(b, 0.5), (-b, 0.5)] if 2 * abs(b) == ny else [(b, 1.0)]):
                modes[(a2, b2)] = modes.get((a2, b2), 0.0) + fa * fb * c[i, j]
    modes = {k: v for k, v in modes.items() if abs(v) > 1e-14}
    qx, qy = 2 * np.pi / L[0], 2 * np.pi / L[1]
    B = {}
    for (n, m), cr in modes.items():
        r = -gamma * cr / (1 + xi**2 * ((n * qx) ** 2 + (m * qy) ** 2))
        for (a, b), cw in modes.items():
            # (i k_rho x i k_W)_z = -(kx_rho ky_W - ky_rho kx_W)
            coupling = -(n * qx * b * qy - m * qy * a * qx)
            B[(n + a, m + b)] = B.get((n + a, m + b), 0.0) + coupling * r * cw / eta0
    mean_u2 = 0.0
    for (a, b), bq in B.items():
        k2 = (a * qx) ** 2 + (b * qy) ** 2
        if k2 > 0:
            S = bq / k2**2
            mean_u2 += abs(S) ** 2 * k2
    X, Y = mesh(L, W.shape)
    B_grid = sum((bq * np.exp(1j * (a * qx * X + b * qy * Y)) for (a, b), bq in B.items()))
    return B_grid.real, math.sqrt(mean_u2)


def test_solver_matches_independent_mode_sum_and_dealiasing_matters():
    L, shape, xi, gamma, eta0 = (13.0, 9.0), (10, 10), 1.1, -0.7, 2.0
    W = band_limited_field(shape, 3, seed=7)  # products reach |alpha| = 6 > 10/2: would alias
    B_direct, ukin_direct = direct_mode_sum(W, L, xi, gamma, eta0)
    ds = P.solve(W, L, xi=xi, gamma=gamma, eta0=eta0)
    assert ds.attrs["u_kin"] == pytest.approx(ukin_direct, rel=1e-11)
    assert np.abs(ds.B.values - B_direct).max() < 1e-11 * np.abs(B_direct).max()
    aliased = P.solve(W, L, xi=xi, gamma=gamma, eta0=eta0, dealias=False)
    assert abs(aliased.attrs["u_kin"] / ukin_direct - 1) > 1e-4
    # (pointwise the aliased B is right; its spectrum is not, and so the flow is wrong)
    assert np.abs(aliased.ux.values - ds.ux.values).max() > 1e-4 * np.abs(ds.ux.values).max()


def test_nyquist_mode_is_handled_exactly():
    """An even grid's Nyquist mode is a real cosine: still exact with dealiasing."""
    L, shape = (12.0, 8.0), (8, 8)
    X, Y = mesh(L, shape)
    W = np.cos(2 * np.pi * 4 * X / L[0]) + 0.5 * np.cos(2 * np.pi * Y / L[1]) + 0.3 * np.sin(2 * np.pi * X / L[0])
    with pytest.warns(ResolutionWarning):
        ds = P.solve(W, L, xi=0.9, gamma=1.0, eta0=1.0)
    _, ukin_direct = direct_mode_sum(W, L, 0.9, 1.0, 1.0)
    assert ds.attrs["u_kin"] == pytest.approx(ukin_direct, rel=1e-11)


@pytest.mark.parametrize("L,modes", [
    ((25.0, 25.0), [(3, 4, 0.0), (5, 0, 1.0), (4, -3, 2.0), (0, 5, 0.5)]),   # |alpha|^2 = 25 shell
    ((40.0, 20.0), [(2, 0, 0.3), (0, 1, 1.1), (2, 1, 0.0)][:2]),            # Lx = 2 Ly: k = 2pi*2/Lx = 2pi/Ly
    ((30.0, 17.0), [(2, 3, 0.4)]),                                             # a single mode
])
def test_single_shell_potential_induces_no_flow(L, modes):
    X, Y = mesh(L, (32, 32))
    W = sum(np.cos(2 * np.pi * (a * X / L[0] + b * Y / L[1]) + ph) for a, b, ph in modes)
    ds = P.solve(W, L, xi=2.0, gamma=1.0, eta0=1.0)
    # a generic two-shell potential of the same amplitude gives u_kin of order 1e-2
    assert ds.attrs["u_kin"] < 1e-14


def test_only_the_laplacian_of_W_drives_flow():
    """rho_hat = rho + gamma W solves xi^2 lap rho_hat - rho_hat = xi^2 gamma lap W
    and gives the same baroclinity: a harmonic W (on a torus: a constant)
    induces no flow; adding a constant to W changes nothing."""
    L, shape, xi, gamma = (21.0, 14.0), (16, 16), 1.7, 0.9
    W = band_limited_field(shape, 3, seed=3)
    ds = P.solve(W, L, xi=xi, gamma=gamma, eta0=1.0)
    kx, ky = wavenumbers(L, shape)
    k2 = kx**2 + ky**2
    rho_hat = ds.rho.values + gamma * W
    lhs = np.fft.ifft2(-(xi**2 * k2 + 1) * np.fft.fft2(rho_hat)).real
    rhs = np.fft.ifft2(-xi**2 * gamma * k2 * np.fft.fft2(W)).real
    assert np.abs(lhs - rhs).max() < 1e-12 * np.abs(rhs).max()
    shifted = P.solve(W + 17.0, L, xi=xi, gamma=gamma, eta0=1.0)
    assert shifted.attrs["u_kin"] == pytest.approx(ds.attrs["u_kin"], rel=1e-12)
    assert P.solve(np.full(shape, 3.0), L, xi=xi, gamma=gamma, eta0=1.0).attrs["u_kin"] == 0.0


def test_flow_is_quadratic_in_W_and_linear_in_gamma_over_eta0():
    L, W = (19.0, 11.0), band_limited_field((16, 12), 3, seed=5)
    base = P.solve(W, L, xi=1.0, gamma=1.0, eta0=1.0)
    scaled = P.solve(3.0 * W, L, xi=1.0, gamma=-2.0, eta0=4.0)
    assert np.allclose(scaled.ux.values, base.ux.values * 9 * (-2.0) / 4.0, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("seed", [11, 12])
def test_asymptotic_laws_are_fitted_not_assumed(seed):
    """u_kin ~ xi^2 (xi -> 0) and ~ xi^-2 (xi -> inf) for a generic W."""
    from grainflow.asymptotics import asymptotes

    L, W = (37.0, 23.0), band_limited_field((16, 16), 4, seed=seed)
    xis = np.geomspace(1e-3, 1e4, 36)
    scan = P.scan_xi(W, L, xis)
    lo, hi = asymptotes(xis, scan.u_kin.values)
    assert lo.exponent == pytest.approx(2.0, abs=2e-3)
    assert hi.exponent == pytest.approx(-2.0, abs=2e-3)
    # and the flow is largest at an intermediate xi
    i = int(np.argmax(scan.u_kin.values))
    assert 0 < i < len(xis) - 1


def test_aspect_ratio_scan_matches_closed_form():
    ds = P.scan_aspect_ratio([1.0, 1.6, 2.0, 3.0, 4.0], ly=30.0, xi=3.0)
    assert np.allclose(ds.u_kin.values, ds.u_kin_closed_form.values, rtol=1e-12, atol=1e-16)
    assert ds.u_kin.values[0] < 1e-15 and np.all(ds.u_kin.values[1:] > 0.1)


# --- 3D -----------------------------------------------------------------------------

def test_3d_reduces_to_2d_for_z_independent_W():
    L2, shape2 = (40.0, 20.0), (16, 12)
    W2 = band_limited_field(shape2, 3, seed=21)
    W3 = np.repeat(W2[:, :, None], 6, axis=2)
    d2 = P.solve(W2, L2, xi=2.0, gamma=1.0, eta0=1.0)
    d3 = P.solve(W3, L2 + (9.0,), xi=2.0, gamma=1.0, eta0=1.0)
    scale = np.abs(d2.ux.values).max()
    assert np.abs(d3.ux.values[:, :, 3] - d2.ux.values).max() < 1e-12 * scale
    assert np.abs(d3.uy.values[:, :, 0] - d2.uy.values).max() < 1e-12 * scale
    assert np.abs(d3.uz.values).max() < 1e-12 * scale
    assert np.abs(d3.omega_z.values[:, :, 2] - d2.omega.values).max() < 1e-10 * np.abs(d2.omega.values).max()
    assert d3.attrs["u_kin"] == pytest.approx(d2.attrs["u_kin"], rel=1e-12)
    assert d3.attrs["K_over_m_n0"] == pytest.approx(9.0 * d2.attrs["K_over_m_n0"], rel=1e-12)


def test_3d_flow_is_divergence_free_and_solves_vector_stokes():
    L, shape = (17.0, 13.0, 11.0), (12, 12, 12)
    W = band_limited_field(shape, 2, seed=4)  # products (|alpha| <= 4) fit on 12 points
    ds = P.solve(W, L, xi=1.5, gamma=1.0, eta0=0.5)
    k = wavenumbers(L, shape)
    k2 = sum(ki**2 for ki in k)
    u = [np.fft.fftn(ds[c].values) for c in ("ux", "uy", "uz")]
    div = np.fft.ifftn(sum(1j * ki * ui for ki, ui in zip(k, u, strict=False))).real
    grad_scale = max(np.abs(np.fft.ifftn(1j * k[0] * u[0]).real).max(), 1e-300)
    assert np.abs(div).max() < 1e-12 * grad_scale
    for comp in "xyz":
        lap_om = np.fft.ifftn(-k2 * np.fft.fftn(ds[f"omega_{comp}"].values)).real
        B = ds[f"B{comp}"].values
        assert np.abs(lap_om - B).max() < 1e-10 * np.abs(B).max()
    assert ds.attrs["u_kin"] > 1e-6


# --- reference state ---------------------------------------------------------------

STATE = HomogeneousState(n0=0.028, T0=1.1, p_n=1.1, p_T=0.028, G_n=0.004, G_T=0.3, eta0=0.6,
                         kappa0=2.2, mu0=0.4, m=1.0, dim=2)


def test_state_gives_xi_gamma_and_consistent_first_order_fields():
    L, shape = (60.0, 30.0), (32, 16)
    W = 0.5 + band_limited_field(shape, 3, seed=9)  # a mean in W must not change N
    ds = P.solve(W, L, state=STATE)
    s = STATE
    H, S = s.heat_modulus, s.source_modulus
    # Eq. (gammaSM), first form: an independent expression for gamma
    xi2 = 2.0 / (s.dim * s.n0) * H / S  # Eq. (corrSM)
    gamma_first = s.dim * s.n0 * xi2 / (2 * H) * (s.n0 * s.G_T - s.n0 * s.kappa0 * S / H)
    assert ds.attrs["gamma"] == pytest.approx(gamma_first, rel=1e-12)
    assert ds.attrs["xi"] == pytest.approx(math.sqrt(xi2), rel=1e-14)
    n1, T1 = ds.n1.values, ds.T1.values
    Wp = W - W.mean()
    assert abs(n1.mean()) < 1e-15 and abs(T1.mean()) < 1e-13
    # Eq. (hydrostatic1)
    assert np.abs(s.p_n * n1 + s.p_T * T1 + s.n0 * Wp).max() < 1e-12 * s.n0 * np.abs(Wp).max()
    # Eq. (heat1): kappa0 lap T1 + mu0 lap n1 - (D/2) n0 (G_n n1 + G_T T1) = 0
    kx, ky = wavenumbers(L, shape)
    lap = lambda f: np.fft.ifft2(-(kx**2 + ky**2) * np.fft.fft2(f)).real  # noqa: E731
    residual = s.kappa0 * lap(T1) + s.mu0 * lap(n1) - s.dim / 2 * s.n0 * (s.G_n * n1 + s.G_T * T1)
    assert np.abs(residual).max() < 1e-12 * s.kappa0 * np.abs(lap(T1)).max()


def test_state_accepts_mappings_and_rejects_conflicts():
    d = {k: getattr(STATE, k) for k in ("n0", "T0", "p_n", "p_T", "G_n", "G_T", "eta0", "kappa0", "mu0", "m")}
    W = band_limited_field((8, 8), 2, seed=1)
    a = P.solve(W, (10.0, 12.0), state=d)
    assert a.attrs["xi"] == pytest.approx(STATE.xi)
    with pytest.raises(GrainflowInputError, match="either state"):
        P.solve(W, (10.0, 12.0), state=d, xi=1.0)
    with pytest.raises(GrainflowInputError, match="missing mu0"):
        P.solve(W, (10.0, 12.0), state={k: v for k, v in d.items() if k != "mu0"})
    unstable = dict(d, G_T=-1.0)
    with pytest.raises(GrainflowInputError, match="xi"):
        P.solve(W, (10.0, 12.0), state=unstable)


# --- bad input ----------------------------------------------------------------------

@pytest.mark.parametrize("kwargs,match", [
    (dict(W=np.full((8, 8), np.nan)), "W has 64 non-finite"),
    (dict(W=np.zeros(8)), "W must be a 2 or 3-dimensional"),
    (dict(lengths=(10.0, -1.0)), r"lengths\[1\]"),
    (dict(lengths=(10.0, 5.0, 3.0)), "lengths has 3 entries"),
    (dict(xi=0.0), "xi must be finite and positive"),
    (dict(xi=-1.0), "xi must be finite and positive"),
    (dict(eta0=0.0), "eta0"),
    (dict(gamma=float("inf")), "gamma must be finite"),
    (dict(W=lambda x, y: x + y), "pass shape="),
    (dict(xi=None), "missing xi"),
])
def test_bad_input_names_the_argument(kwargs, match):
    args = dict(W=np.zeros((8, 8)), lengths=(10.0, 5.0), xi=1.0, gamma=1.0, eta0=1.0)
    args.update(kwargs)
    W, lengths = args.pop("W"), args.pop("lengths")
    with pytest.raises(GrainflowInputError, match=match):
        P.solve(W, lengths, **args)


def test_coarse_grid_warns_with_tail_energy():
    X, Y = mesh((20.0, 20.0), (16, 16))
    W = -np.exp(-((X - 10) ** 2 + (Y - 10) ** 2) / 0.5)
    with pytest.warns(ResolutionWarning, match="spectral energy"):
        ds = P.solve(W, (20.0, 20.0), xi=1.0, gamma=1.0, eta0=1.0)
    assert ds.attrs["W_spectral_tail"] > 1e-6


# --- the theory fed a response (issue 35) ------------------------------------------------------

def _two_mode_case():
    from grainflow.kinetics import DeltaModel
    from grainflow.theory.periodic import two_mode_potential

    gas = DeltaModel(0.85, 0.1643, 0.028)
    L = (120.0, 30.0)
    return gas, L, two_mode_potential(L, 0.5)


def test_the_ns_response_as_a_table_or_a_callable_reproduces_the_default():
    import numpy as np

    from grainflow.kinetics import response
    from grainflow.theory.periodic import solve

    gas, L, W = _two_mode_case()
    base = solve(W, L, shape=(64, 16), state=gas.reference_state())
    k = np.array([2 * np.pi / L[0], 2 * np.pi / L[1]])  # the |k| of the two-mode W
    r = response(k, gas, closure="navier-stokes")
    for given in (r, {"k": k, "n1": r.n1}, lambda q: response(q, gas, closure="navier-stokes").n1, "ns"):
        ds = solve(W, L, shape=(64, 16), state=gas.reference_state(), response=given)
        for name in ("ux", "uy", "n1", "T1", "rho"):
            assert np.allclose(ds[name].values, base[name].values, rtol=0, atol=1e-10 * np.abs(base[name]).max()), name
        assert ds.attrs["u_kin"] == pytest.approx(base.attrs["u_kin"], rel=1e-10)


def test_only_the_k_dependence_of_the_response_drives_the_flow():
    # rho -> rho + c W adds c grad W x grad W = 0: a constant shift of n1/W leaves the flow, and
    # scaling n1(kx) - n1(ky) by f scales the two-mode flow by f (Eq. ukinpart)
    import numpy as np

    from grainflow.kinetics import response
    from grainflow.theory.periodic import solve

    gas, L, W = _two_mode_case()
    k = np.array([2 * np.pi / L[0], 2 * np.pi / L[1]])
    n1 = response(k, gas, closure="navier-stokes").n1
    base = solve(W, L, shape=(64, 16), state=gas.reference_state(), response={"k": k, "n1": n1})
    shifted = solve(W, L, shape=(64, 16), state=gas.reference_state(), response={"k": k, "n1": n1 + 0.003})
    assert shifted.attrs["u_kin"] == pytest.approx(base.attrs["u_kin"], rel=1e-10)
    doubled = solve(W, L, shape=(64, 16), state=gas.reference_state(),
                    response={"k": k, "n1": np.array([n1[0], n1[0] + 2 * (n1[1] - n1[0])])})
    assert doubled.attrs["u_kin"] == pytest.approx(2 * base.attrs["u_kin"], rel=1e-10)
    with pytest.raises(GrainflowInputError, match="outside the response table"):
        solve(W, L, shape=(64, 16), state=gas.reference_state(), response={"k": k[:1], "n1": n1[:1]})
    with pytest.raises(GrainflowInputError, match="response"):
        solve(W, L, shape=(64, 16), state=gas.reference_state(), response="kinetic-someday")
