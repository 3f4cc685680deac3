"""Event-driven molecular dynamics (engine in Rust: `grainflow._core`).

`Simulation(MDConfig(...), seed)` runs inelastic hard disks with Delta injection
in the cell potential; `CellGrid` / `discretise_potential` are the grid shared
with the engine; `run_ensemble` runs independent realisations on all cores or a
Dask cluster, with a resumable store.
"""

from .cells import CellGrid, discretise_potential
from .checkpoint import read_checkpoint, write_checkpoint
from .config import MDConfig, dataset_config
from .ensemble import EnsembleResult, EnsembleStore, realisation_seed, run_ensemble
from .simulation import RunStats, Simulation, engine_isa

__all__ = ["CellGrid", "dataset_config", "engine_isa", "discretise_potential", "MDConfig", "RunStats", "Simulation",
           "EnsembleResult", "EnsembleStore", "realisation_seed", "run_ensemble", "read_checkpoint", "write_checkpoint"]
