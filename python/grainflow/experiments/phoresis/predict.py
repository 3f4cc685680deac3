"""The theory for exactly the system `measure` simulates: the same tapered W, the same N
grains, the gas at its packing (Enskog) and the periodic box (`theory.phoresis.periodic_box`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from dataclasses import fields as fields_of
from typing import Any

import numpy as np

from ...boundaries import boundary as boundary_of
from ...io import json_safe
from ...theory.kinetics import DeltaModel
from ...theory.phoresis import velocities
from ...validation import boolean, choice, in_range, nonnegative
from .intruder import GASES, cell_potential, elastic_gas, intruder_system, is_equilibrium


@dataclass
class PhoresisPrediction:
    """The theory's phoretic velocity for exactly the system `measure` simulates."""

    #: V in the periodic cell (periodic=True) or unbounded (periodic=False)
    velocity: list
    velocity_unbounded: list
    #: relative change of the unbounded V on a radial grid refined by 2
    quadrature_error: float
    #: None in equilibrium (alpha = 1, delta = 0: no screening length)
    xi: float | None
    gamma: float
    eta: float
    gas: str
    periodic: bool
    boundary: str
    radius: float
    box: list
    density: float
    n_particles: int
    taper: list
    #: mean free path (Enskog's with gas="enskog") and Knudsen number at the intruder scale
    mean_free_path: float
    knudsen: float
    #: periodic checks: V of the same 3D quadrature with the unbounded kernel (= velocity_unbounded),
    #: the cell's array drag ratio (Sangani-Acrivos comparable), the flow's boundary residual,
    #: and the weight of the periodic images' rho (None when periodic=False)
    velocity_unbounded_quadrature: list | None = None
    drag_ratio: float | None = None
    flow_residual: float | None = None
    image_rho_weight: float | None = None
    omega_unbounded: list | None = None
    wall_seconds: float = 0.0
    #: with predict(response=): the screened (Lorentzian) form of the given n1(k) that the
    #: intruder theory uses, {"gamma", "xi", "shift", "rms", "k_range"} (rms relative to the
    #: given n1's spread over the fitted range); None for the gas's own Navier-Stokes response
    response_fit: dict | None = None
    #: what `measure` reuses (not serialised): the heat potential, the cell's array flow, the
    #: gas's reference state and the tapered W
    heat: Any = field(default=None, repr=False, compare=False)
    flow: Any = field(default=None, repr=False, compare=False)
    state: Any = field(default=None, repr=False, compare=False)
    potential: Any = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        return json_safe({f.name: getattr(self, f.name) for f in fields_of(self)
                          if f.name not in ("heat", "flow", "state", "potential")})


