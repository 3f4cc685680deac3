"""The inverse question: which band-limited potential of a given strength drives the most flow.

To O(W^2) the flow is bilinear in W (Eqs. heatlin, flowlin): with rho[W] the screened
response (Eq. rhonm) and L the Stokes operator (Eqs. omeganm, Snm, unm),

    u = L[grad rho[W1] x grad W2]   at W1 = W2 = W.

Write W = sum_j c_j phi_j over the real Fourier basis phi_j = sqrt(2) cos(k_j.x),
sqrt(2) sin(k_j.x) of the modes |m_x|, |m_y| (, |m_z|) <= `modes` (one of each pair +-m;
the mean of W is inert and left out). The basis is orthonormal in the mean square, so the
l2 norm of W, sqrt(<W^2>), is |c|.

Along a target pattern t (a velocity field), the amplitude A = <u, t> / <t, t> is then a
quadratic form, A = c^T M c, with

    M_ij = <grad rho_i x grad phi_j . phi_t> / <t, t>,   phi_t = -curl t / (eta0 k^4),

built from the solver's bilinear map through its adjoint: <L F, t> = <F, phi_t> for every
source F, with L's Fourier form u_k = i k x F_k/(eta0 k^4) (2D: F the z component). rho_i =
-gamma phi_i / (1 + xi^2 k_i^2) is one mode, so M costs one product per pair of basis
functions, no solve. M is symmetrised, (M + M^T)/2, since only that part enters A. The
largest eigenvalue is the largest amplitude along t over unit-norm W; its eigenvector is
the optimal W (and -W: A is even in W).

u_kin itself (Eq. ukin) is quartic in c: u_kin^2 = c^T G(u) c with G built as M but with
target u and without the normalisation, so its gradient is 2 (G + G^T) c. The ascent
(L-BFGS on the sphere, u_kin^2(c/|c|)) starts from the eigen-solution of the two-mode flow's
pattern, the two-mode W itself, and random W (seeded); the best end point is returned.

norm="max" (max |W| = 1): the objective divided by ||W||_p^(2 or 4), with the smooth
p-norm <|W|^p>^(1/p) raised p = 8, 16, 32, 64 (a continuation: each stage starts from the
last), so the end point maximises the objective over max|W| = 1 up to the p = 64 norm's
0.1-1 % difference from the true maximum, which the result reports (the max is taken on a
4x oversampled grid of the band-limited W).

Every result is checked against the forward solver (`periodic.solve` of the W found): the
amplitude or u_kin the quadratic form gives equals the solver's to 1e-10 (relative).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.fft as sfft
import scipy.optimize as sopt
import xarray as xr

from ... import __version__
from ...errors import GrainflowInputError
from ...grids import coordinates, mesh, wavenumbers
from ...potentials import three_mode_potential, two_mode_potential, two_mode_shape
from ...validation import choice, integer, lengths_for, positive, seed_value
from ..periodic import _resolve_parameters, solve

NORMS = ("l2", "max")
#: the forward check: the quadratic form's value against the solver's (relative)
CHECK_TOLERANCE = 1e-10
#: the p-norm continuation of norm="max"
MAX_NORM_POWERS = (8, 16, 32, 64)
#: modes above this are refused (the basis has (2 modes + 1)^D - 1 functions)
MODES_LIMIT = 12


@dataclass
class Basis:
    """The real Fourier basis of band-limited W on a periodic box (module docstring)."""

    lengths: tuple[float, ...]
    modes: int
    shape: tuple[int, ...]
    #: integer mode vectors m (one per basis function) and cos (0) / sin (1)
    m: np.ndarray
    kind: np.ndarray
    #: (basis, grid...) values and (basis, D, grid...) gradients on the grid
    values: np.ndarray = field(repr=False)
    gradients: np.ndarray = field(repr=False)

    @property
    def size(self) -> int:
        return len(self.kind)

    @property
    def k2(self) -> np.ndarray:
        k = self.m * (2 * np.pi / np.asarray(self.lengths))
        return np.sum(k * k, axis=1)

    def field(self, c: np.ndarray) -> np.ndarray:
        return np.tensordot(c, self.values, axes=1)

    def coefficients_of(self, W: np.ndarray) -> np.ndarray:
        """Least-squares (exact for W in the span) coefficients of a grid field: <W phi_j>."""
        return np.tensordot(self.values, W, axes=W.ndim) / W.size


def fourier_basis(lengths, modes: int, shape=None) -> Basis:
    """The basis of `modes` on `lengths`, sampled on a grid of 4 modes + 2 points per axis
    (default): products of two basis functions and their pairing with a target made of
    such products are then exact on the grid (no aliasing)."""
    modes = integer("modes", modes, minimum=1, maximum=MODES_LIMIT,
                    why=f" (the basis has (2 modes + 1)^D - 1 functions; at most {MODES_LIMIT})")
    dim = len(lengths)
    L = lengths_for("lengths", lengths, dim)
    if shape is None:
        shape = (4 * modes + 2,) * dim
    X = mesh(L, shape)
    ranges = [np.arange(-modes, modes + 1)] * dim
    vectors = np.stack([g.ravel() for g in np.meshgrid(*ranges, indexing="ij")], axis=1)
    # one of each +-m: the first non-zero component positive
    keep = [tuple(v) > tuple(-v) for v in vectors]
    half = vectors[np.asarray(keep)]
    values, grads, ms, kinds = [], [], [], []
    for m in half:
        k = 2 * np.pi * m / np.asarray(L)
        phase = sum(ki * xi for ki, xi in zip(k, X, strict=True))
        c, s = math.sqrt(2) * np.cos(phase), math.sqrt(2) * np.sin(phase)
        values += [c, s]
        grads += [np.stack([-ki * s for ki in k]), np.stack([ki * c for ki in k])]
        ms += [m, m]
        kinds += [0, 1]
    return Basis(tuple(L), modes, tuple(shape), np.asarray(ms), np.asarray(kinds), np.asarray(values),
                 np.asarray(grads))


def _adjoint_field(target: np.ndarray, lengths, eta0: float) -> np.ndarray:
    """phi_t with <L F, t> = <F, phi_t> for every source F: -curl t / (eta0 k^4)
    (2D: a scalar field; 3D: a vector field), on the target's grid."""
    D = target.shape[0]
    shape = target.shape[1:]
    k = wavenumbers(lengths, shape)
    k2 = sum(ki**2 for ki in k)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(k2 > 0, 1.0 / (eta0 * k2**2), 0.0)
    t_hat = [sfft.fftn(c) for c in target]
    if D == 2:
        curl = 1j * k[0] * t_hat[1] - 1j * k[1] * t_hat[0]
        return np.asarray(sfft.ifftn(-curl * inv).real)[None]
    curl = [1j * (k[1] * t_hat[2] - k[2] * t_hat[1]), 1j * (k[2] * t_hat[0] - k[0] * t_hat[2]),
            1j * (k[0] * t_hat[1] - k[1] * t_hat[0])]
    return np.stack([sfft.ifftn(-c * inv).real for c in curl])


