"""The gas's own linear response in MD: xi, gamma and the density shift of Eq. (rhodef)
measured from a weak potential W(z) = w0 sum_m cos(k_m z), k_m = 2 pi m / L, in a 3D
periodic box without an intruder.

At first order the heat potential rho = n1 + s W (s = n0 kappa0/(p_n kappa0 - p_T mu0),
`HomogeneousState.rho_shift`) obeys xi^2 rho'' - rho = gamma W (Eq. rhobvp), so each Fourier
mode responds on its own (modes at different k do not mix at first order):

    n1_k / W_k = -(gamma / (1 + xi^2 k^2) + s),         # Eqs. (rhobvp), (rhodef)
    T1_k / W_k = -(n0 + p_n n1_k / W_k) / p_T          # first-order hydrostatic balance

The k-dependence of n1_k measures gamma and xi, its large-k limit the shift s. Three or
more modes give the three numbers; errors come from the spread of the realisations. The
prediction of the kinetic theory (`GASES` of `phoresis_md`: Enskog, Enskog pressure, ideal)
is reported beside the measurement, and nothing is fitted to it. In the elastic control
(alpha = 1, delta = 0) the response is the equilibrium compressibility: n1_k/W_k = -n0/p_n
for every k (to O(k sigma)^2) and T1 = 0.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ..errors import GrainflowInputError
from ..io import json_safe
from ..validation import positive
from .modes import _cosine, _elastic_dilute, _mean_err, odd_even  # noqa: F401 (odd_even: public here too)

__all__ = ["GasResponse", "ModeResponse", "RESPONSE_GASES", "measure_gas_response", "measure_response", "mode_amplitudes",
           "odd_even", "response_theory", "response_theory_mode", "theory_lines", "THEORY_LINES"]


@dataclass
class GasResponse:
    """n1_k/W_k and T1_k/W_k per mode, MD (with errors) and theory, and the fitted numbers."""

    alpha: float
    delta: float
    density: float
    box: float
    modes: list
    k: list
    w0: float
    n_response: list
    n_response_err: list
    T_response: list
    T_response_err: list
    #: fitted from n_response: gamma, xi, shift (None when the fit has no solution with xi^2 > 0)
    gamma: float | None
    xi: float | None
    shift: float | None
    fit_note: str
    #: gas name -> {"n_response": [...], "T_response": [...], "gamma", "xi", "shift"}
    theory: dict
    realisations: int
    duration: float
    seed: int
    events: int
    wall_seconds: float
    profiles: xr.Dataset = field(repr=False, default_factory=xr.Dataset)

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import fields

        return json_safe({f.name: getattr(self, f.name) for f in fields(self) if f.name != "profiles"})


def response_theory(alpha: float, delta: float, density: float, k, gas: str = "enskog") -> dict:
    """The kinetic theory's n1_k/W_k and T1_k/W_k (module docstring) for `gas`."""
    from ..theory.kinetics import DeltaModel
    from .phoresis import GASES, is_equilibrium

    k = np.asarray(k, dtype=float)
    if is_equilibrium(alpha, delta):
        # equilibrium at T = 1: n1 = -n0 W/p_n (local), T1 = 0
        n0 = float(density)
        p_n = 1.0 if GASES[gas]["pressure"] == "ideal" else _enskog_elastic_p_n(n0, 1.0)
        return {"n_response": (-n0 / p_n * np.ones_like(k)).tolist(), "T_response": np.zeros_like(k).tolist(),
                "gamma": 0.0, "xi": None, "shift": n0 / p_n}
    model = DeltaModel(alpha, delta, density, dim=3, **GASES[gas])
    s = model.reference_state()
    n_resp = -(s.gamma / (1 + s.xi**2 * k**2) + s.rho_shift)
    T_resp = -(s.n0 + s.p_n * n_resp) / s.p_T
    return {"n_response": n_resp.tolist(), "T_response": T_resp.tolist(), "gamma": s.gamma, "xi": s.xi,
            "shift": s.rho_shift}