def predict(W: Callable, *, radius: float, box, alpha: float, delta: float, density: float,
            boundary: str = "no-slip", gas: str = "enskog", periodic: bool = True, cell_size: float = 1.0,
            taper: tuple[float, float] | None = None, n_sources: int = 120, response=None) -> PhoresisPrediction:
    """The O(W^2) theory (Eqs. rhobvp, Vgeneral) for the system `measure` simulates: the same
    tapered W (taper as in `measure`), N = round(density x free volume) grains, the gas of
    `gas` (`GASES`: "enskog" = Enskog pressure and transport at the packing, see
    `DeltaModel.enskog_factors`; "enskog-pressure" = Enskog pressure, dilute transport;
    "ideal" = ideal-gas pressure, dilute transport) and, with `periodic`, the periodic box
    (`theory.phoresis_cell`: the Stokes problem of the sphere in the cell and the images' rho).

    The radial quadrature breaks at the taper's ends and must be resolved to 1e-3
    (`theory.phoresis.QuadratureError` otherwise).

    alpha = 1, delta = 0 is the equilibrium control: elastic grains at T_init, where detailed
    balance forbids any flow, so V = 0 exactly for every W (`is_equilibrium`).

    response: the gas's first-order density response n1(k)/W(k) to use instead of its
    Navier-Stokes one (issue 35): a `kinetics.Response` (e.g. the kinetic one), a table
    {"k": ..., "n1": ...} or a callable of k. The intruder theory's radial Green function is the
    screened one of Eq. (rhobvp), so the response enters through its screened form
    n1 = -(gamma/(1 + xi^2 k^2) + s), fitted by least squares to the given n1 on 200 wavenumbers
    from 2 pi/(largest box side) to 2 pi/R (`fit_screened_response`; its rms error is reported in
    `response_fit`). A Navier-Stokes response is reproduced exactly. A dense gas's kinetic response
    carries the equilibrium static structure, which drives no flow: give it net of that
    (`kinetics.thermal_response`); a response with no screened form over the range (a fitted gamma
    of the other sign, or xi outside 1e-2 .. 1e3 R) is refused."""
    from ...theory.phoresis import heat_potential
    from ...theory.phoresis.periodic_box import box_prediction, source_count

    t0 = time.perf_counter()
    wall = boundary_of(boundary)
    # the record names the wall; the continuum theory sees its boundary condition
    boundary, hydrodynamic = wall.name, wall.hydrodynamic
    gas = choice("gas", gas, tuple(GASES))
    periodic = boolean("periodic", periodic)
    # the gas's parameters before any geometry (a string or complex alpha is refused by name)
    alpha = in_range("alpha", alpha, 0.0, 1.0, low_open=True, why=" (a restitution coefficient)")
    delta = nonnegative("delta", delta)
    n_sources = source_count(n_sources)
    R, lengths, n_particles, free, inner, outer, Wt = intruder_system(W, radius, box, density, cell_size, taper)
    values = cell_potential(Wt, lengths=lengths, centre=[0.5 * v for v in lengths], radius=R, cell_size=cell_size)
    geometry = {"gas": gas, "periodic": bool(periodic), "boundary": boundary, "radius": R, "box": list(lengths),
                "density": n_particles / free, "n_particles": n_particles, "taper": [inner, outer]}
    if is_equilibrium(alpha, delta):
        # elastic grains, no injection: thermal equilibrium, detailed balance, no flow for any W
        eta, mfp = elastic_gas(n_particles / free, gas)
        out = PhoresisPrediction(velocity=[0.0] * 3, velocity_unbounded=[0.0] * 3, quadrature_error=0.0, xi=None,
                                 gamma=0.0, eta=eta, mean_free_path=mfp, knudsen=mfp / R, **geometry)
        if periodic and np.any(values != 0):  # the Stokes step, for the field-based estimate of `measure`
            from ...theory.phoresis.periodic_box import array_flow
            out.flow = array_flow(lengths, R, boundary=hydrodynamic, n_sources=n_sources, eta=eta)
        out.potential = Wt
        out.wall_seconds = time.perf_counter() - t0
        return out
    model = DeltaModel(alpha, delta, n_particles / free, dim=3, **GASES[gas])
    state = model.reference_state()
    xi, gamma, response_fit = state.xi, state.gamma, None
    if response is not None:
        k_range = (2 * np.pi / max(lengths), 2 * np.pi / R)
        response_fit = fit_screened_response(response, k_range, start=(state.gamma, state.xi, state.rho_shift))
        xi, gamma = response_fit["xi"], response_fit["gamma"]
        if gamma * state.gamma <= 0 or not 1e-2 * R < xi < 1e3 * R:
            from ...errors import GrainflowInputError

            raise GrainflowInputError(
                f"the given response has no screened form over k = {k_range[0]:.3g} .. {k_range[1]:.3g} (fitted "
                f"gamma {gamma:.3g}, xi {xi:.3g}, rms {response_fit['rms']:.2g}); for a dense gas pass it net of the "
                "equilibrium structure (kinetics.thermal_response)")
    common = {"xi": xi, "gamma": gamma, "eta": model.eta0, "mean_free_path": model.mean_free_path,
              "knudsen": model.mean_free_path / R, "response_fit": response_fit, **geometry}
    if not np.any(values != 0):  # no potential: no phoresis
        return PhoresisPrediction(velocity=[0.0] * 3, velocity_unbounded=[0.0] * 3, quadrature_error=0.0, **common)
    res = velocities(Wt, radius=R, xi=xi, gamma=gamma, eta=model.eta0, boundary=hydrodynamic, r_max=outer)
    V_unb = np.asarray(res.V, dtype=float)
    out = PhoresisPrediction(velocity=V_unb.tolist(), velocity_unbounded=V_unb.tolist(),
                             quadrature_error=float(res.quadrature_error or 0.0), omega_unbounded=res.Omega.tolist(),
                             **common)
    if periodic:
        heat = heat_potential(Wt, radius=R, xi=xi, gamma=gamma, r_max=outer)
        cell = box_prediction(Wt, heat, lengths=lengths, boundary=hydrodynamic, eta=model.eta0, n_sources=n_sources)
        out.velocity = cell.velocity.tolist()
        out.velocity_unbounded_quadrature = cell.velocity_unbounded_quadrature.tolist()
        out.drag_ratio, out.flow_residual, out.image_rho_weight = cell.drag_ratio, cell.flow_residual, \
            cell.image_rho_weight
        # kept (not serialised) for the field estimators of `measure`
        out.heat, out.flow = heat, cell.flow
    out.state, out.potential = state, Wt
    out.wall_seconds = time.perf_counter() - t0
    return out