def pairing_matrix(basis: Basis, target: np.ndarray, *, xi: float, gamma: float, eta0: float) -> np.ndarray:
    """G_ij = <u[phi_i, phi_j] . t> (grid means), u[W1, W2] = L[grad rho[W1] x grad W2]: the
    solver's bilinear map paired with `target` (D arrays on the basis grid), unsymmetrised."""
    D = len(basis.lengths)
    target = np.asarray(target, dtype=float)
    if target.shape != (D, *basis.shape):
        raise GrainflowInputError(f"target must be {D} arrays of shape {basis.shape}, got {target.shape}")
    phi = _adjoint_field(target, basis.lengths, eta0)
    scale = -gamma / (1.0 + xi**2 * basis.k2)          # rho_i = scale_i phi_i (Eq. rhonm)
    g = basis.gradients.reshape(basis.size, D, -1)      # (basis, D, points)
    r = scale[:, None, None] * g                        # grad rho_i
    phi = phi.reshape(phi.shape[0], -1)
    points = g.shape[-1]
    if D == 2:  # (grad rho_i x grad phi_j)_z phi_t
        G = (r[:, 0] * phi[0]) @ g[:, 1].T - (r[:, 1] * phi[0]) @ g[:, 0].T
    else:
        G = np.zeros((basis.size, basis.size))
        for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):  # component a of r x g = r_b g_c - r_c g_b
            G += (r[:, b] * phi[a]) @ g[:, c].T - (r[:, c] * phi[a]) @ g[:, b].T
    return G / points


