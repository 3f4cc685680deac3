"""Event-driven molecular dynamics (engine in Rust: `grainflow._core`).

`Simulation(MDConfig(...), seed)` runs inelastic hard disks with Delta injection
in the cell potential; `CellGrid` / `discretise_potential` are the grid shared
with the engine.
"""

from .cells import CellGrid, discretise_potential
from .simulation import MDConfig, RunStats, Simulation

__all__ = ["CellGrid", "discretise_potential", "MDConfig", "RunStats", "Simulation"]