def fit_screened_response(response, k_range: tuple[float, float], *, start: tuple[float, float, float],
                          points: int = 200) -> dict:
    """The screened form n1(k) = -(gamma/(1 + xi^2 k^2) + s) (Eqs. rhobvp, rhodef) closest, in least
    squares on `points` wavenumbers geometrically spaced over `k_range`, to a given response: a
    `kinetics.Response` (its k, n1 interpolated), a mapping {"k", "n1"} or a callable of k. `start`:
    (gamma, xi, s) to start from (the gas's Navier-Stokes values). Returns gamma, xi, shift, the rms
    residual relative to the given n1's spread over the range, and the range."""
    from scipy.optimize import least_squares

    from ...errors import GrainflowInputError
    from ...validation import numbers

    lo, hi = float(k_range[0]), float(k_range[1])
    if not 0 < lo < hi:
        raise GrainflowInputError(f"k_range must be 0 < k_min < k_max, got {k_range!r}")
    k = np.geomspace(lo, hi, int(points))
    if callable(response):
        n1 = numbers("response n1", response(k))
    else:
        table = response if isinstance(response, dict) else {"k": getattr(response, "k", None),
                                                             "n1": getattr(response, "n1", None)}
        if table.get("k") is None or table.get("n1") is None:
            raise GrainflowInputError("response must be a kinetics.Response, a mapping {'k', 'n1'} or a callable of k")
        ks, vs = numbers("response k", table["k"]), numbers("response n1", table["n1"])
        if ks.size != vs.size or ks.size < 2:
            raise GrainflowInputError("the response table needs k and n1 of one length, at least 2")
        order = np.argsort(ks)
        if ks[order][0] > lo * (1 + 1e-9) or ks[order][-1] < hi * (1 - 1e-9):
            raise GrainflowInputError(f"the response table's k [{ks.min():.4g}, {ks.max():.4g}] does not cover "
                                      f"the intruder's range [{lo:.4g}, {hi:.4g}]")
        n1 = np.interp(k, ks[order], vs[order])
    if n1.shape != k.shape or not np.all(np.isfinite(n1)):
        raise GrainflowInputError("the response must give one finite n1 per wavenumber")
    gamma0, xi0, s0 = start

    def residual(p):
        g, log_xi, sh = p
        return -(g / (1 + np.exp(2 * log_xi) * k * k) + sh) - n1

    fit = least_squares(residual, [gamma0, np.log(xi0), s0], x_scale=[abs(gamma0) or 1e-3, 1.0, abs(s0) or 1e-3],
                        xtol=1e-14, ftol=1e-14, gtol=1e-14)
    g, log_xi, sh = fit.x
    spread = float(np.ptp(n1)) or float(np.abs(n1).max()) or 1.0
    return {"gamma": float(g), "xi": float(np.exp(log_xi)), "shift": float(sh),
            "rms": float(np.sqrt(np.mean(fit.fun**2)) / spread), "k_range": [lo, hi]}