def _flow(basis: Basis, c: np.ndarray, *, xi: float, gamma: float, eta0: float) -> xr.Dataset:
    return solve(basis.field(c), basis.lengths, xi=xi, gamma=gamma, eta0=eta0)


def _velocity(ds: xr.Dataset, D: int) -> np.ndarray:
    return np.stack([ds[f"u{a}"].values for a in "xyz"[:D]])


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """<a . b>: the grid mean of the dot product of two (D, grid...) vector fields."""
    return float(np.sum(a * b)) / a[0].size


def _oversampled_max(basis: Basis, c: np.ndarray) -> float:
    """max |W| of the band-limited W on a 4x finer grid (within ~1e-3 of the true maximum);
    the fine basis is built once per basis (the max-norm ascent asks many times)."""
    fine = basis.__dict__.get("_fine")
    if fine is None:
        fine = basis.__dict__["_fine"] = fourier_basis(basis.lengths, basis.modes,
                                                       shape=tuple(4 * n for n in basis.shape))
    return float(np.abs(fine.field(c)).max())


@dataclass
class OptimalPotential:
    """The optimal band-limited W (JSON form: `to_dict()`; grid and flow: `dataset`)."""

    lengths: tuple[float, ...]
    modes: int
    norm: str
    objective: str                  # "target" or "u_kin"
    W: np.ndarray = field(repr=False)
    coefficients: np.ndarray = field(repr=False)
    basis_modes: np.ndarray = field(repr=False)
    basis_kind: np.ndarray = field(repr=False)
    u_kin: float
    amplitude: float | None         # along the target (objective "target")
    u_kin_two_mode: float           # the paper's W (2D; 3D: three-mode) of the same norm
    gain: float                     # u_kin / u_kin_two_mode (inf where the reference gives no flow)
    amplitude_two_mode: float | None
    amplitude_gain: float | None
    eigenvalues: np.ndarray | None = field(default=None, repr=False)
    check_relative_error: float = float("nan")
    starts: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    max_abs_W: float = float("nan")
    rms_W: float = float("nan")
    xi: float = float("nan")
    gamma: float = float("nan")
    eta0: float = float("nan")
    flow: xr.Dataset | None = field(default=None, repr=False)
    #: "perturbative" (the O(W^2) flow, W of unit norm) or "hydro" (the nonlinear steady
    #: flow of `hydro.optimal_convection_hydro`, W of rms `rms`; u_kin and gain at that rms)
    model: str = "perturbative"
    rms: float | None = None
    #: hydro: the O(W^2) flow of the W found, and the O(W^2) optimum's own gain
    u_kin_perturbative: float | None = None
    gain_perturbative: float | None = None
    hydro_solves: int = 0
    hydro_failures: int = 0
    #: hydro: the density-weighted mean flow (net current) of the steady state
    mean_flow: list[float] | None = None

    def to_dict(self) -> dict[str, Any]:
        terms = [{"m": [int(v) for v in m], "kind": "cos" if k == 0 else "sin", "coefficient": float(c)}
                 for m, k, c in zip(self.basis_modes, self.basis_kind, self.coefficients, strict=True)
                 if abs(c) > 1e-12]
        return {"lengths": list(self.lengths), "modes": self.modes, "norm": self.norm, "objective": self.objective,
                "u_kin": self.u_kin, "amplitude": self.amplitude, "u_kin_two_mode": self.u_kin_two_mode,
                "gain": self.gain if math.isfinite(self.gain) else None,
                "amplitude_two_mode": self.amplitude_two_mode,
                "amplitude_gain": (self.amplitude_gain if self.amplitude_gain is None or math.isfinite(self.amplitude_gain)
                                   else None),
                "check_relative_error": self.check_relative_error, "max_abs_W": self.max_abs_W,
                "rms_W": self.rms_W, "xi": self.xi, "gamma": self.gamma, "eta0": self.eta0,
                "seconds": self.seconds, "starts": self.starts, "model": self.model, "rms": self.rms,
                "u_kin_perturbative": self.u_kin_perturbative, "gain_perturbative": self.gain_perturbative,
                "hydro_solves": self.hydro_solves, "hydro_failures": self.hydro_failures, "mean_flow": self.mean_flow,
                "basis": "sqrt(2) cos(k.x), sqrt(2) sin(k.x), |m_i| <= modes", "terms": terms}

    def dataset(self) -> xr.Dataset:
        ds = self.flow.copy() if self.flow is not None else xr.Dataset()
        attrs = {k: v for k, v in self.to_dict().items() if isinstance(v, int | float | str)}
        ds.attrs.update(attrs, title="grainflow optimal potential", grainflow_version=__version__)
        return ds


