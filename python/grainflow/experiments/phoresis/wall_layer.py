"""The gas layer around the held intruder, measured (issue 36): the stresses and heat flux in
(r, theta) bins, the wall's impulses resolved in theta, the potential's reaction resolved in r,
and the exact force balance over control spheres.

What the engine sums (`grainflow_md::WallLayer`, switched on by the obstacle's "wall_layer"
table) is turned into fields here, for MD's realisations, with errors from the blocks of all
realisations (each block many gas-momentum relaxation times long, as `measure`'s velocity).

The force balance. The gas between the wall (r = R) and a control sphere r_c exchanges
momentum only with the wall (the contact impulses), the potential (whose steps' impulses
the intruder, as the source of W, takes back) and the gas outside (the momentum carried
across the sphere by flights and by collisions whose line of centres crosses it). In the
steady state its momentum is constant, so for every r_c

    F = F_contact + F_W(all r) = -Phi(r_c) + F_W(r > r_c),                          (balance)

F the total force on the intruder, Phi(r_c) = oint P.n dS the momentum flowing out through
the sphere (kinetic + collisional: the method of planes), F_W(r > r_c) = int_{r>r_c} n grad W dV
the potential's reaction from beyond it. The engine sums every term exactly, so (balance)
closes up to the change of the momentum inside over the run, divided by its length (bounded:
a check of the bookkeeping, `closure`). Which r and which component carry F is what the table
shows: Phi is split into its P_rr and P_rtheta parts (from the bins' e_r, e_theta components with the
bins' surface-weighted mean cos theta, sin theta: the split is good to the flux's variation
across a bin; the exact axis total is beside it).

Bins. theta from the intruder's axis (the last box axis) in n_theta equal bins over [0, pi];
radial bin b between control spheres b - 1 and b (bin 0 from the wall). Volumes: 3D
(2 pi / 3)(r_b^3 - r_{b-1}^3)(cos theta_t - cos theta_{t+1}); 2D (r_b^2 - r_{b-1}^2) dtheta
(theta folds x < 0 onto x > 0). Sphere areas: 3D 2 pi r^2 (cos theta_t - cos theta_{t+1}),
2D 2 r dtheta.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ... import __version__
from ...errors import GrainflowInputError
from ...io import json_safe

#: what each engine array's last axis holds (`Simulation.wall_layer`)
WALL_QUANTITIES = ("impulse_r", "impulse_theta", "impulse_axis", "energy", "hits")
KINETIC_FLUX_QUANTITIES = ("momentum_r", "momentum_theta", "momentum_axis", "energy", "crossings")
COLLISIONAL_FLUX_QUANTITIES = ("momentum_r", "momentum_theta", "momentum_axis", "energy")
MOMENTS = ("time", "p_r", "p_theta", "p_rr", "p_tt", "p_pp", "p_rt", "q_r", "q_t",
           "c_rr", "c_tt", "c_pp", "c_rt", "c_qr", "c_qt")


@dataclass
class WallLayerMeasurement:
    """The wall layer of one MD measurement (module docstring). `balance` is the force-balance
    table, one row per control radius (the wall first); `fields` the (r, theta) fields,
    `surfaces` the method-of-planes stresses on the spheres and the wall's tractions, each with
    its `_err`."""

    radius: float
    radii: list
    n_theta: int
    dim: int
    blocks: int
    time: float
    #: the measured total force on the intruder along its axis (the obstacle's own sums)
    force_axis: float
    force_axis_err: float
    balance: list
    fields: xr.Dataset = field(repr=False)
    surfaces: xr.Dataset = field(repr=False)
    #: per shell near the wall, V along the axis from the gas's own slip (`_slip_estimates`)
    slip: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        keys = ("radius", "radii", "n_theta", "dim", "blocks", "time", "force_axis", "force_axis_err", "balance",
                "slip")
        return json_safe({k: getattr(self, k) for k in keys})

    def balance_table(self) -> str:
        """The balance as a Markdown table (per unit time, along the axis)."""
        head = ("| r_c | -Phi kinetic | -Phi collisional | of which P_rr, P_rtheta (bins; split residual) | "
                "F_W(r > r_c) | sum | F measured |\n| --- | --- | --- | --- | --- | --- | --- |")
        rows = []
        for b in self.balance:
            rows.append(
                f"| {b['r']:.2f} | {b['flux_kinetic']:+.3e} +- {b['flux_kinetic_err']:.1e} | "
                f"{b['flux_collisional']:+.3e} +- {b['flux_collisional_err']:.1e} | "
                f"{b['flux_normal']:+.3e} +- {b['flux_normal_err']:.1e}, {b['flux_tangential']:+.2e} +- "
                f"{b['flux_tangential_err']:.1e} ({b['split_residual']:+.1e}) | "
                f"{b['reaction_beyond']:+.3e} +- {b['reaction_beyond_err']:.1e} | "
                f"{b['total']:+.3e} +- {b['total_err']:.1e} | {self.force_axis:+.3e} +- {self.force_axis_err:.1e} |")
        return "\n".join([head, *rows])


def _geometry(radius: float, radii: np.ndarray, n_theta: int, dim: int):
    """Bin volumes (radial bin, theta), sphere areas (sphere, theta), the wall's areas (theta),
    theta centres."""
    edges = np.linspace(0.0, math.pi, n_theta + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    r_edges = np.concatenate([[radius], radii])
    if dim == 3:
        band = np.cos(edges[:-1]) - np.cos(edges[1:])
        volume = (2 * math.pi / 3) * np.outer(r_edges[1:] ** 3 - r_edges[:-1] ** 3, band)
        area = 2 * math.pi * np.outer(radii**2, band)
        wall = 2 * math.pi * radius**2 * band
    else:
        dtheta = np.diff(edges)
        volume = np.outer(r_edges[1:] ** 2 - r_edges[:-1] ** 2, dtheta)
        area = 2 * np.outer(radii, dtheta)
        wall = 2 * radius * dtheta
    return volume, area, wall, centres


def _band_means(n_theta: int, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """cos theta and sin theta averaged over each polar bin with the surface's weight (sin theta
    in 3D, 1 in 2D): the weights that split a bin's e_r, e_theta sums onto the axis (better than
    the bin centre's by the bin's curvature)."""
    edges = np.linspace(0.0, math.pi, n_theta + 1)
    a, b = edges[:-1], edges[1:]
    if dim == 3:
        area = np.cos(a) - np.cos(b)
        cos = (np.sin(b) ** 2 - np.sin(a) ** 2) / 2 / area
        sin = ((b - a) / 2 - (np.sin(2 * b) - np.sin(2 * a)) / 4) / area
    else:
        cos = (np.sin(b) - np.sin(a)) / (b - a)
        sin = (np.cos(a) - np.cos(b)) / (b - a)
    return cos, sin


def _pooled(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over the blocks (axis 0) and its standard error."""
    n = rows.shape[0]
    mean = rows.mean(0)
    err = rows.std(0, ddof=1) / math.sqrt(n) if n > 1 else np.full(mean.shape, np.nan)
    return mean, err


