"""The W of given rms whose *nonlinear* steady flow (`grainflow.hydro`) is strongest, and
where the O(W^2) optimum stops being a guide (issue 37).

The O(W^2) optimum (`convection.optimal_convection`) maximises a flow that is quadratic in
W. At the paper's gas on 960 x 240 its flow is the box's longest shear mode, fed by a nearly
cancelling source and amplified as k^-4: the expansion's radius of convergence is far below
the rms it is designed for (the nonlinear hydrodynamics gives 0.86 of its O(W^2) flow at
rms 0.05 and 0.07 at rms 0.5). Here the objective is the steady state of Eqs. (contfull) -
(Gfull) itself:

    maximise u_kin[hydro steady state of W]   over W = rms * sum_j c_j phi_j / |c|,

phi_j the real Fourier basis of `convection.fourier_basis` (|m_x|, |m_y| <= modes,
orthonormal in the mean square, so rms W = rms exactly), u_kin = sqrt(sum n u^2 / sum n)
(Eq. ukin, with the local density, as `hydro.steady_state` reports it).

The gradient is exact (to the Krylov tolerance), by forward sensitivities of the converged
Newton system of `hydro.newton.LogForm`: R(y; W) = 0 gives J dy/dc_j = -dR/dc_j, and R is
affine in W (W enters only through n grad W), so dR/dc_j = R(y; W + phi_j) - R(y; W)
exactly. Each of the basis' columns is one GMRES solve with the Jacobian-vector products
of the Newton iteration and its LU preconditioner at tau -> inf; then d(u_kin^2)/dc_j =
(d u_kin^2/dy) . dy/dc_j. A test checks it against central differences of full solves.
Each W is solved from the barometric state at rest (never from the last W's state: the
uniform flow is a near-null direction of the steady equations, pinned by a drag of order
W^2, and a warm start can end on a spurious drift within the tolerance).

The strongest nonlinear flow can be a net current: a W that breaks x -> -x and is nearly
one-dimensional (a ratchet) pumps the gas along the box, a uniform flow that the O(W^2)
theory has no room for (its k = 0 mode is excluded) and that builds up on the slow time
N m / zeta_W of the W-drag. The result reports that mean flow (`mean_flow`) beside u_kin;
`mean_flow=False` maximises the flow relative to it instead.

L-BFGS on the sphere (as `convection._ukin_ascent`) from the O(W^2) optimum and the
two-mode W (Eq. Wpart) of the same rms; the better end point is returned.
`hydro_gains` scans rms and reports, at each, the gain over the two-mode W of the hydro
optimum and of the O(W^2) optimum, beside the O(W^2) gain; `perturbative_validity` is the
rms at which the O(W^2) optimum's nonlinear flow falls below `level` (0.9) of its O(W^2)
flow: the radius within which that design can be trusted.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.optimize as sopt
import scipy.sparse.linalg as spla
import xarray as xr

from ... import __version__
from ...errors import GrainflowError, GrainflowInputError
from ...validation import integer, positive, shape_of
from .convection import Basis, OptimalPotential, fourier_basis, optimal_convection, reference_potential

#: the hydrodynamic grid by default (u_kin of the O(W^2) optimum at rms 0.5, 960 x 240, the
#: paper's gas: 6.02e-4 on 64 x 16, 6.07e-4 on 32 x 8; issue 37: identical on 128 x 32)
HYDRO_SHAPE = (64, 16)
#: the rms values of `hydro_gains` by default (issue 37: 0.05 ... 2)
GAIN_RMS = (0.05, 0.1, 0.25, 0.5, 1.0, 2.0)
#: GMRES tolerance of the sensitivities (relative): the gradient then agrees with central
#: differences of full solves to ~1e-4
SENSITIVITY_RTOL = 1e-7
#: the steady solver's tolerance inside the ascent (max scaled rate of change) at rms W >=
#: TOL_RMS; below, it shrinks as rms^2 (the flow does: an absolute tolerance of 1e-9 leaves
#: velocity errors ~1e-7 on the paper's 960 x 240 box, the whole flow at rms 1e-3), to TOL_FLOOR
HYDRO_TOL = 1e-9
TOL_RMS = 0.05
TOL_FLOOR = 1e-13


@dataclass
class HydroSolve:
    """One converged steady state: u_kin (Eq. ukin), the density-weighted mean flow U and
    u_kin of the flow relative to it, sqrt(u_kin^2 - |U|^2)."""

    W: np.ndarray = field(repr=False)
    dataset: xr.Dataset = field(repr=False)
    u_kin: float = float("nan")
    mean_flow: tuple[float, float] = (float("nan"), float("nan"))
    seconds: float = 0.0

    @property
    def u_kin_relative(self) -> float:
        return math.sqrt(max(self.u_kin**2 - self.mean_flow[0] ** 2 - self.mean_flow[1] ** 2, 0.0))

    def objective(self, mean_flow: bool) -> float:
        """u_kin (mean flow included: what MD's u_kin measures) or u_kin relative to it."""
        return self.u_kin if mean_flow else self.u_kin_relative


def _mean_flow(ds: xr.Dataset) -> tuple[float, float]:
    n = ds["n"].values
    return (float(np.sum(n * ds["ux"].values) / np.sum(n)), float(np.sum(n * ds["uy"].values) / np.sum(n)))


class HydroFlow:
    """u_kin of the steady nonlinear flow of W = rms c/|c| and its exact gradient (module
    docstring), every solve from the barometric state at rest."""

    def __init__(self, basis: Basis, gas, *, n0: float, shape, tol: float = HYDRO_TOL, mean_flow: bool = True):
        from ...hydro.transport import transport_model

        self.basis, self.gas, self.n0, self.shape, self.tol = basis, gas, n0, tuple(shape), tol
        self.mean_flow = mean_flow
        self.T0 = float(getattr(gas, "steady_temperature", 1.0))
        self.m = transport_model(gas).mass
        self.solves = 0
        self.failures = 0

    def solve(self, W: np.ndarray) -> HydroSolve:
        """The steady state of W (raises `SolverError` if the solver cannot reach it)."""
        from ...hydro import steady_state

        t0 = time.perf_counter()
        # always from the barometric start at rest: a warm start carries the last W's mean
        # flow, and the uniform flow is a near-null direction of the steady equations (W pins
        # it by a drag of order W^2 only), so Newton can end on a spurious drift within tol
        rms = math.sqrt(float(np.mean(W * W)))
        tol = max(self.tol * min(1.0, (rms / TOL_RMS) ** 2), TOL_FLOOR)
        ds = steady_state(W, self.basis.lengths, self.gas, n0=self.n0, shape=self.shape, tol=tol,
                          time_budget=300.0)
        self.solves += 1
        return HydroSolve(W, ds, float(ds.attrs["u_kin"]), _mean_flow(ds), time.perf_counter() - t0)

    def u_kin_squared_gradient(self, solved: HydroSolve) -> np.ndarray:
        """d(objective^2)/dc_j at the converged state (forward sensitivities): u_kin^2, or
        u_kin^2 - |U|^2 without the mean flow."""
        from ...hydro.conservative import ConservativeForm, State
        from ...hydro.newton import LogForm

        lengths, gas, shape = self.basis.lengths, self.gas, self.shape
        system = LogForm(ConservativeForm(solved.W, lengths, gas, shape), self.n0, self.T0)
        ds, m = solved.dataset, self.m
        n = ds["n"].values
        y = system.pack(State(n, m * n * ds["ux"].values, m * n * ds["uy"].values, ds["T"].values))
        R0 = system.residual(y)
        N, size = system.N, y.size
        precondition = system.preconditioner(system.bordered_jacobian(y), system.weights(y), 1e14)
        scale = 1e-7 * (1.0 + float(np.linalg.norm(y)))

        def minus_jv(v):
            nv = float(np.linalg.norm(v))
            if nv == 0.0:
                return np.zeros_like(v)
            e = scale / nv
            return -(system.residual(y + e * v) - R0) / e

        A = spla.LinearOperator((size, size), matvec=minus_jv)
        M = spla.LinearOperator((size, size), matvec=precondition)
        # d(u_kin^2)/dy: u_kin^2 = c^2 sum e^s (ux^2 + uy^2) / sum e^s (Eq. ukin)
        s, ux, uy, _ = (system.filter(f) for f in system.fields(y))
        w, c2 = np.exp(s), system.c**2
        B = float(w.sum())
        A2 = float((w * (ux**2 + uy**2)).sum()) * c2
        dy = np.zeros(size)
        dy[:N] = (w * (ux**2 + uy**2) * c2 / B - A2 * w / B**2).ravel()
        dy[N:2 * N] = (2 * w * ux * c2 / B).ravel()
        dy[2 * N:3 * N] = (2 * w * uy * c2 / B).ravel()
        if not self.mean_flow:  # minus |U|^2, U = c sum(w u) / sum(w)
            for k, u in ((1, ux), (2, uy)):
                U = system.c * float((w * u).sum()) / B
                dy[:N] -= (2 * U * system.c * (w * u / B - float((w * u).sum()) * w / B**2)).ravel()
                dy[k * N:(k + 1) * N] -= (2 * U * system.c * w / B).ravel()
        grad = np.zeros(self.basis.size)
        for j in range(self.basis.size):
            # the same system with W + phi_j: W enters the rows only through the solver's grad W,
            # so a shallow copy with that solver swapped (no new Jacobian pattern) gives the rows
            shifted = copy.copy(system)
            shifted.solver = ConservativeForm(solved.W + self.basis.values[j], lengths, gas, shape)
            dR = shifted.residual(y) - R0   # exact: R is affine in W
            x, _ = spla.gmres(A, dR, M=M, rtol=SENSITIVITY_RTOL, restart=80, maxiter=5)
            grad[j] = float(dy @ x)
        return grad


def _on_sphere(flow: HydroFlow, rms: float, unit: float, history: list, progress: Callable | None):
    """-(f(rms c/|c|)/unit)^2 and its gradient in c, f the objective (a failed solve counts
    as no flow). The scale `unit` matters: L-BFGS-B's stopping test is absolute below 1."""
    from ...hydro import SolverError

    def fun(c):
        r = float(np.linalg.norm(c))
        ch = c / r
        try:
            solved = flow.solve(flow.basis.field(rms * ch))
        except (SolverError, GrainflowInputError):
            flow.failures += 1
            history.append({"u_kin": None, "failed": True})
            return 0.0, np.zeros_like(c)
        g = rms * flow.u_kin_squared_gradient(solved)        # d/d(ch) of f^2(rms ch)
        value = solved.objective(flow.mean_flow)
        history.append({"u_kin": solved.u_kin, "objective": value})
        if progress is not None:
            progress(len(history), value)
        return -(value / unit) ** 2, -(g - (g @ ch) * ch) / (r * unit**2)
    return fun


def _check_gas(gas) -> None:
    """A 2D gas with a density and a homogeneous reference state (a `DeltaModel`)."""
    if not (hasattr(gas, "reference_state") and hasattr(gas, "density")):
        raise GrainflowInputError(f"gas must be a DeltaModel (its density and transport at that density), got "
                                  f"{type(gas).__name__}")
    dim = getattr(gas, "dim", 2)
    if dim != 2:
        raise GrainflowInputError(f"gas is {dim}D but the hydrodynamic optimum is 2D: DeltaModel(..., dim=2)")


def optimal_convection_hydro(lengths, gas, *, rms: float, modes: int = 2, shape=HYDRO_SHAPE, maxiter: int = 40,
                             mean_flow: bool = True, progress: Callable | None = None) -> OptimalPotential:
    """The W of rms `rms` (Fourier modes <= `modes`) whose steady nonlinear flow on the
    periodic box `lengths` (2D) has the largest u_kin, for the gas `gas` (a 2D `DeltaModel`
    at its density): L-BFGS on the sphere with the exact gradient (module docstring), from
    the O(W^2) optimum and the two-mode W of the same rms. Its gain is over the two-mode W's
    nonlinear flow at the same rms; `u_kin_perturbative` is the O(W^2) flow of the W found,
    `mean_flow` the net current U of its steady state. mean_flow=False maximises (and
    reports as u_kin) the flow relative to U, sqrt(u_kin^2 - |U|^2), instead.
    `progress(evaluation, objective)` is called after every solve. Eqs. (contfull) - (Gfull), (ukin)."""
    from ...hydro import SolverError

    t0 = time.perf_counter()
    _check_gas(gas)
    if len(lengths) != 2:
        raise GrainflowInputError(f"lengths must be (Lx, Ly): the hydrodynamic solver is 2D, got {lengths!r}")
    rms = positive("rms", rms)
    maxiter = integer("maxiter", maxiter, minimum=1)
    shape = shape_of("shape", shape, ndim=(2,), minimum=8)
    n0 = float(gas.density)
    state = gas.reference_state()
    perturbative = optimal_convection(lengths, modes=modes, state=state)
    basis = fourier_basis(perturbative.lengths, modes, shape=shape)
    flow = HydroFlow(basis, gas, n0=n0, shape=shape, mean_flow=bool(mean_flow))
    W_two = reference_potential(basis.lengths, "l2", shape)
    c_two = basis.coefficients_of(W_two)
    try:
        two_mode = flow.solve(rms * W_two)
    except SolverError as exc:
        raise GrainflowError(f"rms = {rms:g}: the two-mode W of this rms has no steady state on the {shape} grid "
                             f"({exc}); use a weaker rms or a finer shape") from None
    runs: list[dict] = []
    best, best_value = None, -math.inf
    for label, c0 in (("the O(W^2) optimum", perturbative.coefficients), ("the two-mode W", c_two)):
        history: list[dict] = []
        fun = _on_sphere(flow, rms, two_mode.objective(flow.mean_flow), history, progress)
        c0 = c0 / np.linalg.norm(c0)
        start_value = -fun(c0)[0]
        res = sopt.minimize(fun, c0, jac=True, method="L-BFGS-B", options={"maxiter": maxiter, "gtol": 1e-14})
        c = res.x / np.linalg.norm(res.x)
        value = -fun(c)[0]
        unit = two_mode.objective(flow.mean_flow)
        runs.append({"start": label, "u_kin_start": unit * math.sqrt(max(start_value, 0.0)),
                     "u_kin": unit * math.sqrt(max(value, 0.0)), "iterations": int(res.nit), "solves": len(history),
                     "history": [h.get("objective") for h in history]})
        if value > best_value:
            best, best_value = c, value
    assert best is not None
    solved = flow.solve(basis.field(rms * best))
    from ..periodic import solve as perturbative_solve
    pert = perturbative_solve(basis.field(rms * best), basis.lengths, state=state)
    u_pert = float(pert.attrs["u_kin"])
    W = basis.field(rms * best)
    value, reference = solved.objective(flow.mean_flow), two_mode.objective(flow.mean_flow)
    # the check: the W found, solved afresh, gives the ascent's best value
    best_u = reference * math.sqrt(max(best_value, 0.0))
    check = abs(value - best_u) / max(value, 1e-300)
    return OptimalPotential(
        basis.lengths, modes, "l2", "u_kin" if mean_flow else "u_kin_relative", W, rms * best, basis.m, basis.kind,
        value, None, reference, value / reference, None, None, None, check, runs, time.perf_counter() - t0,
        float(np.abs(W).max()), float(np.sqrt(np.mean(W * W))), perturbative.xi, perturbative.gamma,
        perturbative.eta0, solved.dataset, model="hydro", rms=rms, u_kin_perturbative=u_pert,
        gain_perturbative=perturbative.gain, hydro_solves=flow.solves, hydro_failures=flow.failures,
        mean_flow=list(solved.mean_flow))


def perturbative_validity(lengths, gas, *, modes: int = 2, shape=HYDRO_SHAPE, level: float = 0.9,
                          rms_range=(0.01, 2.0), tolerance: float = 0.02) -> dict[str, Any]:
    """The rms up to which the O(W^2) optimum's nonlinear flow stays within `level` of its
    O(W^2) flow, level <= ratio <= 1/level (bisection in ln rms to `tolerance` relative;
    the flow ~ rms^2 at small rms): the radius within which the O(W^2) design is a guide.
    The ratio compares like with like: the nonlinear flow relative to its net current (the
    O(W^2) theory has no k = 0 mode; the current is reported apart, `currents`). Returns
    {"rms", "level", "ratios", "currents"} (at every rms tried); rms None when the ratio stays
    within the band up to rms_range[1], and rms_range[0] when it is outside already there."""
    _check_gas(gas)
    level = positive("level", level)
    if not level < 1.0:
        raise GrainflowInputError(f"level must be below 1, got {level!r}")
    low, high = (positive("rms_range[0]", rms_range[0]), positive("rms_range[1]", rms_range[1]))
    if not low < high:
        raise GrainflowInputError(f"rms_range must be increasing, got {rms_range!r}")
    shape = shape_of("shape", shape, ndim=(2,), minimum=8)
    opt = optimal_convection(lengths, modes=modes, state=gas.reference_state())
    basis = fourier_basis(opt.lengths, modes, shape=shape)
    flow = HydroFlow(basis, gas, n0=float(gas.density), shape=shape)
    c = opt.coefficients / np.linalg.norm(opt.coefficients)
    ratios: dict[float, float | None] = {}
    currents: dict[float, list[float] | None] = {}

    def within(r: float) -> bool:
        from ...hydro import SolverError
        try:
            solved = flow.solve(basis.field(r * c))
        except (SolverError, GrainflowInputError):
            ratios[r], currents[r] = None, None
            return False
        value = solved.u_kin_relative / (opt.u_kin * r * r)
        ratios[r], currents[r] = value, list(solved.mean_flow)
        return level <= value <= 1.0 / level

    def result(rms):
        return {"rms": rms, "level": level, "ratios": ratios, "currents": currents}

    if not within(low):
        return result(low)
    if within(high):
        return result(None)
    while high / low > 1.0 + tolerance:
        mid = math.sqrt(low * high)
        low, high = (mid, high) if within(mid) else (low, mid)
    return result(math.sqrt(low * high))


def hydro_gains(lengths, gas, *, rms=GAIN_RMS, modes: int = 2, shape=HYDRO_SHAPE, maxiter: int = 40,
                progress: Callable | None = None) -> xr.Dataset:
    """Against rms: the nonlinear u_kin of the hydro optimum, of the O(W^2) optimum and of the
    two-mode W (all at that rms), their gains over the two-mode W, and the O(W^2) gain (one
    number: the expansion's gain at every rms), each optimum's net current and coefficients
    (the basis of `fourier_basis(lengths, modes)`). `progress(done, total)` after each rms."""
    _check_gas(gas)
    values = np.asarray([positive(f"rms[{i}]", r) for i, r in enumerate(rms)], dtype=float)
    if values.size == 0:
        raise GrainflowInputError("rms must hold at least one value")
    rows, coefficients, currents = [], [], []
    for i, r in enumerate(values):
        res = optimal_convection_hydro(lengths, gas, rms=float(r), modes=modes, shape=shape, maxiter=maxiter)
        coefficients.append(res.coefficients)
        currents.append(res.mean_flow)
        start = next(run for run in res.starts if run["start"] == "the O(W^2) optimum")
        rows.append((res.u_kin, start["u_kin_start"], res.u_kin_two_mode, res.u_kin_perturbative, res.seconds,
                     res.gain_perturbative))
        if progress is not None:
            progress(i + 1, values.size)
    a = np.asarray(rows, dtype=float)
    return xr.Dataset(
        {"u_kin_hydro_optimum": ("rms", a[:, 0]), "u_kin_perturbative_optimum": ("rms", a[:, 1]),
         "u_kin_two_mode": ("rms", a[:, 2]), "gain_hydro_optimum": ("rms", a[:, 0] / a[:, 2]),
         "gain_perturbative_optimum": ("rms", a[:, 1] / a[:, 2]),
         "gain_perturbative_theory": ("rms", a[:, 5]),
         "u_kin_perturbative_of_hydro_optimum": ("rms", a[:, 3]), "seconds": ("rms", a[:, 4]),
         "mean_flow_hydro_optimum": (("rms", "axis"), np.asarray(currents, dtype=float)),
         "coefficients_hydro_optimum": (("rms", "basis"), np.asarray(coefficients))},
        coords={"rms": ("rms", values), "axis": ("axis", ["x", "y"])},
        attrs={"lengths": list(lengths), "modes": modes, "shape": list(shape), "norm": "l2",
               "grainflow_version": __version__, "equations": "Eqs. (contfull) - (Gfull), (ukin)",
               "alpha": float(getattr(gas, "alpha", float("nan"))), "delta": float(getattr(gas, "delta", float("nan"))),
               "density": float(gas.density)})


def build_up_time(W, lengths, gas, *, shape=(32, 8), fraction: float = 1.0 - math.exp(-1.0), chunk: float = 2000.0,
                  t_max: float = 3e5, time_budget: float | None = 1800.0) -> dict[str, Any]:
    """How long the flow of W takes to build up: the conservative march (`hydro.steady_state`,
    method "march": total momentum changes only by the force of W, as in MD) from the
    barometric state at rest, in chunks of `chunk` time units, until u_kin reaches `fraction`
    (1 - 1/e) of the steady state's (Newton) u_kin. Returns {"time" (None if not reached by
    t_max or the budget), "u_kin_steady", "mean_flow_steady", "times", "u_kin", "mean_flow_x",
    "mean_flow_y", "wall_seconds"}. The time is what an MD run must equilibrate to before it
    averages, or it ranks transients (issue 37). Eqs. (contfull) - (Gfull)."""
    from ...grids import sample_potential
    from ...hydro import SolverError, steady_state

    _check_gas(gas)
    shape = shape_of("shape", shape, ndim=(2,), minimum=8)
    fraction = positive("fraction", fraction)
    chunk, t_max = positive("chunk", chunk), positive("t_max", t_max)
    if not fraction < 1.0:
        raise GrainflowInputError(f"fraction must be below 1 (of the steady u_kin), got {fraction!r}")
    t0 = time.perf_counter()
    W_arr = np.asarray(sample_potential(W, lengths, shape), dtype=float)
    n0 = float(gas.density)
    steady = steady_state(W_arr, lengths, gas, n0=n0, shape=shape)
    target = fraction * float(steady.attrs["u_kin"])
    times, u_kin, ux, uy = [0.0], [0.0], [0.0], [0.0]
    state: xr.Dataset | None = None
    t, reached = 0.0, None
    while t < t_max:
        if time_budget is not None and time.perf_counter() - t0 > time_budget:
            break
        try:
            ds: xr.Dataset | None = steady_state(W_arr, lengths, gas, n0=n0, shape=shape, method="march", t_max=chunk,
                                                 initial=state, tol=1e-14, time_budget=None)
        except SolverError as exc:
            ds = exc.result
        if ds is None:
            break
        t += float(ds.attrs["time"])
        state = ds
        U = _mean_flow(ds)
        times.append(t)
        u_kin.append(float(ds.attrs["u_kin"]))
        ux.append(U[0])
        uy.append(U[1])
        if u_kin[-1] >= target:
            # linear interpolation inside the last chunk
            u0, u1, ta = u_kin[-2], u_kin[-1], times[-2]
            reached = ta + (t - ta) * (target - u0) / (u1 - u0) if u1 > u0 else t
            break
    return {"time": reached, "fraction": fraction, "u_kin_steady": float(steady.attrs["u_kin"]),
            "mean_flow_steady": list(_mean_flow(steady)), "times": times, "u_kin": u_kin, "mean_flow_x": ux,
            "mean_flow_y": uy, "shape": list(shape), "wall_seconds": time.perf_counter() - t0}