def reference_potential(lengths, norm: str, shape) -> np.ndarray:
    """The paper's W of unit norm on a grid: two-mode (Eq. Wpart) in 2D (rms = W0,
    max = 2 W0), three-mode in 3D (rms = W0 sqrt(3/2), max = 3 W0)."""
    make = two_mode_potential if len(lengths) == 2 else three_mode_potential
    W = make(lengths, 1.0)(*mesh(lengths, shape))
    return W / (math.sqrt(float(np.mean(W * W))) if norm == "l2" else float(np.abs(W).max()))


def _reference(basis: Basis, norm: str, *, xi, gamma, eta0, target) -> tuple[float, float | None]:
    """u_kin (and amplitude along target) of `reference_potential`."""
    D = len(basis.lengths)
    ds = solve(reference_potential(basis.lengths, norm, basis.shape), basis.lengths, xi=xi, gamma=gamma, eta0=eta0)
    amp = None
    if target is not None:
        u = _velocity(ds, D)
        amp = _dot(u, target) / _dot(target, target)
    return float(ds.attrs["u_kin"]), amp


def _two_mode_pattern(basis: Basis) -> tuple[np.ndarray, np.ndarray]:
    """The paper's four-vortex flow shape (Eq. upart) on the basis grid (2D)."""
    x, y = coordinates(basis.lengths, basis.shape)
    return two_mode_shape(x, y, basis.lengths)


