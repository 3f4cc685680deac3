"""Self-phoresis measured in MD: a held spherical intruder that sources W, in a 3D
periodic box of the driven gas (Delta model), against `theory.phoresis`.

The set-up. The intruder is a fixed obstacle at the box centre (`MDConfig.obstacle`):
grain centres stay at r >= R, so R here is the distance of closest approach (an intruder
of radius R - sigma/2), the surface where the hydrodynamic boundary condition applies.
It sources W(r, theta, phi) (theta from +z, about its centre), sampled at the cell centres
(r clamped to R for cells that reach inside). Grains bounce off its surface elastically:
`bounce_back` (v -> -v, no slip on average: the paper's assumption) or `specular` (perfect
slip). The engine integrates exactly what the grains deliver to it: the contact impulses
and the reaction of every potential-step impulse (the intruder sources W).

What is measured, and why the force is not the answer by itself. The held intruder is the
gas's only exchange of momentum with the outside (Delta-model collisions conserve it, the
box is periodic): the gas momentum P obeys dP/dt = -F(t), F the force on the intruder.
So in the steady state the time-mean force vanishes, <F> = 0, and the gas streams past the
intruder at a mean velocity U instead: the phoretic push F_ph is balanced by the drag of
that stream, F_ph + zeta_box U = 0. This is the steady state of a free intruder moving at
V = -U through a gas at rest (the Delta model is Galilean invariant, the potential moves
with the intruder), and the relation V = F_ph / zeta of the theory: F_ph is the force that
holds the intruder in a gas at rest, and zeta (6 pi eta R no-slip, 4 pi eta R slip; in a
periodic box the larger zeta_box) converts it to the velocity of the free intruder. The MD
estimate needs no zeta at all:

    velocity = -<U>,   U = (total gas momentum) / (N m), time-averaged exactly
                        (sum over cells of the exact per-cell momentum integrals);

`force` (the measured <F>) is reported as the check that the steady state was reached
(zero within errors), `force_equivalent` = zeta V is F_ph with the unbounded-space zeta.
Errors come from the block means of all realisations (each block many relaxation times
long, so nearly independent); the spread of the realisation means is reported beside
them. The gas-momentum relaxation time is N m / zeta_box; the default transient is
5 N m / zeta (zeta < zeta_box, so this is an upper bound) plus 20 sound crossings.

The potential is tapered to zero before the box faces, and the theory gets the same
tapered W. A W that is not periodic (the Janus e^{-r/R} is still 0.13 W0 at r = 2R) jumps
across the periodic faces: that step is a second source of W on the gas, sharp and far from
the intruder, and the engine (rightly) hands its reaction to the intruder too. Measured
without the taper, R = 6 in a 24^3 box, W0 = 3: V_md/V_theory = -1.33 +- 0.31, the step
dominating. `taper_to_zero` makes W exactly zero on and beyond the sphere of radius
L/2 - cell (smoothly, cos^2 over its outer half), which is periodic and continuous.

Knudsen number at the intruder scale: the kinetic theory's mean free path over R.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from dataclasses import fields as fields_of
from typing import Any

import numpy as np
import xarray as xr

from ... import __version__
from ...boundaries import BOUNDARIES
from ...boundaries import boundary as boundary_of
from ...errors import GrainflowInputError, GrainflowWarning
from ...io import json_safe
from ...md import MDConfig, run_ensemble
from ...md.fields import CellFields
from ...md.relaxation import rounded_up
from ...theory.kinetics import DeltaModel
from ...theory.phoresis import creep_velocity, first_order_velocity
from ...validation import finite, positive
from .fields import (
    LAYERS,
    WALL_LAYER,
    FieldVelocity,
    cell_geometry,
    legendre_profiles,
    md_cell_fields,
    theory_cell_fields,
)
from .intruder import GASES, cell_potential, elastic_gas, intruder_system, is_equilibrium
from .predict import predict
from .wall_layer import heat_flux_sign, wall_layer_from_datasets


@dataclass
class PhoresisMeasurement:
    """One MD measurement of self-phoresis (module docstring). Vectors are (x, y, z);
    the intruder's axis is z. `to_dict()` is the JSON record (vectors as 3-lists)."""

    potential: str
    radius: float
    box: list
    alpha: float
    delta: float
    density: float
    boundary: str
    n_particles: int
    realisations: int
    duration: float
    equilibrate: float
    seed: int
    #: the kinetic theory of the gas (DeltaModel(dim=3)) and the intruder's scale
    xi: float | None
    gamma: float
    eta: float
    zeta: float
    mean_free_path: float
    knudsen: float
    temperature: float
    temperature_err: float
    temperature_theory: float
    #: the measured mean force and torque on the held intruder (contacts + potential reaction)
    force: list
    force_err: list
    force_contact: list
    torque: list
    torque_err: list
    #: V_md = -<U_gas>, with errors from realisations (and from blocks)
    velocity: list
    velocity_err: list
    velocity_err_realisations: list
    velocity_theory: list
    #: the unbounded theory for the same W and gas (velocity_theory is the periodic cell's)
    velocity_theory_unbounded: list
    #: the gas of the theory: "enskog", "enskog-pressure" or "ideal" (`GASES`)
    gas: str
    #: `predict(...)` in full (xi, gamma, eta, quadrature and periodic checks)
    prediction: dict
    #: V from the measured density through the theory's Stokes step (`experiments.phoresis.fields`),
    #: errors from the realisations' spread, and each realisation's value
    velocity_fields: list
    velocity_fields_err: list
    velocity_fields_realisations: list
    #: the theory's density (n0 + n1) through the same estimator: what velocity_fields is to be
    #: compared with (the excluded layer removes part of the theory's V too)
    velocity_fields_theory: list
    #: the same estimates with other excluded wall layers:
    #: [{exclude_layer, velocity, velocity_err, velocity_theory}]
    velocity_fields_layers: list
    #: the wall layer (sigma) left out of velocity_fields (`fields.WALL_LAYER`)
    velocity_fields_exclude_layer: float
    #: zeta V_md: the force that would hold the intruder in a gas at rest (unbounded zeta)
    force_equivalent: list
    #: V_md / V_theory along the theory's velocity, and its error
    ratio: float | None
    ratio_err: float | None
    #: W is cut off smoothly between these radii (the theory sees the same W)
    taper: list
    gas_relaxation_bound: float
    #: measured time of one block (errors need blocks much longer than the relaxation)
    block_length: float
    events: int
    wall_seconds: float
    fields: xr.Dataset = field(repr=False)
    #: Legendre l = 0, 1 profiles of n, T, u_r, u_theta versus r, MD (with errors) and theory
    profiles: xr.Dataset = field(repr=False, default_factory=xr.Dataset)
    #: the first-order candidate: thermal creep driven by the measured surface temperature
    #: (`creep_from_profiles`), V_z with its error, beside the theory's T1 through the same formula
    velocity_creep: dict | None = None
    #: the diffuse wall's temperature (None for the elastic walls)
    wall_temperature: float | None = None
    #: the wall layer (`wall_layer.WallLayerMeasurement`): the force balance, the fields and the
    #: stresses on the control spheres; None when not measured
    wall_layer: Any = field(repr=False, default=None)
    #: test (a) of issue 36 on the wall layer's fields (`wall_layer.heat_flux_sign`, two mean free
    #: paths), None without a wall layer
    heat_flux_sign: dict | None = None
    #: the first-order theory (`theory.phoresis.first_order_velocity`, heat-flux creep), computed
    #: before the MD: its V, its record, V_theory + V_first_order, and MD over that sum
    velocity_first_order: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    first_order: dict | None = None
    velocity_theory_total: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    ratio_total: float | None = None
    ratio_total_err: float | None = None

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in fields_of(self)
             if f.name not in ("fields", "profiles", "wall_layer")}
        d["wall_layer"] = None if self.wall_layer is None else self.wall_layer.to_dict()
        return json_safe(d)


