"""Perturbative theory of the granular fluid on a periodic box (2D and 3D).

Supplemental Material, section "Solving the perturbative equations in a
bounded domain". To leading order in a weak potential W:

    xi^2 lap rho - rho = gamma W                        # Eq. (heatlin)
    div u = 0,  eta0 lap (curl u) = grad rho x grad W   # Eqs. (divu), (flowlin)

In Fourier space rho_k = -gamma W_k / (1 + xi^2 k^2) (Eq. rhonm); in 2D the
baroclinic source B = e_z.(grad rho x grad W)/eta0 (Eq. Bsource) gives the
vorticity omega_k = -B_k/k^2 (Eq. omeganm), the stream function
S_k = -omega_k/k^2 (Eq. Snm) and u = e_z x grad S (Eqs. stream, unm). In 3D
the vector form gives u_k = -i k x F_k / (eta0 k^4) with F = grad rho x grad W,
divergence-free by construction.

Exactness. B is a product of two fields; the product is formed on a grid of
at least 2n+1 points per axis (`dealias=True`), which represents every mode
of the product of two trigonometric interpolants of the input samples. So for
a W band-limited on its grid the flow, the kinetic energy (Eq. totalK) and
u_kin (Eq. ukin) are exact to round-off; the returned fields are the exact
band-limited fields sampled at the original grid points (by spectral
folding). `dealias=False` forms the product on the input grid (aliased).

Note on the paper: its Eq. (Bnm) writes the mode coupling as
nu(alpha-nu) - mu(beta-mu); the cross product e_z.(grad rho x grad W) gives
[nu(beta-mu) - mu(alpha-nu)] / (Lx Ly) instead. The closed forms Eqs.
(ukinpart), (upart) agree with the corrected coupling (and with this solver).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import scipy.fft as sfft
import xarray as xr

from .. import __version__
from ..errors import GrainflowInputError, ResolutionWarning
from ..grids import (
    coordinates,
    fold_spectrum,
    pad_spectrum,
    sample_potential,
    spectral_gradient,
    spectral_tail_fraction,
    wavenumbers,
)
from ..potentials import three_mode_potential, two_mode_potential  # noqa: F401  (public here too)
from ..validation import boolean, callback, check_memory, finite, increasing, lengths_for, numbers, positive
from .state import coerce_state

#: Warn when more than this share of W's spectral energy sits in the outer third of its modes.
TAIL_WARNING_THRESHOLD = 1e-6

_AXES = ("x", "y", "z")


def _resolve_parameters(xi, gamma, eta0, state):
    """(xi, gamma, eta0, state) with the state's values taking precedence."""
    if state is not None:
        state = coerce_state(state)
        if xi is not None or gamma is not None:
            raise GrainflowInputError(
                "pass either state= (xi and gamma are then computed from it, Eqs. corr, gamma) "
                "or xi= and gamma=, not both"
            )
        xi, gamma = state.xi, state.gamma
        eta0 = state.eta0 if eta0 is None else eta0
    missing = [n for n, v in (("xi", xi), ("gamma", gamma), ("eta0", eta0)) if v is None]
    if missing:
        raise GrainflowInputError(f"missing {', '.join(missing)} (or pass state=)")
    return positive("xi", xi), finite("gamma", gamma), positive("eta0", eta0), state


def _check_resolution(W: np.ndarray) -> float:
    tail = spectral_tail_fraction(W)
    if tail > TAIL_WARNING_THRESHOLD:
        warnings.warn(
            f"W is not resolved by its {W.shape} grid: {tail:.2e} of its spectral energy lies "
            "in the outer third of the resolved modes; refine the grid (nx, ny[, nz])",
            ResolutionWarning,
            stacklevel=3,
        )
    return tail


def product_grid_shape(shape: Sequence[int]) -> tuple[int, ...]:
    """Grid on which products of two fields of `shape` are alias-free:
    at least 2n+1 points per axis, rounded up to a fast FFT length."""
    return tuple(sfft.next_fast_len(2 * n + 1) for n in shape)


