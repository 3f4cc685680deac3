"""Cell grid of the simulation and the piecewise-constant potential on it
(Supplemental Material, "Molecular Dynamics Simulations"): inside the cell
with centre (x0, y0) the potential is W(x0, y0).

Cells follow shared/design/conventions.md: cell (i, j) covers
[i h, (i+1) h) x [j h, (j+1) h); arrays have shape (nx, ny), axis 0 = x.
The geometry checks and the potential steps are computed by the Rust engine,
so Python and the simulation cannot disagree on them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core
from ..errors import GrainflowInputError
from ..validation import field_array, positive


@dataclass(frozen=True)
class CellGrid:
    """Square cells of side `cell_size` tiling the periodic box lx x ly."""

    lx: float
    ly: float
    cell_size: float = 1.0
    diameter: float = 1.0

    def __post_init__(self):
        for name in ("lx", "ly", "cell_size", "diameter"):
            positive(name, getattr(self, name))
        try:
            _core.cell_grid_shape(self.lx, self.ly, self.cell_size, self.diameter)
        except ValueError as exc:
            raise GrainflowInputError(str(exc)) from None

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(_core.cell_grid_shape(self.lx, self.ly, self.cell_size, self.diameter))

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """1D arrays of cell-centre coordinates (x0 of length nx, y0 of length ny)."""
        return _core.cell_centres(self.lx, self.ly, self.cell_size, self.diameter)

    def steps(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Potential steps W(i+1, j) - W(i, j) and W(i, j+1) - W(i, j) (periodic)."""
        values = np.ascontiguousarray(self.check_values(values))
        try:
            return _core.potential_steps(values, self.lx, self.ly, self.cell_size, self.diameter)
        except ValueError as exc:
            raise GrainflowInputError(str(exc)) from None

    def check_values(self, values) -> np.ndarray:
        arr = field_array("potential", values, ndim=(2,), min_points=1)
        if arr.shape != self.shape:
            raise GrainflowInputError(f"potential has shape {arr.shape}, the cell grid is {self.shape}")
        return arr


def discretise_potential(W, grid: CellGrid) -> np.ndarray:
    """Cell values of a potential: W(x0, y0) at the cell centres for a
    callable, or a given (nx, ny) array after validation."""
    if callable(W):
        xc, yc = grid.centres()
        X, Y = np.meshgrid(xc, yc, indexing="ij")
        values = np.broadcast_to(np.asarray(W(X, Y), dtype=float), grid.shape)
        return grid.check_values(np.array(values))
    return grid.check_values(W)
