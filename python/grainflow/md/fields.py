"""The one reader of measured MD integrals: `CellFields`, the per-cell time integrals of R
realisations (`Simulation.fields` datasets, one per realisation) as arrays, and the fields
every estimator starts from.

A realisation measured for a time t records, per cell c of side h, the exact time
integrals of the particle count, of the momentum p and of the kinetic energy
(`count_integral`, `p{x,y,z}_integral`, `kinetic_integral`). From them, per realisation,

    n = count / (t h^D),   j = p / (m t h^D) = n u,   e = kinetic / (m t h^D) = n (D T/2 + |u|^2/2) / ...

(`densities`), and over the ensemble the pooled totals (`pooled`) and the mean fields
n, u = j/n, T = (2/D)(e/n - m |u|^2/2) with their standard errors (`mean_fields`). A
theory is wrapped the same way (`CellFields.from_theory`: one "realisation", no time) so
that MD and theory meet the estimators in one form.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from ..errors import GrainflowInputError
from .config import dataset_config

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class CellFields:
    """Per-cell fields of R realisations on one cell grid (arrays with the realisation first).

    count, kinetic: (R, cells...); momentum: (R, D, cells...), the time integrals (a theory:
    the densities themselves with time 1 and cell volume 1, see `from_theory`); time: (R,)
    measured times; coords: the cell centres per axis; W: the cell potential (or None)."""

    count: np.ndarray
    momentum: np.ndarray
    kinetic: np.ndarray
    time: np.ndarray
    coords: tuple[np.ndarray, ...]
    lengths: tuple[float, ...]
    cell_size: float
    mass: float = 1.0
    W: np.ndarray | None = None
    #: the realisations' datasets (their block modes give the errors from the blocks)
    datasets: tuple = field(default=(), repr=False)
    #: densities given (a theory, a synthetic ensemble): count = n, momentum = j, kinetic = e
    is_theory: bool = False

    # --- construction ------------------------------------------------------------------
    @classmethod
    def from_datasets(cls, datasets: Sequence[xr.Dataset], *, minimum: int = 1) -> CellFields:
        """Read R >= `minimum` realisations measured on one grid."""
        datasets = list(datasets)
        if len(datasets) < minimum:
            count = {1: "one", 2: "two", 3: "three"}.get(minimum, str(minimum))
            raise GrainflowInputError(f"these statistics need at least {count} realisations (the spread between "
                                      f"them is the error), got {len(datasets)}")
        shapes = {ds["count_integral"].shape for ds in datasets}
        if len(shapes) != 1:
            raise GrainflowInputError(f"realisations on different grids: {sorted(shapes)}")
        first = datasets[0]
        axes = tuple(first["count_integral"].dims)
        config = dataset_config(first)
        return cls(count=np.asarray([ds["count_integral"].values for ds in datasets]),
                   momentum=np.asarray([[ds[f"p{a}_integral"].values for a in axes] for ds in datasets]),
                   kinetic=np.asarray([ds["kinetic_integral"].values for ds in datasets]),
                   time=np.asarray([float(ds.attrs["measured_time"]) for ds in datasets]),
                   coords=tuple(first[a].values for a in axes), lengths=tuple(float(v) for v in config["lengths"]),
                   cell_size=float(config["cell_size"]), mass=float(config["mass"]),
                   W=first["W"].values if "W" in first else None, datasets=tuple(datasets))

    @classmethod
    def from_densities(cls, n, j, e, *, lengths, coords=None, cell_size: float = 1.0, mass: float = 1.0,
                       W: np.ndarray | None = None) -> CellFields:
        """R realisations given as densities: n and e (R, cells...) or (cells...), j (R, D,
        cells...) or (D, cells...) (synthetic ensembles, a user's fields). coords default to
        the cell centres (i + 1/2) h."""
        n = np.asarray(n, dtype=float)
        j = np.asarray(j, dtype=float)
        e = np.asarray(e, dtype=float)
        D = len(lengths)
        if n.ndim == D:
            n, j, e = n[None], j[None], e[None]
        if n.ndim != D + 1 or j.shape != (n.shape[0], D, *n.shape[1:]) or e.shape != n.shape:
            raise GrainflowInputError(f"densities of a {D}D box: n and e (R, cells...), j (R, {D}, cells...); got "
                                      f"{n.shape}, {j.shape}, {e.shape}")
        if coords is None:
            coords = tuple((np.arange(k) + 0.5) * cell_size for k in n.shape[1:])
        return cls(count=n, momentum=j, kinetic=e, time=np.ones(n.shape[0]),
                   coords=tuple(np.asarray(c, float) for c in coords), lengths=tuple(float(v) for v in lengths),
                   cell_size=float(cell_size), mass=float(mass), W=W, is_theory=True)

    @classmethod
    def from_theory(cls, n: np.ndarray, u: Sequence[np.ndarray], T: np.ndarray, *, lengths, coords=None,
                    cell_size: float = 1.0, mass: float = 1.0, W: np.ndarray | None = None) -> CellFields:
        """A theory's n, u = (ux, uy[, uz]) and T per cell as one noise-free realisation:
        j = n u and e = n (D T/2 + m |u|^2/2)/m, the MD cell's convention."""
        n = np.asarray(n, dtype=float)
        u = [np.asarray(c, dtype=float) for c in u]
        D = len(u)
        if any(c.shape != n.shape for c in (*u, np.asarray(T))) or n.ndim != D:
            raise GrainflowInputError(f"theory fields of {D} components must all have one {D}D shape, got "
                                      f"{[np.shape(c) for c in (n, *u, T)]}")
        e = theory_energy_density(n, u, np.asarray(T, dtype=float), mass)
        return cls.from_densities(n, np.stack([n * c for c in u]), e, coords=coords, lengths=lengths,
                                  cell_size=cell_size, mass=mass, W=W)

    # --- what the estimators use ---------------------------------------------------------
    @property
    def dim(self) -> int:
        return self.count.ndim - 1

    @property
    def axes(self) -> tuple[str, ...]:
        return AXES[: self.dim]

    @property
    def realisations(self) -> int:
        return int(self.count.shape[0])

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.count.shape[1:])

    def densities(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per realisation: n (R, cells...), j = n u (R, D, cells...) and e (R, cells...), the
        kinetic energy density per mass, each integral over (t h^D) (exact time averages; an
        empty cell has n = j = 0, not 0/0)."""
        if self.is_theory:
            return self.count, self.momentum, self.kinetic
        scale = 1.0 / (self.time * self.cell_size**self.dim)
        s = scale.reshape((-1,) + (1,) * self.dim)
        return self.count * s, self.momentum * s[:, None] / self.mass, self.kinetic * s / self.mass

    def pooled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The integrals summed over realisations (count, momentum (D, cells...), kinetic) and
        the total measured time: the fields of the pooled run."""
        return self.count.sum(0), self.momentum.sum(0), self.kinetic.sum(0), float(self.time.sum())

    def mean_fields(self) -> xr.Dataset:
        """Ensemble-mean fields per cell with standard errors from the spread between
        realisations: n, momentum density jx, jy[, jz], flow ux = jx/n, ..., temperature T."""
        if self.realisations < 2:
            raise GrainflowInputError("ensemble statistics need at least two realisations")
        n_r, j_r, e_r = self.densities()
        R, m, axes, D = self.realisations, self.mass, self.axes, self.dim
        n, j, e = n_r.mean(0), j_r.mean(0), e_r.mean(0)
        n_se = n_r.std(0, ddof=1) / math.sqrt(R)
        j_se = j_r.std(0, ddof=1) / math.sqrt(R)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = j / n
            T = 2 / D * (e / n - 0.5 * m * np.sum(u**2, axis=0))  # (2/D)(<KE per particle> - m u^2/2)
            u_err = j_se / n
        data = {"n": (axes, n, {"long_name": "number density", "units": f"sigma^-{D}"}),
                "n_err": (axes, n_se, {"long_name": "standard error (spread between realisations)"})}
        for k, ax in enumerate(axes):
            data[f"j{ax}"] = (axes, j[k], {"long_name": f"momentum density {ax} / m"})
            data[f"j{ax}_err"] = (axes, j_se[k], {})
        for k, ax in enumerate(axes):
            data[f"u{ax}"] = (axes, u[k], {"long_name": f"flow velocity {ax}"})
            data[f"u{ax}_err"] = (axes, u_err[k], {})
        data["T"] = (axes, T, {"long_name": "granular temperature"})
        first = self.datasets[0] if self.datasets else None
        if first is not None:
            data["W"] = first["W"].variable
            attrs = {k: v for k, v in first.attrs.items()
                     if k.startswith("config_") or k in ("config", "grainflow_version")}
            coords = {ax: first[ax].variable for ax in axes}
        else:
            attrs, coords = {}, {ax: (ax, c) for ax, c in zip(axes, self.coords, strict=True)}
        attrs.update(realisations=R, lengths=list(self.lengths),
                     measured_time_per_realisation=float(self.time[0]))
        return xr.Dataset(data, coords=coords, attrs=attrs)


def theory_energy_density(n: np.ndarray, u: Sequence[np.ndarray], T: np.ndarray, mass: float = 1.0) -> np.ndarray:
    """e = n (D T/2 + m |u|^2/2) / m per cell, the MD cell's kinetic-energy density per mass
    (D = len(u); in 2D e = n (T + |u|^2/2) for m = 1), inverse of `CellFields.mean_fields`' T."""
    D = len(u)
    kinetic = 0.5 * mass * sum(c**2 for c in u)
    if D == 2:  # the 2D form, n (T + m u^2/2), kept term for term (the figures' numbers)
        return n * (T + kinetic) / mass if mass != 1.0 else n * (T + kinetic)
    return n * (0.5 * D * T + kinetic) / mass


__all__ = ["CellFields", "theory_energy_density"]