def solve(
    W,
    lengths: Sequence[float],
    *,
    xi: float | None = None,
    gamma: float | None = None,
    eta0: float | None = None,
    state=None,
    dealias: bool = True,
    shape: Sequence[int] | None = None,
    response=None,
) -> xr.Dataset:
    """Density, heat potential and flow induced by a weak potential on a periodic box.

    Implements Eqs. (heatlin), (rhonm), (Bsource), (omeganm), (Snm), (unm),
    (totalK), (ukin); in 3D the vector form of Eq. (flowlin).

    Parameters
    ----------
    W : ndarray (nx, ny) or (nx, ny, nz), or callable W(x, y[, z]) with `shape`
        Potential energy on the grid x_i = i Lx/nx (axis 0 = x).
    lengths : (Lx, Ly[, Lz])
    xi, gamma, eta0 : screening length (Eq. corr), factor (Eq. gamma), viscosity.
    state : optional reference state (`HomogeneousState`, mapping or object
        with n0, T0, p_n, p_T, G_n, G_T, eta0, kappa0, mu0, m): xi and gamma are
        then computed from it and `n1`, `T1` are returned as well.
    dealias : form the baroclinic product alias-free (exact for band-limited W).
    response : the gas's first-order density response n1_k/W_k that drives the flow (issue
        35): None or "ns" (default: the Navier-Stokes screened response of Eq. (rhonm)), a
        `kinetics.Response` or a mapping {"k": [...], "n1": [...]} (e.g. measured in MD;
        interpolated linearly in |k|, and every |k| at which W has a mode must lie within the
        table), or a callable n1_over_W(|k|). Only n1(k) up to an additive constant matters for
        the flow (a term c W in rho adds c grad W x grad W = 0), so the shift s of Eq. (rhodef)
        needs no table; with `state`, rho = n1 + s W is reported, and T1 follows from the
        hydrostatic balance. A dense gas's kinetic response carries the equilibrium static
        structure, which drives no flow: pass it net of that (`kinetics.thermal_response`).

    Returns
    -------
    xarray.Dataset with `W`, `rho`, `B` (baroclinic source; 3D: `Bx`, `By`, `Bz`),
    `omega` (2D; 3D: `omega_x`, `omega_y`, `omega_z`), `stream` (2D), `ux`,
    `uy` (`uz`), optionally `n1`, `T1`; attrs `u_kin`, `K_over_m_n0`, and
    every parameter.
    """
    dealias = boolean("dealias", dealias)
    xi, gamma, eta0, state = _resolve_parameters(xi, gamma, eta0, state)
    W_arr = sample_potential(W, lengths, shape)
    dim = W_arr.ndim
    L = lengths_for("lengths", lengths, dim)
    if state is not None and getattr(state, "dim", dim) != dim:
        raise GrainflowInputError(f"state is a {state.dim}D reference state but W is {dim}-dimensional: "
                                  f"use DeltaModel(..., dim={dim})")
    n_shape = W_arr.shape
    m_shape = product_grid_shape(n_shape) if dealias else n_shape
    # ~2 dim + 8 complex fields on the product grid (gradients, sources, flow)
    check_memory("shape", 16.0 * (2 * dim + 8) * math.prod(m_shape), f"the solve on a {m_shape} grid")
    tail = _check_resolution(W_arr)

    N, M = math.prod(n_shape), math.prod(m_shape)

    W_hat = sfft.fftn(W_arr)
    W_hat_m = pad_spectrum(W_hat, m_shape) * (M / N) if dealias else W_hat
    k = wavenumbers(L, m_shape)
    k2 = sum(ki**2 for ki in k)

    n1_of_k = _response_function(response)
    if n1_of_k is None:
        rho_hat_m = -gamma * W_hat_m / (1.0 + xi**2 * k2)  # Eq. (rhonm)
    else:
        # rho = n1 + s W (Eq. rhodef) with the given n1(k); s W is baroclinically inert
        shift = state.rho_shift if state is not None else 0.0
        rho_hat_m = (_response_on_modes(n1_of_k, np.sqrt(k2), W_hat_m) + shift) * W_hat_m

    grad_rho, grad_W = spectral_gradient(rho_hat_m, k), spectral_gradient(W_hat_m, k)
    if dim == 2:
        # Eq. (Bsource): B = e_z.(grad rho x grad W) / eta0
        F = [grad_rho[0] * grad_W[1] - grad_rho[1] * grad_W[0]]
    else:
        F = list(np.cross(np.stack(grad_rho, -1), np.stack(grad_W, -1)).transpose(3, 0, 1, 2))
    F_hat = [sfft.fftn(f) / eta0 for f in F]  # source of eta0 lap(curl u) = F

    with np.errstate(divide="ignore", invalid="ignore"):
        inv_k2 = np.where(k2 > 0.0, 1.0 / k2, 0.0)
    if dim == 2:
        omega_hat = -F_hat[0] * inv_k2   # Eq. (omeganm)
        S_hat = -omega_hat * inv_k2      # Eq. (Snm)
        u_hat = [-1j * k[1] * S_hat, 1j * k[0] * S_hat]  # Eq. (unm)
        vort_hat = [omega_hat]
    else:
        # u_k = i k x Omega_k / k^2 with Omega_k = -F_k/(eta0 k^2); the curl makes u
        # divergence-free to round-off even where F is not exactly transverse.
        Om = [-f * inv_k2 for f in F_hat]
        u_hat = [1j * (k[1] * Om[2] - k[2] * Om[1]) * inv_k2,
                 1j * (k[2] * Om[0] - k[0] * Om[2]) * inv_k2,
                 1j * (k[0] * Om[1] - k[1] * Om[0]) * inv_k2]
        vort_hat = [1j * (k[1] * u_hat[2] - k[2] * u_hat[1]),
                    1j * (k[2] * u_hat[0] - k[0] * u_hat[2]),
                    1j * (k[0] * u_hat[1] - k[1] * u_hat[0])]

    volume = math.prod(L)
    mean_u2 = sum(float(np.sum(np.abs(c) ** 2)) for c in u_hat) / M**2  # Parseval
    K_over_m_n0 = 0.5 * volume * mean_u2  # Eq. (totalK)
    u_kin = math.sqrt(mean_u2)            # Eq. (ukin): sqrt(2K/(m N)), N = n0 V

    def sample(F_hat_m):
        """Exact values at the input grid points of the field with spectrum F_hat_m."""
        if dealias:
            F_hat_m = fold_spectrum(F_hat_m, n_shape) * (N / M)
        return sfft.ifftn(F_hat_m).real

    coords = {ax: (ax, c, {"units": "sigma", "long_name": f"{ax} (box corner at 0)"})
              for ax, c in zip(_AXES, coordinates(L, n_shape), strict=False)}
    dims = _AXES[:dim]
    data = {
        "W": (dims, W_arr, {"long_name": "external potential energy W", "equation": "input"}),
        "rho": (dims, sample(rho_hat_m), {"long_name": "heat potential rho", "equation": "Eq. (rhonm)"}),
    }
    if dim == 2:
        data["B"] = (dims, sample(F_hat[0]), {"long_name": "baroclinic source e_z.(grad rho x grad W)/eta0",
                                              "equation": "Eq. (Bsource)"})
        data["omega"] = (dims, sample(vort_hat[0]), {"long_name": "vorticity", "equation": "Eq. (omeganm)"})
        data["stream"] = (dims, sample(S_hat), {"long_name": "stream function S, u = e_z x grad S",
                                                "equation": "Eq. (Snm)"})
    else:
        for ax, f in zip(_AXES, F_hat, strict=False):
            data[f"B{ax}"] = (dims, sample(f), {"long_name": f"(grad rho x grad W)_{ax}/eta0",
                                                "equation": "Eq. (flowlin)"})
        for ax, f in zip(_AXES, vort_hat, strict=False):
            data[f"omega_{ax}"] = (dims, sample(f), {"long_name": f"vorticity component {ax}"})
    for ax, f in zip(_AXES, u_hat, strict=False):
        data[f"u{ax}"] = (dims, sample(f), {"long_name": f"flow velocity {ax}", "equation": "Eq. (unm)"})

    attrs = {
        "title": "grainflow perturbative flow on a periodic box",
        "grainflow_version": __version__,
        "dim": dim,
        "lengths": list(L),
        "xi": xi,
        "gamma": gamma,
        "eta0": eta0,
        "dealias": int(bool(dealias)),
        "product_grid": list(m_shape),
        "u_kin": u_kin,
        "K_over_m_n0": K_over_m_n0,
        "W_spectral_tail": tail,
        "units": "lengths in sigma; W in energy units; u in length/time of the inputs",
        "equations": "heatlin, rhonm, Bsource, omeganm, Snm, unm, totalK, ukin",
        "response": "navier-stokes (Eq. rhonm)" if n1_of_k is None else "given n1(k) (response=)",
    }
    if state is not None:
        # Eqs. (rhodef), (hydrostatic1). The additive constant of W is fixed so
        # that the number of grains is unchanged, <n1> = 0 (then also <T1> = 0).
        Wp = W_arr - W_arr.mean()
        rho_p = data["rho"][1] - data["rho"][1].mean()
        n1 = rho_p - state.rho_shift * Wp
        T1 = -(state.n0 * Wp + state.p_n * n1) / state.p_T
        data["n1"] = (dims, n1, {"long_name": "first-order density n^(1)", "equation": "Eq. (rhodef)"})
        data["T1"] = (dims, T1, {"long_name": "first-order temperature T^(1)",
                                 "equation": "Eq. (hydrostatic1)"})
        attrs.update({f"state_{k}": v for k, v in state.as_dict().items()})
    return xr.Dataset(data, coords=coords, attrs=attrs)


