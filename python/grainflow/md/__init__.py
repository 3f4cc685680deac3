"""Event-driven molecular dynamics (engine in Rust: `grainflow._core`).

For now: the cell-grid discretisation of a potential shared with the engine.
"""

from .cells import CellGrid, discretise_potential

__all__ = ["CellGrid", "discretise_potential"]
