"""Type stub of the compiled engine module `grainflow._core` (crates/grainflow-py/src/lib.rs):
thin bindings of the Rust engine. grainflow wraps it (`grainflow.md`), validating inputs and
building outputs; the contracts are documented there."""

from collections.abc import Sequence
from typing import Any, Self, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "EngineError",
    "ENGINE_ISA",
    "ISA_VARIABLE",
    "ISA_NAMES",
    "cell_grid_shape",
    "cell_centres",
    "potential_steps",
    "cross_step",
    "MdEngine",
    "CHECKPOINT_FORMAT",
    "READABLE_CHECKPOINT_FORMATS",
]

_Array = npt.NDArray[np.float64]

#: version of the engine (the Cargo package version)
__version__: str
#: the event loop's instruction set on this machine: one of ISA_NAMES (same results either way)
ENGINE_ISA: str
#: the environment variable that forces the baseline loop ("GRAINFLOW_MD_ISA")
ISA_VARIABLE: str
#: every instruction set the event loop is built for ("baseline", "x86-64-v3")
ISA_NAMES: list[str]
#: the format `MdEngine.to_bytes` writes
CHECKPOINT_FORMAT: int
#: the formats `MdEngine.from_bytes` reads
READABLE_CHECKPOINT_FORMATS: list[int]

class EngineError(ValueError):
    """Every error of the engine. Its args are (kind, message, parameter): kind the
    fine-grained name ("grid", "bad_parameter", "overlap", "too_dense",
    "inelastic_collapse", "checkpoint_truncated", "checkpoint_foreign",
    "checkpoint_version", "checkpoint_dimension", "checkpoint_corrupt"), parameter the
    parameter at fault or None; str() is the message. `grainflow.errors.engine_error`
    maps it to grainflow's exception classes."""

def cell_grid_shape(lengths: Sequence[float], cell_size: float = 1.0, diameter: float = 1.0) -> list[int]:
    """Shape of the cell grid of a box with the given lengths (2 or 3) and cells of side cell_size."""

def cell_centres(lengths: Sequence[float], cell_size: float = 1.0, diameter: float = 1.0) -> list[_Array]:
    """Cell-centre coordinates along each axis (one array per axis)."""

def potential_steps(values: _Array, lengths: Sequence[float], cell_size: float = 1.0,
                    diameter: float = 1.0) -> list[_Array]:
    """Potential steps W(next cell along axis k) - W(cell), one array of the grid's shape per axis."""

def cross_step(vn: float, du: float, mass: float = 1.0) -> tuple[bool, float]:
    """Crossing rule at a potential step: (crossed, new normal velocity)."""

@final
class MdEngine:
    """The event-driven simulation in 2D or 3D (the dimension of `lengths`)."""

    def __new__(cls, values: _Array, lengths: Sequence[float], cell_size: float, alpha: float, delta: float,
                n: int, t_init: float, seed: int, mass: float = 1.0, diameter: float = 1.0, block: float = 100.0,
                obstacle_centre: Sequence[float] | None = None, obstacle_radius: float | None = None,
                obstacle_rule: str = "bounce_back", obstacle_temperature: float = 0.0) -> Self: ...
    @staticmethod
    def from_bytes(data: bytes) -> MdEngine:
        """Restore from `to_bytes()`, in the dimension the bytes say."""
    def to_bytes(self) -> bytes: ...
    def run(self, duration: float) -> int:
        """Advance by `duration`; returns the number of events. An inelastic collapse raises
        EngineError of kind "inelastic_collapse"; Ctrl-C raises KeyboardInterrupt."""
    @property
    def is_measuring(self) -> bool: ...
    @property
    def measured_time(self) -> float: ...
    def start_measuring(self) -> None: ...
    def measure_transfer(self, on: bool) -> None: ...
    def measure_wall_layer(self, radii: Sequence[float], n_theta: int) -> None: ...
    def stop_wall_layer(self) -> None: ...
    def wall_layer(self) -> dict[str, Any] | None:
        """centre, radius, radii, n_theta and the flat sums wall, reaction, kinetic_flux,
        collisional_flux, moments (grainflow_md::WallLayer); None when not measured."""
    @property
    def dim(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def n(self) -> int: ...
    def setup(self) -> dict[str, Any]:
        """lengths (list of float), cell_size, alpha, delta, mass, diameter, block."""
    def cell_values(self) -> _Array:
        """The cell potential the engine runs with, in the grid's shape."""
    def counts(self) -> dict[str, int]:
        """collisions, crossings, reflections, stale."""
    def energies(self) -> tuple[float, float]:
        """(kinetic, potential) energy now."""
    def momentum(self) -> list[float]: ...
    def obstacle(self) -> dict[str, Any] | None:
        """centre, radius, rule, contact_impulse, potential_impulse, contact_torque_impulse,
        potential_torque_impulse (lists of float), hits; None without an obstacle."""
    def has_overlap(self) -> bool: ...
    def state(self) -> tuple[_Array, _Array]:
        """(positions, velocities), each of shape (n, dim)."""
    def measured(self) -> dict[str, Any]:
        """time, blocks, v2, v4 and per quantity (count, px, py[, pz], kinetic) its flat
        per-cell array and block_sum_<q>, block_sq_<q>."""
    def memory(self) -> dict[str, int]:
        """cells, particles, cell_bytes, particle_bytes."""
    def measured_totals(self) -> dict[str, float]:
        """time, blocks, v2, v4 and the per-quantity sums over the cells (count, px, py[, pz], kinetic)."""