# --- the paper's two-mode potential -------------------------------------------------

# two_mode_potential, three_mode_potential: grainflow.potentials (imported above)


def two_mode_ukin(Lx: float, Ly: float, xi: float, gamma: float, eta0: float, W0: float = 1.0) -> float:
    """Closed form of u_kin for the two-mode potential, Eq. (ukinpart)."""
    Lx, Ly, xi, eta0 = (positive(n, v) for n, v in (("Lx", Lx), ("Ly", Ly), ("xi", xi), ("eta0", eta0)))
    gamma, W0 = finite("gamma", gamma), finite("W0", W0)
    return (math.pi * abs(gamma) * W0**2 / eta0 * xi**2 * abs(Lx**2 - Ly**2)
            / ((Lx**2 + Ly**2) ** 1.5 * (1 + (2 * math.pi * xi / Lx) ** 2)
               * (1 + (2 * math.pi * xi / Ly) ** 2)))


def two_mode_flow(x, y, Lx: float, Ly: float, xi: float, gamma: float, eta0: float,
                  W0: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Closed form of the flow (ux, uy) for the two-mode potential, Eq. (upart)."""
    ukin = two_mode_ukin(Lx, Ly, xi, gamma, eta0, W0)
    pref = 2.0 * np.sign(gamma) * np.sign(Lx**2 - Ly**2) / math.hypot(Lx, Ly) * ukin
    ax, ay = 2.0 * np.pi * np.asarray(x) / Lx, 2.0 * np.pi * np.asarray(y) / Ly
    return pref * Lx * np.sin(ax) * np.cos(ay), -pref * Ly * np.cos(ax) * np.sin(ay)


# --- scans ---------------------------------------------------------------------------

def scan_xi(W, lengths, xis: Sequence[float] | np.ndarray, *, gamma: float = 1.0, eta0: float = 1.0,
            shape=None, dealias: bool = True, progress: Callable | None = None) -> xr.Dataset:
    """u_kin versus xi at fixed W and box (Fig. A, right)."""
    xis = increasing("xis", xis)
    if xis.size < 2:
        raise GrainflowInputError("xis must hold at least two values")
    gamma, eta0, dealias = finite("gamma", gamma), positive("eta0", eta0), boolean("dealias", dealias)
    callback("progress", progress)
    W_arr = sample_potential(W, lengths, shape)
    u = np.empty_like(xis)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResolutionWarning)  # checked once below
        for i, xi in enumerate(xis):
            u[i] = solve(W_arr, lengths, xi=xi, gamma=gamma, eta0=eta0, dealias=dealias).attrs["u_kin"]
            if progress is not None:
                progress()
    _check_resolution(W_arr)
    return xr.Dataset(
        {"u_kin": ("xi", u, {"long_name": "u_kin", "equation": "Eq. (ukin)"})},
        coords={"xi": ("xi", xis, {"units": "sigma", "long_name": "screening length xi"})},
        attrs={"grainflow_version": __version__, "lengths": list(lengths_for("lengths", lengths)),
               "gamma": float(gamma), "eta0": float(eta0), "shape": list(W_arr.shape)},
    )


#: u_kin of the two-mode potential: xi^2 (xi -> 0) and xi^-2 (xi -> infinity), Eq. (ukinpart)
TWO_MODE_LAWS = (2.0, -2.0)


#: the numbers `analysed_xi_scan` puts in its attrs (a None is left out of them)
XI_SCAN_ATTRS = ("xi_at_max", "u_kin_max", "xi_at_max_grid", "slope_small_xi", "slope_large_xi", "law_small_xi",
                 "law_large_xi", "slope_small_xi_converged", "slope_large_xi_converged", "slope_small_xi_fit",
                 "slope_large_xi_fit")


def analysed_xi_scan(W, lengths, xis, *, gamma: float = 1.0, eta0: float = 1.0, shape=None,
                     closed_form_W0: float | None = None, progress: Callable | None = None) -> xr.Dataset:
    """`scan_xi` with its analysis: the maximum refined by a bounded scalar optimisation on
    the solver (attrs xi_at_max, u_kin_max; the grid's own xi_at_max_grid) and the asymptotic
    exponents as local end slopes (`asymptotics.end_slopes`). With `closed_form_W0` (W is the
    two-mode potential of that amplitude) the closed form (Eq. ukinpart) is added and the end
    slopes are judged against its known laws (xi^2, xi^-2)."""
    from ..asymptotics import end_slopes, refined_maximum

    xis = increasing("xis", xis)  # sorted: the end slopes and the maximum read them in order
    gamma, eta0 = finite("gamma", gamma), positive("eta0", eta0)
    W_arr = sample_potential(W, lengths, shape)
    L = lengths_for("lengths", lengths, W_arr.ndim)
    scan = scan_xi(W_arr, L, xis, gamma=gamma, eta0=eta0, progress=progress)
    xs = scan["xi"].values
    u = scan["u_kin"].values
    known: tuple[float | None, float | None] = (None, None)
    if closed_form_W0 is not None:
        W0 = finite("closed_form_W0", closed_form_W0)
        closed = np.array([two_mode_ukin(L[0], L[1], x, gamma, eta0, W0) for x in xs])
        scan["u_kin_closed_form"] = ("xi", closed, {"equation": "Eq. (ukinpart)"})
        known = TWO_MODE_LAWS

    def ukin(xi):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ResolutionWarning)
            return solve(W_arr, L, xi=xi, gamma=gamma, eta0=eta0).attrs["u_kin"]

    x_max, u_max = refined_maximum(ukin, xs, u)
    scan.attrs.update(xi_at_max=x_max, u_kin_max=u_max, xi_at_max_grid=float(xs[int(np.argmax(u))]))
    scan.attrs.update({k: v for k, v in end_slopes(xs, u, known=known).items() if v is not None})
    return scan


def two_mode_xi_scan(lengths, xis, *, gamma: float = 1.0, eta0: float = 1.0, W0: float = 1.0,
                     shape=(16, 8)) -> xr.Dataset:
    """Fig. A: u_kin of the two-mode potential versus xi from the spectral solver, with the
    closed form (Eq. ukinpart), the refined maximum and the asymptotic exponents against the
    known laws (`analysed_xi_scan`)."""
    lx, ly = lengths_for("lengths", lengths, 2)
    W0 = finite("W0", W0)
    W = sample_potential(two_mode_potential((lx, ly), W0), (lx, ly), shape)
    scan = analysed_xi_scan(W, (lx, ly), xis, gamma=gamma, eta0=eta0, closed_form_W0=W0)
    scan.attrs.update(W0=float(W0), potential="two-mode")
    return scan


def scan_aspect_ratio(ratios: Sequence[float] | np.ndarray, *, ly: float = 30.0, xi: float, gamma: float = 1.0,
                      eta0: float = 1.0, W0: float = 1.0, points_per_length: float = 1.0,
                      progress: Callable | None = None) -> xr.Dataset:
    """u_kin of the two-mode potential versus Lx/Ly at fixed Ly (Fig. 1, top, theory):
    the spectral solver and the closed form Eq. (ukinpart) side by side."""
    # every argument before the first solve: an empty scan, a string or a complex ratio are refused
    ratios = numbers("ratios", ratios, positive)
    ly = positive("ly", ly)
    xi, gamma, eta0, W0 = positive("xi", xi), finite("gamma", gamma), positive("eta0", eta0), finite("W0", W0)
    # nx = 8 points_per_length (at least 8): the two-mode W is band-limited, 8 points are exact
    points_per_length = positive("points_per_length", points_per_length)
    nx_float = max(8.0, points_per_length * 8)
    # as `solve` counts it: its product grid holds (2 nx + 1) x 17 points (refused here by this name)
    check_memory("points_per_length", 16.0 * 12 * (2 * nx_float + 1) * 17, f"a {nx_float:.3g} x 8 grid")
    nx = max(8, int(round(nx_float)))
    callback("progress", progress)
    spectral, closed = np.empty_like(ratios), np.empty_like(ratios)
    for i, r in enumerate(ratios):
        lx = r * ly
        shape = (nx, 8)
        ds = solve(two_mode_potential((lx, ly), W0), (lx, ly), shape=shape, xi=xi, gamma=gamma, eta0=eta0)
        spectral[i] = ds.attrs["u_kin"]
        closed[i] = two_mode_ukin(lx, ly, xi, gamma, eta0, W0)
        if progress is not None:
            progress()
    return xr.Dataset(
        {"u_kin": ("aspect_ratio", spectral, {"long_name": "u_kin (spectral solver)"}),
         "u_kin_closed_form": ("aspect_ratio", closed, {"equation": "Eq. (ukinpart)"})},
        coords={"aspect_ratio": ("aspect_ratio", ratios, {"long_name": "Lx/Ly"})},
        attrs={"grainflow_version": __version__, "ly": ly, "xi": float(xi), "gamma": float(gamma),
               "eta0": float(eta0), "W0": float(W0)},
    )


def _response_function(response):
    """The callable n1_over_W(|k|) of solve's `response` argument, or None for the default."""
    if response is None or (isinstance(response, str) and response.lower() in ("ns", "navier-stokes")):
        return None
    if isinstance(response, str):
        raise GrainflowInputError(f"response must be None, 'ns', a kinetics.Response, a mapping {{'k', 'n1'}} "
                                  f"or a callable of |k|, got {response!r}")
    if callable(response):
        return response
    table = response if isinstance(response, Mapping) else {"k": getattr(response, "k", None),
                                                            "n1": getattr(response, "n1", None)}
    if table.get("k") is None or table.get("n1") is None:
        raise GrainflowInputError("response must have arrays k and n1 (a kinetics.Response or {'k': ..., 'n1': ...})")
    from ..validation import increasing, numbers

    ks = increasing("response k", numbers("response k", table["k"], minimum_size=1))
    n1 = numbers("response n1", table["n1"], minimum_size=1)
    if n1.shape != ks.shape:
        raise GrainflowInputError(f"response k and n1 have different lengths: {ks.size} and {n1.size}")

    def interpolated(kabs: np.ndarray) -> np.ndarray:
        lo, hi = float(ks[0]), float(ks[-1])
        outside = (kabs < lo * (1 - 1e-12)) | (kabs > hi * (1 + 1e-12))
        if np.any(outside):
            bad = np.unique(kabs[outside])
            raise GrainflowInputError(f"W has modes at |k| = {', '.join(f'{v:.4g}' for v in bad[:5])} outside the "
                                      f"response table's [{lo:.4g}, {hi:.4g}]")
        return np.interp(kabs, ks, n1)

    return interpolated


def _response_on_modes(n1_of_k, kabs: np.ndarray, W_hat: np.ndarray) -> np.ndarray:
    """n1(|k|)/W at every mode of the grid where W has power (elsewhere 0: it multiplies no W),
    the mean mode excluded (a constant W drives nothing)."""
    out = np.zeros(kabs.shape)
    active = (np.abs(W_hat) > 1e-14 * max(float(np.abs(W_hat).max()), 1e-300)) & (kabs > 0)
    if np.any(active):
        values = np.asarray(n1_of_k(kabs[active]), dtype=float)
        if values.shape != (int(active.sum()),) or not np.all(np.isfinite(values)):
            raise GrainflowInputError("the response must give one finite n1/W per wavenumber")
        out[active] = values
    return out