def _target_array(target, basis: Basis) -> np.ndarray | None:
    D = len(basis.lengths)
    if target is None or (isinstance(target, str) and target == "u_kin"):
        return None
    if isinstance(target, str):
        if target != "two-mode":
            raise GrainflowInputError(f"target must be 'u_kin', 'two-mode' or D velocity arrays, got {target!r}")
        if D != 2:
            raise GrainflowInputError("target='two-mode' is the 2D two-mode flow: give a 3D target as arrays")
        return np.stack(_two_mode_pattern(basis))
    if callable(target):
        target = target(*mesh(basis.lengths, basis.shape))
    arr = np.asarray(target, dtype=float)
    if arr.shape != (D, *basis.shape):
        raise GrainflowInputError(f"target must be {D} arrays of shape {basis.shape} (the grid of 4 modes + 2 "
                                  f"points per axis), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or not np.any(arr):
        raise GrainflowInputError("target must be finite and not zero everywhere")
    return arr


def optimal_convection(lengths, *, modes: int = 2, state=None, xi: float | None = None, gamma: float | None = None,
                       eta0: float | None = None, norm: str = "l2", target=None, starts: int = 4,
                       seed: int = 0) -> OptimalPotential:
    """The band-limited W of unit norm (rms W = 1 for "l2", max |W| = 1 for "max") that
    maximises the O(W^2) flow: along `target` ("two-mode": the paper's four-vortex flow, or
    D velocity arrays on the basis grid, or a callable of the coordinates; its largest
    eigenvalue and eigenvector, module docstring), or u_kin itself (target None or
    "u_kin": an ascent from `starts` starting points, the eigen-solution among them).
    Coefficients from `state` (xi, gamma, eta0 by Eqs. corr, gamma) or given. Eqs. (rhonm),
    (Bsource), (omeganm), (unm), (ukin)."""
    t0 = time.perf_counter()
    xi, gamma, eta0, _ = _resolve_parameters(xi, gamma, eta0, state)
    norm = choice("norm", norm, NORMS)
    starts = integer("starts", starts, minimum=1, maximum=64)
    seed = seed_value("seed", seed)
    dim = len(lengths) if hasattr(lengths, "__len__") and not isinstance(lengths, str) else 0
    if dim not in (2, 3):
        raise GrainflowInputError(f"lengths must be (Lx, Ly) or (Lx, Ly, Lz), got {lengths!r}")
    L = tuple(positive(f"lengths[{i}]", v) for i, v in enumerate(lengths))
    basis = fourier_basis(L, modes)
    t = _target_array(target, basis)
    coeff = dict(xi=xi, gamma=gamma, eta0=eta0)
    runs: list[dict] = []
    eig = None
    if t is not None:
        M = pairing_matrix(basis, t, **coeff) / _dot(t, t)
        Msym = 0.5 * (M + M.T)
        eig, vecs = np.linalg.eigh(Msym)
        c = vecs[:, -1]
        if norm == "max":
            def quadratic(v):
                return float(v @ Msym @ v), 2 * Msym @ v
            options = [c, _max_norm_ascent(basis, c, quadratic, degree=2)]
            c = max(options, key=lambda v: quadratic(v / _oversampled_max(basis, v))[0])
        objective = "target"
    else:
        c = _ukin_ascent(basis, coeff, norm, starts, seed, runs)
        objective = "u_kin"
    c = c / (_oversampled_max(basis, c) if norm == "max" else np.linalg.norm(c))
    max_abs = _oversampled_max(basis, c)
    flow = _flow(basis, c, **coeff)
    u = _velocity(flow, dim)
    u_kin = float(flow.attrs["u_kin"])
    amplitude = None
    if t is not None:
        amplitude = _dot(u, t) / _dot(t, t)
        form_value = float(c @ Msym @ c)
        assert eig is not None
        # relative to the form's scale (its largest |eigenvalue|): an amplitude may be ~0
        check = abs(form_value - amplitude) / max(float(np.abs(eig).max()), 1e-300)
    else:
        G = pairing_matrix(basis, u, **coeff)
        form_value = float(c @ G @ c)
        check = abs(form_value - _dot(u, u)) / max(_dot(u, u), 1e-300)
    if check > CHECK_TOLERANCE:
        raise GrainflowInputError(f"internal check failed: the quadratic form and the forward solver differ by "
                                  f"{check:.2e} (relative)")
    ref_u, ref_amp = _reference(basis, norm, target=t, **coeff)
    gain = u_kin / ref_u if ref_u > 1e-14 * max(u_kin, 1e-300) else math.inf
    amp_gain = None
    if amplitude is not None and ref_amp is not None:
        amp_gain = amplitude / ref_amp if abs(ref_amp) > 1e-12 * abs(amplitude) else math.inf
    W = basis.field(c)
    return OptimalPotential(L, basis.modes, norm, objective, W, c, basis.m, basis.kind, u_kin, amplitude, ref_u, gain,
                            ref_amp, amp_gain, eig, check, runs, time.perf_counter() - t0,
                            max_abs, float(np.sqrt(np.mean(W * W))), xi, gamma, eta0, flow)


def _ukin_ascent(basis: Basis, coeff: dict, norm: str, starts: int, seed: int, runs: list) -> np.ndarray:
    """Maximise u_kin^2(c/|c|) (L-BFGS) from the two-mode pattern's eigen-solution (2D), the
    paper's W (two-mode / three-mode) and random W; the best end point."""
    D = len(basis.lengths)

    def value_grad(c):
        flow = _flow(basis, c, **coeff)
        u = _velocity(flow, D)
        G = pairing_matrix(basis, u, **coeff)
        return _dot(u, u), 2 * (G + G.T) @ c

    def sphere(c):
        r = np.linalg.norm(c)
        f, g = value_grad(c / r)
        # d/dc f(c/|c|) = (g - (g.c_hat) c_hat) / |c|
        ch = c / r
        return -f, -(g - (g @ ch) * ch) / r

    candidates = []
    if D == 2:
        t = np.stack(_two_mode_pattern(basis))
        M = pairing_matrix(basis, t, **coeff)
        candidates.append(("eigen-solution of the two-mode flow", np.linalg.eigh(0.5 * (M + M.T))[1][:, -1]))
    make = two_mode_potential if D == 2 else three_mode_potential
    candidates.append(("the paper's W", basis.coefficients_of(make(basis.lengths, 1.0)(*mesh(basis.lengths,
                                                                                          basis.shape)))))
    rng = np.random.default_rng(seed)
    while len(candidates) < starts:
        candidates.append((f"random {len(candidates)}", rng.normal(size=basis.size)))
    best, best_value = None, -math.inf
    for label, c0 in candidates[:max(starts, 1)]:
        c0 = c0 / np.linalg.norm(c0)
        res = sopt.minimize(sphere, c0, jac=True, method="L-BFGS-B", options={"maxiter": 300, "gtol": 1e-12})
        c = res.x / np.linalg.norm(res.x)
        if norm == "max":
            # the continuation is a local ascent: keep the better of its end point and of
            # the l2 optimum rescaled to max |W| = 1 (a feasible point it must not lose to)
            options = [c, _max_norm_ascent(basis, c, value_grad, degree=4)]
            scored = [(value_grad(v / _oversampled_max(basis, v))[0], v) for v in options]
            value, c = max(scored, key=lambda pair: pair[0])
        else:
            value = -float(res.fun)
        runs.append({"start": label, "u_kin_squared": value, "iterations": int(res.nit)})
        if value > best_value:
            best, best_value = c, value
    assert best is not None
    return best


def _max_norm_ascent(basis: Basis, c: np.ndarray, value_grad, *, degree: int) -> np.ndarray:
    """Maximise f(c) / ||W(c)||_p^degree over the p-norm continuation MAX_NORM_POWERS."""
    P = basis.values.reshape(basis.size, -1)

    def objective(c, p):
        f, g = value_grad(c)
        w = c @ P
        a = np.abs(w)
        mp = float(np.mean(a**p))
        norm_p = mp ** (1.0 / p)
        dnorm = mp ** (1.0 / p - 1.0) * (P @ (a ** (p - 1) * np.sign(w))) / w.size
        val = f / norm_p**degree
        grad = g / norm_p**degree - degree * f / norm_p ** (degree + 1) * dnorm
        return -val, -grad

    for p in MAX_NORM_POWERS:
        res = sopt.minimize(objective, c, args=(p,), jac=True, method="L-BFGS-B",
                            options={"maxiter": 300, "gtol": 1e-12})
        c = res.x / np.linalg.norm(res.x)
    return c


def convection_gains(*, aspect_ratios=(1.0, 1.6, 2.0, 3.0, 4.0), xis=(0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0),
                     ly: float = 30.0, modes: int = 2, state=None, xi_aspect: float = 2.0,
                     progress=None) -> xr.Dataset:
    """The u_kin gain of the optimal W (l2 norm) over the two-mode W of the same norm,
    versus Lx/Ly (at the state's xi, or xi = 3 without a state; gamma = eta0 = 1 then) and
    versus xi at Lx/Ly = `xi_aspect` (gamma = eta0 = 1), with the time per optimisation.
    At Lx/Ly = 1 the two-mode W drives no O(W^2) flow: its gain is inf, u_kin is reported."""
    if state is not None:
        coeff: dict = {"state": state}
    else:
        coeff = dict(xi=3.0, gamma=1.0, eta0=1.0)
    rows = []
    for r in aspect_ratios:
        res = optimal_convection((positive("aspect ratio", r) * ly, ly), modes=modes, **coeff)
        rows.append((res.u_kin, res.u_kin_two_mode, res.gain, res.seconds))
        if progress:
            progress()
    xi_rows = []
    for x in xis:
        res = optimal_convection((xi_aspect * ly, ly), modes=modes, xi=positive("xi", x), gamma=1.0, eta0=1.0)
        xi_rows.append((res.u_kin, res.u_kin_two_mode, res.gain, res.seconds))
        if progress:
            progress()
    a, x = np.asarray(rows).reshape(-1, 4), np.asarray(xi_rows).reshape(-1, 4)
    return xr.Dataset(
        {"u_kin_optimal": ("aspect_ratio", a[:, 0]), "u_kin_two_mode": ("aspect_ratio", a[:, 1]),
         "gain": ("aspect_ratio", a[:, 2]), "seconds": ("aspect_ratio", a[:, 3]),
         "u_kin_optimal_xi": ("xi", x[:, 0]), "u_kin_two_mode_xi": ("xi", x[:, 1]), "gain_xi": ("xi", x[:, 2]),
         "seconds_xi": ("xi", x[:, 3])},
        coords={"aspect_ratio": ("aspect_ratio", np.asarray(aspect_ratios, dtype=float)),
                "xi": ("xi", np.asarray(xis, dtype=float))},
        attrs={"ly": ly, "modes": modes, "xi_aspect": xi_aspect, "norm": "l2", "grainflow_version": __version__,
               "coefficients": "the state's" if state is not None else "xi = 3, gamma = eta0 = 1"})