def _enskog_elastic_p_n(n0: float, T: float) -> float:
    """d p/d n of elastic hard spheres (`kinetics.enskog_pressure` with alpha = 1, delta = 0)."""
    from ..theory.kinetics import enskog_pressure

    h = 1e-6 * n0
    return float(enskog_pressure(n0 + h, T, alpha=1.0, delta=0.0, dim=3)
                 - enskog_pressure(n0 - h, T, alpha=1.0, delta=0.0, dim=3)) / (2 * h)


def _fit(k: np.ndarray, y: np.ndarray, err: np.ndarray) -> tuple[float | None, float | None, float | None, str]:
    """gamma, xi, s from y = -(gamma/(1 + xi^2 k^2) + s), weighted least squares over xi^2 > 0."""
    from scipy.optimize import minimize_scalar

    w = 1.0 / np.where(np.isfinite(err) & (err > 0), err, np.nanmax(err) if np.any(np.isfinite(err)) else 1.0)

    def linear(x2):  # for fixed xi^2 the model is linear in (gamma, s)
        A = -np.stack([1 / (1 + x2 * k**2), np.ones_like(k)], 1)
        coef, *_ = np.linalg.lstsq(A * w[:, None], y * w, rcond=None)
        return coef, float(np.sum(((A @ coef - y) * w) ** 2))

    if k.size < 3:
        return None, None, None, "fewer than 3 modes: gamma, xi and s are not all determined"
    grid = np.geomspace(1e-3, 1e4, 400) / float(np.min(k)) ** 2
    chi = [linear(x2)[1] for x2 in grid]
    i = int(np.argmin(chi))
    if i in (0, grid.size - 1):
        return None, None, None, "the best xi^2 lies at the edge of the searched range: not determined by the data"
    res = minimize_scalar(lambda t: linear(math.exp(t))[1], bracket=(math.log(grid[i - 1]), math.log(grid[i]),
                                                                      math.log(grid[i + 1])))
    x2 = math.exp(res.x)
    (gamma, s), _ = linear(x2)
    return float(gamma), math.sqrt(x2), float(s), "fitted (weighted least squares)"