def wall_layer_from_datasets(datasets: list[xr.Dataset]) -> WallLayerMeasurement:
    """The wall layer of MD's realisations (`run_ensemble`'s datasets around an obstacle whose
    configuration asked for it: variables wall_layer_*). Every quantity is a block's sum over its
    time; errors come from the spread of the block values (all realisations' blocks pooled)."""
    if not datasets or any("wall_layer_wall" not in ds for ds in datasets):
        raise GrainflowInputError("these realisations have no wall layer: measure with the obstacle's wall_layer "
                                  "table (phoresis md --wall-layer, the default)")
    first = datasets[0]
    radii = np.asarray(first["sphere"].values, dtype=float)
    n_theta = int(first.attrs["wall_layer_n_theta"])
    radius = float(first.attrs["obstacle_radius"])
    dim = int(first["wall_layer_reaction"].shape[-1])
    if any(not np.array_equal(ds["sphere"].values, radii) for ds in datasets):
        raise GrainflowInputError("the realisations' wall layers have different control spheres")
    tau = np.concatenate([ds["block_time"].values for ds in datasets])

    def per_time(name):
        return np.concatenate([ds[f"wall_layer_{name}"].values for ds in datasets]) / tau.reshape(
            (-1,) + (1,) * (datasets[0][f"wall_layer_{name}"].ndim - 1))

    wall, reaction = per_time("wall"), per_time("reaction")
    kin, coll, mom = per_time("kinetic_flux"), per_time("collisional_flux"), per_time("moments")
    force = np.concatenate([ds["obstacle_force"].values[:, -1] for ds in datasets])
    volume, area, wall_area, theta = _geometry(radius, radii, n_theta, dim)
    # --- the force balance along the axis, per block, then pooled ----------------------
    contact = wall[:, :, 2].sum(1)
    cum_reaction = np.cumsum(reaction[:, :, -1], axis=1)  # bins 0..b
    total_reaction = cum_reaction[:, -1]
    cos, sin = _band_means(n_theta, dim)
    rows = []

    def row(r, fk, fc, fn, ft, beyond):
        total = -(fk + fc) + beyond
        out = {"r": float(r)}
        for name, v in (("flux_kinetic", -fk), ("flux_collisional", -fc), ("flux_normal", -fn),
                        ("flux_tangential", -ft), ("split_residual", (fk + fc) - (fn + ft)),
                        ("reaction_beyond", beyond), ("total", total), ("closure", total - force)):
            m, e = _pooled(v)
            out[name], out[f"{name}_err"] = float(m), float(e)
        return out

    # the wall itself: the contact is the outflow through r = R (the grains' loss to it)
    wall_n = (wall[:, :, 0] * cos).sum(1)
    wall_t = -(wall[:, :, 1] * sin).sum(1)
    zero = np.zeros_like(contact)
    rows.append(row(radius, -contact, zero, -wall_n, -wall_t, total_reaction))
    for c, r in enumerate(radii):
        fk, fc = kin[:, c, :, 2].sum(1), coll[:, c, :, 2].sum(1)
        fn = ((kin[:, c, :, 0] + coll[:, c, :, 0]) * cos).sum(1)
        ft = -((kin[:, c, :, 1] + coll[:, c, :, 1]) * sin).sum(1)
        rows.append(row(r, fk, fc, fn, ft, total_reaction - cum_reaction[:, c]))
    F, F_err = _pooled(force)
    blocks = _block_fields(mom, volume, dim)
    fields = _fields(blocks, radius, radii, theta)
    slip = _slip_estimates(blocks, radius, radii, theta, dim, str(first.attrs.get("obstacle_rule", "")))
    surfaces = _surfaces(kin, coll, wall, area, wall_area, radii, theta)
    attrs = {"grainflow_version": __version__, "radius": radius, "dim": dim, "blocks": int(len(tau)),
             "time": float(tau.sum())}
    fields.attrs.update(attrs)
    surfaces.attrs.update(attrs)
    return WallLayerMeasurement(radius=radius, radii=radii.tolist(), n_theta=n_theta, dim=dim, blocks=int(len(tau)),
                                time=float(tau.sum()), force_axis=float(F), force_axis_err=float(F_err),
                                balance=rows, fields=fields, surfaces=surfaces, slip=slip)


