"""Cell grid of the simulation and the piecewise-constant potential on it
(Supplemental Material, "Molecular Dynamics Simulations"): inside the cell
with centre (x0, y0[, z0]) the potential is W(x0, y0[, z0]).

Cells follow docs/conventions.md: cell (i, j[, k]) covers
[i h, (i+1) h) x [j h, (j+1) h) [x [k h, (k+1) h)]; arrays have shape
(nx, ny[, nz]), axis 0 = x. One grid type serves 2D and 3D: the dimension is the
number of box lengths. The geometry checks and the potential steps are computed by
the Rust engine, so Python and the simulation cannot disagree on them.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from ..errors import GrainflowInputError
from ..validation import field_array, positive

AXES = ("x", "y", "z")


class CellGrid:
    """Cubic cells of side `cell_size` tiling the periodic box `CellGrid(lx, ly[, lz])`."""

    __slots__ = ("lengths", "cell_size", "diameter")
    lengths: tuple[float, ...]
    cell_size: float
    diameter: float

    def __init__(self, *lengths: float, cell_size: float = 1.0, diameter: float = 1.0, **named: float):
        # lx=, ly=, lz= keywords are accepted as well as positional lengths
        extra = [named.pop(k) for k in ("lx", "ly", "lz") if k in named]
        if named:
            raise GrainflowInputError(f"unknown CellGrid arguments: {', '.join(sorted(named))}")
        lengths = tuple(lengths) + tuple(extra)
        if len(lengths) not in (2, 3):
            raise GrainflowInputError(f"a cell grid needs 2 or 3 box lengths (the dimension), got {len(lengths)}")
        values = tuple(positive(f"l{AXES[k]}", v) for k, v in enumerate(lengths))
        object.__setattr__(self, "lengths", values)
        object.__setattr__(self, "cell_size", positive("cell_size", cell_size))
        object.__setattr__(self, "diameter", positive("diameter", diameter))
        try:
            _core.cell_grid_shape(list(values), self.cell_size, self.diameter)
        except ValueError as exc:
            raise GrainflowInputError(str(exc)) from None

    def __setattr__(self, name, value):
        raise AttributeError("CellGrid is immutable")

    def __eq__(self, other) -> bool:
        return isinstance(other, CellGrid) and (self.lengths, self.cell_size, self.diameter) == (
            other.lengths, other.cell_size, other.diameter)

    def __hash__(self) -> int:
        return hash((self.lengths, self.cell_size, self.diameter))

    def __reduce__(self):
        return (_grid, (self.lengths, self.cell_size, self.diameter))

    def __repr__(self) -> str:
        return f"CellGrid{self.lengths!r}(cell_size={self.cell_size}, diameter={self.diameter})"

    @property
    def dim(self) -> int:
        return len(self.lengths)

    @property
    def lx(self) -> float:
        return self.lengths[0]

    @property
    def ly(self) -> float:
        return self.lengths[1]

    @property
    def axes(self) -> tuple[str, ...]:
        return AXES[: self.dim]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(_core.cell_grid_shape(list(self.lengths), self.cell_size, self.diameter))

    @property
    def cell_volume(self) -> float:
        return self.cell_size**self.dim

    def centres(self) -> tuple[np.ndarray, ...]:
        """1D arrays of cell-centre coordinates, one per axis (x0 of length nx, ...)."""
        return tuple(_core.cell_centres(list(self.lengths), self.cell_size, self.diameter))

    def steps(self, values: np.ndarray) -> tuple[np.ndarray, ...]:
        """Potential steps across the positive face of each cell, one array per axis:
        W(i+1, j) - W(i, j), W(i, j+1) - W(i, j), ... (periodic)."""
        values = np.ascontiguousarray(self.check_values(values))
        try:
            return tuple(_core.potential_steps(values, list(self.lengths), self.cell_size, self.diameter))
        except ValueError as exc:
            raise GrainflowInputError(str(exc)) from None

    def check_values(self, values) -> np.ndarray:
        arr = field_array("potential", values, ndim=(self.dim,), min_points=1)
        if arr.shape != self.shape:
            raise GrainflowInputError(f"potential has shape {arr.shape}, the cell grid is {self.shape}")
        return arr


def _grid(lengths, cell_size, diameter) -> CellGrid:
    return CellGrid(*lengths, cell_size=cell_size, diameter=diameter)


def discretise_potential(W, grid: CellGrid) -> np.ndarray:
    """Cell values of a potential: W at the cell centres for a callable W(x, y[, z]),
    or a given array of the grid's shape after validation."""
    if callable(W):
        mesh = np.meshgrid(*grid.centres(), indexing="ij")
        try:
            raw = W(*mesh)
        except Exception as exc:  # a user's function: say whose error it is
            raise GrainflowInputError(f"your potential raised: {type(exc).__name__}: {exc}") from exc
        if np.shape(raw) != grid.shape:
            raise GrainflowInputError(f"your potential returned shape {np.shape(raw)}, not the cell grid's "
                                      f"{grid.shape}: return an array over the mesh (np.full_like(x, c) for a "
                                      "constant)")
        return grid.check_values(np.array(raw, dtype=float))
    return grid.check_values(W)