def measure_gas_response(*, alpha: float, delta: float, density: float, box: float = 24.0, modes=(1, 2, 3),
                         w0: float = 0.15, realisations: int = 4, duration: float = 2e4,
                         equilibrate: float = 1000.0, seed: int = 0, executor=None, workers: int | None = None,
                         store=None, progress: bool = False, cell_size: float = 1.0) -> GasResponse:
    """MD of the gas in W(z) = w0 sum_m cos(2 pi m z/L) in an L^3 periodic box (module
    docstring): the measured n1_k/W_k, T1_k/W_k per mode with realisation errors, the fitted
    gamma, xi, shift, and the kinetic theory's values for the three gases beside them."""
    from ..md import MDConfig, run_ensemble
    from ..md.cells import CellGrid
    from ..md.fields import CellFields
    from .phoresis import GASES

    L = positive("box", box)
    w0 = positive("w0", w0)
    density = positive("density", density)
    duration = positive("duration", duration)
    modes_list = [int(m) for m in modes] if not isinstance(modes, int | float) else []
    if not modes_list or any(m < 1 for m in modes_list) or len(set(modes_list)) != len(modes_list):
        raise GrainflowInputError(f"modes must be distinct positive integers, got {modes!r}")
    if not isinstance(realisations, int) or isinstance(realisations, bool) or realisations < 1:
        raise GrainflowInputError(f"realisations must be a positive integer, got {realisations!r}")
    grid = CellGrid(L, L, L, cell_size=cell_size)
    z = grid.centres()[2]
    if max(modes_list) > z.size // 4:
        raise GrainflowInputError(f"modes up to {max(modes_list)} need at least {4 * max(modes_list)} cells along z, "
                                  f"the box has {z.size}")
    k = 2 * math.pi * np.asarray(modes_list, dtype=float) / L
    Wz = w0 * np.cos(np.outer(k, z)).sum(0)
    shape = tuple(len(c) for c in grid.centres())
    values = np.broadcast_to(Wz[None, None, :], shape).copy()
    n_particles = int(round(density * L**3))
    config = MDConfig(n_particles=n_particles, lengths=(L, L, L), alpha=alpha, delta=delta, potential=values,
                      cell_size=cell_size, block=duration / 10)
    t0 = time.perf_counter()
    res = run_ensemble(config, realisations, seed=seed, equilibrate=equilibrate, duration=duration,
                       executor=executor, store=store, workers=workers, progress=progress,
                       description=f"gas response ({len(modes_list)} modes)")
    rows_n, rows_T, prof_n, prof_T = [], [], [], []
    cells = CellFields.from_datasets(res.datasets)  # the one reader of the measured integrals
    for r in range(cells.realisations):
        t = float(cells.time[r])
        count = cells.count[r].sum((0, 1))
        kin = cells.kinetic[r].sum((0, 1))
        p = np.stack([cells.momentum[r, a].sum((0, 1)) for a in range(3)])
        n_z = count / (t * shape[0] * shape[1] * cell_size**3)
        T_z = (2.0 / 3.0) * (kin / count - 0.5 * ((p / count) ** 2).sum(0))
        prof_n.append(n_z)
        prof_T.append(T_z)
        proj = 2.0 / z.size * np.cos(np.outer(k, z))        # cos-coefficient of each mode
        rows_n.append(proj @ n_z / w0)
        rows_T.append(proj @ T_z / w0)
    An, AT = np.array(rows_n), np.array(rows_T)

    def mean_err(a):
        err = a.std(0, ddof=1) / math.sqrt(a.shape[0]) if a.shape[0] > 1 else np.full(a.shape[1], np.nan)
        return a.mean(0), err
    n_resp, n_err = mean_err(An)
    T_resp, T_err = mean_err(AT)
    gamma, xi, shift, note = _fit(k, n_resp, n_err)
    theory = {}
    for gas in GASES:
        try:
            theory[gas] = response_theory(alpha, delta, n_particles / L**3, k, gas)
        except GrainflowInputError as exc:
            theory[gas] = {"error": str(exc)}
    profiles = xr.Dataset({"n": (("realisation", "z"), np.array(prof_n)), "T": (("realisation", "z"), np.array(prof_T)),
                           "W": ("z", Wz)}, coords={"z": z})
    return GasResponse(alpha=float(alpha), delta=float(delta), density=n_particles / L**3, box=L, modes=modes_list,
                       k=k.tolist(), w0=w0, n_response=n_resp.tolist(), n_response_err=n_err.tolist(),
                       T_response=T_resp.tolist(), T_response_err=T_err.tolist(), gamma=gamma, xi=xi, shift=shift,
                       fit_note=note, theory=theory, realisations=len(res.datasets), duration=duration,
                       seed=int(seed), events=int(sum(int(ds.attrs["events"]) for ds in res.datasets)),
                       wall_seconds=time.perf_counter() - t0, profiles=profiles)


# --- one mode at a time, at +w0 and -w0 (issue 35) --------------------------------------------
#
# W = w0 cos(k x), k = 2 pi M / Lx along the first axis, in a 2D or 3D periodic box of the
# homogeneous driven gas. A single mode does not mix at second order into itself (W^2 has the
# modes 0 and 2k only), so the response at k is odd in w0 up to O(w0^3); running +w0 and -w0
# splits the measured amplitude A(w0) into its odd part (the linear response, with the cubic
# correction) and its even part (zero for one mode: a check of the measurement), and the
# amplitude at 2k into its even part (the second-order response) and its odd part (zero).

#: the kinetic theory's gases reported beside every measurement (`phoresis.GASES`)
RESPONSE_GASES = ("ideal", "enskog-pressure", "enskog")