def _block_fields(mom: np.ndarray, volume: np.ndarray, dim: int) -> dict[str, np.ndarray]:
    """The (r, theta) fields of each block's moments: n, u_r, u_theta, T, the kinetic and
    collisional stresses and heat fluxes (module docstring of `WallLayer`)."""
    dens = mom / volume[None, :, :, None]  # per unit volume and time
    n = dens[..., 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        u_r, u_t = dens[..., 1] / n, dens[..., 2] / n          # m = the momentum's own unit (mass 1 per grain)
        Prr = dens[..., 3] - n * u_r * u_r
        Ptt = dens[..., 4] - n * u_t * u_t
        Ppp = dens[..., 5]
        Prt = dens[..., 6] - n * u_r * u_t
        E = 0.5 * (dens[..., 3] + dens[..., 4] + dens[..., 5])  # n <m v^2 / 2>
        u2 = u_r**2 + u_t**2
        # q_a = n <m c^2 c_a / 2> = Q_a - E u_a - u_b Pi_ab + n m u^2 u_a, Pi the full second moment
        q_r = dens[..., 7] - E * u_r - (u_r * dens[..., 3] + u_t * dens[..., 6]) + n * u2 * u_r
        q_t = dens[..., 8] - E * u_t - (u_r * dens[..., 6] + u_t * dens[..., 4]) + n * u2 * u_t
        T = (Prr + Ptt + (Ppp if dim == 3 else 0.0)) / (dim * n)
    return {"n": n, "u_r": u_r, "u_theta": u_t, "T": T, "P_rr_kinetic": Prr, "P_thth_kinetic": Ptt,
            "P_phph_kinetic": Ppp, "P_rth_kinetic": Prt, "q_r_kinetic": q_r, "q_theta_kinetic": q_t,
            "P_rr_collisional": dens[..., 9], "P_thth_collisional": dens[..., 10],
            "P_phph_collisional": dens[..., 11], "P_rth_collisional": dens[..., 12],
            "q_r_collisional": dens[..., 13], "q_theta_collisional": dens[..., 14]}


def _fields(data: dict[str, np.ndarray], radius: float, radii: np.ndarray, theta: np.ndarray) -> xr.Dataset:
    """The block fields (`_block_fields`) pooled over the blocks, with their errors."""
    r_edges = np.concatenate([[radius], radii])
    coords = {"r": ("r", 0.5 * (r_edges[1:] + r_edges[:-1]), {"long_name": "radial bin centre"}),
              "theta": ("theta", theta, {"long_name": "polar angle from the intruder's axis"})}
    out = {}
    for name, v in data.items():
        m, e = _pooled(v)
        out[name] = (("r", "theta"), m)
        out[f"{name}_err"] = (("r", "theta"), e)
    return xr.Dataset(out, coords=coords)


#: the shells within this distance of the wall get the slip estimates (sigma: two mean free paths at n = 0.2)
SLIP_SHELLS = 2.0
#: the quoted slip estimates average the shells this far from the wall (sigma): outside the Knudsen
#: layer (a mean free path, 0.8 sigma at n = 0.2), whose own q and u are not the slip law's, and
#: within the first-order layer; chosen before the estimates were compared with V (issue 36)
OUTER_LAYER = (1.0, 2.0)


def _slip_estimates(blocks: dict[str, np.ndarray], radius: float, radii: np.ndarray, theta: np.ndarray, dim: int,
                    rule: str) -> list[dict[str, Any]]:
    """Two estimates of the first-order V along the axis from the gas next to the wall, per shell
    within SLIP_SHELLS of it, per block then pooled (3D):

    * `velocity_slip`: V = -<u_s>, the reciprocal theorem's surface average with the measured
      tangential velocity u_theta as the slip (the Stokes flow of the stream past the held sphere
      vanishes at the wall: in the first shells it adds ~ U (r - R)/R);
    * `velocity_heat_flux`: V = (c_q/p) <q_t>, heat-flux creep (`theory.phoresis.first_order`) with
      the measured kinetic q_theta and kinetic pressure p of the shell, c_q = 1/5 (0 on a specular
      wall): the mechanism's prediction from MD's own heat flux;

    and, last (r = "outer"), both averaged over the shells OUTER_LAYER from the wall.

    <f e_theta . e_z> over the sphere is -sum_t f_t sin(theta_t) w_t / 2, w_t = cos theta_t -
    cos theta_{t+1}."""
    from ...theory.phoresis.first_order import HEAT_FLUX_SLIP

    if dim != 3:
        return []
    edges = np.linspace(0.0, math.pi, len(theta) + 1)
    w = (np.cos(edges[:-1]) - np.cos(edges[1:])) / 2
    c_q = HEAT_FLUX_SLIP.get(rule, float("nan"))
    r_edges = np.concatenate([[radius], radii])
    out = []
    outer: dict[str, list] = {"velocity_slip": [], "velocity_heat_flux": []}
    for b in range(len(radii)):
        r = 0.5 * (r_edges[b] + r_edges[b + 1])
        if r - radius > SLIP_SHELLS:
            break
        u_t = blocks["u_theta"][:, b]
        q_t = blocks["q_theta_kinetic"][:, b]
        p = (blocks["P_rr_kinetic"][:, b] + blocks["P_thth_kinetic"][:, b] + blocks["P_phph_kinetic"][:, b]) / 3
        p_mean = (p * w).sum(1) / w.sum()
        v_slip = (u_t * np.sin(theta) * w).sum(1)
        q_axis = -(q_t * np.sin(theta) * w).sum(1)
        v_q = c_q * q_axis / p_mean
        row: dict[str, Any] = {"r": float(r)}
        for name, v in (("velocity_slip", v_slip), ("velocity_heat_flux", v_q), ("heat_flux_z", q_axis),
                        ("pressure", p_mean)):
            m, e = _pooled(v)
            row[name], row[f"{name}_err"] = float(m), float(e)
        out.append(row)
        if OUTER_LAYER[0] <= r - radius <= OUTER_LAYER[1]:
            outer["velocity_slip"].append(v_slip)
            outer["velocity_heat_flux"].append(v_q)
    if outer["velocity_slip"]:  # the shells' mean per block, then pooled
        row = {"r": "outer", "r_min": radius + OUTER_LAYER[0], "r_max": radius + OUTER_LAYER[1]}
        for name, rows in outer.items():
            m, e = _pooled(np.mean(rows, axis=0))
            row[name], row[f"{name}_err"] = float(m), float(e)
        out.append(row)
    return out


def _surfaces(kin, coll, wall, area, wall_area, radii, theta) -> xr.Dataset:
    """The method-of-planes stresses on the spheres, P_rr and P_theta_r (kinetic, collisional:
    the outward momentum flux per area and time), the outward energy flux, and the wall's normal
    pressure and tangential traction (minus the impulse it takes along e_r, e_theta, per area)."""
    a = area[None]
    data = {"P_rr_kinetic": kin[..., 0] / a, "P_thr_kinetic": kin[..., 1] / a,
            "P_rr_collisional": coll[..., 0] / a, "P_thr_collisional": coll[..., 1] / a,
            "energy_flux_kinetic": kin[..., 3] / a, "energy_flux_collisional": coll[..., 3] / a}
    out: dict[str, Any] = {}
    for name, v in data.items():
        m, e = _pooled(v)
        out[name] = (("sphere", "theta"), m)
        out[f"{name}_err"] = (("sphere", "theta"), e)
    for name, v in (("wall_pressure", -wall[:, :, 0] / wall_area), ("wall_traction", wall[:, :, 1] / wall_area),
                    ("wall_energy", wall[:, :, 3] / wall_area), ("wall_hits", wall[:, :, 4] / wall_area)):
        m, e = _pooled(v)
        out[name] = ("theta", m)
        out[f"{name}_err"] = ("theta", e)
    return xr.Dataset(out, coords={"sphere": ("sphere", radii), "theta": ("theta", theta)})


def heat_flux_sign(fields: xr.Dataset, *, within: float) -> dict[str, Any]:
    """Test (a) of issue 36: the sign of q_theta against d_theta T in the shells within `within`
    of the wall. Per shell, the projection S = sum_theta q_theta(theta) dT/dtheta(theta) w(theta)
    (w the bins' weights sin theta in 3D, 1 in 2D; dT/dtheta by central differences) with its
    error from the fields' errors: Fourier's law (q = -kappa grad T) makes S < 0; S > 0 is a heat
    flux up the temperature gradient. Also the ratio of q_theta to -(1/r) dT/dtheta in least
    squares: an effective conductivity (negative against Fourier)."""
    R = float(fields.attrs["radius"])
    dim = int(fields.attrs["dim"])
    theta = fields["theta"].values
    w = np.sin(theta) if dim == 3 else np.ones_like(theta)
    out = []
    for i, r in enumerate(fields["r"].values):
        if r - R > within:
            continue
        T = fields["T"].values[i]
        T_err = fields["T_err"].values[i]
        q = fields["q_theta_kinetic"].values[i] + fields["q_theta_collisional"].values[i]
        q_err = np.hypot(fields["q_theta_kinetic_err"].values[i], fields["q_theta_collisional_err"].values[i])
        dT = np.gradient(T, theta)
        S = float(np.sum(q * dT * w))
        S_err = float(np.sqrt(np.sum((q_err * dT * w) ** 2)))
        grad = -dT / r
        kappa = float(np.sum(q * grad * w) / np.sum(grad * grad * w))
        kappa_err = float(np.sqrt(np.sum((q_err * grad * w) ** 2)) / np.sum(grad * grad * w))
        out.append({"r": float(r), "projection": S, "projection_err": S_err, "effective_kappa": kappa,
                    "effective_kappa_err": kappa_err, "temperature_dipole": float(np.sum(T * np.cos(theta) * w)
                                                                              / np.sum(np.cos(theta) ** 2 * w)),
                    "temperature_err_max": float(np.nanmax(T_err))})
    return json_safe({"within": float(within), "shells": out})


def wall_layer_of_store(folder, *, within: float = 2.0) -> tuple[WallLayerMeasurement, dict[str, Any]]:
    """The wall layer and test (a) of a `phoresis md --out` folder: its realisations in md/
    (finished ones only: a run still going is read as far as it got)."""
    from pathlib import Path

    from ...validation import path_of

    folder = path_of("folder", folder)
    store = Path(folder) / "md"
    files = sorted(store.glob("realization_*.nc"))
    if not files:
        raise GrainflowInputError(f"{str(folder)!r} holds no finished realisations (expected {str(store)}/"
                                  "realization_*.nc from phoresis md --out)")
    datasets = [xr.load_dataset(f) for f in files]
    layer = wall_layer_from_datasets(datasets)
    return layer, heat_flux_sign(layer.fields, within=within)


__all__ = ["WallLayerMeasurement", "heat_flux_sign", "wall_layer_from_datasets", "wall_layer_of_store"]
