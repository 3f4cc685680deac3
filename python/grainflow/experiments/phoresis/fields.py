"""The fields around a held intruder, MD beside theory, and the field-based estimate of V.

Both sides go through the same estimator: the MD cells (their time-integrated counts,
momenta and kinetic energies) and the theory evaluated at the same cells are projected
onto Legendre polynomials P_l(cos theta), l = 0, 1, in shells of width `shell` around the
intruder. A cell cut by the intruder's surface counts by its free volume (sub-sampled),
and its position is the centroid of that free part.

The field-based velocity (`field_velocity`). The theory's Stokes step turns a body force b
into V = -(1/|D|) integral M^T b (`theory.phoresis_cell`). In MD the body force of the
potential on the gas is -n grad W; any part of n that is a function of W alone gives
f(W) grad W = grad F(W), which M (divergence-free, zero on the sphere) does not see. So
n is replaced by its residual from a cubic fit of n against W over the cells where
grad W != 0: the same V analytically, with the hydrostatic response (the bulk of n - n0)
and its noise removed. Errors from the spread of the realisations' values.

Its limit, measured. On the theory's own density it returns the theory's V (to 0.14 % at
the quick point). On MD it is 8 times less noisy than -<U>, but biased: in the elastic
control (alpha = 1, delta = 0, where V = 0 exactly) the pure dipole W = 3 e^{-r/6} cos theta
gives +3.4e-4 +- 0.7e-4 and +4.2e-4 +- 0.4e-4 (two seeds) with the 2-sigma wall layer left out. The shells' contributions are
~1e-3 each, the same in equilibrium and in the driven gas (the wall shell and the taper's
shells alike), and cancel only to that level: on 1-sigma cells, with W a 1-sigma staircase,
the MD density is not the continuum function of W whose gradient part the Stokes step
drops. Use it beside the direct estimate, with an elastic control of the same W.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import xarray as xr

from ...errors import GrainflowInputError
from ...theory.phoresis.periodic_box import W_at, grad_W

__all__ = ["CellGeometry", "cell_geometry", "legendre_profiles", "field_velocity", "md_cell_fields",
           "theory_cell_fields", "FieldVelocity", "WALL_LAYER", "LAYERS"]


class CellGeometry:
    """The MD cells seen from the intruder: free-volume fraction, centroid, r, cos theta."""

    def __init__(self, centres: Sequence[np.ndarray], cell_size: float, centre, radius: float, sub: int = 4):
        X = np.stack(np.meshgrid(*centres, indexing="ij"), -1).reshape(-1, 3)
        self.shape = tuple(len(c) for c in centres)
        self.cell_size = float(cell_size)
        self.centre = np.asarray(centre, dtype=float)
        self.radius = float(radius)
        d = X - self.centre
        r = np.sqrt((d**2).sum(1))
        free = np.ones(X.shape[0])
        pos = X.copy()
        half = 0.5 * math.sqrt(3) * cell_size
        cut = np.nonzero(r < radius + half)[0]
        offs = (np.arange(sub) + 0.5) / sub - 0.5
        sub_pts = np.stack(np.meshgrid(offs, offs, offs, indexing="ij"), -1).reshape(-1, 3) * cell_size
        for i in cut:
            pts = X[i] + sub_pts
            outside = np.sqrt(((pts - self.centre) ** 2).sum(1)) >= radius
            free[i] = outside.mean()
            if outside.any():
                pos[i] = pts[outside].mean(0)
        self.free = free
        self.position = pos
        d = pos - self.centre
        self.r = np.sqrt((d**2).sum(1))
        self.mu = np.where(self.r > 0, d[:, 2] / np.maximum(self.r, 1e-300), 0.0)
        self.e_r = d / np.maximum(self.r, 1e-300)[:, None]
        rho = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
        sin = rho / np.maximum(self.r, 1e-300)
        cphi, sphi = d[:, 0] / np.maximum(rho, 1e-300), d[:, 1] / np.maximum(rho, 1e-300)
        self.e_theta = np.stack([self.mu * cphi, self.mu * sphi, -sin], 1)
        self.fluid = (free > 0) & (self.r >= radius)

    @property
    def volume(self) -> np.ndarray:
        return self.free * self.cell_size**3


def cell_geometry(dataset: xr.Dataset, centre, radius: float) -> CellGeometry:
    """`CellGeometry` of the cells of an MD dataset."""
    from ...md import dataset_config

    return CellGeometry([dataset[a].values for a in ("x", "y", "z")], float(dataset_config(dataset)["cell_size"]),
                        centre, radius)


def md_cell_fields(ds: xr.Dataset, geom: CellGeometry) -> dict[str, np.ndarray]:
    """n, T, u_r, u_theta per cell (flattened) of one MD dataset (NaN where a cell is empty)."""
    from ...md.fields import CellFields  # the one reader of the measured integrals

    cells = CellFields.from_datasets([ds])
    t = float(cells.time[0])
    count = cells.count[0].reshape(-1)
    p = np.stack([cells.momentum[0, a].reshape(-1) for a in range(3)], 1)
    kin = cells.kinetic[0].reshape(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.where(geom.free > 0, count / (t * geom.volume), np.nan)
        u = p / count[:, None]
        T = (2.0 / 3.0) * (kin / count - 0.5 * (u**2).sum(1))
    return {"n": n, "T": T, "u_r": (u * geom.e_r).sum(1), "u_theta": (u * geom.e_theta).sum(1)}


def legendre_profiles(fields: dict[str, np.ndarray], geom: CellGeometry, *, shell: float = 1.0,
                      r_max: float | None = None, lmax: int = 1) -> dict[str, np.ndarray]:
    """f_l(r) = (2l + 1) <f P_l(cos theta)>_shell for each field, volume-weighted over the
    fluid cells of each shell [R + k shell, R + (k+1) shell). Returns {"r": shell centres,
    name: array (lmax + 1, n_shells)}."""
    if shell <= 0:
        raise GrainflowInputError(f"shell must be > 0, got {shell}")
    top = (geom.r[geom.fluid].max() if r_max is None else r_max)
    edges = np.arange(geom.radius, top + 1e-12, shell)
    if edges.size < 2:
        raise GrainflowInputError("no complete shell between the intruder and r_max")
    idx = np.digitize(geom.r, edges) - 1
    P = [np.ones_like(geom.mu), geom.mu, 0.5 * (3 * geom.mu**2 - 1)][: lmax + 1]
    out: dict[str, np.ndarray] = {"r": 0.5 * (edges[1:] + edges[:-1])}
    for name, f in fields.items():
        prof = np.full((lmax + 1, edges.size - 1), np.nan)
        for k in range(edges.size - 1):
            sel = geom.fluid & (idx == k) & np.isfinite(f)
            if not sel.any():
                continue
            wv = geom.volume[sel]
            for l in range(lmax + 1):
                prof[l, k] = (2 * l + 1) * np.sum(wv * f[sel] * P[l][sel]) / np.sum(wv)
        out[name] = prof
    return out


def theory_cell_fields(heat, W: Callable, state, geom: CellGeometry, *, lengths) -> dict[str, np.ndarray]:
    """The theory's first-order fields at the cells: n1 = rho - (n0 kappa0/(p_n kappa0 - p_T mu0)) W
    (Eq. rhodef; rho of the periodic cell, `theory.phoresis.periodic_box.box_rho`), shifted so that the
    fluid holds the same number of grains (<n1> = 0), and T1 from the first-order hydrostatic
    balance p_n n1 + p_T T1 = -n0 W + const (the constant drops out of T1(r) - T1(far))."""
    from ...theory.phoresis.periodic_box import box_rho

    x = geom.position
    Wc = W_at(W, x, geom.centre)
    rho = box_rho(heat, x, np.asarray(lengths, dtype=float), correction=True)
    if heat.hat:
        rho = rho - heat.gamma * Wc
    n1 = rho - state.rho_shift * Wc
    fl = geom.fluid
    n1 = n1 - np.sum(geom.volume[fl] * n1[fl]) / np.sum(geom.volume[fl])
    T1 = (-state.n0 * Wc - state.p_n * n1) / state.p_T
    nan = np.full_like(n1, np.nan)
    return {"n": n1, "T": T1, "u_r": nan, "u_theta": nan}


#: default distance from the surface (sigma) within which cells are left out of the
#: field-based V: the contact layer of the hard-sphere gas at the wall (measured: in it the
#: density is not a function of W and its -n grad W is balanced by a non-hydrodynamic stress)
WALL_LAYER = 2.0
#: the layers `measure` reports the field-based V for (its dependence on the cut)
LAYERS = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)


class FieldVelocity:
    """Precomputed M and grad W at the cells, so that each realisation costs a dot product.

    `exclude_layer`: cells whose centroid lies within this distance of the surface are left
    out. Within a few sigma of a hard wall the gas is not the Navier-Stokes fluid of the
    Stokes step: its density carries the contact layering (measured: the l = 0 density is
    0.2225 in the first shell against 0.199 beyond, at n = 0.2), a structure that is not a
    function of W, so -n grad W there has a non-gradient part that the wall's anisotropic
    collisional stress balances, not a flow. Kept in, it dominates the estimate
    (`docs/findings.md`, "field-based V")."""

    def __init__(self, W: Callable, flow, geom: CellGeometry, *, degree: int = 3,
                 exclude_layer: float = WALL_LAYER):
        self.geom = geom
        self.degree = int(degree)
        gradW = grad_W(W, geom.position, geom.centre, 1e-5 * geom.radius)
        cells = np.nonzero(geom.fluid & (np.abs(gradW).max(1) > 0))[0]
        x = geom.position[cells]
        self._all = {"W": W_at(W, x, geom.centre), "gradW": gradW[cells], "weights": geom.volume[cells],
                     "M": flow.M(x), "r": geom.r[cells], "cells": cells}     # M: (n, 3, 3), computed once
        self.fluid_volume = flow.fluid_volume
        self.exclude(exclude_layer)

    def exclude(self, layer: float) -> "FieldVelocity":
        """Leave out the cells within `layer` of the surface (M is not recomputed)."""
        if not (math.isfinite(layer) and layer >= 0):
            raise GrainflowInputError(f"exclude_layer must be >= 0, got {layer!r}")
        keep = self._all["r"] >= self.geom.radius + layer
        self.exclude_layer = float(layer)
        self.W, self.gradW, self.weights, self.M = (self._all[k][keep] for k in ("W", "gradW", "weights", "M"))
        self.active = np.zeros(self.geom.r.size, dtype=bool)
        self.active[self._all["cells"][keep]] = True
        return self

    def __call__(self, n_cells: np.ndarray) -> np.ndarray:
        """V from one realisation's cell densities (flattened, as `md_cell_fields`)."""
        n = n_cells[self.active]
        ok = np.isfinite(n)
        A = np.vander(self.W[ok], self.degree + 1)
        coef, *_ = np.linalg.lstsq(A * np.sqrt(self.weights[ok])[:, None], n[ok] * np.sqrt(self.weights[ok]),
                                   rcond=None)
        residual = np.zeros_like(n)
        residual[ok] = n[ok] - A @ coef
        b = -residual[:, None] * self.gradW
        return -np.einsum("n,nia,ni->a", self.weights, self.M, b) / self.fluid_volume

    def over(self, densities: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(mean V, its standard error, per-realisation V) over realisations' densities."""
        rows = np.array([self(n) for n in densities])
        err = rows.std(0, ddof=1) / math.sqrt(len(rows)) if len(rows) > 1 else np.full(3, np.nan)
        return rows.mean(0), err, rows


def field_velocity(datasets: Sequence[xr.Dataset], W: Callable, flow, geom: CellGeometry,
                   degree: int = 3, exclude_layer: float = WALL_LAYER) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean V, its standard error, per-realisation V) of the field-based estimator
    (module docstring) over the realisations."""
    est = FieldVelocity(W, flow, geom, degree=degree, exclude_layer=exclude_layer)
    return est.over([md_cell_fields(ds, geom)["n"] for ds in datasets])