def mode_amplitudes(cells, k: float) -> dict[str, np.ndarray]:
    """Per realisation, the cosine coefficients at k and 2k of the profiles along x of the
    density and the temperature (the other axes summed: n(x) = count(x)/(t h^D n_perp),
    T(x) = (2/D)(kin/count - |p/count|^2/2) per mass): f_q = (2/nx) sum_x f(x) cos(q x) at
    the cell centres x, exact for the modes of the grid (discrete orthogonality)."""
    x = np.asarray(cells.coords[0], dtype=float)
    nx, D = x.size, cells.dim
    others = tuple(range(1, D))  # the transverse axes of one realisation's (nx, ...) array
    transverse = math.prod(cells.shape[1:])
    out: dict[str, list] = {"n_k": [], "T_k": [], "n_2k": [], "T_2k": [], "n_mean": [], "T_mean": []}
    for r in range(cells.realisations):
        count = cells.count[r].sum(others) if others else cells.count[r]
        kin = cells.kinetic[r].sum(others) if others else cells.kinetic[r]
        p = np.stack([cells.momentum[r, a].sum(others) if others else cells.momentum[r, a] for a in range(D)])
        n_x = count / (float(cells.time[r]) * transverse * cells.cell_size**D)
        with np.errstate(invalid="ignore", divide="ignore"):
            T_x = (2.0 / D) * (kin / count - 0.5 * ((p / count) ** 2).sum(0)) / cells.mass
        for name, f in (("n", n_x), ("T", T_x)):
            out[f"{name}_k"].append(2.0 / nx * float(np.sum(f * np.cos(k * x))))
            out[f"{name}_2k"].append(2.0 / nx * float(np.sum(f * np.cos(2 * k * x))))
            out[f"{name}_mean"].append(float(np.mean(f)))
    return {key: np.asarray(v) for key, v in out.items()}


@dataclass
class ModeResponse:
    """The gas's response to W = w0 cos(k x): n1_k/W_k and T1_k/W_k (odd in w0) with errors
    from the realisations, the checks (the even part at k, the odd part at 2k), the
    second-order response at 2k (per w0^2), and the Navier-Stokes theory beside them."""

    dim: int
    lengths: list
    density: float
    n_particles: int
    alpha: float
    delta: float
    mode: int
    k: float
    k_mean_free_path: float
    w0: float
    n_response: float
    n_response_err: float
    T_response: float
    T_response_err: float
    #: the even part at k per unit w0 (zero for one mode: its size checks the measurement)
    n_even: float
    n_even_err: float
    T_even: float
    T_even_err: float
    #: the even part at 2k per unit w0^2: the second-order response
    n_second: float
    n_second_err: float
    T_second: float
    T_second_err: float
    #: the measured homogeneous state: mean T and its error (both signs pooled)
    temperature: float
    temperature_err: float
    #: gas -> {"n_response", "T_response", "gamma", "xi", "shift", "T0", "a2"} (Navier-Stokes, first Sonine)
    theory: dict
    realisations: int
    duration: float
    equilibrate: float
    #: the slowest hydrodynamic time of the mode, 1/(nu k^2) (nu = eta0/(m n0)), behind the default equilibration
    relaxation_estimate: float
    seed: int
    events: int
    wall_seconds: float
    errors_from: str = "realisations"
    #: the MD cell: W is constant on it and n, T are its averages (`kinetics.on_cells`)
    cell_size: float = 1.0
    #: with measure_response(fluxes=True): the heat flux and stresses of the same mode
    #: (`experiments.fluxes.FluxResponse.to_dict()`: q_response streaming, q_collisional,
    #: stress_anisotropy(_collisional), pressure_xx(_collisional), their errors, the theories)
    fluxes: dict | None = None
    profiles: xr.Dataset = field(repr=False, default_factory=xr.Dataset)

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import fields

        return json_safe({f.name: getattr(self, f.name) for f in fields(self) if f.name != "profiles"})