def _mean_err(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over axis 0 and its standard error (NaN with one row)."""
    mean = rows.mean(0)
    if rows.shape[0] < 2:
        return mean, np.full(mean.shape, np.nan)
    return mean, rows.std(0, ddof=1) / math.sqrt(rows.shape[0])


def _polar_fields(datasets: list[xr.Dataset], centre, radius: float, half_box: float,
                  n_r: int = 8, n_theta: int = 9) -> xr.Dataset:
    """Density, temperature and the flow (u_r, u_theta) around the intruder in the (r, theta)
    plane, averaged over phi and the realisations (cells binned by their centres; flows
    from the summed momentum and counts, so sparse cells weigh by what they hold)."""
    first = datasets[0]
    X = np.meshgrid(*(first[a].values for a in ("x", "y", "z")), indexing="ij")
    d = [X[k] - centre[k] for k in range(3)]
    r = np.sqrt(sum(c**2 for c in d))
    theta = np.arccos(np.clip(d[2] / np.maximum(r, 1e-12), -1, 1))
    rho = np.sqrt(d[0] ** 2 + d[1] ** 2)
    e_r = [c / np.maximum(r, 1e-12) for c in d]
    # e_theta = (cos theta cos phi, cos theta sin phi, -sin theta)
    cphi, sphi = d[0] / np.maximum(rho, 1e-12), d[1] / np.maximum(rho, 1e-12)
    e_t = [np.cos(theta) * cphi, np.cos(theta) * sphi, -np.sin(theta)]
    measured = CellFields.from_datasets(datasets)  # the one reader of the measured integrals
    count, momentum, kin, _ = measured.pooled()
    p = [momentum[a] for a in range(3)]
    time_total = sum(float(t) for t in measured.time)  # in order, as the realisations came
    h3 = measured.cell_size**3
    r_edges = np.linspace(radius, half_box, n_r + 1)
    t_edges = np.linspace(0.0, math.pi, n_theta + 1)
    ir = np.digitize(r, r_edges) - 1
    it = np.minimum(np.digitize(theta, t_edges) - 1, n_theta - 1)
    out = {k: np.full((n_r, n_theta), np.nan) for k in ("n", "T", "u_r", "u_theta")}
    for i in range(n_r):
        for j in range(n_theta):
            sel = (ir == i) & (it == j)
            cells = int(sel.sum())
            c = float(count[sel].sum())
            if cells == 0 or c <= 0:
                continue
            out["n"][i, j] = c / (time_total * cells * h3)
            u = [float(q[sel].sum()) / c for q in p]
            out["u_r"][i, j] = float(sum((q[sel] * e[sel]).sum() for q, e in zip(p, e_r, strict=True))) / c
            out["u_theta"][i, j] = float(sum((q[sel] * e[sel]).sum() for q, e in zip(p, e_t, strict=True))) / c
            out["T"][i, j] = (2.0 / 3.0) * (float(kin[sel].sum()) / c - 0.5 * sum(x * x for x in u))
    coords = {"r": ("r", 0.5 * (r_edges[1:] + r_edges[:-1]), {"long_name": "distance from the intruder's centre"}),
              "theta": ("theta", 0.5 * (t_edges[1:] + t_edges[:-1]), {"long_name": "polar angle from +z"})}
    return xr.Dataset({"n": (("r", "theta"), out["n"], {"long_name": "number density"}),
                       "T": (("r", "theta"), out["T"], {"long_name": "granular temperature"}),
                       "u_r": (("r", "theta"), out["u_r"], {"long_name": "radial flow (intruder frame)"}),
                       "u_theta": (("r", "theta"), out["u_theta"], {"long_name": "polar flow (intruder frame)"})},
                      coords=coords, attrs={"grainflow_version": __version__,
                                            "averaged": "over phi (cells binned by centre) and realisations"})


#: the kinetic theory's gas for predict(gas=...): DeltaModel options
def creep_from_profiles(profiles: xr.Dataset, *, eta: float, density: float, temperature: float,
                        shell: int = 0, boundary: str | None = None, radius: float | None = None) -> dict[str, Any]:
    """The thermal-creep velocity (`theory.phoresis.creep_velocity`) of the measured surface
    temperature: a_z = the l = 1 Legendre coefficient of T in the profile shell `shell` (0: the
    one touching the wall), with its error from the realisations; beside it the same formula with
    the theory's T1 in the same shell (`velocity_z_theory`, None without a theory). The profiles
    are axisymmetric about z, so only V_z is estimated. `boundary` and `radius` default to the
    profiles' attributes; grain mass 1, so the mass density is `density`."""
    boundary = str(profiles.attrs.get("boundary", "")) if boundary is None else boundary
    boundary = boundary_of(boundary).name
    R = positive("radius", profiles.attrs.get("radius") if radius is None else radius)
    if "T" not in profiles or "r" not in profiles.coords:
        raise GrainflowInputError("profiles lack the temperature profile 'T' (l, r): not written by phoresis md?")
    n_shells = profiles.sizes["r"]
    if not (isinstance(shell, int) and not isinstance(shell, bool) and 0 <= shell < n_shells):
        raise GrainflowInputError(f"shell must be an integer in [0, {n_shells}), got {shell!r}")

    def vz(a_z: float):
        return creep_velocity(np.array([0.0, 0.0, a_z]), radius=R, eta=eta, mass_density=density,
                              temperature=temperature, boundary=boundary)

    a = float(profiles["T"].sel(l=1).values[shell])
    a_err = float(profiles["T_err"].sel(l=1).values[shell]) if "T_err" in profiles else float("nan")
    md = vz(a)
    per_a = md.velocity[2] / a if a != 0 else vz(1.0).velocity[2]
    theory = None
    if "T1_theory" in profiles:
        theory = float(vz(float(profiles["T1_theory"].sel(l=1).values[shell])).velocity[2])
    return json_safe({"velocity_z": float(md.velocity[2]), "velocity_z_err": abs(per_a) * a_err,
                      "velocity_z_theory": theory, "r": float(profiles["r"].values[shell]),
                      "temperature_dipole_z": a, "temperature_dipole_z_err": a_err,
                      "coefficient": md.coefficient, "boundary": md.boundary, "kinematic_viscosity": md.kinematic_viscosity})


def _profiles(dsets, geom, prediction, W, lengths, R) -> xr.Dataset:
    """l = 0, 1 profiles (`fields.legendre_profiles`): MD mean and standard error over
    the realisations, and the theory's n1, T1 at the same cells (zero W: no theory fields)."""
    rows = [legendre_profiles(md_cell_fields(ds, geom), geom) for ds in dsets]
    r = rows[0]["r"]
    data: dict[str, Any] = {}
    for name in ("n", "T", "u_r", "u_theta"):
        stack = np.array([row[name] for row in rows])
        data[name] = (("l", "r"), stack.mean(0))
        err = stack.std(0, ddof=1) / math.sqrt(len(rows)) if len(rows) > 1 else np.full(stack.shape[1:], np.nan)
        data[f"{name}_err"] = (("l", "r"), err)
    if prediction.heat is not None:
        th = legendre_profiles(theory_cell_fields(prediction.heat, W, prediction.state, geom, lengths=lengths), geom)
        data["n1_theory"] = (("l", "r"), th["n"])
        data["T1_theory"] = (("l", "r"), th["T"])
    return xr.Dataset(data, coords={"l": [0, 1], "r": ("r", r, {"long_name": "shell centre (distance from the "
                                                                   "intruder's centre)"})})


def default_wall_layer(radius: float, lengths, cell_size: float = 1.0) -> dict[str, Any]:
    """The control spheres `measure` puts around an intruder of radius R: every sigma/4 over
    the first 2 sigma (the wall layer: a mean free path is ~1 sigma at n = 0.2), then every
    sigma/2 out to half the box less half a cell's diagonal (the engine's limit); 18 polar
    bins of 10 degrees."""
    room = min(lengths) / 2 - 0.5 * cell_size * math.sqrt(len(lengths))
    near = [radius + 0.25 * k for k in range(1, 9)]
    far = [radius + 2.0 + 0.5 * k for k in range(1, 200) if radius + 2.0 + 0.5 * k <= room]
    radii = [r for r in near + far if r <= room][:64]
    if not radii:
        raise GrainflowInputError(f"no room for the wall layer's spheres between R = {radius:g} and {room:g}")
    return {"radii": radii, "n_theta": 18}


def _wall_layer_spheres(wall_layer, radius: float, lengths, cell_size: float) -> dict | None:
    """`measure`'s wall_layer argument as the obstacle's table (None: not measured)."""
    if wall_layer is None or wall_layer is False:
        return None
    if wall_layer is True:
        return default_wall_layer(radius, lengths, cell_size)
    if isinstance(wall_layer, dict):
        return dict(wall_layer)  # MDConfig checks it
    raise GrainflowInputError(f"wall_layer must be True, False, None or a {{radii, n_theta}} table, got {wall_layer!r}")


def measure(W: Callable, *, radius: float, box, alpha: float, delta: float, density: float,
            boundary: str = "no-slip", realisations: int = 4, duration: float = 1e4,
            equilibrate: float | None = None, seed: int = 0, executor=None, workers: int | None = None,
            cell_size: float = 1.0, blocks: int = 10, store=None, progress: bool = False,
            description: str = "user W", taper: tuple[float, float] | None = None,
            gas: str = "enskog", wall_layer: bool | dict | None = True) -> PhoresisMeasurement:
    """MD of a held intruder of radius R sourcing W(r, theta, phi) at the centre of a cubic
    (`box` = L) or rectangular (`box` = (Lx, Ly, Lz)) periodic box of the Delta-model gas
    at number density `density` (over the free volume), against
    `predict(W, ..., gas=gas, periodic=True)`: the theory for the same tapered W, the same
    gas (Enskog by default: the gas is at packing ~0.1) and the same periodic box; the
    unbounded value is kept beside it. See the module docstring for what is measured.

    executor: any concurrent.futures Executor (Dask: `Client.get_executor()`); default the
    local process pool (`workers`). `store`: a folder keeping finished realisations (resumable).
    `taper` = (inner, outer): where W is cut off (module docstring); default outer = L/2 -
    cell_size and inner halfway between R and it. The theory is given the same tapered W."""
    if gas not in GASES:
        raise GrainflowInputError(f"gas must be one of {', '.join(GASES)}, got {gas!r}")
    W_given = W
    R, lengths, n_particles, free, inner, outer, W = intruder_system(W, radius, box, density, cell_size, taper)
    boundary = boundary_of(boundary).name
    if not isinstance(realisations, int | np.integer) or isinstance(realisations, bool) or realisations < 1:
        raise GrainflowInputError(f"realisations must be a positive integer, got {realisations!r}")
    duration = positive("duration", duration)
    finite("alpha", alpha)
    if not isinstance(blocks, int | np.integer) or isinstance(blocks, bool) or blocks < 2:
        raise GrainflowInputError(f"blocks must be an integer >= 2, got {blocks!r}")
    rule, drag = BOUNDARIES[boundary].engine_rule, BOUNDARIES[boundary].drag_over_eta_r
    # the gas far from the intruder, by the kinetic theory: the diffuse wall's temperature, and
    # an upper bound of N m / zeta_box (the dilute viscosity is below Enskog's, zeta below zeta_box)
    if is_equilibrium(alpha, delta):
        T, eta_dilute = 1.0, elastic_gas(n_particles / free, "ideal", 1.0)[0]  # MDConfig's t_init
    else:
        dilute = DeltaModel(alpha, delta, n_particles / free, dim=3)
        T, eta_dilute = dilute.steady_temperature, dilute.eta0
    centre = [0.5 * v for v in lengths]
    values = cell_potential(W, lengths=lengths, centre=centre, radius=R, cell_size=cell_size)
    obstacle: dict[str, Any] = {"centre": centre, "radius": R, "rule": rule}
    if rule == "diffuse":
        obstacle["temperature"] = T
    spheres = _wall_layer_spheres(wall_layer, R, lengths, cell_size)
    if spheres is not None:
        obstacle["wall_layer"] = spheres
    config = MDConfig(n_particles=n_particles, lengths=lengths, alpha=alpha, delta=delta, potential=values,
                      cell_size=cell_size, block=duration / blocks, obstacle=obstacle)
    # theory first: a W it cannot handle fails before any MD is spent
    prediction = predict(W_given, radius=R, box=lengths, alpha=alpha, delta=delta, density=density, boundary=boundary,
                         gas=gas, periodic=True, cell_size=cell_size, taper=(inner, outer))
    v_th = np.asarray(prediction.velocity, dtype=float)
    zeta = drag * prediction.eta * R
    # and the first-order theory (elastic grains: detailed balance, no first-order motion either)
    first = None if is_equilibrium(alpha, delta) or not np.any(values != 0) else first_order_velocity(
        W_given, radius=R, box=lengths, alpha=alpha, delta=delta, density=density, boundary=boundary, gas=gas,
        periodic=True, cell_size=cell_size, taper=(inner, outer))
    v_first = np.zeros(3) if first is None else np.asarray(first.velocity, dtype=float)
    mass = config.mass
    relax = n_particles * mass / (drag * eta_dilute * R)
    if equilibrate is None:
        equilibrate = rounded_up(5.0 * relax + 20.0 * max(lengths) / math.sqrt(T / mass))
    if not (math.isfinite(equilibrate) and equilibrate >= 0):
        raise GrainflowInputError(f"equilibrate must be >= 0, got {equilibrate}")
    t0 = time.perf_counter()
    res = run_ensemble(config, int(realisations), seed=seed, equilibrate=float(equilibrate), duration=duration,
                       executor=executor, store=store, workers=workers, progress=progress,
                       description=f"phoresis MD ({boundary}, N = {n_particles})")
    wall = time.perf_counter() - t0
    dsets = res.datasets
    per_real_V = np.array([-ds["gas_velocity"].values.mean(0) for ds in dsets])
    per_real_Fc = np.array([ds["obstacle_force_contact"].values.mean(0) for ds in dsets])
    # Errors from the blocks of every realisation (R x `blocks` of them): a block lasts
    # duration/blocks, many gas-momentum relaxation times (checked below), so its means are
    # nearly independent, and R x blocks samples estimate the spread far better than R
    # realisation means do (those are reported too, as velocity_err_realisations).
    def pooled(name, sign=1.0):
        rows = np.concatenate([sign * ds[name].values for ds in dsets])
        return rows.mean(0), rows.std(0, ddof=1) / math.sqrt(rows.shape[0])

    V, V_err = pooled("gas_velocity", -1.0)
    F, F_err = pooled("obstacle_force")
    tq, tq_err = pooled("obstacle_torque")
    V_err_real = _mean_err(per_real_V)[1]
    block_length = duration / blocks
    temps = np.array([float(ds.attrs["temperature"]) for ds in dsets])
    T_md, T_err = float(temps.mean()), (float(temps.std(ddof=1) / math.sqrt(len(temps))) if len(temps) > 1
                                         else float("nan"))
    norm = float(np.linalg.norm(v_th))
    ratio = ratio_err = None
    # no ratio where the theory's V is zero (a pure dipole: exactly, in the unbounded solver;
    # the periodic one then returns its ~1e-9 numerical noise)
    if norm > 0 and np.linalg.norm(prediction.velocity_unbounded) > 0:
        e = v_th / norm
        ratio = float(V @ e) / norm
        ratio_err = float(np.sqrt(np.sum((V_err * e) ** 2))) / norm
    v_total = v_th + v_first
    ratio_total = ratio_total_err = None
    norm_total = float(np.linalg.norm(v_total))
    if norm_total > 1e-12:
        e = v_total / norm_total
        ratio_total = float(V @ e) / norm_total
        ratio_total_err = float(np.sqrt(np.sum((V_err * e) ** 2))) / norm_total
    if block_length < 5 * relax:
        warnings.warn(GrainflowWarning(
            f"a block lasts {block_length:.3g}, less than 5 gas-momentum relaxation times ({relax:.3g}): the "
            "block errors may be too small; give fewer blocks or a longer duration"), stacklevel=2)
    polar = _polar_fields(dsets, centre, R, 0.5 * min(lengths))
    polar.attrs.update(boundary=boundary, radius=R, potential=description)
    geom = cell_geometry(dsets[0], centre, R)
    layers = []
    V_f_theory = np.zeros(3)
    if prediction.flow is not None:
        est = FieldVelocity(W, prediction.flow, geom)
        densities = [md_cell_fields(ds, geom)["n"] for ds in dsets]
        V_f, V_f_err, V_f_rows = est.over(densities)
        # the theory's own density through the same estimator (same cells, same excluded layer)
        theory_n = None if prediction.heat is None else prediction.state.n0 + theory_cell_fields(
            prediction.heat, W, prediction.state, geom, lengths=lengths)["n"]
        for layer in LAYERS:  # how the estimate depends on the excluded wall layer
            v, e, _ = est.exclude(layer).over(densities)
            row = {"exclude_layer": layer, "velocity": v.tolist(), "velocity_err": e.tolist(), "velocity_theory": None}
            if theory_n is not None:
                row["velocity_theory"] = est(theory_n).tolist()
                if layer == WALL_LAYER:
                    V_f_theory = np.asarray(row["velocity_theory"])
            layers.append(row)
    else:  # no potential: nothing to drive a flow
        V_f, V_f_err, V_f_rows = np.zeros(3), np.zeros(3), np.zeros((len(dsets), 3))
    profiles = _profiles(dsets, geom, prediction, W, lengths, R)
    measured_layer = wall_layer_from_datasets(dsets) if "wall_layer_wall" in dsets[0] else None
    flux_sign = None if measured_layer is None else heat_flux_sign(measured_layer.fields,
                                                                   within=2.0 * prediction.mean_free_path)
    profiles.attrs.update(boundary=boundary, radius=R, potential=description, grainflow_version=__version__)
    return PhoresisMeasurement(
        potential=description, radius=R, box=list(lengths), alpha=float(alpha), delta=float(delta),
        density=n_particles / free, boundary=boundary, n_particles=n_particles, realisations=len(dsets),
        duration=duration, equilibrate=float(equilibrate), seed=int(seed), xi=prediction.xi, gamma=prediction.gamma,
        eta=prediction.eta, zeta=zeta, mean_free_path=prediction.mean_free_path, knudsen=prediction.knudsen,
        temperature=T_md, temperature_err=T_err, temperature_theory=T,
        force=F.tolist(), force_err=F_err.tolist(), force_contact=per_real_Fc.mean(0).tolist(),
        torque=tq.tolist(), torque_err=tq_err.tolist(), velocity=V.tolist(), velocity_err=V_err.tolist(),
        velocity_err_realisations=V_err_real.tolist(), velocity_theory=v_th.tolist(),
        velocity_theory_unbounded=list(prediction.velocity_unbounded), gas=gas, prediction=prediction.to_dict(),
        force_equivalent=(zeta * V).tolist(), ratio=ratio, ratio_err=ratio_err,
        taper=[inner, outer], gas_relaxation_bound=relax, block_length=block_length,
        events=int(sum(int(ds.attrs["events"]) for ds in dsets)), wall_seconds=wall, fields=polar,
        velocity_fields=V_f.tolist(), velocity_fields_err=V_f_err.tolist(),
        velocity_fields_realisations=V_f_rows.tolist(), velocity_fields_layers=layers,
        velocity_fields_theory=V_f_theory.tolist(),
        velocity_fields_exclude_layer=WALL_LAYER, profiles=profiles,
        velocity_creep=creep_from_profiles(profiles, eta=prediction.eta, density=n_particles / free,
                                           temperature=T_md),
        wall_temperature=obstacle.get("temperature"), wall_layer=measured_layer, heat_flux_sign=flux_sign,
        velocity_first_order=v_first.tolist(), first_order=None if first is None else first.to_dict(),
        velocity_theory_total=v_total.tolist(), ratio_total=ratio_total, ratio_total_err=ratio_total_err)