def response_theory_mode(alpha: float, delta: float, density: float, k, *, dim: int, gas: str = "enskog",
                         temperature: float = 1.0, sonine: dict | None = None, a2: float | None = None) -> dict:
    """The response n1_k/W_k, T1_k/W_k and q_k/W_k of `gas` in `dim` dimensions: the Navier-Stokes,
    first-Sonine one (n_response, T_response, q; Eqs. rhobvp, rhodef, heatfull and the first-order
    hydrostatic balance) and the kinetic one (n_response_kinetic, T_response_kinetic, q_kinetic,
    stress_anisotropy_kinetic: `kinetics.response`, optionally with a measured `a2` and higher
    Sonine coefficients `sonine`). For the elastic gas (alpha = 1, delta = 0) the equilibrium at
    `temperature` (its temperature is set by its initial energy, not by a balance): n1_k/W_k =
    -n0/p_n, T1 = 0, and kinetically the Enskog static structure (`kinetics.ElasticGas`)."""
    from ..theory.kinetics import DeltaModel
    from ..theory.response import ElasticGas, response
    from .phoresis import GASES, is_equilibrium

    if gas not in GASES:
        raise GrainflowInputError(f"gas must be one of {', '.join(GASES)}, got {gas!r}")
    k = np.asarray(k, dtype=float)
    if is_equilibrium(alpha, delta):
        n0, T = float(density), positive("temperature", temperature)
        p_n = T if GASES[gas]["pressure"] == "ideal" else _elastic_p_n(n0, dim, T)
        kinetic = response(k, ElasticGas(n0, T, dim=dim, pressure=GASES[gas]["pressure"],
                                         transport=GASES[gas]["transport"]))
        return {"n_response": (-n0 / p_n * np.ones_like(k)).tolist(), "T_response": np.zeros_like(k).tolist(),
                "gamma": 0.0, "xi": None, "shift": n0 / p_n, "T0": T, "a2": 0.0,
                "n_response_kinetic": kinetic.n1.tolist(), "T_response_kinetic": kinetic.T1.tolist()}
    model = DeltaModel(alpha, delta, density, dim=dim, a2=a2, **GASES[gas])
    s = model.reference_state()
    r = response(k, model, closure="navier-stokes")
    kinetic = response(k, model, sonine=sonine)
    return {"n_response": r.n1.tolist(), "T_response": r.T1.tolist(), "q": r.q.tolist(), "gamma": s.gamma,
            "xi": s.xi, "shift": s.rho_shift, "T0": model.steady_temperature, "a2": model.a2,
            "n_free_streaming": kinetic.n1_free_streaming, "T_free_streaming": kinetic.T1_free_streaming,
            "n_response_kinetic": kinetic.n1.tolist(), "T_response_kinetic": kinetic.T1.tolist(),
            "q_kinetic": kinetic.q.tolist(), "stress_anisotropy_kinetic": kinetic.stress_anisotropy.tolist()}


#: the lines of Fig. R: name -> (gas options, closure, whether MD's distribution is used)
THEORY_LINES = {"ideal": ("ideal", "navier-stokes", False), "enskog": ("enskog", "navier-stokes", False),
                "kinetic": ("enskog", "kinetic", False), "kinetic-md": ("enskog", "kinetic", True)}


def theory_lines(k, *, density: float, dim: int, distribution: dict | None = None, alpha: float = 0.85,
                 delta: float = 0.1643, cell_size: float | None = None) -> dict:
    """The theories' responses at wavenumbers k (`THEORY_LINES`): the Navier-Stokes, first-Sonine
    response of the ideal and the Enskog gas, and the kinetic (BGK) response of the Enskog gas with
    the first-Sonine distribution ("kinetic") and, given the homogeneous gas's measured
    `distribution` (`experiments.homogeneous.velocity_distribution`: its a2, a3, a4), with MD's
    own ("kinetic-md"). name -> `kinetics.Response`. With `cell_size`, n1 and T1 are as MD realises
    and measures them (W constant on the cells, cell averages: `kinetics.on_cells`; the same
    estimator on both sides); q and the stress stay those of the smooth mode."""
    from dataclasses import replace

    from ..theory.kinetics import DeltaModel
    from ..theory.response import on_cells, response
    from .phoresis import GASES

    out = {}
    for name, (gas, closure, measured) in THEORY_LINES.items():
        if measured and distribution is None:
            continue
        a2 = distribution["a2"] if measured and distribution is not None else None
        sonine = ({p: distribution[f"a{p}"] for p in (3, 4) if f"a{p}" in distribution}
                  if measured and distribution is not None else None)
        model = DeltaModel(alpha, delta, density, dim=dim, a2=a2, **GASES[gas])
        r = response(k, model, closure=closure, sonine=sonine)
        if cell_size is not None:
            def respond(q, model=model, closure=closure, sonine=sonine):
                at = response(q, model, closure=closure, sonine=sonine)
                return at.n1, at.T1

            n1, T1 = on_cells(r.k, cell_size, respond)
            r = replace(r, n1=n1, T1=T1)
        out[name] = r
    return out


def _elastic_p_n(n0: float, dim: int, T: float = 1.0) -> float:
    from ..theory.kinetics import enskog_pressure

    h = 1e-6 * n0
    return float(enskog_pressure(n0 + h, T, alpha=1.0, delta=0.0, dim=dim)
                 - enskog_pressure(n0 - h, T, alpha=1.0, delta=0.0, dim=dim)) / (2 * h)


def measure_response(lengths, *, density: float, mode: int = 1, w0: float = 0.2, alpha: float = 0.85,
                     delta: float = 0.1643, realisations: int = 4, duration: float = 2e4,
                     equilibrate: float | None = None, seed: int = 0, executor=None, workers: int | None = None,
                     store=None, progress: bool = False, cell_size: float = 1.0, fluxes: bool = False) -> ModeResponse:
    """MD of the homogeneous driven gas in W = w0 cos(2 pi mode x/Lx) at +w0 and -w0 (two
    ensembles, each `realisations` x `duration` after `equilibrate`; the resumable stores
    store/plus and store/minus), and the response of its density and temperature at k
    (module section above). 2D or 3D from len(lengths). equilibrate=None takes
    max(1000, 3/(nu k^2)), three times the slowest hydrodynamic time of the mode. fluxes=True adds
    the heat flux q_k (streaming and collisional) and the normal-stresses of the same mode, from
    separate ensembles of sampled states (`experiments.fluxes.measure_fluxes`, same seeds,
    realisations, duration and equilibration; the store store/fluxes), as `ModeResponse.fluxes`."""
    from ..io import prepare_output_folder
    from ..md import MDConfig, run_ensemble
    from ..md.fields import CellFields
    from ..theory.kinetics import DeltaModel
    from ..validation import ensemble_run, finite, integer, lengths_for
    from .phoresis import is_equilibrium

    if isinstance(lengths, str) or not hasattr(lengths, "__len__") or len(lengths) not in (2, 3):
        raise GrainflowInputError(f"lengths must be (Lx, Ly) or (Lx, Ly, Lz), got {lengths!r}")
    L = lengths_for("lengths", lengths, len(lengths))
    D = len(L)
    density = positive("density", density)
    mode = integer("mode", mode, minimum=1)
    w0 = finite("w0", w0)
    if w0 == 0:
        raise GrainflowInputError("w0 = 0: there is no response to measure")
    duration = ensemble_run(realisations, duration, 0.0 if equilibrate is None else equilibrate, seed)
    grid_x = int(round(L[0] / cell_size))
    if 2 * mode >= grid_x / 2:
        raise GrainflowInputError(f"mode {mode} and its second harmonic need 4 x mode < {grid_x} cells along x")
    n_particles = int(round(density * math.prod(L)))
    k = 2 * math.pi * mode / L[0]
    n0 = n_particles / math.prod(L)
    if is_equilibrium(alpha, delta):
        eta, mean_free_path = _elastic_dilute(n0, D)  # the elastic control: T = T_init = 1
    else:
        model = DeltaModel(alpha, delta, n0, dim=D)
        eta, mean_free_path = model.eta0, model.mean_free_path
    nu = eta / n0  # m = 1
    tau = 1.0 / (nu * k**2)
    equilibrate_used = max(1000.0, 3.0 * tau) if equilibrate is None else float(equilibrate)
    folder = prepare_output_folder(store, name="store")
    t0 = time.perf_counter()
    amplitudes, temps, events, datasets = {}, [], 0, {}
    for sign, name in ((1.0, "plus"), (-1.0, "minus")):
        W = _cosine(sign * w0, k)
        config = MDConfig(n_particles=n_particles, lengths=L, alpha=alpha, delta=delta, potential=W,
                          cell_size=cell_size, block=duration / 20)
        res = run_ensemble(config, int(realisations), seed=int(seed), equilibrate=equilibrate_used,
                           duration=duration, executor=executor, store=folder / name if folder else None,
                           workers=workers, progress=progress,
                           description=f"response M = {mode} at {'+' if sign > 0 else '-'}w0")
        cells = CellFields.from_datasets(res.datasets, minimum=2)
        amplitudes[name] = mode_amplitudes(cells, k)
        temps += [float(ds.attrs["temperature"]) for ds in res.datasets]
        events += res.events
        datasets[name] = cells
    plus, minus = amplitudes["plus"], amplitudes["minus"]
    numbers: dict[str, Any] = {}
    for q in ("n", "T"):
        odd, even = odd_even(plus[f"{q}_k"], minus[f"{q}_k"], w0)
        numbers[f"{q}_response"], numbers[f"{q}_response_err"] = _mean_err(odd)
        numbers[f"{q}_even"], numbers[f"{q}_even_err"] = _mean_err(even)
        _, even2 = odd_even(plus[f"{q}_2k"], minus[f"{q}_2k"], w0)
        numbers[f"{q}_second"], numbers[f"{q}_second_err"] = (v / w0 for v in _mean_err(even2))
    T_mean, T_err = _mean_err(np.asarray(temps))
    theory = {}
    for gas in RESPONSE_GASES:
        try:
            t = response_theory_mode(alpha, delta, n0, [k], dim=D, gas=gas, temperature=T_mean)
            theory[gas] = {key: (v[0] if isinstance(v, list) else v) for key, v in t.items()}
        except GrainflowInputError as exc:
            theory[gas] = {"error": str(exc)}
    x = np.asarray(datasets["plus"].coords[0])
    profiles = xr.Dataset({f"{q}_{name}": (("realisation",), amplitudes[name][f"{q}_k"])
                           for q in ("n", "T") for name in ("plus", "minus")}, coords={"realisation": np.arange(
                               int(realisations))}, attrs={"k": k, "w0": w0, "cells_x": x.size})
    flux_record = None
    if fluxes:
        from .fluxes import measure_fluxes

        flux_record = measure_fluxes(L, density=density, mode=mode, w0=w0, alpha=alpha, delta=delta,
                                     realisations=realisations, duration=duration, equilibrate=equilibrate_used,
                                     seed=seed, executor=executor, workers=workers,
                                     store=folder / "fluxes" if folder else None).to_dict()
    return ModeResponse(dim=D, lengths=list(L), density=n0, n_particles=n_particles, alpha=float(alpha),
                        delta=float(delta), mode=mode, k=k, k_mean_free_path=k * mean_free_path, w0=w0,
                        temperature=T_mean, temperature_err=T_err, theory=theory, realisations=int(realisations),
                        duration=duration, equilibrate=equilibrate_used, relaxation_estimate=tau, seed=int(seed),
                        events=int(events), wall_seconds=time.perf_counter() - t0, profiles=profiles,
                        cell_size=float(cell_size), fluxes=flux_record, **numbers)


